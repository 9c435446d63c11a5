"""fi_master: runs an FMI 2.0 co-simulation FMU's binary over numpy arrays, from compiled code.

    import numpy as np, fi_master
    h, n = 1e-5, 6000
    t = np.arange(n + 1) * h
    x1 = 1e-3 * -np.expm1(-t / 2e-3)                     # step-like input on x1
    dx1 = 1e-3 / 2e-3 * np.exp(-t / 2e-3)               # its exact derivatives
    ddx1 = -dx1 / 2e-3
    r = fi_master.simulate("target/fmu/FractionalIsolator.fmu", h, n,
                           inputs={"x1": (x1, dx1, ddx1)}, params={"c1": 2e5})
    r["F1"], r["F2"], r["y"], r["time"]                  # arrays of n + 1 values

`simulate` extracts the FMU's binary (once per FMU file, cached), loads it with dlopen
through its C API (`fi_master._core.Binary`, Rust + PyO3) and runs one instance: at every
communication point t_k = start + k h it sets the inputs' values (and, when given, their
first and second derivatives, fmi2SetRealInputDerivatives orders 1 and 2), reads the
outputs and steps to t_k+1, with no Python in between and the GIL released. A call the FMU
refuses raises `FmuError` with the FMU's logged messages. `Model` keeps one loaded FMU for
many runs (what the sweeps use).
"""

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import numpy as np

from ._core import Binary
from ._core import fsum as _fsum

__all__ = ["simulate", "Model", "FmuError", "Binary", "fsum"]


def fsum(values):
    """math.fsum (the correctly rounded sum, the same bits) of a float64 array, in compiled
    code: several times faster than math.fsum over a numpy array."""
    import math

    a = np.ascontiguousarray(values, dtype=float)
    s = _fsum(a)
    return math.fsum(a.ravel().tolist()) if s is None else s

_PLATFORM = {"linux": "linux64", "darwin": "darwin64", "win32": "win64"}


class FmuError(RuntimeError):
    """An FMI call of the run failed; `.call`, `.status` and `.messages` (the FMU's log)."""

    def __init__(self, call, status, messages, points):
        self.call, self.status, self.messages, self.points = call, status, messages, points
        text = "; ".join(m for _, _, m in messages)
        super().__init__(f"{call} returned {status}" + (f": {text}" if text else ""))


def _platform_dir():
    import platform
    import sys

    base = _PLATFORM.get(sys.platform, sys.platform)
    m = platform.machine().lower()
    if m in ("x86_64", "amd64"):
        return base
    arch = {"aarch64": "aarch64", "arm64": "aarch64"}.get(m, m)
    return f"{arch}-{ {'linux64': 'linux', 'darwin64': 'darwin', 'win64': 'windows'}.get(base, base)}"


class Model:
    """One FMU, extracted and its binary loaded: `run(...)` any number of times.

    fmu: the .fmu file or a directory it was extracted to. The binary is the one of this
    platform (binaries/linux64/<modelIdentifier>.so on Linux x86_64)."""

    def __init__(self, fmu, directory=None):
        fmu = os.fspath(fmu)
        if os.path.isdir(fmu):
            self.dir = fmu
        else:
            with open(fmu, "rb") as fh:
                data = fh.read()
            sha = hashlib.sha256(data).hexdigest()[:16]
            self.dir = directory or os.path.join(tempfile.gettempdir(), f"fi_master-{os.getuid() if hasattr(os, 'getuid') else 0}", sha)
            if not os.path.isdir(self.dir):  # extracted apart, then renamed: no half copies
                os.makedirs(os.path.dirname(self.dir), exist_ok=True)
                tmp = tempfile.mkdtemp(dir=os.path.dirname(self.dir))
                with zipfile.ZipFile(fmu) as z:
                    z.extractall(tmp)
                try:
                    os.rename(tmp, self.dir)
                except OSError:  # another process was first
                    import shutil

                    shutil.rmtree(tmp, ignore_errors=True)
        root = ET.parse(os.path.join(self.dir, "modelDescription.xml")).getroot()
        self.guid = root.get("guid")
        cs = root.find("CoSimulation")
        if cs is None:
            raise ValueError(f"{fmu}: not a co-simulation FMU")
        self.model_identifier = cs.get("modelIdentifier")
        self.variables = {}  # name -> (value reference, type, causality, start)
        for sv in root.find("ModelVariables"):
            typ = next(iter(sv))
            self.variables[sv.get("name")] = (int(sv.get("valueReference")), typ.tag, sv.get("causality", "local"),
                                              typ.get("start"))
        self.inputs = [k for k, v in self.variables.items() if v[2] == "input"]
        self.outputs = [k for k, v in self.variables.items() if v[2] == "output"]
        ext = {"linux": ".so", "darwin": ".dylib", "win32": ".dll"}.get(__import__("sys").platform, ".so")
        path = os.path.join(self.dir, "binaries", _platform_dir(), self.model_identifier + ext)
        if not os.path.exists(path):
            raise OSError(f"{fmu} has no binary for this platform ({os.path.relpath(path, self.dir)})")
        self.binary = Binary(path)
        self.resource_uri = "file://" + os.path.abspath(os.path.join(self.dir, "resources")).replace(os.sep, "/") + "/"

    def _vr(self, name, causality=None):
        if name not in self.variables:
            raise KeyError(f"{name!r} is not a variable of the FMU ({', '.join(self.variables)})")
        v = self.variables[name]
        if causality and v[2] not in causality:
            raise ValueError(f"{name} is a {v[2]}, not an {' or '.join(causality)}")
        return v

    def run(self, step, n_steps, inputs, params=None, outputs=None, start_time=0.0, stop_time=None,
            out=None, raise_on_error=True):
        """Runs the FMU over n_steps communication steps of `step` from `start_time`.

        inputs: {name: x or (x, dx) or (x, dx, ddx)}, each an array of n_steps + 1 values at
        the communication points (inputs not given stay at their start values); either all
        inputs given with derivatives of the same orders or none. params: {name: value}
        (Real, Integer or Boolean). outputs: names (default: every output). stop_time: given
        to fmi2SetupExperiment (default: the end of the run).

        Returns (out, info): out an array (n_steps + 1, len(outputs)) of the outputs at the
        communication points, info a dict with the FMU's log messages, the wall times of
        initialization / stepping / termination (init_s, steps_s, end_s) and, when the run
        failed and raise_on_error is False, `failed` = (call, status) with the rows of
        `out` past the failure NaN. With raise_on_error a failed run raises FmuError."""
        n = int(n_steps)
        names = list(inputs)
        vrs = [self._vr(k, ("input",))[0] for k in names]
        cols = [v if isinstance(v, (tuple, list)) else (v,) for v in inputs.values()]
        orders = {len(c) for c in cols}
        if len(orders) != 1:
            raise ValueError("give every input with the same derivatives (x, (x, dx) or (x, dx, ddx))")
        order = orders.pop() - 1
        if order > 2:
            raise ValueError("at most the value and two derivatives per input")
        arrays = []
        for j in range(order + 1):
            a = np.empty((n + 1, len(names)))
            for i, c in enumerate(cols):
                a[:, i] = np.broadcast_to(np.asarray(c[j], dtype=float), (n + 1,))
            arrays.append(a)
        real_vrs, real_vals, int_vrs, int_vals = [], [], [], []
        for k, v in (params or {}).items():
            vr, typ, _, _ = self._vr(k)
            if typ == "Real":
                real_vrs.append(vr)
                real_vals.append(float(v))
            elif typ in ("Integer", "Enumeration", "Boolean"):
                int_vrs.append(vr)  # (Boolean through fmi2SetInteger: not in this FMU)
                int_vals.append(int(v))
            else:
                raise ValueError(f"{k}: {typ} parameters are not supported")
        outputs = list(outputs or self.outputs)
        ovrs = [self._vr(k)[0] for k in outputs]
        if out is None:
            out = np.full((n + 1, len(ovrs)), np.nan)
        stop = start_time + n * step if stop_time is None else stop_time
        failed, points, messages, (ti, ts, te) = self.binary.run(
            self.guid, self.resource_uri, real_vrs, real_vals, int_vrs, int_vals, vrs,
            arrays[0], arrays[1] if order >= 1 else None, arrays[2] if order >= 2 else None,
            ovrs, out, float(start_time), float(step), n, float(stop))
        info = {"messages": messages, "init_s": ti, "steps_s": ts, "end_s": te, "points": points,
                "failed": failed, "outputs": outputs}
        if failed:
            out[points:] = np.nan
            if raise_on_error:
                raise FmuError(failed[0], failed[1], messages, points)
        return out, info


_models = {}


def simulate(fmu, step, n_steps, inputs, params=None, outputs=None, start_time=0.0, stop_time=None):
    """Runs the FMU on arrays and returns its outputs: {"time": t_k, name: array, ...}.

    fmu: path of the .fmu (extracted and loaded once per process, then reused) or a Model.
    step, n_steps: the communication step and the number of steps (points t_k = start_time
    + k step, k = 0..n_steps). inputs: {name: x or (x, dx) or (x, dx, ddx)} with arrays of
    n_steps + 1 values at the communication points (the derivatives are handed to the FMU
    with fmi2SetRealInputDerivatives: give exact ones when the input is analytic). params:
    {name: value}. outputs: names (default: every output). Raises FmuError (with the FMU's
    messages) when the FMU refuses a call, e.g. a parameter out of range."""
    if not isinstance(fmu, Model):
        key = os.path.abspath(os.fspath(fmu))
        stamp = os.stat(key).st_mtime_ns
        if key not in _models or _models[key][0] != stamp:
            _models[key] = (stamp, Model(key))
        fmu = _models[key][1]
    out, info = fmu.run(step, n_steps, inputs, params, outputs, start_time, stop_time)
    res = {"time": start_time + np.arange(int(n_steps) + 1) * step}
    for i, name in enumerate(info["outputs"]):
        res[name] = out[:, i].copy()
    return res
