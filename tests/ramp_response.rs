//! The Talbot ramp response (src/ramp_response.rs, which the stepper's kink tables rest on)
//! against the independent residue + branch-cut oracle (src/reference.rs). The oracle takes
//! exponential inputs, so the ramp is `sinh(e t)/e` at e = 1 and 2 1/s combined to cancel the
//! `e^2 t^3/6` term (Richardson): what is left is the oracle's own rounding, amplified by the
//! cancellation of the two exponentials.

use fractional_isolator::params::Params;
use fractional_isolator::ramp_response::RampResponse;
use fractional_isolator::reference::{exact_responses, Excitation, ExpTerm};
use num_complex::Complex64;

fn sinh(e: f64) -> Excitation {
    let term = |amp: f64, rate: f64| ExpTerm { amp: Complex64::new(amp, 0.0), rate: Complex64::new(rate, 0.0) };
    Excitation { x0: 0.0, terms: vec![term(0.5 / e, e), term(-0.5 / e, -e)] }
}

#[test]
fn talbot_ramp_response_matches_the_oracle() {
    // (alpha1, alpha2, worst |difference| / (k0 * 1 mm) measured today over t = 1e-5 .. 1e-2 s
    // for both sleeves and both forces); asserted at 3x
    let cases = [
        (0.02, 0.02, 3.82e-9),
        (0.15, 0.15, 4.30e-9),
        (0.5, 0.5, 1.11e-8),
        (0.65, 0.65, 2.28e-8),
        (0.6, 0.85, 3.34e-8),
        (0.8, 0.8, 5.35e-8),
        (0.95, 0.95, 2.82e-7),
    ];
    let ts = [1e-5, 2e-5, 5e-5, 1e-4, 3e-4, 1e-3, 2e-3, 5e-3, 1e-2];
    let z = Excitation::constant(0.0);
    for (a1, a2, measured) in cases {
        let p = Params { alpha1: a1, alpha2: a2, ..Params::default() };
        let rr = RampResponse::new(&p).expect("poles");
        let mut worst = 0.0f64;
        for (j, (e1, e2)) in [((sinh(1.0), z.clone()), (sinh(2.0), z.clone())), ((z.clone(), sinh(1.0)), (z.clone(), sinh(2.0)))].into_iter().enumerate() {
            let r1 = exact_responses(&p, &e1.0, &e1.1, &ts).unwrap();
            let r2 = exact_responses(&p, &e2.0, &e2.1, &ts).unwrap();
            for (i, &t) in ts.iter().enumerate() {
                let got = rr.forces(j, t);
                let want = [(4.0 * r1[i].f1 - r2[i].f1) / 3.0, (4.0 * r1[i].f2 - r2[i].f2) / 3.0];
                for k in 0..2 {
                    worst = worst.max((got[k] - want[k]).abs() / (p.k0() * 1e-3));
                }
            }
        }
        println!("alpha {a1}/{a2}: Talbot vs oracle {worst:.2e} of k0 * 1 mm per m/s");
        assert!(worst <= 3.0 * measured, "alpha {a1}/{a2}: {worst:e} (measured {measured:e})");
    }
}
