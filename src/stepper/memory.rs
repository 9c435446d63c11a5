//! The history of `v_i = u_i - u_i(t0)` of one element (`ElementMemory`): the exact recent
//! window of `RECENT` values and the far-history modes (compressed memory), or every value
//! (full memory), with the history sum `sum_{j>=1} omega_j v_{n-j}` of the convolution
//! quadrature.

use super::lanes::{full_sum, Aligned, Partial, Width, LANES};
use super::weights::{bdf_order, WeightRecursion};
use std::sync::Arc;
use serde::{Deserialize, Serialize};
use super::settings::*;
use super::kernel::*;

/// History of `v = u - u(t0)` for one element.
#[derive(Debug, PartialEq, Default, Serialize, Deserialize)]
pub(super) struct ElementMemory {
    /// ring of the last L values, stored twice so the window is one slice
    pub(super) ring: Vec<f64>,
    pub(super) head: usize,
    /// far-history sums `N_k`
    pub(super) modes: Aligned,
    /// `sum_k far_c[k] N_k` for the next level, as its LANES partial sums (`lanes::Partial`:
    /// the dot product of the recent window adds them before its tree)
    pub(super) far: Partial,
    /// Memory::Full: every value v_1..v_n, and the weights extended as needed
    pub(super) all: Vec<f64>,
    pub(super) all_w: Vec<f64>,
    /// v at levels 1 and 2 (for the starting weights)
    pub(super) v12: [f64; 2],
}

impl ElementMemory {
    pub(super) fn new(nmodes: usize) -> Self {
        ElementMemory { ring: vec![0.0; 2 * RECENT], head: 0, modes: Aligned::zeros(nmodes), far: [0.0; LANES], all: Vec::new(), all_w: Vec::new(), v12: [0.0; 2] }
    }

    /// `sum_{j>=1} omega_j v_{n-j}` for the level n = (committed levels) + 1, at the vector
    /// width `w` (inside the step, `Isolator::advance_at`, the width it is compiled for;
    /// elsewhere `k.simd`, chosen per call).
    #[inline(always)]
    pub(super) fn history<W: Width>(&self, k: &ElementKernel, memory: Memory, w: W) -> f64 {
        match memory {
            Memory::Compressed => self.history_at(k, w),
            Memory::Full => full_sum(&self.all_w, &self.all),
        }
    }

    /// [`ElementMemory::history`] with the compressed memory.
    #[inline(always)]
    pub(super) fn history_at<W: Width>(&self, k: &ElementKernel, w: W) -> f64 {
        // the newest value apart (RECENT's doc): the rest does not wait for it
        k.w[1] * self.ring[self.head] + w.dot(&k.w[2..], &self.ring[self.head + 1..self.head + RECENT], &self.far)
    }

    /// The compressed memory's part of [`ElementMemory::push`] at the vector width `w`: the
    /// recent window takes `v`, the value it drops enters the far-history modes.
    #[inline(always)]
    pub(super) fn push_late_at<W: Width>(&mut self, k: &ElementKernel, v: f64, w: W) {
        let head = if self.head == 0 { RECENT - 1 } else { self.head - 1 };
        let dropped = self.ring[head]; // v_{n-L}
        self.ring[head] = v;
        self.ring[head + RECENT] = v;
        self.head = head;
        self.far = w.update_modes(&mut self.modes, &k.far_d, &k.far_c, dropped);
    }

    /// Adds `d` to the value of age `age` (< RECENT; 0: the newest) in the recent window.
    #[inline]
    pub(super) fn add_recent(&mut self, age: usize, d: f64) {
        // head + age < 2 RECENT: a subtraction, not a division
        let r = self.head + age;
        let r = if r >= RECENT { r - RECENT } else { r };
        self.ring[r] += d;
        self.ring[r + RECENT] += d;
    }

    /// Appends v_n (level n = committed + 1), at the vector width `w` (as `history`).
    #[inline(always)]
    pub(super) fn push<W: Width>(&mut self, k: &ElementKernel, memory: Memory, v: f64, level: u64, w: W) {
        if level <= 2 {
            self.v12[level as usize - 1] = v;
        }
        match memory {
            Memory::Compressed => self.push_late_at(k, v, w),
            Memory::Full => {
                self.all.push(v);
                let n = self.all.len();
                if self.all_w.len() <= n {
                    let mut rec = WeightRecursion::new(k.a, k.order);
                    rec.extend_to((2 * n).max(RECENT));
                    self.all_w = rec.w;
                }
            }
        }
    }
}

impl Clone for ElementMemory {
    fn clone(&self) -> Self {
        let mut m = ElementMemory::default();
        m.clone_from(self);
        m
    }
    /// Reuses the buffers: a rollback (fmi2SetFMUstate into an existing state) allocates
    /// nothing once the buffers have their size.
    fn clone_from(&mut self, src: &Self) {
        self.ring.clone_from(&src.ring);
        self.head = src.head;
        self.modes.clone_from(&src.modes);
        self.far = src.far;
        self.all.clone_from(&src.all);
        self.all_w.clone_from(&src.all_w);
        self.v12 = src.v12;
    }
}

/// The history a sequence `dv` of changes of `v` at levels 1..=dv.len() (the same for both
/// elements) leaves in each element's memory, pushed as the scheme pushes `v`: what turns
/// a probe's history into the exact one (`calibration.rs`).
pub(super) fn memory_delta(el: &[Arc<ElementKernel>; 2], memory: Memory, dv: &[f64]) -> [ElementMemory; 2] {
    [0, 1].map(|i| {
        let k = &el[i];
        let mut m = ElementMemory::new(k.far_c.len());
        for (j, &v) in dv.iter().enumerate() {
            m.push(k, memory, v, j as u64 + 1, k.simd);
        }
        m
    })
}

/// A restored memory has the sizes this build uses (checked before anything reads it).
pub(super) fn memory_fits(m: &ElementMemory, k: &ElementKernel) -> bool {
    m.ring.len() == 2 * RECENT && m.head < RECENT && m.modes.len() == k.far_c.len()
}

/// Why a restored memory of the right sizes is refused: `None` when its values fit the
/// settings and the `n` committed levels.
pub(super) fn memory_problem(m: &ElementMemory, memory: Memory, n: u64) -> Option<(f64, &'static str)> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() <= 1e300);
    if !(finite(&m.ring) && finite(&m.modes) && finite(&m.far) && finite(&m.v12) && finite(&m.all)) {
        return Some((f64::NAN, "finite history values"));
    }
    if m.ring[..RECENT] != m.ring[RECENT..] {
        return Some((f64::NAN, "the two copies of the recent window equal"));
    }
    match memory {
        Memory::Full if m.all.len() as u64 != n => Some((m.all.len() as f64, "one full-memory value per committed level")),
        Memory::Compressed if !(m.all.is_empty() && m.all_w.is_empty()) => {
            Some((m.all.len() as f64, "no full-memory history with the compressed memory"))
        }
        _ => None,
    }
}

/// The full memory's weights, rebuilt for a restored history of `len` values (derived, never
/// trusted from the state).
pub(super) fn rebuild_full_weights(m: &mut ElementMemory, a: f64) {
    let mut rec = WeightRecursion::new(a, bdf_order(a));
    rec.extend_to((2 * m.all.len() + 2).max(RECENT));
    m.all_w = rec.w;
}
