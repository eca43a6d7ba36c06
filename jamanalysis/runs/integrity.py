"""What a resume may trust: the checksums of completed stages, and the checks of a run
directory before a resume writes anything.

When a stage completes, the runner records the SHA-256 of its atoms, contacts and state
files in the stage's manifest entry (``checksums``: role → ``"sha256:HEX"``). Before a
resume writes anything, :func:`plan_resume` checks every stage the resume would keep:

* its directory exists (a stage directory deleted by hand is refused, naming it);
* its ``result.json`` is readable, and its files are there;
* the files with a recorded checksum still have it (a damaged or replaced state file or
  dump is refused, naming the file);
* the completed stages come first: a completed stage after one that is not means an edited
  manifest (refused, naming the manifest).

A refusal is a :class:`DamagedRun` (an :class:`~jamanalysis.errors.InputError`, exit 2)
naming the file and the stage to redo; nothing has been written. One case is not refused
but rerun, as before checksums existed: the *last* completed stage with a file missing
from its directory (its rerun overwrites nothing another stage needs). Stages completed
before checksums were recorded have none: they are kept unchecked (and get checksums when
the resume records them).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from jamanalysis.errors import InputError

__all__ = ["CHECKED_ROLES", "DamagedRun", "file_checksum", "stage_checksums", "plan_resume"]

#: The files of a completed stage whose checksums are recorded: what a resume hands on
#: (the state) and what the analysis reads (the dumps).
CHECKED_ROLES = ("atoms", "contacts", "state")


class DamagedRun(InputError):
    """A run directory a resume cannot trust as it is. ``stage`` is the name of the stage
    to redo (it and every stage after it) to continue."""

    def __init__(self, source, message: str, stage: str):
        self.stage = stage
        super().__init__(source, message)


def file_checksum(path: str | os.PathLike) -> str:
    """``"sha256:HEX"`` of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


def stage_checksums(directory: str | os.PathLike, files: dict) -> dict:
    """The checksums of a completed stage's :data:`CHECKED_ROLES` files (``files``: role →
    file name in ``directory``)."""
    d = Path(directory)
    return {role: file_checksum(d / files[role]) for role in CHECKED_ROLES if role in files}


def _result_files(directory: Path, defaults: dict) -> dict | None:
    """The file names ``result.json`` gives by role, or ``None`` when it is missing.

    Raises
    ------
    InputError
        ``result.json`` exists but is not a readable result.
    """
    path = directory / "result.json"
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as e:
        raise InputError(path, f"unreadable: {e.strerror or e}") from None
    try:
        obj = json.loads(text)
    except ValueError as e:
        raise InputError(path, f"unreadable JSON: {str(e).splitlines()[0]}") from None
    if not isinstance(obj, dict):
        raise InputError(path, "not a JSON object")
    files = obj.get("files")
    return {**defaults, **({k: v for k, v in files.items() if isinstance(v, str)} if isinstance(files, dict) else {})}


def plan_resume(run_dir, manifest, redo: int | None = None) -> int:
    """How many leading stages a resume of ``run_dir`` keeps: the completed stages before
    the first one that is not (or before stage index ``redo``), each checked as the module
    notes say. Reads only.

    Parameters
    ----------
    run_dir
        The :class:`~jamanalysis.runs.rundir.RunDir`.
    manifest
        Its :class:`~jamanalysis.runs.rundir.Manifest`.
    redo
        The index of the first stage to run again (``None``: the first one not complete).

    Raises
    ------
    DamagedRun
        A stage to keep is missing, unreadable or damaged, or the manifest has a completed
        stage after one that is not.
    """
    from jamanalysis.runs.rundir import DEFAULT_FILES

    stages = manifest.stages
    end = len(stages) if redo is None else redo
    keep = 0
    while keep < end and stages[keep].status == "complete":
        keep += 1
    later = next((e for e in stages[keep + 1:end] if e.status == "complete"), None)
    if later is not None:
        first = stages[keep]
        raise DamagedRun(run_dir.manifest_path, f"stage {later.name} is complete but stage {first.name} before it "
                         f"is {first.status} (an edited manifest?)", first.name)
    for i in range(keep):
        e = stages[i]
        d = run_dir.path / e.dirname
        if not d.is_dir():
            raise DamagedRun(d, f"missing: the manifest says stage {e.name} is complete", e.name)
        try:
            files = _result_files(d, e.file_names() if e.files else DEFAULT_FILES)
        except InputError as err:
            raise DamagedRun(err.source, f"{err.message} (stage {e.name}, complete in the manifest)", e.name) from None
        missing = (["result.json"] if files is None else
                   [files[r] for r in CHECKED_ROLES if not (d / files[r]).is_file()])
        if missing:
            if i == keep - 1:
                return i  # the last completed stage: rerun it, as if interrupted at its end
            raise DamagedRun(d / missing[0], f"missing: stage {e.name} is complete in the manifest and the "
                             f"stages after it were run from it", e.name)
        for role, recorded in (e.checksums or {}).items():
            name = files.get(role)
            if not isinstance(name, str) or not isinstance(recorded, str):
                continue
            if file_checksum(d / name) != recorded:
                raise DamagedRun(d / name, f"damaged: its SHA-256 is not the one recorded when stage {e.name} "
                                 "completed", e.name)
    return keep
