//! Issue 5.3: FMU state get/set/free in any order, across instances, and the serialized
//! format (versioned, length, CRC32): truncated, corrupted or foreign bytes give fmi2Error.

mod common;
mod fmi_util;
use common::Rng;
use fmi_util::*;
use fractional_isolator::fmi::exports::*;
use fractional_isolator::fmi::snapshot::{HEADER, MAGIC, VERSION};
use fractional_isolator::fmi::types::*;

fn get_state(f: &Fmu) -> fmi2FMUstate {
    let mut s = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, fmi2OK);
    s
}

fn serialize(f: &Fmu, s: fmi2FMUstate) -> Vec<u8> {
    let mut n = 0;
    unsafe {
        assert_eq!(fmi2SerializedFMUstateSize(f.c, s, &mut n), fmi2OK);
        let mut b = vec![0u8; n];
        assert_eq!(fmi2SerializeFMUstate(f.c, s, b.as_mut_ptr() as *mut fmi2Byte, n), fmi2OK);
        b
    }
}

fn deserialize(f: &Fmu, b: &[u8]) -> (fmi2Status, fmi2FMUstate) {
    let mut s = std::ptr::null_mut();
    let r = unsafe { fmi2DeSerializeFMUstate(f.c, b.as_ptr() as *const fmi2Byte, b.len(), &mut s) };
    (r, s)
}

fn free(f: &Fmu, mut s: fmi2FMUstate) {
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut s) }, fmi2OK);
    assert!(s.is_null());
}

const H: f64 = 1e-5;

#[test]
fn pause_save_restore_resume_is_bit_identical_in_memory_and_serialized_into_another_instance() {
    let full = {
        let f = Fmu::new();
        f.init(0.0, Some(0.01));
        run(&f, 0.0, H, 600)
    };
    let f = Fmu::new();
    f.init(0.0, Some(0.01));
    let first = run(&f, 0.0, H, 300);
    assert_eq!(bits(&first), bits(&full[..300]));
    let s = get_state(&f);
    let bytes = serialize(&f, s);
    let second = run(&f, 300.0 * H, H, 300);
    assert_eq!(bits(&second), bits(&full[300..]), "uninterrupted continuation");
    // restore in the same instance
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s) }, fmi2OK);
    assert_eq!(bits(&run(&f, 300.0 * H, H, 300)), bits(&full[300..]), "after fmi2SetFMUstate");
    // restore into a fresh instance from bytes
    let g = Fmu::new();
    let (r, s2) = deserialize(&g, &bytes);
    assert_eq!(r, fmi2OK, "{:?}", g.messages());
    assert_eq!(unsafe { fmi2SetFMUstate(g.c, s2) }, fmi2OK);
    assert_eq!(bits(&run(&g, 300.0 * H, H, 300)), bits(&full[300..]), "deserialized into another instance");
    // the in-memory state of one instance set into another
    let k = Fmu::new();
    assert_eq!(unsafe { fmi2SetFMUstate(k.c, s) }, fmi2OK);
    assert_eq!(bits(&run(&k, 300.0 * H, H, 300)), bits(&full[300..]), "state of instance f set into k");
    free(&g, s2);
    free(&k, s); // freed by an instance other than the one that made it
}

#[test]
fn get_set_free_in_any_order_and_state_reuse() {
    let f = Fmu::new();
    let s0 = get_state(&f); // in Instantiated
    f.init(0.0, None);
    run(&f, 0.0, H, 10);
    let mut s1 = get_state(&f);
    let s1_before = s1;
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s1) }, fmi2OK, "reuse of an existing state");
    assert_eq!(s1, s1_before);
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s0) }, fmi2OK);
    // back in Instantiated: initialize again
    f.init(0.0, None);
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s1) }, fmi2OK);
    run(&f, 10.0 * H, H, 5);
    free(&f, s0);
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s1) }, fmi2OK);
    free(&f, s1);
    let mut null = std::ptr::null_mut();
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut null) }, fmi2OK, "freeing NULL is ignored");
    unsafe {
        assert_eq!(fmi2SetFMUstate(f.c, std::ptr::null_mut()), fmi2Error);
        assert_eq!(fmi2GetFMUstate(f.c, std::ptr::null_mut()), fmi2Error);
        assert_eq!(fmi2FreeFMUstate(f.c, std::ptr::null_mut()), fmi2Error);
    }
    // SetFMUstate recovers from the Error state
    let s = get_state(&f);
    assert_eq!(unsafe { fmi2EnterInitializationMode(f.c) }, fmi2Error); // illegal -> Error
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s) }, fmi2OK);
    run(&f, 10.0 * H, H, 5);
    free(&f, s);
}

#[test]
fn truncated_corrupted_and_foreign_bytes_are_errors() {
    let f = Fmu::new();
    f.init(0.0, None);
    run(&f, 0.0, H, 50);
    let s = get_state(&f);
    let good = serialize(&f, s);
    assert_eq!(&good[..8], &MAGIC);
    let g = Fmu::new();
    let (r, st) = deserialize(&g, &good);
    assert_eq!(r, fmi2OK);
    free(&g, st);
    let mut cases = 0;
    // every truncation
    for n in 0..good.len() {
        let (r, st) = deserialize(&g, &good[..n]);
        assert_eq!(r, fmi2Error, "truncated to {n}");
        assert!(st.is_null());
        cases += 1;
    }
    assert!(g.logged(&["truncated"]));
    // padded
    let mut padded = good.clone();
    padded.push(0);
    assert_eq!(deserialize(&g, &padded).0, fmi2Error);
    // every single-bit flip in the header and a spread of flips in the payload
    let positions: Vec<usize> = (0..HEADER).chain((HEADER..good.len()).step_by(7)).collect();
    for &i in &positions {
        for bit in [0, 3, 7] {
            let mut b = good.clone();
            b[i] ^= 1 << bit;
            let (r, st) = deserialize(&g, &b);
            assert_eq!(r, fmi2Error, "flip of bit {bit} at byte {i}");
            assert!(st.is_null());
            cases += 1;
        }
    }
    assert!(g.logged(&["CRC32"]));
    // foreign bytes
    let mut rng = Rng(0xF0E1);
    for _ in 0..200 {
        let n = rng.below(2 * good.len());
        let b: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
        assert_eq!(deserialize(&g, &b).0, fmi2Error);
        cases += 1;
    }
    // a newer format version, with a correct checksum
    let mut v2 = good.clone();
    v2[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
    assert_eq!(deserialize(&g, &v2).0, fmi2Error);
    assert!(g.logged(&[&format!("format version {}", VERSION + 1)]));
    // payload changed and checksum recomputed: either rejected with a message, or decoded;
    // a decoded state is set into a fresh instance and stepped, and every call answers with
    // OK or with fmi2Error and a message naming it; the instance is usable afterwards
    // (Reset, then a run bit-identical to a fresh instance's)
    let fresh = {
        let f = Fmu::new();
        f.init(0.0, None);
        run(&f, 0.0, H, 20)
    };
    let (mut decoded, mut restored, mut stepped) = (0, 0, 0);
    for i in (HEADER..good.len()).step_by(3) {
        let mut b = good.clone();
        b[i] = b[i].wrapping_add(0x55);
        let crc = crc32fast::hash(&b[HEADER..]);
        b[24..28].copy_from_slice(&crc.to_le_bytes());
        g.clear_log();
        let (r, st) = deserialize(&g, &b);
        cases += 1;
        if r != fmi2OK {
            assert_eq!(r, fmi2Error, "byte {i}");
            assert!(g.logged(&["fmi2DeSerializeFMUstate"]), "byte {i}: {:?}", g.messages());
            continue;
        }
        decoded += 1;
        let h = Fmu::new();
        let r = unsafe { fmi2SetFMUstate(h.c, st) };
        free(&g, st);
        if r == fmi2OK {
            restored += 1;
            let mut t = f64::NAN;
            if unsafe { fmi2GetRealStatus(h.c, fmi2LastSuccessfulTime, &mut t) } == fmi2OK && h.step(t, H) == fmi2OK {
                stepped += 1;
                let (s, v) = h.get(&[fractional_isolator::fmi::vars::Var::F1]);
                assert_eq!(s, fmi2OK, "byte {i}: {:?}", h.messages());
                assert_eq!(v.len(), 1);
            } else {
                assert!(h.logged(&["fmi2"]), "byte {i}: an error without a message: {:?}", h.messages());
            }
        } else {
            assert_eq!(r, fmi2Error, "byte {i}");
            assert!(h.logged(&["fmi2SetFMUstate"]), "byte {i}: {:?}", h.messages());
        }
        assert_eq!(unsafe { fmi2Reset(h.c) }, fmi2OK, "byte {i}: {:?}", h.messages());
        h.init(0.0, None);
        assert_eq!(bits(&run(&h, 0.0, H, 20)), bits(&fresh), "byte {i}: instance not usable after the edited state");
    }
    eprintln!("payload edits with a valid CRC: {decoded} decoded, {restored} accepted by fmi2SetFMUstate, {stepped} stepped");
    assert!(decoded > 0, "no edited payload reached the decoder's success path");
    // buffer too small for SerializeFMUstate
    let mut small = vec![0 as fmi2Byte; good.len() - 1];
    assert_eq!(unsafe { fmi2SerializeFMUstate(f.c, s, small.as_mut_ptr(), small.len()) }, fmi2Error);
    assert_eq!(unsafe { fmi2SerializeFMUstate(f.c, s, std::ptr::null_mut(), good.len()) }, fmi2Error);
    assert_eq!(unsafe { fmi2DeSerializeFMUstate(f.c, std::ptr::null(), 10, &mut std::ptr::null_mut()) }, fmi2Error);
    free(&f, s);
    // the instance that saw all of this is still fine
    assert_eq!(g.setup(0.0, None), fmi2OK);
    eprintln!("{cases} bad serialized states rejected or handled");
}
