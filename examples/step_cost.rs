//! Instruction-count probe: `valgrind --tool=callgrind target/release/examples/step_cost N`
//! [PER] steps the default bushing N internal steps (550 Hz input, PER internal steps per
//! communication step, default 1).
use fractional_isolator::stepper::{Input, Isolator, Settings};
use fractional_isolator::Params;
fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200_000);
    // internal steps per communication step (default 1)
    let per: u64 = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(1);
    let s = Settings::default();
    let mut iso = Isolator::new(&Params::default(), &s, 0.0, 0.0, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let hc = s.max_step * per as f64;
    let (cr, sr) = ((w * hc).cos(), (w * hc).sin());
    let (mut sn, mut cs) = (0.0_f64, 1.0_f64);
    let mut acc = 0.0;
    for i in 0..n / per {
        let inp = Input { x: [2e-4 * sn, 0.0], dx: [2e-4 * w * cs, 0.0], ddx: [0.0; 2] };
        (sn, cs) = (sn * cr + cs * sr, cs * cr - sn * sr);
        acc += iso.step_to((i + 1) as f64 * hc, &inp).unwrap().f2;
    }
    println!("{} steps, modes {:?}, checksum {acc:e}", iso.internal_steps(), iso.modes());
}
