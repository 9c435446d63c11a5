"""Issue 25, the sweep's part: every file it reads has a size limit and must be a regular
file; the sizes of a sweep are checked before it plans; the journal is validated line by
line on resume (the issue's reproducers); a full disk under --out (a small tmpfs) loses
nothing journaled and the same command resumes; names and paths in a spec cannot write
outside --out or read what the spec does not name (README, section Limits)."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))
import fi_sweep  # noqa: E402
from fi_sweep import limits  # noqa: E402
from fi_sweep.spec import SpecError, load_spec  # noqa: E402
from fi_sweep.store import JOURNAL, REJECTED, RESULTS, ResultStore, StoreError  # noqa: E402
from fi_sweep.sweep import run_serial  # noqa: E402

# this worktree's package, not an installed copy of another
assert pathlib.Path(fi_sweep.__file__).resolve().is_relative_to(REPO / "python"), fi_sweep.__file__

ENV = dict(os.environ, PYTHONPATH=str(REPO / "python"))


def spec40(fmu, every=10):
    """20 Monte Carlo samples x 2 inputs = 40 runs of 2 ms (fast)."""
    return {
        "fmu": fmu,
        "design": {"method": "monte_carlo", "n": 20, "seed": 5,
                   "parameters": {"k1": {"rel": 0.05}, "alpha1": {"delta": 0.02}}},
        "inputs": [{"name": "step", "type": "steplike", "amplitude": 1e-3, "tc": 2e-3},
                   {"name": "sine", "type": "sine", "amplitude": 2e-4, "frequency": 550}],
        "simulation": {"stop_time": 0.002, "step": 1e-5},
        "metrics": {"peak": ["F1", "F2"], "rms": ["F2"], "at": {"times": [0.001], "variables": ["F2"]}},
        "timeseries": {"variables": ["F1", "F2"], "every": every},
    }


def write(path, obj):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1, ensure_ascii=False), encoding="utf-8")
    return path


def comparable(table):
    return table.drop_columns(["wall_s", "cpu_s", "worker"])


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "fi_sweep", *map(str, args)], env=ENV,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def finished(fmu_path, tmp_path_factory):
    """A finished 40-run sweep: its spec, plan and output directory (copied per test)."""
    d = tmp_path_factory.mktemp("finished")
    spec = write(d / "s40.json", spec40(fmu_path))
    plan = load_spec(spec)
    s = run_serial(plan, d / "out")
    assert (s["ran"], s["failed"]) == (40, 0)
    return {"spec": spec, "plan": plan, "out": d / "out",
            "table": pq.read_table(d / "out" / RESULTS), "ts": pq.read_table(d / "out" / "timeseries.parquet")}


def copy_out(finished, tmp_path, drop=()):
    """The finished output directory, less the runs `drop` (results.parquet rewritten with
    the same schema and metadata, their time series removed)."""
    out = tmp_path / "out"
    shutil.copytree(finished["out"], out)
    if drop:
        t = finished["table"]
        keep = [i for i, r in enumerate(t["run_id"].to_pylist()) if r not in drop]
        pq.write_table(t.take(pa.array(keep)), out / RESULTS)
    return out


def good_row(finished, run_id):
    return finished["table"].to_pylist()[run_id]


def append(out, *lines):
    with open(out / JOURNAL, "a", encoding="utf-8") as fh:
        for line in lines:
            fh.write((line if isinstance(line, str) else json.dumps(line)) + "\n")


# -- point 3: the journal on resume (the reproducers) ---------------------------


def _resume(finished, out):
    reports = []
    store = ResultStore(out, finished["plan"], report=reports.append)
    store.close()
    s = run_serial(finished["plan"], out)
    return store, reports, s


def _reproducers(plan, row3):
    ident = plan.identity
    bad_type = dict(row3, run_id="3")
    far = dict(row3, run_id=99999)
    return {
        "run_id a string": {"identity": ident, "row": bad_type},
        "row without fields": {"identity": ident, "row": {"run_id": 3}},
        "run_id 99999": {"identity": ident, "row": far},
        "a JSON list": [],
        "no row": {"identity": ident},
        "a wrong parameter": {"identity": ident, "row": dict(row3, k1=row3["k1"] * 2)},
        "a metric as text": {"identity": ident, "row": dict(row3, peak_F1="1.0")},
        "status None": {"identity": ident, "row": dict(row3, status=None)},
        "an extra field": {"identity": ident, "row": dict(row3, evil=1)},
        "not JSON": '{"identity": "' + ident + '", "row": {"run_id": 3, ',
        "a huge integer": '{"identity": "' + ident + '", "row": {"run_id": 1' + "0" * 5000 + "}}",
        "nested too deeply": '{"identity": "' + ident + '", "row": ' + "[" * 100000 + "]" * 100000 + "}",
    }


REPRODUCERS = ["run_id a string", "row without fields", "run_id 99999", "a JSON list", "no row",
               "a wrong parameter", "a metric as text", "status None", "an extra field", "not JSON",
               "a huge integer", "nested too deeply"]


@pytest.mark.parametrize("case", REPRODUCERS)
def test_a_bad_journal_line_never_replaces_a_good_row(case, finished, tmp_path):
    """After a finished 40-run sweep one bad line is appended (issue 25 point 3): the
    resume reports it with its line number, skips it, keeps run 3's good row, exits
    normally and runs nothing; the results are the 40 original rows."""
    out = copy_out(finished, tmp_path)
    append(out, _reproducers(finished["plan"], good_row(finished, 3))[case])
    store, reports, s = _resume(finished, out)
    print(case, "->", reports)
    assert len(store.rejected) == 1 and store.rejected[0][:2] == (JOURNAL, 1), store.rejected
    assert len(reports) == 1 and f"{JOURNAL} line 1:" in reports[0] and "skipped" in reports[0]
    assert (s["runs"], s["ran"], s["skipped"], s["failed"]) == (40, 0, 40, 0)
    got = pq.read_table(out / RESULTS)
    assert got.num_rows == 40 and got.equals(finished["table"])
    assert (out / REJECTED).exists()  # the line is kept for inspection
    assert (out / JOURNAL).read_text() == ""  # folded: the next resume sees a clean journal


@pytest.mark.parametrize("case", REPRODUCERS)
def test_the_run_a_bad_line_names_is_run_again(case, finished, tmp_path):
    """Run 3 only in the journal, as a bad line (and run 5 as a good line after it): the
    resume goes on past the bad line, takes run 5's row, runs run 3 again, and the
    results equal the finished sweep's (time series too)."""
    out = copy_out(finished, tmp_path, drop={3, 5})
    append(out, _reproducers(finished["plan"], good_row(finished, 3))[case],
           {"identity": finished["plan"].identity, "row": good_row(finished, 5)})
    reports = []
    store = ResultStore(out, finished["plan"], report=reports.append)
    assert sorted(store.rows) == [i for i in range(40) if i != 3]
    assert [r[1] for r in store.rejected] == [1], store.rejected
    store.close()
    s = run_serial(finished["plan"], out)
    assert (s["ran"], s["skipped"], s["failed"]) == (1, 39, 0)
    got = pq.read_table(out / RESULTS)
    assert comparable(got).equals(comparable(finished["table"]))
    assert pq.read_table(out / "timeseries.parquet").equals(finished["ts"])


def test_resume_through_the_command_line_reports_and_goes_on(finished, tmp_path):
    """The CLI with the issue's five reproducers appended at once: exit 0, one report per
    line with its number on stderr, no traceback, 40 rows."""
    out = copy_out(finished, tmp_path)
    lines = _reproducers(finished["plan"], good_row(finished, 3))
    append(out, *(lines[k] for k in REPRODUCERS[:5]))
    r = cli(finished["spec"], "--out", out, "--serial", "--no-progress", "--no-plot")
    print(r.stderr)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    for i in range(1, 6):
        assert f"{JOURNAL} line {i}:" in r.stderr
    assert "40 runs (40 already done, 0 run now" in r.stdout
    assert pq.read_table(out / RESULTS).equals(finished["table"])


def test_journal_of_another_sweep_is_refused(finished, tmp_path):
    out = tmp_path / "other"
    out.mkdir()
    append(out, {"identity": "0" * 64, "row": good_row(finished, 3)})
    with pytest.raises(StoreError, match="another sweep"):
        ResultStore(out, finished["plan"])


# -- point 1: size limits and file types of what the sweep reads --------------------------


def test_spec_file_limits(finished, tmp_path):
    big = tmp_path / "big.json"
    big.write_text(" " * (limits.SPEC_MAX_BYTES + 1))
    with pytest.raises(SpecError, match=r"the spec .*big.json is 1 MiB \(1048577 bytes\), more than the limit of "
                                        r"1 MiB \(1048576 bytes\)"):
        load_spec(big)
    with pytest.raises(SpecError, match="/dev/zero is a device, not a regular file"):
        load_spec("/dev/zero")
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(SpecError, match="is a FIFO, not a regular file"):
        load_spec(fifo)  # (no writer: an open for reading would block)
    assert time.monotonic() - t0 < 5
    # a UTF-8 byte-order mark is fine; a key twice is not
    spec = json.loads(finished["spec"].read_text())
    (tmp_path / "bom.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(spec).encode())
    assert load_spec(tmp_path / "bom.json").identity == finished["plan"].identity
    text = json.dumps(spec)
    (tmp_path / "dup.json").write_text(text[:-1] + ', "description": "a", "description": "b"}')
    with pytest.raises(SpecError, match="'description' appears twice"):
        load_spec(tmp_path / "dup.json")
    r = cli("/dev/zero")
    assert r.returncode == 2 and "is a device" in r.stderr and "Traceback" not in r.stderr


def test_fmu_file_limits(finished, tmp_path, monkeypatch):
    with pytest.raises(SpecError, match="/dev/zero is a device"):
        load_spec(finished["spec"], fmu="/dev/zero")
    monkeypatch.setattr(limits, "FMU_MAX_BYTES", 1000)
    with pytest.raises(SpecError, match=r"the FMU .* is .* more than the limit of 1000 bytes"):
        load_spec(finished["spec"])
    monkeypatch.setattr(limits, "FMU_MAX_BYTES", 256 << 20)
    monkeypatch.setattr(limits, "FMU_MAX_UNPACKED", 1000)
    with pytest.raises(SpecError, match="unpack to .* more than the limit"):
        load_spec(finished["spec"])


def _csv_spec(fmu, path, d):
    return write(d / "csv.json", {"fmu": fmu, "design": {"method": "grid", "parameters": {}},
                                  "inputs": [{"name": "rig", "type": "csv", "path": path}],
                                  "simulation": {"stop_time": 0.001, "step": 1e-5}})


def _csv_text(bom=False):
    rows = "\n".join(f"{k * 1e-4:.4f},{k * 1e-6:.6g},0" for k in range(12))
    return ("\ufeff" if bom else "") + "t,x1,x2\n" + rows + "\n"


def test_csv_file_limits(fmu_path, tmp_path, monkeypatch):
    (tmp_path / "rig.csv").write_text(_csv_text(bom=True), encoding="utf-8")  # Excel's "CSV UTF-8"
    plan = load_spec(_csv_spec(fmu_path, "rig.csv", tmp_path))
    assert plan.inputs["rig"]["x"].shape == (101, 2)
    size = (tmp_path / "rig.csv").stat().st_size
    monkeypatch.setattr(limits, "CSV_MAX_BYTES", size - 1)
    with pytest.raises(SpecError, match=rf"inputs\[0\]: the CSV file .*rig.csv is {size} bytes, "
                                        rf"more than the limit of {size - 1} bytes"):
        load_spec(_csv_spec(fmu_path, "rig.csv", tmp_path))
    monkeypatch.undo()
    os.mkfifo(tmp_path / "fifo.csv")
    with pytest.raises(SpecError, match=r"inputs\[0\]: the CSV file .*fifo.csv is a FIFO"):
        load_spec(_csv_spec(fmu_path, "fifo.csv", tmp_path))


def test_journal_and_results_file_limits(finished, tmp_path, monkeypatch):
    out = copy_out(finished, tmp_path)
    append(out, {"identity": finished["plan"].identity, "row": good_row(finished, 3)})
    size = (out / JOURNAL).stat().st_size
    monkeypatch.setattr(limits, "JOURNAL_MAX_BYTES", size - 1)
    with pytest.raises(StoreError, match=rf"the journal .*journal.jsonl is {size} bytes, more than the limit "
                                         rf"of {size - 1} bytes"):
        ResultStore(out, finished["plan"])
    monkeypatch.undo()
    # one line over the line limit: reported and skipped, the lines after it read
    monkeypatch.setattr(limits, "JOURNAL_LINE_MAX", 4096)
    (out / JOURNAL).write_text(json.dumps({"identity": finished["plan"].identity,
                                           "row": dict(good_row(finished, 3), message="x" * 5000)}) + "\n"
                               + json.dumps({"identity": finished["plan"].identity, "row": good_row(finished, 4)})
                               + "\n")
    store = ResultStore(out, finished["plan"], report=lambda m: None)
    assert store.rejected == [(JOURNAL, 1, "longer than the limit of 4096 bytes")]
    store.close()
    monkeypatch.undo()
    (out / JOURNAL).unlink()
    os.mkfifo(out / JOURNAL)
    with pytest.raises(StoreError, match="journal.jsonl is a FIFO, not a regular file"):
        ResultStore(out, finished["plan"])
    (out / JOURNAL).unlink()
    monkeypatch.setattr(limits, "RESULTS_MAX_BYTES", 100)
    with pytest.raises(StoreError, match=r"results.parquet is .* more than the limit of 100 bytes"):
        ResultStore(out, finished["plan"])


# -- point 2: the sizes of a sweep, checked before it plans --------------------------------

MEASURE = r'''
import json, sys, time
def peak_rss_mb():
    # VmHWM: the peak of this process's own address space. Not getrusage's ru_maxrss:
    # Linux keeps that across fork + exec, so a child of a 400 MB pytest reads 400 MB.
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")
sys.path.insert(0, sys.argv[1])
from fi_sweep.spec import SpecError, load_spec
t0 = time.perf_counter()
try:
    load_spec(sys.argv[2])
    msg = None
except SpecError as e:
    msg = str(e)
print(json.dumps({"error": msg, "s": time.perf_counter() - t0,
                  "rss_mb": peak_rss_mb()}))
'''


def _measure(spec_path):
    r = subprocess.run([sys.executable, "-c", MEASURE, str(REPO / "python"), str(spec_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("n", [10**12, 5 * 10**7, limits.MAX_RUNS // 2 + 1])
def test_huge_n_is_a_spec_error_before_planning(n, fmu_path, tmp_path):
    """Issue 25 point 2: n = 1e12 was numpy's _ArrayMemoryError (7.28 TiB), n = 5e7 3.5 GB
    RSS after 60 s; now a SpecError naming design.n and the limit, at once, in a fresh
    interpreter's ordinary footprint."""
    spec = spec40(fmu_path)
    spec["design"]["n"] = n
    m = _measure(write(tmp_path / "huge.json", spec))
    print(f"n = {n}: {m}")
    assert m["error"] and m["error"].startswith(f"design.n: {n:,} samples x 2 inputs = {2 * n:,} runs, "
                                                f"more than the limit of {limits.MAX_RUNS:,} runs per sweep")
    assert m["s"] < 10 and m["rss_mb"] < 400, m


@pytest.mark.parametrize("change, message", [
    ({"design": {"method": "grid", "parameters": {p: {"low": 0.1, "high": 0.2, "num": 1000}
                                                  for p in ("alpha1", "alpha2", "m")}}},
     "design.parameters: a grid of 1,000 (alpha1) x 1,000 (alpha2) x 1,000 (m) = 1,000,000,000 points x 2 "
     "inputs = 2,000,000,000 runs, more than the limit of"),
    ({"design": {"method": "grid", "parameters": {"m": {"low": 0.1, "high": 0.2, "num": 10**12}}}},
     "design.parameters: a grid of 1,000,000,000,000 (m)"),
    ({"simulation": {"stop_time": 1e7, "step": 1e-5}},
     "simulation: stop_time / step = 1e+07 / 1e-05 = 1e+12 communication steps per run, more than the limit "
     "of 10,000,000"),
    ({"simulation": {"stop_time": 100, "step": 1e-5},
      "inputs": [{"name": f"s{i}", "type": "steplike"} for i in range(40)]},
     "simulation: 10,000,000 steps x 40 inputs: planned memory 18.8 GiB, more than the limit of 2 GiB"),
    ({"design": {"method": "latin_hypercube", "n": 90000, "seed": 1, "parameters": {"k1": {"rel": 0.1}}},
      "metrics": {"peak": ["F1"], "at": {"times": [i * 1e-5 for i in range(150)], "variables": ["F1", "F2"]}}},
     "design.n: 90,000 samples x 2 inputs = 180,000 runs of 301 metrics: planned memory"),
    ({"timeseries": {"variables": ["F1", "F2"], "every": 1},
      "simulation": {"stop_time": 0.5, "step": 1e-5}, "design": {"method": "monte_carlo", "n": 1000, "seed": 1,
                                                                  "parameters": {}}},
     "timeseries: 2,000 runs x 50,001 points x 4 columns = 2.98 GiB, more than the limit of 2 GiB"),
    ({"metrics": {"at": {"times": [0.001, 0.0010000001], "variables": ["F2"]}}},
     "metrics: the column(s) F2_at_0.001 would appear twice"),
    ({"inputs": [{"name": f"s{i}", "type": "steplike"} for i in range(limits.MAX_INPUTS + 1)]},
     f"inputs: {limits.MAX_INPUTS + 1:,} input signals, more than the limit of {limits.MAX_INPUTS:,}"),
])
def test_sizes_are_spec_errors_before_planning(change, message, fmu_path, tmp_path):
    spec = spec40(fmu_path)
    spec.update(change)
    m = _measure(write(tmp_path / "big.json", spec))
    print(m)
    assert m["error"] and m["error"].startswith(message), m["error"]
    assert m["s"] < 10 and m["rss_mb"] < 400, m


AT_LIMIT = r'''
import json, pathlib, sys, time
def peak_rss_mb():
    # VmHWM: the peak of this process's own address space. Not getrusage's ru_maxrss:
    # Linux keeps that across fork + exec, so a child of a 400 MB pytest reads 400 MB.
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")
sys.path.insert(0, sys.argv[1])
from fi_sweep.spec import load_spec
from fi_sweep.store import ResultStore
t0 = time.perf_counter()
plan = load_spec(sys.argv[2])
t_plan = time.perf_counter() - t0
rss_plan = peak_rss_mb()
store = ResultStore(sys.argv[3], plan, report=lambda m: None)
lines = []
for r in plan.runs:  # every run's row (as a worker makes it), journaled in batches of 64
    row = {"run_id": r["run_id"], "sample": r["sample"], "input": r["input"], **r["params"]}
    row.update({c: 1234.5678901234567 for c in plan.metric_columns})
    row.update(status="ok", message="", wall_s=0.01, cpu_s=0.01, worker="host:1")
    lines.append((row, None))
    if len(lines) == 64:
        store.add_many(lines)
        lines = []
store.add_many(lines)
t1 = time.perf_counter()
store.close()
t_close = time.perf_counter() - t1
t2 = time.perf_counter()
again = ResultStore(sys.argv[3], plan, report=lambda m: None)
n = len(again.done_ids())
t_resume = time.perf_counter() - t2
print(json.dumps({"runs": len(plan.runs), "done": n, "plan_s": t_plan, "close_s": t_close,
                  "resume_s": t_resume, "rss_plan_mb": rss_plan,
                  "rss_mb": peak_rss_mb()}))
'''


def test_a_sweep_at_the_run_limit_stays_in_bounded_memory(fmu_path, tmp_path):
    """MAX_RUNS runs: planned, every row stored and journaled, results.parquet written,
    and read again on resume, in a fresh interpreter: the peak RSS (the bound the
    limit gives, README, section Limits)."""
    spec = spec40(fmu_path)
    spec["design"]["n"] = limits.MAX_RUNS // 2
    del spec["timeseries"]
    path = write(tmp_path / "limit.json", spec)
    r = subprocess.run([sys.executable, "-c", AT_LIMIT, str(REPO / "python"), str(path), str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    print(f"at the limit: {m}")
    assert m["runs"] == m["done"] == limits.MAX_RUNS
    assert m["rss_mb"] < 1024, m


# -- point 3: a full disk under --out (a small tmpfs) -------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 96 KiB tmpfs at tmp_path/disk (root: mount(8)); unmounted at the end. It cannot
    be mounted: the test fails (it is the issue's test)."""
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k,mode=0755", "tmpfs", str(d)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"cannot mount a small tmpfs (needs root): {r.stderr.strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _grow(disk, size="8m"):
    r = subprocess.run(["mount", "-o", f"remount,size={size}", str(disk)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def _journal_ids(out):
    ids = set()
    if (out / RESULTS).exists():
        ids |= set(pq.read_table(out / RESULTS)["run_id"].to_pylist())
    if (out / JOURNAL).exists():
        for line in (out / JOURNAL).read_text().splitlines():
            ids.add(json.loads(line)["row"]["run_id"])  # (every line whole: no torn line)
    return ids


def test_full_disk_keeps_every_journaled_result(finished, small_disk):
    """In process: every result the store has acknowledged (on_result comes after its
    journal fsync) is still there after the disk filled up; the error says what happened
    and what to do; with more space the same sweep finishes with the same bits."""
    plan = load_spec(write(small_disk.parent / "ts1.json", spec40(str(finished["plan"].fmu_path), every=1)))
    out = small_disk / "out"
    acknowledged = []
    with pytest.raises(StoreError, match="no space left on the device .* free space .* run the same command "
                                         "again: it resumes") as e:
        run_serial(plan, out, on_result=lambda row: acknowledged.append(row["run_id"]))
    print(f"full disk after {len(acknowledged)} runs: {e.value}")
    assert 0 < len(acknowledged) < 40
    assert set(acknowledged) <= _journal_ids(out)
    _grow(small_disk)
    s = run_serial(plan, out)
    assert s["skipped"] >= len(acknowledged) and s["skipped"] + s["ran"] == 40
    ref = tmp_ref(plan, small_disk.parent / "ref")
    assert comparable(pq.read_table(out / RESULTS)).equals(comparable(ref["table"]))
    assert pq.read_table(out / "timeseries.parquet").equals(ref["ts"])


def tmp_ref(plan, out):
    run_serial(plan, out)
    return {"table": pq.read_table(out / RESULTS), "ts": pq.read_table(out / "timeseries.parquet")}


def test_full_disk_through_the_command_line_on_dask(finished, small_disk):
    """The command (LocalCluster, one worker) on a 96 KiB tmpfs: a clear error (exit 2,
    no traceback, the cluster closed), nothing journaled lost; the tmpfs grown, the same
    command resumes and finishes with the same bits as a sweep on a roomy disk."""
    spec = write(small_disk.parent / "ts1.json", spec40(str(finished["plan"].fmu_path), every=1))
    out = small_disk / "out"
    t0 = time.monotonic()
    r = cli(spec, "--out", out, "--workers", "1", "--no-progress", "--no-plot", "--batch", "2")
    print(f"{time.monotonic() - t0:.1f} s: rc {r.returncode}\n{r.stderr}")
    assert r.returncode == 2, r.stderr
    assert "sweep: no space left on the device" in r.stderr and "run the same command again" in r.stderr
    assert "Traceback" not in r.stderr
    kept = _journal_ids(out)
    assert 0 < len(kept) < 40
    _grow(small_disk)
    r = cli(spec, "--out", out, "--workers", "1", "--no-progress", "--no-plot")
    assert r.returncode == 0, r.stderr
    assert f"40 runs ({len(kept)} already done, {40 - len(kept)} run now" in r.stdout
    ref = tmp_ref(load_spec(spec), small_disk.parent / "ref")
    assert comparable(pq.read_table(out / RESULTS)).equals(comparable(ref["table"]))
    assert pq.read_table(out / "timeseries.parquet").equals(ref["ts"])


# -- point 3: names and paths of a spec ---------------------------------------------------


def test_csv_paths_stay_in_the_spec_folder(fmu_path, tmp_path):
    spec_dir = tmp_path / "specs"
    spec_dir.mkdir()
    (tmp_path / "outside.csv").write_text(_csv_text())
    (spec_dir / "inside.csv").write_text(_csv_text())
    for p, message in (("../outside.csv", "leads out of the spec's folder"),
                       (str(tmp_path / "outside.csv"), "a path relative to the spec's folder is needed"),
                       ("/etc/passwd", "a path relative to the spec's folder is needed"),
                       ("sub/../../outside.csv", "leads out of the spec's folder")):
        with pytest.raises(SpecError, match=rf"inputs\[0\].path: .*{message}"):
            load_spec(_csv_spec(fmu_path, p, spec_dir))
    os.symlink(tmp_path / "outside.csv", spec_dir / "link.csv")
    with pytest.raises(SpecError, match="leads out of the spec's folder"):
        load_spec(_csv_spec(fmu_path, "link.csv", spec_dir))
    os.symlink(spec_dir / "inside.csv", spec_dir / "inner-link.csv")  # a link inside the folder is fine
    assert load_spec(_csv_spec(fmu_path, "inner-link.csv", spec_dir)).inputs["rig"]["x"].shape == (101, 2)
    (spec_dir / "données ü.csv").write_text(_csv_text())  # non-ASCII file names are fine
    assert load_spec(_csv_spec(fmu_path, "données ü.csv", spec_dir)).inputs["rig"]["x"].shape == (101, 2)


@pytest.mark.parametrize("name", ["../../evil", "a/b", "..", "x\\y", "tab\there", "nul\x00", " blank", "x" * 101])
def test_input_names_cannot_be_paths(name, fmu_path, tmp_path):
    spec = spec40(fmu_path)
    spec["inputs"][0]["name"] = name
    with pytest.raises(SpecError, match=r"inputs\[0\].name"):
        load_spec(write(tmp_path / "n.json", spec))


def test_non_ascii_names_and_links_in_out(finished, tmp_path):
    """Non-ASCII input names run and plot (file names in --out); links that --out holds
    at the names the sweep writes are replaced or refused, never written through."""
    spec = spec40(str(finished["plan"].fmu_path))
    spec["design"]["n"] = 2
    spec["inputs"][0]["name"] = "Prüfstand – Stoß Ω"
    spec["inputs"][1]["name"] = "正弦 550 Hz"
    plan = load_spec(write(tmp_path / "ü.json", spec))
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    for name in (RESULTS + ".tmp", "summary_正弦_550_Hz.png", "summary_Prüfstand___Stoß_Ω.png.tmp"):
        os.symlink(victim, out / name)
    s = run_serial(plan, out, plot=True)
    assert s["ran"] == 4 and s["failed"] == 0
    assert victim.read_text() == "keep me"
    assert sorted(pathlib.Path(f).name for f in s["figures"]) == ["summary_Prüfstand___Stoß_Ω.png",
                                                                  "summary_正弦_550_Hz.png"]
    assert all(pathlib.Path(f).parent == out and not pathlib.Path(f).is_symlink() for f in s["figures"])
    assert set(pq.read_table(out / RESULTS)["input"].to_pylist()) == {"Prüfstand – Stoß Ω", "正弦 550 Hz"}
    # a link as the time series parts' folder is refused (no part written through it)
    third = tmp_path / "out3"
    third.mkdir()
    (tmp_path / "elsewhere").mkdir()
    os.symlink(tmp_path / "elsewhere", third / "timeseries.parts")
    with pytest.raises(StoreError, match="timeseries.parts is not a directory"):
        run_serial(plan, third)
    assert list((tmp_path / "elsewhere").iterdir()) == []
    # a link as the journal (which is appended to) is refused
    other = tmp_path / "out2"
    other.mkdir()
    os.symlink(victim, other / JOURNAL)
    with pytest.raises(StoreError, match="journal.jsonl is a symbolic link: refused"):
        run_serial(plan, other)
    assert victim.read_text() == "keep me"


def test_full_journal_write_is_cut_back_to_whole_batches(finished, tmp_path, monkeypatch):
    """ENOSPC in the middle of a batch's journal write (injected at os.write: the tmpfs
    tests above fill the disk at the time series or Parquet writes first): the journal is
    cut back to the end of the last whole batch, no partial line stays, the error says
    what to do, and the next store holds every row journaled before."""
    import errno

    from fi_sweep import store as store_mod

    plan = finished["plan"]
    rows = finished["table"].to_pylist()
    out = tmp_path / "out"
    store = ResultStore(out, plan)
    store.add_many([(r, None) for r in rows[:4]])
    size = (out / JOURNAL).stat().st_size
    real = os.write

    def half_then_full(fd, data):
        if fd == store._fd:
            monkeypatch.setattr(store_mod.os, "write", raise_full)
            return real(fd, bytes(data[: len(data) // 2]))
        return real(fd, data)

    def raise_full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_mod.os, "write", half_then_full)
    with pytest.raises(StoreError, match=r"no space left on the device of .*journal.jsonl .*the results stored "
                                         r"before are kept \(4 results\).* run the same command again"):
        store.add_many([(r, None) for r in rows[4:8]])
    monkeypatch.setattr(store_mod.os, "write", real)
    assert (out / JOURNAL).stat().st_size == size
    lines = (out / JOURNAL).read_text().splitlines()
    assert [json.loads(line)["row"]["run_id"] for line in lines] == [0, 1, 2, 3]
    os.close(store._fd)
    again = ResultStore(out, plan)
    assert sorted(again.rows) == [0, 1, 2, 3] and again.rejected == []
    again.close()


def test_timeseries_merge_is_streamed_and_equals_the_sorted_union(tmp_path):
    """The merge of timeseries.parquet with the parts of the runs done since (point 2:
    bounded memory): old runs 0, 2, .., 298 (700 points each, written in row groups of
    1000 rows that cut through runs), parts for 80 runs, some of them redone: the result
    equals the sorted union with the parts replacing the old series."""
    import random

    import numpy as np

    def run_table(i, n, v):
        return pa.table({"run_id": pa.array([i] * n, pa.int64()), "time": pa.array(np.arange(n) * 1.0),
                         "F1": pa.array(np.full(n, v))})

    old_ids = list(range(0, 300, 2))
    pq.write_table(pa.concat_tables([run_table(i, 700, 1.0) for i in old_ids]), tmp_path / "timeseries.parquet",
                   row_group_size=1000)
    new_ids = sorted(random.Random(4).sample(range(300), 80))
    parts = []
    for i in new_ids:
        parts.append(tmp_path / f"{i}.parquet")
        pq.write_table(run_table(i, 700, 2.0), parts[-1])
    ResultStore.__new__(ResultStore)._merge_stream(tmp_path / "timeseries.parquet", parts)
    got = pq.read_table(tmp_path / "timeseries.parquet")
    want = pa.concat_tables([run_table(i, 700, 1.0) for i in old_ids if i not in new_ids]
                            + [run_table(i, 700, 2.0) for i in new_ids])
    assert got.equals(want.sort_by([("run_id", "ascending"), ("time", "ascending")]))
    assert not (tmp_path / "timeseries.parquet.tmp").exists()


@pytest.mark.parametrize("entry, value, message", [
    ("n", "1" + "0" * 5000, "not a valid JSON spec: Exceeds the limit (4300 digits)"),
    ("n", "1" + "0" * 4000, "design.n: about 10^4000 samples x 2 inputs = about 10^4000 runs, more than the limit"),
    ("stop_time", "1" + "0" * 400, "simulation.stop_time: expected a finite number, got an integer of 401 digits"),
    ("stop_time", "1e400", "simulation.stop_time: expected a finite number, got inf"),
])
def test_huge_numbers_in_a_spec_are_spec_errors(entry, value, message, fmu_path, tmp_path):
    spec = spec40(fmu_path)
    spec["design"]["n"] = 777777
    spec["simulation"]["stop_time"] = 0.125
    text = json.dumps(spec).replace({"n": "777777", "stop_time": "0.125"}[entry], value)
    (tmp_path / "h.json").write_text(text)
    with pytest.raises(SpecError) as e:
        load_spec(tmp_path / "h.json")
    assert message in str(e.value) and len(str(e.value)) < 600, str(e.value)[:300]


@pytest.mark.parametrize("example", sorted(p.name for p in (REPO / "examples" / "sweeps").iterdir()
                                          if p.suffix in (".json", ".toml")))
def test_the_shipped_examples_are_within_every_limit(example, fmu_path):
    plan = load_spec(REPO / "examples" / "sweeps" / example, fmu=fmu_path)
    assert 0 < len(plan.runs) <= limits.MAX_RUNS
