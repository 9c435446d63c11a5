//! The 34 FMI 2.0 co-simulation functions, each a few lines over [`call`] (the boundary
//! helper) and the safe [`Model`](super::model::Model).
//!
//! # Safety
//! Every function follows FMI 2.0: pointer arguments are NULL (rejected where the standard
//! requires a value) or valid for the sizes given.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use super::instance::{self, call, free_snapshot, guard, new_snapshot, slice, slice_mut, snapshot, text};
use super::model::FmiError;
use super::snapshot;
use super::state::{Func, State};
use super::types::*;
use fmi2Status::*;
use libc::size_t;

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const fmi2Char {
    b"default\0".as_ptr() as *const fmi2Char
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const fmi2Char {
    b"2.0\0".as_ptr() as *const fmi2Char
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: fmi2Component, on: fmi2Boolean, n: size_t, cats: *const fmi2String) -> fmi2Status {
    call(c, Func::SetDebugLogging, |i| {
        let list = if n == 0 {
            None
        } else {
            let ptrs = slice(cats, n, "categories")?;
            let mut v = Vec::with_capacity(n);
            for (k, &p) in ptrs.iter().enumerate() {
                v.push(text(p).ok_or_else(|| FmiError::arg(format!("categories[{k}] is NULL")))?);
            }
            Some(v)
        };
        i.logger.set(on != fmi2False, list.as_deref()).map_err(FmiError::arg)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    guard(std::ptr::null_mut(), || instance::instantiate(name, fmu_type, guid, resource_location, functions, logging_on))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    instance::free_instance(c)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    tol_defined: fmi2Boolean,
    tol: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    call(c, Func::SetupExperiment, |i| {
        let tol = (tol_defined != fmi2False).then_some(tol);
        let stop = (stop_defined != fmi2False).then_some(stop);
        i.model.setup_experiment(tol, start, stop)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    call(c, Func::EnterInitializationMode, |i| {
        i.model.state = State::InitializationMode;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    call(c, Func::ExitInitializationMode, |i| {
        i.model.exit_initialization()?;
        i.model.state = State::StepComplete;
        i.logger.event(&format!("fmi2ExitInitializationMode: at rest in static equilibrium at t = {:e}", i.model.time));
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    call(c, Func::Terminate, |i| {
        i.model.state = State::Terminated;
        i.logger.event("fmi2Terminate");
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    call(c, Func::Reset, |i| {
        i.reset();
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *mut fmi2Real) -> fmi2Status {
    call(c, Func::GetReal, |i| {
        i.model.get_reals(slice(vr, n, "vr")?, slice_mut(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *mut fmi2Integer) -> fmi2Status {
    call(c, Func::GetInteger, |i| {
        i.model.get_integers(slice(vr, n, "vr")?, slice_mut(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

/// No Boolean variables: any value reference is unknown.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *mut fmi2Boolean) -> fmi2Status {
    call(c, Func::GetBoolean, |_| no_variables("Boolean", slice(vr, n, "vr")?, slice_mut(v, n, "value")?.len()))
}

/// No String variables: any value reference is unknown.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *mut fmi2String) -> fmi2Status {
    call(c, Func::GetString, |_| no_variables("String", slice(vr, n, "vr")?, slice_mut(v, n, "value")?.len()))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *const fmi2Real) -> fmi2Status {
    call(c, Func::SetReal, |i| {
        i.model.set_reals(slice(vr, n, "vr")?, slice(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *const fmi2Integer) -> fmi2Status {
    call(c, Func::SetInteger, |i| {
        i.model.set_integers(slice(vr, n, "vr")?, slice(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *const fmi2Boolean) -> fmi2Status {
    call(c, Func::SetBoolean, |_| no_variables("Boolean", slice(vr, n, "vr")?, slice(v, n, "value")?.len()))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: fmi2Component, vr: *const fmi2ValueReference, n: size_t, v: *const fmi2String) -> fmi2Status {
    call(c, Func::SetString, |_| no_variables("String", slice(vr, n, "vr")?, slice(v, n, "value")?.len()))
}

fn no_variables(ty: &str, vrs: &[u32], _n: usize) -> Result<fmi2Status, FmiError> {
    match vrs.first() {
        None => Ok(fmi2OK),
        Some(vr) => Err(FmiError::arg(format!("unknown value reference {vr} for type {ty}: the FMU has no {ty} variables"))),
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    call(c, Func::GetFMUstate, |i| {
        let s = s.as_mut().ok_or_else(|| FmiError::arg("FMUstate pointer is NULL"))?;
        if s.is_null() {
            *s = new_snapshot(i.model.clone());
        } else {
            snapshot(*s)?.model.clone_from(&i.model); // reuse, as FMI 2.0 allows (and its buffers)
        }
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
    call(c, Func::SetFMUstate, |i| {
        i.restore(&snapshot(s)?.model);
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    call(c, Func::FreeFMUstate, |_| {
        let s = s.as_mut().ok_or_else(|| FmiError::arg("FMUstate pointer is NULL"))?;
        if !s.is_null() {
            snapshot(*s)?;
            free_snapshot(*s);
            *s = std::ptr::null_mut();
        }
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, s: fmi2FMUstate, size: *mut size_t) -> fmi2Status {
    call(c, Func::SerializedFMUstateSize, |_| {
        let size = size.as_mut().ok_or_else(|| FmiError::arg("size is NULL"))?;
        *size = snapshot::serialized_size(&snapshot(s)?.model).map_err(FmiError::arg)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: fmi2Component, s: fmi2FMUstate, bytes: *mut fmi2Byte, size: size_t) -> fmi2Status {
    call(c, Func::SerializeFMUstate, |_| {
        let b = instance::Instance::bytes_of(&snapshot(s)?.model)?;
        if size < b.len() {
            return Err(FmiError::arg(format!("buffer of {size} bytes is too small: the state needs {}", b.len())));
        }
        slice_mut(bytes as *mut u8, b.len(), "serializedState")?.copy_from_slice(&b);
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: fmi2Component, bytes: *const fmi2Byte, size: size_t, s: *mut fmi2FMUstate) -> fmi2Status {
    call(c, Func::DeSerializeFMUstate, |_| {
        let s = s.as_mut().ok_or_else(|| FmiError::arg("FMUstate pointer is NULL"))?;
        let m = snapshot::from_bytes(slice(bytes as *const u8, size, "serializedState")?).map_err(FmiError::arg)?;
        if s.is_null() {
            *s = new_snapshot(m);
        } else {
            snapshot(*s)?.model = m; // reuse a state of this FMU, like fmi2GetFMUstate
        }
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    unknown: *const fmi2ValueReference,
    nu: size_t,
    known: *const fmi2ValueReference,
    nk: size_t,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    call(c, Func::GetDirectionalDerivative, |i| {
        i.model.directional_derivative(slice(unknown, nu, "vUnknown_ref")?, slice(known, nk, "vKnown_ref")?, slice(dv_known, nk, "dvKnown")?, slice_mut(dv_unknown, nu, "dvUnknown")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: size_t,
    order: *const fmi2Integer,
    v: *const fmi2Real,
) -> fmi2Status {
    call(c, Func::SetRealInputDerivatives, |i| {
        i.model.set_input_derivatives(slice(vr, n, "vr")?, slice(order, n, "order")?, slice(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: size_t,
    order: *const fmi2Integer,
    v: *mut fmi2Real,
) -> fmi2Status {
    call(c, Func::GetRealOutputDerivatives, |i| {
        i.model.output_derivatives(slice(vr, n, "vr")?, slice(order, n, "order")?, slice_mut(v, n, "value")?)?;
        Ok(fmi2OK)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(c: fmi2Component, t: fmi2Real, h: fmi2Real, _no_set_prior: fmi2Boolean) -> fmi2Status {
    call(c, Func::DoStep, |i| {
        i.model.do_step(t, h)?;
        Ok(fmi2OK)
    })
}

/// Steps are synchronous (canRunAsynchronuously = false): an instance is never in
/// StepInProgress, so the table rejects every call as an illegal call sequence.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    call(c, Func::CancelStep, |_| Err(FmiError::arg("no asynchronous step to cancel")))
}

fn discard(i: &instance::Instance, what: &str) -> Result<fmi2Status, FmiError> {
    i.logger.log(fmi2Discard, "logStatusDiscard", &format!("{what}: status not available (steps are synchronous and never pending)"));
    Ok(fmi2Discard)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, _kind: fmi2StatusKind, v: *mut fmi2Status) -> fmi2Status {
    call(c, Func::GetStatus, |i| {
        v.as_mut().ok_or_else(|| FmiError::arg("value is NULL"))?;
        discard(i, "fmi2GetStatus")
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, v: *mut fmi2Real) -> fmi2Status {
    call(c, Func::GetRealStatus, |i| {
        let v = v.as_mut().ok_or_else(|| FmiError::arg("value is NULL"))?;
        if kind == fmi2LastSuccessfulTime {
            *v = i.model.time;
            Ok(fmi2OK)
        } else {
            discard(i, "fmi2GetRealStatus")
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, _kind: fmi2StatusKind, v: *mut fmi2Integer) -> fmi2Status {
    call(c, Func::GetIntegerStatus, |i| {
        v.as_mut().ok_or_else(|| FmiError::arg("value is NULL"))?;
        discard(i, "fmi2GetIntegerStatus")
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, kind: fmi2StatusKind, v: *mut fmi2Boolean) -> fmi2Status {
    call(c, Func::GetBooleanStatus, |i| {
        let v = v.as_mut().ok_or_else(|| FmiError::arg("value is NULL"))?;
        if kind == fmi2Terminated {
            *v = fmi2False; // the slave never asks to terminate
            Ok(fmi2OK)
        } else {
            discard(i, "fmi2GetBooleanStatus")
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, _kind: fmi2StatusKind, v: *mut fmi2String) -> fmi2Status {
    call(c, Func::GetStringStatus, |i| {
        v.as_mut().ok_or_else(|| FmiError::arg("value is NULL"))?;
        discard(i, "fmi2GetStringStatus")
    })
}
