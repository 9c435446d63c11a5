//! Benchmark of the time stepper (prints figures; not a timed test).
//! `cargo bench --bench stepper` ; `-- --quick` for a short run.
//! Reports ns per internal step at 1e4, 1e6 and 1e7 steps, bytes of state per instance, the
//! real-time factor at default settings, and the cost of the full-memory mode.
use fractional_isolator::stepper::{Input, Isolator, Memory, Settings};
use fractional_isolator::Params;
use std::hint::black_box;
use std::time::Instant;

fn run(steps: u64, settings: &Settings, comm: f64) -> (f64, f64) {
    let p = Params::default();
    let mut iso = Isolator::new(&p, settings, 0.0, 0.0, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let n_comm = (steps as f64 * settings.max_step / comm).round() as u64;
    let t0 = Instant::now();
    let mut acc = 0.0;
    // the 550 Hz input by a rotation recurrence (cheap, so the figure is the stepper's cost)
    let (cr, sr) = ((w * comm).cos(), (w * comm).sin());
    let (mut sn, mut cs) = (0.0_f64, 1.0_f64);
    for i in 0..n_comm {
        let inp = Input { x: [2e-4 * sn, 0.0], dx: [2e-4 * w * cs, 0.0], ddx: [0.0; 2] };
        (sn, cs) = (sn * cr + cs * sr, cs * cr - sn * sr);
        // absolute communication points, as a master computes them (t0 + k H)
        acc += iso.step_to((i + 1) as f64 * comm, black_box(&inp)).unwrap().f2;
    }
    black_box(acc);
    let secs = t0.elapsed().as_secs_f64();
    (secs * 1e9 / iso.internal_steps() as f64, iso.internal_steps() as f64 * settings.max_step / secs)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let s = Settings::default();
    let p = Params::default();
    let iso = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
    println!("default settings: max_step = {:e} s, far-history modes per element = {:?}, horizon = {:e} steps", s.max_step, iso.modes(), s.horizon_steps);
    println!("state per instance: {} bytes (compressed memory, tables included)", iso.state_bytes());
    let sizes: &[u64] = if quick { &[10_000, 100_000] } else { &[10_000, 1_000_000, 10_000_000] };
    println!("(each figure: the fastest of several repetitions, so that other load on the machine does not enter)");
    let mut first = None;
    for &n in sizes {
        let reps = if n >= 10_000_000 { 3 } else if n >= 1_000_000 { 5 } else { 50 };
        let (ns, rtf) = (0..reps).map(|_| run(n, &s, s.max_step)).fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
        let f = *first.get_or_insert(ns);
        println!("{n:>9} internal steps: {ns:7.1} ns/step  ({:.2} M steps/s)  real-time factor {rtf:7.1}  ratio to 1e4: {:.2}", 1e3 / ns, ns / f);
    }
    let (ns, rtf) = run(if quick { 10_000 } else { 1_000_000 }, &s, 1e-4);
    println!("communication step 1e-4 s (10 internal steps per call): {ns:.1} ns/step, real-time factor {rtf:.1}");
    let full = Settings { memory: Memory::Full, ..s };
    for &n in &[10_000u64, 100_000] {
        let (ns, _) = run(n, &full, full.max_step);
        println!("full memory, {n} steps: {ns:.1} ns/step (O(n) per step, verification only)");
    }
}
