//! The serializable state of an `Isolator` ([`IsolatorState`]), made of the parts that own
//! their fields, and the checks of a restored state: a restored state is an input like any
//! other, so what is derived from the parameters and settings is rebuilt, the rest is
//! cross-checked part by part, and each refusal names the field.

use super::grid::{ch, snap_tolerance, Grid};
use super::input_model::InputModel;
use super::interval::MAX_CORRECTED_LEVELS;
use super::kernel::CORRECTION_LEN;
use super::kinks::{KinkRegistry, OpenJumps, MAX_KINKS};
use super::level::{Committed, Level};
use super::memory::{memory_problem, rebuild_full_weights, ElementMemory};
use super::settings::{Memory, Settings};
use super::start_up::StartUp;
use super::values::Outputs;
use crate::error::Error;
use crate::params::Params;
use serde::{Deserialize, Serialize};

/// The serializable part of an `Isolator`: its parts, each with the fields it owns.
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
    Error::Setting { name, value, allowed: allowed.into() }
}

/// Finite, and far enough from overflow that the next step stays finite.
fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() <= 1e300)
}

fn require_finite(name: &'static str, v: &[f64]) -> Result<(), Error> {
    if finite(v) {
        return Ok(());
    }
    Err(bad_state(name, v.iter().copied().find(|x| !(x.is_finite() && x.abs() <= 1e300)).unwrap_or(f64::NAN), "finite values"))
}

fn level_values(l: &Level) -> Vec<f64> {
    let mut v = vec![l.y, l.out.f1, l.out.f2, l.out.y];
    for a in [l.x, l.v, l.dydx, l.k_plus_w] {
        v.extend(a);
    }
    v
}

fn outputs_values(o: &[Outputs]) -> Vec<f64> {
    o.iter().flat_map(|o| [o.f1, o.f2, o.y]).collect()
}

impl IsolatorState {
    /// The checks and rebuilds of a restored state (the element memories' sizes were checked
    /// against the kernel before, `memory::memory_fits`): one check per part.
    pub(super) fn check(&mut self) -> Result<(), Error> {
        let (p, s) = (self.params, self.settings);
        check_grid(&mut self.grid, &p, &s)?;
        check_time(self)?;
        check_values(self)?;
        check_ahead(self)?;
        check_kinks(&self.kinks, self.committed.n)?;
        for (i, m) in self.mem.iter_mut().enumerate() {
            if let Some((value, allowed)) = memory_problem(m, s.memory, self.committed.n) {
                return Err(bad_state("state.mem", value, allowed));
            }
            if s.memory == Memory::Full {
                // derived: rebuilt
                rebuild_full_weights(m, if i == 0 { p.alpha1 } else { p.alpha2 });
            }
        }
        Ok(())
    }
}

/// The grid: substeps and `c_i h^{-a_i}` rebuilt, the step checked against max_step.
fn check_grid(g: &mut Grid, p: &Params, s: &Settings) -> Result<(), Error> {
    // derived: rebuilt
    g.substeps = s.substeps(p);
    let hb = s.max_step / g.substeps as f64;
    // 1e-12: rounding of h = dt / k against max_step / substeps
    if !(g.h.is_finite() && g.h <= hb * (1.0 + 1e-12) && g.h >= 0.5 * hb * (1.0 - 1e-12)) {
        return Err(bad_state("state.h", g.h, "the internal step: max_step / substeps, or a divisor of the first step between half and all of it"));
    }
    g.ch = ch(p, g.h);
    Ok(())
}

/// The time: finite, within the design horizon, between the last committed node and the next.
fn check_time(st: &IsolatorState) -> Result<(), Error> {
    let (g, t, n) = (&st.grid, st.now.t, st.committed.n);
    let n_max = st.settings.horizon_steps * g.substeps as f64;
    if !(g.t0.is_finite() && t.is_finite() && (n as f64) <= n_max) {
        return Err(bad_state("state.t", t, "finite times and at most the design horizon of committed levels"));
    }
    let tol = snap_tolerance(g.h, t) + 1e-12 * g.h;
    let node = g.time(n);
    if !(t >= node - tol && t <= node + g.h + tol) {
        return Err(bad_state("state.t", t, "a time between the last committed grid node and the next one"));
    }
    Ok(())
}

/// The start-up, the current point and the committed levels: finite values.
fn check_values(st: &IsolatorState) -> Result<(), Error> {
    let (c, k) = (&st.committed, &st.kinks);
    let mut outs = outputs_values(&c.outs);
    outs.extend(outputs_values(&[st.now.out]));
    let shape: Vec<f64> = st.start.shape.iter().flatten().copied().collect();
    require_finite("state.f_first", &[st.start.f_first])?;
    require_finite("state.start_line", &st.start.line)?;
    require_finite("state.start_slope", &k.start_slope)?;
    require_finite("state.start_higher", k.start_higher.as_flattened())?;
    require_finite("state.start_shape", &shape)?;
    require_finite("state.x_now", &st.now.x)?;
    require_finite("state.u0", &c.u0)?;
    require_finite("state.y", &c.y)?;
    require_finite("state.f", &c.f)?;
    require_finite("state.outs", &outs)
}

/// The levels ahead of the committed ones (pending, between), the interval and the sample
/// the step started with.
fn check_ahead(st: &IsolatorState) -> Result<(), Error> {
    let (now, n) = (&st.now, st.committed.n);
    if let Some(l) = &now.pending {
        if !finite(&level_values(l)) {
            return Err(bad_state("state.pending", f64::NAN, "finite values"));
        }
    }
    if let Some((l, u)) = &now.between {
        if !(finite(&level_values(l)) && *u > 0.0 && *u < 1.0) {
            return Err(bad_state("state.between", *u, "finite values and a position in (0, 1)"));
        }
    }
    if let Some(iv) = &st.input.interval {
        let levels = n + 1 - iv.n_start.min(n + 1);
        if !(now.pending.is_some() && iv.n_start <= n && levels >= 2 && levels as usize <= MAX_CORRECTED_LEVELS && iv.t_a.is_finite()) {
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
    Ok(())
}

/// The kink registry: the reach of the kinks, the open slot, kinks at committed levels.
fn check_kinks(k: &KinkRegistry, n: u64) -> Result<(), Error> {
    let until = k.slots.iter().filter(|s| s.level > 0).map(|s| s.level + CORRECTION_LEN as u64).max().unwrap_or(0);
    if k.until != until {
        return Err(bad_state("state.kinks_until", k.until as f64, "the last level the kinks reach"));
    }
    if let OpenJumps::Kink(i) = k.open {
        if !(i < MAX_KINKS && k.slots[i].level > 0) {
            return Err(bad_state("state.open_jumps", i as f64, "the slot of a registered kink"));
        }
    }
    for s in &k.slots {
        if !(s.level <= n && finite(&s.slope) && finite(s.higher.as_flattened()) && finite(s.left.as_flattened())) {
            return Err(bad_state("state.kinks", s.level as f64, "kinks at committed levels with finite slopes"));
        }
    }
    if let Some(j) = &k.prev_jump {
        if !finite(j) {
            return Err(bad_state("state.prev_jump", f64::NAN, "finite values"));
        }
    }
    Ok(())
}
