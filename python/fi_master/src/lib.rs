//! `fi_master._core`: an FMI 2.0 co-simulation master loop in compiled code.
//!
//! It loads an FMU's binary (the shared library inside the .fmu, the artifact users get)
//! with `dlopen` (libloading), resolves the fmi2* functions of its C API and steps one
//! instance over arrays of input samples, writing the outputs at every communication
//! point into an array: no Python between two communication steps, and the GIL released
//! while it runs. The Python side (`fi_master/__init__.py`) reads the modelDescription,
//! extracts the binary and hands numpy arrays over (buffer protocol, no copies).
//!
//! One run, communication points `t_k = start + k h`, k = 0..n:
//!
//! ```text
//! fmi2Instantiate, fmi2SetupExperiment(start, stop), fmi2EnterInitializationMode,
//! fmi2SetReal / fmi2SetInteger (parameters), fmi2SetReal(inputs, x_0), fmi2ExitInitializationMode
//! for k = 0..n:
//!     k > 0: fmi2SetReal(inputs, x_k)
//!     fmi2SetRealInputDerivatives(inputs, order 1: x'_k [, order 2: x''_k])   (when given)
//!     fmi2GetReal(outputs) -> out[k]
//!     k < n: fmi2DoStep(t_k, h)
//! fmi2Terminate, fmi2FreeInstance
//! ```
//!
//! i.e. the master sets its sample at each point (value, slope and, when given, the second
//! derivative: the FractionalIsolator's order-2 extension) before it reads the outputs
//! there and steps on. A call that returns fmi2Discard, fmi2Error or fmi2Fatal ends the
//! run: the instance is freed and the call, its status and the FMU's logged messages are
//! returned (the outputs up to that point are in `out`).

use libloading::Library;
use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::Arc;
use std::time::Instant;

type Component = *mut c_void;
type Status = c_int;
type Vr = u32;

const FMI2_OK: Status = 0;
const FMI2_WARNING: Status = 1;
const FMI2_COSIMULATION: c_int = 1;

#[repr(C)]
struct Callbacks {
    logger: unsafe extern "C" fn(),
    allocate: unsafe extern "C" fn(usize, usize) -> *mut c_void,
    free: unsafe extern "C" fn(*mut c_void),
    step_finished: Option<unsafe extern "C" fn()>,
    env: *mut c_void,
}

extern "C" {
    /// src/logger.c: the variadic fmi2CallbackLogger (formats, then calls fi_master_log_sink)
    fn fi_master_logger();
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

/// The messages an instance logged (the logger's component environment).
#[derive(Default)]
struct Log {
    messages: Vec<(i32, String, String)>,
}

/// Called by the C logger with the formatted text.
///
/// # Safety
/// `env` is the `Log` of the running instance (we pass it as the component environment);
/// the strings are NULL or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn fi_master_log_sink(env: *mut c_void, _instance: *const c_char, status: c_int, category: *const c_char, text: *const c_char) {
    let s = |p: *const c_char| if p.is_null() { String::new() } else { CStr::from_ptr(p).to_string_lossy().into_owned() };
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if let Some(log) = (env as *mut Log).as_mut() {
            log.messages.push((status, s(category), s(text)));
        }
    }));
}

type Instantiate = unsafe extern "C" fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks, c_int, c_int) -> Component;
type Setup = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status;
type Plain = unsafe extern "C" fn(Component) -> Status;
type FreeInstance = unsafe extern "C" fn(Component);
type SetReal = unsafe extern "C" fn(Component, *const Vr, usize, *const f64) -> Status;
type SetInteger = unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> Status;
type SetDer = unsafe extern "C" fn(Component, *const Vr, usize, *const c_int, *const f64) -> Status;
type DoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> Status;
type GetReal = unsafe extern "C" fn(Component, *const Vr, usize, *mut f64) -> Status;

/// The fmi2* functions of one loaded binary (the library stays loaded while they live).
struct Api {
    instantiate: Instantiate,
    setup: Setup,
    enter: Plain,
    exit: Plain,
    terminate: Plain,
    free_instance: FreeInstance,
    set_real: SetReal,
    set_integer: SetInteger,
    set_der: SetDer,
    do_step: DoStep,
    get_real: GetReal,
    _lib: Library,
}

impl Api {
    fn load(path: &str) -> Result<Api, String> {
        // SAFETY: loading a shared library runs its initializers; an FMU binary is built to
        // be loaded by any master (FMI 2.0), which is what the caller asks for.
        let lib = unsafe { Library::new(path) }.map_err(|e| format!("cannot load {path}: {e}"))?;
        macro_rules! sym {
            ($name:literal, $ty:ty) => {{
                // SAFETY: the symbol is the FMI 2.0 function of that name, whose C signature
                // is the type given (fmi2FunctionTypes.h); the pointer is copied out and used
                // only while `_lib` keeps the library loaded.
                let f: libloading::Symbol<$ty> = unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| format!("{path} has no function {} ({e}): not an FMI 2.0 binary?", $name))?;
                *f
            }};
        }
        Ok(Api {
            instantiate: sym!("fmi2Instantiate", Instantiate),
            setup: sym!("fmi2SetupExperiment", Setup),
            enter: sym!("fmi2EnterInitializationMode", Plain),
            exit: sym!("fmi2ExitInitializationMode", Plain),
            terminate: sym!("fmi2Terminate", Plain),
            free_instance: sym!("fmi2FreeInstance", FreeInstance),
            set_real: sym!("fmi2SetReal", SetReal),
            set_integer: sym!("fmi2SetInteger", SetInteger),
            set_der: sym!("fmi2SetRealInputDerivatives", SetDer),
            do_step: sym!("fmi2DoStep", DoStep),
            get_real: sym!("fmi2GetReal", GetReal),
            _lib: lib,
        })
    }
}

/// A read-only or writable float64 array handed over by the buffer protocol.
struct Array {
    ptr: *mut f64,
    len: usize,
    _buf: PyBuffer<f64>,
}

// SAFETY: the buffer export keeps the memory alive and unmoved while `_buf` lives; the
// loop that reads/writes it runs while the Python caller waits for the call to return.
unsafe impl Send for Array {}
// SAFETY: as for Send; the loop is the only reader/writer while it runs.
unsafe impl Sync for Array {}

fn array(obj: &Bound<'_, PyAny>, what: &str, len: usize, writable: bool) -> PyResult<Array> {
    let buf = PyBuffer::<f64>::get(obj).map_err(|e| PyValueError::new_err(format!("{what}: expected a float64 array ({e})")))?;
    if !buf.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{what}: the array must be C-contiguous")));
    }
    if writable && buf.readonly() {
        return Err(PyValueError::new_err(format!("{what}: the array must be writable")));
    }
    if buf.item_count() != len {
        return Err(PyValueError::new_err(format!("{what}: {} values, expected {len}", buf.item_count())));
    }
    Ok(Array { ptr: buf.buf_ptr() as *mut f64, len, _buf: buf })
}

struct Run {
    guid: CString,
    resource: CString,
    name: CString,
    real_vrs: Vec<Vr>,
    real_values: Vec<f64>,
    int_vrs: Vec<Vr>,
    int_values: Vec<c_int>,
    input_vrs: Vec<Vr>,
    output_vrs: Vec<Vr>,
    x: Array,
    dx: Option<Array>,
    ddx: Option<Array>,
    out: Array,
    start: f64,
    h: f64,
    n: usize,
    stop: Option<f64>,
    logging: bool,
}

struct Outcome {
    /// None: every call returned fmi2OK or fmi2Warning
    failed: Option<(String, Status)>,
    /// communication points whose outputs are in `out`
    points: usize,
    log: Log,
    init_s: f64,
    steps_s: f64,
    end_s: f64,
}

fn status_name(s: Status) -> &'static str {
    match s {
        0 => "fmi2OK",
        1 => "fmi2Warning",
        2 => "fmi2Discard",
        3 => "fmi2Error",
        4 => "fmi2Fatal",
        5 => "fmi2Pending",
        _ => "an unknown status",
    }
}

impl Run {
    /// The loop of the module doc. Safety: `api` is a loaded FMI 2.0 binary, the arrays
    /// were checked for their lengths by the caller.
    unsafe fn go(&self, api: &Api) -> Outcome {
        let mut log = Box::new(Log::default());
        let cb = Callbacks {
            logger: fi_master_logger,
            allocate: calloc,
            free,
            step_finished: None,
            env: &mut *log as *mut Log as *mut c_void,
        };
        let mut o = Outcome { failed: None, points: 0, log: Log::default(), init_s: 0.0, steps_s: 0.0, end_s: 0.0 };
        let t0 = Instant::now();
        let c = (api.instantiate)(self.name.as_ptr(), FMI2_COSIMULATION, self.guid.as_ptr(), self.resource.as_ptr(), &cb, 0, self.logging as c_int);
        if c.is_null() {
            o.failed = Some(("fmi2Instantiate returned NULL".into(), 3));
            o.log = *log;
            return o;
        }
        let ni = self.input_vrs.len();
        let no = self.output_vrs.len();
        let x = std::slice::from_raw_parts(self.x.ptr, self.x.len);
        let out = std::slice::from_raw_parts_mut(self.out.ptr, self.out.len);
        let dx = self.dx.as_ref().map(|a| std::slice::from_raw_parts(a.ptr, a.len));
        let ddx = self.ddx.as_ref().map(|a| std::slice::from_raw_parts(a.ptr, a.len));
        // orders 1 and 2 in one call: [inputs..., inputs...], [1..., 2...]
        let der_vrs: Vec<Vr> = self.input_vrs.iter().chain(if ddx.is_some() { &self.input_vrs[..] } else { &[] }).copied().collect();
        let orders: Vec<c_int> = (0..der_vrs.len()).map(|i| if i < ni { 1 } else { 2 }).collect();
        let mut der_vals = vec![0.0; der_vrs.len()];
        let mut failed: Option<(String, Status)> = None;
        macro_rules! call {
            ($what:expr, $e:expr) => {{
                let s: Status = $e;
                if s != FMI2_OK && s != FMI2_WARNING {
                    failed = Some(($what, s));
                }
                s
            }};
        }
        'run: {
            let (stop_defined, stop) = match self.stop { Some(s) => (1, s), None => (0, 0.0) };
            if call!("fmi2SetupExperiment".into(), (api.setup)(c, 0, 0.0, self.start, stop_defined, stop)) > FMI2_WARNING { break 'run; }
            if call!("fmi2EnterInitializationMode".into(), (api.enter)(c)) > FMI2_WARNING { break 'run; }
            if !self.real_vrs.is_empty()
                && call!("fmi2SetReal (parameters)".into(), (api.set_real)(c, self.real_vrs.as_ptr(), self.real_vrs.len(), self.real_values.as_ptr())) > FMI2_WARNING
            {
                break 'run;
            }
            if !self.int_vrs.is_empty()
                && call!("fmi2SetInteger (parameters)".into(), (api.set_integer)(c, self.int_vrs.as_ptr(), self.int_vrs.len(), self.int_values.as_ptr())) > FMI2_WARNING
            {
                break 'run;
            }
            if call!("fmi2SetReal (inputs at the start time)".into(), (api.set_real)(c, self.input_vrs.as_ptr(), ni, x.as_ptr())) > FMI2_WARNING { break 'run; }
            if call!("fmi2ExitInitializationMode".into(), (api.exit)(c)) > FMI2_WARNING { break 'run; }
            o.init_s = t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            for k in 0..=self.n {
                let t = self.start + k as f64 * self.h;
                if k > 0 && (api.set_real)(c, self.input_vrs.as_ptr(), ni, x.as_ptr().add(k * ni)) > FMI2_WARNING {
                    failed = Some((format!("fmi2SetReal (inputs) at t = {t:e}"), 3));
                    break;
                }
                if let Some(dx) = dx {
                    let p = match ddx {
                        Some(ddx) => {
                            der_vals[..ni].copy_from_slice(&dx[k * ni..(k + 1) * ni]);
                            der_vals[ni..].copy_from_slice(&ddx[k * ni..(k + 1) * ni]);
                            der_vals.as_ptr()
                        }
                        None => dx.as_ptr().add(k * ni),
                    };
                    let s = (api.set_der)(c, der_vrs.as_ptr(), der_vrs.len(), orders.as_ptr(), p);
                    if s > FMI2_WARNING {
                        failed = Some((format!("fmi2SetRealInputDerivatives at t = {t:e}"), s));
                        break;
                    }
                }
                let s = (api.get_real)(c, self.output_vrs.as_ptr(), no, out.as_mut_ptr().add(k * no));
                if s > FMI2_WARNING {
                    failed = Some((format!("fmi2GetReal at t = {t:e}"), s));
                    break;
                }
                o.points = k + 1;
                if k < self.n {
                    let s = (api.do_step)(c, t, self.h, 1);
                    if s > FMI2_WARNING {
                        failed = Some((format!("fmi2DoStep at t = {t:e}"), s));
                        break;
                    }
                }
            }
            o.steps_s = t1.elapsed().as_secs_f64();
        }
        let t2 = Instant::now();
        match failed {
            None => {
                call!("fmi2Terminate".into(), (api.terminate)(c));
            }
            // after an error FMI 2.0 allows fmi2FreeInstance (and a few others) only
            Some(_) => {}
        }
        (api.free_instance)(c);
        o.end_s = t2.elapsed().as_secs_f64();
        o.failed = failed;
        o.log = *log;
        o
    }
}

/// One loaded FMU binary. `Binary(path)` dlopens it; `run(...)` steps one instance.
#[pyclass(frozen, module = "fi_master._core")]
struct Binary {
    api: Arc<Api>,
    #[pyo3(get)]
    path: String,
}

#[pymethods]
impl Binary {
    #[new]
    fn new(path: &str) -> PyResult<Self> {
        let api = Api::load(path).map_err(PyOSError::new_err)?;
        Ok(Binary { api: Arc::new(api), path: path.to_string() })
    }

    /// Runs one instance over the communication points `start + k step`, k = 0..n_steps.
    ///
    /// x, dx, ddx: float64 arrays of (n_steps + 1) * len(input_vrs) values (row k: the
    /// inputs' values / first / second derivatives at point k); dx and ddx may be None
    /// (no input derivatives; ddx needs dx). out: a writable float64 array of
    /// (n_steps + 1) * len(output_vrs) values, row k the outputs at point k.
    ///
    /// Returns (failed, points, messages, (init_s, steps_s, end_s)): failed is None or
    /// (call, status name); points the rows of `out` written; messages the FMU's log
    /// [(status, category, text)]; the wall times of initialization (instantiate ..
    /// exitInitializationMode), of the stepping loop and of terminate + free.
    #[pyo3(signature = (guid, resource_uri, real_vrs, real_values, int_vrs, int_values, input_vrs, x, dx, ddx,
                        output_vrs, out, start_time, step, n_steps, stop_time=None, logging=false,
                        instance_name="fi_master"))]
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        py: Python<'_>,
        guid: &str,
        resource_uri: &str,
        real_vrs: Vec<Vr>,
        real_values: Vec<f64>,
        int_vrs: Vec<Vr>,
        int_values: Vec<c_int>,
        input_vrs: Vec<Vr>,
        x: &Bound<'_, PyAny>,
        dx: Option<&Bound<'_, PyAny>>,
        ddx: Option<&Bound<'_, PyAny>>,
        output_vrs: Vec<Vr>,
        out: &Bound<'_, PyAny>,
        start_time: f64,
        step: f64,
        n_steps: usize,
        stop_time: Option<f64>,
        logging: bool,
        instance_name: &str,
    ) -> PyResult<(Option<(String, String)>, usize, Vec<(i32, String, String)>, (f64, f64, f64))> {
        if real_vrs.len() != real_values.len() || int_vrs.len() != int_values.len() {
            return Err(PyValueError::new_err("parameters: as many values as value references"));
        }
        if input_vrs.is_empty() || output_vrs.is_empty() {
            return Err(PyValueError::new_err("at least one input and one output"));
        }
        if !(step > 0.0) || !start_time.is_finite() {
            return Err(PyValueError::new_err("step must be > 0 and the start time finite"));
        }
        if ddx.is_some() && dx.is_none() {
            return Err(PyValueError::new_err("ddx needs dx (order 2 is set after order 1)"));
        }
        let pts = n_steps.checked_add(1).ok_or_else(|| PyValueError::new_err("n_steps too large"))?;
        let ni = input_vrs.len();
        let cstr = |s: &str, what: &str| CString::new(s).map_err(|_| PyValueError::new_err(format!("{what} contains a NUL")));
        let r = Run {
            guid: cstr(guid, "guid")?,
            resource: cstr(resource_uri, "resource_uri")?,
            name: cstr(instance_name, "instance_name")?,
            x: array(x, "x", pts * ni, false)?,
            dx: dx.map(|a| array(a, "dx", pts * ni, false)).transpose()?,
            ddx: ddx.map(|a| array(a, "ddx", pts * ni, false)).transpose()?,
            out: array(out, "out", pts * output_vrs.len(), true)?,
            real_vrs,
            real_values,
            int_vrs,
            int_values,
            input_vrs,
            output_vrs,
            start: start_time,
            h: step,
            n: n_steps,
            stop: stop_time,
            logging,
        };
        let api = self.api.clone();
        // SAFETY: the binary was loaded as an FMI 2.0 library; the arrays' lengths were
        // checked above and their buffers stay exported until `r` is dropped.
        let o = py.detach(|| unsafe { r.go(&api) });
        drop(r); // (the buffers are released with the GIL held)
        let failed = o.failed.map(|(call, s)| (call, status_name(s).to_string()));
        Ok((failed, o.points, o.log.messages, (o.init_s, o.steps_s, o.end_s)))
    }
}

/// The correctly rounded sum of the values (Shewchuk's exact partials, the algorithm and
/// final half-even correction of CPython's math.fsum, so the same bits as math.fsum for
/// finite values); None when a value or a partial is not finite (the caller falls back to
/// math.fsum, which handles those). several times faster than math.fsum over a numpy array.
fn exact_sum(xs: &[f64]) -> Option<f64> {
    let mut p: Vec<f64> = Vec::with_capacity(32);
    for &v in xs {
        let mut x = v;
        let mut i = 0;
        for j in 0..p.len() {
            let mut y = p[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if lo != 0.0 {
                p[i] = lo;
                i += 1;
            }
            x = hi;
        }
        if !x.is_finite() {
            return None;
        }
        p.truncate(i);
        p.push(x);
    }
    let mut n = p.len();
    if n == 0 {
        return Some(0.0);
    }
    n -= 1;
    let mut hi = p[n];
    let mut lo = 0.0;
    while n > 0 {
        let x = hi;
        n -= 1;
        let y = p[n];
        hi = x + y;
        let yr = hi - x;
        lo = y - yr;
        if lo != 0.0 {
            break;
        }
    }
    if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
        let y = lo * 2.0;
        let x = hi + y;
        let yr = x - hi;
        if y == yr {
            hi = x;
        }
    }
    Some(hi)
}

/// fsum(array) -> float or None: the correctly rounded sum of a float64 array (C-contiguous,
/// any shape), the same value as math.fsum; None if not finite (use math.fsum then).
#[pyfunction]
fn fsum(a: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    let buf = PyBuffer::<f64>::get(a).map_err(|e| PyValueError::new_err(format!("expected a float64 array ({e})")))?;
    if !buf.is_c_contiguous() {
        return Err(PyValueError::new_err("the array must be C-contiguous"));
    }
    // SAFETY: a C-contiguous float64 buffer of item_count values, exported while `buf` lives.
    let xs = unsafe { std::slice::from_raw_parts(buf.buf_ptr() as *const f64, buf.item_count()) };
    Ok(exact_sum(xs))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Binary>()?;
    m.add_function(wrap_pyfunction!(fsum, m)?)?;
    Ok(())
}
