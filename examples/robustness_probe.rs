//! Accuracy of the stepper vs the exact reference over a spread of parameter sets
//! (`cargo run --release --example robustness_probe`).
use fractional_isolator::reference::{exact_responses, Excitation};
use fractional_isolator::stepper::{Input, Isolator, Settings};
use fractional_isolator::Params;
fn main() {
    let d = Params::default();
    let sets = [
        ("default", d),
        ("alpha 0.02", Params { alpha1: 0.02, alpha2: 0.02, ..d }),
        ("alpha 0.6/0.9", Params { alpha1: 0.6, alpha2: 0.9, c1: 2e4, c2: 1e4, ..d }),
        ("alpha 0.6/0.6", Params { alpha1: 0.6, alpha2: 0.6, c1: 2e4, c2: 1e4, ..d }),
        ("alpha 0.9/0.9", Params { alpha1: 0.9, alpha2: 0.9, c1: 2e4, c2: 1e4, ..d }),
        ("alpha 0.3/0.3 c2e4", Params { alpha1: 0.3, alpha2: 0.3, c1: 2e4, c2: 1e4, ..d }),
        ("alpha 0.45", Params { alpha1: 0.45, alpha2: 0.45, c1: 2e4, c2: 1e4, ..d }),
        ("c = 0 (undamped)", Params { c1: 0.0, c2: 0.0, ..d }),
        ("heavily damped", Params { c1: 5e6, c2: 5e6, alpha1: 0.5, alpha2: 0.5, ..d }),
        ("light mass", Params { m: 0.01, ..d }),
    ];
    let x1 = Excitation::step_like(0.0, 1e-3, 2e-3);
    let x2 = Excitation::sine(0.0, 0.1e-3, 200.0, 0.0);
    for (name, p) in sets {
        let s = Settings::default();
        let mut iso = match Isolator::new(&p, &s, 0.0, 0.0, 0.0) {
            Ok(i) => i,
            Err(e) => {
                println!("{name:<20} rejected: {e}");
                continue;
            }
        };
        let h = s.max_step;
        let n = 4000;
        let ts: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
        let ex = exact_responses(&p, &x1, &x2, &ts).unwrap();
        let mut e: f64 = 0.0;
        let mut m: f64 = 0.0;
        let mut tw = 0.0;
        for i in 0..n {
            let (ta, tb) = (ts[i], ts[i + 1]);
            let x = [x1.value(ta), x2.value(ta)];
            let dx = [(x1.value(tb) - x[0]) / h, (x2.value(tb) - x[1]) / h];
            let o = iso.step_to(tb, &Input { x, dx, ddx: [0.0; 2] }).unwrap();
            let d = (o.f1 - ex[i + 1].f1).abs().max((o.f2 - ex[i + 1].f2).abs());
            if d > e {
                e = d;
                tw = tb;
            }
            m = m.max(ex[i + 1].f1.abs().max(ex[i + 1].f2.abs()));
        }
        println!("{name:<20} max|F - exact|/max|F| over 40 ms: {:.2e} at t = {tw:.2e}", e / m);
    }
}
