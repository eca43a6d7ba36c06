"""Small helpers: atomic writes, JSON sanitising."""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path

from .errors import InputError


def clean_json(obj):
    """Replace NaN/inf by None and numpy scalars by Python numbers, recursively."""
    if isinstance(obj, dict):
        return {k: clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_json(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        try:
            obj = obj.item()
        except (ValueError, AttributeError):
            pass
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def check_output_path(path: str | os.PathLike, protect=()) -> Path:
    """Fail (before any work) on an output file path that cannot or must not be written:
    one of the ``protect`` paths (the inputs), a directory, or one in a missing directory."""
    p = Path(path)
    for q in protect:
        if q is not None and p.exists() and Path(q).exists() and os.path.samefile(p, q):
            raise InputError(p, "refusing to overwrite an input file with results")
    if p.is_dir():
        raise InputError(p, "is a directory; give a file name for the output")
    if not (p.parent if str(p.parent) else Path(".")).is_dir():
        raise InputError(p, f"output directory {str(p.parent)!r} does not exist")
    return p


def atomic_write(path: str | os.PathLike, write, mode: str = "wb", protect=()) -> Path:
    """Write a file through a temporary file in the same directory and a rename, so that a
    reader never sees a partial file and a failure leaves any previous file intact.
    ``write`` receives the open temporary file. Refuses to overwrite any of the ``protect``
    paths (the inputs).

    A path that is not a regular file is written, not replaced: a device or a named pipe
    (``/dev/null``, ``/dev/stdout``, a FIFO a pipeline reads) is opened and written directly
    — a rename would put a plain file in the device's place (as root, even ``/dev/null``) —
    and a symbolic link keeps pointing where it did, its target replaced atomically.
    """
    p = check_output_path(path, protect)
    try:
        st = os.stat(p)
    except OSError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        with open(p, mode, **({} if "b" in mode else {"newline": ""})) as f:
            write(f)
        return p
    target = Path(os.path.realpath(p)) if p.is_symlink() else p
    parent = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"newline": ""})) as f:
            write(f)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def atomic_write_text(path: str | os.PathLike, text: str, protect=()) -> None:
    """:func:`atomic_write` of a text."""
    atomic_write(path, lambda f: f.write(text), "w", protect)


def atomic_copy(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Copy ``src`` to ``dst`` through a temporary file in ``dst``'s directory and a rename
    (a reader never sees a partial copy; a failure leaves any previous ``dst`` intact)."""
    import shutil

    def write(f):
        with open(src, "rb") as s:
            shutil.copyfileobj(s, f, 1 << 20)

    return atomic_write(dst, write)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def dumps_json(obj) -> str:
    return json.dumps(clean_json(obj), indent=2, allow_nan=False) + "\n"


def tune_allocator() -> None:
    """Keep freed memory in the process (glibc only; a no-op elsewhere).

    By default glibc serves every large numpy temporary with freshly mapped pages and unmaps
    them when freed, so each array of a few tens of MB pays its page faults again; on
    virtual machines that costs more than the arithmetic (measured: 75 ms versus 5 ms for a
    26 MB array). Raising the mmap and trim thresholds lets the heap reuse those pages.
    Called by the command line only, never on import.
    """
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        # the process's own symbols, libc's among them (ctypes.util.find_library would run
        # ldconfig in a subprocess at every start)
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_mmap_threshold, 1 << 30)
    mallopt(m_trim_threshold, (1 << 31) - 1)
