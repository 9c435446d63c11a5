//! The two hot loops of the stepper (a dot product and the far-history recursion) with a
//! fixed order of partial sums, and their dispatch to the widest vectors the CPU has.
//! The arithmetic (lanes, chains, order, fused multiply-adds) is the same at every width, so
//! results are the same bits on every x86_64 machine (tested below against the portable code,
//! whose `mul_add` is the same single-rounding operation; on an x86_64 CPU without AVX2 and
//! FMA that is a libm call per operation: correct, but several times slower). Fused
//! multiply-adds: the loops are bound by the throughput of vector arithmetic (measured at
//! ebf40fd, with 9 vectors of modes: one internal step was ~150 vector operations, most of them
//! the modes'), and a product fused into its sum is one operation instead of two: 3 instead of
//! 5 per mode and 1 instead of 2 per term of the dot product (60 -> 50 ns per internal step
//! then, `examples/step_cost 5000000 10`).
//!
//! Order: the data is cut into chunks of LANES values; chunk j is fused (product plus
//! accumulator, one rounding) lane by lane into
//! accumulator `j % CHAINS` (CHAINS independent dependency chains, so consecutive adds do
//! not wait on each other's latency); the accumulators are combined as
//! `(acc0 + acc1) + (acc2 + acc3)` lane by lane; the far-history recursion stops there (its
//! LANES partial sums, [`Partial`]), the dot product adds those of the same history sum lane
//! by lane and reduces the LANES lanes as a tree,
//! `((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))` (the order of a vector reduction:
//! halves added). The chains keep the sums' latency short (2 + 2 + 1 + 3 dependent
//! operations for the 40-value window instead of 5 + 7 with one accumulator and a sequential
//! reduction); neither sum waits for the newest value (`RECENT`), so they run beside the
//! step before.

/// Lanes of the partial sums below: fixed, so results are the same bits on every run.
pub const LANES: usize = 8;

/// LANES values on a cache-line boundary (64 bytes), so the vector store of a chunk never
/// spans two lines. `Vec<f64>` is only 16-byte aligned: with the modes at an unlucky address
/// every 512-bit store of the far-history recursion was split, and one internal step took
/// 74 instead of 52 ns (`examples/step_cost 5000000 10`, the same code at another address).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(C, align(64))]
struct Chunk([f64; LANES]);
const _: () = assert!(std::mem::size_of::<Chunk>() == LANES * 8);

/// A slice of f64 in whole, cache-line aligned chunks of LANES (the mode tables and sums of
/// the hot loops); serialized as the plain list of its values.
#[derive(Debug, PartialEq, Default, serde::Deserialize)]
#[serde(try_from = "Vec<f64>")]
pub struct Aligned(Vec<Chunk>);

impl serde::Serialize for Aligned {
    /// The plain list of its values (without a copy).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

impl Clone for Aligned {
    fn clone(&self) -> Aligned {
        Aligned(self.0.clone())
    }
    /// Into the allocation it has (a rollback copies states without allocating).
    fn clone_from(&mut self, src: &Aligned) {
        self.0.clone_from(&src.0);
    }
}

impl Aligned {
    /// `values`, padded with `pad` to whole chunks.
    pub fn padded(values: &[f64], pad: f64) -> Aligned {
        Aligned(values.chunks(LANES).map(|c| Chunk(std::array::from_fn(|l| c.get(l).copied().unwrap_or(pad)))).collect())
    }
    /// `n` zeros, padded with zeros to whole chunks.
    pub fn zeros(n: usize) -> Aligned {
        Aligned(vec![Chunk::default(); n.div_ceil(LANES)])
    }
    /// Bytes of its allocation.
    pub fn capacity_bytes(&self) -> usize {
        self.0.capacity() * std::mem::size_of::<Chunk>()
    }
}

impl std::ops::Deref for Aligned {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        // SAFETY: Chunk is repr(C) around [f64; LANES] with no padding (asserted above), so the
        // chunks are len * LANES contiguous, initialized f64 in one allocation
        unsafe { std::slice::from_raw_parts(self.0.as_ptr().cast::<f64>(), self.0.len() * LANES) }
    }
}

impl std::ops::DerefMut for Aligned {
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`, with the unique borrow of the vector
        unsafe { std::slice::from_raw_parts_mut(self.0.as_mut_ptr().cast::<f64>(), self.0.len() * LANES) }
    }
}

impl TryFrom<Vec<f64>> for Aligned {
    type Error = String;
    fn try_from(v: Vec<f64>) -> Result<Aligned, String> {
        if !v.len().is_multiple_of(LANES) {
            return Err(format!("{} values: a whole number of chunks of {LANES} expected", v.len()));
        }
        Ok(Aligned::padded(&v, 0.0))
    }
}

/// Independent accumulators (see the module doc).
const CHAINS: usize = 4;

/// The LANES partial sums of a far-history sum (`update_modes`), before the tree over the
/// lanes: the dot product of the same history sum adds them lane by lane before its own tree
/// (`dot`), so a history sum costs one tree, not two (a tree is 3 dependent adds and the
/// shuffles between them: dropping one saved 8 of 48 ns per internal step).
pub type Partial = [f64; LANES];

/// The lane-by-lane combination of the accumulators.
#[inline(always)]
fn combine(acc: &[[f64; LANES]; CHAINS]) -> Partial {
    const _: () = assert!(LANES == 8 && CHAINS == 4);
    std::array::from_fn(|l| (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]))
}

/// The tree over the lanes.
#[inline(always)]
fn tree(s: &Partial) -> f64 {
    let q = [s[0] + s[4], s[1] + s[5], s[2] + s[6], s[3] + s[7]];
    (q[0] + q[2]) + (q[1] + q[3])
}

/// `sum a_i b_i + sum plus` in the order of the module doc (portable code). The length is a
/// multiple of LANES (RECENT - 1 is).
fn dot_base(a: &[f64], b: &[f64], plus: &Partial) -> f64 {
    let mut acc = [[0.0; LANES]; CHAINS];
    for (j, (xa, xb)) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)).enumerate() {
        let acc = &mut acc[j % CHAINS];
        for l in 0..LANES {
            acc[l] = xa[l].mul_add(xb[l], acc[l]);
        }
    }
    let c = combine(&acc);
    tree(&std::array::from_fn(|l| c[l] + plus[l]))
}

/// Far-history recursion `N_k <- (N_k + v) - d_k N_k` (one rounding for the product and
/// the difference: the slowest modes, `d_k` ~ 1e-12, lose nothing to `1 - d_k`) and the new
/// sum `sum_k c_k N_k` as its LANES partial sums (portable code). The length is a multiple of LANES (the mode tables are padded with
/// inert modes d = 1, c = 0).
fn update_modes_base(modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
    let mut acc = [[0.0; LANES]; CHAINS];
    for (j, ((nk, dk), ck)) in modes.chunks_exact_mut(LANES).zip(d.chunks_exact(LANES)).zip(c.chunks_exact(LANES)).enumerate() {
        let acc = &mut acc[j % CHAINS];
        for l in 0..LANES {
            nk[l] = (-dk[l]).mul_add(nk[l], nk[l] + v);
            acc[l] = ck[l].mul_add(nk[l], acc[l]);
        }
    }
    combine(&acc)
}

/// Vector width the CPU offers for the two hot loops; the arithmetic (lanes, order, fused multiply-adds)
/// is the same at every width, so results are the same bits on every x86_64 machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    Base,
    Avx2,
    Avx512,
}

pub fn detect_simd() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma") {
            return Simd::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            return Simd::Avx2;
        }
    }
    Simd::Base
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The module doc's order with 512-bit vectors (one per chunk) and 256-bit vectors (two
    //! per chunk: lanes 0-3 and 4-7). SAFETY of every function: the caller has checked the
    //! CPU feature (`detect_simd`), the slices have equal lengths that are multiples of
    //! LANES (asserted by `check_dot` / `check_modes` in the `Width` methods), and every load and store is unaligned
    //! within them.
    use super::{Partial, LANES};
    use std::arch::x86_64::*;

    /// Chunks `0..n` in groups of 4 (chunk j to accumulator j % 4) with `body(acc, j)`; the
    /// accumulators stay in registers (named, not indexed).
    macro_rules! chains {
        ($n:expr, $zero:expr, |$acc:ident, $j:ident| $body:expr) => {{
            let n = $n;
            let (mut a0, mut a1, mut a2, mut a3) = ($zero, $zero, $zero, $zero);
            let mut j0 = 0;
            while j0 + 4 <= n {
                a0 = { let $acc = a0; let $j = j0; $body };
                a1 = { let $acc = a1; let $j = j0 + 1; $body };
                a2 = { let $acc = a2; let $j = j0 + 2; $body };
                a3 = { let $acc = a3; let $j = j0 + 3; $body };
                j0 += 4;
            }
            if j0 < n {
                a0 = { let $acc = a0; let $j = j0; $body };
            }
            if j0 + 1 < n {
                a1 = { let $acc = a1; let $j = j0 + 1; $body };
            }
            if j0 + 2 < n {
                a2 = { let $acc = a2; let $j = j0 + 2; $body };
            }
            (a0, a1, a2, a3)
        }};
    }

    /// `(a0 + a1) + (a2 + a3)`: the accumulators combined lane by lane (module doc).
    #[target_feature(enable = "avx512f")]
    fn combine512(a0: __m512d, a1: __m512d, a2: __m512d, a3: __m512d) -> __m512d {
        _mm512_add_pd(_mm512_add_pd(a0, a1), _mm512_add_pd(a2, a3))
    }

    #[target_feature(enable = "avx512f")]
    fn tree512(s: __m512d) -> f64 {
        // (l0+l4, l1+l5, l2+l6, l3+l7), then (q0+q2, q1+q3), then their sum
        let q = _mm256_add_pd(_mm512_castpd512_pd256(s), _mm512_extractf64x4_pd::<1>(s));
        let r = _mm_add_pd(_mm256_castpd256_pd128(q), _mm256_extractf128_pd::<1>(q));
        _mm_cvtsd_f64(_mm_add_sd(r, _mm_unpackhi_pd(r, r)))
    }

    /// The dot product at 512 bits, for `super::Avx512` within `super::run` (see
    /// [`update_modes_avx2`]). SAFETY: as the module doc (the CPU has AVX-512F).
    #[inline(always)]
    pub unsafe fn dot_avx512(a: &[f64], b: &[f64], plus: &Partial) -> f64 {
        let (pa, pb) = (a.as_ptr(), b.as_ptr());
        // SAFETY: the CPU has AVX-512F (the caller's contract)
        let z = unsafe { _mm512_setzero_pd() };
        // SAFETY: see the module doc
        let (a0, a1, a2, a3) = chains!(a.len() / LANES, z, |acc, j| unsafe {
            _mm512_fmadd_pd(_mm512_loadu_pd(pa.add(j * LANES)), _mm512_loadu_pd(pb.add(j * LANES)), acc)
        });
        // SAFETY: as above (`plus` is LANES values)
        unsafe { tree512(_mm512_add_pd(combine512(a0, a1, a2, a3), _mm512_loadu_pd(plus.as_ptr()))) }
    }

    /// The far-history recursion at 512 bits, for `super::Avx512` within `super::run` (see
    /// [`update_modes_avx2`]). SAFETY: as the module doc (the CPU has AVX-512F).
    #[inline(always)]
    pub unsafe fn update_modes_avx512(modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
        let (pm, pd, pc) = (modes.as_mut_ptr(), d.as_ptr(), c.as_ptr());
        // SAFETY: the CPU has AVX-512F (the caller's contract)
        let vv = unsafe { _mm512_set1_pd(v) };
        // SAFETY: as above
        let z = unsafe { _mm512_setzero_pd() };
        // SAFETY: see the module doc
        let (a0, a1, a2, a3) = chains!(modes.len() / LANES, z, |acc, j| unsafe {
            let o = j * LANES;
            let nk = _mm512_loadu_pd(pm.add(o));
            let nk = _mm512_fnmadd_pd(_mm512_loadu_pd(pd.add(o)), nk, _mm512_add_pd(nk, vv));
            _mm512_storeu_pd(pm.add(o), nk);
            _mm512_fmadd_pd(_mm512_loadu_pd(pc.add(o)), nk, acc)
        });
        let mut out = [0.0; LANES];
        // SAFETY: as above (`out` is LANES values)
        unsafe { _mm512_storeu_pd(out.as_mut_ptr(), combine512(a0, a1, a2, a3)) };
        out
    }

    #[target_feature(enable = "avx2,fma")]
    fn tree256(lo: __m256d, hi: __m256d) -> f64 {
        let q = _mm256_add_pd(lo, hi);
        let r = _mm_add_pd(_mm256_castpd256_pd128(q), _mm256_extractf128_pd::<1>(q));
        _mm_cvtsd_f64(_mm_add_sd(r, _mm_unpackhi_pd(r, r)))
    }

    /// Two 256-bit accumulators (lanes 0-3, 4-7) per chain.
    #[derive(Clone, Copy)]
    struct Pair(__m256d, __m256d);

    #[target_feature(enable = "avx2,fma")]
    fn add_pair(x: Pair, y: Pair) -> Pair {
        Pair(_mm256_add_pd(x.0, y.0), _mm256_add_pd(x.1, y.1))
    }

    /// `(a0 + a1) + (a2 + a3)` lane by lane (module doc).
    #[target_feature(enable = "avx2,fma")]
    fn combine256(a0: Pair, a1: Pair, a2: Pair, a3: Pair) -> Pair {
        add_pair(add_pair(a0, a1), add_pair(a2, a3))
    }

    /// The dot product at 256 bits, for `super::Avx2` within `super::run` (see
    /// [`update_modes_avx2`]). SAFETY: as the module doc (the CPU has AVX2 and FMA).
    #[inline(always)]
    pub unsafe fn dot_avx2(a: &[f64], b: &[f64], plus: &Partial) -> f64 {
        let (pa, pb) = (a.as_ptr(), b.as_ptr());
        // SAFETY: the CPU has AVX2 and FMA (the caller's contract)
        let z = unsafe { Pair(_mm256_setzero_pd(), _mm256_setzero_pd()) };
        // SAFETY: see the module doc
        let (a0, a1, a2, a3) = chains!(a.len() / LANES, z, |acc, j| unsafe {
            let o = j * LANES;
            let lo = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(o)), _mm256_loadu_pd(pb.add(o)), acc.0);
            let hi = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(o + 4)), _mm256_loadu_pd(pb.add(o + 4)), acc.1);
            Pair(lo, hi)
        });
        // SAFETY: as above (`plus` is LANES values)
        unsafe {
            let s = combine256(a0, a1, a2, a3);
            let s = add_pair(s, Pair(_mm256_loadu_pd(plus.as_ptr()), _mm256_loadu_pd(plus.as_ptr().add(4))));
            tree256(s.0, s.1)
        }
    }

    /// The far-history recursion at 256 bits, without a target feature of its own so that it
    /// can be `inline(always)`: inside code compiled with AVX2 and FMA as a whole (`super::Avx2`
    /// within `super::run`) it and its intrinsics inline, which saves a call and the spills
    /// around it (~30 instructions per use; `#[inline]` on a target-feature function was not
    /// taken there). The same for the three others.
    /// SAFETY: as the module doc (the CPU has AVX2 and FMA).
    #[inline(always)]
    pub unsafe fn update_modes_avx2(modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
        let (pm, pd, pc) = (modes.as_mut_ptr(), d.as_ptr(), c.as_ptr());
        // SAFETY: the CPU has AVX2 and FMA (the caller's contract)
        let vv = unsafe { _mm256_set1_pd(v) };
        // SAFETY: as above
        let z = unsafe { Pair(_mm256_setzero_pd(), _mm256_setzero_pd()) };
        // SAFETY: see the module doc
        let (a0, a1, a2, a3) = chains!(modes.len() / LANES, z, |acc, j| unsafe {
            // a macro, not a closure: a closure is compiled without the enclosing function's
            // target features, so its intrinsics were calls (~900 instructions per step)
            macro_rules! half {
                ($o:expr, $acc:expr) => {{
                    let o = $o;
                    let nk = _mm256_loadu_pd(pm.add(o));
                    let nk = _mm256_fnmadd_pd(_mm256_loadu_pd(pd.add(o)), nk, _mm256_add_pd(nk, vv));
                    _mm256_storeu_pd(pm.add(o), nk);
                    _mm256_fmadd_pd(_mm256_loadu_pd(pc.add(o)), nk, $acc)
                }};
            }
            let o = j * LANES;
            Pair(half!(o, acc.0), half!(o + 4, acc.1))
        });
        let mut out = [0.0; LANES];
        // SAFETY: as above (`out` is LANES values)
        unsafe {
            let s = combine256(a0, a1, a2, a3);
            _mm256_storeu_pd(out.as_mut_ptr(), s.0);
            _mm256_storeu_pd(out.as_mut_ptr().add(4), s.1);
        }
        out
    }
}

/// The slices' contract of every `dot` (the SIMD code reads LANES values per chunk).
#[inline(always)]
fn check_dot(a: &[f64], b: &[f64]) {
    assert!(a.len() == b.len() && a.len().is_multiple_of(LANES));
}

/// The slices' contract of every `update_modes`.
#[inline(always)]
fn check_modes(modes: &[f64], d: &[f64], c: &[f64]) {
    assert!(modes.len() == d.len() && modes.len() == c.len() && modes.len().is_multiple_of(LANES));
}

/// A vector width the CPU has, as a value: the two hot loops at that width. Code generic over
/// it and started by [`run`] is compiled for that width as a whole, so the loops inline into
/// it (no call, no dispatch on `Simd` per use). The values exist only where the CPU has the
/// width (`run` makes them from `detect_simd`'s answer), which makes their methods safe.
pub trait Width: Copy {
    /// `sum a_i b_i + sum plus` over two slices of the same length, a multiple of LANES, and
    /// the LANES partial sums `plus` of another sum (`update_modes`): one tree for both
    /// (`dot_base`).
    fn dot(self, a: &[f64], b: &[f64], plus: &Partial) -> f64;
    /// The far-history recursion over the modes (`update_modes_base`): three slices of the
    /// same length, a multiple of LANES; the new sum as its LANES partial sums.
    fn update_modes(self, modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial;
}

/// The width chosen per call, for code outside [`run`]: each sum is a [`run`] of its own.
impl Width for Simd {
    #[inline]
    fn dot(self, a: &[f64], b: &[f64], plus: &Partial) -> f64 {
        struct Dot<'a>(&'a [f64], &'a [f64], &'a Partial);
        impl AtWidth for Dot<'_> {
            type Out = f64;
            #[inline(always)]
            fn at<W: Width>(self, w: W) -> f64 {
                w.dot(self.0, self.1, self.2)
            }
        }
        run(self, Dot(a, b, plus))
    }
    #[inline]
    fn update_modes(self, modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
        struct Modes<'a>(&'a mut [f64], &'a [f64], &'a [f64], f64);
        impl AtWidth for Modes<'_> {
            type Out = Partial;
            #[inline(always)]
            fn at<W: Width>(self, w: W) -> Partial {
                w.update_modes(self.0, self.1, self.2, self.3)
            }
        }
        run(self, Modes(modes, d, c, v))
    }
}

/// The portable code.
#[derive(Clone, Copy, Debug)]
pub struct Portable;

impl Width for Portable {
    #[inline(always)]
    fn dot(self, a: &[f64], b: &[f64], plus: &Partial) -> f64 {
        check_dot(a, b);
        dot_base(a, b, plus)
    }
    #[inline(always)]
    fn update_modes(self, modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
        check_modes(modes, d, c);
        update_modes_base(modes, d, c, v)
    }
}

/// A vector width of the x86 module: a value that exists only on a CPU with its features
/// (made by [`run`] from `detect_simd`'s answer), and its two loops.
macro_rules! x86_width {
    ($(#[$doc:meta])* $name:ident, $dot:ident, $modes:ident) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[derive(Clone, Copy, Debug)]
        pub struct $name(());

        #[cfg(target_arch = "x86_64")]
        impl Width for $name {
            #[inline(always)]
            fn dot(self, a: &[f64], b: &[f64], plus: &Partial) -> f64 {
                check_dot(a, b);
                // SAFETY: a value of this type exists only on a CPU with these features
                // (`run`); lengths checked above
                unsafe { x86::$dot(a, b, plus) }
            }
            #[inline(always)]
            fn update_modes(self, modes: &mut [f64], d: &[f64], c: &[f64], v: f64) -> Partial {
                check_modes(modes, d, c);
                // SAFETY: as in `dot` (inlined into `run`'s entry point compiled with them)
                unsafe { x86::$modes(modes, d, c, v) }
            }
        }
    };
}

x86_width!(
    /// AVX2 with FMA (made only by [`run`] on a CPU that has both).
    Avx2, dot_avx2, update_modes_avx2
);
x86_width!(
    /// AVX-512 (made only by [`run`] on a CPU that has it).
    Avx512, dot_avx512, update_modes_avx512
);

/// Work generic over the vector width, started by [`run`] (a closure cannot be generic).
pub trait AtWidth {
    type Out;
    /// The work at width `w`; mark it `#[inline(always)]`, so that it is compiled inside the
    /// width's entry point of [`run`].
    fn at<W: Width>(self, w: W) -> Self::Out;
}

/// Runs `work` compiled for the vector width `simd` (from `detect_simd`: the CPU has it).
/// Same arithmetic at every width (the module doc), so the same bits.
#[inline]
pub fn run<F: AtWidth>(simd: Simd, work: F) -> F::Out {
    match simd {
        // SAFETY: the variant is chosen by `detect_simd` from what the CPU reports.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { run_avx512(work) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { run_avx2(work) },
        _ => work.at(Portable),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<F: AtWidth>(work: F) -> F::Out {
    work.at(Avx2(()))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_avx512<F: AtWidth>(work: F) -> F::Out {
    work.at(Avx512(()))
}

/// Full-memory history `sum_{j=1}^{n} w_j v_{n-j}` (v holds v_1..v_n at indices 0..n-1, so
/// v_{n-j} = v[n-1-(j-1)]... i.e. `sum_i w_{n-i} v[i-1]`, i = 1..n), with LANES partial sums.
pub fn full_sum(w: &[f64], v: &[f64]) -> f64 {
    let n = v.len();
    let mut acc = [0.0; LANES];
    let m = n - n % LANES;
    for i0 in (0..m).step_by(LANES) {
        for l in 0..LANES {
            let i = i0 + l; // v[i] = v_{i+1}, weight index n - (i+1) + ... = n - i
            acc[l] += w[n - i] * v[i];
        }
    }
    let mut s = 0.0;
    for i in m..n {
        s += w[n - i] * v[i];
    }
    acc.iter().sum::<f64>() + s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::elementary::powi;

    /// Values of every magnitude and sign, so that a different order of the adds would show
    /// in the last bits.
    fn data(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (s >> 11) as f64 / (1u64 << 53) as f64;
                (u - 0.5) * powi(10f64, ((s >> 3) % 9) as i32 - 4)
            })
            .collect()
    }

    #[test]
    fn aligned_chunks_serialize_as_their_values_and_refuse_a_partial_chunk() {
        let v: Vec<f64> = data(3 * LANES, 11);
        let a = Aligned::padded(&v, 0.0);
        assert_eq!(a.as_ptr() as usize % 64, 0, "a chunk starts on a cache line");
        assert_eq!(&a[..], &v[..]);
        let bytes = bincode::serialize(&a).unwrap();
        assert_eq!(bytes, bincode::serialize(&v).unwrap(), "the plain list of values");
        let back: Aligned = bincode::deserialize(&bytes).unwrap();
        assert_eq!(back, a);
        let short = bincode::serialize(&v[..LANES + 3].to_vec()).unwrap();
        let e = bincode::deserialize::<Aligned>(&short).unwrap_err().to_string();
        assert!(e.contains("whole number of chunks"), "{e}");
        // zeros and padding: whole chunks, the padding with the given value
        assert_eq!(Aligned::zeros(LANES + 1).len(), 2 * LANES);
        let p = Aligned::padded(&[1.0; 3], 7.0);
        assert_eq!(&p[..], &[1.0, 1.0, 1.0, 7.0, 7.0, 7.0, 7.0, 7.0]);
        // clone_from into the allocation it has
        let mut c = Aligned::zeros(3 * LANES);
        let before = c.as_ptr();
        c.clone_from(&a);
        assert_eq!(c.as_ptr(), before);
        assert_eq!(c, a);
    }

    #[test]
    fn every_width_gives_the_bits_of_the_portable_code() {
        let widths: Vec<Simd> = match detect_simd() {
            Simd::Avx512 => vec![Simd::Avx512, Simd::Avx2],
            Simd::Avx2 => vec![Simd::Avx2],
            Simd::Base => vec![],
        };
        assert!(!widths.is_empty() || !cfg!(target_arch = "x86_64"), "an x86_64 machine without AVX2: the vector paths are not tested here");
        // window lengths and mode counts of the stepper (multiples of LANES, 1 to 13 chunks)
        for n in (1..=13).map(|k| k * LANES) {
            let (a, b) = (data(n, 1 + n as u64), data(n, 99 + n as u64));
            let d: Vec<f64> = data(n, 7 + n as u64).iter().map(|x| x.abs().min(1.0)).collect();
            let mut m0 = a.clone();
            let f0 = update_modes_base(&mut m0, &d, &b, 0.37);
            let plus: Partial = std::array::from_fn(|l| data(LANES, 5 + n as u64)[l]);
            let base = dot_base(&a, &b, &plus);
            for &w in &widths {
                assert_eq!(w.dot(&a, &b, &plus).to_bits(), base.to_bits(), "dot, {n} values, {w:?}");
                let mut m = a.clone();
                let f = w.update_modes(&mut m, &d, &b, 0.37);
                assert!(f.iter().zip(&f0).all(|(x, y)| x.to_bits() == y.to_bits()), "update_modes partial sums, {n} modes, {w:?}");
                assert!(m.iter().zip(&m0).all(|(x, y)| x.to_bits() == y.to_bits()), "update_modes modes, {n}, {w:?}");
            }
            // and the order is the module doc's, written out for 2 chunks: chains 0 and 1, each
            // product fused into its accumulator (from 0: the product rounded once), then the
            // partial sums of the other sum lane by lane, then the tree
            if n == 2 * LANES {
                let p: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x * y).collect();
                let s: Vec<f64> = (0..LANES).map(|l| ((p[l] + p[LANES + l]) + (0.0 + 0.0)) + plus[l]).collect();
                let want = ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]));
                assert_eq!(base.to_bits(), want.to_bits());
            }
            // 5 chunks: chunk 4 fused into chain 0's accumulator (one rounding of the product
            // plus what chunk 0 left there)
            if n == 5 * LANES {
                let at = |j: usize, l: usize| (a[j * LANES + l], b[j * LANES + l]);
                let s: Vec<f64> = (0..LANES)
                    .map(|l| {
                        let (a4, b4) = at(4, l);
                        let c0 = a4.mul_add(b4, at(0, l).0 * at(0, l).1);
                        let (c1, c2, c3) = (at(1, l).0 * at(1, l).1, at(2, l).0 * at(2, l).1, at(3, l).0 * at(3, l).1);
                        ((c0 + c1) + (c2 + c3)) + plus[l]
                    })
                    .collect();
                let want = ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]));
                assert_eq!(base.to_bits(), want.to_bits());
            }
        }
    }
}
