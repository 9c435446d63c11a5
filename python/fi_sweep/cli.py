"""Command line of the sweeps: `scripts/sweep spec.json [options]` (or `fi-sweep`, or
`python -m fi_sweep`)."""

import argparse
import os
import pathlib
import sys


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="sweep",
        description="Parameter / tolerance sweep of the FractionalIsolator FMU on Dask distributed: "
                    "one FMU simulation per run (compiled master loop), results in OUT/results.parquet (one row per run). "
                    "Started again with the same spec and output it runs only what is missing.")
    ap.add_argument("spec", help="sweep spec (JSON or TOML); see examples/sweeps/")
    ap.add_argument("--out", help="output directory (default: out/sweep-<spec name>)")
    ap.add_argument("--scheduler", metavar="tls://HOST:PORT",
                    help="attach to this running Dask cluster instead of starting a local one (tls:// with "
                         "--tls-ca-file/--tls-cert/--tls-key or Dask's TLS configuration; tcp:// only on a "
                         "trusted network: anyone who reaches its port can run code on the workers)")
    ap.add_argument("--tls-ca-file", metavar="PEM", help="CA certificate that signed the cluster's certificates")
    ap.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (signed by that CA)")
    ap.add_argument("--tls-key", metavar="PEM", help="this client's private key (if not in --tls-cert)")
    ap.add_argument("--batch", type=int, metavar="N", help="runs per Dask task (default: up to 64, see README)")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of the local cluster (default: one per core)")
    ap.add_argument("--fmu", help="FMU to use instead of the spec's (default target/fmu/FractionalIsolator.fmu)")
    ap.add_argument("--serial", action="store_true", help="run one after the other in this process, without Dask")
    ap.add_argument("--engine", choices=("compiled", "fmpy"), default="compiled",
                    help="with --serial: the compiled master loop (default) or the same FMI calls one by one "
                         "through fmpy's FMU2Slave (slow; the reference of the tests)")
    ap.add_argument("--retry-failed", action="store_true", help="run the runs recorded as failed again")
    ap.add_argument("--no-plot", action="store_true", help="do not write the summary plot")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)

    from .spec import SpecError, load_spec
    from .store import StoreError
    from .sweep import run_serial, run_sweep, security_from

    try:
        plan = load_spec(a.spec, fmu=a.fmu)
    except SpecError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    out = pathlib.Path(a.out or os.path.join("out", f"sweep-{plan.name}"))
    progress = not a.no_progress
    try:
        if a.serial:
            s = run_serial(plan, out, progress=progress, plot=not a.no_plot, retry_failed=a.retry_failed,
                           engine=a.engine)
        else:
            if a.batch is not None and a.batch < 1:
                print("sweep: --batch must be >= 1", file=sys.stderr)
                return 2
            sec = security_from(a.tls_ca_file, a.tls_cert, a.tls_key)
            if sec and not (a.scheduler or "").startswith("tls://"):
                print("sweep: --tls-* options need --scheduler tls://HOST:PORT", file=sys.stderr)
                return 2
            if (a.scheduler or "").startswith("tls://") and not sec:
                import dask

                if not (dask.config.get("distributed.comm.tls.ca-file", None)
                        and dask.config.get("distributed.comm.tls.client.cert", None)):
                    print("sweep: a tls:// scheduler needs the cluster's CA and this client's certificate: "
                          "--tls-ca-file, --tls-cert, --tls-key (or distributed.comm.tls.* in Dask's "
                          "configuration)", file=sys.stderr)
                    return 2
            s = run_sweep(plan, out, scheduler=a.scheduler, n_workers=a.workers, progress=progress,
                          plot=not a.no_plot, retry_failed=a.retry_failed, security=sec, batch=a.batch)
    except StoreError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nsweep: interrupted; the results so far are in {out} and the same command resumes",
              file=sys.stderr)
        return 130
    except OSError as e:  # e.g. no scheduler at the address
        print(f"sweep: {e}", file=sys.stderr)
        return 1
    where = f", on {s['workers']} worker{'s' if s['workers'] != 1 else ''}" if s["workers"] else ""
    lost = f", {s['lost']} lost (run the same command again)" if s["lost"] else ""
    print(f"sweep: {s['runs']} runs ({s['skipped']} already done, {s['ran']} run now{where}), "
          f"{s['failed']} failed{lost}, {s['wall_s']:.1f} s -> {out / 'results.parquet'}")
    for f in s["figures"]:
        print(f"sweep: wrote {f}")
    return 0 if not s["lost"] else 1


if __name__ == "__main__":
    sys.exit(main())
