"""Point 7 of issue 24: the compiled master loop for users (fi_master.simulate), installed
by scripts/python-env. The README's example runs as written; its outputs are the same
bits as the same calls stepped one by one through fmpy's FMU2Slave, and against the exact
reference (tests/data/reference_cases.json, mpmath) the step-like case with exact
derivatives of orders 1 and 2 is at the FMU's accuracy; a refused parameter raises
FmuError with the FMU's message."""

import os
import pathlib
import re

import numpy as np
import pytest

import fi_master
from helpers import case, reference

REPO = pathlib.Path(__file__).resolve().parents[2]
# max |F - F_exact| / max |F_exact| at the 30 reference times: bound (measured 1.4e-8)
BOUND_STEPLIKE = 1e-7


def step_inputs(n, h, tc=2e-3):
    t = np.arange(n + 1) * h
    x1 = 1e-3 * -np.expm1(-t / tc)
    dx1 = 1e-3 / tc * np.exp(-t / tc)
    return t, x1, dx1, -dx1 / tc


def test_readme_example_runs(fmu_path):
    text = (REPO / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "fi_master.simulate" in b]
    assert len(blocks) == 1, "the README has one fi_master example"
    cwd = os.getcwd()
    os.chdir(REPO)
    try:
        env = {}
        exec(compile(blocks[0], "README fi_master example", "exec"), env)  # noqa: S102
    finally:
        os.chdir(cwd)
    r = env["r"]
    assert set(r) >= {"time", "F1", "F2", "y"} and len(r["F1"]) == 6001


def test_simulate_equals_fmu2slave_and_the_exact_reference(fmu_path, unzipped):
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from scipy.interpolate import CubicSpline

    h, n = 1e-5, 6000
    t, x1, dx1, ddx1 = step_inputs(n, h)
    r = fi_master.simulate(fmu_path, h, n, inputs={"x1": (x1, dx1, ddx1), "x2": (0 * t, 0 * t, 0 * t)},
                           outputs=["F1", "F2", "y"])
    # the same calls one by one from Python
    md = read_model_description(unzipped)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="FractionalIsolator", instanceName="ref")
    f.instantiate()
    f.setupExperiment(startTime=0.0, stopTime=n * h)
    f.enterInitializationMode()
    iv, ov = [vr["x1"], vr["x2"]], [vr["F1"], vr["F2"], vr["y"]]
    f.setReal(iv, [x1[0], 0.0])
    f.exitInitializationMode()
    ref = np.empty((n + 1, 3))
    for k in range(n + 1):
        if k:
            f.setReal(iv, [x1[k], 0.0])
        f.setRealInputDerivatives(iv + iv, [1, 1, 2, 2], [dx1[k], 0.0, ddx1[k], 0.0])
        ref[k] = f.getReal(ov)
        if k < n:
            f.doStep(k * h, h)
    f.terminate()
    f.freeInstance()
    assert np.array_equal(np.column_stack([r["F1"], r["F2"], r["y"]]), ref)
    assert np.array_equal(r["time"], t)

    tr, r1, r2, _ = reference(case("step_like"))
    err = max(np.abs(CubicSpline(t, r["F1"])(tr) - r1).max(), np.abs(CubicSpline(t, r["F2"])(tr) - r2).max())
    err /= max(np.abs(r1).max(), np.abs(r2).max())
    print(f"fi_master.simulate, step-like, exact derivatives of orders 1 + 2: {err:.2e} of the peak")
    assert err < BOUND_STEPLIKE


def test_a_refused_parameter_raises_with_the_fmus_message(fmu_path):
    t, x1, dx1, ddx1 = step_inputs(10, 1e-5)
    with pytest.raises(fi_master.FmuError, match="parameter alpha1 = 1.5 is out of range") as e:
        fi_master.simulate(fmu_path, 1e-5, 10, inputs={"x1": (x1, dx1, ddx1)}, params={"alpha1": 1.5})
    assert e.value.call == "fmi2ExitInitializationMode" and e.value.status == "fmi2Error"
    with pytest.raises(KeyError, match="not a variable"):
        fi_master.simulate(fmu_path, 1e-5, 10, inputs={"x3": x1})
    with pytest.raises(ValueError, match="values, expected"):
        m = fi_master.Model(fmu_path)
        m.binary.run(m.guid, m.resource_uri, [], [], [], [], [0], x1[:5], None, None, [2], np.empty(11),
                     0.0, 1e-5, 10)


def test_fsum_is_math_fsum():
    """fi_master.fsum (the sweeps' metrics) gives math.fsum's bits: random magnitudes over
    40 decades, cancellations, the half-even case of CPython's tests, empty."""
    import math

    rng = np.random.default_rng(24)
    cases = [np.array([]), np.array([1e-16, 1.0, 1e16]), np.array([1e16, 1.0, -1e16, 1e-16])]
    for _ in range(500):
        a = rng.standard_normal(int(rng.integers(1, 400))) * 10.0 ** rng.integers(-20, 20)
        cases.append(np.concatenate([a, -a[: len(a) // 3], a * a]))
    for a in cases:
        assert fi_master.fsum(a) == math.fsum(a.tolist()), a
    with pytest.raises(OverflowError):  # not finite: handed to math.fsum, which says so
        fi_master.fsum(np.array([1e308, 1e308]))
