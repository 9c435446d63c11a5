//! The immutable tables of one fractional element (`ElementKernel`): the convolution-quadrature
//! weights, the starting weights, the kink errors of the quadrature and Numerov's start-up
//! residuals, and the far-history modes, shared between the live instances with the same
//! order and design horizon (`KERNELS`). An instance's tables (`isolator::Kernel`) are its two
//! element kernels and the kink tables (`calibration.rs`). Never serialized: rebuilt from
//! parameters and settings.

use super::lanes::{detect_simd, Aligned, Simd, LANES};
use super::shared::SharedCache;
use super::soe::far_modes;
use super::start_up::{numerov_residual, START_LEN};
use super::starting_weights::{cq_errors, starting_weights};
use super::weights::{bdf_order, WeightRecursion};
use crate::elementary::{exp, exp_m1};
use crate::special::gamma;
use std::sync::Arc;

/// Number of exact recent weights `L`. The far-history modes start at lag L+1: their
/// highest rate is `SOE_HIGH_EXPONENT/(L+1)`, so a smaller L needs more modes for the fast
/// part of the kernel and a larger one a longer dot product. The branch-cut form of the
/// weights behind the modes (`soe.rs`) drops an `O(R^{-j})` part, `R` = 1.78 for BDF4, so L
/// must keep `R^{-(L+1)}` below the modes' own ~3e-9: at L = 32 it is 5.6e-9 and the
/// accuracy tests move (preloaded sine 4.5e-9 -> 2.6e-8 of peak), at L = 40 it is 5e-11 and
/// they do not (4th digit). 40 against 64 (measured before the Gauss compression of the slow
/// modes, `soe.rs`): 71 instead of 70 modes (both 9 vectors of LANES; now 56, 7 vectors) and 5
/// vectors in the dot product instead of 8, 70 -> 62 ns per internal step.
/// L = 41 = 1 + 40: the newest value's term `omega_1 v_n` is added apart from the dot product
/// over the 40 older ones (whole vectors of LANES), so only one multiply and add of the
/// history sum wait for `v_n` (the dot product and the modes run beside the step before;
/// `ElementMemory::history_at`).
pub const RECENT: usize = 41;

 const _: () = assert!((RECENT - 1).is_multiple_of(LANES));

/// Largest number of internal levels of one communication interval that are corrected to
/// the master's next sample (communication steps up to 256 internal steps); longer intervals
/// keep the Taylor continuation of the sample at their start. The response of an interval
/// costs O(M^2) to build (once per length after the start-up) and O(M + modes) to apply.
pub const MAX_CORRECTED_LEVELS: usize = 256;

/// Number of levels over which the starting-weight and kink corrections of the convolution
/// quadrature are applied: they decay like `n^{-1-a}` (at n = 1024 to ~1e-3 of the first);
/// what is dropped there is below the scheme's own error (the accuracy tests, which see
/// every communication point, show no step at level 1025). Longer costs a table row per level.
pub const CORRECTION_LEN: usize = 1024;

/// Immutable tables of one fractional element: they depend only on the order `a` and the
/// design horizon, so instances with equal orders and horizons share them (`shared_kernel`).
#[derive(Debug)]
pub(super) struct ElementKernel {
    pub(super) a: f64,
    /// BDF order of the convolution quadrature (`bdf_order`)
    pub(super) order: usize,
    /// `omega_0 ..= omega_L`
    pub(super) w: Vec<f64>,
    /// `2/Gamma(3-a) - 1/Gamma(2-a)`: the level-1 quadrature error on `(t/h)^2`
    pub(super) curv1: f64,
    /// `omega_0 ..= omega_{MAX_CORRECTED_LEVELS}` (the interval responses)
    pub(super) w_long: Vec<f64>,
    /// `E_1(m)`, m = 1..=CORRECTION_LEN: the quadrature's error on a kink `(t - t_k)_+` at
    /// m steps after it, in units of `h^{1-a}` (see `Kink`)
    pub(super) kink_cq: Vec<f64>,
    /// `R_m(1 - a) / Gamma(2 - a)`, m = 1..=START_LEN: Numerov's residual on the
    /// acceleration `((t - t_k)/h)^{1-a}/Gamma(2-a)` that a kink gives through the fractional
    /// element
    pub(super) kink_numerov: Vec<f64>,
    /// starting weights `(W_{n,1}, W_{n,2})` on `(v_1, v_2)` (n = 1..=CORRECTION_LEN at
    /// index n-1), dimensionless
    pub(super) corr: Vec<[f64; 2]>,
    /// far-history coefficients `c_k e^{-(L+1) x_k}`
    pub(super) far_c: Aligned,
    /// `d_k = -expm1(-x_k)`
    pub(super) far_d: Aligned,
    /// vector width of the CPU (same arithmetic at every width)
    pub(super) simd: Simd,
}

impl ElementKernel {
    pub(super) fn new(a: f64, horizon: f64) -> Self {
        let order = bdf_order(a);
        let mut rec = WeightRecursion::new(a, order);
        rec.extend_to(RECENT.max(CORRECTION_LEN).max(MAX_CORRECTED_LEVELS));
        let errors = cq_errors(&rec.w, a, CORRECTION_LEN);
        let corr = starting_weights(&errors);
        let modes = far_modes(a, order, RECENT, horizon);
        let far_c: Vec<f64> = modes.iter().map(|m| m.c * exp(-(RECENT as f64 + 1.0) * m.x)).collect();
        let far_d: Vec<f64> = modes.iter().map(|m| -exp_m1(-m.x)).collect();
        // padded to whole vector lanes with inert modes (N = v each step, weight 0)
        let (far_c, far_d) = (Aligned::padded(&far_c, 0.0), Aligned::padded(&far_d, 1.0));
        let kink_cq = errors.iter().map(|e| e[0]).collect();
        let g = gamma(2.0 - a);
        let kink_numerov = (1..=START_LEN).map(|m| numerov_residual(m, 1.0 - a) / g).collect();
        ElementKernel {
            a,
            order,
            curv1: 2.0 / gamma(3.0 - a) - 1.0 / gamma(2.0 - a),
            kink_cq,
            kink_numerov,
            w: rec.w[..=RECENT].to_vec(),
            w_long: rec.w[..=MAX_CORRECTED_LEVELS].to_vec(),
            corr,
            far_c,
            far_d,
            simd: detect_simd(),
        }
    }
}

/// The element tables for order `a` and design horizon `horizon` [internal steps], shared
/// between all live instances that use the same pair (weights and modes are immutable;
/// building them costs ~0.1 ms and ~13 kB per element), keyed by the bits of the pair.
pub(super) static KERNELS: SharedCache<(u64, u64), ElementKernel> = SharedCache::new();

/// The orders of the element tables in the shared cache (for tests and diagnostics).
pub fn cached_kernels() -> Vec<f64> {
    KERNELS.keys().iter().map(|(a, _)| f64::from_bits(*a)).collect()
}

pub(super) fn shared_kernel(a: f64, horizon: f64) -> Arc<ElementKernel> {
    let built = KERNELS.get_or_build((a.to_bits(), horizon.to_bits()), || Some(ElementKernel::new(a, horizon)));
    built.expect("ElementKernel::new always gives tables")
}
