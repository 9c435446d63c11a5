"""The sweep's limits (README, section Limits) and the bounded file reader.

Every file the sweep reads has a size limit, and a file that is not a regular file (a
FIFO, a device, a socket) is refused before it is opened for reading, so that neither
`/dev/zero` nor a FIFO without a writer can make it grow or hang. The sizes of a sweep
(runs, communication steps, inputs, result columns) are checked before anything is
allocated, with a SpecError that names the spec's entry and the limit.
"""

import errno
import os
import stat

KiB, MiB, GiB = 1 << 10, 1 << 20, 1 << 30

# files read
SPEC_MAX_BYTES = 1 * MiB        # a spec is a few kB; 1 MiB of JSON is ~100 000 numbers
CSV_MAX_BYTES = 64 * MiB        # ~1.5 million rows t,x1,x2 (numpy holds ~5x the text while parsing)
FMU_MAX_BYTES = 256 * MiB       # the FMU archive (read whole, shipped to every worker)
FMU_MAX_UNPACKED = 1 * GiB      # its members' total uncompressed size (a zip bomb)
JOURNAL_MAX_BYTES = 1 * GiB     # journal.jsonl on resume (emptied at every flush: seconds of results)
JOURNAL_LINE_MAX = 256 * KiB    # one journal line (a row: <= MAX_COLUMNS numbers + a capped message)
RESULTS_MAX_BYTES = 4 * GiB     # results.parquet / timeseries.parquet read on resume

# sizes of a sweep, checked before planning
MAX_RUNS = 200_000              # runs per sweep (samples x inputs): the client holds every run and row
MAX_STEPS = 10_000_000          # communication steps per run (input and output arrays of n points)
MAX_INPUTS = 1_000              # input signals per sweep
MAX_PARAMETERS = 1_000          # swept + fixed parameters
MAX_COLUMNS = 10_000            # metric columns (peak, rms, at x times, harmonic)
MAX_PLAN_BYTES = 2 * GiB        # planned memory of the client: input arrays + runs + rows
MAX_TIMESERIES_BYTES = 2 * GiB  # timeseries.parquet's data (disk; merged streamed, below RESULTS_MAX_BYTES)
MAX_MESSAGE_CHARS = 4_000       # a run's message (the FMU's log) kept in its row
MAX_NAME_CHARS = 100            # an input's name (also part of a plot's file name)


class LimitError(ValueError):
    """A file over its size limit or not a regular file (the message names it)."""


def _human(n):
    for unit, size in (("GiB", GiB), ("MiB", MiB), ("KiB", KiB)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} bytes"


def human(n):
    return _human(n)


def size_text(n):
    """'203 bytes' or '1.5 MiB (1572864 bytes)'."""
    return f"{n} bytes" if n < KiB else f"{_human(n)} ({n} bytes)"


def check_regular(path, what, limit, follow=True):
    """os.stat of `path` if it is a regular file within `limit` bytes, else LimitError
    (OSError if it does not exist). follow=False: a symbolic link is refused too."""
    st = os.stat(path) if follow else os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise LimitError(f"{what} {path} is a symbolic link: refused (the sweep does not follow links there)")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                or stat.S_ISBLK(st.st_mode) else "a directory" if stat.S_ISDIR(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise LimitError(f"{what} {path} is {kind}, not a regular file: refused")
    if st.st_size > limit:
        raise LimitError(f"{what} {path} is {size_text(st.st_size)}, more than the limit of {size_text(limit)}")
    return st


def read_limited(path, what, limit, nofollow=False):
    """The bytes of the regular file `path` (at most `limit`; LimitError otherwise). The
    file is opened without blocking (a FIFO that appears between the check and the open
    does not hang) and read up to limit + 1 bytes whatever its size claims (a file that
    grows while read). nofollow: `path` itself may not be a symbolic link (a path already
    resolved and checked: a link put there since is not followed)."""
    check_regular(path, what, limit, follow=not nofollow)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
                 | (getattr(os, "O_NOFOLLOW", 0) if nofollow else 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise LimitError(f"{what} {path} is not a regular file: refused")
        chunks, size = [], 0
        while size <= limit:
            b = os.read(fd, min(1 * MiB, limit + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
        if size > limit:
            raise LimitError(f"{what} {path} is more than the limit of {size_text(limit)} (it grew while read)")
        return b"".join(chunks)
    finally:
        os.close(fd)


def is_disk_full(e):
    return isinstance(e, OSError) and e.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))
