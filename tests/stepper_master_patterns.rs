//! What a master's communication pattern does to the stepper's accuracy (issue: "exact
//! wherever the master puts its points"): points that differ from grid nodes by rounding,
//! sub-steps with order-1 and order-2 input derivatives. Every figure against the exact
//! reference (src/reference.rs, residues + branch cut), max |F - exact| / max |F exact| over
//! F1 and F2 at every communication point.

use fractional_isolator::reference::{accuracy_cases, exact_responses, Case};
use fractional_isolator::stepper::{Input, Isolator, Settings};

mod common;
use common::Rng;

/// Input samples a master sends at time `t`: value, first and (optionally) second derivative.
fn sample(case: &Case, t: f64, order: usize) -> Input {
    let (x1, x2) = (&case.x1, &case.x2);
    let dd = |e: &fractional_isolator::reference::Excitation| {
        // one-sided (the input is constant before t = 0), second order
        let d = 1e-7;
        (-3.0 * e.derivative(t) + 4.0 * e.derivative(t + d) - e.derivative(t + 2.0 * d)) / (2.0 * d)
    };
    Input {
        x: [x1.value(t), x2.value(t)],
        dx: if order >= 1 { [x1.derivative(t), x2.derivative(t)] } else { [0.0; 2] },
        ddx: if order >= 2 { [dd(x1), dd(x2)] } else { [0.0; 2] },
    }
}

/// Runs `case` through the communication points `pts` (absolute times, first = start time
/// `t0`; the case's own time is `t - t0`), the master sending samples of order `order` at each
/// point and the current sample (value and slope) again before reading the outputs
/// (fmi2SetReal, fmi2SetRealInputDerivatives; fmi2GetReal).
/// Returns the error against the exact reference and the internal steps taken.
fn run(case: &Case, s: &Settings, pts: &[f64], order: usize) -> (f64, u64) {
    let t0 = pts[0];
    let inp0 = sample(case, 0.0, order);
    let mut iso = Isolator::new(&case.params, s, t0, inp0.x[0], inp0.x[1]).unwrap();
    let mut outs = vec![iso.outputs()];
    for w in pts.windows(2) {
        let inp = sample(case, w[0] - t0, order);
        iso.step_to(w[1], &inp).unwrap();
        let now = sample(case, w[1] - t0, order);
        outs.push(iso.outputs_with_slopes(now.x, now.dx.map(Some)));
    }
    let rel: Vec<f64> = pts.iter().map(|t| t - t0).collect();
    let ex = exact_responses(&case.params, &case.x1, &case.x2, &rel).unwrap();
    let m = ex.iter().map(|r| r.f1.abs().max(r.f2.abs())).fold(0.0, f64::max);
    let e = ex.iter().zip(&outs).map(|(r, o)| (o.f1 - r.f1).abs().max((o.f2 - r.f2).abs())).fold(0.0, f64::max);
    (e / m, iso.internal_steps())
}

fn regular(t0: f64, t_end: f64, h: f64) -> Vec<f64> {
    let n = (t_end / h).round() as usize;
    (0..=n).map(|i| t0 + i as f64 * h).collect()
}

/// Point 1: the grid does not depend on the rounding of the points. Each pattern must give
/// the error of the regular run within 2x and exactly its number of internal steps.
#[test]
fn rounded_points_keep_the_regular_grid_and_accuracy() {
    let s = Settings::default();
    let h = s.max_step;
    for case in accuracy_cases().into_iter().take(2) {
        let reg = regular(0.0, case.t_end, h);
        let (e_reg, n_reg) = run(&case, &s, &reg, 1);
        let n = reg.len() - 1;
        let mut patterns: Vec<(&str, Vec<f64>)> = vec![];
        let mut p = reg.clone();
        p[1] += 2e-17;
        patterns.push(("first step 2e-17 s longer", p));
        patterns.push(("all points shifted by 5e-12 s", reg.iter().enumerate().map(|(i, t)| if i == 0 { *t } else { t + 5e-12 }).collect()));
        let mut acc = vec![0.0];
        for _ in 0..n {
            let t = acc.last().unwrap() + h;
            acc.push(t);
        }
        patterns.push(("t += h accumulated", acc));
        let mut rng = Rng(7);
        patterns.push((
            "jitter 1e-13 relative",
            reg.iter().enumerate().map(|(i, t)| if i == 0 { *t } else { t * (1.0 + 1e-13 * (2.0 * rng.unit() - 1.0)) }).collect(),
        ));
        patterns.push(("start time 1000 s, t0 + n h", regular(1000.0, case.t_end, h)));
        let mut acc = vec![1000.0];
        for _ in 0..n {
            let t = acc.last().unwrap() + h;
            acc.push(t);
        }
        patterns.push(("start time 1000 s, t += h", acc));
        println!("{:<14} regular: error {e_reg:.3e}, {n_reg} internal steps", case.name);
        for (what, pts) in &patterns {
            let (e, steps) = run(&case, &s, pts, 1);
            println!("{:<14} {what:<32}: error {e:.3e}, {steps} internal steps", case.name);
            assert_eq!(steps, n_reg, "{}: {what}", case.name);
            assert!(e <= 2.0 * e_reg, "{}: {what}: {e:e} vs regular {e_reg:e}", case.name);
        }
    }
}

/// Point 2: sub-steps (communication step H > max_step) against one internal step per point
/// (max_step = H), order-1 and order-1+2 input derivatives. The input over a communication
/// step is the Taylor polynomial of the master's sample at its start plus `e s^q` through the
/// master's value at its end (`Isolator::interval_response`).
#[test]
fn substeps_lose_nothing_against_one_step_per_point() {
    // (case, H, order) -> measured (max_step 1e-5, max_step = H); asserted: the sub-stepped run
    // at most the one-step run and at most 3x today's value. The outputs are read after the
    // master's sample at the point (value and slope: the slope completes the input model of
    // the step just done). Before the end-slope term of the input model (the end value only):
    // 4.97e-6 / 1.03e-7 step-like, 5.89e-4 / 3.03e-5 550 Hz at H = 1e-4 (order 1 / 1+2);
    // before the interval correction: 5.1e-4 / 1.0e-2 (order 1). Before the kink tables of the
    // curvature and the third derivative (`kink_tables.rs`), step-like: 7.5e-8 / 6.2e-5 at
    // H = 1e-4 (order 1), 1.6e-5 / 8.7e-4 at H = 1e-3 (order 1+2).
    let table: [(usize, f64, usize, f64, f64); 8] = [
        (0, 1e-4, 1, 2.36e-8, 5.86e-6),
        (0, 1e-4, 2, 1.97e-8, 5.87e-6),
        (0, 1e-3, 1, 2.87e-4, 2.87e-4),
        // H = 1e-3 s, half the input's time constant: the first point's error is the samples'
        // own (1.6e-5 sub-stepped against 1.4e-5 in one step): the sub-stepped run is the exact
        // response to the samples' quartic interpolant, which is 1.6e-5 off the true one
        // (`substepped_first_step_is_the_exact_response_to_the_samples_interpolant`); only
        // today's values are guarded
        (0, 1e-3, 2, 1.61e-5, 1.37e-5),
        (1, 1e-4, 1, 2.06e-5, 8.63e-4),
        (1, 1e-4, 2, 7.75e-7, 8.63e-4),
        // 550 Hz at H = 1e-3: 1.8 points per period, beyond what samples can carry (both runs
        // are off by 5-19 % of the peak): only today's value is guarded
        (1, 1e-3, 1, 1.42e-1, 1.91e-1),
        (1, 1e-3, 2, 5.39e-2, 8.72e-2),
    ];
    let cases = accuracy_cases();
    for &(ci, hc, order, m_sub, m_one) in &table {
        let case = &cases[ci];
        let pts = regular(0.0, case.t_end, hc);
        let (e_sub, n_sub) = run(case, &Settings::default(), &pts, order);
        let (e_one, n_one) = run(case, &Settings { max_step: hc, ..Settings::default() }, &pts, order);
        println!(
            "{:<14} H = {hc:e}, order {order}: max_step 1e-5: {e_sub:.3e} ({n_sub} steps); max_step = H: {e_one:.3e} ({n_one} steps)",
            case.name
        );
        assert!(e_sub <= 3.0 * m_sub && e_one <= 3.0 * m_one, "{}: {e_sub:e} {e_one:e}", case.name);
        if !(hc == 1e-3 && (ci == 1 || order == 2)) {
            assert!(e_sub <= e_one, "{} H = {hc}: sub-stepping lost accuracy: {e_sub:e} > {e_one:e}", case.name);
        }
    }
}

/// What sub-stepping gives at the end of a communication step: the exact response to the
/// input model through the master's samples (order 1 + 2: the quartic through x, x', x'' at
/// the start and x, x' at the end), here over the first step after the kink at t0 with H =
/// 1e-3 s on the step-like input (time constant 2 ms). Its distance to the true response is
/// the interpolant's (what the samples carry); the one-step run is off the interpolant's
/// response by the scheme's error at h = H and lands elsewhere.
#[test]
fn substepped_first_step_is_the_exact_response_to_the_samples_interpolant() {
    use fractional_isolator::ramp_response::RampResponse;
    let case = &accuracy_cases()[0];
    let p = &case.params;
    let x = &case.x1;
    let hc = 1e-3;
    // x(t) = A (1 - e^{-t/T}): x'(0), and x''(0) = -x'(0)/T with T from x'(H)/x'(0) = e^{-H/T}
    let d0 = x.derivative(0.0);
    let tc = -hc / (x.derivative(hc) / d0).ln();
    let dd0 = -d0 / tc;
    let (xb, db) = (x.value(hc), x.derivative(hc));
    // the quartic model: d0 t + dd0 t^2/2 + e s^3 + g H (s^4 - s^3) = sum_k c_k t^k / k!
    let e = xb - (d0 * hc + dd0 * hc * hc / 2.0);
    let g = db - (d0 + dd0 * hc + 3.0 * e / hc);
    let c = [d0, dd0, 6.0 * (e / hc.powi(3) - g / (hc * hc)), 24.0 * g / hc.powi(3)];
    let mut model = [0.0; 2];
    for (k, ck) in c.iter().enumerate() {
        let f = RampResponse::power(p, k as i32 + 1).unwrap().forces(0, hc);
        model[0] += ck * f[0];
        model[1] += ck * f[1];
    }
    let ts: Vec<f64> = (0..=60).map(|i| i as f64 * hc).collect();
    let ex = exact_responses(p, &case.x1, &case.x2, &ts).unwrap();
    let peak = ex.iter().map(|r| r.f1.abs().max(r.f2.abs())).fold(0.0, f64::max);
    let dist = |f: [f64; 2], r: [f64; 2]| (f[0] - r[0]).abs().max((f[1] - r[1]).abs()) / peak;
    let truth = [ex[1].f1, ex[1].f2];
    let mut got = vec![];
    for max_step in [1e-5, hc] {
        let mut iso = Isolator::new(p, &Settings { max_step, ..Settings::default() }, 0.0, 0.0, 0.0).unwrap();
        iso.step_to(hc, &Input { x: [0.0; 2], dx: [d0, 0.0], ddx: [dd0, 0.0] }).unwrap();
        let o = iso.outputs_with_slopes([xb, 0.0], [Some(db), Some(0.0)]);
        got.push(([o.f1, o.f2], max_step));
    }
    for (f, ms) in &got {
        println!("max_step {ms:e}: {:.2e} of the peak from the exact response to the interpolant, {:.2e} from the true one", dist(*f, model), dist(*f, truth));
    }
    println!("the interpolant's exact response against the true one: {:.2e}", dist(model, truth));
    // measured 4.6e-12 (sub-stepped), 4.3e-6 (one step), 1.6e-5 (the interpolant)
    assert!(dist(got[0].0, model) <= 4.6e-11, "{:e}", dist(got[0].0, model));
    assert!(dist(got[1].0, model) >= 1e-6 && dist(model, truth) >= 1e-5, "{:e} {:e}", dist(got[1].0, model), dist(model, truth));
}

/// The interval correction reaches into the far-history modes when a communication step
/// holds more levels than the exact recent window (H = 1e-3 s: 100 levels): compressed and
/// full memory agree.
#[test]
fn long_intervals_compressed_equals_full_memory() {
    use fractional_isolator::stepper::Memory;
    let case = &accuracy_cases()[0];
    let pts = regular(0.0, case.t_end, 1e-3);
    let s = Settings::default();
    let run_outs = |st: &Settings| {
        let mut iso = Isolator::new(&case.params, st, 0.0, 0.0, 0.0).unwrap();
        let mut v = vec![];
        for w in pts.windows(2) {
            iso.step_to(w[1], &sample(case, w[0], 1)).unwrap();
            v.push(iso.outputs_with(sample(case, w[1], 1).x));
        }
        v
    };
    let a = run_outs(&s);
    let b = run_outs(&Settings { memory: Memory::Full, ..s });
    let m = b.iter().map(|o| o.f1.abs().max(o.f2.abs())).fold(0.0, f64::max);
    let d = a.iter().zip(&b).map(|(x, y)| (x.f1 - y.f1).abs().max((x.f2 - y.f2).abs())).fold(0.0, f64::max) / m;
    println!("communication step 1e-3 s, compressed vs full memory: {d:.2e}");
    assert!(d <= 1e-9, "{d:e}");
}

/// A master that accumulates `t += h` for 1e6 steps (10 s) drifts by ~2e-11 |t| from the
/// grid: its points stay on the grid (one internal step per point, never dense output).
#[test]
fn accumulated_time_stays_on_the_grid_for_1e6_steps() {
    let s = Settings::default();
    let mut iso = Isolator::new(&fractional_isolator::params::Params::default(), &s, 0.0, 0.0, 0.0).unwrap();
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    for n in 1..=1_000_000u64 {
        t += s.max_step;
        worst = worst.max((t - n as f64 * s.max_step).abs());
        iso.step_to(t, &Input { x: [1e-4 * (n as f64 * 1e-3).sin(), 0.0], ..Input::default() }).unwrap();
        assert_eq!(iso.internal_steps(), n, "point {n} (t = {t}) left the grid");
    }
    println!("t += h over 1e6 steps: drift {:.2e} s = {:.2e} h", worst, worst / s.max_step);
}

/// Output derivatives (fmi2GetRealOutputDerivatives) at the end of sub-stepped communication
/// steps, against central differences of the exact reference (step-like x1, T = 2 ms, points
/// after 1 ms): the levels of the step before the last move with the master's value and slope
/// at its end, so they enter the differences moved. Before they did not: dF1/dt was off by
/// 0.42 of its peak at H = 1e-4 s (10 internal steps) and by 9.7x at alpha = 0.8 (4 sub-steps).
#[test]
fn output_derivatives_at_substepped_points_match_the_exact_reference() {
    use fractional_isolator::params::Params;
    use fractional_isolator::reference::Excitation;
    // (alpha, H, slope given at the point) -> measured (dF1/dt, d2F1/dt2) error of peak;
    // asserted at 3x
    let table: [(f64, f64, bool, [f64; 2]); 5] = [
        (0.15, 1e-5, true, [8.60e-6, 1.18e-3]),
        (0.15, 1e-4, true, [8.67e-6, 1.21e-3]),
        (0.15, 1e-4, false, [4.49e-4, 5.77e-3]),
        (0.8, 1e-5, true, [6.16e-6, 2.68e-3]),
        (0.8, 1e-5, false, [4.79e-3, 4.18e-1]),
    ];
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let zero = Excitation::constant(0.0);
    for &(a, hc, with_slope, m) in &table {
        let p = Params { alpha1: a, alpha2: a, ..Params::default() };
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let (mut worst, mut peak) = ([0.0f64; 2], [0.0f64; 2]);
        for k in 0..(0.01 / hc).round() as usize {
            let t = k as f64 * hc;
            iso.step_to(t + hc, &Input { x: [x1.value(t), 0.0], dx: [x1.derivative(t), 0.0], ddx: [0.0; 2] }).unwrap();
            let tb = t + hc;
            if tb < 1e-3 {
                continue;
            }
            let slope = if with_slope { [Some(x1.derivative(tb)), Some(0.0)] } else { [None; 2] };
            let d = iso.output_derivatives_with_slopes([x1.value(tb), 0.0], slope);
            let del = 1e-6;
            let e = exact_responses(&p, &x1, &zero, &[tb - del, tb, tb + del]).unwrap();
            let ex = [(e[2].f1 - e[0].f1) / (2.0 * del), (e[2].f1 - 2.0 * e[1].f1 + e[0].f1) / (del * del)];
            for (i, got) in [d[0].f1, d[1].f1].iter().enumerate() {
                worst[i] = worst[i].max((got - ex[i]).abs());
                peak[i] = peak[i].max(ex[i].abs());
            }
        }
        let err = [worst[0] / peak[0], worst[1] / peak[1]];
        println!("alpha {a}, H = {hc:e}, slope given {with_slope}: dF1/dt {:.2e}, d2F1/dt2 {:.2e} of peak", err[0], err[1]);
        assert!(err[0] <= 3.0 * m[0] && err[1] <= 3.0 * m[1], "{err:?} against {m:?}");
    }
}
