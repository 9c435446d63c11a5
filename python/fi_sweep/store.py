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

On resume every journal line is checked (`check_row`: this sweep's identity, run_id an
integer of this sweep, every field of the row present, typed and equal to the plan's run):
a line that does not fit is reported with its line number, copied to
`journal.rejected.jsonl` and skipped; it never replaces a row, and its run is run again
unless a good row of it exists. The files read have size limits (`limits`), and the files
written are never links: a link or FIFO in --out at one of these names is refused or
replaced, never written through. A full disk is a StoreError that says so; the journal is
cut back to its last whole batch, so every result journaled before stays, and the same
command resumes once there is space.
"""

import contextlib
import json
import math
import os
import pathlib
import re
import shutil
import stat
import sys
import time

import pyarrow as pa
import pyarrow.parquet as pq

from . import limits
from .limits import LimitError

RESULTS, JOURNAL, TIMESERIES, PARTS = "results.parquet", "journal.jsonl", "timeseries.parquet", "timeseries.parts"
REJECTED = "journal.rejected.jsonl"
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class StoreError(RuntimeError):
    pass


def _report(msg):
    print(f"sweep: {msg}", file=sys.stderr)


def _disk_full(where, e, kept):
    return StoreError(f"no space left on the device of {where} ({e.strerror}): the results stored before "
                      f"are kept ({kept}); free space (or use another --out) and run the same command again: "
                      "it resumes")


def _create(path):
    """A new file at `path` for writing: a link or anything else there is removed first
    (never written through), O_EXCL | O_NOFOLLOW."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    return os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o644), "wb")


@contextlib.contextmanager
def _atomic_file(path):
    """A file to write `path` atomically: written to a temporary file, fsync'ed and renamed
    into place; on an error the temporary file is removed (a full disk gets its space back)
    and the error raised."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with _create(tmp) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _write_parquet(table, path, **kw):
    """table -> path atomically (`_atomic_file`)."""
    with _atomic_file(path) as fh:
        pq.write_table(table, fh, **kw)


def _regular_or_absent(path, what, limit):
    """True if `path` is a regular file within `limit` (not a link), False if absent;
    StoreError for anything else."""
    try:
        limits.check_regular(path, what, limit, follow=False)
    except FileNotFoundError:
        return False
    except LimitError as e:
        raise StoreError(f"{e} (the sweep writes that file itself: move it away)") from None
    return True


class ResultStore:
    def __init__(self, out_dir, plan, flush_every_s=2.0, report=None):
        self.dir = pathlib.Path(out_dir)
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            if limits.is_disk_full(e):
                raise _disk_full(self.dir, e, "none yet") from None
            raise
        self.plan = plan
        self.flush_every_s = flush_every_s
        self.report = report or _report
        self.rejected = []  # (file, line, why) of the lines and rows skipped on resume
        self.schema = self._schema(plan)
        self._params = set(plan.param_names)
        self._fields = {}
        for f in self.schema:
            self._fields[f.name] = ("status" if f.name == "status" else "int" if pa.types.is_integer(f.type)
                                    else "bool" if pa.types.is_boolean(f.type)
                                    else "str" if pa.types.is_string(f.type) else "float")
        self.rows = {}
        self._closed = False
        self._table, self._in_table, self._new = None, set(), []  # what results.parquet holds
        self._load()
        jpath = self.dir / JOURNAL
        _regular_or_absent(jpath, "the journal", limits.JOURNAL_MAX_BYTES)
        try:
            self._fd = os.open(jpath, os.O_WRONLY | os.O_APPEND | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o644)
        except OSError as e:
            if limits.is_disk_full(e):
                raise _disk_full(self.dir, e, f"{len(self.rows)} results") from None
            raise
        self._size = os.fstat(self._fd).st_size
        self._last_flush = time.monotonic()
        self._flush_cost = 0.0
        self._dirty = False
        if self._size > 0:  # left by a stopped sweep (maybe with a torn last line,
            self._dirty = True  # which new lines must not be appended to): fold it in now
            try:
                self.flush()
            except BaseException:
                os.close(self._fd)
                self._closed = True
                raise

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
        if _regular_or_absent(res, "the results file", limits.RESULTS_MAX_BYTES):
            try:
                meta = pq.read_schema(res).metadata or {}
            except Exception as e:  # noqa: BLE001 - arrow's errors for a damaged file
                raise StoreError(f"{res} cannot be read ({type(e).__name__}: {e}): move it away and run the "
                                 "same command again (the runs in it are run again)") from None
            ident = meta.get(b"fi_sweep.identity", b"").decode()
            if ident != self.plan.identity:
                fmu = meta.get(b"fi_sweep.fmu_sha256", b"").decode()
                why = ("the FMU has changed since" if fmu and fmu != self.plan.fmu_sha
                       else "the spec (or an input signal) differs from the one of")
                raise StoreError(f"{self.dir} holds the results of another sweep: {why} those "
                                 "results. Use another output directory (--out) or delete this one.")
            try:
                table = pq.read_table(res)
            except Exception as e:  # noqa: BLE001
                raise StoreError(f"{res} cannot be read ({type(e).__name__}: {e}): move it away and run the "
                                 "same command again (the runs in it are run again)") from None
            for i, r in enumerate(table.to_pylist()):
                why = self.check_row(r)
                if why:
                    self._reject(RESULTS, i + 1, why, None, "row")
                else:
                    self.rows[r["run_id"]] = r
            del table
        jpath = self.dir / JOURNAL
        if _regular_or_absent(jpath, "the journal", limits.JOURNAL_MAX_BYTES):
            self._read_journal(jpath)

    def _read_journal(self, jpath):
        """Folds the journal's good lines into self.rows, line by line (at most
        limits.JOURNAL_LINE_MAX bytes each); reports and skips the others."""
        ours = foreign = 0
        fd = os.open(jpath, os.O_RDONLY | os.O_NONBLOCK | _NOFOLLOW | _CLOEXEC)
        with os.fdopen(fd, "rb") as fh:
            lineno = 0
            while True:
                line = fh.readline(limits.JOURNAL_LINE_MAX + 1)
                if not line:
                    break
                lineno += 1
                if len(line) > limits.JOURNAL_LINE_MAX:
                    while line and not line.endswith(b"\n"):  # the rest of that line
                        line = fh.readline(limits.JOURNAL_LINE_MAX)
                    self._reject(JOURNAL, lineno, f"longer than the limit of {limits.JOURNAL_LINE_MAX} bytes",
                                 None)
                    continue
                torn = not line.endswith(b"\n")
                if not line.strip():
                    continue
                try:
                    r = json.loads(line.decode("utf-8"))
                except (ValueError, RecursionError) as e:  # (not UTF-8, not JSON, an int of > 4300 digits)
                    why = ("an incomplete last line (a sweep stopped while writing it)" if torn
                           else f"not a JSON line ({type(e).__name__}: {e})")
                    self._reject(JOURNAL, lineno, why, line)
                    continue
                if not isinstance(r, dict):
                    self._reject(JOURNAL, lineno, f"a JSON {type(r).__name__}, not an object", line)
                    continue
                if set(r) != {"identity", "row"}:
                    self._reject(JOURNAL, lineno, "not an object with exactly 'identity' and 'row' "
                                 f"(keys: {', '.join(sorted(map(str, r))) or 'none'})", line)
                    continue
                if r["identity"] != self.plan.identity:
                    foreign += 1
                    self._reject(JOURNAL, lineno, "the identity of another sweep", line)
                    continue
                ours += 1
                why = self.check_row(r["row"])
                if why:
                    self._reject(JOURNAL, lineno, why, line)
                    continue
                self.rows[r["row"]["run_id"]] = r["row"]
        if foreign and not ours and not (self.dir / RESULTS).exists():
            raise StoreError(f"{jpath} belongs to another sweep: use another output "
                             "directory (--out) or delete this one.")

    def _reject(self, what, lineno, why, line, kind="line"):
        self.rejected.append((what, lineno, why))
        run = ""
        if line is not None:
            m = re.search(rb'"run_id"\s*:\s*(-?\d+)\b', line[:4096])
            if m and 0 <= int(m.group(1)) < len(self.plan.runs):
                run = f" (run {int(m.group(1))} is run again unless a good row of it exists)"
        self.report(f"{self.dir / what} {kind} {lineno}: {why}: skipped{run}")
        if line is not None:
            try:  # kept for inspection (the journal is emptied once folded)
                with open(os.open(self.dir / REJECTED, os.O_WRONLY | os.O_APPEND | os.O_CREAT | _NOFOLLOW
                                  | os.O_NONBLOCK | _CLOEXEC, 0o644), "ab") as fh:
                    fh.write(line if line.endswith(b"\n") else line + b"\n")
            except OSError:
                pass

    def check_row(self, row):
        """None if `row` is a result of this sweep's plan (every field present, of its type,
        the run's own sample, input and parameters), else why not."""
        if not isinstance(row, dict):
            return f"the row is a JSON {type(row).__name__}, not an object"
        names = self.schema.names
        missing = [n for n in names if n not in row]
        if missing:
            return f"the row has no {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"
        extra = sorted(str(k) for k in row if k not in self._fields)
        if extra:
            return f"unknown field(s) {', '.join(extra[:5])}"
        rid = row["run_id"]
        if not isinstance(rid, int) or isinstance(rid, bool):
            return f"run_id {rid!r} is not an integer"
        if not 0 <= rid < len(self.plan.runs):
            return f"run_id {rid} is not a run of this sweep (0..{len(self.plan.runs) - 1})"
        for name, kind in self._fields.items():
            v = row[name]
            if v is None:
                if kind in ("int", "bool", "status") or name in self._params or name == "input":
                    return f"{name} is missing (null)"
                continue
            if kind == "int" and (not isinstance(v, int) or isinstance(v, bool)):
                return f"{name} = {v!r} is not an integer"
            if kind == "bool" and not isinstance(v, bool):
                return f"{name} = {v!r} is not true or false"
            if kind == "float" and (not isinstance(v, (int, float)) or isinstance(v, bool)):
                return f"{name} = {v!r} is not a number"
            if kind in ("str", "status") and not isinstance(v, str):
                return f"{name} = {v!r} is not a string"
        if row["status"] not in ("ok", "failed"):
            return f"status {row['status']!r} is neither 'ok' nor 'failed'"
        run = self.plan.runs[rid]
        if row["sample"] != run["sample"] or row["input"] != run["input"]:
            return (f"run {rid} is sample {run['sample']}, input {run['input']!r}; the row says "
                    f"{row['sample']!r}, {row['input']!r}")
        for k, v in run["params"].items():
            if row[k] != v:
                return f"run {rid} has {k} = {v!r}; the row says {row[k]!r}"
        return None

    # -- adding results -------------------------------------------------------------------

    def done_ids(self, retry_failed=False):
        return {i for i, r in self.rows.items() if not (retry_failed and r["status"] != "ok")}

    def add(self, row, ts=None):
        self.add_many([(row, ts)])

    def add_many(self, results):
        """Stores [(row, timeseries or None), ...]: one journal line per run, one fsync for
        all of them (a Dask task brings a batch of runs). A full disk: StoreError, and the
        journal is cut back to before this batch (no partial line; what was journaled
        before stays)."""
        lines = [self._add(row, ts) for row, ts in results]
        data = "".join(lines).encode()
        start = self._size
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(self._fd, view):]
            os.fsync(self._fd)
        except OSError as e:
            try:
                os.ftruncate(self._fd, start)
            except OSError:
                pass
            if limits.is_disk_full(e):
                raise _disk_full(self.dir / JOURNAL, e, f"{len(self.rows) - len(lines)} results") from None
            raise
        self._size = start + len(data)
        # rewriting the Parquet file costs more as the rows grow: at most every few
        # seconds and at most ~5 % of the time
        if time.monotonic() - self._last_flush > max(self.flush_every_s, 20 * self._flush_cost):
            self.flush()

    def _add(self, row, ts=None):
        """The row in memory (and its time series part on disk) -> its journal line."""
        if ts is not None:
            parts = self.dir / PARTS
            try:
                parts.mkdir(exist_ok=True)
                if not stat.S_ISDIR(os.lstat(parts).st_mode):
                    raise StoreError(f"{parts} is not a directory (a link?): move it away")
                n = len(ts["time"])
                cols = {"run_id": pa.array([row["run_id"]] * n, pa.int64())}
                cols.update({k: pa.array(v, pa.float64()) for k, v in ts.items()})
                _write_parquet(pa.table(cols), parts / f"{int(row['run_id'])}.parquet")
            except OSError as e:
                if limits.is_disk_full(e):
                    raise _disk_full(parts, e, f"{len(self.rows)} results") from None
                raise
        clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        msg = clean.get("message")
        if isinstance(msg, str) and len(msg) > limits.MAX_MESSAGE_CHARS:
            clean["message"] = (msg[:limits.MAX_MESSAGE_CHARS]
                                + f" ... ({len(msg) - limits.MAX_MESSAGE_CHARS} more characters)")
        # in memory first: a Ctrl-C anywhere below still has the row in the final flush
        # (which empties the journal, so nothing may be in the journal that is not here)
        self.rows[row["run_id"]] = clean
        self._new.append(row["run_id"])
        self._dirty = True
        return json.dumps({"identity": self.plan.identity, "row": clean}) + "\n"

    def flush(self):
        """Rewrites results.parquet from every result so far and empties the journal. A
        full disk: StoreError; results.parquet and the journal stay as they were."""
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
        try:
            _write_parquet(table, self.dir / RESULTS)
        except OSError as e:
            if limits.is_disk_full(e):
                raise _disk_full(self.dir / RESULTS, e, "in the journal and the last results.parquet") from None
            raise
        os.ftruncate(self._fd, 0)  # (O_APPEND: the next line goes to the new end)
        self._size = 0
        self._last_flush = time.monotonic()
        self._flush_cost = self._last_flush - t0
        self._dirty = False

    def close(self, raise_error=True):
        """Final flush and merge of the time series; idempotent. raise_error=False: a
        StoreError (a full disk) is returned instead of raised (the caller closes its
        cluster first)."""
        if self._closed:
            return None
        err = None
        try:
            self.flush()
            if self.plan.timeseries:
                self._merge_timeseries()
        except StoreError as e:
            err = e
        finally:
            self._closed = True
            os.close(self._fd)
        if err is not None and raise_error:
            raise err
        return err

    def _merge_stream(self, ts_file, parts):
        """timeseries.parquet := its earlier runs (less those in `parts`) and the parts, in
        run_id order, streamed: a batch of the old file, one part and a row group of ~1M
        rows being written in memory at a time (both inputs are sorted by run_id and time)."""
        import numpy as np
        import pyarrow.compute as pc

        part_ids = sorted((int(p.name.split(".")[0]), p) for p in parts)
        redone = pa.array([i for i, _ in part_ids], pa.int64())
        old = pq.ParquetFile(ts_file) if _regular_or_absent(
            ts_file, "the time series file", limits.RESULTS_MAX_BYTES) else None
        schema = pq.read_schema(part_ids[0][1])
        group = 1 << 20
        with _atomic_file(ts_file) as fh:
            with pq.ParquetWriter(fh, schema) as writer:
                pending, count = [], 0

                def emit(t, last=False):
                    nonlocal count
                    if t is not None and t.num_rows:
                        pending.append(t)
                        count += t.num_rows
                    if pending and (count >= group or last):
                        writer.write_table(pa.concat_tables(pending), row_group_size=group)
                        pending.clear()
                        count = 0

                pi = 0
                for batch in (old.iter_batches(batch_size=1 << 16) if old is not None else ()):
                    t = pa.Table.from_batches([batch]).cast(schema)
                    t = t.filter(pc.invert(pc.is_in(t["run_id"], value_set=redone)))
                    ids = t["run_id"].to_numpy()
                    while pi < len(part_ids) and len(ids):
                        k = int(np.searchsorted(ids, part_ids[pi][0]))
                        if k == len(ids):
                            break
                        emit(t.slice(0, k))
                        t, ids = t.slice(k), ids[k:]
                        emit(pq.read_table(part_ids[pi][1]).cast(schema))
                        pi += 1
                    emit(t)
                for _, path in part_ids[pi:]:
                    emit(pq.read_table(path).cast(schema))
                emit(None, last=True)

    def _merge_timeseries(self):
        parts_dir = self.dir / PARTS
        if not parts_dir.exists() or not stat.S_ISDIR(os.lstat(parts_dir).st_mode):
            return
        parts, stray = [], []
        for p in sorted(parts_dir.iterdir()):
            m = re.fullmatch(r"(\d{1,12})\.parquet", p.name)
            ok = m and int(m.group(1)) in self.rows and stat.S_ISREG(os.lstat(p).st_mode)
            (parts if ok else stray).append(p)
        if not parts:
            return
        ts_file = self.dir / TIMESERIES
        try:
            self._merge_stream(ts_file, parts)
        except OSError as e:
            if limits.is_disk_full(e):
                raise _disk_full(ts_file, e, "all of them; the time series parts stay in " + PARTS) from None
            raise
        shutil.rmtree(parts_dir)  # the merged parts, the torn .tmp of a killed sweep, stray files
