"""Reading atom and contact dumps together: frames paired by timestep, streamed, and
analysed one by one or in worker processes.

:func:`iter_frames` yields (frame, contacts) in this process. :func:`map_frames` applies a
function to every (frame, contacts) of a trajectory and yields the results in frame order:
the main process scans the files (frame headers, and the extent of each frame's lines:
newlines counted with numpy in the memory map of a plain file) and hands each frame to a
worker process, which parses it and runs the function: a plain file's frames as byte
ranges of the file, a gzip file's as the frame's text. At most a few frames are in flight,
so memory does not grow with the length of the file; one process (``jobs=1``) runs the
very same steps in order, so the results do not depend on ``jobs``.
"""

from __future__ import annotations

import mmap
import os
import sys
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

from . import _cores
from .contacts import Contacts, contacts_from_local, contacts_from_positions
from .errors import InputError, JamError, ParameterError
from .frame import Frame
from .io import _columns
from .io._lines import LineSource, open_binary, release
from .io.dump import DumpReader, LocalDumpReader

__all__ = ["iter_frames", "map_frames", "parse_frame_selector", "default_jobs"]


def parse_frame_selector(text: str):
    """'last', 'all' or an integer frame index (negative counts from the end).

    Raises
    ------
    ParameterError
        ``text`` is none of these (the parameter ``frame``).
    """
    t = str(text).strip().lower()
    if t in ("last", "all"):
        return t
    try:
        return int(t)
    except ValueError:
        raise ParameterError("frame", f"expected 'last', 'all' or a frame index, not {text!r}") from None


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _stderr_warn(m: str) -> None:
    print(f"jamanalyze: warning: {m}", file=sys.stderr)


def iter_frames(atoms: str | os.PathLike, contacts: str | os.PathLike | None = None, *,
                frame="last", contact_columns: dict | None = None, radius: float | None = None,
                warn=None, allow_empty: bool = False, fields=None) -> Iterator[tuple[Frame, Contacts]]:
    """Yield (frame, contacts) for the selected frames of an atom dump.

    With a contact dump, each atom frame is paired with the contact frame of the same
    timestep (both files are streamed; contact frames in between are skipped unparsed).
    Without one, contacts are computed from positions. The contacts of a LAMMPS dump carry
    its precision (:attr:`Contacts.precision`).

    Parameters
    ----------
    warn
        Callable taking a message for frames that have no contact frame (default: stderr).
    allow_empty
        Whether a frame with no atoms is yielded (0 particles, no contacts) rather than an
        error.
    fields
        Optional per-atom fields to read (:class:`DumpReader`; default all).
    """
    if is_foreign_trajectory(atoms):
        yield from _foreign_frames(atoms, contacts, frame, radius)
        return
    reader = DumpReader(atoms, radius=radius, allow_empty=allow_empty, fields=fields)
    if contacts is None:
        for f, prec in reader.frames_and_precision(frame):
            yield f, contacts_from_positions(f, precision=prec)
        return
    local = LocalDumpReader(contacts, columns=contact_columns)
    cpath = os.fspath(contacts)
    if frame != "all":
        gen = reader.frames_and_precision(frame)
        try:
            f, prec = next(gen)
        finally:
            gen.close()
        lf = next(local.frames({f.timestep}), None)
        if lf is None:
            steps = local.timesteps()
            raise InputError(cpath, f"no frame at timestep {f.timestep} (the atom frame); contact dump has "
                             f"timesteps {_span(steps)}: atom and contact dumps share no timestep")
        yield f, contacts_from_local(f, lf, precision=prec)
        return
    warn = warn or _stderr_warn
    src = LineSource(cpath)
    blocks = local._headers(src)
    pending = None
    matched = 0
    skipped = []
    for f, prec in reader.frames_and_precision("all"):
        while True:
            if pending is None:
                pending = next(blocks, None)
            if pending is None or pending[1].timestep >= f.timestep:
                break
            pending = None
        if pending is not None and pending[1].timestep == f.timestep:
            lf = local._to_frame(pending[0], pending[1], src)
            pending = None
            matched += 1
            yield f, contacts_from_local(f, lf, precision=prec)
        else:
            skipped.append(f.timestep)
    blocks.close()
    src.close()
    if not matched:
        raise InputError(cpath, "atom and contact dumps share no timestep")
    if skipped:
        warn(f"{len(skipped)} atom frame(s) without a contact frame skipped (timesteps {_span(skipped)})")


# --------------------------------------------------------------------------- map_frames


@dataclass
class _Span:
    """A frame's data lines in a plain file: bytes [start, end)."""

    start: int
    end: int


@dataclass
class _Task:
    """One frame to analyse: the atom frame's index, header and lines, and the contact
    frame's (None: contacts from positions)."""

    k: int
    header: Any
    data: Any
    local: tuple | None = None
    fraction: float | None = None  # how far into the atom file the frame ends


@dataclass
class _Failure:
    """An error of the scan, raised when the frames before it have been yielded."""

    error: BaseException


class _Context:
    """What analysing a frame needs, in the main process or a worker: the readers, the
    function, and the memory maps of the plain files."""

    def __init__(self, atoms, contacts, reader_kw: dict, contact_columns, fn: Callable):
        self.atoms = os.fspath(atoms)
        self.contacts = None if contacts is None else os.fspath(contacts)
        self.reader = DumpReader(self.atoms, **reader_kw)
        self.local = None if contacts is None else LocalDumpReader(self.contacts, columns=contact_columns)
        self.fn = fn
        self._maps: dict[str, mmap.mmap] = {}

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_maps"] = {}
        return state

    def _text(self, path: str, data):
        if not isinstance(data, _Span):
            return data
        if data.end <= data.start:
            return b""
        mm = self._maps.get(path)
        if mm is None:
            with open(path, "rb") as fh:
                mm = self._maps[path] = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        return memoryview(mm)[data.start:data.end]

    def _done(self, path: str, data) -> None:
        """The frame's pages are no longer needed in this process."""
        if isinstance(data, _Span) and path in self._maps:
            release(self._maps[path], data.start, data.end)

    def run(self, task: _Task):
        frame, prec = self.reader._read(task.k, task.header, None, data=self._text(self.atoms, task.data))
        self._done(self.atoms, task.data)
        if task.local is None:
            contacts = contacts_from_positions(frame, precision=prec)
        else:
            lk, lh, ldata = task.local
            lf = self.local._to_frame(lk, lh, None, data=self._text(self.contacts, ldata))
            self._done(self.contacts, ldata)
            contacts = contacts_from_local(frame, lf, precision=prec)
        return self.fn(frame, contacts)


def _grab(src: LineSource, header, path: str, k: int):
    """The extent (plain file) or text (gzip) of the frame's data lines; the source moves
    past them."""
    header.consumed = True
    start = src.tell()
    if src.mapped:
        got = src.skip(header.n)
        data = _Span(start, src.tell())
        src.release()  # the scan needs the headers only
    else:
        data, got = src.take(header.n)
    if got != header.n:
        raise InputError(path, f"file ends inside a frame: expected {header.n} data lines, found {got}",
                         f"frame {k}, timestep {header.timestep}, from line {header.line}")
    return data


def _size(path: str) -> int | None:
    with open_binary(path) as fh:
        plain = not hasattr(fh, "fileobj")
    return os.path.getsize(path) if plain else None


def _scan(ctx: _Context, warn) -> Iterator[_Task | _Failure]:
    """The tasks of every atom frame (paired with its contact frame), then, if the files
    are faulty, the error."""
    try:
        yield from _scan_frames(ctx, warn)
    except (JamError, OSError) as e:
        yield _Failure(e)


def _scan_frames(ctx: _Context, warn) -> Iterator[_Task]:
    size = _size(ctx.atoms)
    with LineSource(ctx.atoms) as asrc:
        if ctx.local is None:
            for k, h in ctx.reader._headers(asrc):
                data = _grab(asrc, h, ctx.atoms, k)
                yield _Task(k, h, data, None, asrc.tell() / size if size else None)
            return
        with LineSource(ctx.contacts) as csrc:
            blocks = ctx.local._headers(csrc)
            pending = None
            matched = 0
            skipped = []
            for k, h in ctx.reader._headers(asrc):
                while True:
                    if pending is None:
                        pending = next(blocks, None)
                    if pending is None or pending[1].timestep >= h.timestep:
                        break
                    pending = None
                data = _grab(asrc, h, ctx.atoms, k)
                if pending is not None and pending[1].timestep == h.timestep:
                    lk, lh = pending
                    ldata = _grab(csrc, lh, ctx.contacts, lk)
                    pending = None
                    matched += 1
                    yield _Task(k, h, data, (lk, lh, ldata), asrc.tell() / size if size else None)
                else:
                    skipped.append(h.timestep)
            blocks.close()
    if not matched:
        raise InputError(ctx.contacts, "atom and contact dumps share no timestep")
    if skipped:
        warn(f"{len(skipped)} atom frame(s) without a contact frame skipped (timesteps {_span(skipped)})")


_WORKER: _Context | None = None


def _init_worker(ctx: _Context) -> None:
    global _WORKER
    _WORKER = ctx
    _cores.THREADS = 1  # the processes are the parallelism


def _run_in_worker(task: _Task):
    """Run a task; errors of this package come back as data (their constructors take
    several arguments, which pickling does not keep)."""
    try:
        return True, _WORKER.run(task)
    except JamError as e:
        return False, (type(e), dict(e.__dict__))


def _result(out):
    ok, value = out
    if ok:
        return value
    cls, state = value
    e = cls.__new__(cls)
    e.__dict__.update(state)
    Exception.__init__(e, str(e))
    raise e


def _pool(ctx: _Context, jobs: int):
    """A process pool whose workers hold ``ctx``: forked where the system can (they then
    share what this process has imported), else spawned."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    methods = multiprocessing.get_all_start_methods()
    mp = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    return ProcessPoolExecutor(max_workers=jobs, mp_context=mp, initializer=_init_worker, initargs=(ctx,))


def map_frames(fn: Callable[[Frame, Contacts], Any], atoms: str | os.PathLike,
               contacts: str | os.PathLike | None = None, *, frame="last", jobs: int = 1,
               contact_columns: dict | None = None, radius: float | None = None, warn=None,
               allow_empty: bool = False, fields=None,
               progress: Callable[[int, int, float | None], None] | None = None) -> Iterator[Any]:
    """``fn(frame, contacts)`` for the selected frames, in frame order.

    For ``frame="all"`` of a LAMMPS dump with ``jobs`` > 1, frames are analysed in ``jobs``
    worker processes (``fn`` must then be picklable: a module-level function or a
    :func:`functools.partial` of one); at most 2 × ``jobs`` frames are in flight. The
    results are those of ``jobs=1``, which runs the same steps in this process. Other
    selections (one frame) and other trajectory formats run in this process.

    Parameters
    ----------
    progress
        Called after each frame with (frames done, its timestep, fraction of the atom file
        read, None for a gzip file).

    Other parameters are those of :func:`iter_frames`.
    """
    warn = warn or _stderr_warn
    if frame != "all" or is_foreign_trajectory(atoms):
        for k, (f, c) in enumerate(iter_frames(atoms, contacts, frame=frame, contact_columns=contact_columns,
                                               radius=radius, warn=warn, allow_empty=allow_empty, fields=fields)):
            out = fn(f, c)
            if progress is not None:
                progress(k + 1, f.timestep, None)
            yield out
        return
    ctx = _Context(atoms, contacts, dict(radius=radius, allow_empty=allow_empty, fields=fields),
                   contact_columns, fn)
    tasks = _scan(ctx, warn)
    done = 0

    def report(task):
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, task.header.timestep, task.fraction)

    if jobs <= 1:
        saved, _cores.THREADS = _cores.THREADS, 1  # one job: one core, threads included
        try:
            for task in tasks:
                if isinstance(task, _Failure):
                    raise task.error
                out = ctx.run(task)
                report(task)
                yield out
        finally:
            _cores.THREADS = saved
        return
    first = next(tasks, None)
    second = next(tasks, None) if isinstance(first, _Task) else None
    if not isinstance(second, _Task):  # one frame at most: no pool
        for task in (first, second):
            if isinstance(task, _Failure):
                raise task.error
            if task is not None:
                out = ctx.run(task)
                report(task)
                yield out
        return
    # imported once here, before the workers fork, rather than in each of them
    _columns._arrow()
    if ctx.local is None and _cores.native_kernels() is None:  # the k-d tree of contacts_from_positions
        import scipy.spatial  # noqa: F401
    pool = _pool(ctx, jobs)
    inflight: deque = deque()
    try:
        def submit(task):
            if isinstance(task, _Failure):
                inflight.append((task, None))
            else:
                with warnings.catch_warnings():
                    # Python >= 3.12 warns on fork() in a process with threads (numpy's
                    # BLAS pool): the workers run only this package's code
                    warnings.simplefilter("ignore", DeprecationWarning)
                    inflight.append((task, pool.submit(_run_in_worker, task)))

        submit(first)
        submit(second)
        for task in tasks:
            while len(inflight) >= 2 * jobs:
                yield from _collect(inflight, report)
            submit(task)
            if isinstance(task, _Failure):
                break
        while inflight:
            yield from _collect(inflight, report)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _collect(inflight: deque, report):
    task, fut = inflight.popleft()
    if isinstance(task, _Failure):
        raise task.error
    out = _result(fut.result())
    report(task)
    yield out


#: File types read through ase/MDAnalysis rather than as LAMMPS dumps.
FOREIGN_SUFFIXES = {".xyz", ".extxyz", ".traj", ".dcd", ".xtc", ".trr", ".pdb", ".gro", ".nc", ".ncdf",
                    ".h5md", ".cif", ".vasp", ".data"}


def is_foreign_trajectory(path) -> bool:
    """Whether a path names a trajectory format other than a LAMMPS dump (by suffix)."""
    suffixes = [x.lower() for x in Path(path).suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    return bool(suffixes) and suffixes[-1] in FOREIGN_SUFFIXES


def _foreign_frames(path, contacts, frame, radius):
    """Frames of an ase/MDAnalysis trajectory (radii from ``radius`` or the file), contacts
    from positions: the contact search stays the project's own float64 code."""
    from .interop import iter_trajectory

    if contacts is not None:
        raise InputError(contacts, "a contact dump can only be paired with a LAMMPS atom dump")
    frames = iter_trajectory(path, radii=radius)
    if frame == "all":
        for f in frames:
            yield f, contacts_from_positions(f)
        return
    chosen = None
    if frame == "last" or (isinstance(frame, int) and frame < 0):
        from collections import deque

        keep = deque(frames, maxlen=1 if frame == "last" else -frame)
        if frame != "last" and len(keep) < -frame:
            raise InputError(path, f"frame {frame} requested but the trajectory has fewer frames")
        chosen = keep[0] if keep else None
    else:
        for k, f in enumerate(frames):
            if k == frame:
                chosen = f
                break
    if chosen is None:
        raise InputError(path, f"no frame {frame} in the trajectory")
    yield chosen, contacts_from_positions(chosen)


def _span(steps) -> str:
    steps = list(steps)
    if len(steps) <= 4:
        return ", ".join(str(s) for s in steps)
    return f"{steps[0]}, {steps[1]}, ..., {steps[-1]}"
