//! Logging through the importer's callback, with finished text and the categories of
//! modelDescription.xml. Errors are always logged; other messages only when their category
//! is enabled (fmi2Instantiate's loggingOn, fmi2SetDebugLogging).
//!
//! The enabled categories are one bit each in a `u32` (no heap), and the check a master's
//! stepping loop makes on every successful call ([`Logger::log_all`]) is one bit test.

use super::types::*;
use super::types3::fmi3LogMessageCallback;
use super::vars::LOG_CATEGORIES;
use std::ffi::CString;

/// Bit of a log category in [`Logger`]'s mask: its index in modelDescription.xml's
/// LogCategories (build.rs fails the build when a category the code uses is missing).
const fn bit(cat: &str) -> u32 {
    let mut i = 0;
    while i < LOG_CATEGORIES.len() {
        if eq(LOG_CATEGORIES[i].as_bytes(), cat.as_bytes()) {
            return 1 << i;
        }
        i += 1;
    }
    0
}

const fn eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

// one bit per category in a u32
const _: () = assert!(LOG_CATEGORIES.len() <= 32, "more than 32 log categories");
const LOG_ALL: u32 = bit("logAll");
const _: () = assert!(LOG_ALL != 0, "logAll is not declared in LogCategories");
const ALL_CATEGORIES: u32 = if LOG_CATEGORIES.len() == 32 { u32::MAX } else { (1 << LOG_CATEGORIES.len()) - 1 };

/// The importer's logging callback, in its standard's type.
#[derive(Clone, Copy)]
enum Callback {
    Fmi2(fmi2CallbackLogger),
    Fmi3(fmi3LogMessageCallback),
}

/// `s` as a C string for FMI 3 (NULs dropped, nothing escaped).
fn plain_text(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

/// Per-instance logger: the callback, the importer's environment pointer, the instance name
/// and the enabled categories.
pub struct Logger {
    callback: Callback,
    env: fmi2ComponentEnvironment,
    name: CString,
    enabled: u32,
}

// SAFETY: the logger only holds the importer's opaque pointers and calls the callback with
// them; the importer is responsible for calling an instance from one thread at a time
// (FMI 2.0, section 2.1.4), which is all that moving the instance between threads needs.
unsafe impl Send for Logger {}

/// Makes a C string of finished text: '%' escaped as "%%" (some importers printf-format the
/// message), interior NULs removed.
pub fn c_text(s: &str) -> CString {
    let s: String = s.replace('%', "%%").chars().filter(|&c| c != '\0').collect();
    CString::new(s).unwrap_or_default()
}

impl Logger {
    /// A logger that sends to `callback` (if any) with `env` and the instance `name`.
    ///
    /// # Safety
    /// `callback` is None or a function of the `fmi2CallbackLogger` type that stays callable
    /// with `env` for the whole life of the logger (the importer's promise for the callbacks
    /// it passes to fmi2Instantiate).
    pub(crate) unsafe fn new(callback: fmi2CallbackLogger, env: fmi2ComponentEnvironment, name: &str, on: bool) -> Self {
        Logger { callback: Callback::Fmi2(callback), env, name: c_text(name), enabled: if on { ALL_CATEGORIES } else { 0 } }
    }

    /// A logger that sends to FMI 3.0's `logMessage` callback (if any) with `env`.
    ///
    /// # Safety
    /// `callback` is None or a function of the `fmi3LogMessageCallback` type that stays
    /// callable with `env` for the whole life of the logger (FMI 3.0's promise for the
    /// callbacks passed to fmi3InstantiateCoSimulation).
    pub(crate) unsafe fn new3(callback: fmi3LogMessageCallback, env: fmi2ComponentEnvironment, name: &str, on: bool) -> Self {
        Logger { callback: Callback::Fmi3(callback), env, name: c_text(name), enabled: if on { ALL_CATEGORIES } else { 0 } }
    }

    fn index(cat: &str) -> Option<usize> {
        LOG_CATEGORIES.iter().position(|c| *c == cat)
    }

    /// The instance name given to fmi2Instantiate (as sent with every message).
    pub fn instance_name(&self) -> &std::ffi::CStr {
        &self.name
    }

    /// Whether messages of `cat` are sent (logAll enables every category).
    pub fn is_enabled(&self, cat: &str) -> bool {
        self.log_all() || Self::index(cat).is_some_and(|i| self.enabled & (1 << i) != 0)
    }

    /// Whether logAll is enabled (the per-call trace of every successful call).
    #[inline]
    pub fn log_all(&self) -> bool {
        self.enabled & LOG_ALL != 0
    }

    /// fmi2SetDebugLogging: `None` = all categories; otherwise the listed ones (all names
    /// are checked before anything changes).
    pub fn set<'a>(&mut self, on: bool, cats: Option<impl IntoIterator<Item = &'a str>>) -> Result<(), String> {
        let mask = match cats {
            None => ALL_CATEGORIES,
            Some(list) => {
                let mut m = 0;
                for c in list {
                    let i = Self::index(c).ok_or_else(|| {
                        format!("unknown log category {c:?}: allowed {}", LOG_CATEGORIES.join(", "))
                    })?;
                    m |= 1 << i;
                }
                m
            }
        };
        if on {
            self.enabled |= mask;
        } else {
            self.enabled &= !mask;
        }
        Ok(())
    }

    /// Sends `msg` unconditionally.
    pub fn send(&self, status: fmi2Status, cat: &str, msg: &str) {
        if let Callback::Fmi3(Some(cb)) = self.callback {
            // FMI 3's message is plain text (no printf format: '%' stays as it is)
            let cat = plain_text(cat);
            let msg = plain_text(msg);
            // SAFETY: `new3`'s contract: the importer's logMessage, callable with its
            // environment pointer; both strings are NUL-terminated and outlive the call.
            unsafe { cb(self.env, status.into(), cat.as_ptr(), msg.as_ptr()) };
            return;
        }
        if let Callback::Fmi2(Some(cb)) = self.callback {
            let cat = c_text(cat);
            let msg = c_text(msg);
            // SAFETY: `new`'s contract: the callback is the importer's logger, callable with
            // its environment pointer; every string is NUL-terminated and outlives the call;
            // no variadic arguments follow the finished message.
            unsafe { cb(self.env, self.name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) }
        }
    }

    /// Sends `msg` if `cat` is enabled.
    pub fn log(&self, status: fmi2Status, cat: &str, msg: &str) {
        if self.is_enabled(cat) {
            self.send(status, cat, msg);
        }
    }

    /// Errors are always logged.
    pub fn error(&self, msg: &str) {
        self.send(fmi2Status::fmi2Error, "logStatusError", msg);
    }

    /// Life-cycle events (category logEvents).
    pub fn event(&self, msg: &str) {
        self.log(fmi2Status::fmi2OK, "logEvents", msg);
    }
}
