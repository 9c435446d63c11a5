//! Loads the packaged FMU (target/fmu/FractionalIsolator.fmu) with the `fmi` 0.8 importer
//! crate and runs a lifecycle through it. The test builds the .fmu itself
//! (scripts/build-fmu) unless `FMU_PATH` names one (scripts/test builds it first and sets
//! it); a missing or unbuildable FMU fails the test.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::{FmiImport, FmiStatus};
use std::path::PathBuf;
use std::process::Command;

fn fmu_path() -> PathBuf {
    if let Some(p) = std::env::var_os("FMU_PATH") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "FMU_PATH={} does not exist", p.display());
        return p;
    }
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(repo.join("scripts/build-fmu")).current_dir(&repo).output().expect("run scripts/build-fmu");
    assert!(out.status.success(), "scripts/build-fmu failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let p = repo.join("target/fmu/FractionalIsolator.fmu");
    assert!(p.exists(), "scripts/build-fmu did not write {}", p.display());
    p
}

#[test]
fn packaged_fmu_runs_through_the_fmi_importer() {
    let path = fmu_path();
    let import: Fmi2Import = fmi::import::from_path(&path).expect("import the .fmu");
    let md = import.model_description();
    assert_eq!(md.model_name, "FractionalIsolator");
    let vr = |name: &str| {
        md.model_variables.variables.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{name}")).value_reference
    };
    let (x1, f1, f2, y, m) = (vr("x1"), vr("F1"), vr("F2"), vr("y"), vr("m"));
    let mut a = import.instantiate_cs("a", false, true).expect("instantiate");
    let mut b = import.instantiate_cs("b", false, true).expect("second instance in the same process");
    assert_eq!(a.get_version(), "2.0");
    // a: the default bushing displaced by x1 = 1 mm; b: another mass, at rest
    a.setup_experiment(None, 0.0, Some(0.01)).unwrap();
    a.enter_initialization_mode().unwrap();
    a.set_real(&[x1], &[1e-3]).unwrap();
    a.exit_initialization_mode().unwrap();
    b.setup_experiment(None, 0.0, Some(0.01)).unwrap();
    b.enter_initialization_mode().unwrap();
    b.set_real(&[m], &[0.8]).unwrap();
    b.exit_initialization_mode().unwrap();
    // static equilibrium (README "The model"): F1 = k0 (x2 - x1) = -F2, y = k1 x1/(k1 + k2)
    let (k1, k2) = (2.4e6, 1.6e6);
    let k0 = k1 * k2 / (k1 + k2);
    let mut out = [0.0; 3];
    a.get_real(&[f1, f2, y], &mut out).unwrap();
    let want = [-k0 * 1e-3, k0 * 1e-3, k1 * 1e-3 / (k1 + k2)];
    for i in 0..3 {
        assert!((out[i] - want[i]).abs() <= 1e-12 * want[i].abs(), "equilibrium {i}: {out:?} vs {want:?}");
    }
    // held input: the equilibrium is a fixed point of the stepper; half-way, save the state
    let h = 1e-5;
    let mut first = Vec::new();
    let mut saved = None;
    for i in 0..1000 {
        if i == 500 {
            saved = Some(a.get_fmu_state().unwrap());
        }
        a.do_step(i as f64 * h, h, true).unwrap();
        b.do_step(i as f64 * h, h, true).unwrap();
        a.get_real(&[f1, f2, y], &mut out).unwrap();
        first.push(out);
    }
    for (i, o) in first.iter().enumerate() {
        for j in 0..3 {
            assert!((o[j] - want[j]).abs() <= 1e-9 * want[j].abs(), "held input left the equilibrium at step {i}: {o:?}");
        }
    }
    let mut ob = [f64::NAN; 2];
    b.get_real(&[f1, f2], &mut ob).unwrap();
    assert_eq!(ob, [0.0, 0.0], "the other instance stays at rest");
    // FMU state through the importer: serialized, deserialized, restored, rerun bit-identical
    let s = saved.unwrap();
    let bytes = a.serialize_fmu_state(&s).unwrap();
    let s2 = a.deserialize_fmu_state(&bytes).unwrap();
    a.set_fmu_state(&s2).ok().expect("set the deserialized state");
    for (i, o) in first.iter().enumerate().skip(500) {
        a.do_step(i as f64 * h, h, true).unwrap();
        a.get_real(&[f1, f2, y], &mut out).unwrap();
        assert_eq!(out.map(f64::to_bits), o.map(f64::to_bits), "rerun from the restored state, step {i}");
    }
    assert!(a.do_step(0.01, 1e-5, true).is_err(), "past the stop time");
    a.terminate().unwrap();
    b.terminate().unwrap();
}
