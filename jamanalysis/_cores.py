"""The compiled kernels (:func:`native_kernels`), and how many cores this process may use
now, for the kernels and parsers that can thread.

A thread waiting for a core another process holds makes a parse or search slower, not
faster (measured on the loaded 2-core development machine: pyarrow's pool parsed the wide
benchmark frame in 0.45-1.07 s against 0.31-0.48 s on one thread); on an idle machine the
pool took 0.23 s against 0.37 s. So threads are used only on cores that are idle now.
"""

from __future__ import annotations

import os
import time

def native_kernels():
    """The compiled kernels (``jamanalysis._native``), or None where the package was
    installed without them (no C compiler): the callers then take their pure-Python paths."""
    try:
        from . import _native as mod
    except ImportError:
        return None
    return mod


#: Threads the analysis may use: None decides by the machine (:func:`spare_cores`);
#: worker processes that each analyse a frame set 1 (the processes are the parallelism).
THREADS: int | None = None
_SPARE: int | None = None


def _own_running() -> int:
    """Threads of this process that are runnable now (numpy's BLAS threads spin for a
    while after they start)."""
    n = 0
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return 1
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/stat", "rb") as f:
                stat = f.read()
        except OSError:
            continue
        if stat[stat.rfind(b")") + 2:][:1] == b"R":
            n += 1
    return max(n, 1)


def running_others() -> float:
    """How many other tasks hold a core now: the kernel's count of runnable tasks
    (/proc/loadavg's fourth field) less this process's own; where there is no such file,
    the one-minute load average. The count is a snapshot, the load average lags by a
    minute (a machine idle for ten seconds still shows the load of before)."""
    try:
        seen = []
        for _ in range(3):  # the least of three looks 1 ms apart: kernel threads come and go
            with open("/proc/loadavg", "rb") as f:
                running = int(f.read().split()[3].split(b"/")[0])
            seen.append(running - _own_running())
            time.sleep(0.001)
        return float(max(min(seen), 0))
    except (OSError, IndexError, ValueError):
        pass
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return 0.0


def spare_cores() -> int:
    """Threads to use: :data:`THREADS` if set, else the cores of this process's affinity
    that no other task holds now (at least 1; looked at once per process)."""
    global _SPARE
    if THREADS is not None:
        return max(int(THREADS), 1)
    if _SPARE is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            cores = os.cpu_count() or 1
        _SPARE = max(int(cores - running_others() + 1e-9), 1) if cores > 1 else 1
    return _SPARE
