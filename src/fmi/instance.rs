//! The instance behind an `fmi2Component` and the ONE boundary helper every export goes
//! through: null and liveness check of the component, the state-machine table, catch_unwind,
//! `Result<fmi2Status, FmiError>` -> `fmi2Status`, logging of every error.
//!
//! No global mutable state: everything an instance needs lives in its [`Instance`].

use super::logger::Logger;
use super::model::{FmiError, FmiResult, Model};
use super::snapshot::{self, Snapshot, SNAPSHOT_MAGIC};
use super::state::{Func, State};
use super::types::*;
use super::vars::{GUID, MODEL_IDENTIFIER};
use std::any::Any;
use std::ffi::CStr;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Marks a live instance (cleared when it is freed).
pub const INSTANCE_MAGIC: u64 = 0x4652_4953_4f49_4e53;

/// One FMU instance.
pub struct Instance {
    magic: u64,
    pub name: String,
    pub logger: Logger,
    pub resource_location: Option<String>,
    pub model: Model,
}

fn panic_text(p: &(dyn Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// Runs `body` so that no panic unwinds into C; a panic yields `fallback`.
pub fn guard<T>(fallback: T, body: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(fallback)
}

/// The boundary helper of every function that takes an `fmi2Component`.
pub fn call(c: fmi2Component, f: Func, body: impl FnOnce(&mut Instance) -> FmiResult<fmi2Status>) -> fmi2Status {
    guard(fmi2Status::fmi2Error, || {
        if c.is_null() {
            return fmi2Status::fmi2Error;
        }
        // SAFETY: a non-NULL component must be a pointer returned by fmi2Instantiate and not
        // yet freed (FMI 2.0); the magic number catches most violations of that.
        let inst = unsafe { &mut *(c as *mut Instance) };
        if inst.magic != INSTANCE_MAGIC {
            return fmi2Status::fmi2Error;
        }
        let state = inst.model.state;
        if !f.allowed_in(state) {
            inst.logger.error(&format!("Illegal call sequence: {} not allowed in state {state}", f.name()));
            if state != State::Fatal {
                inst.model.state = State::Error;
            }
            return fmi2Status::fmi2Error;
        }
        let r = &mut *inst;
        match catch_unwind(AssertUnwindSafe(move || body(r))) {
            Ok(Ok(s)) => {
                if s == fmi2Status::fmi2OK && inst.logger.is_enabled("logAll") {
                    inst.logger.log(s, "logAll", &format!("{}: ok (state {}, t = {:e})", f.name(), inst.model.state, inst.model.time));
                }
                s
            }
            Ok(Err(e)) => {
                inst.logger.error(&format!("{}: {}", f.name(), e.msg));
                if e.enter_error_state {
                    inst.model.state = State::Error;
                }
                fmi2Status::fmi2Error
            }
            Err(p) => {
                let msg = panic_text(p.as_ref());
                inst.model.state = State::Error;
                inst.logger.error(&format!("{}: internal error (caught panic: {msg}); fmi2Reset or fmi2SetFMUstate to go on", f.name()));
                fmi2Status::fmi2Error
            }
        }
    })
}

/// `p[0..n]` as a slice; NULL with n > 0 is an error naming the argument.
///
/// # Safety
/// A non-NULL `p` must point to `n` valid elements.
pub unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> FmiResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(FmiError::arg(format!("{what} is NULL but nvr = {n}")))
    } else if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        Err(FmiError::arg(format!("nvr = {n} is too large")))
    } else {
        Ok(std::slice::from_raw_parts(p, n))
    }
}

/// Mutable counterpart of [`slice`].
///
/// # Safety
/// A non-NULL `p` must point to `n` valid, writable elements.
pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> FmiResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(FmiError::arg(format!("{what} is NULL but nvr = {n}")))
    } else if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        Err(FmiError::arg(format!("nvr = {n} is too large")))
    } else {
        Ok(std::slice::from_raw_parts_mut(p, n))
    }
}

/// A C string argument as Rust text (lossy); None for NULL.
///
/// # Safety
/// A non-NULL `s` must be a NUL-terminated string.
pub unsafe fn text(s: fmi2String) -> Option<String> {
    if s.is_null() {
        None
    } else {
        Some(CStr::from_ptr(s).to_string_lossy().into_owned())
    }
}

/// fmi2Instantiate. Returns NULL with a logged reason (where a logger exists) for missing
/// callbacks, an empty name, Model Exchange or a wrong GUID.
///
/// # Safety
/// Pointer arguments are NULL or valid as FMI 2.0 prescribes.
pub unsafe fn instantiate(
    name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let cb = *functions;
    if cb.logger.is_none() {
        return std::ptr::null_mut();
    }
    let name = text(name).unwrap_or_default();
    let logger = Logger::new(cb.logger, cb.componentEnvironment, &name, logging_on != fmi2False);
    let reject = |msg: String| {
        logger.error(&format!("fmi2Instantiate: {msg}"));
        std::ptr::null_mut()
    };
    if name.is_empty() {
        return reject("instanceName is NULL or empty".into());
    }
    if fmu_type != fmi2CoSimulation {
        return reject(format!(
            "fmuType = {fmu_type} is not supported: {MODEL_IDENTIFIER} implements co-simulation only (fmi2CoSimulation = 1)"
        ));
    }
    match text(guid) {
        Some(g) if g == GUID => {}
        Some(g) => return reject(format!("wrong GUID {g:?}: this binary implements {GUID}")),
        None => return reject(format!("fmuGUID is NULL: this binary implements {GUID}")),
    }
    let resource_location = text(resource_location);
    let inst = Box::new(Instance { magic: INSTANCE_MAGIC, name, logger, resource_location, model: Model::default() });
    inst.logger.event(&format!("fmi2Instantiate: instance {:?} of {MODEL_IDENTIFIER} created", inst.name));
    Box::into_raw(inst) as fmi2Component
}

/// fmi2FreeInstance: frees the instance if the call is allowed in its state.
///
/// # Safety
/// `c` is NULL or a live component.
pub unsafe fn free_instance(c: fmi2Component) {
    let st = call(c, Func::FreeInstance, |i| {
        i.logger.event("fmi2FreeInstance");
        Ok(fmi2Status::fmi2OK)
    });
    if st == fmi2Status::fmi2OK {
        guard((), || {
            let mut b = Box::from_raw(c as *mut Instance);
            b.magic = 0;
            drop(b);
        });
    }
}

/// The snapshot behind an `fmi2FMUstate`, checked.
///
/// # Safety
/// `s` is NULL or a pointer returned by this FMU's fmi2GetFMUstate / fmi2DeSerializeFMUstate.
pub unsafe fn snapshot<'a>(s: fmi2FMUstate) -> FmiResult<&'a mut Snapshot> {
    if s.is_null() {
        return Err(FmiError::arg("FMUstate is NULL"));
    }
    let snap = &mut *(s as *mut Snapshot);
    if snap.magic != SNAPSHOT_MAGIC {
        return Err(FmiError::arg("FMUstate is not a live state of this FMU (freed or foreign)"));
    }
    Ok(snap)
}

/// A new boxed snapshot as an `fmi2FMUstate`.
pub fn new_snapshot(model: Model) -> fmi2FMUstate {
    Box::into_raw(Box::new(Snapshot { magic: SNAPSHOT_MAGIC, model })) as fmi2FMUstate
}

/// Frees a snapshot.
///
/// # Safety
/// `s` was checked with [`snapshot`].
pub unsafe fn free_snapshot(s: fmi2FMUstate) {
    let mut b = Box::from_raw(s as *mut Snapshot);
    b.magic = 0;
    drop(b);
}

impl Instance {
    /// fmi2Reset: start values, time and state as after fmi2Instantiate (logging settings kept).
    pub fn reset(&mut self) {
        self.model = Model::default();
        self.logger.event("fmi2Reset: start values, time and state restored");
    }

    /// Restores a model part (fmi2SetFMUstate / deserialized bytes).
    pub fn restore(&mut self, m: &Model) {
        self.model.clone_from(m);
        if self.logger.is_enabled("logEvents") {
            self.logger.event(&format!("fmi2SetFMUstate: state {} at t = {:e} restored", m.state, m.time));
        }
    }

    /// Serialized bytes of a model part.
    pub fn bytes_of(m: &Model) -> FmiResult<Vec<u8>> {
        snapshot::to_bytes(m).map_err(FmiError::arg)
    }
}
