"""Writers of small LAMMPS-format dumps for tests (independent of the package's readers)."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np


def fcc(ncell: int, a: float) -> np.ndarray:
    """fcc lattice positions in an ncell³ block of conventional cells of edge a."""
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array([[i, j, k] for i in range(ncell) for j in range(ncell) for k in range(ncell)])
    return ((g[:, None, :] + basis[None]).reshape(-1, 3)) * a


def bounds_lines(lo, hi, tilt=None):
    """The BOX BOUNDS header and lines LAMMPS writes for a (possibly tilted) box."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if tilt is None:
        return "", [[lo[d], hi[d]] for d in range(3)]
    xy, xz, yz = tilt
    xlo_b = lo[0] + min(0.0, xy, xz, xy + xz)
    xhi_b = hi[0] + max(0.0, xy, xz, xy + xz)
    ylo_b = lo[1] + min(0.0, yz)
    yhi_b = hi[1] + max(0.0, yz)
    return "xy xz yz ", [[xlo_b, xhi_b, xy], [ylo_b, yhi_b, xz], [lo[2], hi[2], yz]]


def atom_frame_text(timestep, lo, hi, columns, rows, tilt=None, boundary="pp pp pp", fmt="%.17g") -> str:
    head, lines = bounds_lines(lo, hi, tilt)
    out = [f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{len(rows)}\n",
           f"ITEM: BOX BOUNDS {head}{boundary}\n"]
    out += [" ".join("%.17g" % v for v in ln) + "\n" for ln in lines]
    out.append("ITEM: ATOMS " + " ".join(columns) + "\n")
    out += [" ".join((str(int(v)) if c in ("id", "type", "ix", "iy", "iz") else fmt % v)
                     for c, v in zip(columns, row)) + " \n" for row in rows]
    return "".join(out)


def local_frame_text(timestep, lo, hi, columns, rows, tilt=None, boundary="pp pp pp") -> str:
    head, lines = bounds_lines(lo, hi, tilt)
    out = [f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\n",
           f"ITEM: BOX BOUNDS {head}{boundary}\n"]
    out += [" ".join("%.17g" % v for v in ln) + "\n" for ln in lines]
    out.append("ITEM: ENTRIES " + " ".join(columns) + "\n")
    out += [" ".join("%.17g" % v for v in row) + "\n" for row in rows]
    return "".join(out)


def write(path, text: str) -> Path:
    path = Path(path)
    if path.suffix == ".gz":
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path
