//! Issue 25, point 5: a panic inside the library is caught at the C boundary and reported
//! through the importer's logger (with its location), and nothing reaches the host's
//! stderr. The test runs itself as a child process (the panic hook is per process) and
//! reads the child's stderr; the child prints the logger's messages on stdout.

mod fmi_util;
use fmi_util::*;
use fractional_isolator::fmi::instance::panic_inside_for_tests;
use std::process::Command;

const CHILD: &str = "FI_PANIC_QUIET_CHILD";

#[test]
fn a_caught_panic_goes_to_the_logger_and_not_to_stderr() {
    if std::env::var_os(CHILD).is_some() {
        let f = Fmu::new();
        // SAFETY: a live instance of this process, used by this thread only
        let st = unsafe { panic_inside_for_tests(f.c) };
        println!("status {st:?}");
        for (s, _, m) in f.log.lock().unwrap().iter() {
            println!("log {s:?} {m}");
        }
        return;
    }
    let exe = std::env::current_exe().expect("the test binary");
    let o = Command::new(exe)
        .args(["--exact", "a_caught_panic_goes_to_the_logger_and_not_to_stderr", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .output()
        .expect("run the child");
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    println!("child stdout:\n{out}\nchild stderr:\n{err}");
    assert!(o.status.success(), "child failed");
    assert!(out.contains("status fmi2Error"), "{out}");
    assert!(
        out.contains("fmi2SetupExperiment: internal error (caught panic: a bug inside the library (test of the panic hook), at src/fmi/instance.rs:"),
        "the logger did not get the panic with its location:\n{out}"
    );
    assert!(!err.contains("panicked") && !err.contains("a bug inside"), "panic text on the host's stderr:\n{err}");
}
