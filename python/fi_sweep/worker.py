"""What runs on a Dask worker (and, the same code, in the one-by-one run without Dask).

`FmuPlugin` is a Dask WorkerPlugin that carries the FMU's bytes and the input tables: the
sweep registers it once, the scheduler hands it to every worker (also to a worker that
joins or is restarted later), and its `setup` extracts the FMU once into the worker's local
directory; every run the worker gets then reuses that directory (`run_task`). No shared
filesystem is assumed. This module imports only numpy, fmpy and distributed, so a worker
needs nothing else installed (the sweep uploads this package to it).

`Runner.run` simulates one run through fmpy and computes its metrics; it never raises: a run
the FMU rejects (or any other failure inside the run) comes back as a row with status
"failed" and the FMU's logged message. Metrics are plain numpy reductions of the outputs at
the communication points, so a run gives bit-identical metrics on every worker.
"""

import io
import math
import os
import pathlib
import shutil
import socket
import sys
import time
import zipfile

import numpy as np

try:
    import fmpy_compat
except ImportError:  # in the repository: scripts/fmpy_compat.py (on workers: shipped with us)
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "scripts"))
    import fmpy_compat

try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # the one-by-one run does not need Dask
    WorkerPlugin = object

FMI_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


def extract_fmu(fmu_bytes, directory):
    """Unzips the FMU into `directory` (fresh) and returns its model description."""
    from fmpy.model_description import read_model_description

    shutil.rmtree(directory, ignore_errors=True)
    os.makedirs(directory)
    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as z:
        z.extractall(directory)
    for root, _, files in os.walk(os.path.join(directory, "binaries")):
        for f in files:
            os.chmod(os.path.join(root, f), 0o755)
    return read_model_description(directory, validate=False)


class Runner:
    """One extracted FMU plus the sweep's task configuration; `run(run)` does one run."""

    def __init__(self, fmu_dir, model_description, config):
        fmpy_compat.patch()
        self.dir = fmu_dir
        self.md = model_description
        self.config = config
        self.where = f"{socket.gethostname()}:{os.getpid()}"
        self.runs = 0  # runs done with this extraction

    def run(self, run):
        """-> (row, timeseries or None) for run {run_id, sample, input, params}."""
        from fmpy import simulate_fmu
        from fmpy.simulation import instantiate_fmu

        cfg, sim = self.config, self.config["simulation"]
        inp = cfg["inputs"][run["input"]]
        messages = []

        def logger(_env, _instance, status, category, message):
            if status >= 1:
                text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
                messages.append(f"[{FMI_STATUS.get(status, status)}] {text}")

        row = {"run_id": run["run_id"], "sample": run["sample"], "input": run["input"], **run["params"]}
        ts = None
        t0, c0 = time.perf_counter(), time.process_time()
        fmu = None
        try:
            # our own instance (fmpy's simulate_fmu does not free its instance when a call
            # fails): freed below whatever happens, so failed runs leak nothing
            fmu = instantiate_fmu(self.dir, self.md, "CoSimulation", logger=logger)
            r = simulate_fmu(self.dir, validate=False, model_description=self.md, fmu_instance=fmu,
                             start_time=0.0, stop_time=sim["stop_time"], output_interval=sim["step"],
                             input=inp["table"], set_input_derivatives=sim["input_derivatives"],
                             start_values=dict(run["params"]), output=cfg["outputs"])
            if len(r) != sim["n_steps"] + 1:
                raise RuntimeError(f"the FMU returned {len(r)} points, expected {sim['n_steps'] + 1}")
            row.update(metrics(r, cfg, inp))
            if cfg["timeseries"]:
                ev = cfg["timeseries"]["every"]
                ts = {"time": np.arange(0, sim["n_steps"] + 1, ev) * sim["step"]}
                for v in cfg["timeseries"]["variables"]:
                    ts[v] = np.ascontiguousarray(r[v][::ev], dtype=float)
            row["status"], row["message"] = "ok", "; ".join(messages)
        except Exception as e:  # noqa: BLE001 - a failed run is a result, it must not stop the sweep
            text = "; ".join(messages)
            row["status"] = "failed"
            row["message"] = f"{text} ({type(e).__name__}: {e})" if text else f"{type(e).__name__}: {e}"
        finally:
            if fmu is not None:
                fmu.freeInstance()
        row["wall_s"] = time.perf_counter() - t0
        row["cpu_s"] = time.process_time() - c0
        row["worker"] = self.where
        self.runs += 1
        return row, ts


def metrics(r, cfg, inp):
    """The metrics of one run from fmpy's result `r` (outputs at the communication points
    t_k = k h, k = 0..n). RMS is over those points; F at a time is interpolated linearly
    between them; the harmonic amplitude and phase are the least-squares fit
    F = a sin(w t) + b cos(w t) + c over the whole periods (to the nearest step) that end at
    the stop time and start after `settle` (phase relative to the input's sine, degrees in
    (-180, 180]). Sums are math.fsum (correctly rounded) and sin/cos those of the C library,
    not numpy's CPU-dependent SIMD reductions and kernels: the metrics of a run are the same
    bits on every worker of a platform."""
    met, sim = cfg["metrics"], cfg["simulation"]
    out = {}
    for v in met["peak"]:
        out[f"peak_{v}"] = float(np.max(np.abs(r[v])))
    for v in met["rms"]:
        x = np.asarray(r[v], dtype=float)
        out[f"rms_{v}"] = math.sqrt(math.fsum(x * x) / len(x))
    tk = np.arange(sim["n_steps"] + 1) * sim["step"]
    if met["at"]:
        for t in met["at"]["times"]:
            for v in met["at"]["variables"]:
                out[f"{v}_at_{t:g}"] = float(np.interp(t, tk, r[v]))
    if met["harmonic"]:
        for v in met["harmonic"]["variables"]:
            out[f"amp_{v}"], out[f"phase_{v}_deg"] = (
                harmonic(tk, np.asarray(r[v], dtype=float), inp, met["harmonic"]["settle"], sim)
                if inp["type"] == "sine" else (math.nan, math.nan))
    return out


def harmonic(tk, x, inp, settle, sim):
    f, h, n = inp["frequency"], sim["step"], sim["n_steps"]
    periods = math.floor((sim["stop_time"] - settle) * f + 1e-9)
    k0 = n - round(periods / f / h)
    t, y = tk[k0:n], x[k0:n]
    w = 2 * np.pi * f
    basis = [np.array([math.sin(w * v) for v in t]), np.array([math.cos(w * v) for v in t]),
             np.ones_like(t)]
    gram = [[math.fsum(p * q) for q in basis] for p in basis]
    rhs = [math.fsum(p * y) for p in basis]
    a, b, _ = _solve3(gram, rhs)
    phase = math.degrees(math.atan2(b, a)) + (180.0 if inp["amplitude"] < 0 else 0.0)
    phase = (phase + 180.0) % 360.0 - 180.0
    return float(math.hypot(a, b)), float(180.0 if phase == -180.0 else phase)


def _solve3(m, r):
    """Cramer's rule for a 3x3 system in Python floats (no LAPACK kernel that may differ,
    e.g. by fused multiply-adds, from one CPU to the next). The Gram matrix here is well
    conditioned (sin, cos and 1 over whole periods are nearly orthogonal)."""

    def det(a):
        return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
                - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))

    d = det(m)
    cols = [[[r[i] if j == k else m[i][j] for j in range(3)] for i in range(3)] for k in range(3)]
    return [det(c) / d for c in cols]


class FmuPlugin(WorkerPlugin):
    """Ships the FMU and the task configuration to each worker; extracts the FMU once there."""

    def __init__(self, identity, fmu_bytes, config):
        self.name = f"fi-sweep-{identity[:16]}"
        self.fmu_bytes = fmu_bytes
        self.config = config
        self.runner = None
        self.extractions = 0

    def setup(self, worker):
        directory = os.path.join(worker.local_directory, self.name)
        self.runner = Runner(directory, extract_fmu(self.fmu_bytes, directory), self.config)
        self.extractions += 1

    def teardown(self, worker):
        if self.runner is not None:
            shutil.rmtree(self.runner.dir, ignore_errors=True)


def task_function():
    """The Dask task of one run: the worker's extracted FMU does it. Made by a factory so
    that cloudpickle ships the function by value: the scheduler deserializes task graphs,
    and it has no copy of this package (only the workers get it)."""

    def fi_sweep_run(plugin_name, run):
        from distributed import get_worker

        return get_worker().plugins[plugin_name].runner.run(run)

    return fi_sweep_run
