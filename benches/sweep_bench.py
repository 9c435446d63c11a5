"""Benchmark of the Dask sweep (README "Sweeps"): runs per second with 1 and 2 workers for
the 200 runs of examples/sweeps/mc_steplike.json (60 ms step-like case, 6000 communication
steps of 1e-5 s each), the overhead per run beyond the simulation itself, and the speed-up.

    .venv/bin/python benches/sweep_bench.py [--runs 200] [--workers 1 2]

- simulation: the same runs one after the other in this process (fi_sweep's Runner, fmpy's
  simulate_fmu on an extracted FMU, no Dask, no storage): its mean per run is the
  simulation itself;
- sweep with N workers: run_sweep on a LocalCluster of N single-threaded worker processes,
  storing into a fresh output directory; start-up (cluster, shipping code and FMU) is
  reported apart; rate = runs / (first submission .. last result stored);
- overhead per run = N / rate - mean in-worker wall time of a run (what Dask, the transfer
  of the results and the storage add to each run on a busy worker);
- speed-up = rate(2 workers) / rate(1 worker).
Timings depend on what else the machine runs: the load average is printed with them.
"""

import argparse
import json
import os
import pathlib
import statistics
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "python"))

from fi_sweep.spec import Plan  # noqa: E402
from fi_sweep.sweep import run_sweep  # noqa: E402
from fi_sweep.worker import Runner, extract_fmu  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--spec", default=str(REPO / "examples" / "sweeps" / "mc_steplike.json"))
    a = ap.parse_args()
    spec_path = pathlib.Path(a.spec)
    raw = json.loads(spec_path.read_text())
    raw["design"]["n"] = a.runs
    plan = Plan(raw, spec_path.parent, name="bench")
    n = len(plan.runs)
    print(f"sweep_bench: {n} runs, {plan.simulation['n_steps']} communication steps each, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")

    with tempfile.TemporaryDirectory(prefix="fi-sweep-bench-") as tmp:
        d = os.path.join(tmp, "fmu")
        runner = Runner(d, extract_fmu(plan.fmu_bytes, d), plan.task_config())
        runner.run(plan.runs[0])  # warm-up (imports, first dlopen)
        t0 = time.perf_counter()
        walls = [runner.run(r)[0]["wall_s"] for r in plan.runs]
        serial = time.perf_counter() - t0
        sim = statistics.fmean(walls)
        print(f"simulation alone (one by one, no Dask): {serial:.2f} s, {n / serial:.2f} runs/s, "
              f"{1e3 * sim:.1f} ms per run (median {1e3 * statistics.median(walls):.1f} ms)")

        rates = {}
        for w in a.workers:
            s = run_sweep(plan, os.path.join(tmp, f"out{w}"), n_workers=w, progress=False, plot=False)
            assert s["ran"] == n and s["lost"] == 0 and s["failed"] == 0, s
            import pyarrow.parquet as pq

            rows = pq.read_table(os.path.join(tmp, f"out{w}", "results.parquet")).to_pylist()
            in_worker = statistics.fmean(r["wall_s"] for r in rows)
            rate = n / s["run_s"]
            rates[w] = rate
            overhead = w / rate - in_worker
            print(f"sweep, {w} worker(s): start-up {s['startup_s']:.2f} s, {s['run_s']:.2f} s for the runs, "
                  f"{rate:.2f} runs/s; in-worker {1e3 * in_worker:.1f} ms per run, overhead "
                  f"{1e3 * overhead:.1f} ms per run ({1e3 * (w / rate - sim):.1f} ms beyond the "
                  f"one-by-one simulation); load average {os.getloadavg()[0]:.2f}")
        if 1 in rates and 2 in rates:
            print(f"speed-up 2 workers / 1 worker: {rates[2] / rates[1]:.2f}")


if __name__ == "__main__":
    main()
