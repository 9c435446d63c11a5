"""Parameter and tolerance sweeps of the FractionalIsolator FMU on Dask distributed.

A sweep is described by a spec (JSON or TOML, see `fi_sweep.spec`): the parameter design
(full grid, Latin hypercube or Monte Carlo with a seed), the input signals (CSV files or the
built-in step-like / sine generators), the communication step and the metrics per run. Each
run is one FMU simulation through fmpy in a Dask worker (`fi_sweep.worker`); the results go
to one Parquet file with one row per run (`fi_sweep.store`), written as they arrive, and a
sweep that is stopped resumes where it was (`fi_sweep.sweep`). `scripts/sweep spec.json` is
the command line (`fi_sweep.cli`).

The workers need only numpy, fmpy and distributed: `fi_sweep.worker` imports nothing else,
and this package ships itself to them (no shared filesystem, nothing installed there).
"""
