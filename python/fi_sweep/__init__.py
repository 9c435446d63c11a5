"""Parameter and tolerance sweeps of the FractionalIsolator FMU on Dask distributed.

A sweep is described by a spec (JSON or TOML, see `fi_sweep.spec`): the parameter design
(full grid, Latin hypercube or Monte Carlo with a seed), the input signals (CSV files or the
built-in step-like / sine generators, handed to the FMU with their derivatives of orders 1
and 2), the communication step and the metrics per run. Each run is one FMU simulation by
the compiled master loop `fi_master` (python/fi_master: the FMU's binary through its C API,
from Rust) in a Dask worker, many runs per Dask task (`fi_sweep.worker`); the results go to
one Parquet file with one row per run (`fi_sweep.store`), written as they arrive, and a
sweep that is stopped resumes where it was (`fi_sweep.sweep`). `scripts/sweep spec.json` is
the command line (`fi_sweep.cli`); clusters are reached over TLS (`--scheduler tls://...`).

Every file the sweep reads has a size limit and must be a regular file, the sizes of a sweep
(runs, steps, inputs, columns, planned memory) are checked before it plans, the journal is
checked line by line on resume, and a full disk is an error that loses nothing journaled
(`fi_sweep.limits`, README, section Limits).

The workers need only numpy and distributed: `fi_sweep.worker` imports nothing else at the
top, and the sweep ships this package, the FMU and the compiled loop to them (no shared
filesystem, nothing of this repository installed there).
"""
