use fractional_isolator::reference::{exact_responses, Excitation, ExpTerm};
use fractional_isolator::stepper::*;
use fractional_isolator::Params;
use num_complex::Complex64;
fn main() {
    let p = Params::default();
    let xx = 1e-3; let tt = 2e-3;
    // (1 - e^{-t/T})^4 = sum_k binom(4,k) (-1)^k e^{-k t/T}
    let b = [1.0, -4.0, 6.0, -4.0, 1.0];
    let smooth = Excitation { x0: 0.0, terms: (0..5).map(|k| ExpTerm { amp: Complex64::new(xx * b[k], 0.0), rate: Complex64::new(-(k as f64) / tt, 0.0) }).collect() };
    let kink = Excitation::step_like(0.0, xx, tt);
    for (name, x1) in [("smooth start", smooth), ("kink start", kink)] {
        for &h in &[4e-5, 2e-5, 1e-5, 5e-6] {
            let s = Settings { max_step: h, ..Settings::default() };
            let mut iso = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
            let n = (0.02 / h).round() as usize;
            let ts: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
            let ex = exact_responses(&p, &x1, &Excitation::constant(0.0), &ts).unwrap();
            let mut e = 0.0f64; let mut tmax = 0.0;
            let mut ey = 0.0f64;
            for i in 0..n {
                let (ta, tb) = (ts[i], ts[i + 1]);
                let x = x1.value(ta);
                let o = iso.step_to(tb, &Input { x: [x, 0.0], dx: [(x1.value(tb) - x) / h, 0.0], ddx: [0.0; 2] }).unwrap();
                let d = (o.f2 - ex[i + 1].f2).abs();
                if d > e { e = d; tmax = tb; }
                ey = ey.max((o.y - ex[i+1].y).abs());
            }
            println!("{name}: h={h:e} max|dF2|/k0X = {:.3e} at t={tmax:.2e}, max|dy|/X = {:.3e}", e / (p.k0() * xx), ey / xx);
        }
    }
}
