"""Point 2 of issue 24: the sweeps hand the FMU the best input model it accepts, measured
against exact references computed by an independent method (mpmath Bromwich contours:
tests/python/mc_alpha_reference.py -> tests/python/data/mc_alpha_reference.json, and
scripts/reference_values.py -> tests/data/reference_cases.json; never the code under test).

- A Monte Carlo of 16 runs over alpha1, alpha2 uniform on [0.02, 0.95] (default bushing
  otherwise; step-like x1 with tc = 1.5 ms, 0-20 ms), through run_sweep on a LocalCluster:
  every run within 1e-6 of its peak force at 13 times (dense after the kink at t = 0),
  with exact derivatives of orders 1 and 2; the same runs with the secant slopes the
  sweeps used before are not (the test sees the difference).
- A CSV input (the step-like case sampled every 1e-5 s and every 1e-4 s): the cubic spline
  against straight lines between the samples, at the 30 times of the reference.
Bounds are 3-10x the values measured today (printed with `pytest -s`)."""

import json
import pathlib
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(REPO / "python"))
from fi_sweep.spec import load_spec  # noqa: E402
from fi_sweep.sweep import run_serial, run_sweep  # noqa: E402

import mc_alpha_reference as mc  # noqa: E402
from helpers import case, reference  # noqa: E402

# max |F - F_exact| / peak over the run's reference times and F1, F2: bound (measured)
BOUND_MC_EXACT = 1e-6  # the bound; measured worst run: see MEASURED below
MEASURED = {
    "mc exact": 5.5e-8,      # worst of the 16 runs (alpha1 0.555, alpha2 0.491)
    "mc secant": 9.8e-3,     # the input model before (straight lines): worst run, alpha1 0.897
                             # (also what fmpy's simulate_fmu with the old table gave, 9.80e-3)
    "csv spline 1e-5": 1.4e-8,   # samples at the communication points
    "csv lines 1e-5": 2.7e-8,
    "csv spline 1e-4": 3.3e-8,   # samples every 10 steps
    "csv lines 1e-4": 3.3e-4,
}


def write(path, spec):
    pathlib.Path(path).write_text(json.dumps(spec))
    return path


def mc_errors(table, ref):
    runs = {r["run_id"]: r for r in table.to_pylist()}
    times = ref["times"]
    errs = []
    for rr in ref["runs"]:
        row = runs[rr["run_id"]]
        assert row["status"] == "ok", row["message"]
        # the design drew the same parameters (same bits) as the reference was made for
        assert {k: row[k] for k in rr["params"]} == rr["params"]
        peak = max(row["peak_F1"], row["peak_F2"])
        e = max(max(abs(row[f"F1_at_{t:g}"] - a), abs(row[f"F2_at_{t:g}"] - b))
                for t, a, b in zip(times, rr["f1"], rr["f2"])) / peak
        errs.append((e, rr["params"]["alpha1"], rr["params"]["alpha2"]))
    return errs


@pytest.fixture(scope="module")
def mc_reference():
    path = HERE / "data" / "mc_alpha_reference.json"
    if not path.exists():
        pytest.fail(f"{path} missing: run tests/python/mc_alpha_reference.py")
    return json.loads(path.read_text())


def test_monte_carlo_over_alpha_within_1e6_of_peak(mc_reference, fmu_path, tmp_path):
    spec = mc.mc_spec(fmu_path)
    assert json.dumps(dict(spec, fmu="FMU"), sort_keys=True) == json.dumps(mc_reference["spec"], sort_keys=True)
    plan = load_spec(write(tmp_path / "mc.json", spec))
    s = run_sweep(plan, tmp_path / "exact", n_workers=2, progress=False, plot=False)
    assert (s["ran"], s["failed"]) == (16, 0)
    errs = mc_errors(pq.read_table(tmp_path / "exact" / "results.parquet"), mc_reference)
    for e, a1, a2 in sorted(errs):
        print(f"alpha1 {a1:.3f} alpha2 {a2:.3f}: {e:.1e} of the peak (exact derivatives, orders 1 + 2)")
    worst = max(e for e, _, _ in errs)
    print(f"Monte Carlo over alpha, 16 runs: worst {worst:.2e} of the peak (bound {BOUND_MC_EXACT:g})")
    assert worst < BOUND_MC_EXACT
    assert worst < 4 * MEASURED["mc exact"]

    # the same runs with the secant slopes (straight lines between the samples, what the
    # sweeps gave the FMU before): the test tells the input models apart
    spec["simulation"]["input_model"] = "linear"
    plan = load_spec(write(tmp_path / "mc_linear.json", spec))
    run_serial(plan, tmp_path / "linear")
    lin = mc_errors(pq.read_table(tmp_path / "linear" / "results.parquet"), mc_reference)
    worst_lin = max(e for e, _, _ in lin)
    print(f"the same with secant slopes: worst {worst_lin:.2e} of the peak")
    assert worst_lin > 10 * BOUND_MC_EXACT
    assert worst_lin < 4 * MEASURED["mc secant"]


def _csv_error(fmu_path, tmp_path, dt, interpolation):
    """The reference case step_like (tc = 2 ms, 0-60 ms) from a CSV sampled every dt: max
    |F - F_exact| / max |F_exact| at the reference's 30 times (the outputs at the
    communication points interpolated by a cubic spline, O(h^4))."""
    from scipy.interpolate import CubicSpline

    c = case("step_like")
    t = np.arange(round(0.06 / dt) + 1) * dt
    x1 = 1e-3 * -np.expm1(-t / 2e-3)
    np.savetxt(tmp_path / "rig.csv", np.column_stack([t, x1, 0 * t]), delimiter=",", header="t,x1,x2", comments="")
    spec = {"fmu": fmu_path, "design": {"method": "grid", "parameters": {}},
            "inputs": [{"name": "rig", "type": "csv", "path": "rig.csv", "interpolation": interpolation}],
            "simulation": {"stop_time": 0.06, "step": 1e-5}, "metrics": {"peak": ["F1"]},
            "timeseries": {"variables": ["F1", "F2"], "every": 1}}
    t0 = time.perf_counter()
    plan = load_spec(write(tmp_path / f"csv_{interpolation}.json", spec))
    build = time.perf_counter() - t0
    out = tmp_path / f"out_{interpolation}_{dt:g}"
    run_serial(plan, out)
    ts = pq.read_table(out / "timeseries.parquet").to_pydict()
    tr, r1, r2, _ = reference(c)
    tt = np.array(ts["time"])
    s1, s2 = CubicSpline(tt, ts["F1"])(tr), CubicSpline(tt, ts["F2"])(tr)
    scale = max(np.abs(r1).max(), np.abs(r2).max())
    return max(np.abs(s1 - r1).max(), np.abs(s2 - r2).max()) / scale, build


@pytest.mark.parametrize("dt", [1e-5, 1e-4])
def test_csv_cubic_spline_against_straight_lines(fmu_path, tmp_path, dt):
    es, ts = _csv_error(fmu_path, tmp_path, dt, "spline")
    el, tl = _csv_error(fmu_path, tmp_path, dt, "linear")
    print(f"CSV sampled every {dt:g} s, step 1e-5 s: cubic spline {es:.2e}, straight lines {el:.2e} of the peak; "
          f"reading the spec (CSV, interpolant, arrays) {1e3 * ts:.0f} ms vs {1e3 * tl:.0f} ms")
    label = {1e-5: "1e-5", 1e-4: "1e-4"}[dt]
    assert es < 4 * MEASURED[f"csv spline {label}"]
    assert el < 4 * MEASURED[f"csv lines {label}"]
    if dt > 1e-5:  # samples coarser than the step: the spline is what the FMU can use
        assert es < el / 30
