"""The sweep spec: reading, checking and expanding it into the list of runs.

A spec is a JSON or TOML file (example: examples/sweeps/mc_steplike.json):

    {
      "fmu": "../../target/fmu/FractionalIsolator.fmu",      # optional, relative to the spec
      "design": {
        "method": "monte_carlo",          # "grid" | "latin_hypercube" | "monte_carlo"
        "n": 200, "seed": 1,              # samples (lhs / monte_carlo) and their seed
        "parameters": {                   # the swept FMU parameters (names from its modelDescription)
          "k1": {"rel": 0.05},            # uniform on nominal (1 +- 0.05); nominal = the FMU start value
          "alpha1": {"delta": 0.02},      # uniform on nominal +- 0.02
          "c1": {"dist": "uniform", "low": 2e5, "high": 3e5},
          "c2": {"dist": "normal", "mean": 1.6e5, "std": 4e3},   # or "rel_std": 0.025
          "m": {"values": [0.40, 0.44]},  # grid values (for lhs / monte_carlo: uniform choice)
          "k2": {"low": 1e6, "high": 2e6, "num": 5, "scale": "log"}   # grid only: lin/log spaced
        },
        "fixed": {"max_step": 1e-5}       # parameters set in every run
      },
      "inputs": [                         # every sample is run with every input
        {"name": "step", "type": "steplike", "sleeve": "x1", "amplitude": 1e-3, "tc": 2e-3},
        {"name": "res", "type": "sine", "sleeve": "x1", "amplitude": 2e-4, "frequency": 550,
         "offset": 0.0},
        {"name": "rig", "type": "csv", "path": "rig.csv"}          # columns t, x1, x2 (SI)
      ],
      "simulation": {"stop_time": 0.06, "step": 1e-5, "input_derivatives": true},
      "metrics": {
        "peak": ["F1", "F2"],             # max |F| over the run
        "rms": ["F1", "F2"],              # sqrt(mean(F^2)) over the communication points
        "at": {"times": [0.001, 0.005], "variables": ["F2"]},      # F at given times
        "harmonic": {"variables": ["F1", "F2"], "settle": 0.01}    # sine inputs only
      },
      "timeseries": {"variables": ["F1", "F2"], "every": 10},      # optional second file
      "plot": {"metrics": ["peak_F2", "F2_at_0.001"]},             # optional: the plot's rows
      "description": "free text"
    }

Runs are numbered `run_id = sample * len(inputs) + input_index`; the samples are drawn here,
on the client, from the seed (numpy's PCG64 for Monte Carlo, scipy's LatinHypercube), so a
run's parameters do not depend on the workers. The step-like input is
x = amplitude (1 - exp(-t / tc)) for t >= 0, the sine x = offset + amplitude sin(2 pi f t) for
t >= 0 (the other sleeve stays at 0); the value before t = 0 is the value at t = 0 (0 for the
step-like input). Every input becomes arrays of its value and first and second derivative
at the communication points t_k (x(t_k), x'(t_k), x''(t_k); at t = 0 the right derivatives),
which the compiled master (fi_master) hands to the FMU at each point: value with
fmi2SetReal, the derivatives of orders 1 and 2 with fmi2SetRealInputDerivatives
(simulation.input_model "exact", the default). For the built-in signals they are exact; a
CSV signal (columns t, x1, x2, covering 0..stop_time) is interpolated by the cubic spline
through its samples (scipy's CubicSpline, not-a-knot) and its derivatives are the spline's
("interpolation": "linear": the straight lines between the samples, their slopes, no
curvature).
input_model "linear" gives the value and the secant slope to the next point instead (the
straight lines between the samples, what the sweeps used before), "none" the value only
(input_derivatives = false).
"""

import hashlib
import itertools
import json
import math
import pathlib

import numpy as np

from . import limits
from .limits import LimitError, human

REPO = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_FMU = REPO / "target" / "fmu" / "FractionalIsolator.fmu"
METHODS = ("grid", "latin_hypercube", "monte_carlo")
INPUT_TYPES = ("steplike", "sine", "csv")
# what the FMU is given at each communication point (README "Sweeps"): "exact" the value and
# the derivatives of orders 1 and 2 (analytic inputs: exact; CSV: the cubic spline's),
# "linear" the value and the secant slope to the next point (straight lines, what the
# sweeps gave before), "none" the value only (the FMU's input_extrapolation continues it)
INPUT_MODELS = ("exact", "linear", "none")


class SpecError(ValueError):
    """A spec that cannot be run; the message says which entry and why."""


def _no_duplicates(pairs):
    seen = {}
    for k, v in pairs:
        if k in seen:
            raise SpecError(f"key {k!r} appears twice in one object")
        seen[k] = v
    return seen


def load_spec(path, fmu=None):
    """Reads, checks and expands a spec file. `fmu` overrides the spec's FMU path.
    The spec is a regular file of at most limits.SPEC_MAX_BYTES, UTF-8 (a byte-order mark
    is accepted), without duplicate keys."""
    path = pathlib.Path(path)
    try:
        data = limits.read_limited(path, "the spec", limits.SPEC_MAX_BYTES)
    except LimitError as e:
        raise SpecError(str(e)) from None
    except OSError as e:
        raise SpecError(f"cannot read the spec {path}: {e.strerror}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SpecError(f"{path}: not UTF-8 text (byte {e.start})") from None
    if path.suffix.lower() == ".toml":
        import tomllib

        try:
            raw = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, ValueError, RecursionError) as e:
            raise SpecError(f"{path}: not valid TOML: {e}") from None
    else:
        try:
            raw = json.loads(text, object_pairs_hook=_no_duplicates)
        except json.JSONDecodeError as e:
            raise SpecError(f"{path}: not valid JSON: {e}") from None
        except SpecError as e:
            raise SpecError(f"{path}: {e}") from None
        except RecursionError:
            raise SpecError(f"{path}: nested too deeply") from None
        except ValueError as e:  # e.g. an integer of more than 4300 digits
            raise SpecError(f"{path}: not a valid JSON spec: {e}") from None
    return Plan(raw, path.parent, fmu=fmu, name=path.stem)


def _number(where, v):
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e300:
        raise SpecError(f"{where}: expected a finite number, got an integer of {len(str(abs(v)))} digits")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def _keys(where, d, allowed):
    if not isinstance(d, dict):
        raise SpecError(f"{where}: expected an object, got {d!r}")
    extra = sorted(set(d) - set(allowed))
    if extra:
        raise SpecError(f"{where}: unknown key(s) {', '.join(extra)} (allowed: {', '.join(allowed)})")


def _check_unpacked(fmu_path, fmu_bytes):
    """The FMU's members may not unpack to more than limits.FMU_MAX_UNPACKED (a zip bomb
    would fill every worker's disk)."""
    import io
    import zipfile

    try:
        with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as z:
            total = sum(i.file_size for i in z.infolist())
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise SpecError(f"{fmu_path}: not an FMU (zip archive): {e}") from None
    if total > limits.FMU_MAX_UNPACKED:
        raise SpecError(f"{fmu_path}: its files unpack to {human(total)} ({total} bytes), more than the "
                        f"limit of {human(limits.FMU_MAX_UNPACKED)}")


def _count(n):
    """1,000,000 or, for a number too long to print, 'about 10^4000'."""
    return f"{n:,}" if n < 10**15 else f"about 10^{len(str(n)) - 1}"


def _planned_bytes(n_steps, n_inputs, runs, columns):
    """What the client holds for a plan, from the sizes alone (measured, README, section Limits):
    per input its value and two derivatives at n + 1 points (48 bytes a point) and the
    signal being built (48 bytes a point more, for one input at a time), and per run its
    entry in the plan, its row in the store and its share of the Parquet table being
    written (about 1 kB + 120 bytes a column)."""
    per_point = 48 * (n_steps + 2)
    return per_point * (n_inputs + 2) + runs * (1000 + 120 * columns)


def _read_model(fmu_bytes):
    """Parameters {name: (type, start)} and output names of the FMU's modelDescription."""
    import io

    from fmpy.model_description import read_model_description

    md = read_model_description(io.BytesIO(fmu_bytes), validate=False)
    params, outputs = {}, []
    for v in md.modelVariables:
        if v.causality == "parameter":
            params[v.name] = (v.type, v.start)
        elif v.causality == "output":
            outputs.append(v.name)
    return params, outputs


def _check_name(where, name):
    """An input's name: any letters (not only ASCII), at most limits.MAX_NAME_CHARS, no
    control characters, no path separators and not "." or ".." (it becomes part of the
    plot's file name in --out; plot.file_name maps it to a safe one as well)."""
    import unicodedata

    if len(name) > limits.MAX_NAME_CHARS:
        raise SpecError(f"{where}: {len(name)} characters, more than the limit of {limits.MAX_NAME_CHARS}")
    bad = [c for c in name if c in "/\\" or unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")]
    if bad or name in (".", "..") or name != name.strip():
        raise SpecError(f"{where}: {name!r}: no path separators, control characters, surrounding blanks, "
                        "'.' or '..' in a name")


class Plan:
    """A checked spec: the FMU bytes, the input arrays, the runs and the result columns."""

    def __init__(self, raw, base_dir, fmu=None, name="sweep"):
        _keys("spec", raw, ("fmu", "design", "inputs", "simulation", "metrics", "timeseries",
                            "plot", "description"))
        self.name = name
        self.base_dir = pathlib.Path(base_dir)
        self.raw = raw
        fmu_path = pathlib.Path(fmu) if fmu else (
            self.base_dir / raw["fmu"] if "fmu" in raw else DEFAULT_FMU)
        if not fmu_path.exists():
            hint = " (build it with scripts/build-fmu)" if fmu_path == DEFAULT_FMU else ""
            raise SpecError(f"FMU {fmu_path} not found{hint}")
        self.fmu_path = fmu_path
        try:
            self.fmu_bytes = limits.read_limited(fmu_path, "the FMU", limits.FMU_MAX_BYTES)
        except LimitError as e:
            raise SpecError(str(e)) from None
        except OSError as e:
            raise SpecError(f"cannot read the FMU {fmu_path}: {e.strerror}") from None
        _check_unpacked(fmu_path, self.fmu_bytes)
        self.fmu_sha = hashlib.sha256(self.fmu_bytes).hexdigest()
        try:
            self.fmu_params, self.fmu_outputs = _read_model(self.fmu_bytes)
        except Exception as e:  # noqa: BLE001 - any failure here means "not an FMU we can read"
            raise SpecError(f"{fmu_path}: cannot read its modelDescription.xml: {e}") from None

        self._simulation(raw.get("simulation", {}))
        self._sizes(raw)  # before anything is allocated
        self._design(raw.get("design"))
        self._inputs(raw.get("inputs"))
        self._metrics(raw.get("metrics", {"peak": ["F1", "F2"], "rms": ["F1", "F2"]}))
        self._timeseries(raw.get("timeseries"))
        self.plot = raw.get("plot", {})
        self.runs = [
            {"run_id": s * len(self.inputs) + j, "sample": s, "input": inp,
             "params": dict(zip(self.param_names, row))}
            for s, row in enumerate(self.samples)
            for j, inp in enumerate(self.inputs)
        ]
        ident = {
            "design": raw.get("design"), "simulation": self.simulation,
            "metrics": self.metrics, "timeseries": self.timeseries,
            "inputs": {k: v["sha"] for k, v in self.inputs.items()}, "fmu": self.fmu_sha,
        }
        self.identity = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()

    # -- sections -----------------------------------------------------------------------

    def _sizes(self, raw):
        """Runs, inputs, parameters, columns and the planned memory from the spec's sizes,
        before any array or list is made (the entries' other checks come later)."""
        d = raw.get("design") if isinstance(raw.get("design"), dict) else {}
        inputs = raw.get("inputs")
        n_in = len(inputs) if isinstance(inputs, list) else 1
        if n_in > limits.MAX_INPUTS:
            raise SpecError(f"inputs: {n_in:,} input signals, more than the limit of {limits.MAX_INPUTS:,}")
        params = d.get("parameters") if isinstance(d.get("parameters"), dict) else {}
        fixed = d.get("fixed") if isinstance(d.get("fixed"), dict) else {}
        if len(params) + len(fixed) > limits.MAX_PARAMETERS:
            raise SpecError(f"design: {len(params) + len(fixed)} parameters, more than the limit of "
                            f"{limits.MAX_PARAMETERS:,}")
        method = d.get("method", "grid")
        samples, where = None, None
        if method == "grid":
            sizes = []
            for k, v in params.items():
                if not isinstance(v, dict):
                    continue
                num = len(v["values"]) if isinstance(v.get("values"), list) else v.get("num")
                if isinstance(num, int) and not isinstance(num, bool) and num >= 1:
                    sizes.append((k, num))
            samples = math.prod(n for _, n in sizes)
            where = ("design.parameters: a grid of " + " x ".join(f"{_count(n)} ({k})" for k, n in sizes)
                     + f" = {_count(samples)} points")
        else:
            n = d.get("n")
            if isinstance(n, int) and not isinstance(n, bool) and n >= 1:
                samples, where = n, f"design.n: {_count(n)} samples"
        runs = samples * n_in if samples is not None else 0
        if runs > limits.MAX_RUNS:
            raise SpecError(f"{where} x {n_in} input{'s' if n_in != 1 else ''} = {_count(runs)} runs, more than the "
                            f"limit of {limits.MAX_RUNS:,} runs per sweep (README, section Limits): split the "
                            "sweep into several (other seeds, or parts of the grid) with their own --out")
        m = raw.get("metrics") if isinstance(raw.get("metrics"), dict) else {}

        def count(v):
            return len(v) if isinstance(v, list) else 2

        at = m.get("at") if isinstance(m.get("at"), dict) else {}
        hm = m.get("harmonic") if isinstance(m.get("harmonic"), dict) else {}
        cols = (count(m.get("peak", [])) + count(m.get("rms", []))
                + (count(at.get("times", [])) * count(at.get("variables", [])) if at else 0)
                + (2 * count(hm.get("variables", [])) if hm else 0))
        if cols > limits.MAX_COLUMNS:
            raise SpecError(f"metrics: {cols:,} metric columns, more than the limit of {limits.MAX_COLUMNS:,}")
        n_steps = self.simulation["n_steps"]
        planned = _planned_bytes(n_steps, n_in, runs, cols + len(params) + len(fixed))
        if planned > limits.MAX_PLAN_BYTES:
            inputs_part = 48 * (n_steps + 2) * (n_in + 2)
            why = (f"simulation: {n_steps:,} steps x {n_in} inputs" if inputs_part > planned / 2
                   else f"{where} x {n_in} inputs = {runs:,} runs of {cols} metrics")
            raise SpecError(f"{why}: planned memory {human(planned)}, more than the limit of "
                            f"{human(limits.MAX_PLAN_BYTES)} (README, section Limits)")
        ts = raw.get("timeseries")
        if isinstance(ts, dict):
            every = ts.get("every", 1)
            nv = count(ts.get("variables", ["F1", "F2"]))
            if isinstance(every, int) and not isinstance(every, bool) and every >= 1:
                tsb = runs * (n_steps // every + 1) * (nv + 2) * 8
                if tsb > limits.MAX_TIMESERIES_BYTES:
                    raise SpecError(f"timeseries: {runs:,} runs x {n_steps // every + 1:,} points x {nv + 2} columns "
                                    f"= {human(tsb)}, more than the limit of {human(limits.MAX_TIMESERIES_BYTES)} "
                                    "(keep fewer points: a larger 'every')")

    def _simulation(self, s):
        _keys("simulation", s, ("stop_time", "step", "input_derivatives", "input_model"))
        stop = _number("simulation.stop_time", s.get("stop_time", 0.06))
        h = _number("simulation.step", s.get("step", 1e-5))
        if not (stop > 0 and h > 0):
            raise SpecError("simulation: stop_time and step must be > 0")
        if stop / h > limits.MAX_STEPS + 0.5:
            raise SpecError(f"simulation: stop_time / step = {stop:g} / {h:g} = {stop / h:.4g} communication "
                            f"steps per run, more than the limit of {limits.MAX_STEPS:,} (README, section Limits)")
        n = round(stop / h)
        if abs(n * h - stop) > 1e-9 * stop:
            raise SpecError(f"simulation: stop_time {stop} is not a whole number of steps {h}")
        deriv = s.get("input_derivatives", True)
        if not isinstance(deriv, bool):
            raise SpecError("simulation.input_derivatives: expected true or false")
        model = s.get("input_model", "exact" if deriv else "none")
        if model not in INPUT_MODELS:
            raise SpecError(f"simulation.input_model: one of {', '.join(INPUT_MODELS)}, got {model!r}")
        if model != "none" and not deriv:
            raise SpecError("simulation: input_derivatives = false contradicts input_model = " + repr(model))
        self.simulation = {"stop_time": stop, "step": h, "n_steps": n, "input_derivatives": model != "none",
                           "input_model": model}

    def _param(self, name):
        if name not in self.fmu_params:
            raise SpecError(f"design: {name!r} is not a parameter of the FMU "
                            f"(its parameters: {', '.join(self.fmu_params)})")
        return self.fmu_params[name]

    def _nominal(self, where, name, d):
        if "nominal" in d:
            return _number(f"{where}.nominal", d["nominal"])
        typ, start = self._param(name)
        if start is None:
            raise SpecError(f"{where}: the FMU gives no start value for {name}; state a nominal")
        return float(start)

    def _design(self, d):
        if d is None:
            raise SpecError("spec: no 'design' (the parameter set of the sweep)")
        _keys("design", d, ("method", "n", "seed", "parameters", "fixed"))
        method = d.get("method", "grid")
        if method not in METHODS:
            raise SpecError(f"design.method: {method!r} is not one of {', '.join(METHODS)}")
        params = d.get("parameters", {})
        _keys("design.parameters", params, list(self.fmu_params))
        fixed = d.get("fixed", {})
        _keys("design.fixed", fixed, list(self.fmu_params))
        both = sorted(set(params) & set(fixed))
        if both:
            raise SpecError(f"design: {', '.join(both)} both swept and fixed")
        self.method = method
        self.swept = list(params)
        self.fixed = {k: self._cast(k, _number(f"design.fixed.{k}", v)) for k, v in fixed.items()}
        self.param_names = self.swept + list(self.fixed)
        if method == "grid":
            axes = [self._grid_axis(k, v) for k, v in params.items()]
            rows = list(itertools.product(*axes)) if axes else [()]
        else:
            n = d.get("n")
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:
                raise SpecError(f"design.n: {method} needs a number of samples n >= 1")
            seed = d.get("seed")
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                raise SpecError(f"design.seed: {method} needs an integer seed >= 0")
            dims = len(params)
            if method == "monte_carlo":
                u = np.random.default_rng(seed).random((n, dims))
            else:
                from scipy.stats import qmc

                u = qmc.LatinHypercube(d=max(dims, 1), rng=np.random.default_rng(seed)).random(n)
            maps = [self._sampler(k, v) for k, v in params.items()]
            rows = [tuple(f(u[i, j]) for j, f in enumerate(maps)) for i in range(n)]
        self.samples = [tuple(self._cast(k, v) for k, v in zip(self.swept, r))
                        + tuple(self.fixed.values()) for r in rows]

    def _cast(self, name, v):
        typ, _ = self._param(name)
        if typ in ("Integer", "Enumeration"):
            if float(v) != int(v):
                raise SpecError(f"design: {name} is an {typ} parameter, got {v}")
            return int(v)
        if typ == "Boolean":
            return bool(v)
        return float(v)

    def _grid_axis(self, name, d):
        where = f"design.parameters.{name}"
        self._param(name)
        if "values" in d:
            _keys(where, d, ("values",))
            vals = d["values"]
            if not isinstance(vals, list) or not vals:
                raise SpecError(f"{where}.values: expected a non-empty list")
            return [_number(f"{where}.values", v) for v in vals]
        _keys(where, d, ("low", "high", "num", "scale", "rel", "delta", "nominal"))
        lo, hi = self._bounds(where, name, d)
        num = d.get("num")
        if not isinstance(num, int) or isinstance(num, bool) or num < 1:
            raise SpecError(f"{where}: a grid axis needs 'values' or low/high (or rel/delta) and num >= 1")
        scale = d.get("scale", "linear")
        if scale == "log":
            if lo <= 0:
                raise SpecError(f"{where}: a log axis needs low > 0")
            return list(np.geomspace(lo, hi, num))
        if scale != "linear":
            raise SpecError(f"{where}.scale: 'linear' or 'log', got {scale!r}")
        return list(np.linspace(lo, hi, num))

    def _bounds(self, where, name, d):
        if "rel" in d:
            nom, r = self._nominal(where, name, d), _number(f"{where}.rel", d["rel"])
            lo, hi = nom * (1 - r), nom * (1 + r)
        elif "delta" in d:
            nom, dd = self._nominal(where, name, d), _number(f"{where}.delta", d["delta"])
            lo, hi = nom - dd, nom + dd
        elif "low" in d and "high" in d:
            lo, hi = _number(f"{where}.low", d["low"]), _number(f"{where}.high", d["high"])
        else:
            raise SpecError(f"{where}: give low and high, or rel (relative) or delta (absolute) "
                            "around the nominal")
        if not lo <= hi:
            raise SpecError(f"{where}: low {lo} > high {hi}")
        return lo, hi

    def _sampler(self, name, d):
        """u in [0, 1) -> value: the inverse CDF of the stated distribution."""
        where = f"design.parameters.{name}"
        self._param(name)
        dist = d.get("dist", "values" if "values" in d else "uniform")
        if dist == "values":
            _keys(where, d, ("dist", "values"))
            vals = [_number(f"{where}.values", v) for v in d.get("values") or []]
            if not vals:
                raise SpecError(f"{where}.values: expected a non-empty list")
            return lambda u: vals[min(int(u * len(vals)), len(vals) - 1)]
        if dist == "uniform":
            _keys(where, d, ("dist", "low", "high", "rel", "delta", "nominal"))
            lo, hi = self._bounds(where, name, d)
            return lambda u: lo + u * (hi - lo)
        if dist == "normal":
            from scipy.special import ndtri

            _keys(where, d, ("dist", "mean", "std", "rel_std", "nominal"))
            mean = _number(f"{where}.mean", d["mean"]) if "mean" in d else self._nominal(where, name, d)
            if "std" in d:
                std = _number(f"{where}.std", d["std"])
            elif "rel_std" in d:
                std = abs(mean) * _number(f"{where}.rel_std", d["rel_std"])
            else:
                raise SpecError(f"{where}: a normal distribution needs std or rel_std")
            return lambda u: mean + std * float(ndtri(u)) if u > 0 else mean - 8 * std
        raise SpecError(f"{where}.dist: 'uniform', 'normal' or 'values', got {dist!r}")

    def _inputs(self, lst):
        if not isinstance(lst, list) or not lst:
            raise SpecError("spec: 'inputs' must be a non-empty list of input signals")
        h, n = self.simulation["step"], self.simulation["n_steps"]
        tk = np.arange(n + 2) * h  # communication points (one past the end for the last secant)
        self.inputs = {}
        for i, e in enumerate(lst):
            where = f"inputs[{i}]"
            if not isinstance(e, dict):
                raise SpecError(f"{where}: expected an object")
            typ = e.get("type")
            name = e.get("name", f"{typ}{i}")
            if not isinstance(name, str) or not name or name in self.inputs:
                raise SpecError(f"{where}.name: a unique non-empty name is needed")
            _check_name(f"{where}.name", name)
            info = {"type": typ}
            # value, first and second derivative of x1 and x2 at every communication point
            x = np.zeros((3, 2, n + 2))
            if typ in ("steplike", "sine"):
                allowed = ("name", "type", "sleeve", "amplitude") + (
                    ("tc",) if typ == "steplike" else ("frequency", "offset"))
                _keys(where, e, allowed)
                sleeve = e.get("sleeve", "x1")
                if sleeve not in ("x1", "x2"):
                    raise SpecError(f"{where}.sleeve: 'x1' or 'x2', got {sleeve!r}")
                amp = _number(f"{where}.amplitude", e.get("amplitude", 1e-3))
                j = 0 if sleeve == "x1" else 1
                if typ == "steplike":
                    tc = _number(f"{where}.tc", e.get("tc", 2e-3))
                    if tc <= 0:
                        raise SpecError(f"{where}.tc: must be > 0")
                    ex = np.exp(-tk / tc)
                    # (the derivatives at t = 0 are the right ones: the input starts there)
                    x[0, j], x[1, j], x[2, j] = amp * -np.expm1(-tk / tc), amp / tc * ex, -amp / tc**2 * ex
                else:
                    f = _number(f"{where}.frequency", e.get("frequency"))
                    if f <= 0:
                        raise SpecError(f"{where}.frequency: must be > 0")
                    off = _number(f"{where}.offset", e.get("offset", 0.0))
                    w = 2 * np.pi * f
                    sn, cs = np.sin(w * tk), np.cos(w * tk)
                    x[0, j], x[1, j], x[2, j] = off + amp * sn, amp * w * cs, -amp * w * w * sn
                    info.update(frequency=f, amplitude=amp, sleeve=sleeve, offset=off)
            elif typ == "csv":
                _keys(where, e, ("name", "type", "path", "interpolation"))
                interp = e.get("interpolation", "spline")
                if interp not in ("spline", "linear"):
                    raise SpecError(f"{where}.interpolation: 'spline' or 'linear', got {interp!r}")
                x = self._csv(where, e.get("path"), tk, interp)
            else:
                raise SpecError(f"{where}.type: one of {', '.join(INPUT_TYPES)}, got {typ!r}")
            model = self.simulation["input_model"]
            value = np.ascontiguousarray(x[0].T[: n + 1])  # (n + 1, 2): rows = points
            if model == "exact":
                dx, ddx = np.ascontiguousarray(x[1].T[: n + 1]), np.ascontiguousarray(x[2].T[: n + 1])
            elif model == "linear":  # the secant to the next point
                dx, ddx = np.ascontiguousarray((np.diff(x[0], axis=1) / h).T[: n + 1]), None
            else:
                dx = ddx = None
            info["x"], info["dx"], info["ddx"] = value, dx, ddx
            sha = hashlib.sha256(value.tobytes())
            for a in (dx, ddx):
                sha.update(b"-" if a is None else a.tobytes())
            info["sha"] = sha.hexdigest()
            self.inputs[name] = info

    def _csv(self, where, p, tk, interp="spline"):
        if not isinstance(p, str):
            raise SpecError(f"{where}.path: the CSV file (columns t, x1, x2) is needed")
        path = self._inside(f"{where}.path", p)
        try:
            raw = limits.read_limited(path, "the CSV file", limits.CSV_MAX_BYTES, nofollow=True)
            text = raw.decode("utf-8-sig")  # (Excel's "CSV UTF-8" starts with a byte-order mark)
        except LimitError as e:
            raise SpecError(f"{where}: {e}") from None
        except OSError as e:
            raise SpecError(f"{where}: cannot read {path}: {e.strerror}") from None
        except UnicodeDecodeError as e:
            raise SpecError(f"{where}: cannot read {path}: not UTF-8 text (byte {e.start})") from None
        import io

        try:
            try:
                data = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2)
            except ValueError:  # a header line
                data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
        except ValueError as e:
            raise SpecError(f"{where}: cannot read {path}: {e}") from None
        if not np.all(np.isfinite(data)):
            raise SpecError(f"{where}: {path}: a value is not a finite number")
        if data.shape[1] < 3 or len(data) < 2:
            raise SpecError(f"{where}: {path} needs columns t, x1, x2 and at least 2 rows")
        t = data[:, 0]
        if not np.all(np.diff(t) > 0):
            raise SpecError(f"{where}: {path}: times must increase strictly")
        stop = self.simulation["stop_time"]
        if t[0] > 0 or t[-1] < stop * (1 - 1e-12):
            raise SpecError(f"{where}: {path} covers {t[0]}..{t[-1]} s, the sweep needs 0..{stop} s")
        # the cubic spline through the samples (not-a-knot ends; C2: value, slope and
        # curvature continuous), its value and derivatives at the communication points;
        # past the last sample (the one point after the stop time) held at its end value
        # ("linear": the straight lines between the samples, value and the slope of the
        # segment that starts at or before the point, no curvature)
        from scipy.interpolate import CubicSpline

        x = np.zeros((3, 2, len(tk)))
        inside = tk <= t[-1]
        # (a sample within 1e-9 step of a point counts as on it: its segment starts there)
        slack = 1e-9 * (tk[1] - tk[0])
        seg = np.clip(np.searchsorted(t, tk[inside] + slack, side="right") - 1, 0, len(t) - 2)
        for j in (0, 1):
            if interp == "spline":
                sp = CubicSpline(t, data[:, 1 + j], bc_type="not-a-knot")
                for d in range(3):
                    x[d, j, inside] = sp(tk[inside], d)
            else:
                x[0, j, inside] = np.interp(tk[inside], t, data[:, 1 + j])
                x[1, j, inside] = (np.diff(data[:, 1 + j]) / np.diff(t))[seg]
            x[0, j, ~inside] = data[-1, 1 + j]
        return x

    def _inside(self, where, p):
        """The file a spec names, relative to the spec's folder and inside it: no absolute
        path, no '..' out of it, no symbolic link that leads out of it (the spec reads only
        the files in its folder that it names)."""
        rel = pathlib.PurePath(p)
        if not p or "\0" in p or rel.is_absolute() or pathlib.PureWindowsPath(p).drive:
            raise SpecError(f"{where}: {p!r}: a path relative to the spec's folder is needed")
        base = self.base_dir.resolve()
        path = (base / rel).resolve()
        if path != base and base not in path.parents:
            raise SpecError(f"{where}: {p!r} leads out of the spec's folder {base} (through '..' or a "
                            "symbolic link): put the file in that folder")
        return path

    def _metrics(self, m):
        _keys("metrics", m, ("peak", "rms", "at", "harmonic"))
        outs = self.fmu_outputs

        def variables(where, v):
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise SpecError(f"{where}: expected a list of output names")
            bad = [x for x in v if x not in outs]
            if bad:
                raise SpecError(f"{where}: {', '.join(bad)} not outputs of the FMU ({', '.join(outs)})")
            return v

        met = {"peak": variables("metrics.peak", m.get("peak", [])),
               "rms": variables("metrics.rms", m.get("rms", [])), "at": None, "harmonic": None}
        if "at" in m:
            _keys("metrics.at", m["at"], ("times", "variables"))
            times = [_number("metrics.at.times", t) for t in m["at"].get("times", [])]
            stop = self.simulation["stop_time"]
            if not times or any(t < 0 or t > stop for t in times):
                raise SpecError(f"metrics.at.times: a non-empty list of times in 0..{stop}")
            met["at"] = {"times": times,
                         "variables": variables("metrics.at.variables", m["at"].get("variables", ["F1", "F2"]))}
        if "harmonic" in m:
            hm = m["harmonic"]
            _keys("metrics.harmonic", hm, ("variables", "settle"))
            if not any(i["type"] == "sine" for i in self.inputs.values()):
                raise SpecError("metrics.harmonic: needs a sine input")
            settle = _number("metrics.harmonic.settle", hm.get("settle", self.simulation["stop_time"] / 2))
            met["harmonic"] = {"variables": variables("metrics.harmonic.variables", hm.get("variables", ["F1", "F2"])),
                               "settle": settle}
            for name, i in self.inputs.items():
                if i["type"] == "sine" and (self.simulation["stop_time"] - settle) * i["frequency"] < 1:
                    raise SpecError(f"metrics.harmonic: input {name} has less than one period after "
                                    f"settle = {settle} s")
        self.metrics = met
        cols = [f"peak_{v}" for v in met["peak"]] + [f"rms_{v}" for v in met["rms"]]
        if met["at"]:
            cols += [f"{v}_at_{t:g}" for t in met["at"]["times"] for v in met["at"]["variables"]]
        if met["harmonic"]:
            for v in met["harmonic"]["variables"]:
                cols += [f"amp_{v}", f"phase_{v}_deg"]
        if not cols:
            raise SpecError("metrics: no metric asked for")
        dup = sorted({c for c in cols if cols.count(c) > 1}) if len(set(cols)) != len(cols) else []
        if dup:
            raise SpecError(f"metrics: the column(s) {', '.join(dup)} would appear twice (metrics.at.times "
                            "that print the same with %g, or a variable listed twice)")
        self.metric_columns = cols

    def _timeseries(self, ts):
        if not ts:
            self.timeseries = None
            return
        _keys("timeseries", ts, ("variables", "every"))
        v = ts.get("variables", ["F1", "F2"])
        bad = [x for x in v if x not in self.fmu_outputs]
        if bad:
            raise SpecError(f"timeseries.variables: {', '.join(bad)} not outputs of the FMU")
        every = ts.get("every", 1)
        if not isinstance(every, int) or every < 1:
            raise SpecError("timeseries.every: an integer >= 1 (keep every n-th communication point)")
        self.timeseries = {"variables": v, "every": every}

    # -- what the workers get -------------------------------------------------------------

    def task_config(self):
        """The part of the plan every run needs (shipped once per worker with the FMU)."""
        return {
            "simulation": self.simulation, "metrics": self.metrics, "timeseries": self.timeseries,
            "inputs": {k: {kk: vv for kk, vv in v.items() if kk != "sha"} for k, v in self.inputs.items()},
            "outputs": sorted(set(self.metrics["peak"]) | set(self.metrics["rms"])
                              | set((self.metrics["at"] or {}).get("variables", []))
                              | set((self.metrics["harmonic"] or {}).get("variables", []))
                              | set((self.timeseries or {}).get("variables", []))),
        }
