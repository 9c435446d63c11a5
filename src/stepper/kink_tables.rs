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
//! `E` is computed at the first instance of a bushing (`calibration.rs`; this module holds the
//! tables and applies them): the exact ramp response by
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

use super::memory::ElementMemory;
use super::shared::SharedCache;
use super::values::Outputs;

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
    pub(super) tab: [[Vec<[Outputs; 2]>; 3]; PARTS],
    /// per part, kind and sleeve: what the history of `v` lacks at the table's end (the
    /// exact minus the scheme's `y` at every level since the kink, pushed as the scheme
    /// pushes `v`), handed to the state there so that nothing is left to persist
    pub(super) delta: [[[StateDelta; 2]; 3]; PARTS],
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
}

/// The key of a bushing's tables: the bits of its parameters and of the settings they
/// depend on (max_step, horizon, memory mode).
pub(super) type TablesKey = ([u64; 7], [u64; 3]);

/// The tables of the live instances, shared by every instance with the same parameters and
/// settings (built by the first: ~5 ms, `calibration.rs`).
pub(super) static TABLES: SharedCache<TablesKey, KinkTables> = SharedCache::new();
