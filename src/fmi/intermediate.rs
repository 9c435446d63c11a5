//! fmi3DoStep, with FMI 3.0's intermediate update (section 4.2.2, Intermediate Update Mode).
//!
//! Without a callback a communication step is one step of the model, as fmi2DoStep without
//! input derivatives: the inputs over the step are continued as parameter
//! `input_extrapolation` says (FMI 3 has no input derivatives).
//!
//! With the importer's `intermediateUpdate` callback the step runs node by node of the
//! stepper's grid (`t0 + j h`, h = max_step or the stability sub-step): the model steps to
//! the next node inside (t, t + H), then the FMU enters Intermediate Update Mode and calls
//! the importer back with `intermediateUpdateTime` = that node, `intermediateVariableSetRequested
//! = intermediateVariableGetAllowed = intermediateStepFinished = true` and `canReturnEarly =
//! false`. The inputs the importer sets in the call are the samples at the node, exactly as
//! if the node were a communication point of an FMI 2 master (the level at the node is
//! re-solved with them, and the inputs over the next piece are continued from them); inputs
//! it does not set keep their continuation. The last piece ends at t + H, whose inputs the
//! importer sets before the next fmi3DoStep, as usual.
//!
//! No reference to the instance is alive while the callback runs: the importer calls back
//! into the instance (fmi3SetFloat64, fmi3GetFloat64) from it, and each of those calls goes
//! through the boundary ([`call`]) on its own.

use super::cosim::time_tol;
use super::error::FmiError;
use super::instance::{call, resume, Instance};
use super::state::State;
use super::state3::Func3;
use super::types::{fmi2Component, fmi2Status};
use super::types3::*;

/// The importer's intermediate-update callback and what it may do while it runs.
pub struct Callback {
    pub f: unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean, *mut fmi3Boolean, *mut fmi3Float64),
    pub env: fmi3InstanceEnvironment,
    /// the current call allows fmi3Set{VariableType} of inputs
    pub set_requested: bool,
    /// the current call allows fmi3Get{VariableType} and fmi3GetOutputDerivatives
    pub get_allowed: bool,
    /// callbacks made since the instance was created (a test's and a benchmark's figure)
    pub calls: u64,
}

// SAFETY: the callback and its environment are the importer's; FMI 3.0 lets an instance be
// used by one thread at a time, which is all that moving it between threads needs.
unsafe impl Send for Callback {}

/// What fmi3DoStep reports besides its status.
pub struct StepReport<'a> {
    pub event_handling_needed: &'a mut fmi3Boolean,
    pub terminate_simulation: &'a mut fmi3Boolean,
    pub early_return: &'a mut fmi3Boolean,
    pub last_successful_time: &'a mut fmi3Float64,
}

/// The next grid node strictly inside (`from`, `to`) (beyond a millionth of a grid step from
/// either end), if any.
fn next_node(inst: &Instance, from: f64, to: f64) -> Option<f64> {
    let iso = inst.model.isolator.as_ref()?;
    let (t0, h) = (inst.model.start_time, iso.grid_step());
    let margin = (1e-6 * h).max(time_tol(to));
    let mut j = ((from - t0) / h).floor() + 1.0;
    while t0 + j * h <= from + margin {
        j += 1.0;
    }
    let node = t0 + j * h;
    (node < to - margin).then_some(node)
}

/// fmi3DoStep from `t` by `h`.
///
/// # Safety
/// As for [`call`]: `c` is NULL or a live FMI 3 instance, used by one thread at a time (the
/// importer's calls from within its callback are part of this call).
pub(crate) unsafe fn do_step(c: fmi2Component, t: f64, h: f64, report: StepReport<'_>) -> fmi2Status {
    let mut plan = None;
    // SAFETY: the caller's contract.
    let st = unsafe {
        call(c, Func3::DoStep, |i| {
            match &i.intermediate {
                None => i.model.do_step(t, h)?,
                Some(_) => {
                    i.model.check_step(t, h)?;
                    plan = Some(t + h);
                }
            }
            Ok(fmi2Status::fmi2OK)
        })
    };
    if st == fmi2Status::fmi2OK {
        if let Some(end) = plan {
            // SAFETY: the caller's contract.
            let st = unsafe { intermediate_steps(c, end) };
            return finish(c, st, report);
        }
    }
    finish(c, st, report)
}

/// The pieces of a step to `end` with a callback at each node between them.
///
/// # Safety
/// As for [`do_step`].
unsafe fn intermediate_steps(c: fmi2Component, end: f64) -> fmi2Status {
    loop {
        let mut node = None;
        // SAFETY: the caller's contract (the state was checked by do_step; the instance is
        // in Step Mode between the pieces).
        let st = unsafe {
            resume(c, Func3::DoStep, |i| {
                let now = i.model.time;
                match next_node(i, now, end) {
                    Some(n) => {
                        i.model.do_step(now, n - now)?;
                        let cb = i.intermediate.as_mut().expect("checked by do_step");
                        (cb.set_requested, cb.get_allowed) = (true, true);
                        cb.calls += 1;
                        i.model.state = State::IntermediateUpdate;
                        node = Some((i.model.time, cb.f, cb.env));
                    }
                    None => i.model.do_step(now, end - now)?,
                }
                Ok(fmi2Status::fmi2OK)
            })
        };
        let Some((time, f, env)) = node else { return st };
        if st != fmi2Status::fmi2OK {
            return st;
        }
        let (mut early, mut early_time) = (false, time);
        // SAFETY: the importer's callback with its environment (fmi3InstantiateCoSimulation's
        // contract); no reference to the instance is alive during the call.
        unsafe { f(env, time, true, true, true, false, &mut early, &mut early_time) };
        // SAFETY: as above; the callback has returned.
        let st = unsafe {
            resume(c, Func3::DoStep, |i| {
                let cb = i.intermediate.as_mut().expect("checked by do_step");
                (cb.set_requested, cb.get_allowed) = (false, false);
                match i.model.state {
                    State::IntermediateUpdate => {
                        i.model.state = State::StepComplete;
                        Ok(fmi2Status::fmi2OK)
                    }
                    s => Err(FmiError::arg(format!(
                        "a call of the importer during the intermediate update at t = {time:e} s failed (state {s:?}): the step stops there"
                    ))),
                }
            })
        };
        if st != fmi2Status::fmi2OK {
            return st;
        }
    }
}

/// Writes fmi3DoStep's report: no events, no termination request, no early return, the time
/// reached (also after an error: the instance's time).
fn finish(c: fmi2Component, st: fmi2Status, report: StepReport<'_>) -> fmi2Status {
    *report.event_handling_needed = false;
    *report.terminate_simulation = false;
    *report.early_return = false;
    if !c.is_null() {
        // SAFETY: `c` passed the boundary's checks in do_step (or is rejected there before
        // any use); reading the time through a shared reference while no other is alive.
        if let Some(t) = unsafe { super::instance::time_of(c) } {
            *report.last_successful_time = t;
        }
    }
    st
}
