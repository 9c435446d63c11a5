//! Issue 11: speed as a master sees it, beside the FMI call floor.
//!
//! `cargo bench --bench fmu_master` (1e6 communication steps per case; `-- --quick` 1e5).
//!
//! Builds, with gcc, the Reference FMUs' Feedthrough model (`vendor/reference-fmus/`,
//! BSD-2-Clause, vendored with its LICENSE) as `Feedthrough.so` and the C master
//! `benches/c/master.c`, then runs the master on the cdylib of this crate and Feedthrough.so:
//! both in one process, interleaved, the same loop (set x1, x2; set their derivatives; do
//! step; get F1, F2), see the C file. It prints ns per communication step for both, their
//! ratio, ns per internal step and the real-time factor for: communication step = max_step =
//! 1e-5 s; 1e-4 s (10 internal steps); t += h; with and without input derivatives; with a
//! stop time and without one (default horizon, 1e9 steps); the horizon implied by the stop
//! time from 1e4 to 1e9 steps.
//!
//! Then, in this process, the same input sequence through `Isolator::step_to` alone (no FMI
//! calls), so that the split of a communication step into stepper and FMI glue is printed
//! beside it.
//!
//! Before/after in the same run: `BASELINE_LIBS=a.so:b.so cargo bench --bench fmu_master`
//! runs the same C master over each listed library too (builds of earlier revisions, e.g.
//! `git worktree add ../old REV && (cd ../old && cargo build --release)` and then
//! `../old/target/release/libfractional_isolator.so`), right after this crate's, so the
//! figures share the machine's state; the GUID and value references must be this crate's.
//!
//! gcc is required (Debian: gcc); the bench fails naming it when it is missing.

use fractional_isolator::fmi::vars::{Var, GUID};
use fractional_isolator::fmi::model::horizon_steps;
use fractional_isolator::stepper::{Input, Isolator, Settings};
use fractional_isolator::Params;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The cdylib built with this bench (target/<profile>/deps or target/<profile>).
fn cdylib() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("bench binary directory");
    for d in [deps, deps.parent().unwrap_or(deps)] {
        let p = d.join("libfractional_isolator.so");
        if p.exists() {
            return p;
        }
    }
    panic!("libfractional_isolator.so not found next to {} (cargo bench builds the cdylib)", exe.display());
}

fn gcc(args: &[&str], out: &Path) {
    let o = Command::new("gcc")
        .current_dir(manifest().join("benches"))
        .args(args)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("gcc could not be run ({e}): this bench needs it (Debian: apt-get install gcc)"));
    assert!(o.status.success(), "gcc {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

/// Feedthrough.so and the master, built into the target directory.
fn build() -> (PathBuf, PathBuf) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fmu_master");
    std::fs::create_dir_all(&dir).unwrap();
    let ft = dir.join("Feedthrough.so");
    let rf = "../vendor/reference-fmus";
    gcc(
        &[
            "-O2", "-shared", "-fPIC", "-DFMI_VERSION=2", "-DMODEL_IDENTIFIER=Feedthrough", "-DDISABLE_PREFIX",
            &format!("-I{rf}/include"), &format!("-I{rf}/Feedthrough"),
            &format!("{rf}/Feedthrough/model.c"), &format!("{rf}/src/fmi2Functions.c"), &format!("{rf}/src/cosimulation.c"),
        ],
        &ft,
    );
    let master = dir.join("master");
    gcc(&["-O2", "-Wall", "-Wextra", "-std=c11", &format!("-I{rf}/include"), "c/master.c", "-ldl", "-lm"], &master);
    (ft, master)
}

/// ns per communication step of `Isolator::step_to` alone, the master's input sequence.
fn stepper_alone(h: f64, steps: u64, stop: Option<f64>, derivatives: bool) -> f64 {
    let p = Params::default();
    let mut s = Settings::default();
    if let Some(stop) = stop {
        s.horizon_steps = horizon_steps(stop, s.max_step);
    }
    let mut iso = Isolator::new(&p, &s, 0.0, 0.0, 0.0).unwrap();
    let w = 2.0 * std::f64::consts::PI * 550.0;
    let (cr, sr) = ((w * h).cos(), (w * h).sin());
    let (mut sn, mut cs) = (0.0_f64, 1.0_f64);
    let mut acc = 0.0;
    let mut best = f64::INFINITY;
    let chunk = (steps / 50).clamp(1, 20_000);
    let mut k = 0u64;
    while k + chunk <= steps {
        let t0 = Instant::now();
        for _ in 0..chunk {
            let d = if derivatives { 1.0 } else { 0.0 };
            let inp = Input { x: [2e-4 * sn, -1e-4 * cs], dx: [d * 2e-4 * w * cs, d * 1e-4 * w * sn], ddx: [0.0; 2] };
            (sn, cs) = (sn * cr + cs * sr, cs * cr - sn * sr);
            k += 1;
            acc += iso.step_to(k as f64 * h, black_box(&inp)).unwrap().f2;
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / chunk as f64);
    }
    black_box(acc);
    best
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let so = cdylib();
    let (ft, master) = build();
    let vr = |v: Var| v.info().vr.to_string();
    let baselines: Vec<PathBuf> = std::env::var("BASELINE_LIBS").map(|v| v.split(':').filter(|p| !p.is_empty()).map(PathBuf::from).collect()).unwrap_or_default();
    for lib in std::iter::once(&so).chain(&baselines) {
        let mut cmd = Command::new(&master);
        cmd.arg(lib).arg(&ft).arg(GUID).args([vr(Var::X1), vr(Var::X2), vr(Var::F1), vr(Var::F2)]);
        if quick {
            cmd.arg("--quick");
        }
        let which = if lib == &so { "" } else { " (baseline)" };
        println!("== C master ({}) over {}{which} and the Feedthrough floor", master.display(), lib.display());
        let st = cmd.status().expect("run the C master");
        assert!(st.success(), "the C master failed on {}: {st}", lib.display());
    }

    println!("== far-history modes per element for the horizon the stop time implies (Isolator::modes)");
    for steps in [1e4, 1e5, 1e6, 1e7, 1e8, 1e9] {
        let s = Settings { horizon_steps: horizon_steps(steps * 1e-5, 1e-5), ..Settings::default() };
        let iso = Isolator::new(&Params::default(), &s, 0.0, 0.0, 0.0).unwrap();
        println!("stop time {:>5e} s ({steps:e} steps of 1e-5 s): horizon_steps {:e}, modes {:?}", steps * 1e-5, s.horizon_steps, iso.modes());
    }
    let d = Settings::default();
    let iso = Isolator::new(&Params::default(), &d, 0.0, 0.0, 0.0).unwrap();
    println!("no stop time (default): horizon_steps {:e}, modes {:?}", d.horizon_steps, iso.modes());

    let n: u64 = if quick { 100_000 } else { 1_000_000 };
    println!("== the stepper alone (Isolator::step_to in this process, same inputs; fastest chunk)");
    for (name, h, stop, der) in [
        ("h=1e-5 derivatives stop", 1e-5, Some(n as f64 * 1e-5), true),
        ("h=1e-5 derivatives no-stop", 1e-5, None, true),
        ("h=1e-5 held stop", 1e-5, Some(n as f64 * 1e-5), false),
        ("h=1e-4 derivatives stop", 1e-4, Some(n as f64 * 1e-5), true),
    ] {
        let steps = if h > 1e-5 { n / 10 } else { n };
        let ns = stepper_alone(h, steps, stop, der);
        println!("{name:<30} {ns:8.1} ns per communication step ({:.1} ns per internal step)", ns / (h / 1e-5).round());
    }
}
