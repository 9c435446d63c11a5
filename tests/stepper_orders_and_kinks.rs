//! Every fractional order, kinks at the start and in the middle of a run, and parameter sets
//! at the edges of the valid range, against the exact reference (src/reference.rs).
//! The reference grid is every communication point, so the first internal steps (where the
//! start-up error sits) are seen.

use fractional_isolator::params::Params;
use fractional_isolator::reference::{exact_responses, Excitation};
use fractional_isolator::stepper::{Input, Isolator, Settings};

/// The master's sample at t of `x = sum_k shift_k` with each part switched on at its own time.
struct Signal {
    parts: Vec<(f64, Excitation)>,
}
impl Signal {
    fn value(&self, t: f64) -> f64 {
        self.parts.iter().map(|(t0, e)| if t >= *t0 { e.value(t - t0) } else { e.value(0.0) }).sum()
    }
    /// the right derivative (the slope valid over the step that starts at t)
    fn derivative(&self, t: f64) -> f64 {
        self.parts.iter().map(|(t0, e)| if t >= *t0 { e.derivative(t - t0) } else { 0.0 }).sum()
    }
}

/// Exact F1, F2 at `ts` for x1 = `sig`, x2 = 0, by superposition of the shifted parts.
fn exact(p: &Params, sig: &Signal, ts: &[f64]) -> Vec<(f64, f64)> {
    let mut out = vec![(0.0, 0.0); ts.len()];
    let zero = Excitation::constant(0.0);
    for (t0, e) in &sig.parts {
        let idx: Vec<usize> = (0..ts.len()).filter(|&i| ts[i] >= *t0).collect();
        let rel: Vec<f64> = idx.iter().map(|&i| ts[i] - t0).collect();
        let r = exact_responses(p, e, &zero, &rel).unwrap();
        for (k, &i) in idx.iter().enumerate() {
            out[i].0 += r[k].f1;
            out[i].1 += r[k].f2;
        }
    }
    out
}

struct Errors {
    /// max |F - exact| / max |F exact| over the first 10 communication points
    first: f64,
    /// over the whole run
    all: f64,
    /// over t >= 1 ms after the kink (the part that persists)
    late: f64,
}

fn run(p: &Params, s: &Settings, sig: &Signal, h: f64, t_end: f64, kink: f64) -> Errors {
    let n = (t_end / h).round() as usize;
    let ts: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
    let mut iso = Isolator::new(p, s, 0.0, sig.value(0.0), 0.0).unwrap();
    let mut got = vec![(iso.outputs().f1, iso.outputs().f2)];
    for w in ts.windows(2) {
        let inp = Input { x: [sig.value(w[0]), 0.0], dx: [sig.derivative(w[0]), 0.0], ..Input::default() };
        iso.step_to(w[1], &inp).unwrap();
        // the master's sample at the point (value and slope) set before the outputs are read
        let o = iso.outputs_with_slopes([sig.value(w[1]), 0.0], [Some(sig.derivative(w[1])), Some(0.0)]);
        got.push((o.f1, o.f2));
    }
    let ex = exact(p, sig, &ts);
    let peak = ex.iter().map(|r| r.0.abs().max(r.1.abs())).fold(0.0, f64::max);
    let err: Vec<f64> = ex.iter().zip(&got).map(|(r, o)| (o.0 - r.0).abs().max((o.1 - r.1).abs()) / peak).collect();

    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0, f64::max);
    Errors {
        first: max(&mut err[..=10].iter().copied()),
        all: max(&mut err.iter().copied()),
        late: max(&mut ts.iter().zip(&err).filter(|(t, _)| **t >= kink + 1e-3).map(|(_, e)| *e)),
    }
}

/// x1 rising by 1 mm over the first communication step h and (almost) flat after: the
/// ramp a held step gives a master that sends derivatives, as exponentials the reference
/// takes exactly: `A (e^{e t} - 1)` switched on at 0 and `-A (e^{e t} - 1)` at h.
fn ramp_over_first_step(h: f64) -> Signal {
    use fractional_isolator::reference::ExpTerm;
    use num_complex::Complex64;
    let eps = 1.0;
    let a = 1e-3 / (eps * h);
    let part = |amp: f64| Excitation {
        x0: 0.0,
        terms: vec![ExpTerm { amp: Complex64::new(amp, 0.0), rate: Complex64::new(eps, 0.0) }, ExpTerm { amp: Complex64::new(-amp, 0.0), rate: Complex64::new(0.0, 0.0) }],
    };
    Signal { parts: vec![(0.0, part(a)), (h, part(-a))] }
}

#[test]
fn extreme_parameters_run_and_a_ramp_over_the_first_step_leaves_no_persistent_error() {
    let s = Settings::default();
    let h = s.max_step;
    let e = run(&Params::default(), &s, &ramp_over_first_step(h), h, 0.02, h);
    println!("ramp over the first step: all {:.2e}, >= 1 ms after {:.2e}", e.all, e.late);
    // measured 2.77e-8 / 2.77e-8 (6.21e-8 / 3.11e-8 with the slope's table only; before the
    // kink tables 3.47e-3 / 7.81e-5; before the kink corrections 1.6e-3 persistent)
    assert!(e.all <= 8.3e-8 && e.late <= 8.3e-8, "{:e} {:e}", e.all, e.late);
    // (name, parameters, settings, bound on the error over the run, bound after 1 ms): 3x
    // of what is measured today (in the comment)
    let sets: Vec<(&str, Params, Settings, f64, f64)> = vec![
        // 31 internal steps per max_step; 5.59e-10 / 1.41e-10 (slope table only 1.69e-9 /
        // 5.13e-10; before the kink tables 5.57e-6)
        ("m = 1e-6 kg", Params { m: 1e-6, ..Params::default() }, s, 1.7e-9, 4.3e-10),
        // 22 substeps; the internal mode at sqrt(2e12/0.44) = 2.1e6 rad/s (340 kHz) is kept
        // stable (h omega <= 1) but not resolved: 4.67e-4 / 4.67e-4
        ("k1 = k2 = 1e12 N/m", Params { k1: 1e12, k2: 1e12, ..Params::default() }, s, 1.5e-3, 1.5e-3),
        // no fractional damping: 1.76e-8 / 1.76e-8 (slope table only 3.77e-8 / 3.75e-8)
        ("c = 0", Params { c1: 0.0, c2: 0.0, ..Params::default() }, s, 5.3e-8, 5.3e-8),
        // 4 substeps, communication step 1e-4 s: 7.85e-3 / 5.65e-3
        ("max_step = 1e-3", Params::default(), Settings { max_step: 1e-3, ..s }, 2.4e-2, 1.7e-2),
    ];
    for (what, p, st, b_all, b_late) in &sets {
        let sig = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 2e-3))] };
        let hc = if st.max_step > 1e-4 { 1e-4 } else { h };
        let e = run(p, st, &sig, hc, 0.02, 0.0);
        println!("{what:<20}: substeps {:>6}: first 10 {:.2e}, all {:.2e}, >= 1 ms {:.2e}", st.substeps(p), e.first, e.all, e.late);
        assert!(e.all <= *b_all && e.late <= *b_late, "{what}: {:e} {:e}", e.all, e.late);
    }
    // alpha = 0.999 (36 substeps) runs; the exact reference is not usable this close to 1
    // (its branch-cut integral returns forces 3e4 times k0 X), so the check is physical: the
    // forces relax towards the static k0 X and stay finite
    let p = Params { alpha1: 0.999, alpha2: 0.999, ..Params::default() };
    let sig = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 2e-3))] };
    let mut iso = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
    let mut o = iso.outputs();
    for n in 0..2000u64 {
        let t = n as f64 * h;
        o = iso.step_to(t + h, &Input { x: [sig.value(t), 0.0], dx: [sig.derivative(t), 0.0], ..Input::default() }).unwrap();
    }
    let k0x = p.k0() * sig.value(0.02);
    println!("alpha = 0.999: F2(20 ms) = {:.4e} N, k0 x1 = {k0x:.4e} N", o.f2);
    assert!((o.f2 - k0x).abs() <= 0.03 * k0x && (o.f1 + o.f2).abs() <= 1e-3 * k0x, "{o:?}");
}

#[test]
fn every_order_with_kinks_at_the_start_and_at_5_ms() {
    let s = Settings::default();
    let h = s.max_step;
    // measured today: (first 10, all, >= 1 ms) after the kink at t0, (all, >= 1 ms) after the
    // kink at 5 ms; each asserted at 3x, and every point at most 1e-6 of the peak (issue 8,
    // point 3). The kink tables of the slope, the curvature and the third derivative
    // (`kink_tables.rs`) leave the quartic part of the inputs after a kink. With the slope's
    // table only, (first 10 after t0, kink at 5 ms: all) were 1.9e-5 / 8.5e-5 (alpha 0.5),
    // 2.2e-4 / 4.1e-4 (0.65), 6.6e-5 / 2.3e-5 (0.8). The orders with sub-steps (0.6/0.85,
    // 0.8 .. 0.95: 3 to 17 internal steps per point) read the outputs with the master's slope
    // at the point (`outputs_with_slopes`); with the value only, the last step's slope term is
    // missing: >= 1 ms 8.2e-7 / 5.5e-6 / 9.3e-6 / 1.0e-5 for 0.6/0.85, 0.8, 0.9, 0.95.
    let table: [((f64, f64), [f64; 5]); 9] = [
        ((0.02, 0.02), [8.40e-12, 3.04e-8, 3.04e-8, 5.55e-9, 5.55e-9]),
        ((0.15, 0.15), [2.35e-10, 3.37e-8, 3.37e-8, 2.09e-8, 2.09e-8]),
        ((0.3, 0.3), [2.41e-9, 1.18e-7, 1.18e-7, 5.30e-8, 5.30e-8]),
        ((0.5, 0.5), [2.30e-8, 2.17e-7, 2.17e-7, 1.09e-7, 1.09e-7]),
        ((0.6, 0.85), [1.43e-9, 6.29e-8, 6.29e-8, 3.93e-8, 3.93e-8]),
        ((0.65, 0.65), [8.41e-8, 1.71e-7, 1.71e-7, 1.08e-7, 1.08e-7]),
        ((0.8, 0.8), [3.82e-9, 7.13e-8, 3.15e-8, 2.14e-7, 2.87e-8]),
        ((0.9, 0.9), [2.12e-9, 4.36e-8, 6.48e-9, 4.23e-7, 5.80e-9]),
        ((0.95, 0.95), [1.38e-8, 3.71e-7, 3.83e-8, 4.80e-7, 3.46e-8]),
    ];
    for &((a1, a2), m) in &table {
        let p = Params { alpha1: a1, alpha2: a2, ..Params::default() };
        let start = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 1e-3))] };
        let mid = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 2e-3)), (5e-3, Excitation::step_like(0.0, 0.5e-3, 1e-3))] };
        let e0 = run(&p, &s, &start, h, 0.02, 0.0);
        let e1 = run(&p, &s, &mid, h, 0.02, 5e-3);
        println!(
            "alpha {a1}/{a2}: substeps {}; kink at t0: first 10 {:.2e}, all {:.2e}, >= 1 ms {:.2e}; kink at 5 ms: all {:.2e}, >= 6 ms {:.2e}",
            s.substeps(&p), e0.first, e0.all, e0.late, e1.all, e1.late
        );
        let got = [e0.first, e0.all, e0.late, e1.all, e1.late];
        for (g, b) in got.iter().zip(m) {
            assert!(*g <= 3.0 * b && *g <= 1e-6, "alpha {a1}/{a2}: {got:?} against measured {m:?}");
        }
    }
}
