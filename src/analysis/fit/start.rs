//! Start values: the heuristic [`start_values`], the algebraic start from a cross-point and
//! a driving-point column, and the multi-start candidates.

use super::measurement::{Measurement, Which};
use crate::elementary::{arg, exp, ln, norm, powf, sin_cos, tan};
use crate::params::Params;
use crate::tolerances::{FIT_START_ALPHA_GOLDEN, FIT_START_ALPHA_SCAN, FIT_START_BOUND_RATIO, FIT_START_MASS_GOLDEN, FIT_START_MASS_SCAN, FIT_START_PHASE_RANGE_RAD, FIT_TINY};
use num_complex::Complex64;
use std::f64::consts::PI;

// ---------------------------------------------------------------- start values

/// Candidate start points (module doc).
pub fn start_values(data: &Measurement) -> Vec<Params> {
    let f = &data.f_hz;
    let n = f.len();
    let main = data.column(Which::K12).or(data.column(Which::K11)).or(data.column(Which::K22)).expect("validated: one column");
    let w0 = 2.0 * PI * f[0];
    let k_low = main[0];
    let phi = arg(k_low).clamp(FIT_START_PHASE_RANGE_RAD.0, FIT_START_PHASE_RANGE_RAD.1);
    // peak of |K| (the first resonance), on any column
    let jmax = (0..n).max_by(|&a, &b| norm(main[a]).total_cmp(&norm(main[b]))).unwrap_or(n - 1);
    let wr = if jmax + 1 == n { 2.0 * PI * f[n - 1] * 1.2 } else { 2.0 * PI * f[jmax] };
    // anti-resonance from a driving point: minimum of |K11| (w_a^2 = k2/m) or |K22| (k1/m)
    let anti = |w: Which| -> Option<f64> {
        let c = data.column(w)?;
        let j = (0..n).filter(|&j| 2.0 * PI * f[j] < wr).min_by(|&a, &b| norm(c[a]).total_cmp(&norm(c[b])))?;
        if j == 0 || j + 1 >= n || 2.0 * PI * f[j] >= 0.95 * wr { None } else { Some(2.0 * PI * f[j]) }
    };
    let mut ratios: Vec<f64> = Vec::new(); // k1/k2
    if let Some(wa) = anti(Which::K11) {
        // k2 = m wa^2, k1 + k2 = m wr^2 => k1/k2 = wr^2/wa^2 - 1
        ratios.push(wr * wr / (wa * wa) - 1.0);
    }
    if let Some(wa) = anti(Which::K22) {
        ratios.push(1.0 / (wr * wr / (wa * wa) - 1.0));
    }
    ratios.retain(|r| r.is_finite() && *r > 0.0);
    for r in [1.5, 1.0 / 1.5, 4.0, 0.25] {
        ratios.push(r);
    }
    let mut out = Vec::new();
    for &alpha in &[0.15, 0.3, 0.06, 0.5] {
        let (sn, cs) = sin_cos(0.5 * PI * alpha);
        let tp = tan(phi);
        let mut rwa = tp / (sn - tp * cs); // r w^alpha from tan(phi)
        if !(rwa.is_finite() && rwa > 0.0) {
            rwa = 0.1;
        }
        let damp = norm(Complex64::new(1.0 + rwa * cs, rwa * sn));
        let k0 = norm(k_low) / damp;
        let r = rwa / powf(w0, alpha);
        for &q in &ratios {
            let k2 = k0 * (1.0 + q) / q;
            let k1 = q * k2;
            let m = (k1 + k2) / (wr * wr);
            let p = Params { m, k1, k2, c1: r * k1, c2: r * k2, alpha1: alpha, alpha2: alpha * 1.02 };
            if p.validate().is_ok() {
                out.push(p);
            }
        }
    }
    out
}

/// Weighted fit of `v_j ~ k + c s_j^a` (real k, c >= 0, 0 < a < 1) in relative terms:
/// minimises sum w_j^2 |(k + c s^a)/v_j - 1|^2; linear in (k, c) for fixed a, a by a scan
/// and golden section. Returns (k, c, a, cost).
fn fit_law(ls: &[Complex64], v: &[Complex64], w: &[f64]) -> (f64, f64, f64, f64) {
    let inv: Vec<Complex64> = v.iter().map(|x| 1.0 / x).collect();
    let solve = |a: f64| -> (f64, f64, f64) {
        // rows: w (k u_j + c t_j) ~ w, u = 1/v, t = s^a/v (complex -> two real rows)
        let (mut a11, mut a12, mut a22, mut b1, mut b2, mut bb) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..v.len() {
            let u = inv[j] * w[j];
            let t = exp(ls[j] * a) * inv[j] * w[j];
            let y = w[j];
            a11 += u.norm_sqr();
            a12 += u.re * t.re + u.im * t.im;
            a22 += t.norm_sqr();
            b1 += u.re * y;
            b2 += t.re * y;
            bb += y * y;
        }
        let cost = |k: f64, c: f64| bb - 2.0 * (k * b1 + c * b2) + k * k * a11 + 2.0 * k * c * a12 + c * c * a22;
        let det = a11 * a22 - a12 * a12;
        let (mut k, mut c) = ((b1 * a22 - b2 * a12) / det, (a11 * b2 - a12 * b1) / det);
        if !(k.is_finite() && c.is_finite()) || k <= 0.0 || c <= 0.0 {
            // boundary: one of them at (nearly) zero
            let ko = (b1 / a11).max(FIT_TINY);
            let co = (b2 / a22).max(FIT_TINY);
            let (ck, cc) = (cost(ko, 0.0), cost(0.0, co));
            if ck <= cc {
                k = ko;
                c = ko * FIT_START_BOUND_RATIO;
            } else {
                c = co;
                k = co * FIT_START_BOUND_RATIO;
            }
        }
        (k, c, cost(k, c).max(0.0))
    };
    let na = FIT_START_ALPHA_SCAN;
    let mut best = (0usize, f64::INFINITY);
    let grid: Vec<f64> = (0..na).map(|i| 0.01 + 0.98 * i as f64 / (na - 1) as f64).collect();
    for (i, &a) in grid.iter().enumerate() {
        let c = solve(a).2;
        if c < best.1 {
            best = (i, c);
        }
    }
    let a = golden_min(|x| solve(x).2, grid[best.0.saturating_sub(1)], grid[(best.0 + 1).min(na - 1)], FIT_START_ALPHA_GOLDEN);
    let (k, c, cost) = solve(a);
    (k, c, a, cost)
}

/// Golden-section search for the minimum of `f` on `[lo, hi]` (`iters` reductions by 0.618);
/// returns the midpoint of the final bracket.
fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iters: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..iters {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}

/// Algebraic start from a cross-point and a driving-point column (variable projection):
/// `(K11 - K12)/K12 = m s^2/P2` gives `P2/m` at every line directly, fitted by
/// `k2/m + (c2/m) s^a2`; then for trial m, `P1 = K12 (m s^2 + P2)/(P2 - K12)` is fitted by
/// `k1 + c1 s^a1` and m is chosen by a scan + golden section on that fit's cost. With K22
/// instead of K11 the same with the elements' roles exchanged. Noise-free data give the
/// exact parameters (up to the 1-D searches' resolution); noisy data a start near them.
fn algebraic_start(data: &Measurement) -> Option<Params> {
    let k12 = data.column(Which::K12)?;
    let (kd, swap) = match (data.column(Which::K11), data.column(Which::K22)) {
        (Some(c), _) => (c, false),
        (None, Some(c)) => (c, true),
        _ => return None,
    };
    let s: Vec<Complex64> = data.f_hz.iter().map(|f| Complex64::new(0.0, 2.0 * PI * f)).collect();
    let ls: Vec<Complex64> = s.iter().map(|x| ln(*x)).collect();
    let n = s.len();
    // q = P_other/m = s^2/r, r = (Kd - K12)/K12; relative error of q ~ noise/|r|
    let mut q = Vec::with_capacity(n);
    let mut wq = Vec::with_capacity(n);
    for j in 0..n {
        let r = (kd[j] - k12[j]) / k12[j];
        q.push(s[j] * s[j] / r);
        wq.push(norm(r) / (1.0 + norm(r)));
    }
    if q.iter().any(|v| !(v.re.is_finite() && v.im.is_finite()) || norm(*v) == 0.0) {
        return None;
    }
    let (kq, cq, aq, _) = fit_law(&ls, &q, &wq);
    let k0e = norm(k12[0]);
    let cost_m = |lnm: f64| -> (f64, (f64, f64, f64)) {
        let m = exp(lnm);
        let mut p1 = Vec::with_capacity(n);
        let mut w = Vec::with_capacity(n);
        for j in 0..n {
            let p2 = m * (kq + cq * exp(ls[j] * aq));
            let v = k12[j] * (m * s[j] * s[j] + p2) / (p2 - k12[j]);
            if !(v.re.is_finite() && v.im.is_finite()) || norm(v) == 0.0 {
                return (f64::INFINITY, (0.0, 0.0, 0.0));
            }
            p1.push(v);
            w.push(norm((p2 - k12[j]) / p2).min(1.0));
        }
        let (k, c, a, cost) = fit_law(&ls, &p1, &w);
        (cost, (k, c, a))
    };
    // m > k0/kq (k2 = m kq > k0); scan ln m over three decades above that
    let lo = ln(k0e / kq * 0.5);
    let nm = FIT_START_MASS_SCAN;
    let grid: Vec<f64> = (0..nm).map(|i| lo + (3.0 * ln(10f64)) * i as f64 / (nm - 1) as f64).collect();
    let costs: Vec<f64> = grid.iter().map(|&x| cost_m(x).0).collect();
    let ib = (0..nm).min_by(|&a, &b| costs[a].total_cmp(&costs[b]))?;
    if !costs[ib].is_finite() {
        return None;
    }
    let lnm = golden_min(|x| cost_m(x).0, grid[ib.saturating_sub(1)], grid[(ib + 1).min(nm - 1)], FIT_START_MASS_GOLDEN);
    let (_, (k1, c1, a1)) = cost_m(lnm);
    let m = exp(lnm);
    let p = Params { m, k1, k2: m * kq, c1: c1.max(k1 * FIT_START_BOUND_RATIO), c2: (m * cq).max(m * kq * FIT_START_BOUND_RATIO), alpha1: a1, alpha2: aq };
    let p = if swap { p.swapped() } else { p };
    p.validate().ok().map(|_| p)
}

/// Multi-start candidates: the algebraic start (when a cross-point and a driving-point
/// column are present), the [`start_values`], and for each of the latter variants with
/// unequal damping laws (alpha pairs (a/2, 2a) and (2a, a/2), the c split 1:4 and 4:1).
pub(super) fn candidate_starts(data: &Measurement) -> Vec<(Params, bool)> {
    let mut out = Vec::new();
    if let Some(p) = algebraic_start(data) {
        out.push((p, true));
    }
    let base = start_values(data);
    for p in &base {
        out.push((*p, true));
    }
    for p in base {
        let a = p.alpha1;
        for (a1, a2) in [(0.5 * a, (2.0 * a).min(0.9)), ((2.0 * a).min(0.9), 0.5 * a)] {
            out.push((Params { alpha1: a1, alpha2: a2, ..p }, false));
        }
        for f in [0.25f64, 4.0] {
            out.push((Params { c1: p.c1 * f.sqrt(), c2: p.c2 / f.sqrt(), ..p }, false));
        }
    }
    out.retain(|p| p.0.validate().is_ok());
    out
}
