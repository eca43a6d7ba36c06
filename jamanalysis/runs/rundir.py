"""The run directory: the one place that knows its layout, its JSON files and its status.

Layout (``DIR`` = the run's output directory)::

    DIR/manifest.json          parameters, backend + version, per stage: status, jammed, ...
    DIR/summary.json           analyze fields of the final packing, jammed, stages, ...
    DIR/events.jsonl           progress and errors, one JSON object a line (jamanalysis.runs.events)
    DIR/run.lock               held (flock) by the process running the run, with its record
                               (pid, host, since, command; jamanalysis.runs.locks)
    DIR/final/atoms.dump       the final packing (copies of the final stage's dumps)
    DIR/final/contacts.dump
    DIR/stages/NN-NAME/        one directory per stage: atoms.dump, contacts.dump,
                               log.lammps, in.lammps (the engine input, replayable),
                               state.restart (handed to the next stage), result.json

A sweep adds ``DIR/spec.json`` (the worker's input) and ``DIR/run.log`` (the run's human
log).

Format
    ``manifest.json``'s ``format`` is :data:`FORMAT` (``jamanalysis-run/2``). Format 2 has
    the JSON keys of format 1 (``jamanalysis-run/1``) plus additions: the manifest always
    has ``final_stage`` (``null`` until the run completes), a completed stage's ``files``
    names every role (``atoms contacts log input state``, the backend's names over the
    defaults), and the directory gains ``events.jsonl`` and ``run.lock``. A completed
    stage's ``checksums`` hold the SHA-256 of its atoms, contacts and state files
    (``{"state": "sha256:HEX", ...}``, checked on resume by
    :mod:`jamanalysis.runs.integrity`); stages completed before checksums were recorded
    have none and resume unchecked. Format 1
    directories read the same (a stage's missing roles take the default names of
    :data:`DEFAULT_FILES`) and can be resumed (the manifest is then rewritten as format 2).
    Keys this module does not know are kept through :meth:`Manifest.from_dict` /
    :meth:`Manifest.to_dict` (likewise stages and summaries), so rewriting a file loses
    nothing.

Status (:meth:`RunDir.status`), in this order:

* ``"absent"``: neither ``manifest.json`` nor ``summary.json``;
* ``"running"``: a process holds ``run.lock`` (where the file system has no locks: the
  manifest's status is ``running``);
* ``"complete"``: the manifest's status is ``complete`` and ``summary.json`` is readable,
  or there is no manifest and ``summary.json`` is readable (a directory holding only a
  summary);
* ``"failed"``: the manifest's status is ``failed`` (its ``error`` and the error event of
  ``events.jsonl`` say why);
* ``"partial"``: anything else: the manifest says ``running`` but no process holds the
  lock (the run was killed), it says ``complete`` but the summary is missing or
  unreadable, or it cannot be read. ``failed`` and ``partial`` runs continue with
  ``resume=True``.

Every JSON file is written atomically (temporary file and rename).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from jamanalysis._util import atomic_write_text, dumps_json
from jamanalysis.errors import InputError, writing
from jamanalysis.runs import locks

__all__ = [
    "FORMAT", "FORMATS", "DEFAULT_FILES", "RESUME_FREE", "STATUSES", "Manifest", "StageEntry", "Summary",
    "RunDir", "RunDirBusy", "is_run_dir", "find_runs", "stage_dirname", "complete_on_disk", "now", "LOG_NAMES",
]

FORMAT = "jamanalysis-run/2"
#: Formats this module reads (and the runner resumes).
FORMATS = ("jamanalysis-run/1", FORMAT)

MANIFEST = "manifest.json"
SUMMARY = "summary.json"
EVENTS = "events.jsonl"
LOCK = "run.lock"
LOG = "run.log"
SPEC = "spec.json"
FINAL = "final"
STAGES = "stages"
RESULT = "result.json"

#: The files a stage leaves, by role, when the stage entry (or its backend's result) does
#: not name them.
DEFAULT_FILES = {"atoms": "atoms.dump", "contacts": "contacts.dump", "log": "log.lammps",
                 "input": "in.lammps", "state": "state.restart"}
#: Other names of a stage's engine log, looked for when the named one is absent.
LOG_NAMES = ("log.lammps", "log.liggghts", "log.txt")

#: Parameters that may differ when resuming (they do not change what is computed, or the
#: user may legitimately change them, e.g. more ranks; the rattler rule changes only the
#: analysis, which a resume redoes for every stage).
def as_run(recorded: dict) -> dict:
    """The parameters a recorded run ran with: ``recorded`` (a manifest's ``parameters``)
    with what older versions did not record filled in as they behaved. A run made before
    ``tilt_pdamp`` existed damped the tilts with P_damp (``tri P P P_damp``)."""
    if "tilt_pdamp" in recorded or "pdamp" not in recorded:
        return dict(recorded)
    return {**recorded, "tilt_pdamp": recorded["pdamp"]}


RESUME_FREE = frozenset({"ranks", "timeout", "resume", "rattlers"})

STATUSES = ("absent", "running", "failed", "partial", "complete")


def now() -> str:
    """The current UTC time, ISO 8601 to the second (the manifest's timestamps)."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def stage_dirname(index: int, name: str) -> str:
    """A stage's directory relative to the run directory: ``stages/NN-NAME``."""
    return f"{STAGES}/{index:02d}-{name}"


# ------------------------------------------------------------------------------ records
def _split(cls, d: dict) -> tuple[dict, dict]:
    names = {f.name for f in fields(cls)} - {"extra"}
    return {k: v for k, v in d.items() if k in names}, {k: v for k, v in d.items() if k not in names}


@dataclass
class StageEntry:
    """One stage of the manifest.

    ``index`` to ``wall_seconds`` are always written; ``stable`` to ``files`` (the
    backend's result) whenever the stage is complete, else only when set; ``checksums``
    (SHA-256 of the completed stage's files by role), ``started`` and ``error`` only when
    set. ``extra`` keeps keys this class does not know.
    """

    index: int
    name: str
    dir: str | None = None
    kind: str | None = None
    target: dict | None = None
    cycle: int | None = None
    role: str | None = None
    status: str = "pending"  # pending | running | complete | failed | skipped
    jammed: bool | None = None
    t_jam: float | None = None
    steps: int | None = None
    atom_steps: int | None = None
    wall_seconds: float | None = None
    started: str | None = None
    stable: bool | None = None
    time: float | None = None
    reason: str | None = None
    phi_all: float | None = None
    pressure: float | None = None
    pressure_tensor: dict | None = None
    min_time_reached: bool | None = None
    target_phi: float | None = None
    files: dict | None = None
    checksums: dict | None = None
    error: str | None = None
    extra: dict = field(default_factory=dict)

    _ALWAYS = ("index", "name", "dir", "kind", "target", "cycle", "role", "status", "jammed", "t_jam",
               "steps", "atom_steps", "wall_seconds")
    _RESULT = ("stable", "time", "reason", "phi_all", "pressure", "pressure_tensor", "min_time_reached",
               "target_phi", "files")

    @classmethod
    def from_dict(cls, d: dict, index: int | None = None) -> "StageEntry":
        """From a manifest's stage object (``index``: its position, where it has none)."""
        known, extra = _split(cls, d)
        known.setdefault("index", index if index is not None else 0)
        known.setdefault("name", f"stage{known['index']}")
        return cls(**known, extra=extra)

    def to_dict(self) -> dict:
        out = {}
        for f in fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            if (v is not None or f.name in self._ALWAYS
                    or (f.name in self._RESULT and self.status == "complete")):
                out[f.name] = v
        out.update(self.extra)
        return out

    @property
    def dirname(self) -> str:
        """The stage's directory relative to the run directory (``dir``, else
        ``stages/NN-NAME``)."""
        return self.dir if isinstance(self.dir, str) and self.dir else stage_dirname(self.index, self.name)

    def file_names(self) -> dict:
        """File name by role: the entry's ``files`` over :data:`DEFAULT_FILES`."""
        names = dict(DEFAULT_FILES)
        if isinstance(self.files, dict):
            names.update({k: v for k, v in self.files.items() if isinstance(v, str)})
        return names


@dataclass
class Manifest:
    """``manifest.json``: the run's parameters, backend, system, protocol and stages.

    ``extra`` keeps keys this class does not know; :meth:`to_dict` writes the known keys in
    the order ``format created updated status parameters command backend system protocol
    stages stop_reason error final_stage``, then the others.
    """

    format: Any = FORMAT
    created: str | None = None
    updated: str | None = None
    status: str | None = "running"  # running | complete | failed
    parameters: dict = field(default_factory=dict)
    command: list | None = None
    backend: Any = None  # {name, version, ranks, command}
    system: dict | None = None
    protocol: dict | None = None
    stages: list = field(default_factory=list)  # [StageEntry]
    stop_reason: str | None = None
    error: str | None = None
    final_stage: str | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict) -> "Manifest":
        """From the JSON object of a manifest (any format; stage objects that are not
        objects are dropped)."""
        known, extra = _split(cls, d)
        stages = known.get("stages")
        known["stages"] = ([StageEntry.from_dict(s, i) for i, s in enumerate(stages) if isinstance(s, dict)]
                           if isinstance(stages, list) else [])
        if not isinstance(known.get("parameters"), dict):
            if "parameters" in known:
                extra["parameters"] = known["parameters"]
            known["parameters"] = {}
        return cls(**known, extra=extra)

    def to_dict(self) -> dict:
        out = {}
        for f in fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            out[f.name] = [s.to_dict() for s in v] if f.name == "stages" else v
        for k, v in self.extra.items():
            if k not in out or (k == "parameters" and not self.parameters):
                out[k] = v  # (a "parameters" that was not an object is kept as it was)
        return out

    @property
    def backend_name(self) -> str | None:
        b = self.backend
        return b.get("name") if isinstance(b, dict) else (b if isinstance(b, str) else None)

    def parameter_changes(self, new: dict, free=RESUME_FREE) -> list[tuple[str, Any, Any]]:
        """``(name, recorded, new)`` for every parameter that differs from the recorded
        ones, except those in ``free`` (sorted by name)."""
        old = {k: v for k, v in self.parameters.items() if k not in free}
        new = {k: v for k, v in new.items() if k not in free}
        return [(k, old.get(k), new.get(k)) for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]


#: Keys of ``summary.json`` besides the analyze fields of the final packing.
_SUMMARY_KEYS = ("jammed", "method", "backend", "final_stage", "target", "stages", "cycles",
                 "no_stable_packing", "target_reached", "stop_reason")


@dataclass
class Summary:
    """``summary.json``: ``record`` (the analyze fields of the final packing, its ``cell``,
    and any key this class does not know) at the top level, then ``jammed method backend
    final_stage target stages``, ``cycles`` (method III), ``no_stable_packing`` (method V),
    ``target_reached`` and ``stop_reason`` (method V). ``None`` optional keys are not
    written."""

    record: dict = field(default_factory=dict)
    jammed: bool | None = None
    method: str | None = None
    backend: str | None = None
    final_stage: str | None = None
    target: dict | None = None
    stages: list = field(default_factory=list)  # [dict]
    cycles: list | None = None
    no_stable_packing: bool | None = None
    target_reached: bool | None = None
    stop_reason: str | None = None

    @classmethod
    def from_dict(cls, d: dict) -> "Summary":
        known = {k: d[k] for k in _SUMMARY_KEYS if k in d}
        if not isinstance(known.get("stages"), list):
            known["stages"] = []
        return cls(record={k: v for k, v in d.items() if k not in _SUMMARY_KEYS}, **known)

    def to_dict(self) -> dict:
        out = dict(self.record)
        for k in ("jammed", "method", "backend", "final_stage", "target", "stages"):
            out[k] = getattr(self, k)
        for k in ("cycles", "no_stable_packing", "target_reached", "stop_reason"):
            v = getattr(self, k)
            if v is not None:
                out[k] = v
        return out

    def get(self, key: str, default=None):
        """A key of ``summary.json`` (a summary key or an analyze field)."""
        if key in _SUMMARY_KEYS:
            v = getattr(self, key)
            return default if v is None else v
        return self.record.get(key, default)

    def final_stage_record(self) -> dict | None:
        """The ``stages`` item of the final stage, if there is one."""
        return next((s for s in reversed(self.stages) if isinstance(s, dict) and s.get("name") == self.final_stage),
                    None)


# ------------------------------------------------------------------------------ the directory
class RunDirBusy(locks.DirBusy):
    """Another process is running this run directory (it holds ``run.lock``)."""


def _read_object(path: Path) -> dict:
    try:
        obj = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise InputError(path, f"unreadable JSON: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
    if not isinstance(obj, dict):
        raise InputError(path, "not a JSON object")
    return obj


def complete_on_disk(directory: str | os.PathLike) -> bool:
    """Whether a stage directory holds a completed stage: its ``result.json`` and the files
    it names (dumps, state) are there."""
    from jamanalysis.backends.base import StageResult

    d = Path(directory)
    try:
        res = StageResult.from_dict(json.loads((d / RESULT).read_text()))
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return False
    f = {**DEFAULT_FILES, **(res.files or {})}
    return all((d / f[k]).is_file() for k in ("atoms", "contacts", "state"))


class RunDir:
    """A run directory (it need not exist yet).

    Parameters
    ----------
    path
        The directory.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    # ---------------------------------------------------------------- paths
    @property
    def manifest_path(self) -> Path:
        return self.path / MANIFEST

    @property
    def summary_path(self) -> Path:
        return self.path / SUMMARY

    @property
    def events_path(self) -> Path:
        return self.path / EVENTS

    @property
    def lock_path(self) -> Path:
        return self.path / LOCK

    @property
    def log_path(self) -> Path:
        """``run.log``: the human log of a run started by a sweep."""
        return self.path / LOG

    @property
    def spec_path(self) -> Path:
        """``spec.json``: the worker's input (runs started by a sweep)."""
        return self.path / SPEC

    @property
    def final_dir(self) -> Path:
        return self.path / FINAL

    @property
    def final_atoms(self) -> Path:
        """``final/atoms.dump`` (it may not exist)."""
        return self.final_dir / "atoms.dump"

    @property
    def final_contacts(self) -> Path:
        """``final/contacts.dump`` (it may not exist)."""
        return self.final_dir / "contacts.dump"

    def exists(self) -> bool:
        """Whether this is a run directory (see :func:`is_run_dir`)."""
        return is_run_dir(self.path)

    # ---------------------------------------------------------------- JSON files
    def read_manifest(self) -> Manifest | None:
        """The manifest, or ``None`` when there is none.

        Raises
        ------
        InputError
            ``manifest.json`` exists but is not a readable JSON object.
        """
        if not self.manifest_path.exists():
            return None
        return Manifest.from_dict(_read_object(self.manifest_path))

    def read_summary(self) -> Summary | None:
        """The summary, or ``None`` when there is none.

        Raises
        ------
        InputError
            ``summary.json`` exists but is not a readable JSON object.
        """
        if not self.summary_path.exists():
            return None
        return Summary.from_dict(_read_object(self.summary_path))

    def write_manifest(self, manifest: Manifest, *, touch: bool = True) -> None:
        """Write ``manifest.json`` atomically (``touch``: set ``updated`` to now); a refused
        write raises :class:`~jamanalysis.errors.WriteError`, the previous file intact."""
        if touch:
            manifest.updated = now()
        with writing(self.manifest_path):
            atomic_write_text(self.manifest_path, dumps_json(manifest.to_dict()))

    def write_summary(self, summary: Summary) -> None:
        """Write ``summary.json`` atomically."""
        with writing(self.summary_path):
            atomic_write_text(self.summary_path, dumps_json(summary.to_dict()))

    @property
    def parameters(self) -> dict:
        """The recorded run parameters (:class:`~jamanalysis.runs.params.RunParams` field
        names to values; ``{}`` without a readable manifest)."""
        try:
            m = self.read_manifest()
        except InputError:
            return {}
        return as_run(m.parameters) if m is not None else {}

    def run_params(self):
        """The recorded parameters as a checked
        :class:`~jamanalysis.runs.params.RunParams`.

        Raises
        ------
        InputError
            No readable manifest, or parameters that do not validate.
        """
        from jamanalysis.runs.params import RunParams

        m = self.read_manifest()
        if m is None:
            raise InputError(self.path, f"no {MANIFEST}: the run's parameters are unknown")
        return RunParams.from_mapping(as_run(m.parameters), source=str(self.manifest_path))

    # ---------------------------------------------------------------- status
    def status(self) -> str:
        """One of :data:`STATUSES`, by the rule of the module notes."""
        has_manifest = self.manifest_path.is_file()
        has_summary = self.summary_path.is_file()
        if not has_manifest and not has_summary:
            return "absent"
        locked = self.locked()
        if locked:
            return "running"
        summary_ok = has_summary and _readable(self.summary_path)
        if not has_manifest:
            return "complete" if summary_ok else "partial"
        try:
            m = self.read_manifest()
        except InputError:
            return "partial"
        if m.status == "complete" and summary_ok:
            return "complete"
        if m.status == "failed":
            return "failed"
        if m.status == "running" and locked is None:
            return "running"  # no locks on this file system: trust the manifest
        return "partial"

    def locked(self) -> bool | None:
        """Whether a process holds ``run.lock`` (``None``: the file system cannot tell)."""
        return locks.held(self.lock_path)

    def holder(self) -> "locks.Holder | None":
        """The record of ``run.lock``: the process that holds it, or held it last and was
        killed (``None``: none, or no readable record)."""
        return locks.read_holder(self.lock_path)

    def lock(self, wait: float = 1.0):
        """Hold ``run.lock`` (exclusive, with this process's record) while the body runs;
        the directory must exist (see :mod:`jamanalysis.runs.locks`: the lock of a killed
        process is taken over).

        Raises
        ------
        RunDirBusy
            Another process holds it (after ``wait`` seconds of retries: a reader's
            :meth:`status` holds it shared for an instant); the message names it.
        """
        return locks.hold(self.lock_path, wait=wait, busy=RunDirBusy)

    # ---------------------------------------------------------------- stages
    def _entry(self, stage) -> StageEntry:
        if isinstance(stage, StageEntry):
            return stage
        if isinstance(stage, dict):
            return StageEntry.from_dict(stage)
        m = self.read_manifest()
        if m is None:
            raise InputError(self.path, f"no {MANIFEST}: no stages")
        try:
            return m.stages[int(stage)]
        except IndexError:
            raise InputError(self.manifest_path, f"no stage {stage} (the run has {len(m.stages)})") from None

    def stage_dir(self, stage: "int | StageEntry | dict") -> Path:
        """A stage's directory (``stage``: its index in the manifest, or its entry)."""
        return self.path / self._entry(stage).dirname

    def stage_files(self, stage: "int | StageEntry | dict") -> dict[str, Path]:
        """A stage's files by role (``atoms contacts log input state`` and any other the
        backend named); they may not exist."""
        e = self._entry(stage)
        d = self.path / e.dirname
        return {role: d / name for role, name in e.file_names().items()}

    def stage_file(self, stage: "int | StageEntry | dict", role: str) -> Path:
        """One file of a stage by role (``atoms``, ``contacts``, ``log``, ``input``, ``state``)."""
        files = self.stage_files(stage)
        if role not in files:
            raise KeyError(role)
        return files[role]

    def stage_log(self, stage: "int | StageEntry | dict") -> Path | None:
        """A stage's engine log: the ``log`` file of its entry, else the first of
        ``log.lammps log.liggghts log.txt`` in its directory; ``None`` if none exists."""
        e = self._entry(stage)
        named = self.stage_files(e)["log"]
        if named.is_file():
            return named
        d = self.path / e.dirname
        return next((d / n for n in LOG_NAMES if (d / n).is_file()), None)

    def stage_complete(self, stage: "int | StageEntry | dict") -> bool:
        """Whether the stage's entry says ``complete`` and its files are on disk
        (:func:`complete_on_disk`)."""
        e = self._entry(stage)
        return e.status == "complete" and complete_on_disk(self.path / e.dirname)

    def read_stage_result(self, stage: "int | StageEntry | dict") -> dict:
        """The stage's ``result.json`` (what its backend reported).

        Raises
        ------
        InputError
            Missing or unreadable.
        """
        return _read_object(self.stage_dir(stage) / RESULT)


def _readable(path: Path) -> bool:
    try:
        _read_object(path)
    except InputError:
        return False
    return True


def is_run_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a run directory: it holds ``manifest.json`` or ``summary.json``."""
    p = Path(path)
    return (p / MANIFEST).is_file() or (p / SUMMARY).is_file()


def find_runs(root: str | os.PathLike, depth: int = 4) -> list[Path]:
    """Run directories at or below ``root`` (``depth`` levels at most; hidden directories
    and the inside of a run directory are not searched), in sorted order."""
    root = Path(root)
    if is_run_dir(root):
        return [root]
    if depth <= 0:
        return []
    try:
        children = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return []
    out = []
    for c in children:
        out.extend(find_runs(c, depth - 1))
    return out
