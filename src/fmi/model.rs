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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// FMI state of the instance
    pub state: State,
    pub params: Params,
    pub max_step: f64,
    /// [s]; 0 = derived from the stop time
    pub horizon: f64,
    /// 1 = compressed, 2 = full
    pub memory: i32,
    /// the inputs x1, x2 at the current time: as set by the master, or, when the master has
    /// not set them since the last step, continued along their derivatives to the current time
    pub x: [f64; 2],
    /// input derivatives (order 1) set by fmi2SetRealInputDerivatives; they apply until they
    /// are set again (or fmi2Reset)
    pub dx: [f64; 2],
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    /// current time (the isolator's own time after initialization)
    pub time: f64,
    /// None before fmi2ExitInitializationMode
    pub isolator: Option<Isolator>,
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
            x: [start_real(Var::X1), start_real(Var::X2)],
            dx: [0.0; 2],
            start_time: vars::DEFAULT_START_TIME.unwrap_or(0.0),
            stop_time: None,
            tolerance: None,
            time: vars::DEFAULT_START_TIME.unwrap_or(0.0),
            isolator: None,
        }
    }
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

impl Model {
    /// Static equilibrium with the current inputs (before the isolator exists).
    fn equilibrium(&self) -> Outputs {
        let p = &self.params;
        let y = p.equilibrium_y(self.x[0], self.x[1]);
        Outputs { f1: p.k1 * (y - self.x[0]), f2: p.k2 * (y - self.x[1]), y }
    }

    /// The outputs at the current time with the current inputs (direct feedthrough of inputs
    /// changed since the last step included).
    /// A zero is reported as +0 (the rest state's F2 = -F1 would otherwise print -0.0).
    pub fn outputs(&self) -> Outputs {
        let o = match &self.isolator {
            Some(iso) => iso.outputs_with(self.x),
            None => self.equilibrium(),
        };
        // x + 0.0 is x for every x except -0.0, which becomes +0.0
        Outputs { f1: o.f1 + 0.0, f2: o.f2 + 0.0, y: o.y + 0.0 }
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
        }
    }

    /// Reads several Real variables (all value references checked first).
    pub fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        // outputs are computed once for the whole call
        let o = if infos.iter().any(|i| i.causality == Causality::Output) { Some(self.outputs()) } else { None };
        for (i, info) in infos.iter().enumerate() {
            out[i] = match (info.var, o) {
                (Var::F1, Some(o)) => o.f1,
                (Var::F2, Some(o)) => o.f2,
                (Var::Y, Some(o)) => o.y,
                (v, _) => self.get_real(v),
            };
        }
        Ok(())
    }

    /// Reads several Integer (Enumeration) variables.
    pub fn get_integers(&self, vrs: &[u32], out: &mut [i32]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Integer)?;
        for (i, info) in infos.iter().enumerate() {
            out[i] = match info.var {
                Var::Memory => self.memory,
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
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        for (info, &v) in infos.iter().zip(values) {
            self.check_settable(info)?;
            if !v.is_finite() {
                return Err(FmiError::arg(format!(
                    "{} = {v} is not usable: allowed a finite value (no NaN or Inf)",
                    info.name
                )));
            }
        }
        for (info, &v) in infos.iter().zip(values) {
            let p = &mut self.params;
            match info.var {
                Var::X1 => self.x[0] = v,
                Var::X2 => self.x[1] = v,
                Var::M => p.m = v,
                Var::K1 => p.k1 = v,
                Var::K2 => p.k2 = v,
                Var::C1 => p.c1 = v,
                Var::C2 => p.c2 = v,
                Var::Alpha1 => p.alpha1 = v,
                Var::Alpha2 => p.alpha2 = v,
                Var::MaxStep => self.max_step = v,
                Var::Horizon => self.horizon = v,
                Var::F1 | Var::F2 | Var::Y | Var::Memory => unreachable!("checked above"),
            }
        }
        Ok(())
    }

    /// Sets several Integer (Enumeration) variables (checked first; the range of `memory` is
    /// validated at fmi2ExitInitializationMode like every parameter).
    pub fn set_integers(&mut self, vrs: &[u32], values: &[i32]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Integer)?;
        for info in &infos {
            self.check_settable(info)?;
        }
        for (info, &v) in infos.iter().zip(values) {
            if info.var == Var::Memory {
                self.memory = v;
            }
        }
        Ok(())
    }

    /// fmi2SetRealInputDerivatives: order 1 only, inputs only, finite values.
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> FmiResult<()> {
        let infos = lookup(vrs, BaseType::Real)?;
        let mut idx = Vec::with_capacity(infos.len());
        for ((info, &o), &v) in infos.iter().zip(orders).zip(values) {
            let i = input_index(info.var).ok_or_else(|| {
                FmiError::arg(format!("{} is not an input: derivatives can only be set for x1, x2", info.name))
            })?;
            if o != 1 {
                return Err(FmiError::arg(format!(
                    "derivative order {o} of {} is not supported: allowed order 1 (canInterpolateInputs)",
                    info.name
                )));
            }
            if !v.is_finite() {
                return Err(FmiError::arg(format!(
                    "derivative of {} = {v} is not usable: allowed a finite value",
                    info.name
                )));
            }
            idx.push((i, v));
        }
        for (i, v) in idx {
            self.dx[i] = v;
        }
        Ok(())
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
        if !t.is_finite() || (t - self.time).abs() > time_tol(self.time) {
            return Err(FmiError::arg(format!(
                "currentCommunicationPoint = {t:e} does not match the time of the FMU {:e}",
                self.time
            )));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(FmiError::arg(format!(
                "communicationStepSize = {h:e} is not usable: allowed a finite step > 0"
            )));
        }
        if let Some(stop) = self.stop_time {
            if self.time + h > stop + time_tol(stop) {
                return Err(FmiError::arg(format!(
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
            return Err(FmiError::arg(format!(
                "a step of {h:e} s from t = {:e} s would pass the design horizon of the compressed memory: parameter horizon = {:e} s after startTime = {} s; set horizon >= {:.3e} s (the length of the whole run) or horizon = 0 to derive it from the stop time of fmi2SetupExperiment",
                self.time,
                self.horizon,
                self.start_time,
                round_up(self.time + h - self.start_time)
            )));
        }
        let iso = self
            .isolator
            .as_mut()
            .ok_or_else(|| FmiError::internal("no isolator: fmi2ExitInitializationMode was not completed"))?;
        let design_steps = iso.settings().horizon_steps;
        let input = Input { x: self.x, dx: self.dx, ddx: [0.0; 2] };
        // the master's own communication point: its arithmetic, not ours, defines the time
        // a step the stepper refuses (too short to advance the time, past the design horizon,
        // non-finite input) is refused before anything changes: an argument error
        let (horizon, stop) = (self.horizon, self.stop_time);
        iso.step_to(t + h, &input).map_err(|e| match e {
            // without horizon and stop time the stepper's default design horizon applies
            Error::Step { ref reason, .. } if reason.contains("design horizon") && horizon == 0.0 && stop.is_none() => FmiError::arg(format!(
                "fmi2DoStep(t = {t:e}, h = {h:e}): the run would pass the design horizon of the compressed memory ({design_steps:e} internal steps, the default when neither parameter horizon nor a stop time is given): set parameter horizon to the length of the run in s (e.g. horizon = {:.3e} s or more) or give fmi2SetupExperiment a stop time",
                round_up(2.0 * (t + h - self.start_time))
            )),
            Error::Step { .. } | Error::Input { .. } => FmiError::arg(format!("fmi2DoStep(t = {t:e}, h = {h:e}): {e}")),
            e => FmiError::internal(format!("the solver failed: {e}")),
        })?;
        let t_end = iso.time();
        for i in 0..2 {
            self.x[i] = input.x[i] + input.dx[i] * h;
        }
        self.time = t_end;
        Ok(())
    }

    /// Checks a restored state (from bytes) for values a live instance can hold.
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
        let finite = self.x.iter().chain(&self.dx).all(|v| v.is_finite())
            && self.time.is_finite()
            && self.start_time.is_finite()
            && self.stop_time.map_or(true, f64::is_finite);
        if !finite {
            return Err("non-finite inputs or times".into());
        }
        if let Some(iso) = &self.isolator {
            if iso.time() != self.time {
                return Err("time of the isolator does not match the time of the state".into());
            }
            iso.params().validate().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// `x > 0` rounded up to 3 significant digits (a suggested value that works when printed
/// with `{:.3e}`).
fn round_up(x: f64) -> f64 {
    let e = 10f64.powf(x.log10().floor() - 2.0);
    (x / e).ceil() * e
}

/// Number of internal steps for a time span: enough for every communication step to add one
/// partial internal step (up to one per max_step) plus a margin.
pub fn horizon_steps(span: f64, max_step: f64) -> f64 {
    2.0 * (span / max_step).ceil() + 1024.0
}

/// Looks up value references of one base type; an unknown one is an error naming it.
pub fn lookup(vrs: &[u32], base: BaseType) -> FmiResult<Vec<&'static VarInfo>> {
    vrs.iter()
        .map(|&vr| {
            let v = match base {
                BaseType::Real => vars::real_var(vr),
                BaseType::Integer => vars::integer_var(vr),
            };
            v.ok_or_else(|| {
                let known: Vec<String> = vars::VARIABLES
                    .iter()
                    .filter(|v| v.base == base)
                    .map(|v| format!("{} ({})", v.vr, v.name))
                    .collect();
                FmiError::arg(format!("unknown value reference {vr} for type {base:?}: allowed {}", known.join(", ")))
            })
        })
        .collect()
}
