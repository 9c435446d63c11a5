"""Benchmark of the sweeps (README "Sweeps", issue 24): the compiled master loop against the
C master of benches/c/master.c in the same run, and the throughput of a Dask sweep of the
60 ms example (examples/sweeps/mc_steplike.json, 6000 communication steps per run) on a
LocalCluster of 1 and of 2 workers.

    .venv/bin/python benches/sweep_bench.py [--runs 10000] [--workers 1 2] [--serial-runs 1000]

1. Per communication step, the same case in both masters, interleaved 3 times: the C
   master (benches/c/master.c built with gcc, `--only "h=1e-5 derivatives stop"`: 550 Hz
   sine on x1, x2 with order-1 derivatives, stop time, 1e6 steps) and fi_master's loop over
   numpy arrays of the same inputs, both on the binary inside the .fmu users get. Printed:
   ns per communication step of each and the loop's cost beyond the C master's.
2. Per run of the example, one by one in this process (worker.Runner, what a Dask worker
   does): wall and CPU per run, split into the FMU's initialization (fmi2Instantiate ..
   fmi2ExitInitializationMode, where the FMU measures the kink tables of each new bushing,
   and fmi2Terminate + fmi2FreeInstance), the FMU's own stepping (the C master's ns per
   step x 6000), the compiled loop beyond it (its stepping time minus that) and Python per
   run (arguments, metrics, the result row).
3. The sweep of --runs runs on a LocalCluster of N single-threaded workers (TLS, as
   `scripts/sweep` starts it), storing into a fresh directory: runs/s (first submission to
   last result stored), Dask's overhead per run (N / rate - mean in-worker wall time of a
   run), CPU per run: in the runs (split FMU / loop by part 2's shares), in the rest of the
   worker processes (Dask), in this process (scheduler + client: submission, results,
   journal, Parquet); speed-up of 2 workers over 1.
Timings depend on what else the machine runs: the load average is printed with them.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "python"))

import pyarrow.parquet as pq  # noqa: E402
from distributed import Client  # noqa: E402

import fi_master  # noqa: E402
from fi_sweep.spec import Plan  # noqa: E402
from fi_sweep.sweep import local_cluster, run_sweep  # noqa: E402
from fi_sweep.worker import Runner, extract_fmu  # noqa: E402

CASE = "h=1e-5 derivatives stop"


def load():
    return os.getloadavg()[0]


def build_c_master(tmp):
    rf = REPO / "vendor" / "reference-fmus"
    ft, master = os.path.join(tmp, "Feedthrough.so"), os.path.join(tmp, "master")
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-DFMI_VERSION=2", "-DMODEL_IDENTIFIER=Feedthrough",
                    "-DDISABLE_PREFIX", f"-I{rf}/include", f"-I{rf}/Feedthrough", f"{rf}/Feedthrough/model.c",
                    f"{rf}/src/fmi2Functions.c", f"{rf}/src/cosimulation.c", "-o", ft], check=True)
    subprocess.run(["gcc", "-O2", "-std=c11", f"-I{rf}/include", str(REPO / "benches" / "c" / "master.c"),
                    "-ldl", "-lm", "-o", master], check=True)
    return master, ft


def c_master_ns(master, ft, model):
    so = model.binary.path
    v = model.variables
    out = subprocess.run([master, so, ft, model.guid, *(str(v[k][0]) for k in ("x1", "x2", "F1", "F2")),
                          "--only", CASE], capture_output=True, text=True, check=True).stdout
    # "<case>: isolator alone 91.3 ns per communication step"
    return float(out.split("isolator alone")[1].split("ns")[0])


def compiled_ns(model, n=1_000_000, order2=False):
    """The C master's case through fi_master: same inputs (550 Hz, x1 = 2e-4 sin, x2 =
    -1e-4 cos, their slopes; order 2 too when asked), stop time, 1e6 steps."""
    h, w = 1e-5, 2 * np.pi * 550
    t = np.arange(n + 1) * h
    sn, cs = np.sin(w * t), np.cos(w * t)
    x = np.column_stack([2e-4 * sn, -1e-4 * cs])
    dx = np.column_stack([2e-4 * w * cs, 1e-4 * w * sn])
    ddx = np.column_stack([-2e-4 * w * w * sn, 1e-4 * w * w * cs]) if order2 else None
    out = np.empty((n + 1, 2))
    v = model.variables
    failed, _, _, (ti, ts, te) = model.binary.run(model.guid, model.resource_uri, [], [], [], [],
                                                  [v["x1"][0], v["x2"][0]], x, dx, ddx,
                                                  [v["F1"][0], v["F2"][0]], out, 0.0, h, n, n * h)
    assert failed is None, failed
    return ts / n * 1e9


def _cpu(client):
    """CPU seconds (user + system) used so far by the cluster's worker processes."""

    def cpu():
        import psutil

        t = psutil.Process().cpu_times()
        return t.user + t.system

    return sum(client.run(cpu).values())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10000)
    ap.add_argument("--serial-runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--spec", default=str(REPO / "examples" / "sweeps" / "mc_steplike.json"))
    a = ap.parse_args()
    spec_path = pathlib.Path(a.spec)
    raw = json.loads(spec_path.read_text())
    raw["design"]["n"] = a.runs
    plan = Plan(raw, spec_path.parent, name="bench")
    n = len(plan.runs)
    steps = plan.simulation["n_steps"]
    print(f"sweep_bench: {n} runs, {steps} communication steps each, {os.cpu_count()} cores, "
          f"load average {load():.2f}")

    with tempfile.TemporaryDirectory(prefix="fi-sweep-bench-") as tmp:
        d = extract_fmu(plan.fmu_bytes, os.path.join(tmp, "fmu"))
        model = fi_master.Model(d)
        master, ft = build_c_master(tmp)
        c_ns, f_ns = [], []
        for _ in range(3):
            c_ns.append(c_master_ns(master, ft, model))
            f_ns.append(compiled_ns(model))
        f2_ns = compiled_ns(model, order2=True)
        c, f = min(c_ns), min(f_ns)
        print(f"1. per communication step ({CASE}, 1e6 steps, best of 3 interleaved): C master {c:.1f} ns "
              f"(all {', '.join(f'{x:.1f}' for x in c_ns)}), fi_master {f:.1f} ns (all "
              f"{', '.join(f'{x:.1f}' for x in f_ns)}): loop beyond the C master {f - c:+.1f} ns = "
              f"{(f - c) / c:+.1%} of the FMU's stepping; with order-2 derivatives too (the sweeps' input "
              f"model) {f2_ns:.1f} ns; load average {load():.2f}")

        # 2. one by one in this process
        runner = Runner(d, plan.task_config())
        runs = plan.runs[: a.serial_runs]
        runner.run(runs[0])
        inits, stepss, ends, walls = [], [], [], []
        t0, c0 = time.perf_counter(), time.process_time()
        for r in runs:
            row, _ = runner.run(r)
            assert row["status"] == "ok", row
            ti, ts, te = runner.last_timings
            inits.append(ti)
            stepss.append(ts)
            ends.append(te)
            walls.append(row["wall_s"])
        run_wall = statistics.fmean(walls)
        run_cpu = (time.process_time() - c0) / len(runs)
        init, stepping, end = (statistics.fmean(v) for v in (inits, stepss, ends))
        own = c * 1e-9 * steps
        loop_c = stepping - own
        python = run_wall - init - stepping - end
        print(f"2. one run of the example, one by one ({len(runs)} runs, no Dask): {1e3 * run_wall:.3f} ms wall, "
              f"{1e3 * run_cpu:.3f} ms CPU per run = FMU initialization + termination {1e3 * (init + end):.3f} ms "
              f"(instantiate .. exitInitializationMode {1e3 * init:.3f} ms) + FMU stepping {1e3 * own:.3f} ms "
              f"({steps} x {c:.1f} ns, the C master's) + compiled loop beyond it {1e3 * loop_c:.3f} ms + Python "
              f"per run (arguments, metrics, row) {1e3 * python:.3f} ms; master cost beyond the FMU's stepping "
              f"{1e3 * (loop_c + python):.3f} ms = {(loop_c + python) / own:.2f} x the stepping "
              f"(the compiled loop alone {loop_c / own:.2f} x); load average {load():.2f}")
        shares = {"fmu": (init + end + own) / run_wall, "loop": (loop_c + python) / run_wall}

        rates = {}
        for w in a.workers:
            t0 = time.perf_counter()
            with local_cluster(w) as cluster, Client(cluster) as client:
                t_cluster = time.perf_counter() - t0
                cpu0 = _cpu(client)
                me0 = time.process_time()
                l0 = load()
                s = run_sweep(plan, os.path.join(tmp, f"out{w}"), scheduler=cluster.scheduler_address,
                              security=cluster.security, progress=False, plot=False)
                me = time.process_time() - me0
                workers_cpu = _cpu(client) - cpu0
            assert s["ran"] == n and s["lost"] == 0 and s["failed"] == 0, s
            rows = pq.read_table(os.path.join(tmp, f"out{w}", "results.parquet"),
                                 columns=["wall_s", "cpu_s"]).to_pylist()
            in_worker = statistics.fmean(r["wall_s"] for r in rows)
            cpu_run = statistics.fmean(r["cpu_s"] for r in rows)
            rate = n / s["run_s"]
            rates[w] = rate
            overhead = w / rate - in_worker
            print(f"3. sweep, {w} worker(s), {s['batch']} runs per task: cluster start {t_cluster:.2f} s + shipping "
                  f"{s['startup_s']:.2f} s, {s['run_s']:.2f} s for the runs, {rate:.1f} runs/s; in-worker "
                  f"{1e3 * in_worker:.3f} ms per run, Dask overhead {1e3 * overhead:.3f} ms per run; CPU per run: "
                  f"{1e3 * cpu_run:.3f} ms in the runs (FMU {1e3 * cpu_run * shares['fmu']:.3f}, loop "
                  f"{1e3 * cpu_run * shares['loop']:.3f}), Dask {1e3 * (workers_cpu / n - cpu_run):.3f} ms in the "
                  f"worker processes + {1e3 * me / n:.3f} ms in the scheduler + client process; load average "
                  f"{l0:.2f} before, {load():.2f} after")
        if 1 in rates and 2 in rates:
            print(f"speed-up 2 workers / 1 worker: {rates[2] / rates[1]:.2f}")


if __name__ == "__main__":
    main()
