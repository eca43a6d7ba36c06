"""Structured progress and errors of a run: ``DIR/events.jsonl``.

One JSON object a line, appended as the run goes:

``time``
    ISO 8601 UTC, to the millisecond.
``kind``
    One of :data:`KINDS`: ``start`` (the run begins or resumes: ``resumed``, ``kept``
    the number of completed stages kept, ``redo_stage`` where one was asked), ``stage_start``,
    ``progress`` (what the backend reports while a stage runs), ``stage_done``,
    ``warning``, ``error`` (the run stopped on an error), ``done`` (the run completed).
``stage``
    The stage's name (``null`` outside a stage); ``label`` the stage's label in progress
    lines (``"II stage 2/2 Pf"``).
``message``
    Text for a person.
numbers
    ``t ke pressure phi`` where a progress report has them (stage time, kinetic energy,
    pressure, volume fraction), ``jammed t_jam phi_all ...`` on ``stage_done`` and ``done``.
``error_type``, ``exit_code``
    On ``error``: the exception's class name (``BackendError``, ``InputError``,
    ``ParameterError``, ``KeyboardInterrupt``, ...) and the exit status of the command line
    (:func:`exit_code`).

Appends are line-atomic: the file is opened with ``O_APPEND`` and every event is one
``write`` of one whole line, so readers (a sweep's heartbeat) never see two events mixed;
:func:`read_events` skips a last line that is still being written (or was torn by a crash).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Callable, Iterable

from jamanalysis._util import clean_json
from jamanalysis.errors import BackendError, InputError, WriteError, writing

__all__ = ["KINDS", "EventLog", "make_event", "error_event", "append_event", "read_events", "last_event",
           "format_event", "exit_code", "EventFn"]

KINDS = ("start", "stage_start", "progress", "stage_done", "warning", "error", "done")

#: A receiver of events (one dict each).
EventFn = Callable[[dict], None]


def _time() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def make_event(kind: str, message: str = "", *, stage: str | None = None, **fields) -> dict:
    """An event object (``time`` now); ``fields`` add numbers and the like.

    Raises
    ------
    ValueError
        ``kind`` is not one of :data:`KINDS`.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown event kind {kind!r} (one of {', '.join(KINDS)})")
    ev = {"time": _time(), "kind": kind, "stage": stage, "message": message}
    ev.update(fields)
    return ev


def exit_code(exc: BaseException) -> int:
    """The command line's exit status for ``exc``: 2 bad input, 3 backend failure, 4 a
    write the system refused (:class:`~jamanalysis.errors.WriteError`), 130 interrupted,
    1 anything else."""
    if isinstance(exc, InputError):
        return 2
    if isinstance(exc, BackendError):
        return 3
    if isinstance(exc, WriteError):
        return 4
    if isinstance(exc, KeyboardInterrupt):
        return 130
    return 1


def error_event(exc: BaseException, *, stage: str | None = None, **fields) -> dict:
    """The ``error`` event of ``exc`` (``message`` its text, ``error_type`` its class name,
    ``exit_code``)."""
    message = str(exc) or type(exc).__name__
    if isinstance(exc, KeyboardInterrupt):
        message = "interrupted"
    return make_event("error", message, stage=stage, error_type=type(exc).__name__,
                      exit_code=exit_code(exc), **fields)


class EventLog:
    """Appends events to a JSON-lines file, one ``write`` per line (``O_APPEND``).

    Parameters
    ----------
    path
        The file (created if missing).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._fd: int | None = None

    def __enter__(self) -> "EventLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def append(self, event: dict) -> None:
        """Append one event as one line (a write the system refuses raises
        :class:`~jamanalysis.errors.WriteError` naming the file)."""
        data = (json.dumps(clean_json(event), allow_nan=False, separators=(",", ":")) + "\n").encode()
        with writing(self.path):
            if self._fd is None:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            n = os.write(self._fd, data)
            while n < len(data):  # pragma: no cover - a short write to a regular file (disk full)
                data = data[n:]
                n = os.write(self._fd, data)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def append_event(path: str | os.PathLike, event: dict) -> None:
    """Append one event to ``path`` (see :class:`EventLog`)."""
    with EventLog(path) as log:
        log.append(event)


def read_events(path: str | os.PathLike, *, start: int = 0) -> list[dict]:
    """The events of ``path`` from byte offset ``start`` (``[]`` if there is no file).

    A last line without its newline (being written, or torn by a crash) is left out, and so
    is any line that is not a JSON object.
    """
    try:
        with open(path, "rb") as f:
            f.seek(start)
            data = f.read()
    except FileNotFoundError:
        return []
    return _parse(data)


def _parse(data: bytes) -> list[dict]:
    lines = data.split(b"\n")
    out = []
    for line in lines[:-1]:  # the part after the last newline is incomplete
        try:
            ev = json.loads(line)
        except ValueError:
            continue
        if isinstance(ev, dict):
            out.append(ev)
    return out


def last_event(path: str | os.PathLike, kinds: Iterable[str] | str | None = None, *, start: int = 0,
               chunk: int = 65536) -> dict | None:
    """The last event of ``path`` (of one of ``kinds``) at or after byte ``start``
    (``None`` if none); read from the end, ``chunk`` bytes first, four times more at each
    further try."""
    if isinstance(kinds, str):
        kinds = {kinds}
    kinds = None if kinds is None else set(kinds)
    try:
        f = open(path, "rb")
    except FileNotFoundError:
        return None
    with f:
        end = f.seek(0, os.SEEK_END)
        size = max(0, end - start)
        n = min(chunk, size)
        while n > 0:
            f.seek(end - n)
            data = f.read(n)
            if end - n > start:
                data = data[data.find(b"\n") + 1:] if b"\n" in data else b""  # a partial first line
            for ev in reversed(_parse(data)):
                if kinds is None or ev.get("kind") in kinds:
                    return ev
            if n >= size:
                break
            n = min(4 * n, size)
    return None


def format_event(event: dict) -> str | None:
    """The progress line of an event, as the command line prints it after ``jamanalyze:``;
    ``None`` for events that print nothing.

    ``progress`` → ``[LABEL] MESSAGE``; ``warning`` → ``warning: MESSAGE``; ``done`` →
    ``done: MESSAGE``; ``stage_done`` of a stage kept on resume → ``[LABEL] MESSAGE``.
    ``start``, ``stage_start``, other ``stage_done`` and ``error`` print nothing (an error
    is printed by whoever handles the exception).
    """
    kind = event.get("kind")
    msg = str(event.get("message", ""))
    label = event.get("label")
    if kind == "progress" or (kind == "stage_done" and event.get("resumed")):
        return f"[{label}] {msg}" if label else msg
    if kind == "warning":
        return f"warning: {msg}"
    if kind == "done":
        return f"done: {msg}"
    return None
