"""The results of a sweep on disk, written as they arrive and safe against being stopped.

An output directory holds
- `results.parquet`: one row per finished run (run_id, sample, input, the parameters, the
  metrics, status "ok" / "failed", message, wall_s and cpu_s of the run in its worker,
  worker), sorted by run_id; its schema
  metadata carries the sweep's identity (spec, FMU and input data hashes) and the spec;
- `journal.jsonl`: every result is appended here (one JSON line per run, flushed and
  fsync'd once per arriving batch of runs) the moment it arrives; `results.parquet` is rewritten from the results so far (atomically:
  temporary file + rename) every few seconds and at the end, after which the journal is
  emptied. A sweep killed at any point has lost nothing but its runs in flight: the next
  start reads the Parquet file plus the journal (a torn last line is ignored) and runs only
  what is missing;
- `timeseries.parquet` (when the spec asks for time series): long format run_id, time,
  variables; each run's series is first written to `timeseries.parts/<run_id>.parquet`
  and the parts are merged into the file at the end.
Floats go through JSON as their shortest repr, which round-trips exactly, so the metrics in
the Parquet file are bit-identical to the ones the worker computed.
"""

import json
import math
import os
import pathlib
import shutil
import time

import pyarrow as pa
import pyarrow.parquet as pq

RESULTS, JOURNAL, TIMESERIES, PARTS = "results.parquet", "journal.jsonl", "timeseries.parquet", "timeseries.parts"


class StoreError(RuntimeError):
    pass


class ResultStore:
    def __init__(self, out_dir, plan, flush_every_s=2.0):
        self.dir = pathlib.Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.plan = plan
        self.flush_every_s = flush_every_s
        self.schema = self._schema(plan)
        self.rows = {}
        self._table, self._in_table, self._new = None, set(), []  # what results.parquet holds
        self._load()
        self._journal = open(self.dir / JOURNAL, "a")
        self._last_flush = time.monotonic()
        self._flush_cost = 0.0
        self._dirty = False
        if self._journal.tell() > 0:  # left by a stopped sweep (maybe with a torn last line,
            self._dirty = True        # which new lines must not be appended to): fold it in now
            self.flush()

    def _schema(self, plan):
        fields = [pa.field("run_id", pa.int64()), pa.field("sample", pa.int64()),
                  pa.field("input", pa.string())]
        for name in plan.param_names:
            typ = plan.fmu_params[name][0]
            fields.append(pa.field(name, pa.int64() if typ in ("Integer", "Enumeration")
                                   else pa.bool_() if typ == "Boolean" else pa.float64()))
        fields += [pa.field(c, pa.float64()) for c in plan.metric_columns]
        fields += [pa.field("status", pa.string()), pa.field("message", pa.string()),
                   pa.field("wall_s", pa.float64()), pa.field("cpu_s", pa.float64()),
                   pa.field("worker", pa.string())]
        meta = {"fi_sweep.identity": plan.identity, "fi_sweep.fmu_sha256": plan.fmu_sha,
                "fi_sweep.spec": json.dumps(plan.raw), "fi_sweep.parameters": json.dumps(plan.param_names),
                "fi_sweep.metrics": json.dumps(plan.metric_columns), "fi_sweep.method": plan.method}
        return pa.schema(fields, metadata=meta)

    def _load(self):
        res = self.dir / RESULTS
        if res.exists():
            meta = pq.read_schema(res).metadata or {}
            ident = meta.get(b"fi_sweep.identity", b"").decode()
            if ident != self.plan.identity:
                fmu = meta.get(b"fi_sweep.fmu_sha256", b"").decode()
                why = ("the FMU has changed since" if fmu and fmu != self.plan.fmu_sha
                       else "the spec (or an input signal) differs from the one of")
                raise StoreError(f"{self.dir} holds the results of another sweep: {why} those "
                                 "results. Use another output directory (--out) or delete this one.")
            for r in pq.read_table(res).to_pylist():
                self.rows[r["run_id"]] = r
        jpath = self.dir / JOURNAL
        if jpath.exists():
            with open(jpath) as fh:
                for line in fh:
                    try:
                        r = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # the torn last line of a killed sweep
                    if r.get("identity") != self.plan.identity:
                        raise StoreError(f"{jpath} belongs to another sweep: use another output "
                                         "directory (--out) or delete this one.")
                    self.rows[r["row"]["run_id"]] = r["row"]

    # -- adding results -------------------------------------------------------------------

    def done_ids(self, retry_failed=False):
        return {i for i, r in self.rows.items() if not (retry_failed and r["status"] != "ok")}

    def add(self, row, ts=None):
        self.add_many([(row, ts)])

    def add_many(self, results):
        """Stores [(row, timeseries or None), ...]: one journal line per run, one fsync for
        all of them (a Dask task brings a batch of runs)."""
        for row, ts in results:
            self._add(row, ts)
        self._journal.flush()
        os.fsync(self._journal.fileno())
        # rewriting the Parquet file costs more as the rows grow: at most every few
        # seconds and at most ~5 % of the time
        if time.monotonic() - self._last_flush > max(self.flush_every_s, 20 * self._flush_cost):
            self.flush()

    def _add(self, row, ts=None):
        if ts is not None:
            parts = self.dir / PARTS
            parts.mkdir(exist_ok=True)
            n = len(ts["time"])
            cols = {"run_id": pa.array([row["run_id"]] * n, pa.int64())}
            cols.update({k: pa.array(v, pa.float64()) for k, v in ts.items()})
            tmp = parts / f"{row['run_id']}.parquet.tmp"
            pq.write_table(pa.table(cols), tmp)
            os.replace(tmp, parts / f"{row['run_id']}.parquet")
        clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        # in memory first: a Ctrl-C anywhere below still has the row in the final flush
        # (which empties the journal, so nothing may be in the journal that is not here)
        self.rows[row["run_id"]] = clean
        self._new.append(row["run_id"])
        self._dirty = True
        self._journal.write(json.dumps({"identity": self.plan.identity, "row": clean}) + "\n")

    def flush(self):
        """Rewrites results.parquet from every result so far and empties the journal."""
        if not self._dirty and (self.dir / RESULTS).exists():
            return
        t0 = time.monotonic()
        new = set(self._new)
        if self._table is not None and not new & self._in_table:
            # only the rows since the last flush are converted (a sweep of 1e5 runs would
            # otherwise spend most of the client's time converting the same rows again)
            add = pa.Table.from_pylist([self.rows[i] for i in sorted(new)], schema=self.schema)
            table = pa.concat_tables([self._table, add]).sort_by("run_id")
        else:  # the first flush, or runs done again (--retry-failed): all rows
            table = pa.Table.from_pylist([self.rows[i] for i in sorted(self.rows)], schema=self.schema)
        self._table, self._in_table, self._new = table, set(self.rows), []
        tmp = self.dir / (RESULTS + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, self.dir / RESULTS)
        self._journal.truncate(0)
        self._journal.seek(0)
        self._last_flush = time.monotonic()
        self._flush_cost = self._last_flush - t0
        self._dirty = False

    def close(self):
        if self._journal.closed:
            return
        self.flush()
        self._journal.close()
        if self.plan.timeseries:
            self._merge_timeseries()

    def _merge_timeseries(self):
        parts_dir = self.dir / PARTS
        parts = sorted(parts_dir.glob("*.parquet")) if parts_dir.exists() else []
        if not parts:
            return
        import pyarrow.compute as pc

        tables = []
        ts_file = self.dir / TIMESERIES
        if ts_file.exists():  # keep the earlier runs' series, less those written again
            old = pq.read_table(ts_file)
            redone = pa.array([int(p.name.split(".")[0]) for p in parts], pa.int64())
            tables.append(old.filter(pc.invert(pc.is_in(old["run_id"], value_set=redone))))
        tables += [pq.read_table(p) for p in parts]
        table = pa.concat_tables(tables)
        table = table.sort_by([("run_id", "ascending"), ("time", "ascending")])
        tmp = self.dir / (TIMESERIES + ".tmp")
        pq.write_table(table, tmp, row_group_size=1 << 20)
        os.replace(tmp, ts_file)
        shutil.rmtree(parts_dir)  # the merged parts and any torn .tmp of a killed sweep
