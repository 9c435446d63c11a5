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
        let o = iso.outputs_with([sig.value(w[1]), 0.0]);
        got.push((o.f1, o.f2));
    }
    let ex = exact(p, sig, &ts);
    let peak = ex.iter().map(|r| r.0.abs().max(r.1.abs())).fold(0.0, f64::max);
    let err: Vec<f64> = ex.iter().zip(&got).map(|(r, o)| (o.0 - r.0).abs().max((o.1 - r.1).abs()) / peak).collect();
    if std::env::var("KINK_DEBUG").is_ok() {
        for i in 1..=12 {
            println!("  n = {i}: F1 err {:.2e} F2 err {:.2e}", (got[i].0 - ex[i].0).abs() / peak, (got[i].1 - ex[i].1).abs() / peak);
        }
    }
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0, f64::max);
    Errors {
        first: max(&mut err[..=10].iter().copied()),
        all: max(&mut err.iter().copied()),
        late: max(&mut ts.iter().zip(&err).filter(|(t, _)| **t >= kink + 1e-3).map(|(_, e)| *e)),
    }
}

#[test]
fn startup_probe() {
    let s = Settings::default();
    let h = s.max_step;
    let a: f64 = std::env::var("PROBE_ALPHA").ok().and_then(|v| v.parse().ok()).unwrap_or(0.5);
    let tc: f64 = std::env::var("PROBE_T").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    let c: f64 = std::env::var("PROBE_C").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    let p = Params { alpha1: a, alpha2: a, c1: 2.4e5 * c, c2: 1.6e5 * c, ..Params::default() };
    let start = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, tc))] };
    let e0 = run(&p, &s, &start, h, 0.002, 0.0);
    println!("probe alpha {a} T {tc}: first 10 {:.2e} all {:.2e}", e0.first, e0.all);
}

#[test]
fn every_order_with_kinks_at_the_start_and_at_5_ms() {
    let s = Settings::default();
    let h = s.max_step;
    for &(a1, a2) in &[(0.02, 0.02), (0.15, 0.15), (0.3, 0.3), (0.5, 0.5), (0.6, 0.85), (0.65, 0.65), (0.8, 0.8), (0.9, 0.9), (0.95, 0.95)] {
        let p = Params { alpha1: a1, alpha2: a2, ..Params::default() };
        let start = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 1e-3))] };
        let mid = Signal { parts: vec![(0.0, Excitation::step_like(0.0, 1e-3, 2e-3)), (5e-3, Excitation::step_like(0.0, 0.5e-3, 1e-3))] };
        let e0 = run(&p, &s, &start, h, 0.02, 0.0);
        let e1 = run(&p, &s, &mid, h, 0.02, 5e-3);
        println!(
            "alpha {a1}/{a2}: substeps {}; kink at t0: first 10 {:.2e}, all {:.2e}, >= 1 ms {:.2e}; kink at 5 ms: all {:.2e}, >= 6 ms {:.2e}",
            s.substeps(&p), e0.first, e0.all, e0.late, e1.all, e1.late
        );
    }
}
