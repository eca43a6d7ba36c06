"""Reading atom and contact dumps together: frames paired by timestep, streamed."""

from __future__ import annotations

import os
import sys
from typing import Iterator

from .contacts import Contacts, contacts_from_local, contacts_from_positions
from .errors import InputError
from .frame import Frame
from .io._lines import LineSource
from .io.dump import DumpReader, LocalDumpReader

__all__ = ["iter_frames", "parse_frame_selector"]


def parse_frame_selector(text: str):
    """'last', 'all' or an integer frame index (negative counts from the end)."""
    t = str(text).strip().lower()
    if t in ("last", "all"):
        return t
    try:
        return int(t)
    except ValueError:
        raise InputError("--frame", f"expected 'last', 'all' or a frame index, not {text!r}") from None


def iter_frames(atoms: str | os.PathLike, contacts: str | os.PathLike | None = None, *,
                frame="last", contact_columns: dict | None = None, radius: float | None = None,
                warn=None) -> Iterator[tuple[Frame, Contacts]]:
    """Yield (frame, contacts) for the selected frames of an atom dump.

    With a contact dump, each atom frame is paired with the contact frame of the same
    timestep (both files are streamed; contact frames in between are skipped unparsed).
    Without one, contacts are computed from positions.

    Parameters
    ----------
    warn
        Callable taking a message for frames that have no contact frame (default: stderr).
    """
    reader = DumpReader(atoms, radius=radius)
    if contacts is None:
        for f in reader.frames(frame):
            yield f, contacts_from_positions(f)
        return
    local = LocalDumpReader(contacts, columns=contact_columns)
    cpath = os.fspath(contacts)
    if frame != "all":
        f = reader.read(frame)
        lf = next(local.frames({f.timestep}), None)
        if lf is None:
            steps = local.timesteps()
            raise InputError(cpath, f"no frame at timestep {f.timestep} (the atom frame); contact dump has "
                             f"timesteps {_span(steps)}: atom and contact dumps share no timestep")
        yield f, contacts_from_local(f, lf)
        return
    warn = warn or (lambda m: print(f"jamanalyze: warning: {m}", file=sys.stderr))
    src = LineSource(cpath)
    blocks = local._headers(src)
    pending = None
    matched = 0
    skipped = []
    for f in reader.frames("all"):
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
            yield f, contacts_from_local(f, lf)
        else:
            skipped.append(f.timestep)
    blocks.close()
    src.close()
    if not matched:
        raise InputError(cpath, "atom and contact dumps share no timestep")
    if skipped:
        warn(f"{len(skipped)} atom frame(s) without a contact frame skipped (timesteps {_span(skipped)})")


def _span(steps) -> str:
    steps = list(steps)
    if len(steps) <= 4:
        return ", ".join(str(s) for s in steps)
    return f"{steps[0]}, {steps[1]}, ..., {steps[-1]}"
