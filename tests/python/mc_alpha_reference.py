#!/usr/bin/env python3
"""Independent exact reference of the Monte Carlo over the fractional orders (the accuracy
test of the sweeps, tests/python/test_sweep_accuracy.py): F1, F2 at fixed times for the
runs of MC_SPEC (alpha1, alpha2 uniform on [0.02, 0.95], default bushing otherwise,
step-like x1 = 1 mm (1 - e^{-t/1.5 ms})).

How to run (by hand, not by CI; ~10 min on one core; the JSON output is committed):
    .venv/bin/python tests/python/mc_alpha_reference.py
Writes tests/python/data/mc_alpha_reference.json.

Method: that of scripts/reference_values.py (mpmath, not the Rust oracle nor the FMU): the
Laplace transforms of F1, F2 from docs/model.md, the Bromwich line deformed onto the rays
sigma0 + r e^{+-i theta} (mpmath.quad, tanh-sinh), plus the residues of the poles right of
the rays: the zeros of Z = m s^2 + P1 + P2 on the principal sheet (the input's poles and the cut lie left of the rays). For large orders the damping moves the zero of Z left of the rays (then it has no
residue there), so the zeros are searched from several starts and each counted only where
it lies right of the rays; the value is checked by a second contour (another theta and
sigma0, which may enclose other poles) and must agree to 1e-12 of the peak; of the
contours of CONTOURS the two that pass farthest from the zeros are used. The run's
parameters come from the spec's seeded design (fi_sweep.spec: sampling only), and the test
checks that they are the same bits.
"""
import json
import os
import pathlib
import sys
import time

import mpmath as mp

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parents[1]
OUT = HERE / "data" / "mc_alpha_reference.json"
mp.mp.dps = 20

DEFAULT = dict(m=0.44, k1=2.4e6, k2=1.6e6, c1=2.4e5, c2=1.6e5, alpha1=0.15, alpha2=0.15)
AMP, TC = 1e-3, 1.5e-3
# the reference times: communication points (multiples of 1e-5 s), dense after the kink
# at t = 0 where the fractional start-up sits
STEPS = [3, 10, 25, 50, 70, 100, 150, 200, 300, 500, 800, 1200, 2000]
H = 1e-5
STOP = 0.02


def mc_spec(fmu):
    return {
        "fmu": fmu,
        "design": {"method": "monte_carlo", "n": 16, "seed": 24,
                   "parameters": {"alpha1": {"low": 0.02, "high": 0.95}, "alpha2": {"low": 0.02, "high": 0.95}}},
        "inputs": [{"name": "step", "type": "steplike", "sleeve": "x1", "amplitude": AMP, "tc": TC}],
        "simulation": {"stop_time": STOP, "step": H},
        "metrics": {"peak": ["F1", "F2"],
                    "at": {"times": [k * H for k in STEPS], "variables": ["F1", "F2"]}},
    }


class Model:
    def __init__(self, par):
        self.m = mp.mpf(par["m"])
        self.k = [mp.mpf(par["k1"]), mp.mpf(par["k2"])]
        self.c = [mp.mpf(par["c1"]), mp.mpf(par["c2"])]
        self.a = [mp.mpf(par["alpha1"]), mp.mpf(par["alpha2"])]
        self.roots = self.find_roots()

    def P(self, i, s):
        return self.k[i] + self.c[i] * mp.power(s, self.a[i])  # principal branch

    def Z(self, s):
        return self.m * s * s + self.P(0, s) + self.P(1, s)

    def dZ(self, s):
        return 2 * self.m * s + sum(self.a[i] * self.c[i] * mp.power(s, self.a[i] - 1) for i in range(2))

    def find_roots(self):
        """Zeros of Z with Im > 0 on the principal sheet, from several starts: the undamped
        mode and the balances m s^2 = -c_i s^alpha_i (strong damping)."""
        starts = [mp.mpc(0, mp.sqrt((self.k[0] + self.k[1]) / self.m))]
        for i in range(2):
            r = (2 * self.c[i] / self.m) ** (1 / (2 - self.a[i]))
            for frac in (0.5, 0.8, 0.95):
                starts.append(r * mp.exp(1j * mp.pi * frac))
        roots = []
        for s0 in starts:
            try:
                z = mp.findroot(self.Z, s0, tol=mp.mpf(10) ** -15, maxsteps=200)
            except (ValueError, ZeroDivisionError):
                continue
            if not (z.imag > 0 and abs(mp.arg(z)) < mp.pi):
                continue
            if abs(self.Z(z)) > mp.mpf(10) ** -10 * abs(self.m * z * z):
                continue
            if all(abs(z - q) > 1e-8 * abs(z) for q in roots):
                roots.append(z)
        return roots

    def laplace(self, s, x1):
        p1, p2 = self.P(0, s), self.P(1, s)
        ms2 = self.m * s * s
        z = ms2 + p1 + p2
        return [-p1 * (ms2 + p2) * x1 / z, p1 * p2 * x1 / z]

    def numerators(self, s, x1):
        p1, p2 = self.P(0, s), self.P(1, s)
        ms2 = self.m * s * s
        return [-p1 * (ms2 + p2) * x1, p1 * p2 * x1]


def X(s):  # step-like input: AMP (1/s - 1/(s + 1/TC))
    return AMP / s - AMP / (s + 1 / mp.mpf(TC))


def response(model, t, theta, sigma0):
    t = mp.mpf(t)

    def right(q):
        return abs(mp.arg(q - sigma0)) < theta

    e = mp.exp(1j * theta)
    cache = {}

    def F(s):
        key = (s.real, s.imag)
        if key not in cache:
            cache[key] = model.laplace(s, X(s))
        return cache[key]

    out = []
    pts = [0, 10, 100, 1000, 4000, 1e4, 1e5, 1e6, 1e7, mp.inf]
    for k in range(2):
        out.append(mp.quad(lambda r, k=k: (F(sigma0 + r * e)[k] * mp.exp((sigma0 + r * e) * t) * e).imag,
                           pts, maxdegree=10) / mp.pi)
    # the input's poles (s = 0, -1/tc) and the branch cut lie left of the rays (sigma0 > 0):
    # the deformed contour keeps them on its left, no residue of theirs enters
    for p in (mp.mpf(0), -1 / mp.mpf(TC)):
        assert not right(p)
    for lam in model.roots:
        if right(lam):
            num = model.numerators(lam, X(lam))
            dz = model.dZ(lam)
            for k in range(2):
                out[k] += 2 * (num[k] / dz * mp.exp(lam * t)).real
    return out


CONTOURS = [(0.75, 20), (0.6, 60), (0.7, 40), (0.8, 10), (0.65, 100), (0.85, 5)]


def contours(model):
    """The two contours (theta, sigma0) of CONTOURS that pass farthest (in angle seen
    from sigma0) from every zero of Z: a pole next to a ray would spoil the quadrature."""
    def margin(c):
        theta, s0 = mp.pi * c[0], mp.mpf(c[1])
        return min([abs(abs(mp.arg(r - s0)) - theta) for r in model.roots] or [mp.pi])
    best = sorted(CONTOURS, key=margin, reverse=True)[:2]
    return [(mp.pi * c[0], mp.mpf(c[1])) for c in best]


def main():
    sys.path.insert(0, str(REPO / "python"))
    from fi_sweep.spec import Plan

    fmu = str(REPO / "target" / "fmu" / "FractionalIsolator.fmu")
    plan = Plan(mc_spec(fmu), HERE, name="mc_alpha")
    runs = []
    t0 = time.time()
    for run in plan.runs:
        par = dict(DEFAULT, **run["params"])
        model = Model(par)
        (ta, sa), (tb, sb) = contours(model)
        a = [response(model, k * H, ta, sa) for k in STEPS]
        b = [response(model, k * H, tb, sb) for k in STEPS]
        peak = max(abs(float(v)) for r in a for v in r)
        diff = max(abs(float(x - y)) for ra, rb in zip(a, b) for x, y in zip(ra, rb)) / peak
        print(f"run {run['run_id']}: alpha1 {par['alpha1']:.4f} alpha2 {par['alpha2']:.4f}, "
              f"roots {[mp.nstr(r, 8) for r in model.roots]}, contours agree to {diff:.1e} of the peak "
              f"({time.time() - t0:.0f} s)", flush=True)
        assert diff < 1e-12, diff
        runs.append({"run_id": run["run_id"], "params": run["params"],
                     "contours": [[float(ta / mp.pi), float(sa)], [float(tb / mp.pi), float(sb)]],
                     "roots": [[float(r.real), float(r.imag)] for r in model.roots],
                     "contour_agreement": diff,
                     "f1": [float(r[0]) for r in a], "f2": [float(r[1]) for r in a]})
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps({
        "generator": "tests/python/mc_alpha_reference.py", "dps": mp.mp.dps,
        "method": "Bromwich contour deformed to rays sigma0 + r e^{+-i theta} + residues (mpmath.quad); "
                  "a second contour as a check (contours: theta / pi, sigma0 of each run)",
        "spec": mc_spec("FMU"), "times": [k * H for k in STEPS], "steps": STEPS, "runs": runs}, indent=1))
    print(f"wrote {OUT} in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
