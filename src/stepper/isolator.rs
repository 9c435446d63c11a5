//! `Isolator`: the time stepper for the bushing of article Eq. 1,
//! `m y'' + P1(D)(y - x1) + P2(D)(y - x2) = 0`, `Pi(D) = ki + ci D^ai`
//! (docs/model.md: the equations, sign conventions and the article's corrections).
//!
//! Scheme, on a uniform internal grid `t_n = t0 + n h`, `h = max_step / substeps`
//! (`Settings::substeps`: more than one internal step per max_step only where the mass
//! integration needs it), or a divisor of the first communication step (`Grid::first_step`):
//! - each fractional derivative by convolution quadrature based on BDF-`p`
//!   (`weights.rs`), `D^a v(t_n) ~ h^{-a} sum_j omega_j v_{n-j}`, applied to
//!   `v = u - u(t0)` (the history before t0 is constant: Caputo-type memory), with Lubich
//!   starting weights exact for `v = t` and `t^2` after the inputs' kink at t0
//!   (`starting_weights.rs`; level 1, which knows only `v_1`, gets the inputs' curvature as
//!   a separate term), and the same correction for kinks later in the run (`kinks::Kink`);
//!   the last `RECENT` weights are exact, the far history is the sum-of-exponentials
//!   recursion of `soe.rs` (or, in `Memory::Full`, the same weights summed over the whole
//!   history);
//! - the mass by Numerov's method (4th order; `m (y_n - 2 y_{n-1} + y_{n-2}) =
//!   -(h^2/12)(f_n + 10 f_{n-1} + f_{n-2})`, `f = F1 + F2`), which keeps the lightly damped
//!   resonance free of the dispersion BDF2 puts there, with start-up weights for the
//!   acceleration's `t` and `t^{1-a}` growth after t0 and after kinks;
//! - what the scheme still gets wrong right after a kink (its slope, curvature and
//!   third-derivative parts) is measured once per bushing and added to the outputs
//!   (`kink_tables.rs`; the jumps of the higher derivatives come from the master's samples,
//!   `OpenJumps`);
//! - each level is affine in its unknown `y_n`: one scalar solve, no iteration
//!   (`solve_level`).
//!
//! The master's samples. A communication point on a grid node leaves that node's level
//! pending: it is committed at the next step with the input value the master gives for that
//! instant, so every level uses the master's own samples and `outputs_with` is the true
//! direct feedthrough. When a communication step holds several internal levels, they were
//! solved with the Taylor polynomial of the sample at its start and move with the master's
//! value at its end (`IntervalResponse::compute`): sub-stepping loses nothing against one internal
//! step per point. Points that differ from a grid node by rounding are on it
//! (`snap_tolerance`); points genuinely between nodes get dense output from a provisional
//! level n+1. Grid times are `t0 + n h` from integers, so nothing accumulates.


use super::grid::Grid;
use super::input_model::InputModel;
use super::interval::Responses;
use super::kernel::{shared_kernel, ElementKernel, KERNELS};
use super::kink_tables::{KinkTables, TABLES};
use super::kinks::KinkRegistry;
use super::level::{Committed, Equations, LateLevel};
use super::memory::ElementMemory;
use super::settings::Settings;
use super::start_up::StartUp;
use super::state::{IsolatorState, Now};
use crate::error::Error;
use crate::params::Params;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub use super::values::{Input, Outputs};

/// Immutable tables of an instance (rebuilt from parameters and settings, never serialized).
#[derive(Debug)]
pub(super) struct Kernel {
    pub(super) el: [Arc<ElementKernel>; 2],
    /// the scheme's error after a kink (`kink_tables.rs`), added to the outputs; `None` for
    /// the probes that measure it and where the exact ramp response is not available
    pub(super) kinks: Option<Arc<KinkTables>>,
}

impl Drop for Kernel {
    /// Tables that no other instance uses leave the caches with this instance, so nothing
    /// outlives the last instance (a weak reference would keep the allocation alive).
    fn drop(&mut self) {
        if let Some(t) = &self.kinks {
            TABLES.release(t, 1);
        }
        for e in &self.el {
            let own = self.el.iter().filter(|x| Arc::ptr_eq(x, e)).count();
            KERNELS.release(e, own);
        }
    }
}

/// The tables of an instance: the element kernels for the settings' design horizon and the
/// kink tables measured above the stepper (`calibration.rs`), `None` for the probes that
/// measure them and where the exact ramp response is not available.
pub(super) fn build_kernel(p: &Params, s: &Settings, substeps: u64, kinks: Option<Arc<KinkTables>>) -> Kernel {
    // the design horizon in internal steps: horizon_steps counts steps of max_step
    let horizon = s.horizon_steps * substeps as f64;
    Kernel { el: [shared_kernel(p.alpha1, horizon), shared_kernel(p.alpha2, horizon)], kinks }
}

/// The stepper: parameters, settings and state of one bushing. A plain value: `Clone`,
/// serde (`IsolatorState` plus tables rebuilt on load, `calibration.rs`), deterministic.
#[derive(Debug, Serialize, Deserialize)]
#[serde(try_from = "IsolatorState", into = "IsolatorState")]
pub struct Isolator {
    pub(super) st: IsolatorState,
    pub(super) kernel: Arc<Kernel>,
    /// the responses of sub-stepped communication intervals (derived, rebuilt on restore)
    pub(super) responses: Responses,
    /// the level coefficients after the start-up (from parameters and grid)
    pub(super) late: LateLevel,
}

impl Clone for Isolator {
    fn clone(&self) -> Self {
        Isolator { st: self.st.clone(), kernel: self.kernel.clone(), responses: self.responses.clone(), late: self.late }
    }
    /// Reuses the history buffers (no allocation for a rollback into an existing copy).
    fn clone_from(&mut self, src: &Self) {
        self.st.clone_from(&src.st);
        if !Arc::ptr_eq(&self.kernel, &src.kernel) {
            self.kernel = src.kernel.clone();
        }
        self.responses.clone_from_responses(&src.responses);
        self.late = src.late;
    }
}

impl PartialEq for Isolator {
    fn eq(&self, o: &Self) -> bool {
        self.st == o.st
    }
}

impl From<Isolator> for IsolatorState {
    fn from(i: Isolator) -> Self {
        i.st
    }
}

pub(super) fn check_finite(name: &'static str, v: f64) -> Result<(), Error> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::Input { name, value: v, allowed: "a finite number" })
    }
}

impl Isolator {
    /// [`Isolator::new`] with the kink tables `kinks` (measured above the stepper,
    /// `calibration.rs`; `None` for the probes that measure them).
    pub(super) fn with_kink_tables(p: &Params, s: &Settings, t0: f64, x1: f64, x2: f64, kinks: Option<Arc<KinkTables>>) -> Result<Isolator, Error> {
        s.validate(p)?;
        check_finite("start time", t0)?;
        check_finite("x1", x1)?;
        check_finite("x2", x2)?;
        let substeps = s.substeps(p);
        let kernel = Arc::new(build_kernel(p, s, substeps, kinks));
        // the static equilibrium, written once (Params::equilibrium)
        let [f1, f2, y0] = p.equilibrium(x1, x2);
        let rest = Outputs { f1, f2, y: y0 };
        let st = IsolatorState {
            params: *p,
            settings: *s,
            grid: Grid::new(p, t0, s.max_step, substeps),
            start: StartUp::at_rest([x1, x2]),
            committed: Committed { n: 0, u0: [y0 - x1, y0 - x2], y: [y0, y0], f: [0.0, 0.0], outs: [rest; 3] },
            now: Now { t: t0, x: [x1, x2], out: rest, pending: None, between: None },
            input: InputModel { interval: None, last: None },
            kinks: KinkRegistry::none(),
            mem: [ElementMemory::new(kernel.el[0].far_c.len()), ElementMemory::new(kernel.el[1].far_c.len())],
        };
        let iso = Isolator::from_parts(st, kernel);
        // the same bound as every step's inputs: the initial forces stay far from overflow
        let lim = iso.input_limit();
        for (name, v) in [("x1", x1), ("x2", x2)] {
            if !(v.abs() <= lim) {
                return Err(Error::Input { name, value: v, allowed: "an initial displacement below the input limit (beyond, the forces would overflow)" });
            }
        }
        Ok(iso)
    }

    /// An isolator from a checked state and its tables: the derived parts rebuilt (the late
    /// level's coefficients, the pending interval's response).
    pub(super) fn from_parts(st: IsolatorState, kernel: Arc<Kernel>) -> Isolator {
        let late = LateLevel::new(&st.params, &st.grid, &kernel.el);
        let mut iso = Isolator { st, kernel, responses: Responses::new(), late };
        if let Some(iv) = iso.st.input.interval {
            let n = iso.st.committed.n;
            let memory = iso.st.settings.memory;
            let eq = Equations { p: &iso.st.params, grid: &iso.st.grid, el: &iso.kernel.el, start: &iso.st.start };
            iso.responses.prepare(&eq, memory, n, &iv);
        }
        iso
    }

    /// What the equations of a level read (`level.rs`).
    #[inline(always)]
    pub(super) fn equations(&self) -> Equations<'_> {
        Equations { p: &self.st.params, grid: &self.st.grid, el: &self.kernel.el, start: &self.st.start }
    }

    /// The largest input displacement [m] (value plus its continuation over a step) the
    /// stepper takes: the forces stay finite below it with a wide margin
    /// (`1e280 / (k1 + k2 + 10 sum_i c_i h^{-a_i} + m / h^2)`; physically irrelevant, it
    /// keeps a finite but absurd input from turning the state into inf/NaN).
    pub fn input_limit(&self) -> f64 {
        self.late.input_limit
    }

    /// The inputs the last step continued to (its input model there): at a grid node the
    /// pending level's, the values its outputs were solved with (at the node's time, within
    /// `snap_tolerance` of the current time), so a master that reads the outputs before
    /// setting new inputs gets them as they are; off the grid the model's value at the
    /// current time.
    pub fn inputs_now(&self) -> [f64; 2] {
        self.st.now.pending.as_ref().map_or(self.st.now.x, |p| p.x)
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.st.now.t
    }
    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.st.params
    }
    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.st.settings
    }
    /// Committed internal grid steps so far.
    pub fn internal_steps(&self) -> u64 {
        self.st.committed.n + self.st.now.pending.is_some() as u64
    }
    /// Number of far-history modes per element (without the padding to whole vector lanes).
    pub fn modes(&self) -> [usize; 2] {
        let n = |k: &ElementKernel| k.far_c.iter().zip(k.far_d.iter()).filter(|(c, d)| !(**c == 0.0 && **d == 1.0)).count();
        [n(&self.kernel.el[0]), n(&self.kernel.el[1])]
    }

    /// Bytes of state of this instance (inline + heap, tables included).
    pub fn state_bytes(&self) -> usize {
        let mem: usize = self.st.mem.iter().map(|m| 8 * (m.ring.capacity() + m.all.capacity() + m.all_w.capacity()) + m.modes.capacity_bytes()).sum();
        // tables shared with other instances count once per instance here (an upper bound)
        let ker: usize = self
            .kernel
            .el
            .iter()
            .map(|k| std::mem::size_of::<ElementKernel>() + 8 * (k.w.capacity() + 2 * k.corr.capacity()) + k.far_c.capacity_bytes() + k.far_d.capacity_bytes())
            .sum();
        std::mem::size_of::<Self>() + std::mem::size_of::<Kernel>() + mem + ker
    }

    /// The internal grid step h.
    pub fn grid_step(&self) -> f64 {
        self.st.grid.h
    }

    /// Internal steps per max_step (`Settings::substeps`).
    pub fn substeps(&self) -> u64 {
        self.st.grid.substeps
    }
}

#[cfg(test)]
mod tests {
    use crate::elementary::{cos, exp, sin};
    use crate::stepper::weights::bdf_order;
    use crate::stepper::settings::Memory;
    use crate::stepper::memory::ElementMemory;
    use super::*;

    /// The compressed history against the full sum with the same exact weights over 1e6
    /// steps; the full sum is evaluated at 60 sampled levels (O(n) each).
    #[test]
    fn compressed_history_matches_full_sum_over_1e6_steps() {
        for &a in &[0.15, 0.3, 0.075] {
            let k = ElementKernel::new(a, 1e9);
            let mut mem = ElementMemory::new(k.far_c.len());
            let n_total = 1_000_000usize;
            let w = crate::stepper::weights::weights(a, bdf_order(a), n_total);
            let sig = |n: usize| {
                let t = n as f64 * 1e-5;
                (1.0 - exp(-t / 2e-3)) + 0.3 * sin(2.0 * std::f64::consts::PI * 550.0 * t) + 0.1 * sin(t / 3.0)
            };
            let v: Vec<f64> = (0..=n_total).map(sig).collect();
            let mut worst: f64 = 0.0;
            let mut scale: f64 = 0.0;
            let mut next_check = 100usize;
            for n in 1..=n_total {
                // level n: history from v_1..v_{n-1} (v_0 = 0)
                if n == next_check || n == n_total {
                    let comp = mem.history(&k, Memory::Compressed, k.simd) + w[0] * v[n];
                    let full: f64 = (0..n).map(|j| w[j] * v[n - j]).sum::<f64>();
                    worst = worst.max((comp - full).abs());
                    scale = scale.max(full.abs());
                    next_check = (next_check as f64 * 1.17) as usize;
                }
                mem.push(&k, Memory::Compressed, v[n], n as u64, k.simd);
            }
            println!("a = {a}: compressed vs full convolution over {n_total} steps: {:.3e} relative", worst / scale);
            // measured 1.1e-11 .. 3.6e-11 (a = 0.075 .. 0.3)
            assert!(worst / scale <= 1.2e-10, "a = {a}: {:e}", worst / scale);
        }
    }

    /// The reported feedthrough is the slope of `outputs_with`, on a grid node, between
    /// nodes and at the start time; central differences of an affine map agree to rounding.
    #[test]
    fn feedthrough_is_the_slope_of_outputs_with() {
        let p = Params::default();
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * sin(w * t), 1e-4 * sin(0.3 * w * t)], dx: [2e-4 * w * cos(w * t), 0.3e-4 * w * cos(0.3 * w * t)], ..Input::default() };
        let check = |iso: &Isolator, what: &str| {
            let jac = iso.feedthrough();
            let x = iso.st.now.x;
            for j in 0..2 {
                let dlt = 1e-6;
                let mut xp = x;
                xp[j] += dlt;
                let mut xm = x;
                xm[j] -= dlt;
                let (op, om) = (iso.outputs_with(xp), iso.outputs_with(xm));
                let fd = [(op.f1 - om.f1) / (2.0 * dlt), (op.f2 - om.f2) / (2.0 * dlt), (op.y - om.y) / (2.0 * dlt)];
                for r in 0..3 {
                    let scale = jac[r][0].abs().max(jac[r][1].abs()).max(1e-300);
                    let rel = (fd[r] - jac[r][j]).abs() / scale;
                    assert!(rel <= 1e-8, "{what}: J[{r}][{j}] = {:e}, finite difference {:e} ({rel:e})", jac[r][j], fd[r]);
                }
            }
            jac
        };
        let j0 = check(&iso, "start");
        assert_eq!(j0[0][0], -p.k1);
        let h = 1e-5;
        for n in 1..=300u64 {
            iso.step_to(n as f64 * h, &inp((n - 1) as f64 * h)).unwrap();
        }
        let on = check(&iso, "grid node");
        // |dF1/dx1| is the spring plus the fractional element's weight of the unknown
        assert!(on[0][0] < -p.k1 && on[0][0] > -10.0 * p.k1, "{:e}", on[0][0]);
        iso.step_to(300.5 * h, &inp(300.0 * h)).unwrap();
        check(&iso, "between nodes");
    }

    /// Right after a kink (t0, and one in the middle of the run) the kink tables' correction
    /// moves with the master's value (the higher derivatives of the step's input model): the
    /// Jacobian includes that, with and without the slope at the point.
    #[test]
    fn feedthrough_right_after_kinks_is_the_slope_of_the_outputs() {
        let p = Params { alpha1: 0.65, alpha2: 0.65, ..Params::default() };
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let h = 1e-5;
        let tk = 50.0 * h;
        let part = |t: f64, a: f64, tc: f64| if t >= 0.0 { (a * (1.0 - exp(-t / tc)), a / tc * exp(-t / tc)) } else { (0.0, 0.0) };
        let x = |t: f64| part(t, 1e-3, 1e-3).0 + part(t - tk, 5e-4, 1e-3).0;
        let dx = |t: f64| part(t, 1e-3, 1e-3).1 + part(t - tk, 5e-4, 1e-3).1;
        let fd = |f: &dyn Fn([f64; 2]) -> Outputs, x0: [f64; 2], j: usize| {
            let dlt = 1e-9;
            let (mut xp, mut xm) = (x0, x0);
            xp[j] += dlt;
            xm[j] -= dlt;
            let (a, b) = (f(xp), f(xm));
            [(a.f1 - b.f1) / (2.0 * dlt), (a.f2 - b.f2) / (2.0 * dlt), (a.y - b.y) / (2.0 * dlt)]
        };
        let mut checked = 0;
        for n in 1..=52u64 {
            let t = (n - 1) as f64 * h;
            iso.step_to(n as f64 * h, &Input { x: [x(t), 0.0], dx: [dx(t), 0.0], ..Input::default() }).unwrap();
            if n != 1 && n != 51 {
                continue;
            }
            let xb = [x(n as f64 * h), 0.0];
            let sl = [Some(dx(n as f64 * h)), Some(0.0)];
            type Case<'a> = (&'a str, [[f64; 2]; 3], Box<dyn Fn([f64; 2]) -> Outputs + 'a>, [f64; 2]);
            let cases: [Case; 2] = [
                ("value only", iso.feedthrough(), Box::new(|xx| iso.outputs_with(xx)), iso.st.now.x),
                ("value and slope", iso.feedthrough_with_slopes(xb, sl), Box::new(|xx| iso.outputs_with_slopes(xx, sl)), xb),
            ];
            let raw = iso.scheme_feedthrough();
            for (what, jac, f, x0) in &cases {
                let d = fd(f.as_ref(), *x0, 0);
                for r in 0..3 {
                    let rel = (d[r] - jac[r][0]).abs() / jac[r][0].abs().max(1e-300);
                    assert!(rel <= 1e-6, "n = {n}, {what}: J[{r}][0] = {:e}, finite difference {:e} ({rel:e})", jac[r][0], d[r]);
                }
                // the tables' part is there (the scheme's alone is off by more)
                assert!((raw[0][0] - jac[0][0]).abs() > 1e-5 * jac[0][0].abs(), "n = {n}, {what}: {:e} {:e}", raw[0][0], jac[0][0]);
                checked += 1;
            }
        }
        assert_eq!(checked, 4);
    }

    /// `output_derivatives` against central differences in time of the outputs of a run at
    /// a 100x finer communication step (550 Hz sine on x1).
    #[test]
    fn output_derivatives_match_differences_in_time() {
        let p = Params::default();
        let w = 2.0 * std::f64::consts::PI * 550.0;
        let inp = |t: f64| Input { x: [2e-4 * sin(w * t), 0.0], dx: [2e-4 * w * cos(w * t), 0.0], ..Input::default() };
        let h = 1e-5;
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        let mut outs = vec![iso.outputs()];
        let mut ders = vec![];
        for n in 1..=1000u64 {
            iso.step_to(n as f64 * h, &inp((n - 1) as f64 * h)).unwrap();
            // the master's own sample at the point (what fmi2SetReal gives before fmi2GetReal)
            let x = inp(n as f64 * h).x;
            outs.push(iso.outputs_with(x));
            ders.push(iso.output_derivatives_with(x));
        }
        let (mut worst1, mut worst2, mut s1, mut s2): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        for n in 100..999usize {
            let c1 = (outs[n + 1].f1 - outs[n - 1].f1) / (2.0 * h);
            let c2 = (outs[n + 1].f1 - 2.0 * outs[n].f1 + outs[n - 1].f1) / (h * h);
            worst1 = worst1.max((ders[n - 1][0].f1 - c1).abs());
            worst2 = worst2.max((ders[n - 1][1].f1 - c2).abs());
            s1 = s1.max(c1.abs());
            s2 = s2.max(c2.abs());
        }
        println!("dF1/dt vs central difference: {:.2e} relative; d2F1/dt2: {:.2e}", worst1 / s1, worst2 / s2);
        // central differences themselves are off by (w h)^2/6 = 2e-4 (first) and /12 (second)
        assert!(worst1 / s1 <= 1e-3, "{:e}", worst1 / s1);
        assert!(worst2 / s2 <= 1e-2, "{:e}", worst2 / s2);
    }

    #[test]
    fn settings_errors_name_the_setting() {
        let p = Params::default();
        for (s, name) in [
            (Settings { max_step: 0.0, ..Settings::default() }, "max_step"),
            (Settings { max_step: f64::NAN, ..Settings::default() }, "max_step"),
            (Settings { horizon_steps: 10.0, ..Settings::default() }, "horizon_steps"),
        ] {
            match Isolator::new(&p, &s, 0.0, 0.0, 0.0) {
                Err(Error::Setting { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{other:?}"),
            }
        }
        let bad = Params { alpha1: 1.5, ..p };
        assert!(matches!(Isolator::new(&bad, &Settings::default(), 0.0, 0.0, 0.0), Err(Error::Param(_))));
        let mut iso = Isolator::new(&p, &Settings::default(), 0.0, 0.0, 0.0).unwrap();
        assert!(iso.step(-1.0, &Input::default()).is_err());
        assert!(iso.step(1e-5, &Input { x: [f64::NAN, 0.0], ..Input::default() }).is_err());
        // the instance stays usable after rejected calls
        assert!(iso.step(1e-5, &Input::default()).is_ok());
    }

    #[test]
    fn static_equilibrium_and_time_without_drift() {
        let p = Params::default();
        let mut iso = Isolator::new(&p, &Settings::default(), 0.5, 1e-3, -2e-3).unwrap();
        let o = iso.outputs();
        assert!((o.f1 - p.k0() * (-2e-3 - 1e-3)).abs() < 1e-9);
        assert!((o.f1 + o.f2).abs() < 1e-9);
        // held inputs at equilibrium: nothing moves
        let inp = Input { x: [1e-3, -2e-3], ..Input::default() };
        for k in 1..=10_000u64 {
            iso.step_to(0.5 + k as f64 * 1e-5, &inp).unwrap();
        }
        assert_eq!(iso.internal_steps(), 10_000);
        assert!((iso.outputs().f1 - o.f1).abs() < 1e-9 * o.f1.abs());
        assert_eq!(iso.time(), 0.5 + 10_000.0 * 1e-5);
    }
}
