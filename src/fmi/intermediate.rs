//! fmi3DoStep, with FMI 3.0's intermediate update (section 4.2.2, Intermediate Update Mode).
//!
//! Without a callback a communication step is one step of the model, as fmi2DoStep without
//! input derivatives: the inputs over the step are continued as parameter
//! `input_extrapolation` says (FMI 3 has no input derivatives).
//!
//! With the importer's `intermediateUpdate` callback the step runs node by node of the
//! stepper's grid (`t0 + j h`, h = max_step or the stability sub-step), and the last piece
//! to t + H. Before it solves a piece the FMU enters Intermediate Update Mode and calls the
//! importer back for the inputs at the piece's end, as an implicit internal solver would:
//! `intermediateUpdateTime` = the node (t < node <= t + H), `intermediateVariableSetRequested
//! = true`, `intermediateVariableGetAllowed = false` and `intermediateStepFinished = false`
//! (the step to the node is being computed), `canReturnEarly = false`. The inputs over the
//! piece are then the chord from the inputs at its start to the values the importer set,
//! exactly what an FMI 2 master gives with fmi2SetRealInputDerivatives (slope = chord) and
//! the next sample; so a step of any size H is as accurate as FMI 2 at H = max_step with
//! such derivatives. An input the importer does not set keeps its continuation (the slope of
//! its last chord, or `input_extrapolation` before it was ever set; with
//! `input_extrapolation = 0` the value set last remains, FMI 3.0's default rule). The inputs
//! the importer sets at t + H after fmi3DoStep returns are taken as the samples there, as
//! usual (the same values as in the last callback change nothing).
//!
//! No reference to the instance is alive while the callback runs: the importer calls back
//! into the instance (fmi3SetFloat64, fmi3GetFloat64) from it, and each of those calls goes
//! through the boundary ([`call`]) on its own.

use super::cosim::time_tol;
use super::error::{FmiError, FmiResult};
use super::instance::{call, resume, Instance};
use super::state::State;
use super::state3::Func3;
use super::types::{fmi2Component, fmi2Status};
use super::types3::*;
use super::vars::{input_of_vr, INPUTS, N_INPUTS};
pub use super::callback3::Callback;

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

/// The pieces of a step to `end`, each from a node to the next (or to `end`), with a
/// callback for the inputs at the piece's end before it is solved.
///
/// # Safety
/// As for [`do_step`].
unsafe fn intermediate_steps(c: fmi2Component, end: f64) -> fmi2Status {
    loop {
        let mut piece = None;
        // SAFETY: the caller's contract (the state was checked by do_step; the instance is
        // in Step Mode between the pieces).
        let st = unsafe {
            resume(c, Func3::DoStep, |i| {
                let now = i.model.time;
                let next = next_node(i, now, end).unwrap_or(end);
                let x = i.model.x;
                let cb = i.intermediate.as_mut().expect("checked by do_step");
                (cb.set_requested, cb.get_allowed, cb.inputs_set, cb.start_inputs) = (true, false, [false; N_INPUTS], x);
                cb.calls += 1;
                i.model.state = State::IntermediateUpdate;
                piece = Some((now, next, cb.f, cb.env));
                Ok(fmi2Status::fmi2OK)
            })
        };
        let Some((now, next, f, env)) = piece else { return st };
        if st != fmi2Status::fmi2OK {
            return st;
        }
        let (mut early, mut early_time) = (false, next);
        // SAFETY: the importer's callback with its environment (fmi3InstantiateCoSimulation's
        // contract); no reference to the instance is alive during the call. The FMU is about
        // to solve the node `next`: the step to it is not finished, nothing to get yet.
        unsafe { f(env, next, true, false, false, false, &mut early, &mut early_time) };
        // SAFETY: as above; the callback has returned.
        let st = unsafe { resume(c, Func3::DoStep, |i| solve_piece(i, now, next)) };
        if st != fmi2Status::fmi2OK || next == end {
            return st;
        }
    }
}

/// After the callback for `next`: the inputs the importer set are the samples at `next`;
/// the piece from `now` runs along the chord from the inputs at `now` to them (an input the
/// importer did not set keeps its continuation: the last chord's slope, or
/// `input_extrapolation` before any), then the samples are set at `next` as a master would.
fn solve_piece(i: &mut Instance, now: f64, next: f64) -> FmiResult<fmi2Status> {
    let cb = i.intermediate.as_mut().expect("checked by do_step");
    (cb.set_requested, cb.get_allowed) = (false, false);
    let (set, x0) = (cb.inputs_set, cb.start_inputs);
    if i.model.state != State::IntermediateUpdate {
        return Err(FmiError::arg(format!(
            "a call of the importer during the intermediate update for t = {next:e} s failed (state {:?}): the step stops at t = {now:e} s",
            i.model.state
        )));
    }
    i.model.state = State::StepComplete;
    let x1 = i.model.x;
    i.model.x = x0;
    let (mut vrs, mut slopes, mut n) = ([0u32; N_INPUTS], [0.0; N_INPUTS], 0);
    for k in (0..N_INPUTS).filter(|&k| set[k]) {
        (vrs[n], slopes[n]) = (INPUTS[k].info().vr, (x1[k] - x0[k]) / (next - now));
        n += 1;
    }
    i.model.set_input_derivatives(&vrs[..n], &[1; N_INPUTS][..n], &slopes[..n])?;
    i.model.do_step(now, next - now)?;
    let mut values = [0.0; N_INPUTS];
    for (v, &vr) in values.iter_mut().zip(&vrs[..n]) {
        *v = x1[input_of_vr(vr).expect("an input")];
    }
    i.model.set_reals(&vrs[..n], &values[..n])?;
    Ok(fmi2Status::fmi2OK)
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
