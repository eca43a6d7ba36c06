"""One writer per directory: lock files held with ``flock(2)``.

A process that writes a directory holds an exclusive ``flock`` on the directory's lock file
for as long as it writes: a run on ``DIR/run.lock``, a sweep on ``DIR/sweep.lock``. The
file holds one line of JSON naming the holder: ``pid``, ``host``, ``since`` (UTC) and
``command``.

* A second process is refused at once (:class:`DirBusy`, an :class:`InputError`: exit 2)
  with one line naming the holder, and writes nothing.
* A stale lock (its holder was killed, crashed, or its machine went down) is not held: the
  kernel drops a process's ``flock`` when the process ends, however it ends. The next
  process takes the lock — the ``flock`` is the atomic step: of two processes taking over
  the same stale lock at once exactly one gets it — and writes its record over the dead
  one's. The record only informs; it never decides.
* At the end the record is emptied, the file kept: removing it would let a third process
  lock a new file of that name while a second one holds the old one.
* Where the file system has no ``flock`` (it fails with ``ENOLCK``, ``EOPNOTSUPP``: some
  network file systems), the record decides, best effort and not atomically: the record of
  a live process on this host, or of any process on another host, refuses; the record of a
  dead process on this host is stale and written over.

:func:`held` tells a reader whether a process holds a lock (it takes the lock shared for an
instant, which is why :func:`hold` retries for ``wait`` seconds before it refuses).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shlex
import socket
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from jamanalysis.errors import InputError, writing

__all__ = ["DirBusy", "Holder", "hold", "held", "read_holder", "refuse_if_held"]


class DirBusy(InputError):
    """Another process writes this directory (it holds the directory's lock file).
    ``holder`` is its :class:`Holder` (``None`` if its record could not be read)."""

    holder: "Holder | None" = None


@dataclass(frozen=True)
class Holder:
    """The record of a lock file: who holds it."""

    pid: int
    host: str
    since: str | None = None
    command: str | None = None

    def describe(self) -> str:
        """``pid 1234 on host NAME since TIME`` (and the command, shortened)."""
        text = f"pid {self.pid} on host {self.host}"
        if self.since:
            text += f" since {self.since}"
        if self.command:
            cmd = self.command if len(self.command) <= 80 else self.command[:77] + "..."
            text += f", {cmd}"
        return text

    def here(self) -> bool:
        """Whether the holder ran on this host."""
        return self.host == socket.gethostname()

    def alive(self) -> bool | None:
        """Whether the holder still runs (``None``: it ran on another host; this one cannot tell)."""
        if not self.here():
            return None
        if self.pid == os.getpid():
            return True
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True  # another user's process
        except OSError:
            return None
        return True


def _parse(text: str) -> Holder | None:
    text = text.strip()
    if not text:
        return None
    try:
        d = json.loads(text)
        if isinstance(d, dict) and isinstance(d.get("pid"), int) and isinstance(d.get("host"), str):
            return Holder(pid=d["pid"], host=d["host"], since=d.get("since"), command=d.get("command"))
        return None
    except ValueError:
        pass
    parts = text.split()  # the record of older versions: "PID HOST"
    if len(parts) == 2 and parts[0].isdigit():
        return Holder(pid=int(parts[0]), host=parts[1])
    return None


def read_holder(path: str | os.PathLike) -> Holder | None:
    """The record of the lock file ``path`` (``None``: no file, or an empty or unreadable
    record)."""
    try:
        return _parse(Path(path).read_text(errors="replace"))
    except OSError:
        return None


def _command() -> str:
    """This process's command line, shortened: ``jamanalyze run ...``, ``python -m
    jamanalysis.cli run ...``."""
    argv = list(sys.argv) or ["python"]
    if os.path.basename(argv[0]) == "__main__.py" and getattr(sys, "orig_argv", None):
        argv = list(sys.orig_argv)  # python -m PACKAGE ...
    return shlex.join([os.path.basename(argv[0] or "python"), *argv[1:]])[:300]


def _record() -> bytes:
    since = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    command = _command()
    return (json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": since,
                        "command": command}) + "\n").encode()


def _write_record(fd: int, data: bytes) -> None:
    # over the old record, then cut to length: a reader sees the old record, the new one, or
    # (for an instant) a mix it cannot parse and reads again; never an empty file that
    # would look free
    try:
        os.pwrite(fd, data, 0)
        os.ftruncate(fd, len(data))
    except OSError:
        pass  # the record only informs


def _holder_of(path: Path, settle: float = 0.5) -> Holder | None:
    """The record of a lock that is held: read again for up to ``settle`` seconds while it
    is unreadable or still names a dead process (the new holder is writing its own)."""
    end = time.monotonic() + settle
    while True:
        h = read_holder(path)
        if (h is not None and h.alive() is not False) or time.monotonic() >= end:
            return h
        time.sleep(0.05)


def _busy(busy: type, directory: Path, path: Path, holder: Holder | None, hint: str = "") -> InputError:
    who = f"another process: {holder.describe()}" if holder is not None else "another process"
    err = busy(directory, f"is in use by {who} (it holds {path.name}); "
                          + (hint or "wait for it to end, or stop it"))
    err.holder = holder
    return err


def held(path: str | os.PathLike) -> bool | None:
    """Whether a process holds the lock file ``path`` (``None``: the file system cannot tell)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return None
    finally:
        os.close(fd)  # closing also drops our shared lock
    return False


@contextmanager
def hold(path: str | os.PathLike, *, wait: float = 1.0, busy: type = DirBusy) -> Iterator[None]:
    """Hold the lock file ``path`` (created if missing; its directory must exist) while the
    body runs, with this process's record in it.

    Parameters
    ----------
    path
        The lock file.
    wait
        Seconds to retry while the lock is held (a reader's :func:`held` takes it for an
        instant) before refusing.
    busy
        The :class:`DirBusy` class to raise (its ``source`` is the lock's directory).

    Raises
    ------
    DirBusy
        Another process holds it; the message names the holder.
    WriteError
        The system refused to create or open the lock file (a full disk, an unwritable
        directory).
    """
    path = Path(path)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    with writing(path):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        locked = fcntl is not None
        deadline = time.monotonic() + wait
        while locked:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise _busy(busy, path.parent, path, _holder_of(path)) from None
                time.sleep(0.05)
            except OSError:
                locked = False  # no flock on this file system: the record decides
        if not locked:
            h = read_holder(path)
            if h is not None and h.pid != os.getpid():
                alive = h.alive()
                if alive:
                    raise _busy(busy, path.parent, path, h)
                if alive is None:
                    raise _busy(busy, path.parent, path, h,
                                f"this file system has no locks: if that process has ended, remove {path}")
        _write_record(fd, _record())
        try:
            yield
        finally:
            try:
                os.ftruncate(fd, 0)  # released: the record is emptied, the file kept
            except OSError:
                pass
    finally:
        os.close(fd)


def refuse_if_held(path: str | os.PathLike, *, wait: float = 1.0, busy: type = DirBusy) -> None:
    """Raise ``busy`` naming the holder if a process holds the lock file ``path`` (checked
    for up to ``wait`` seconds: a reader's :func:`held` takes it for an instant); takes
    nothing and writes nothing."""
    path = Path(path)
    deadline = time.monotonic() + wait
    while held(path):
        if time.monotonic() >= deadline:
            raise _busy(busy, path.parent, path, _holder_of(path))
        time.sleep(0.05)
