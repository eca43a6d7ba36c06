"""Writers of LAMMPS-format dumps: one-frame atom dumps and local (per-contact) dumps, in
the bytes LAMMPS itself writes them, so that :mod:`jamanalysis.io.dump` (and LAMMPS's
own tools) read them like the engine's.

* atom dumps as ``dump custom ... id type radius mass x y z vx vy vz omegax omegay
  omegaz`` with ``dump_modify format float %.17g sort id`` writes them;
* local dumps as ``dump local`` with ``dump_modify format float %.17g`` writes them (two
  integer ids, then the values, each row ending in a space);
* ``dump custom`` frames of any columns (:func:`custom_dump_frame`, integers as such, floats
  as ``%.17g``), several frames to a file (:func:`write_custom_dump`);
* the box bounds as LAMMPS writes them (``%-1.16e``): a rectilinear cell as
  ``ITEM: BOX BOUNDS pp pp pp`` and its bounds, a triclinic one as LAMMPS's *bounding
  box* plus the tilts (``ITEM: BOX BOUNDS xy xz yz pp pp pp``), a general triclinic one
  as its edge vectors and origin (``ITEM: BOX BOUNDS abc origin pp pp pp``).

``%.17g`` and ``%-1.16e`` carry 17 significant digits: every double reads back exactly.
Files are written atomically (a temporary file and a rename): a reader never sees a
partial dump.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from .._util import atomic_write_text

__all__ = ["ATOM_COLUMNS", "box_bounds", "general_box_bounds", "write_atoms_dump", "write_local_dump",
           "custom_dump_frame", "write_custom_dump"]

#: The columns of :func:`write_atoms_dump`.
ATOM_COLUMNS = ("id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz")


def box_bounds(lo, hi, tilt=None, boundary: Sequence[str] = ("pp", "pp", "pp")) -> list[str]:
    """The ``ITEM: BOX BOUNDS`` lines of a cell with LAMMPS parameters ``lo`` = (xlo, ylo,
    zlo), ``hi`` = (xhi, yhi, zhi) and, for a triclinic cell, ``tilt`` = (xy, xz, yz)
    (``None``: rectilinear). A triclinic cell is written as its bounding box and the
    tilts, in the order of LAMMPS's ``Domain::set_global_box``."""
    flags = " ".join(boundary)
    if tilt is None:
        return [f"ITEM: BOX BOUNDS {flags}"] + ["%-1.16e %-1.16e" % (lo[k], hi[k]) for k in range(3)]
    xy, xz, yz = tilt
    xlo = min(lo[0], lo[0] + xy)
    xlo = min(xlo, xlo + xz)
    ylo = min(lo[1], lo[1] + yz)
    xhi = max(hi[0], hi[0] + xy)
    xhi = max(xhi, xhi + xz)
    yhi = max(hi[1], hi[1] + yz)
    return [f"ITEM: BOX BOUNDS xy xz yz {flags}",
            "%-1.16e %-1.16e %-1.16e" % (xlo, xhi, xy),
            "%-1.16e %-1.16e %-1.16e" % (ylo, yhi, xz),
            "%-1.16e %-1.16e %-1.16e" % (lo[2], hi[2], yz)]


def general_box_bounds(h, origin, boundary: Sequence[str] = ("pp", "pp", "pp")) -> list[str]:
    """The ``ITEM: BOX BOUNDS abc origin`` lines of a general triclinic cell (LAMMPS's
    format for a cell that is not upper triangular): per line an edge vector (a, b, c:
    the columns of ``h``) and one component of the ``origin``."""
    h = np.asarray(h, dtype=np.float64)
    return [f"ITEM: BOX BOUNDS abc origin {' '.join(boundary)}"] + [
        "%-1.16e %-1.16e %-1.16e %-1.16e" % (h[0, k], h[1, k], h[2, k], origin[k]) for k in range(3)]


def custom_dump_frame(*, timestep: int, bounds: Sequence[str], columns: Sequence[str],
                      values: Sequence[np.ndarray]) -> str:
    """One frame of a ``dump custom`` with any columns, as text.

    Parameters
    ----------
    timestep
        The frame's timestep.
    bounds
        The ``ITEM: BOX BOUNDS`` lines (:func:`box_bounds`, :func:`general_box_bounds`).
    columns
        The column names of the ``ITEM: ATOMS`` line.
    values
        One (N,) array per column, rows in the order to write: an integer array is
        written as integers, any other as ``%.17g`` (``nan`` for NaN).

    Returns
    -------
    str
        The frame's lines, each ending in a newline.
    """
    n = len(values[0]) if len(values) else 0
    cells = []
    for v in values:
        v = np.asarray(v)
        if v.dtype.kind in "iub":
            cells.append([str(int(a)) for a in v.tolist()])
        else:
            cells.append(["%.17g" % a for a in v.astype(np.float64).tolist()])
    lines = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(n)]
    lines += list(bounds)
    lines.append("ITEM: ATOMS " + " ".join(columns))
    lines += [" ".join(row) for row in zip(*cells)]
    return "\n".join(lines) + "\n"


def write_custom_dump(path: str | os.PathLike, frames, protect=()) -> Path:
    """Write the frames of :func:`custom_dump_frame` (texts, in order) as one dump file,
    atomically (``protect``: paths that must not be overwritten, as for
    :func:`jamanalysis._util.atomic_write_text`).

    Returns
    -------
    Path
        ``path``.
    """
    p = Path(path)
    atomic_write_text(p, "".join(frames), protect)
    return p


def write_atoms_dump(path: str | os.PathLike, *, timestep: int, lo, hi, tilt=None, ids, radii, masses,
                     positions, velocities, omegas, types=None) -> Path:
    """Write a one-frame atom dump of :data:`ATOM_COLUMNS`, rows sorted by id.

    Parameters
    ----------
    path
        The dump file (replaced atomically).
    timestep
        The frame's timestep.
    lo, hi, tilt
        The cell, as for :func:`box_bounds`.
    ids, types
        (N,) particle ids and types (``None``: all type 1).
    radii, masses
        (N,) radii and masses.
    positions, velocities, omegas
        (N, 3) positions, velocities and angular velocities.

    Returns
    -------
    Path
        ``path``.
    """
    ids = np.asarray(ids)
    x, v, om = positions, velocities, omegas
    order = np.argsort(ids, kind="stable")
    lines = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(len(ids))]
    lines += box_bounds(lo, hi, tilt)
    lines.append("ITEM: ATOMS " + " ".join(ATOM_COLUMNS))
    for i in order:
        vals = (radii[i], masses[i], x[i, 0], x[i, 1], x[i, 2], v[i, 0], v[i, 1], v[i, 2],
                om[i, 0], om[i, 1], om[i, 2])
        t = 1 if types is None else int(types[i])
        lines.append(f"{int(ids[i])} {t} " + " ".join("%.17g" % a for a in vals))
    p = Path(path)
    atomic_write_text(p, "\n".join(lines) + "\n")
    return p


def write_local_dump(path: str | os.PathLike, *, timestep: int, lo, hi, tilt=None, columns: Sequence[str],
                     ids1, ids2, values) -> Path:
    """Write a one-frame local dump: per row two integer ids, then ``values``.

    Parameters
    ----------
    path
        The dump file (replaced atomically).
    timestep
        The frame's timestep.
    lo, hi, tilt
        The cell, as for :func:`box_bounds`.
    columns
        The names of all columns (the two ids first), for the ``ITEM: ENTRIES`` line.
    ids1, ids2
        (M,) the two particle ids of each row.
    values
        (M, K) the other columns.

    Returns
    -------
    Path
        ``path``.
    """
    lines = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ENTRIES", str(len(ids1))]
    lines += box_bounds(lo, hi, tilt)
    lines.append("ITEM: ENTRIES " + " ".join(columns))
    for a, b, row in zip(ids1, ids2, values):
        lines.append(f"{int(a)} {int(b)} " + " ".join("%.17g" % c for c in row) + " ")
    p = Path(path)
    atomic_write_text(p, "\n".join(lines) + "\n")
    return p
