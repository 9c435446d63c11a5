"""fmpy's command line (`fmpy simulate --input-file`) against scripts/fmpy-simulate, the
accurate replacement the README gives, on the step-like reference case: the first lags one
communication step (documented with its figures in the README), the second is as accurate
as the input table allows."""
import subprocess
import sys

import numpy as np
import pytest

from helpers import REPO, case, excitation, rel_error

FMPY = str(REPO / ".venv" / "bin" / "fmpy")


def _input_csv(path, c, dt=1e-5):
    x1, _ = excitation(c["x1"])
    x2, _ = excitation(c["x2"])
    t = np.arange(0, int(round(c["t_end"] / dt)) + 1) * dt
    np.savetxt(path, np.column_stack([t, x1(t), x2(t)]), delimiter=",", header="time,x1,x2", comments="")


def _errors(c, out):
    r = np.genfromtxt(out, delimiter=",", names=True)
    return rel_error(c, r["time"], r["F1"], r["F2"])


@pytest.mark.parametrize("h", [1e-5, 1e-4])
def test_fmpy_simulate_lags_and_fmpy_simulate_script_does_not(fmu_path, tmp_path, h):
    c = case("step_like")
    assert c["params"] == {"m": 0.44, "k1": 2.4e6, "k2": 1.6e6, "c1": 2.4e5, "c2": 1.6e5, "alpha1": 0.15, "alpha2": 0.15}
    assert c["x1"]["x0"] == 0 and c["x2"]["x0"] == 0  # the FMU's start values: nothing to set
    inp = tmp_path / "in.csv"
    _input_csv(inp, c)
    stop = repr(c["t_end"])
    subprocess.run([FMPY, "simulate", fmu_path, "--stop-time", stop, "--output-interval", repr(h), "--input-file", str(inp),
                    "--output-file", str(tmp_path / "lag.csv"), "--output-variables", "F1", "F2"], check=True, capture_output=True)
    lag = _errors(c, tmp_path / "lag.csv")
    subprocess.run([sys.executable, str(REPO / "scripts" / "fmpy-simulate"), fmu_path, str(inp), "--stop-time", stop,
                    "--output-interval", repr(h), "--output-file", str(tmp_path / "ok.csv")], check=True)
    ok = _errors(c, tmp_path / "ok.csv")
    print(f"\nstep-like, output interval {h:g}: fmpy simulate {lag:.3e}, scripts/fmpy-simulate {ok:.3e}")
    # measured (the README's figures, max error at the 30 reference times): fmpy simulate
    # with the FMU's default input_extrapolation = 1 (the inputs continued along the line
    # through the last two samples; 1.1e-2 and 7.8e-2 when they are held, input_extrapolation
    # = 0) 6.3e-5 and 7.3e-3, the script 2.9e-8 and 5.8e-4 (at 1e-4 the straight line between
    # samples 0.1 ms apart misses the curvature of the 2 ms exponential)
    want_lag, want_ok = {1e-5: (6.3e-5, 2.9e-8), 1e-4: (7.3e-3, 5.8e-4)}[h]
    assert want_lag / 3 < lag < 3 * want_lag
    assert ok < 3 * want_ok
