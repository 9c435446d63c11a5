//! Elementary functions with one implementation on every platform.
//!
//! `f64::exp`, `ln`, `powf`, `sin`, ... of the standard library call the system's libm:
//! glibc on Linux (which on x86_64 even picks FMA variants at run time, so two CPUs can
//! differ), msvcrt on Windows, Apple's libm on macOS. Their last bits differ, and through the
//! stepper's tables (weights, far-history modes, `c_i h^{-a_i}`) so would the FMU's outputs.
//! Every transcendental function of the crate goes through this module instead, which calls
//! the pure-Rust `libm` crate (a port of musl's libm): the same bits on every target, CPU
//! and toolchain, so the linux64, win64, darwin64 and aarch64 binaries of the FMU give
//! bit-identical outputs on the same calls. `sqrt`, `abs`, `floor`, `mul_add` and `powi` are
//! exact (IEEE 754) or compiled without libm and stay the standard ones.
//!
//! The functions are generic over [`Elementary`] so that `exp(z)` reads the same for a real
//! and a complex argument. A test in `tests/elementary.rs` holds this module to mpmath's
//! values (within 1 ulp) and the crate's sources to using it (no `f64::exp` & co. in `src/`).

use num_complex::Complex64;

/// The elementary functions of one number type, computed by the `libm` crate.
pub trait Elementary: Copy {
    fn exp_(self) -> Self;
    fn ln_(self) -> Self;
    fn powf_(self, e: f64) -> Self;
    fn sin_(self) -> Self;
    fn cos_(self) -> Self;
}

impl Elementary for f64 {
    #[inline]
    fn exp_(self) -> f64 {
        libm::exp(self)
    }
    #[inline]
    fn ln_(self) -> f64 {
        libm::log(self)
    }
    #[inline]
    fn powf_(self, e: f64) -> f64 {
        libm::pow(self, e)
    }
    #[inline]
    fn sin_(self) -> f64 {
        libm::sin(self)
    }
    #[inline]
    fn cos_(self) -> f64 {
        libm::cos(self)
    }
}

/// `r e^{i theta}` (num-complex's `from_polar`, with this module's sine and cosine).
#[inline]
fn from_polar(r: f64, theta: f64) -> Complex64 {
    let (s, c) = libm::sincos(theta);
    Complex64::new(r * c, r * s)
}

/// Complex functions by their textbook formulas (as num-complex computes them, with this
/// module's real functions): `exp(x + iy) = e^x (cos y + i sin y)`, `ln z = ln|z| + i arg z`,
/// `z^e = |z|^e e^{i e arg z}`, `sin(x + iy) = sin x cosh y + i cos x sinh y`,
/// `cos(x + iy) = cos x cosh y - i sin x sinh y`.
impl Elementary for Complex64 {
    #[inline]
    fn exp_(self) -> Complex64 {
        if self.im == 0.0 {
            return Complex64::new(libm::exp(self.re), self.im);
        }
        from_polar(libm::exp(self.re), self.im)
    }
    #[inline]
    fn ln_(self) -> Complex64 {
        Complex64::new(libm::log(libm::hypot(self.re, self.im)), libm::atan2(self.im, self.re))
    }
    #[inline]
    fn powf_(self, e: f64) -> Complex64 {
        let (r, theta) = (libm::hypot(self.re, self.im), libm::atan2(self.im, self.re));
        from_polar(libm::pow(r, e), theta * e)
    }
    #[inline]
    fn sin_(self) -> Complex64 {
        let (s, c) = libm::sincos(self.re);
        Complex64::new(s * libm::cosh(self.im), c * libm::sinh(self.im))
    }
    #[inline]
    fn cos_(self) -> Complex64 {
        let (s, c) = libm::sincos(self.re);
        Complex64::new(c * libm::cosh(self.im), -s * libm::sinh(self.im))
    }
}

/// `e^x`
#[inline]
pub fn exp<T: Elementary>(x: T) -> T {
    x.exp_()
}

/// Natural logarithm (principal branch for complex arguments).
#[inline]
pub fn ln<T: Elementary>(x: T) -> T {
    x.ln_()
}

/// `x^e` for a real exponent (principal branch for complex `x`).
#[inline]
pub fn powf<T: Elementary>(x: T, e: f64) -> T {
    x.powf_(e)
}

/// Sine.
#[inline]
pub fn sin<T: Elementary>(x: T) -> T {
    x.sin_()
}

/// Cosine.
#[inline]
pub fn cos<T: Elementary>(x: T) -> T {
    x.cos_()
}

/// `e^x - 1`, accurate for small `x`.
#[inline]
pub fn exp_m1(x: f64) -> f64 {
    libm::expm1(x)
}

/// `ln(1 + x)`, accurate for small `x`.
#[inline]
pub fn ln_1p(x: f64) -> f64 {
    libm::log1p(x)
}

/// Decimal logarithm.
#[inline]
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
}

/// Tangent.
#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// The angle of `(x, y)`, in `(-pi, pi]`.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// `sqrt(x^2 + y^2)` without overflow.
#[inline]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// `|z|` (num-complex's `norm`, with `libm::hypot`).
#[inline]
pub fn norm(z: Complex64) -> f64 {
    libm::hypot(z.re, z.im)
}

/// `arg z` in `(-pi, pi]`.
#[inline]
pub fn arg(z: Complex64) -> f64 {
    libm::atan2(z.im, z.re)
}

/// `(|z|, arg z)`.
#[inline]
pub fn to_polar(z: Complex64) -> (f64, f64) {
    (norm(z), arg(z))
}
