//! The FMI semantics of one instance in safe Rust, without C types: variable values, the
//! FMI state, time, the input derivatives and the [`Isolator`]. Everything here is plain
//! data (Clone + serde): it is exactly what an FMU state saves and restores.

use super::state::State;
use super::vars::{self, BaseType, Causality, Var, VarInfo};
use crate::params::Params;
use crate::error::Error;
use crate::stepper::{Input, Isolator, Memory, Outputs, Settings, MAX_HORIZON_STEPS};
use crate::tolerances::FMI_TIME_REL_TOL;
use serde::{Deserialize, Serialize};
use crate::elementary::{log10, powf};

/// An error of an FMI call: the text to log and whether the instance must enter the Error
/// state (internal failures) or stays as it was (rejected arguments: nothing was changed).
#[derive(Debug, Clone, PartialEq)]
pub struct FmiError {
    pub msg: String,
    pub enter_error_state: bool,
}

impl FmiError {
    /// A rejected argument: the instance is unchanged and stays usable.
    pub fn arg(msg: impl Into<String>) -> Self {
        FmiError { msg: msg.into(), enter_error_state: false }
    }
    /// A failure that leaves the instance unusable until fmi2Reset or fmi2SetFMUstate.
    pub fn internal(msg: impl Into<String>) -> Self {
        FmiError { msg: msg.into(), enter_error_state: true }
    }
}

pub type FmiResult<T> = Result<T, FmiError>;

/// The model part of an instance (what fmi2GetFMUstate copies).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// FMI state of the instance
    pub state: State,
    pub params: Params,
    pub max_step: f64,
    /// [s]; 0 = derived from the stop time
    pub horizon: f64,
    /// 1 = compressed, 2 = full
    pub memory: i32,
    /// inputs without a derivative from the master over a step: 0 = held, 1 = extrapolated
    /// linearly through the last two communication points, 2 = quadratically through the
    /// last three (`input_extrapolation`)
    pub extrapolation: i32,
    /// the inputs x1, x2 at the current time: as set by the master, or, when the master has
    /// not set them since the last step, continued along their derivatives to the current time
    /// (`Isolator::inputs_now`: at a grid node the node's value, within the snap tolerance of
    /// the current time)
    pub x: [f64; 2],
    /// input derivatives (order 1) set by fmi2SetRealInputDerivatives; they apply until they
    /// are set again (or fmi2Reset)
    pub dx: [f64; 2],
    /// second derivatives of the inputs over the step (from the quadratic extrapolation;
    /// zero for inputs whose derivative the master sets)
    pub ddx: [f64; 2],
    /// whether the master has set a derivative of input i (fmi2SetRealInputDerivatives)
    /// since the instantiation or the last fmi2Reset: such an input is never extrapolated
    pub dx_set: [bool; 2],
    /// whether the master has set the derivative (order 1) of input i since the last
    /// fmi2DoStep: its slope at the current time, which the outputs use (see `outputs`)
    #[serde(default)]
    pub dx_fresh: [bool; 2],
    /// the communication points of the last two fmi2DoStep calls and the inputs at them,
    /// most recent first (the samples the extrapolation draws its polynomial through); None
    /// before the first (second) step
    pub samples: [Option<(f64, [f64; 2])>; 2],
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    /// current time (the isolator's own time after initialization)
    pub time: f64,
    /// None before fmi2ExitInitializationMode
    pub isolator: Option<Isolator>,
}

impl Clone for Model {
    fn clone(&self) -> Self {
        Model { isolator: self.isolator.clone(), ..*self }
    }

    /// Copies `src` into `self` reusing the isolator's buffers (fmi2GetFMUstate into an
    /// existing state object, fmi2SetFMUstate): every other field is plain data.
    fn clone_from(&mut self, src: &Self) {
        let iso = self.isolator.take();
        *self = Model { isolator: iso, ..*src };
        self.isolator.clone_from(&src.isolator);
    }
}

fn start_real(v: Var) -> f64 {
    v.info().start_real()
}

impl Default for Model {
    /// Start values of modelDescription.xml, state Instantiated, time 0.
    fn default() -> Self {
        Model {
            state: State::Instantiated,
            params: Params::from_array([
                start_real(Var::M),
                start_real(Var::K1),
                start_real(Var::K2),
                start_real(Var::C1),
                start_real(Var::C2),
                start_real(Var::Alpha1),
                start_real(Var::Alpha2),
            ]),
            max_step: start_real(Var::MaxStep),
            horizon: start_real(Var::Horizon),
            memory: Var::Memory.info().start_integer(),
            extrapolation: Var::InputExtrapolation.info().start_integer(),
            x: [start_real(Var::X1), start_real(Var::X2)],
            dx: [0.0; 2],
            ddx: [0.0; 2],
            dx_set: [false; 2],
            dx_fresh: [false; 2],
            samples: [None; 2],
            start_time: vars::DEFAULT_START_TIME.unwrap_or(0.0),
            stop_time: None,
            tolerance: None,
            time: vars::DEFAULT_START_TIME.unwrap_or(0.0),
            isolator: None,
        }
    }
}

/// A rejected argument whose message is built only when it happens (off the hot path of the
/// function that checks it).
#[cold]
#[inline(never)]
fn arg_error(msg: impl FnOnce() -> String) -> FmiError {
    FmiError::arg(msg())
}

/// Tolerance for comparing communication points with the instance time.
pub fn time_tol(t: f64) -> f64 {
    FMI_TIME_REL_TOL * t.abs().max(1.0) + f64::EPSILON
}

fn input_index(v: Var) -> Option<usize> {
    match v {
        Var::X1 => Some(0),
        Var::X2 => Some(1),
        _ => None,
    }
}

// The value references of the inputs and outputs (from modelDescription.xml, through the
// generated table): the calls of a master's stepping loop use these only, and are
// resolved by comparing with them.
const VR_X1: u32 = Var::X1.info().vr;
const VR_X2: u32 = Var::X2.info().vr;
const VR_F1: u32 = Var::F1.info().vr;
const VR_F2: u32 = Var::F2.info().vr;
const VR_Y: u32 = Var::Y.info().vr;

/// The input (0 = x1, 1 = x2) with value reference `vr`, if it is one.
#[inline(always)]
fn input_of_vr(vr: u32) -> Option<usize> {
    match vr {
        VR_X1 => Some(0),
        VR_X2 => Some(1),
        _ => None,
    }
}

impl Model {
    /// Static equilibrium with the current inputs (before the isolator exists).
    fn equilibrium(&self) -> Outputs {
        // the same formula as the isolator's initial state (Params::equilibrium): no jump at
        // fmi2ExitInitializationMode
        let [f1, f2, y] = self.params.equilibrium(self.x[0], self.x[1]);
        Outputs { f1, f2, y }
    }

    /// The outputs at the current time with the current inputs (direct feedthrough of inputs
    /// changed since the last step included), and with the input derivatives the master has
    /// set since the last step (they complete the input model of the step just done:
    /// `Isolator::outputs_with_slopes`).
    /// A zero is reported as +0 (the rest state's F2 = -F1 would otherwise print -0.0).
    pub fn outputs(&self) -> Outputs {
        let o = match &self.isolator {
            Some(iso) => iso.outputs_with_slopes(self.x, self.fresh_slopes()),
            None => self.equilibrium(),
        };
        // x + 0.0 is x for every x except -0.0, which becomes +0.0
        Outputs { f1: o.f1 + 0.0, f2: o.f2 + 0.0, y: o.y + 0.0 }
    }

    /// The input slopes the master has set since the last step (`dx_fresh`).
    fn fresh_slopes(&self) -> [Option<f64>; 2] {
        [0, 1].map(|i| self.dx_fresh[i].then_some(self.dx[i]))
    }

    /// d(F1, F2, y)/d(x1, x2) at the current time, history fixed: what a change of the
    /// inputs set now does to the outputs reported now (rows F1, F2, y; columns x1, x2).
    /// Before the isolator exists it is the static equilibrium's (`y = (k1 x1 + k2 x2)/(k1 +
    /// k2)`, `Fi = ki (y - xi)`).
    pub fn feedthrough(&self) -> [[f64; 2]; 3] {
        match &self.isolator {
            Some(iso) => iso.feedthrough_with_slopes(self.x, self.fresh_slopes()),
            None => {
                let p = &self.params;
                let w = [p.k1 / (p.k1 + p.k2), p.k2 / (p.k1 + p.k2)];
                [
                    [p.k1 * (w[0] - 1.0), p.k1 * w[1]],
                    [p.k2 * w[0], p.k2 * (w[1] - 1.0)],
                    w,
                ]
            }
        }
    }

    /// fmi2GetDirectionalDerivative: `dv_unknown = J dv_known` with J the rows of
    /// [`Model::feedthrough`] for the unknowns (outputs F1, F2, y) and its columns for the
    /// knowns (inputs x1, x2). Every reference is checked before anything is written.
    pub fn directional_derivative(&self, unknown: &[u32], known: &[u32], dv_known: &[f64], dv_unknown: &mut [f64]) -> FmiResult<()> {
        let row = |v: Var| match v {
            Var::F1 => Some(0),
            Var::F2 => Some(1),
            Var::Y => Some(2),
            _ => None,
        };
        let rows = lookup(unknown, BaseType::Real)?;
        if let Some(i) = rows.iter().find(|i| row(i.var).is_none()) {
            return Err(FmiError::arg(format!(
                "{} is not an output: the unknowns of fmi2GetDirectionalDerivative can be F1, F2, y",
                i.name
            )));
        }
        let cols = lookup(known, BaseType::Real)?;
        if let Some(i) = cols.iter().find(|i| input_index(i.var).is_none()) {
            return Err(FmiError::arg(format!(
                "{} is not an input: the knowns of fmi2GetDirectionalDerivative can be x1, x2",
                i.name
            )));
        }
        if let Some(v) = dv_known.iter().find(|v| !v.is_finite()) {
            return Err(FmiError::arg(format!("dvKnown = {v} is not usable: allowed finite values")));
        }
        let j = self.feedthrough();
        for (out, r) in dv_unknown.iter_mut().zip(rows.iter()) {
            let r = row(r.var).expect("checked above");
            *out = cols.iter().zip(dv_known).map(|(c, &d)| j[r][input_index(c.var).expect("checked above")] * d).sum();
        }
        Ok(())
    }

    /// fmi2GetRealOutputDerivatives: `d^k/dt^k` of the outputs F1, F2, y at the current
    /// time, k = 1 or 2 (maxOutputDerivativeOrder = 2), with the inputs as set now
    /// and the slopes set since the last step ([`Isolator::output_derivatives_with_slopes`]).
    /// Every reference and order is checked before
    /// anything is written.
    pub fn output_derivatives(&self, vrs: &[u32], orders: &[i32], out: &mut [f64]) -> FmiResult<()> {
        let row = |v: Var| match v {
            Var::F1 => Some(0),
            Var::F2 => Some(1),
            Var::Y => Some(2),
            _ => None,
        };
        let infos = lookup(vrs, BaseType::Real)?;
        for (info, &o) in infos.iter().zip(orders) {
            if row(info.var).is_none() {
                return Err(FmiError::arg(format!("{} is not an output: output derivatives exist for F1, F2, y", info.name)));
            }
            if !(o == 1 || o == 2) {
                return Err(FmiError::arg(format!(
                    "derivative order {o} of {} is not provided: allowed 1 or 2 (maxOutputDerivativeOrder = 2)",
                    info.name
                )));
            }
        }
        let iso = self
            .isolator
            .as_ref()
            .ok_or_else(|| FmiError::arg("no output derivatives before fmi2ExitInitializationMode"))?;
        let d = iso.output_derivatives_with_slopes(self.x, self.fresh_slopes());
        for ((v, info), &o) in out.iter_mut().zip(infos.iter()).zip(orders) {
            let k = o as usize - 1;
            *v = match row(info.var) {
                Some(0) => d[k].f1,
                Some(1) => d[k].f2,
                _ => d[k].y,
            };
        }
        Ok(())
    }

    /// The current value of a Real variable.
    pub fn get_real(&self, v: Var) -> f64 {
        let p = &self.params;
        match v {
            Var::X1 => self.x[0],
            Var::X2 => self.x[1],
            Var::F1 => self.outputs().f1,
            Var::F2 => self.outputs().f2,
            Var::Y => self.outputs().y,
            Var::M => p.m,
            Var::K1 => p.k1,
            Var::K2 => p.k2,
            Var::C1 => p.c1,
            Var::C2 => p.c2,
            Var::Alpha1 => p.alpha1,
            Var::Alpha2 => p.alpha2,
            Var::MaxStep => self.max_step,
            Var::Horizon => self.horizon,
            Var::Memory => self.memory as f64,
            Var::InputExtrapolation => self.extrapolation as f64,
        }
    }

    /// Reads several Real variables (all value references checked first: nothing is written
    /// on an error).
    ///
    /// The call of a master's stepping loop (inputs and outputs only) is resolved by
    /// comparing with their value references, the outputs computed once for the call; any
    /// other goes through [`Model::get_reals_general`].
    pub fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> FmiResult<()> {
        let mut any_output = false;
        for &vr in vrs {
            match vr {
                VR_X1 | VR_X2 => {}
                VR_F1 | VR_F2 | VR_Y => any_output = true,
                _ => return self.get_reals_general(vrs, out),
            }
        }
        if !any_output {
            for (slot, &vr) in out.iter_mut().zip(vrs) {
                *slot = if vr == VR_X1 { self.x[0] } else { self.x[1] };
            }
            return Ok(());
        }
        let o = self.outputs();
        for (slot, &vr) in out.iter_mut().zip(vrs) {
            *slot = match vr {
                VR_F1 => o.f1,
                VR_F2 => o.f2,
                VR_Y => o.y,
                VR_X1 => self.x[0],
                _ => self.x[1],
            };
        }
        Ok(())
    }

    /// [`Model::get_reals`] for any value references: all looked up first (an unknown one is
    /// an error, nothing written), the outputs computed once if any is asked for.
    #[cold]
    #[inline(never)]
    fn get_reals_general(&self, vrs: &[u32], out: &mut [f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        let o = if infos.iter().any(|i| i.causality == Causality::Output) { Some(self.outputs()) } else { None };
        for (slot, info) in out.iter_mut().zip(infos.iter()) {
            *slot = match (info.var, o) {
                (Var::F1, Some(o)) => o.f1,
                (Var::F2, Some(o)) => o.f2,
                (Var::Y, Some(o)) => o.y,
                (v, _) => self.get_real(v),
            };
        }
        Ok(())
    }

    /// Reads several Integer variables.
    pub fn get_integers(&self, vrs: &[u32], out: &mut [i32]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Integer)?;
        for (slot, info) in out.iter_mut().zip(infos.iter()) {
            *slot = match info.var {
                Var::Memory => self.memory,
                Var::InputExtrapolation => self.extrapolation,
                v => return Err(FmiError::arg(format!("variable {} is not an Integer", v.info().name))),
            };
        }
        Ok(())
    }

    /// May `info` be set in the current state? (FMI 2.0 section 4.2.4 / Table of 2.2.7)
    fn check_settable(&self, info: &VarInfo) -> FmiResult<()> {
        let name = info.name;
        match info.causality {
            Causality::Output => Err(FmiError::arg(format!(
                "variable {name} is an output (causality=output) and cannot be set"
            ))),
            Causality::Parameter => match self.state {
                State::Instantiated | State::InitializationMode => Ok(()),
                s => Err(FmiError::arg(format!(
                    "variable {name} is a fixed parameter: it can only be set before fmi2ExitInitializationMode (state is {s})"
                ))),
            },
            Causality::Input => Ok(()),
        }
    }

    /// Sets several Real variables: all are checked (value reference, causality in this
    /// state, finite value) before any is changed.
    ///
    /// One pass over the arrays for the call of every communication step (finite values of
    /// x1, x2, resolved by comparing with their value references): anything else
    /// (parameters, unknown references, a value to reject) goes through
    /// [`Model::set_reals_general`] from the unchanged state, with the order of the checks
    /// and their messages as always.
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> FmiResult<()> {
        let mut x = self.x;
        for (&vr, &v) in vrs.iter().zip(values) {
            match input_of_vr(vr) {
                Some(i) if v.is_finite() => x[i] = v,
                _ => return self.set_reals_general(vrs, values),
            }
        }
        self.x = x;
        Ok(())
    }

    /// [`Model::set_reals`] for any value references: all looked up first (an unknown one is
    /// an error), then per variable in order its causality in this state and a finite value;
    /// the values are staged and applied only when all are accepted.
    #[cold]
    #[inline(never)]
    fn set_reals_general(&mut self, vrs: &[u32], values: &[f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        // staged copies: nothing changes unless all are accepted
        let (mut x, mut p, mut max_step, mut horizon) = (self.x, self.params, self.max_step, self.horizon);
        for (info, &v) in infos.iter().zip(values) {
            self.check_settable(info)?;
            if !v.is_finite() {
                return Err(FmiError::arg(format!(
                    "{} = {v} is not usable: allowed a finite value (no NaN or Inf)",
                    info.name
                )));
            }
            match info.var {
                Var::X1 => x[0] = v,
                Var::X2 => x[1] = v,
                Var::M => p.m = v,
                Var::K1 => p.k1 = v,
                Var::K2 => p.k2 = v,
                Var::C1 => p.c1 = v,
                Var::C2 => p.c2 = v,
                Var::Alpha1 => p.alpha1 = v,
                Var::Alpha2 => p.alpha2 = v,
                Var::MaxStep => max_step = v,
                Var::Horizon => horizon = v,
                Var::F1 | Var::F2 | Var::Y | Var::Memory | Var::InputExtrapolation => unreachable!("check_settable rejects outputs; Memory and InputExtrapolation are Integers"),
            }
        }
        (self.x, self.params, self.max_step, self.horizon) = (x, p, max_step, horizon);
        Ok(())
    }

    /// Sets several Integer variables (checked first; the ranges of `memory` and
    /// `input_extrapolation` are validated at fmi2ExitInitializationMode like every parameter).
    pub fn set_integers(&mut self, vrs: &[u32], values: &[i32]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Integer)?;
        for info in infos.iter() {
            self.check_settable(info)?;
        }
        for (info, &v) in infos.iter().zip(values) {
            match info.var {
                Var::Memory => self.memory = v,
                Var::InputExtrapolation => self.extrapolation = v,
                _ => unreachable!("lookup returns Integer variables only"),
            }
        }
        Ok(())
    }

    /// fmi2SetRealInputDerivatives: orders 1 and 2, inputs only, finite values; everything
    /// is checked before anything is set (nothing is changed by a rejected call).
    ///
    /// An order-1 value replaces the slope and clears the second derivative (a master that
    /// sends order 1 only never keeps a stale one); order-2 values are applied after the
    /// order-1 ones, so both may come in one call, or order 2 in a call after order 1.
    ///
    /// The call of a master's stepping loop (finite slopes of x1, x2, resolved by comparing
    /// with their value references) is set in one pass over the arrays; any other (order 2,
    /// or something to reject) goes through [`Model::set_input_derivatives_general`] from the
    /// unchanged state.
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiResult<()> {
        let saved = (self.dx, self.ddx, self.dx_fresh, self.dx_set);
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(values) {
            match input_of_vr(vr) {
                Some(i) if o == 1 && v.is_finite() => {
                    self.dx[i] = v;
                    self.ddx[i] = 0.0;
                    self.dx_fresh[i] = true;
                    self.dx_set[i] = true;
                }
                _ => {
                    (self.dx, self.ddx, self.dx_fresh, self.dx_set) = saved;
                    return self.set_input_derivatives_general(vrs, orders, values);
                }
            }
        }
        Ok(())
    }

    /// [`Model::set_input_derivatives`] for any arguments: all value references looked up
    /// first (an unknown one is an error), then per element in order a non-input, the
    /// order, the value; once all are accepted the order-1 values, then the order-2 values.
    #[cold]
    #[inline(never)]
    fn set_input_derivatives_general(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        for ((info, &o), &v) in infos.iter().zip(orders).zip(values) {
            if input_index(info.var).is_none() || (o != 1 && o != 2) || !v.is_finite() {
                return Err(Self::input_derivative_error(vrs, orders, values));
            }
        }
        for pass in [1, 2] {
            for ((info, &o), &v) in infos.iter().zip(orders).zip(values) {
                if o != pass {
                    continue;
                }
                let i = input_index(info.var).expect("checked above");
                if o == 1 {
                    self.dx[i] = v;
                    self.ddx[i] = 0.0;
                    self.dx_fresh[i] = true;
                } else {
                    self.ddx[i] = v;
                }
                self.dx_set[i] = true;
            }
        }
        Ok(())
    }

    /// The error of a rejected fmi2SetRealInputDerivatives (known value references, at
    /// least one element rejected): the first in the array, per element a non-input, then
    /// the order, then the value.
    #[cold]
    #[inline(never)]
    fn input_derivative_error(vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiError {
        for ((&vr, &o), &v) in vrs.iter().zip(orders).zip(values) {
            let info = vars::real_var(vr).expect("checked by the caller");
            if input_index(info.var).is_none() {
                return FmiError::arg(format!("{} is not an input: derivatives can only be set for x1, x2", info.name));
            }
            if o != 1 && o != 2 {
                return FmiError::arg(format!(
                    "derivative order {o} of {} is not supported: allowed orders 1 and 2 (canInterpolateInputs; order 2 is this FMU's extension, see its documentation)",
                    info.name
                ));
            }
            if !v.is_finite() {
                return FmiError::arg(format!("derivative of {} = {v} is not usable: allowed a finite value", info.name));
            }
        }
        FmiError::internal("fmi2SetRealInputDerivatives: rejected without a reason (a bug of the FMU)")
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> FmiResult<()> {
        if !start.is_finite() {
            return Err(FmiError::arg(format!("startTime = {start} is not finite")));
        }
        if let Some(t) = stop {
            if !t.is_finite() || t < start {
                return Err(FmiError::arg(format!("stopTime = {t} is not usable: allowed a finite stopTime >= startTime = {start}")));
            }
        }
        if let Some(tol) = tolerance {
            if !tol.is_finite() || tol <= 0.0 {
                return Err(FmiError::arg(format!("tolerance = {tol} is not usable: allowed a finite tolerance > 0")));
            }
        }
        self.tolerance = tolerance;
        self.start_time = start;
        self.time = start;
        self.stop_time = stop;
        Ok(())
    }

    /// The solver settings from the parameters (memory and horizon checked here; max_step by
    /// Settings::validate).
    pub fn settings(&self) -> FmiResult<Settings> {
        let memory = match self.memory {
            1 => Memory::Compressed,
            2 => Memory::Full,
            v => {
                return Err(FmiError::arg(format!(
                    "parameter memory = {v} is out of range: allowed 1 (compressed) or 2 (full)"
                )))
            }
        };
        if !(self.horizon.is_finite() && self.horizon >= 0.0) {
            return Err(FmiError::arg(format!(
                "parameter horizon = {} is out of range: allowed finite horizon >= 0 [s] (0 = derived from the stop time)",
                self.horizon
            )));
        }
        let mut s = Settings { max_step: self.max_step, memory, ..Settings::default() };
        if self.max_step.is_finite() && self.max_step > 0.0 {
            let span = if self.horizon > 0.0 {
                Some(self.horizon)
            } else {
                self.stop_time.map(|t| t - self.start_time)
            };
            if let Some(span) = span {
                s.horizon_steps = horizon_steps(span, self.max_step);
                if s.horizon_steps.is_nan() || s.horizon_steps > MAX_HORIZON_STEPS {
                    // in the FMU's own terms: the parameters (horizon, max_step [s]) or the stop time that would work
                    let (what, fix) = if self.horizon > 0.0 {
                        (format!("parameter horizon = {:e} s", self.horizon), "set horizon")
                    } else {
                        (format!("the stop time span {span:e} s of fmi2SetupExperiment"), "give a stop time (or parameter horizon)")
                    };
                    let span_max = (MAX_HORIZON_STEPS - 1024.0) / 2.0 * self.max_step;
                    let max_step_min = round_up(2.0 * span / (MAX_HORIZON_STEPS - 1024.0));
                    return Err(FmiError::arg(format!(
                        "{what} needs {:e} internal steps of max_step = {:e} s: allowed at most {MAX_HORIZON_STEPS:e} internal steps; {fix} <= {span_max:.3e} s after startTime, or raise parameter max_step to >= {max_step_min:.3e} s",
                        s.horizon_steps,
                        self.max_step,
                    )));
                }
            }
        }
        Ok(s)
    }

    /// fmi2ExitInitializationMode: validates parameters and settings, creates the isolator
    /// at rest in static equilibrium with the current inputs. On a validation failure the
    /// instance stays in initialization mode (fix the parameter and call again).
    pub fn exit_initialization(&mut self) -> FmiResult<()> {
        self.params.validate().map_err(|e| FmiError::arg(e.to_string()))?;
        self.check_extrapolation()?;
        let s = self.settings()?;
        s.validate(&self.params).map_err(|e| FmiError::arg(e.to_string()))?;
        let iso = Isolator::new(&self.params, &s, self.start_time, self.x[0], self.x[1])
            .map_err(|e| FmiError::arg(e.to_string()))?;
        self.time = iso.time();
        self.isolator = Some(iso);
        Ok(())
    }

    /// fmi2DoStep: checks the communication point, the step size and the stop time, then
    /// integrates exactly to `t + h` with the inputs continued along their derivatives.
    pub fn do_step(&mut self, t: f64, h: f64) -> FmiResult<()> {
        // the checks of every step inline, their messages in cold functions (`arg_error`)
        if !t.is_finite() || (t - self.time).abs() > time_tol(self.time) {
            return Err(arg_error(|| format!(
                "currentCommunicationPoint = {t:e} does not match the time of the FMU {:e}",
                self.time
            )));
        }
        if !(h > 0.0 && h < f64::INFINITY) {
            // (finite and > 0)
            return Err(arg_error(|| format!(
                "communicationStepSize = {h:e} is not usable: allowed a finite step > 0"
            )));
        }
        if let Some(stop) = self.stop_time {
            if self.time + h > stop + time_tol(stop) {
                return Err(arg_error(|| format!(
                    "a step of {h:e} s from t = {:e} would pass the stop time {stop:e} given in fmi2SetupExperiment",
                    self.time
                )));
            }
        }
        // the horizon set by the user, in seconds after startTime, is checked here in the
        // FMU's terms (the stepper's own limit, 2 horizon/max_step + 1024 internal steps,
        // lies up to ~3x further and would name its internal step count)
        let horizon_end = self.start_time + self.horizon;
        if self.horizon > 0.0 && self.time + h > horizon_end + time_tol(horizon_end) {
            return Err(arg_error(|| format!(
                "a step of {h:e} s from t = {:e} s would pass the design horizon of the compressed memory: parameter horizon = {:e} s after startTime = {} s; set horizon >= {:.3e} s (the length of the whole run) or horizon = 0 to derive it from the stop time of fmi2SetupExperiment",
                self.time,
                self.horizon,
                self.start_time,
                round_up(self.time + h - self.start_time)
            )));
        }
        let (dx, ddx) = self.step_derivatives(t, h);
        let input = Input { x: self.x, dx, ddx };
        let Some(iso) = self.isolator.as_mut() else {
            return Err(FmiError::internal("no isolator: fmi2ExitInitializationMode was not completed"));
        };
        // the master's own communication point: its arithmetic, not ours, defines the time
        // a step the stepper refuses (too short to advance the time, past the design horizon,
        // non-finite input) is refused before anything changes: an argument error
        if let Err(e) = iso.advance_to(t + h, &input) {
            let design_steps = iso.settings().horizon_steps;
            return Err(self.step_error(e, t, h, design_steps));
        }
        let t_end = iso.time();
        self.samples = [Some((t, input.x)), self.samples[0]];
        // the input continues along its Taylor polynomial (the master's derivatives or the
        // extrapolation's) until it is set again: the value the stepper continued it to
        // (`inputs_now`, so the outputs read before the next fmi2SetReal are the pending
        // level's own, without a re-solve)
        self.x = iso.inputs_now();
        for i in 0..2 {
            self.dx[i] = input.dx[i] + input.ddx[i] * h;
            self.ddx[i] = input.ddx[i];
        }
        self.time = t_end;
        self.dx_fresh = [false; 2];
        Ok(())
    }

    /// The error of a step the stepper refused, in the FMU's terms.
    #[cold]
    #[inline(never)]
    fn step_error(&self, e: Error, t: f64, h: f64, design_steps: f64) -> FmiError {
        match e {
            // without horizon and stop time the stepper's default design horizon applies
            Error::Step { ref reason, .. } if reason.contains("design horizon") && self.horizon == 0.0 && self.stop_time.is_none() => FmiError::arg(format!(
                "fmi2DoStep(t = {t:e}, h = {h:e}): the run would pass the design horizon of the compressed memory ({design_steps:e} internal steps, the default when neither parameter horizon nor a stop time is given): set parameter horizon to the length of the run in s (e.g. horizon = {:.3e} s or more) or give fmi2SetupExperiment a stop time",
                round_up(2.0 * (t + h - self.start_time))
            )),
            Error::Step { .. } | Error::Input { .. } => FmiError::arg(format!("fmi2DoStep(t = {t:e}, h = {h:e}): {e}")),
            e => FmiError::internal(format!("the solver failed: {e}")),
        }
    }

    /// `input_extrapolation` in its range.
    fn check_extrapolation(&self) -> FmiResult<()> {
        match self.extrapolation {
            0..=2 => Ok(()),
            v => Err(FmiError::arg(format!(
                "parameter input_extrapolation = {v} is out of range: allowed 0 (hold), 1 (linear) or 2 (quadratic extrapolation)"
            ))),
        }
    }

    /// The first and second derivatives of the inputs over the step from the communication
    /// point `t`: the master's where it set them (fmi2SetRealInputDerivatives); otherwise,
    /// with `input_extrapolation` = 1 or 2, those of the polynomial through the inputs now
    /// and at the last one or two communication points (fewer at the start: the first step
    /// holds the input, the second is linear); with 0, the input is held.
    ///
    /// An extrapolation that would not stay finite over the step `h` (an absurd step or
    /// jump of the samples) falls back to holding that input.
    fn step_derivatives(&self, t: f64, h: f64) -> ([f64; 2], [f64; 2]) {
        let (mut d, mut dd) = (self.dx, self.ddx);
        if self.dx_set == [true; 2] {
            // the master's derivatives for both inputs: nothing to extrapolate
            return (d, dd);
        }
        for i in 0..2 {
            if self.dx_set[i] {
                continue;
            }
            let x0 = self.x[i];
            let (mut d1, mut d2) = (0.0, 0.0);
            if self.extrapolation >= 1 {
                if let Some((t1, x1)) = self.samples[0].filter(|s| t - s.0 > time_tol(t)) {
                    // divided differences of (t, x0), (t1, x1), (t2, x2)
                    let f01 = (x0 - x1[i]) / (t - t1);
                    d1 = f01;
                    if self.extrapolation == 2 {
                        if let Some((t2, x2)) = self.samples[1].filter(|s| t1 - s.0 > time_tol(t1)) {
                            let f12 = (x1[i] - x2[i]) / (t1 - t2);
                            let f012 = (f01 - f12) / (t - t2);
                            d1 = f01 + f012 * (t - t1);
                            d2 = 2.0 * f012;
                        }
                    }
                }
            }
            let end = x0 + d1 * h + d2 * h * h / 2.0;
            if end.is_finite() && d1.is_finite() && d2.is_finite() {
                d[i] = d1;
                dd[i] = d2;
            } else {
                d[i] = 0.0;
                dd[i] = 0.0;
            }
        }
        (d, dd)
    }

    /// Checks a restored state (from bytes) for values a live instance can hold: every
    /// number finite, times ordered, the Integer parameters in range, and, once the isolator
    /// exists, everything the FMI layer keeps beside it derived again and compared with what
    /// the isolator holds (parameters, solver settings, time), so that an edited state can
    /// neither report values the solver does not use nor drive the solver with settings the
    /// instance never validated. The isolator's own state is rebuilt from its parameters and
    /// settings and checked by the stepper when it is decoded.
    pub fn check_restored(&self) -> Result<(), String> {
        match self.state {
            State::StartAndEnd | State::Fatal | State::StepInProgress => {
                return Err(format!("state {} cannot be restored", self.state))
            }
            State::Instantiated | State::InitializationMode => {
                if self.isolator.is_some() {
                    return Err("isolator present before initialization".into());
                }
            }
            State::StepComplete | State::StepFailed | State::StepCanceled | State::Terminated => {
                if self.isolator.is_none() {
                    return Err(format!("no isolator in state {}", self.state));
                }
            }
            State::Error => {}
        }
        let p = &self.params;
        let reals = [
            ("x1", self.x[0]),
            ("x2", self.x[1]),
            ("der(x1)", self.dx[0]),
            ("der(x2)", self.dx[1]),
            ("der(x1, 2)", self.ddx[0]),
            ("der(x2, 2)", self.ddx[1]),
            ("time", self.time),
            ("start time", self.start_time),
            ("stop time", self.stop_time.unwrap_or(0.0)),
            ("tolerance", self.tolerance.unwrap_or(1.0)),
            ("m", p.m),
            ("k1", p.k1),
            ("k2", p.k2),
            ("c1", p.c1),
            ("c2", p.c2),
            ("alpha1", p.alpha1),
            ("alpha2", p.alpha2),
            ("max_step", self.max_step),
            ("horizon", self.horizon),
        ];
        if let Some((name, v)) = reals.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!("{name} = {v} is not finite"));
        }
        if self.stop_time.is_some_and(|t| t < self.start_time) {
            return Err(format!("stop time {:e} is before the start time {:e}", self.stop_time.unwrap_or(0.0), self.start_time));
        }
        if self.tolerance.is_some_and(|t| t <= 0.0) {
            return Err("tolerance <= 0".into());
        }
        if self.time < self.start_time - time_tol(self.start_time) {
            return Err(format!("time {:e} is before the start time {:e}", self.time, self.start_time));
        }
        let mut later = self.time;
        for (t, x) in self.samples.iter().flatten() {
            if !(t.is_finite() && x.iter().all(|v| v.is_finite())) {
                return Err("an input sample is not finite".into());
            }
            // a step shorter than the time's rounding leaves a sample at the time itself
            if *t < self.start_time - time_tol(self.start_time) || *t > later {
                return Err(format!("the input sample at t = {t:e} is not between the start time and the time {later:e} after it"));
            }
            later = *t;
        }
        if self.samples[0].is_none() && self.samples[1].is_some() {
            return Err("an older input sample without the last one".into());
        }
        if let Some(iso) = &self.isolator {
            p.validate().map_err(|e| e.to_string())?;
            if self.memory != 1 && self.memory != 2 {
                return Err(format!("memory = {} is out of range", self.memory));
            }
            self.check_extrapolation().map_err(|e| e.msg)?;
            if iso.params() != p {
                return Err("the parameters of the FMU do not match the parameters of the solver".into());
            }
            let s = self.settings().map_err(|e| e.msg)?;
            s.validate(p).map_err(|e| e.to_string())?;
            if *iso.settings() != s {
                return Err(format!(
                    "the solver settings {:?} do not match the settings derived from max_step, horizon, memory and the stop time ({s:?})",
                    iso.settings()
                ));
            }
            if iso.time() != self.time {
                return Err("time of the isolator does not match the time of the state".into());
            }
        }
        Ok(())
    }
}

/// `x > 0` rounded up to 3 significant digits (a suggested value that works when printed
/// with `{:.3e}`).
fn round_up(x: f64) -> f64 {
    let e = powf(10f64, log10(x).floor() - 2.0);
    (x / e).ceil() * e
}

/// Number of internal steps for a time span: enough for every communication step to add one
/// partial internal step (up to one per max_step) plus a margin.
pub fn horizon_steps(span: f64, max_step: f64) -> f64 {
    2.0 * (span / max_step).ceil() + 1024.0
}

fn find(vr: u32, base: BaseType) -> Option<&'static VarInfo> {
    match base {
        BaseType::Real => vars::real_var(vr),
        BaseType::Integer => vars::integer_var(vr),
    }
}

/// Value references of one base type, all known (checked by [`lookup`]); iterating gives
/// their variables without allocating.
#[derive(Clone, Copy)]
pub struct Vars<'a> {
    vrs: &'a [u32],
    base: BaseType,
}

impl<'a> Vars<'a> {
    pub fn iter(&self) -> impl Iterator<Item = &'static VarInfo> + 'a {
        let base = self.base;
        self.vrs.iter().map(move |&vr| find(vr, base).expect("checked by lookup"))
    }
    pub fn len(&self) -> usize {
        self.vrs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.vrs.is_empty()
    }
}

/// Looks up value references of one base type; an unknown one is an error naming it (no
/// allocation unless there is an error).
pub fn lookup(vrs: &[u32], base: BaseType) -> FmiResult<Vars<'_>> {
    for &vr in vrs {
        if find(vr, base).is_none() {
            return Err(unknown_vr(vr, base));
        }
    }
    Ok(Vars { vrs, base })
}

/// The error of an unknown value reference: it lists the value references of the type.
#[cold]
#[inline(never)]
fn unknown_vr(vr: u32, base: BaseType) -> FmiError {
    let known: Vec<String> = vars::VARIABLES
        .iter()
        .filter(|v| v.base == base)
        .map(|v| format!("{} ({})", v.vr, v.name))
        .collect();
    FmiError::arg(format!("unknown value reference {vr} for type {base:?}: allowed {}", known.join(", ")))
}
