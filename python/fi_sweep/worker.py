"""What runs on a Dask worker (and, the same code, in the one-by-one run without Dask).

`FmuPlugin` is a Dask WorkerPlugin that carries the FMU's bytes, the input arrays and the
compiled master (the files of the installed `fi_master` package: its Python module and the
extension built for this Python, abi3): the sweep registers it once, the scheduler hands it
to every worker (also to a worker that joins or is restarted later), and its `setup`
extracts the FMU once into the worker's local directory and loads its binary; every run the
worker gets then reuses it. No shared filesystem is assumed. This module imports only
numpy and distributed at the top (fi_master from the plugin; fmpy only for the reference
engine), so a worker needs nothing else installed (the sweep uploads this package to it).

`Runner.run` does one run and computes its metrics; it never raises: a run the FMU rejects
(or any other failure inside the run) comes back as a row with status "failed" and the
FMU's logged message. A Dask task is a batch of runs (`Runner.run_batch`): each run still
gives its own row. Two engines make the same FMI calls with the same arguments:
- "compiled" (the sweeps): fi_master's loop in Rust over the FMU's C API, no Python per step;
- "fmpy": the same sequence of calls stepped one by one from Python through fmpy's
  low-level FMU2Slave (the reference the tests compare the compiled loop with, bit for bit).
Per communication point t_k = k h: fmi2SetReal(x1, x2) (at k = 0 before
fmi2ExitInitializationMode), fmi2SetRealInputDerivatives (orders 1 and 2 in one call for the
"exact" input model, order 1 for "linear", none for "none"), fmi2GetReal(outputs), then
fmi2DoStep(t_k, h) up to the stop time.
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
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # the one-by-one run does not need Dask
    WorkerPlugin = object

FMI_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
ENGINES = ("compiled", "fmpy")


def extract_fmu(fmu_bytes, directory):
    """Unzips the FMU into `directory` (fresh) and returns the directory."""
    shutil.rmtree(directory, ignore_errors=True)
    os.makedirs(directory)
    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as z:
        z.extractall(directory)
    for root, _, files in os.walk(os.path.join(directory, "binaries")):
        for f in files:
            os.chmod(os.path.join(root, f), 0o755)
    return directory


def master_files():
    """{path: bytes} of the installed fi_master package (what FmuPlugin ships to workers)."""
    import fi_master

    pkg = pathlib.Path(fi_master.__file__).resolve().parent
    files = {}
    for p in sorted(pkg.iterdir()):
        if p.is_file() and (p.suffix == ".py" or p.name.startswith("_core")):
            files[f"fi_master/{p.name}"] = p.read_bytes()
    return files


def install_master(files, directory):
    """Writes the shipped fi_master package under `directory` and puts it first on sys.path
    (unless this process has imported an fi_master already); returns the module."""
    if files and "fi_master" not in sys.modules:
        for rel, data in files.items():
            path = os.path.join(directory, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as fh:
                fh.write(data)
        sys.path.insert(0, directory)
    import fi_master

    return fi_master


def _message(messages):
    return "; ".join(f"[{FMI_STATUS.get(st, st)}] {text}" for st, _, text in messages)


class Runner:
    """One extracted FMU plus the sweep's task configuration; `run(run)` does one run."""

    def __init__(self, fmu_dir, config, engine="compiled"):
        if engine not in ENGINES:
            raise ValueError(f"engine: one of {', '.join(ENGINES)}")
        self.dir = fmu_dir
        self.config = config
        self.engine = engine
        self.where = f"{socket.gethostname()}:{os.getpid()}"
        self.runs = 0  # runs done with this extraction
        self.last_timings = None  # (init_s, steps_s, end_s) of the last run's FMI calls
        import fi_master

        self.model = fi_master.Model(fmu_dir)  # (the fmpy engine uses its variable table)
        self.FmuError = fi_master.FmuError
        self.in_vrs = [self.model.variables[v][0] for v in ("x1", "x2")]
        self.outputs = config["outputs"]
        self.out_vrs = [self.model.variables[v][0] for v in self.outputs]

    def _params(self, params):
        real, ints = ([], []), ([], [])
        for k, v in params.items():
            vr, typ, _, _ = self.model.variables[k]
            dst = real if typ == "Real" else ints
            dst[0].append(vr)
            dst[1].append(float(v) if typ == "Real" else int(v))
        return real, ints

    def simulate(self, params, inp):
        """-> (out (n + 1, outputs), failed None or (call, status), messages, timings)."""
        sim = self.config["simulation"]
        n = sim["n_steps"]
        out = np.full((n + 1, len(self.out_vrs)), np.nan)
        (rv, rx), (iv, ix) = self._params(params)
        if self.engine == "compiled":
            failed, points, messages, timings = self.model.binary.run(
                self.model.guid, self.model.resource_uri, rv, rx, iv, ix, self.in_vrs,
                inp["x"], inp["dx"], inp["ddx"], self.out_vrs, out, 0.0, sim["step"], n, sim["stop_time"])
            return out, failed, messages, timings
        return self._simulate_fmpy(rv, rx, iv, ix, inp, out)

    def _simulate_fmpy(self, rv, rx, iv, ix, inp, out):
        """The compiled loop's calls one by one from Python on fmpy's FMU2Slave."""
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave

        sim = self.config["simulation"]
        n, h = sim["n_steps"], sim["step"]
        messages = []

        def logger(_env, _instance, status, category, message):
            text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
            text = text.replace("%%", "%")  # a printf format without arguments (the C logger formats it)
            cat = category.decode() if isinstance(category, bytes) else str(category)
            messages.append((status, cat, text))

        fmu = FMU2Slave(guid=self.model.guid, unzipDirectory=self.dir,
                        modelIdentifier=self.model.model_identifier, instanceName="fi_master")
        x, dx, ddx = inp["x"], inp["dx"], inp["ddx"]
        ivr = self.in_vrs
        dvr = ivr + ivr if ddx is not None else ivr
        orders = [1] * len(ivr) + ([2] * len(ivr) if ddx is not None else [])
        failed, call = None, "fmi2Instantiate"
        t0 = time.perf_counter()
        timings = [0.0, 0.0, 0.0]
        try:
            _instantiate_with_logger(fmu, logger)
            call = "fmi2SetupExperiment"
            fmu.setupExperiment(startTime=0.0, stopTime=sim["stop_time"])
            call = "fmi2EnterInitializationMode"
            fmu.enterInitializationMode()
            if rv:
                call = "fmi2SetReal (parameters)"
                fmu.setReal(rv, rx)
            if iv:
                call = "fmi2SetInteger (parameters)"
                fmu.setInteger(iv, ix)
            call = "fmi2SetReal (inputs at the start time)"
            fmu.setReal(ivr, list(x[0]))
            call = "fmi2ExitInitializationMode"
            fmu.exitInitializationMode()
            timings[0] = time.perf_counter() - t0
            t1 = time.perf_counter()
            for k in range(n + 1):
                t = k * h
                if k:
                    call = f"fmi2SetReal (inputs) at t = {t:e}"
                    fmu.setReal(ivr, list(x[k]))
                if dx is not None:
                    call = f"fmi2SetRealInputDerivatives at t = {t:e}"
                    vals = list(dx[k]) + (list(ddx[k]) if ddx is not None else [])
                    fmu.setRealInputDerivatives(dvr, orders, vals)
                call = f"fmi2GetReal at t = {t:e}"
                out[k] = fmu.getReal(self.out_vrs)
                if k < n:
                    call = f"fmi2DoStep at t = {t:e}"
                    fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=True)
            timings[1] = time.perf_counter() - t1
            call = "fmi2Terminate"
            fmu.terminate()
        except FMICallException as e:
            failed = (call, {2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal"}.get(e.status, str(e.status)))
        finally:
            try:
                fmu.freeInstance()
            except Exception:  # noqa: BLE001 - not instantiated
                pass
        return out, failed, messages, tuple(timings)

    def run(self, run):
        """-> (row, timeseries or None) for run {run_id, sample, input, params}."""
        cfg, sim = self.config, self.config["simulation"]
        inp = cfg["inputs"][run["input"]]
        row = {"run_id": run["run_id"], "sample": run["sample"], "input": run["input"], **run["params"]}
        ts = None
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            out, failed, messages, self.last_timings = self.simulate(run["params"], inp)
            if failed:
                text = _message(messages)
                why = f"{failed[0]} returned {failed[1]}"
                raise RunFailed(f"{text} ({why})" if text else why)
            r = {v: np.ascontiguousarray(out[:, i]) for i, v in enumerate(self.outputs)}
            row.update(metrics(r, cfg, inp))
            if cfg["timeseries"]:
                ev = cfg["timeseries"]["every"]
                ts = {"time": np.arange(0, sim["n_steps"] + 1, ev) * sim["step"]}
                for v in cfg["timeseries"]["variables"]:
                    ts[v] = np.ascontiguousarray(r[v][::ev], dtype=float)
            row["status"], row["message"] = "ok", _message(messages)
        except RunFailed as e:
            row["status"], row["message"] = "failed", str(e)
        except Exception as e:  # noqa: BLE001 - a failed run is a result, it must not stop the sweep
            row["status"], row["message"] = "failed", f"{type(e).__name__}: {e}"
        row["wall_s"] = time.perf_counter() - t0
        row["cpu_s"] = time.process_time() - c0
        row["worker"] = self.where
        self.runs += 1
        return row, ts

    def run_batch(self, runs):
        """The runs of one Dask task, one result (row, timeseries) per run."""
        return [self.run(r) for r in runs]


class RunFailed(Exception):
    pass


def _instantiate_with_logger(fmu, logger):
    """FMU2Slave.instantiate with a callback table that has our logger."""
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
        fmi2CallbackFreeMemoryTYPE, calloc, free

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu._keep_callbacks = cb
    fmu.instantiate(callbacks=cb, loggingOn=False)


def fsum(a):
    """math.fsum of a float64 array (correctly rounded: the same bits), by fi_master's
    compiled fsum when it is there."""
    try:
        from fi_master import fsum as fast
    except ImportError:
        return math.fsum(a)
    return fast(a)


def metrics(r, cfg, inp):
    """The metrics of one run from fmpy's result `r` (outputs at the communication points
    t_k = k h, k = 0..n). RMS is over those points; F at a time is interpolated linearly
    between them; the harmonic amplitude and phase are the least-squares fit
    F = a sin(w t) + b cos(w t) + c over the whole periods (to the nearest step) that end at
    the stop time and start after `settle` (phase relative to the input's sine, degrees in
    (-180, 180]). Sums are correctly rounded (math.fsum's value, computed by fi_master.fsum)
    and sin/cos those of the C library,
    not numpy's CPU-dependent SIMD reductions and kernels: the metrics of a run are the same
    bits on every worker of a platform."""
    met, sim = cfg["metrics"], cfg["simulation"]
    out = {}
    for v in met["peak"]:
        out[f"peak_{v}"] = float(np.max(np.abs(r[v])))
    for v in met["rms"]:
        x = np.asarray(r[v], dtype=float)
        out[f"rms_{v}"] = math.sqrt(fsum(x * x) / len(x))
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
    gram = [[fsum(p * q) for q in basis] for p in basis]
    rhs = [fsum(p * y) for p in basis]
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
    """Ships the FMU, the task configuration and the compiled master to each worker;
    extracts the FMU once there and loads its binary."""

    def __init__(self, identity, fmu_bytes, config, master=None):
        self.name = f"fi-sweep-{identity[:16]}"
        self.fmu_bytes = fmu_bytes
        self.config = config
        self.master = master or {}
        self.runner = None
        self.extractions = 0

    def setup(self, worker):
        directory = os.path.join(worker.local_directory, self.name)
        # (kept after teardown: the process has the extension module loaded)
        install_master(self.master, os.path.join(worker.local_directory, "fi_master_shipped"))
        self.runner = Runner(extract_fmu(self.fmu_bytes, directory), self.config)
        self.extractions += 1

    def teardown(self, worker):
        if self.runner is not None:
            shutil.rmtree(self.runner.dir, ignore_errors=True)


def task_function():
    """The Dask task of a batch of runs: the worker's extracted FMU does them, one result
    per run. Made by a factory so that cloudpickle ships the function by value: the
    scheduler deserializes task graphs, and it has no copy of this package (only the
    workers get it)."""

    def fi_sweep_runs(plugin_name, runs):
        from distributed import get_worker

        return get_worker().plugins[plugin_name].runner.run_batch(runs)

    return fi_sweep_runs
