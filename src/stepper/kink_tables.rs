//! What the scheme gets wrong after a kink of its inputs, measured once per bushing and added
//! to the outputs: the scheme's error is then that of a smooth input.
//!
//! The scheme is linear. An input whose slope jumps by `s` at a grid node `t_k` is a smooth
//! input plus `s (t - t_k)_+`, so its error is the smooth input's error plus `s E(t - t_k)`,
//! where `E = exact - scheme` for the unit ramp of one sleeve from rest. After a kink the
//! solution is a series in `t^{k(2-a)}` (the fractional coupling of the mass): for orders
//! above ~0.3 its fast internal mode lasts only a few internal steps, which neither the
//! starting weights (exact for `t`, `t^2`) nor Numerov's start-up weights represent, so `E`
//! is 1e-4..1e-1 of `k0 x` over the first steps (measured: `tests/stepper_orders_and_kinks.rs`).
//!
//! `E` is computed here, at the first instance of a bushing: the exact ramp response by
//! Talbot inversion (`ramp_response.rs`, independent of the scheme) minus the scheme's own
//! response, run from rest on the same grid. The scheme is shift-invariant for kinks at
//! level 2 and later; the kink at t0 (the start-up weights act on it) and a kink at level 1
//! (they act on its first value) have tables of their own. `E` decays with the kink's fast
//! mode: by KINK_TABLE_LEN levels it is below 2e-7 of `k0 x` for every order up to 0.95,
//! the level of the scheme's smooth error.
//!
//! The same for the jumps `c_p` of the kink's higher derivatives (p = 2: curvature, 3: third
//! derivative): each adds `c_p (t - t_k)_+^p / p!`, and the scheme's error on that part is
//! `c_p E_p(t - t_k)`. Measured on the step-like input with a 1 ms time constant at alpha =
//! 0.65 (h = 1e-5 s): 2.2e-4 of the peak at the first points with the ramp's table only,
//! 1.1e-5 with the curvature's, and with the third derivative's the quartic part's 1e-7.
//! `E_p` comes from the probe with slope 1 and `c_p = h^{1-p}` minus the ramp probe (the same
//! start-up and kink handling as a real kink, which has all of them), and the exact response
//! to `t^p/p!` (`RampResponse::power`).

use super::isolator::{Input, Isolator, Outputs};
use super::memory::ElementMemory;
use super::settings::{Memory, Settings};
use crate::params::Params;
use crate::ramp_response::RampResponse;
use std::sync::{Arc, Mutex, MutexGuard, Weak};

/// Levels after a kink over which its table is added.
pub const KINK_TABLE_LEN: usize = 256;

/// The three kinds of kink (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KinkKind {
    /// the slopes of the inputs at t0 (from rest)
    Start = 0,
    /// a slope jump at level 1
    Level1 = 1,
    /// a slope jump at level 2 or later
    Later = 2,
}

impl KinkKind {
    /// The kind of a slope jump at grid level `level` >= 1.
    pub fn at_level(level: u64) -> KinkKind {
        if level == 1 {
            KinkKind::Level1
        } else {
            KinkKind::Later
        }
    }
}

/// Number of parts of a kink with a table: the slope jump (`(t - t_k)_+`), the curvature
/// jump (`(t - t_k)_+^2 / 2`) and the third derivative's (`(t - t_k)_+^3 / 6`).
pub const PARTS: usize = 3;

/// The jumps of a kink's higher derivatives per sleeve: curvature [m/s^2], third derivative
/// [m/s^3].
pub type Higher = [[f64; 2]; PARTS - 1];

/// The jumps of a kink that its tables scale.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Jumps {
    /// slope jump per sleeve [m/s]
    pub slope: [f64; 2],
    pub higher: Higher,
}

impl Jumps {
    /// The jumps of part `p` (0: slope, 1: curvature, 2: third derivative).
    pub fn of(&self, part: usize) -> [f64; 2] {
        if part == 0 {
            self.slope
        } else {
            self.higher[part - 1]
        }
    }
}

/// `E` per part and kind, per level m = 1..=KINK_TABLE_LEN after the kink (index m-1), per
/// sleeve: the error of `(F1, F2, y)` for a unit jump of the part
/// [N, N, m per m/s, m/s^2, m/s^3].
#[derive(Debug)]
pub struct KinkTables {
    /// the grid step they were computed for
    pub h: f64,
    tab: [[Vec<[Outputs; 2]>; 3]; PARTS],
    /// per part, kind and sleeve: what the history of `v` lacks at the table's end (the
    /// exact minus the scheme's `y` at every level since the kink, pushed as the scheme
    /// pushes `v`), handed to the state there so that nothing is left to persist
    delta: [[[StateDelta; 2]; 3]; PARTS],
}

/// See [`KinkTables::delta`].
#[derive(Debug, Default)]
pub struct StateDelta {
    /// the level of the probe's kink (its memory holds the levels from 1)
    pub(super) probe_level: u64,
    pub(super) mem: [ElementMemory; 2],
}

impl KinkTables {
    /// The correction at `m` levels after a kink of kind `kind` with jumps `jumps`; `m` may
    /// lie between levels (dense output: linear between the two), 0 outside the table.
    #[inline]
    pub fn at(&self, kind: KinkKind, m: f64, jumps: &Jumps, out: &mut Outputs) {
        if !(m > 0.0 && m <= KINK_TABLE_LEN as f64) {
            return;
        }
        let i = m.ceil() as usize;
        let w = m - (i - 1) as f64;
        let zero = [Outputs::default(); 2];
        for (part, tab) in self.tab.iter().enumerate() {
            let t = &tab[kind as usize];
            let (a, b) = (if i >= 2 { &t[i - 2] } else { &zero }, &t[i - 1]);
            let amp = jumps.of(part);
            for j in 0..2 {
                if amp[j] != 0.0 {
                    let s = amp[j];
                    out.f1 += s * (a[j].f1 + w * (b[j].f1 - a[j].f1));
                    out.f2 += s * (a[j].f2 + w * (b[j].f2 - a[j].f2));
                    out.y += s * (a[j].y + w * (b[j].y - a[j].y));
                }
            }
        }
    }

    /// The row at level `m` (1..=KINK_TABLE_LEN) after a kink of `kind` for a unit jump of
    /// part `part` of sleeve `j` (zero outside the table): what [`KinkTables::at`] scales.
    pub fn row(&self, part: usize, kind: KinkKind, m: u64, j: usize) -> Outputs {
        if m == 0 || m > KINK_TABLE_LEN as u64 {
            return Outputs::default();
        }
        self.tab[part][kind as usize][m as usize - 1][j]
    }

    /// The table of `part` and `kind` for a unit jump of sleeve `j` (`(F1, F2, y)` errors
    /// at levels 1..=KINK_TABLE_LEN after the kink) and the history it leaves.
    /// (the last three rows, for both sleeves)
    pub fn delta(&self, part: usize, kind: KinkKind, j: usize) -> (&[[Outputs; 2]], &StateDelta) {
        (&self.tab[part][kind as usize][KINK_TABLE_LEN - 3..], &self.delta[part][kind as usize][j])
    }

    /// Heap bytes of the tables.
    pub fn bytes(&self) -> usize {
        self.tab.iter().flatten().map(|t| t.capacity() * std::mem::size_of::<[Outputs; 2]>()).sum()
    }

    /// Builds the tables for a bushing, or `None` when the exact ramp response is not
    /// available (the poles cannot be found) or a probe fails.
    fn build(p: &Params, s: &Settings) -> Option<KinkTables> {
        let rr = [RampResponse::new(p)?, RampResponse::power(p, 2)?, RampResponse::power(p, 3)?];
        let probe0 = Isolator::without_kink_tables(p, s, 0.0, 0.0, 0.0).ok()?;
        let h = probe0.grid_step();
        // the probes' jump of part p: its part of the input equals the ramp's near level 2
        let amp = |part: usize| h.powi(-(part as i32));
        // exact[part][m - 1][sleeve], all parts on one Talbot contour per time
        let mut exact: Vec<Vec<[Outputs; 2]>> = (0..PARTS).map(|_| Vec::with_capacity(KINK_TABLE_LEN)).collect();
        for m in 1..=KINK_TABLE_LEN {
            for (e, r) in exact.iter_mut().zip(RampResponse::ramps(&rr, m as f64 * h)) {
                e.push(r.map(|[f1, f2, y]| Outputs { f1, f2, y }));
            }
        }
        // the scheme's outputs at levels 1..=KINK_TABLE_LEN after a kink at level k of input j
        // with slope 1 and `c (t - t_k)^{p+1}/(p+1)!` after it, as a master sends it (value and
        // slope at every point)
        let probe = |k: usize, j: usize, part: usize, c: f64| -> Option<Vec<Outputs>> {
            let mut iso = probe0.clone();
            let tau = |n: usize| if n > k { (n - k) as f64 * h } else { 0.0 };
            let fact = |q: usize| (1..=q).product::<usize>() as f64;
            let x = |n: usize| tau(n) + c * tau(n).powi(part as i32 + 1) / fact(part + 1);
            let dx = |n: usize| if n >= k { 1.0 + c * tau(n).powi(part as i32) / fact(part) } else { 0.0 };
            let e = |i: usize| if i == j { 1.0 } else { 0.0 };
            let mut out = Vec::with_capacity(KINK_TABLE_LEN);
            for n in 0..k + KINK_TABLE_LEN {
                let inp = Input { x: [e(0) * x(n), e(1) * x(n)], dx: [e(0) * dx(n), e(1) * dx(n)], ddx: [0.0; 2] };
                iso.step_to((n + 1) as f64 * h, &inp).ok()?;
                if n + 1 > k {
                    out.push(iso.outputs_with([e(0) * x(n + 1), e(1) * x(n + 1)]));
                }
            }
            Some(out)
        };
        let mut tab: [[Vec<[Outputs; 2]>; 3]; PARTS] = Default::default();
        let mut delta: [[[StateDelta; 2]; 3]; PARTS] = Default::default();
        for (kind, k) in [(KinkKind::Start, 0usize), (KinkKind::Level1, 1), (KinkKind::Later, 2)] {
            let mut rows: Vec<Vec<[Outputs; 2]>> = exact.clone();
            for j in 0..2 {
                let ramp = probe(k, j, 0, 0.0)?;
                for (part, rows) in rows.iter_mut().enumerate() {
                    // part 0: E = exact - scheme(t); part p: E_p = exact(t^p/p!) -
                    // (scheme(t + c t^p/p!) - scheme(t)) / c
                    let with = if part == 0 { None } else { Some(probe(k, j, part, amp(part))?) };
                    for m in 0..KINK_TABLE_LEN {
                        let r = &ramp[m];
                        let d = match &with {
                            None => *r,
                            Some(b) => {
                                let c = amp(part);
                                Outputs { f1: (b[m].f1 - r.f1) / c, f2: (b[m].f2 - r.f2) / c, y: (b[m].y - r.y) / c }
                            }
                        };
                        let e = &mut rows[m][j];
                        e.f1 -= d.f1;
                        e.f2 -= d.f2;
                        e.y -= d.y;
                    }
                    // the exact minus the scheme's v = y - x - u0 at the probe's levels 1..
                    let dv: Vec<f64> = (0..k).map(|_| 0.0).chain(rows.iter().map(|r| r[j].y)).collect();
                    delta[part][kind as usize][j] = StateDelta { probe_level: k as u64, mem: probe0.memory_delta(&dv) };
                }
            }
            for (part, r) in rows.into_iter().enumerate() {
                if r.iter().flatten().any(|o| !(o.f1.is_finite() && o.f2.is_finite() && o.y.is_finite())) {
                    return None;
                }
                tab[part][kind as usize] = r;
            }
        }
        Some(KinkTables { h, tab, delta })
    }
}

type Key = ([u64; 7], [u64; 3]);
type Cache = Vec<(Key, Weak<KinkTables>)>;
static CACHE: Mutex<Cache> = Mutex::new(Vec::new());

fn cache() -> MutexGuard<'static, Cache> {
    // a poisoned lock only means another thread panicked holding it; the list stays valid
    CACHE.lock().unwrap_or_else(|e| e.into_inner())
}

fn key(p: &Params, s: &Settings) -> Key {
    let memory = matches!(s.memory, Memory::Full) as u64;
    (p.as_array().map(f64::to_bits), [s.max_step.to_bits(), s.horizon_steps.to_bits(), memory])
}

/// The tables of a bushing, shared by every instance with the same parameters and settings
/// (computed by the first: ~5 ms).
pub fn shared(p: &Params, s: &Settings) -> Option<Arc<KinkTables>> {
    let k = key(p, s);
    {
        let mut c = cache();
        c.retain(|(_, w)| w.strong_count() > 0);
        if let Some(t) = c.iter().find(|(kk, _)| *kk == k).and_then(|(_, w)| w.upgrade()) {
            return Some(t);
        }
    }
    // built outside the lock (the probes create instances themselves)
    let t = Arc::new(KinkTables::build(p, s)?);
    cache().push((k, Arc::downgrade(&t)));
    Some(t)
}

/// Drops the cache entry of tables that only `t` still holds (called when an instance goes,
/// so nothing outlives the last instance).
pub fn release(t: &Arc<KinkTables>) {
    if Arc::strong_count(t) == 1 {
        let mut c = cache();
        c.retain(|(_, w)| !std::ptr::eq(w.as_ptr(), Arc::as_ptr(t)) && w.strong_count() > 0);
        if c.is_empty() {
            *c = Vec::new();
        }
    }
}
