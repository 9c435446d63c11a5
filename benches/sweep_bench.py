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
- speed-up = rate(2 workers) / rate(1 worker);
- CPU per run: in the runs themselves (cpu_s of the results: the worker process's CPU
  while the run executes), in the rest of the worker processes (Dask), and in this process,
  which holds the LocalCluster's scheduler and the client (submission, results, storage),
  against the CPU time
  of the one-by-one simulation: the overhead in CPU, which other load on the machine changes
  much less than the wall-clock figures.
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

import pyarrow.parquet as pq  # noqa: E402
from distributed import Client  # noqa: E402

from fi_sweep.spec import Plan  # noqa: E402
from fi_sweep.sweep import local_cluster, run_sweep  # noqa: E402
from fi_sweep.worker import Runner, extract_fmu  # noqa: E402


def _cpu(client):
    """CPU seconds (user + system) used so far by the cluster's worker processes."""

    def cpu():
        import psutil

        t = psutil.Process().cpu_times()
        return t.user + t.system

    return sum(client.run(cpu).values())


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
        t0, c0 = time.perf_counter(), time.process_time()
        walls = [runner.run(r)[0]["wall_s"] for r in plan.runs]
        serial = time.perf_counter() - t0
        sim_cpu = (time.process_time() - c0) / n
        sim = statistics.fmean(walls)
        print(f"simulation alone (one by one, no Dask): {serial:.2f} s, {n / serial:.2f} runs/s, "
              f"{1e3 * sim:.1f} ms per run (median {1e3 * statistics.median(walls):.1f} ms), "
              f"CPU {1e3 * sim_cpu:.1f} ms per run")

        rates = {}
        for w in a.workers:
            t0 = time.perf_counter()
            with local_cluster(w) as cluster, Client(cluster) as client:
                t_cluster = time.perf_counter() - t0
                cpu0 = _cpu(client)
                me0 = time.process_time()
                s = run_sweep(plan, os.path.join(tmp, f"out{w}"), scheduler=cluster.scheduler_address,
                              progress=False, plot=False)
                me = time.process_time() - me0
                workers_cpu = _cpu(client) - cpu0
            assert s["ran"] == n and s["lost"] == 0 and s["failed"] == 0, s
            rows = pq.read_table(os.path.join(tmp, f"out{w}", "results.parquet")).to_pylist()
            in_worker = statistics.fmean(r["wall_s"] for r in rows)
            run_cpu = statistics.fmean(r["cpu_s"] for r in rows)
            rate = n / s["run_s"]
            rates[w] = rate
            overhead = w / rate - in_worker
            print(f"sweep, {w} worker(s): cluster start {t_cluster:.2f} s + shipping "
                  f"{s['startup_s']:.2f} s, {s['run_s']:.2f} s for the runs, {rate:.2f} runs/s; "
                  f"in-worker {1e3 * in_worker:.1f} ms per run, overhead {1e3 * overhead:.1f} ms per run; "
                  f"CPU per run: {1e3 * run_cpu:.1f} ms in the runs, {1e3 * (workers_cpu / n - run_cpu):.1f} ms "
                  f"more in the worker processes, {1e3 * me / n:.1f} ms in the scheduler + client process (one by one: "
                  f"{1e3 * sim_cpu:.1f} ms); load average {os.getloadavg()[0]:.2f}")
        if 1 in rates and 2 in rates:
            print(f"speed-up 2 workers / 1 worker: {rates[2] / rates[1]:.2f}")


if __name__ == "__main__":
    main()
