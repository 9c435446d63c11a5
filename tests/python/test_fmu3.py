"""The FMI 3.0 interface through fmpy (issue 21): `simulate_fmu` on the FMI 3.0 archive, and
fmpy's FMU3Slave with and without intermediate update on the step-like and 550 Hz cases at
communication steps 1e-5, 1e-4 and 1e-3 s (max_step = 1e-5 s), against the exact reference.

With the callback (it sets the exact input at each time the FMU asks for) the FMU gets the
inputs at every internal node and runs each piece along the chord between them: every step
size is as accurate as FMI 2.0 at 1e-5 s with input derivatives (README, "Using it from
fmpy"). The error of a run at H = 1e-5 is measured against the reference at its 30 times
(cubic interpolation of the outputs, as tests/python/test_fmu.py does); a run at a larger H
is compared with it at its communication points (the error vs exact at those points is then
at most the sum). `pytest -s` prints every figure.
"""
import time

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from helpers import case, excitation, input_table_on_grid, rel_error

H0 = 1e-5
# max |F - F_ref| / max |F_ref|, bounds 3-10x the values measured on 2026-12-22
BOUND_WITH_CALLBACK = {"step_like": 1.5e-7, "resonant_sine": 3.5e-7}  # measured 2.68e-8, 7.26e-8
# a larger H with the callback vs H = 1e-5 at the communication points; measured <= 1.8e-15
BOUND_SAME_AS_FINE = 1e-13
# without a callback: input_extrapolation = 1 through the samples at the communication points
BOUND_WITHOUT_CALLBACK = {  # measured at 1e-5 / 1e-4 s
    ("step_like", 1e-5): 3e-5, ("step_like", 1e-4): 4e-3,  # 9.08e-6, 1.21e-3
    ("resonant_sine", 1e-5): 2e-5, ("resonant_sine", 1e-4): 4e-3,  # 5.48e-6, 1.25e-3
}
# fmpy's simulate_fmu on the FMI 3 archive vs the FMI 2 archive (no input derivatives)
BOUND_SIMULATE_VS_FMI2 = 0.0


def run(unzipped3, name, H, with_callback, extrapolation=1):
    """One run through FMU3Slave; returns (times, F (n x 2), callbacks, wall seconds)."""
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(unzipped3)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    c = case(name)
    x1, _ = excitation(c["x1"])
    x2, _ = excitation(c["x2"])
    xs = [vr["x1"], vr["x2"]]
    f = FMU3Slave(guid=md.guid, unzipDirectory=unzipped3, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bushing")
    asked = []

    def intermediate_update(env, t, set_requested, get_allowed, finished, can_return_early, early, early_time):
        asked.append(t)
        if set_requested:
            f.setFloat64(xs, [float(x1(t)), float(x2(t))])

    f.instantiate(intermediateUpdate=intermediate_update if with_callback else None)
    for k, v in c["params"].items():
        f.setFloat64([vr[k]], [v])
    f.setInt32([vr["input_extrapolation"]], [extrapolation])
    f.setFloat64(xs, [c["x1"]["x0"], c["x2"]["x0"]])
    f.enterInitializationMode(startTime=0.0, stopTime=c["t_end"])
    f.exitInitializationMode()
    n = int(round(c["t_end"] / H))
    ts = np.arange(n + 1) * H
    F = np.zeros((n + 1, 2))
    t0 = time.perf_counter()
    for k, t in enumerate(ts):
        if k > 0:
            f.setFloat64(xs, [float(x1(t)), float(x2(t))])
        F[k] = f.getFloat64([vr["F1"], vr["F2"]])
        if k < n:
            f.doStep(t, H)
            if with_callback:
                assert asked and asked[-1] == pytest.approx(t + H, rel=1e-12), (t, asked[-3:])
    wall = time.perf_counter() - t0
    f.terminate()
    f.freeInstance()
    if with_callback:
        assert np.all(np.diff(asked) > 0), "the requested times must increase"
    return ts, F, len(asked), wall


@pytest.mark.parametrize("name", ["step_like", "resonant_sine"])
def test_intermediate_update_is_exact_at_every_step_size(unzipped3, name):
    c = case(name)
    ts0, F0, calls0, wall0 = run(unzipped3, name, H0, True)
    err0 = rel_error(c, ts0, F0[:, 0], F0[:, 1])
    print(f"\n{name}: FMI 3 with intermediate update, H = 1e-5: rel. error {err0:.3e} ({calls0} callbacks, {wall0:.2f} s)")
    assert err0 <= BOUND_WITH_CALLBACK[name]
    scale = np.abs(F0).max()
    for H in (1e-4, 1e-3):
        ts, F, calls, wall = run(unzipped3, name, H, True)
        k = int(round(H / H0))
        diff = np.abs(F - F0[::k][: len(F)]).max() / scale
        print(f"{name}: H = {H:g}: vs H = 1e-5 at the communication points {diff:.3e}, so <= {err0 + diff:.3e} vs exact "
              f"({calls} callbacks = one per internal node, {wall:.2f} s)")
        assert calls == calls0
        assert diff <= BOUND_SAME_AS_FINE


@pytest.mark.parametrize("name", ["step_like", "resonant_sine"])
def test_without_intermediate_update_inputs_are_extrapolated(unzipped3, name):
    c = case(name)
    for H in (1e-5, 1e-4, 1e-3):
        ts, F, calls, wall = run(unzipped3, name, H, False)
        assert calls == 0
        if H < 1e-3:
            err = rel_error(c, ts, F[:, 0], F[:, 1])
            print(f"\n{name}: FMI 3 without callback, H = {H:g}: rel. error {err:.3e} ({wall:.2f} s)")
            assert err <= BOUND_WITHOUT_CALLBACK[(name, H)]
        else:
            # 1e-3 s samples of a 2 ms exponential / a 550 Hz sine: the cubic interpolation of
            # the outputs cannot resolve the signal itself; report the difference at the
            # communication points to the exact run with the callback instead
            _, Fc, _, _ = run(unzipped3, name, H, True)
            diff = np.abs(F - Fc).max() / np.abs(Fc).max()
            print(f"\n{name}: FMI 3 without callback, H = 1e-3: vs the exact run at the communication points {diff:.3e}")
            assert np.isfinite(diff)


def test_callback_cost_per_internal_step(unzipped3):
    """Not a timing assertion: the figures of one Python callback per internal step."""
    _, _, n1, w1 = run(unzipped3, "step_like", 1e-3, True)
    _, _, _, w0 = run(unzipped3, "step_like", 1e-3, False)
    print(f"\nstep_like at H = 1e-3 (100 internal steps per step): {w1 / n1 * 1e9:.0f} ns per internal step with a "
          f"Python callback (fmpy), {w0 / n1 * 1e9:.0f} ns without")
    assert n1 == 6000


def test_simulate_fmu_runs_the_fmi3_archive_like_the_fmi2_one(fmu_path, fmu3_path):
    """fmpy's simulate_fmu (with its validation) on the FMI 3 archive: without input
    derivatives and without intermediate update (fmpy passes no callback) the same outputs
    as simulate_fmu on the FMI 2 archive without input derivatives."""
    c = case("step_like")
    sig = input_table_on_grid(c, c["t_end"], H0)
    start = dict(c["params"], x1=c["x1"]["x0"], x2=c["x2"]["x0"])
    common = dict(start_time=0.0, stop_time=c["t_end"], output_interval=H0, input=sig, start_values=start,
                  output=["F1", "F2", "y"])
    r3 = simulate_fmu(fmu3_path, **common)
    r2 = simulate_fmu(fmu_path, set_input_derivatives=False, **common)
    assert len(r3) == len(r2)
    diff = max(np.abs(r3[k] - r2[k]).max() / np.abs(r2[k]).max() for k in ("F1", "F2", "y"))
    err = rel_error(c, r3["time"], r3["F1"], r3["F2"])
    print(f"\nsimulate_fmu FMI 3 vs FMI 2 (no derivatives): {diff:.3e}; FMI 3 vs exact {err:.3e}")
    assert diff <= BOUND_SIMULATE_VS_FMI2
