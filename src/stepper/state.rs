//! The serializable state of an `Isolator` (`IsolatorState`), split into the parts that own
//! their fields, and the checks of a restored state (a restored state is an input like any
//! other: derived fields are rebuilt, the rest cross-checked, each refusal names the field).

use super::kink_tables::Higher;
use super::weights::{bdf_order, WeightRecursion};
use crate::elementary::powf;
use crate::error::Error;
use crate::params::Params;
use serde::{Deserialize, Serialize};
use super::settings::*;
use super::kernel::*;
use super::memory::*;
use super::level::*;
use super::interval::*;
use super::kinks::*;
use super::isolator::*;

/// The serializable part of an [`Isolator`]: its parts, each with the fields it owns.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct IsolatorState {
    pub(super) params: Params,
    pub(super) settings: Settings,
    pub(super) grid: Grid,
    pub(super) start: StartUp,
    pub(super) committed: Committed,
    pub(super) now: Now,
    pub(super) input: InputModel,
    pub(super) kinks: KinkRegistry,
    pub(super) mem: [ElementMemory; 2],
}

/// The internal grid `t_n = t0 + n h`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Grid {
    pub(super) t0: f64,
    /// internal grid step h (<= max_step; fixed by the first communication step, see `step_to`)
    pub(super) h: f64,
    /// `c_i h^{-a_i}`
    pub(super) ch: [f64; 2],
    /// internal steps per max_step (`Settings::substeps`)
    pub(super) substeps: u64,
}

/// What the start-up after t0 needs (the inputs' kink at t0 from rest).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct StartUp {
    /// shape of the acceleration just after t0 (`start_shape`)
    pub(super) shape: [[f64; 2]; 3],
    /// f at level 1
    pub(super) f_first: f64,
    /// `x_i(t0) + x_i'(t0) h` (set by the first step)
    pub(super) line: [f64; 2],
}

/// The committed grid levels: the two-step state of the mass integration and the outputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Committed {
    /// committed grid levels
    pub(super) n: u64,
    /// u_i(t0) = y0 - x_i(t0)
    pub(super) u0: [f64; 2],
    /// y_n, y_{n-1}
    pub(super) y: [f64; 2],
    /// f_n, f_{n-1} (total force F1 + F2 on the mass, per level)
    pub(super) f: [f64; 2],
    /// outputs at levels n-2, n-1, n
    pub(super) outs: [Outputs; 3],
}

/// The current time and what lies ahead of the committed levels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Now {
    /// current time (t0 + n h + offset, as the caller's communication points give it)
    pub(super) t: f64,
    /// inputs at the current time (the inputs the current outputs were computed with)
    pub(super) x: [f64; 2],
    /// outputs at the current time
    pub(super) out: Outputs,
    /// the level at the current time when that is a grid node, solved with the inputs
    /// continued along their derivatives; committed at the next step with the inputs the
    /// master gives for this instant (re-solved if they differ)
    pub(super) pending: Option<Level>,
    /// when the current time lies between grid nodes: the provisional level n+1 (solved with
    /// the inputs continued along their derivatives) and the position `s` in (0, 1) of the
    /// current time between nodes n and n+1; the current outputs are its dense output
    pub(super) between: Option<(Level, f64)>,
}

/// The master's samples as the input model of the steps uses them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct InputModel {
    /// the last communication interval when it holds several internal levels: corrected to
    /// the master's next sample by [`Isolator::apply_interval`]
    pub(super) interval: Option<Interval>,
    /// the sample the current communication step started with, and its start time
    pub(super) last: Option<(f64, Input)>,
}

/// The kinks of the inputs whose corrections are active: the one at t0 and the later ones.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct KinkRegistry {
    /// `x_i'(t0)`, the slopes of the kink at t0 (set by the first step)
    pub(super) start_slope: [f64; 2],
    /// `x_i''(t0+)`, `x_i'''(t0+)` of the inputs with a slope at t0 (see [`OpenJumps`])
    #[serde(default)]
    pub(super) start_higher: Higher,
    /// the kink (or t0) whose higher jumps await the master's next sample
    #[serde(default)]
    pub(super) open: OpenJumps,
    /// kinks of the inputs being corrected
    pub(super) slots: [Kink; MAX_KINKS],
    /// the slope jumps the input model had at the last node (kink or not)
    pub(super) prev_jump: Option<[f64; 2]>,
    /// the last level any kink correction reaches (0: no kink active)
    pub(super) until: u64,
}

impl Clone for IsolatorState {
    fn clone(&self) -> Self {
        let IsolatorState { params, settings, grid, start, committed, now, input, kinks, mem } = self;
        IsolatorState { params: *params, settings: *settings, grid: *grid, start: *start, committed: *committed, now: *now, input: *input, kinks: *kinks, mem: mem.clone() }
    }
    /// Part by part, reusing the history buffers (the destructuring names every part, so a
    /// new one cannot be forgotten here).
    fn clone_from(&mut self, src: &Self) {
        let IsolatorState { params, settings, grid, start, committed, now, input, kinks, mem } = src;
        (self.params, self.settings, self.grid, self.start) = (*params, *settings, *grid, *start);
        (self.committed, self.now, self.input, self.kinks) = (*committed, *now, *input, *kinks);
        for (m, s) in self.mem.iter_mut().zip(mem) {
            m.clone_from(s);
        }
    }
}

pub(super) fn bad_state(name: &'static str, value: f64, allowed: &'static str) -> Error {
    Error::Setting { name, value, allowed }
}

/// The checks and rebuilds of a restored state (see `TryFrom<IsolatorState>`).
pub(super) fn check_state(st: &mut IsolatorState) -> Result<(), Error> {
    let p = st.params;
    let s = st.settings;
    // derived: rebuilt
    st.grid.substeps = s.substeps(&p);
    let hb = s.max_step / st.grid.substeps as f64;
    // 1e-12: rounding of h = dt / k against max_step / substeps
    if !(st.grid.h.is_finite() && st.grid.h <= hb * (1.0 + 1e-12) && st.grid.h >= 0.5 * hb * (1.0 - 1e-12)) {
        return Err(bad_state("state.h", st.grid.h, "the internal step: max_step / substeps, or a divisor of the first step between half and all of it"));
    }
    st.grid.ch = [p.c1 * powf(st.grid.h, -p.alpha1), p.c2 * powf(st.grid.h, -p.alpha2)];
    // finite, and far enough from overflow that the next step stays finite
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() <= 1e300);
    let out = |o: &Outputs| [o.f1, o.f2, o.y];
    let level = |l: &Level| {
        let mut v = vec![l.y, l.out.f1, l.out.f2, l.out.y];
        v.extend(l.x);
        v.extend(l.v);
        v.extend(l.dydx);
        v.extend(l.kal);
        v
    };
    let n_max = s.horizon_steps * st.grid.substeps as f64;
    if !(st.grid.t0.is_finite() && st.now.t.is_finite() && (st.committed.n as f64) <= n_max) {
        return Err(bad_state("state.t", st.now.t, "finite times and at most the design horizon of committed levels"));
    }
    let tol = snap_tolerance(st.grid.h, st.now.t) + 1e-12 * st.grid.h;
    let node = st.grid.t0 + st.committed.n as f64 * st.grid.h;
    if !(st.now.t >= node - tol && st.now.t <= node + st.grid.h + tol) {
        return Err(bad_state("state.t", st.now.t, "a time between the last committed grid node and the next one"));
    }
    let outs: Vec<f64> = st.committed.outs.iter().chain([&st.now.out]).flat_map(out).collect();
    let shape: Vec<f64> = st.start.shape.iter().flatten().copied().collect();
    for (name, v) in [
        ("state.f_first", &[st.start.f_first][..]),
        ("state.start_line", &st.start.line[..]),
        ("state.start_slope", &st.kinks.start_slope[..]),
        ("state.start_higher", st.kinks.start_higher.as_flattened()),
        ("state.start_shape", &shape[..]),
        ("state.x_now", &st.now.x[..]),
        ("state.u0", &st.committed.u0[..]),
        ("state.y", &st.committed.y[..]),
        ("state.f", &st.committed.f[..]),
        ("state.outs", &outs[..]),
    ] {
        if !finite(v) {
            return Err(bad_state(name, v.iter().copied().find(|x| !(x.is_finite() && x.abs() <= 1e300)).unwrap_or(f64::NAN), "finite values"));
        }
    }
    if let Some(l) = &st.now.pending {
        if !finite(&level(l)) {
            return Err(bad_state("state.pending", f64::NAN, "finite values"));
        }
    }
    if let Some((l, u)) = &st.now.between {
        if !(finite(&level(l)) && *u > 0.0 && *u < 1.0) {
            return Err(bad_state("state.between", *u, "finite values and a position in (0, 1)"));
        }
    }
    if let Some(iv) = &st.input.interval {
        let levels = st.committed.n + 1 - iv.n_start.min(st.committed.n + 1);
        if !(st.now.pending.is_some() && iv.n_start <= st.committed.n && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS && iv.t_a.is_finite()) {
            return Err(bad_state("state.interval", iv.n_start as f64, "an interval of 2..=MAX_CORRECTED_LEVELS levels ending at the pending level"));
        }
        let i = &iv.input;
        if !finite(&[i.x, i.dx, i.ddx].concat()) {
            return Err(bad_state("state.interval", f64::NAN, "finite inputs"));
        }
    }
    if let Some((t, i)) = &st.input.last {
        if !(t.is_finite() && finite(&[i.x, i.dx, i.ddx].concat())) {
            return Err(bad_state("state.last_input", *t, "finite values"));
        }
    }
    let until = st.kinks.slots.iter().filter(|k| k.level > 0).map(|k| k.level + CORRECTION_LEN as u64).max().unwrap_or(0);
    if st.kinks.until != until {
        return Err(bad_state("state.kinks_until", st.kinks.until as f64, "the last level the kinks reach"));
    }
    if let OpenJumps::Kink(i) = st.kinks.open {
        if !(i < MAX_KINKS && st.kinks.slots[i].level > 0) {
            return Err(bad_state("state.open_jumps", i as f64, "the slot of a registered kink"));
        }
    }
    for k in &st.kinks.slots {
        if !(k.level <= st.committed.n && finite(&k.slope) && finite(k.higher.as_flattened()) && finite(k.left.as_flattened())) {
            return Err(bad_state("state.kinks", k.level as f64, "kinks at committed levels with finite slopes"));
        }
    }
    if let Some(j) = &st.kinks.prev_jump {
        if !finite(j) {
            return Err(bad_state("state.prev_jump", f64::NAN, "finite values"));
        }
    }
    for (i, m) in st.mem.iter_mut().enumerate() {
        if !(finite(&m.ring) && finite(&m.modes) && finite(&m.far) && finite(&m.v12) && finite(&m.all)) {
            return Err(bad_state("state.mem", f64::NAN, "finite history values"));
        }
        if m.ring[..RECENT] != m.ring[RECENT..] {
            return Err(bad_state("state.mem", f64::NAN, "the two copies of the recent window equal"));
        }
        match s.memory {
            Memory::Full => {
                if m.all.len() as u64 != st.committed.n {
                    return Err(bad_state("state.mem", m.all.len() as f64, "one full-memory value per committed level"));
                }
                // derived: rebuilt
                let a = if i == 0 { p.alpha1 } else { p.alpha2 };
                let mut rec = WeightRecursion::new(a, bdf_order(a));
                rec.extend_to((2 * m.all.len() + 2).max(RECENT));
                m.all_w = rec.w;
            }
            Memory::Compressed => {
                if !(m.all.is_empty() && m.all_w.is_empty()) {
                    return Err(bad_state("state.mem", m.all.len() as f64, "no full-memory history with the compressed memory"));
                }
            }
        }
    }
    Ok(())
}
