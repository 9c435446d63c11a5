//! The time stepper against the exact reference (residues + branch cut, src/reference.rs,
//! itself checked against mpmath in tests/reference.rs).
//!
//! Error measure: max |F - exact| / max |F exact| over the run, for F1 and F2 separately.
//! Inputs are given as a master with a table at the communication points gives them: the
//! value at the start of each communication step and the slope to the next point.

use fractional_isolator::reference::{accuracy_cases, exact_responses, Case};
use fractional_isolator::stepper::{Input, Isolator, Memory, Outputs, Settings};

/// Runs a case with communication points `t_k` (first 0) and returns the outputs there.
fn simulate(case: &Case, settings: &Settings, times: &[f64]) -> Vec<Outputs> {
    simulate_with(case, settings, times, Slope::Secant)
}

/// How the master gives the input derivative over a communication step.
#[derive(Clone, Copy, PartialEq)]
enum Slope {
    /// the slope to the next table point (fmpy with a table at the communication points)
    Secant,
    /// the exact derivative at the start of the step (fmpy with a fine table, where the
    /// derivative is that of the segment at the node): the input is continued along it and
    /// corrected by the next communication point's value
    Exact,
}

fn simulate_with(case: &Case, settings: &Settings, times: &[f64], slope: Slope) -> Vec<Outputs> {
    let (x1, x2) = (&case.x1, &case.x2);
    let mut iso = Isolator::new(&case.params, settings, 0.0, x1.value(0.0), x2.value(0.0)).unwrap();
    let mut out = vec![iso.outputs()];
    for w in times.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        let x = [x1.value(ta), x2.value(ta)];
        let dx = match slope {
            Slope::Secant => [(x1.value(tb) - x[0]) / (tb - ta), (x2.value(tb) - x[1]) / (tb - ta)],
            Slope::Exact => [x1.derivative(ta), x2.derivative(ta)],
        };
        out.push(iso.step_to(tb, &Input { x, dx, ddx: [0.0; 2] }).unwrap());
    }
    out
}

fn regular(t_end: f64, h: f64) -> Vec<f64> {
    let n = (t_end / h).round() as usize;
    (0..=n).map(|i| i as f64 * h).collect()
}

/// (error of F1, error of F2) relative to max |F exact| over the run.
fn errors(case: &Case, times: &[f64], got: &[Outputs]) -> (f64, f64) {
    let ex = exact_responses(&case.params, &case.x1, &case.x2, times).unwrap();
    let m1 = ex.iter().map(|r| r.f1.abs()).fold(0.0, f64::max);
    let m2 = ex.iter().map(|r| r.f2.abs()).fold(0.0, f64::max);
    let e1 = ex.iter().zip(got).map(|(r, o)| (o.f1 - r.f1).abs()).fold(0.0, f64::max);
    let e2 = ex.iter().zip(got).map(|(r, o)| (o.f2 - r.f2).abs()).fold(0.0, f64::max);
    (e1 / m1, e2 / m2)
}

/// Measured today per case: (F1, F2) with secant slopes, (F1, F2) with exact derivatives.
/// The tests assert 3x of these.
const MEASURED: [(&str, [f64; 4]); 4] = [
    ("step_like", [1.16e-6, 3.29e-8, 3.94e-5, 4.90e-8]),
    ("resonant_sine", [7.08e-8, 6.98e-8, 7.79e-5, 6.50e-8]),
    ("nondefault_both_sleeves", [3.34e-5, 1.04e-7, 3.05e-4, 5.62e-5]),
    ("preloaded_sine", [4.48e-9, 3.44e-9, 1.22e-5, 3.98e-9]),
];

fn measured(name: &str) -> [f64; 4] {
    MEASURED.iter().find(|(n, _)| *n == name).map(|(_, m)| *m).unwrap()
}

#[test]
fn default_settings_error_on_the_four_cases_within_3x_of_today() {
    let s = Settings::default();
    for case in accuracy_cases() {
        let m = measured(&case.name);
        let times = regular(case.t_end, s.max_step);
        let got = simulate(&case, &s, &times);
        let (e1, e2) = errors(&case, &times, &got);
        println!("{:<26} h = {:e}: F1 error {e1:.3e}, F2 error {e2:.3e} (secant slopes)", case.name, s.max_step);
        assert!(e1 <= 3.0 * m[0] && e2 <= 3.0 * m[1], "{}: {e1:e} {e2:e}", case.name);
        let got = simulate_with(&case, &s, &times, Slope::Exact);
        let (e1, e2) = errors(&case, &times, &got);
        println!("{:<26} h = {:e}: F1 error {e1:.3e}, F2 error {e2:.3e} (exact derivatives)", case.name, s.max_step);
        // here the outputs at each communication point see the input continued along its
        // derivative, off by H^2 x''/2, through the direct feedthrough (k + c h^-a omega_0);
        // the state itself is re-solved with the master's next value, so nothing accumulates
        assert!(e1 <= 3.0 * m[2] && e2 <= 3.0 * m[3], "{}: {e1:e} {e2:e}", case.name);
    }
}

#[test]
fn observed_order_on_a_halving_sequence_is_each_cases_own() {
    // measured today on h = 4e-5, 2e-5, 1e-5: 4 where the solution is smooth, 2 where the
    // start at t0 limits it (step-like inputs); asserted to within 0.15 of today's
    let orders_today: [(&str, [f64; 2]); 4] = [
        // (2.10, 1.98 before the kink tables of the stepper took the start-up error out: the
        // errors are smaller at every h, 1.55e-5 / 4.20e-6 / 1.16e-6, and what is left is the
        // secant slopes' own second order)
        ("step_like", [1.89, 1.86]),
        ("resonant_sine", [4.02, 3.83]),
        // (1.91, 1.82 before the kink tables; the error at 1e-5 s went from 3.80e-5 to 3.34e-5)
        ("nondefault_both_sleeves", [1.71, 1.70]),
        // (2.86, 2.81 before the kink tables; the error at 1e-5 s went from 2.6e-8 to 4.5e-9,
        // near the floor of the compressed memory)
        ("preloaded_sine", [2.41, 1.80]),
    ];
    for case in accuracy_cases() {
        let today = orders_today.iter().find(|(n, _)| *n == case.name).unwrap().1;
        let mut prev: Option<f64> = None;
        let mut orders = vec![];
        for &h in &[4e-5, 2e-5, 1e-5] {
            let s = Settings { max_step: h, ..Settings::default() };
            let times = regular(case.t_end, h);
            let (e1, e2) = errors(&case, &times, &simulate(&case, &s, &times));
            let e = e1.max(e2);
            if let Some(p) = prev {
                orders.push((p / e).log2());
            }
            println!("{:<26} h = {h:e}: error {e:.3e}", case.name);
            prev = Some(e);
        }
        println!("{:<26} observed orders {orders:?}", case.name);
        assert!(orders.iter().zip(today).all(|(o, t)| *o >= t - 0.15), "{}: {orders:?} against {today:?}", case.name);
    }
}

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn irregular_communication_steps_match_regular_ones() {
    // Each regular communication interval (H = max_step) is cut into 1..3 irregular steps; the
    // master gives the same straight-line input over the whole interval (value on the line at
    // each sub-point, same slope), so the input function is the regular run's. The results at
    // the shared points must agree to rounding, and every irregular point (dense output)
    // must be as accurate as the regular run.
    let s = Settings::default();
    let h = s.max_step;
    for case in accuracy_cases() {
        let (x1, x2) = (&case.x1, &case.x2);
        let reg = regular(case.t_end, h);
        let reg_out = simulate(&case, &s, &reg);
        let mut iso = Isolator::new(&case.params, &s, 0.0, x1.value(0.0), x2.value(0.0)).unwrap();
        let mut rng = Lcg(99);
        let (mut times, mut outs) = (vec![0.0], vec![iso.outputs()]);
        let mut shared_diff: f64 = 0.0;
        let fmax = reg_out.iter().map(|o| o.f1.abs().max(o.f2.abs())).fold(0.0, f64::max);
        for (k, w) in reg.windows(2).enumerate() {
            let (ta, tb) = (w[0], w[1]);
            let xa = [x1.value(ta), x2.value(ta)];
            let dx = [(x1.value(tb) - xa[0]) / (tb - ta), (x2.value(tb) - xa[1]) / (tb - ta)];
            let cuts = (rng.next() * 3.0) as usize;
            let mut pts: Vec<f64> = (0..cuts).map(|_| ta + (tb - ta) * (0.05 + 0.9 * rng.next())).collect();
            pts.sort_by(f64::total_cmp);
            pts.push(tb);
            for &t in &pts {
                let tc = iso.time();
                let x = [xa[0] + dx[0] * (tc - ta), xa[1] + dx[1] * (tc - ta)];
                let o = iso.step_to(t, &Input { x, dx, ddx: [0.0; 2] }).unwrap();
                times.push(t);
                outs.push(o);
            }
            let o = outs.last().unwrap();
            let r = &reg_out[k + 1];
            shared_diff = shared_diff.max((o.f1 - r.f1).abs().max((o.f2 - r.f2).abs()) / fmax);
        }
        let (e1, e2) = errors(&case, &times, &outs);
        let ex = exact_responses(&case.params, x1, x2, &times).unwrap();
        let worst = times.iter().zip(&outs).zip(&ex).map(|((t, o), r)| ((o.f1 - r.f1).abs(), *t)).fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        println!("  worst F1 at t = {:.3e} ({:.3e} N)", worst.1, worst.0);
        println!(
            "{:<26} {} irregular points: vs regular at shared points {shared_diff:.2e}; vs exact F1 {e1:.3e}, F2 {e2:.3e}",
            case.name,
            times.len()
        );
        assert!(shared_diff <= 1e-12, "{}: {shared_diff:e}", case.name);
        // measured today (F1, F2 vs exact): 3.71e-6/6.69e-7, 6.83e-7/2.76e-7, 3.80e-5/3.07e-6, 2.35e-7/1.36e-7
        let today = [("step_like", [3.71e-6, 6.69e-7]), ("resonant_sine", [6.83e-7, 2.76e-7]), ("nondefault_both_sleeves", [3.80e-5, 3.07e-6]), ("preloaded_sine", [2.35e-7, 1.36e-7])];
        let m = today.iter().find(|(n, _)| *n == case.name).unwrap().1;
        assert!(e1 <= 3.0 * m[0] && e2 <= 3.0 * m[1], "{}: {e1:e} {e2:e}", case.name);
    }
}

#[test]
fn random_communication_steps_with_secant_inputs() {
    // Communication steps of 0.3..2.7 max_step, the input a table at those points (value and
    // slope to the next point, as fmpy gives it). The error now includes the master's linear
    // input representation, ~ (omega H)^2/8 of the input at 550 Hz for H = 2.7e-5 s.
    let s = Settings::default();
    for case in accuracy_cases() {
        let mut rng = Lcg(12345);
        let mut times = vec![0.0];
        while *times.last().unwrap() < case.t_end {
            let t = (times.last().unwrap() + s.max_step * (0.3 + 2.4 * rng.next())).min(case.t_end);
            times.push(t);
        }
        let got = simulate(&case, &s, &times);
        let (e1, e2) = errors(&case, &times, &got);
        println!("{:<26} random steps ({} points): F1 error {e1:.3e}, F2 error {e2:.3e}", case.name, times.len());
        let today = [("step_like", [2.56e-5, 1.21e-5]), ("resonant_sine", [3.80e-4, 3.65e-4]), ("nondefault_both_sleeves", [2.11e-4, 5.13e-5]), ("preloaded_sine", [1.02e-5, 3.81e-6])];
        let m = today.iter().find(|(n, _)| *n == case.name).unwrap().1;
        assert!(e1 <= 3.0 * m[0] && e2 <= 3.0 * m[1], "{}: {e1:e} {e2:e}", case.name);
    }
}

#[test]
fn compressed_memory_matches_full_memory_over_1e5_steps() {
    let case = &accuracy_cases()[0];
    let s = Settings::default();
    let full = Settings { memory: Memory::Full, ..s };
    let times = regular(1.0, s.max_step); // 1e5 internal steps
    let a = simulate(case, &s, &times);
    let b = simulate(case, &full, &times);
    let m = b.iter().map(|o| o.f1.abs().max(o.f2.abs())).fold(0.0, f64::max);
    let d = a.iter().zip(&b).map(|(x, y)| (x.f1 - y.f1).abs().max((x.f2 - y.f2).abs())).fold(0.0, f64::max);
    println!("compressed vs full memory over {} steps: {:.3e} relative", times.len() - 1, d / m);
    // measured 7.0e-12
    assert!(d / m <= 3e-11, "{}", d / m);
}

#[test]
fn deterministic_and_state_is_a_plain_value() {
    let case = &accuracy_cases()[1];
    let s = Settings::default();
    let times = regular(0.01, 1e-5);
    let a = simulate(case, &s, &times);
    let b = simulate(case, &s, &times);
    assert!(a.iter().zip(&b).all(|(x, y)| x.f1.to_bits() == y.f1.to_bits() && x.f2.to_bits() == y.f2.to_bits()));
    // pause at mid-time, serialize, restore, resume: bit-identical
    let mut iso = Isolator::new(&case.params, &s, 0.0, 0.0, 0.0).unwrap();
    let inp = |t: f64| Input { x: [case.x1.value(t), 0.0], dx: [case.x1.derivative(t), 0.0], ddx: [0.0; 2] };
    for k in 0..500 {
        iso.step_to((k + 1) as f64 * 1.3e-5, &inp(k as f64 * 1.3e-5)).unwrap();
    }
    let bytes = bincode::serialize(&iso).unwrap();
    let mut restored: Isolator = bincode::deserialize(&bytes).unwrap();
    let mut cloned = iso.clone();
    for k in 500..1000 {
        let t = (k + 1) as f64 * 1.3e-5;
        let o1 = iso.step_to(t, &inp(k as f64 * 1.3e-5)).unwrap();
        let o2 = restored.step_to(t, &inp(k as f64 * 1.3e-5)).unwrap();
        let o3 = cloned.step_to(t, &inp(k as f64 * 1.3e-5)).unwrap();
        assert_eq!(o1.f1.to_bits(), o2.f1.to_bits());
        assert_eq!(o1.f2.to_bits(), o3.f2.to_bits());
    }
}

