"""Summary plot of a sweep, written next to its results: each metric (rows) against each
swept parameter (columns; for a grid one line per level of the other parameters, else the
runs and their least-squares line), and for Monte Carlo / Latin hypercube sweeps the
distribution of each metric (last column, histogram with mean and 5 / 95 % quantiles). One figure per input
signal (`summary.png`, or `summary_<input>.png` when the sweep has several); failed runs are
left out and counted in the title."""

import os
import pathlib
import re
import unicodedata

import numpy as np
import pyarrow.parquet as pq

from .limits import is_disk_full
from .store import RESULTS, StoreError


def file_name(name, names=()):
    """summary_<input>.png for an input's name, safe in any directory: letters and digits
    of any script kept (NFC), every other character '_', at most 100 characters; a name
    that maps to the same file name as another input's gets its index appended."""
    def safe(n):
        n = unicodedata.normalize("NFC", n)
        return re.sub(r"[^\w.-]", "_", n).lstrip(".")[:100] or "_"

    base = safe(name)
    clash = [n for n in names if safe(n) == base]
    if len(clash) > 1:
        base = f"{base}-{list(names).index(name)}"
    return f"summary_{base}.png"


def summary_plot(plan, out_dir, metrics=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    out_dir = pathlib.Path(out_dir)
    table = pq.read_table(out_dir / RESULTS).to_pydict()
    metrics = metrics or plan.plot.get("metrics") or plan.metric_columns
    params = plan.swept
    hist = plan.method != "grid"
    ncols = len(params) + hist
    if ncols == 0 or not table["run_id"]:
        return []
    written = []
    inputs = list(plan.inputs)
    for name in inputs:
        sel = np.array([i == name and s == "ok" for i, s in zip(table["input"], table["status"])])
        failed = sum(i == name and s != "ok" for i, s in zip(table["input"], table["status"]))
        cols = [m for m in metrics
                if np.any(np.isfinite(np.array(table[m], dtype=float)[sel]))] if sel.any() else []
        if not cols:
            continue
        fig, axes = plt.subplots(len(cols), ncols, figsize=(2.3 * ncols + 0.6, 1.9 * len(cols) + 0.8),
                                 squeeze=False, sharey="row")
        for r, m in enumerate(cols):
            y = np.array(table[m], dtype=float)[sel]
            for c, p in enumerate(params):
                x = np.array(table[p], dtype=float)[sel]
                ax = axes[r, c]
                others = [np.array(table[q], dtype=float)[sel] for q in params if q != p]
                groups = sorted(set(zip(*others))) if others else [()]
                if not hist and len(groups) <= 12:
                    # a grid: one line per level of the other parameters (main effect and
                    # interactions at a glance)
                    for g in groups:
                        k = np.all([o == v for o, v in zip(others, g)], axis=0) if g else slice(None)
                        order = np.argsort(x[k])
                        ax.plot(x[k][order], y[k][order], ".-", ms=4, lw=0.8)
                else:
                    ax.plot(x, y, ".", ms=3, alpha=0.7)
                    if len(x) > 2 and np.ptp(x) > 0:  # least-squares line: the sensitivity
                        slope, icpt = np.polyfit(x, y, 1)
                        xs = np.array([x.min(), x.max()])
                        ax.plot(xs, icpt + slope * xs, "r-", lw=0.8)
                ax.grid(True, alpha=0.3)
                ax.xaxis.set_major_locator(MaxNLocator(3))
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3), useOffset=False)
                ax.xaxis.get_offset_text().set_fontsize(7)
                ax.tick_params(labelsize=7)
                if r == len(cols) - 1:
                    ax.set_xlabel(p, fontsize=8)
                if c == 0:
                    ax.set_ylabel(m, fontsize=8)
            if hist:
                ax = axes[r, -1]
                ax.hist(y, bins=max(5, min(30, len(y) // 6)), orientation="horizontal", alpha=0.8)
                q5, q95 = np.quantile(y, [0.05, 0.95])
                for v, style in ((y.mean(), "-"), (q5, "--"), (q95, "--")):
                    ax.axhline(v, color="k", ls=style, lw=0.8)
                ax.tick_params(labelsize=7)
                rel = (q95 - q5) / abs(y.mean()) if y.mean() else float("nan")
                ax.set_title(f"5-95 %: {rel:.1%} of mean", fontsize=7)
                if r == len(cols) - 1:
                    ax.set_xlabel("runs", fontsize=8)
        n_ok = int(sel.sum())
        fig.suptitle(f"{plan.name}: {plan.method}, input {name}, {n_ok} runs"
                     + (f" ({failed} failed, not shown)" if failed else ""), fontsize=10)
        fig.tight_layout()
        path = out_dir / ("summary.png" if len(inputs) == 1 else file_name(name, inputs))
        tmp = out_dir / (path.name + ".tmp")
        try:
            os.unlink(tmp)  # (a link there is removed, not followed)
        except FileNotFoundError:
            pass
        try:
            with open(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644),
                      "wb") as fh:
                fig.savefig(fh, dpi=110, format="png")
            os.replace(tmp, path)  # (replaces a link at that name, never writes through it)
        except OSError as e:
            plt.close(fig)
            try:
                os.unlink(tmp)
            except OSError:
                pass
            if is_disk_full(e):
                raise StoreError(f"no space left on the device of {path} ({e.strerror}): every result is in "
                                 f"{out_dir / RESULTS}; free space and run the same command again for the "
                                 "plot") from None
            raise
        plt.close(fig)
        written.append(str(path))
    return written
