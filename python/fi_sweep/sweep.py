"""Running a sweep: on Dask distributed (`run_sweep`) or one run after the other (`run_serial`).

`run_sweep` starts a dask.distributed LocalCluster with one single-threaded worker process
per core (or attaches to an existing cluster by its scheduler address), ships this package
and the FMU to the workers (an UploadFile plugin and `worker.FmuPlugin`: nothing assumes a
shared filesystem), submits the runs that the output directory does not hold yet (a bounded
window of tasks in flight, so a sweep of many runs (up to limits.MAX_RUNS) does not flood the scheduler),
stores each result as it arrives (`store.ResultStore`) and shows a progress bar (runs done,
failed, rate, time left). A worker that dies costs only its runs in flight: the scheduler
reruns them elsewhere. A run that fails inside the FMU is recorded as failed and the sweep
goes on. Ctrl-C (or a crash) loses nothing that had arrived; the same command resumes.
"""

import hashlib
import math
import os
import pathlib
import signal
import tempfile
import threading
import time
import uuid
import zipfile

from .spec import REPO
from .store import ResultStore

PACKAGE_DIR = pathlib.Path(__file__).resolve().parent

# Dask settings of the workers of the local cluster. The statistical profiler samples the
# stack of the running task every 10 ms, taking the GIL from fmpy's Python master loop; off,
# a run costs less CPU in a worker (see benches/sweep_bench.py). For workers of an existing
# cluster set it where they start: DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False.
# The periodic work of an idle cluster (the event-loop tick monitor every 20 ms, psutil's
# system monitor every 0.5 s, work stealing every 0.1 s) took 5.9 % of a core in the
# scheduler + client and 5.7 % in two workers; with a 1 s tick, a 5 s monitor and no work
# stealing (the sweep keeps a bounded window of equal tasks, nothing to steal) 2.8 % / 2.2 %.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s",
                 "distributed.scheduler.work-stealing": False}


def _code_zip(directory):
    """This package as one zip for Dask's UploadFile plugin."""
    path = os.path.join(directory, "fi_sweep_code.zip")
    with zipfile.ZipFile(path, "w") as z:
        for p in sorted(PACKAGE_DIR.glob("*.py")):
            z.write(p, f"fi_sweep/{p.name}")
    return path


class _Progress:
    def __init__(self, total, initial, enabled):
        self.failed = 0
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", dynamic_ncols=True,
                            smoothing=0.1, desc="sweep")

    def update(self, rows):
        self.failed += sum(r["status"] != "ok" for r in rows)
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed {self.failed}", refresh=False)
            self.bar.update(len(rows))

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _finish(store, plan, out_dir, plot):
    store.close()  # (idempotent)
    if plot:
        from .plot import summary_plot

        return summary_plot(plan, out_dir)
    return []


def run_serial(plan, out_dir, progress=False, plot=False, retry_failed=False, on_result=None, engine="compiled"):
    """The same runs one after the other in this process, without Dask (the reference the
    tests compare the distributed sweep with, and `--serial` for debugging). engine
    "fmpy" steps the same FMI calls one by one through fmpy's FMU2Slave instead of the
    compiled loop (worker.Runner)."""
    from .worker import Runner, extract_fmu

    store = ResultStore(out_dir, plan)
    done = store.done_ids(retry_failed)
    todo = [r for r in plan.runs if r["run_id"] not in done]
    bar = _Progress(len(plan.runs), len(plan.runs) - len(todo), progress)
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="fi-sweep-") as tmp:
            runner = Runner(extract_fmu(plan.fmu_bytes, os.path.join(tmp, "fmu")), plan.task_config(), engine=engine)
            for run in todo:
                row, ts = runner.run(run)
                store.add(row, ts)
                bar.update([row])
                if on_result:
                    on_result(row)
    finally:
        bar.close()
        store.close()
    figures = _finish(store, plan, out_dir, plot)
    return {"runs": len(plan.runs), "skipped": len(plan.runs) - len(todo), "ran": len(todo),
            "failed": sum(r["status"] != "ok" for r in store.rows.values()), "lost": 0,
            "wall_s": time.perf_counter() - t0, "workers": 1, "figures": figures}


def security_from(ca_file=None, cert=None, key=None, require_encryption=None):
    """Dask Security for a tls:// scheduler: the CA that signed the cluster's certificates
    and this client's certificate and key (PEM files; the key may be inside the certificate
    file). None of them given: None, and Dask's configuration (distributed.comm.tls.*, e.g.
    in ~/.config/dask/distributed.yaml) applies as for any Dask client."""
    if not (ca_file or cert or key):
        return None
    from distributed.security import Security

    for what, f in (("CA file", ca_file), ("certificate", cert), ("key", key)):
        if f and not os.path.isfile(f):
            raise OSError(f"TLS {what} {f} not found")
    if not (ca_file and cert):
        raise OSError("TLS needs the CA file (--tls-ca-file) and this client's certificate (--tls-cert, "
                      "with --tls-key unless the key is in the certificate file)")
    return Security(tls_ca_file=ca_file, tls_client_cert=cert, tls_client_key=key,
                    require_encryption=True if require_encryption is None else require_encryption)


def local_cluster(n_workers):
    """The LocalCluster of a sweep: n single-threaded worker processes on 127.0.0.1, TLS
    with a temporary certificate, no dashboard."""
    import logging

    import dask
    from distributed import LocalCluster

    from distributed.security import Security

    # TLS with a certificate made for this cluster only (Security.temporary: a fresh key and
    # self-signed certificate in memory, require_encryption): no other process or user on
    # this machine can connect to its scheduler or workers and run code there
    with dask.config.set(WORKER_CONFIG):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=None, silence_logs=logging.ERROR,
                            security=Security.temporary(), protocol="tls://", host="127.0.0.1")


def default_batch(todo, threads):
    """Runs per Dask task: enough that Dask's per-task cost (a few ms of scheduler, worker
    and client work) is spread over many runs, few enough that every worker gets several
    tasks (load balance, and little to redo when a worker dies): at most 64."""
    return max(1, min(64, math.ceil(todo / (4 * max(threads, 1)))))


def run_sweep(plan, out_dir, scheduler=None, n_workers=None, progress=True, plot=True,
              retry_failed=False, on_result=None, window=None, cluster_timeout="30s",
              security=None, batch=None):
    """Runs the missing runs of `plan` on Dask and stores them in `out_dir`.

    scheduler: "tls://host:port" (or "tcp://host:port" on a trusted network) of an
    existing cluster, with `security` (a distributed.security.Security, see
    security_from; None: Dask's configuration); None starts a LocalCluster with
    `n_workers` (default: one per core) single-threaded worker processes for this sweep.
    batch: runs per Dask task (default_batch); window: tasks in flight.
    on_result(row) is called in the client after each stored result (tests use it).
    Returns a summary dict (runs, skipped, ran, failed, lost, wall_s, workers, figures, and
    startup_s: cluster start and shipping, run_s: first submission to last result, batch)."""
    from distributed import Client, as_completed
    from distributed.diagnostics.plugin import UploadFile

    from .worker import FmuPlugin, master_files, task_function

    store = ResultStore(out_dir, plan)
    done = store.done_ids(retry_failed)
    todo = [r for r in plan.runs if r["run_id"] not in done]
    summary = {"runs": len(plan.runs), "skipped": len(plan.runs) - len(todo), "ran": 0,
               "failed": 0, "lost": 0, "wall_s": 0.0, "workers": 0, "figures": []}
    if not todo:
        summary["failed"] = sum(r["status"] != "ok" for r in store.rows.values())
        summary["figures"] = _finish(store, plan, out_dir, plot)
        return summary

    cluster = client = plugin = code_name = None
    bar = None
    futures = set()
    completed = False
    t0 = time.perf_counter()
    try:
        if scheduler:
            client = Client(scheduler, timeout=cluster_timeout, security=security)
        else:
            # the worker processes inherit an ignored SIGINT: Ctrl-C in a terminal then stops
            # only this process, which stores what has arrived and closes the cluster (else
            # every worker would die on its own with a traceback)
            main = threading.current_thread() is threading.main_thread()
            old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
            try:
                cluster = local_cluster(n_workers or os.cpu_count() or 1)
            finally:
                if main:
                    signal.signal(signal.SIGINT, old)
            client = Client(cluster)
        with tempfile.TemporaryDirectory(prefix="fi-sweep-code-") as tmp:
            code = _code_zip(tmp)
            with open(code, "rb") as fh:
                code_name = f"fi-sweep-code-{hashlib.sha256(fh.read()).hexdigest()[:16]}"
            # (named: the class's default name "upload_file" would replace a user's upload)
            client.register_plugin(UploadFile(code), name=code_name)
        plugin = FmuPlugin(plan.identity, plan.fmu_bytes, plan.task_config(), master_files())
        client.register_plugin(plugin)
        t_submit = time.perf_counter()
        summary["startup_s"] = t_submit - t0
        threads = sum(client.nthreads().values()) or 1
        summary["workers"] = len(client.nthreads())
        batch = batch or default_batch(len(todo), threads)
        summary["batch"] = batch
        window = window or max(4, 2 * threads)
        bar = _Progress(len(plan.runs), summary["skipped"], progress)
        batches = (todo[i:i + batch] for i in range(0, len(todo), batch))
        tag = f"{plan.identity[:12]}-{uuid.uuid4().hex[:6]}"  # unique per start of the sweep
        run_task = task_function()

        def submit():
            runs = next(batches, None)
            if runs is None:
                return None
            f = client.submit(run_task, plugin.name, runs, pure=False,
                              key=f"fi-sweep-{tag}-runs-{runs[0]['run_id']}-{runs[-1]['run_id']}")
            futures.add(f)
            sizes[f.key] = len(runs)
            return f

        sizes = {}
        ac = as_completed([f for f in (submit() for _ in range(window)) if f is not None])
        for f in ac:
            futures.discard(f)
            if f.status == "finished":
                results = f.result()
                f.release()  # done with it: a worker dying now must not make Dask recompute it
                store.add_many(results)  # one journal line per run, one fsync per batch
                rows = [row for row, _ in results]
                bar.update(rows)
                summary["ran"] += len(rows)
                if on_result:
                    for row in rows:
                        on_result(row)
            else:  # the scheduler gave up on it (e.g. KilledWorker after repeated deaths)
                summary["lost"] += sizes[f.key]
                err = f.exception()
                print(f"sweep: {f.key} not done ({type(err).__name__}: {err}); its runs stay "
                      "missing and the next start of the same sweep runs them")
            nf = submit()
            if nf is not None:
                ac.add(nf)
        summary["run_s"] = time.perf_counter() - t_submit
        completed = True
    finally:  # also on Ctrl-C or an error: store what has arrived, stop what we started
        if bar is not None:
            bar.close()
        store_error = store.close(raise_error=False)  # (a full disk: raised once the cluster is closed)
        try:
            if client is not None and futures:
                client.cancel(list(futures))
            if client is not None and cluster is None and plugin is not None:
                client.unregister_worker_plugin(plugin.name)  # a shared cluster: free FMU copies
                client.unregister_worker_plugin(code_name)
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        except Exception:  # noqa: BLE001 - a cluster already gone (Ctrl-C reaches the workers too)
            pass
        if store_error is not None:
            raise store_error
    summary["wall_s"] = time.perf_counter() - t0
    summary["failed"] = sum(r["status"] != "ok" for r in store.rows.values())
    summary["figures"] = _finish(store, plan, out_dir, plot) if completed else []
    return summary
