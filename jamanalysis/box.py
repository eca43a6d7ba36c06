"""Simulation cells: orthogonal or triclinic, with per-dimension boundary flags.

The cell is stored as a matrix ``h`` whose **columns** are the edge vectors a, b, c
(LAMMPS convention for a restricted triclinic box: a = (lx, 0, 0), b = (xy, ly, 0),
c = (xz, yz, lz)) and an ``origin`` (xlo, ylo, zlo). A position is x = origin + h @ s with
fractional (LAMMPS "scaled") coordinates s in [0, 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["Box", "transform"]


def transform(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Row vectors x (…, 3) mapped by the 3×3 matrix m: x @ m.T.

    Written with ``einsum`` rather than ``@``: for a 3×3 matrix BLAS gains nothing, and its
    worker threads, spinning on a loaded 2-core machine, made these products up to 50×
    slower (measured).
    """
    return np.einsum("ij,kj->ik", np.asarray(x, dtype=np.float64).reshape(-1, 3), m).reshape(np.shape(x))


@dataclass(frozen=True, eq=False)
class Box:
    """A periodic (or partly periodic) simulation cell.

    Parameters
    ----------
    h
        3×3 array, columns are the cell edge vectors.
    origin
        Lower corner of the cell.
    boundary
        LAMMPS boundary flags per dimension, e.g. ``("pp", "pp", "fm")``. A dimension is
        periodic when its flag is ``"pp"``.
    """

    h: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    boundary: tuple[str, str, str] = ("pp", "pp", "pp")

    def __eq__(self, other) -> bool:
        if not isinstance(other, Box):
            return NotImplemented
        return (self.boundary == other.boundary and np.array_equal(self.h, other.h)
                and np.array_equal(self.origin, other.origin))

    def __hash__(self) -> int:
        return hash((self.h.tobytes(), self.origin.tobytes(), self.boundary))

    def __post_init__(self):
        h = np.array(self.h, dtype=np.float64).reshape(3, 3)
        o = np.array(self.origin, dtype=np.float64).reshape(3)
        h.setflags(write=False)
        o.setflags(write=False)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "origin", o)
        object.__setattr__(self, "boundary", tuple(self.boundary))
        with np.errstate(all="ignore"):
            try:
                hinv = np.linalg.inv(h)
            except np.linalg.LinAlgError:
                hinv = np.full((3, 3), np.nan)
        hinv.setflags(write=False)
        object.__setattr__(self, "_hinv", hinv)

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_lammps(cls, lo, hi, tilt=(0.0, 0.0, 0.0), boundary=("pp", "pp", "pp")) -> "Box":
        """Box from LAMMPS parameters xlo..zhi and tilts (xy, xz, yz)."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        xy, xz, yz = (float(t) for t in tilt)
        lx, ly, lz = hi - lo
        h = np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])
        return cls(h=h, origin=lo, boundary=tuple(boundary))

    @classmethod
    def from_lammps_bounding(cls, bounds, tilt=None, boundary=("pp", "pp", "pp")) -> "Box":
        """Box from the ``ITEM: BOX BOUNDS`` lines of a dump.

        For a triclinic box the dump gives the *bounding box* (xlo_bound, xhi_bound, ...)
        and the tilts; LAMMPS's cell is recovered by removing the tilt extents.
        """
        b = np.asarray(bounds, dtype=np.float64).reshape(3, 2)
        if tilt is None:
            return cls.from_lammps(b[:, 0], b[:, 1], boundary=boundary)
        xy, xz, yz = (float(t) for t in tilt)
        xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
        xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
        ylo = b[1, 0] - min(0.0, yz)
        yhi = b[1, 1] - max(0.0, yz)
        return cls.from_lammps([xlo, ylo, b[2, 0]], [xhi, yhi, b[2, 1]], (xy, xz, yz), boundary)

    @classmethod
    def from_cell(cls, cell, origin=(0.0, 0.0, 0.0), pbc=(True, True, True)) -> "Box":
        """Box from a cell whose **rows** are the edge vectors (ase / MDAnalysis convention)."""
        flags = tuple("pp" if p else "ff" for p in np.broadcast_to(pbc, 3))
        return cls(h=np.asarray(cell, dtype=np.float64).T, origin=origin, boundary=flags)

    # --- properties -------------------------------------------------------------------
    @property
    def periodic(self) -> np.ndarray:
        """bool (3,): which dimensions are periodic."""
        return np.array([b == "pp" for b in self.boundary])

    @property
    def volume(self) -> float:
        """float: cell volume det(h)."""
        with np.errstate(all="ignore"):
            return float(np.linalg.det(self.h))

    @property
    def cell(self) -> np.ndarray:
        """(3, 3) float: edge vectors as rows (ase convention)."""
        return self.h.T.copy()

    @property
    def lengths(self) -> np.ndarray:
        """(3,) float: |a|, |b|, |c|."""
        return np.linalg.norm(self.h, axis=0)

    @property
    def tilts(self) -> np.ndarray:
        """(3,) float: LAMMPS tilt factors xy, xz, yz."""
        return np.array([self.h[0, 1], self.h[0, 2], self.h[1, 2]])

    @property
    def is_triclinic(self) -> bool:
        """bool: whether any off-diagonal element of h is non-zero."""
        return bool(np.any(self.h[np.triu_indices(3, 1)] != 0) or np.any(self.h[np.tril_indices(3, -1)] != 0))

    @property
    def angles(self) -> np.ndarray:
        """(3,) float: cell angles alpha (b,c), beta (a,c), gamma (a,b) in degrees."""
        a, b, c = self.h.T
        def ang(u, v):
            return np.degrees(np.arccos(np.clip(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1)))
        return np.array([ang(b, c), ang(a, c), ang(a, b)])

    @property
    def perpendicular_widths(self) -> np.ndarray:
        """(3,) float: distance between opposite faces, per cell direction."""
        return 1.0 / np.linalg.norm(self._hinv, axis=1)

    @property
    def dimensions(self) -> np.ndarray:
        """(6,) float: [lx, ly, lz, alpha, beta, gamma] (MDAnalysis convention)."""
        return np.concatenate([self.lengths, self.angles])

    # --- coordinate transforms ----------------------------------------------------------
    def to_fractional(self, x: np.ndarray) -> np.ndarray:
        """Fractional coordinates s = h⁻¹ (x − origin)."""
        return transform(np.asarray(x, dtype=np.float64) - self.origin, self._hinv)

    def to_cartesian(self, s: np.ndarray) -> np.ndarray:
        """Cartesian coordinates x = origin + h s."""
        return transform(s, self.h) + self.origin

    def lattice_shift(self, dr: np.ndarray) -> np.ndarray:
        """Integer image counts n (as floats) such that dr − h n is the minimum image.

        The minimum image is the shortest of dr's images under the lattice of the periodic
        dimensions: n is 0 along the others. Accepts (3,) or (M, 3); see :meth:`minimum_image`.
        """
        return self._images(dr)[0]

    def minimum_image(self, dr: np.ndarray) -> np.ndarray:
        """Minimum-image separation vectors along periodic dimensions only.

        Exact in any cell, however tilted: the shortest image of each vector under the
        lattice of the periodic dimensions (a tie, a vector exactly halfway between two
        images, goes to either). Non-periodic dimensions are never shifted.

        The lattice vector is subtracted from the Cartesian difference (rather than
        transforming back from fractional coordinates) so that small separations keep
        their full float64 precision.
        """
        return self._images(dr)[1]

    def _images(self, dr) -> tuple[np.ndarray, np.ndarray]:
        """(n, dr − h n) of :meth:`lattice_shift` and :meth:`minimum_image`."""
        dr = np.array(dr, dtype=np.float64)
        shape = dr.shape
        dr = dr.reshape(-1, 3)
        per = self.periodic
        s = transform(dr, self._hinv)
        n = np.rint(s)
        n[:, ~per] = 0.0
        out = dr  # a copy already
        rows = np.flatnonzero(n.any(axis=1))  # only pairs that cross a face need a shift
        orig = out[rows]  # kept for the search below
        if rows.size:
            out[rows] -= transform(n[rows], self.h)
        # Rounding s gives the minimum image of every vector v = dr − h n no longer than half
        # a lower bound w of the lattice's shortest vector: then |v − L| ≥ |L| − |v| ≥ |v| for
        # every lattice vector L ≠ 0. Only the longer ones are searched (none where rounding
        # is exact for any vector: mutually orthogonal edges).
        w = self._shortest_bound
        if 0.0 < w < np.inf and out.shape[0]:
            far = np.flatnonzero(np.einsum("ij,ij->i", out, out) > 0.25 * w * w * (1.0 - 1e-9))
            if far.size:
                start = out[far]  # the Cartesian difference of each far row, as given
                if rows.size:
                    where = np.minimum(np.searchsorted(rows, far), rows.size - 1)
                    shifted = rows[where] == far
                    start[shifted] = orig[where[shifted]]
                n[far] += self._closest_shift(out[far])
                out[far] = start - transform(n[far], self.h)
        return n.reshape(shape), out.reshape(shape)

    @cached_property
    def _shortest_bound(self) -> float:
        """A lower bound of the length of the shortest lattice vector of the periodic
        dimensions (the bound under which rounding is exact), 0 where there are none or the
        cell is degenerate, infinity where the edges are mutually orthogonal (rounding each
        fractional coordinate is then exact for any vector).

        A lattice vector L = Σ m_k b_k ≠ 0 of any basis b has some m_k ≠ 0, and
        |L| ≥ |m_k| w_k ≥ w_k, w_k the basis's width k: the larger of the smallest widths of
        the cell and of its reduced basis is a bound (the reduced one is the better in a
        strongly tilted cell, 2.53 against 1.79 in one a stress-controlled run ended in)."""
        per = self.periodic
        if not per.any() or not np.all(np.isfinite(self._hinv)):
            return 0.0
        g = self.h.T @ self.h
        if np.all(g[~np.eye(3, dtype=bool)] == 0.0):
            return np.inf
        return max(float(np.min(self.perpendicular_widths[per])), float(np.min(self._reduced_basis[3])))

    @cached_property
    def _reduced_basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A reduced basis of the lattice of the periodic dimensions: (U, B, B⁺, widths).

        B = h_p U (3×p, h_p the p periodic columns of h, U an integer unimodular p×p
        matrix: B spans the same lattice), made nearly orthogonal by repeatedly shortening
        each vector by the nearest integer multiple of another while that shortens it; B⁺ is
        its pseudo-inverse (p×3; coordinates in the plane or space B spans) and ``widths``
        the distances between its faces within that span, 1 / |row k of B⁺|.
        """
        per = np.flatnonzero(self.periodic)
        hp = self.h[:, per]
        p = per.size
        u = np.eye(p)
        b = hp.copy()
        for _ in range(100 * p):  # every change shortens a vector, so this ends; 100p is ample
            changed = False
            for i in range(p):
                for j in range(p):
                    if i == j:
                        continue
                    q = np.rint(b[:, i] @ b[:, j] / (b[:, j] @ b[:, j]))
                    if q == 0.0 or not np.isfinite(q):
                        continue
                    new = b[:, i] - q * b[:, j]
                    if new @ new < (b[:, i] @ b[:, i]) * (1.0 - 1e-12):
                        b[:, i] = new
                        u[:, i] -= q * u[:, j]
                        changed = True
            if not changed:
                break
        b = hp @ u
        bp = np.linalg.pinv(b)
        widths = 1.0 / np.linalg.norm(bp, axis=1)
        for a in (u, b, bp, widths):
            a.setflags(write=False)
        return u, b, bp, widths

    def _closest_shift(self, v: np.ndarray) -> np.ndarray:
        """Integer shifts m (M, 3), 0 along non-periodic dimensions, such that v − h m is
        the shortest image of each row of v (v already reduced by rounding).

        The search is exhaustive within a proven bound, so it is exact for any cell. In the
        reduced basis B (see ``_reduced_basis``), with coordinates c = B⁺ v, v₁ = v − B rint(c)
        and c₁ = c − rint(c): a shorter image x = v₁ − B m has |x| ≤ |v₁|, and its coordinate
        k is c₁_k − m_k, at most |x| / w_k in magnitude (w_k the reduced cell's width k), so
        |m_k| ≤ |c₁_k| + |v₁| / w_k. Every m within that box is tried. Since |c₁_k| ≤ ½,
        |v₁| ≤ ½ Σ|b_k|; a reduced basis is nearly orthogonal, so the box is a few shifts
        wide (3 per dimension, 27 in all, in a cell whose reduced edges are about equal;
        the bound holds, and is used, whatever the shape).
        """
        u, b, bp, widths = self._reduced_basis
        p = widths.size
        c = np.einsum("ij,kj->ik", v, bp)
        m0 = np.rint(c)
        v1 = v - np.einsum("ij,kj->ik", m0, b)
        # beyond ½ Σ|b_k| only through lost precision (absurdly long input): not searched
        r = min(float(np.sqrt(np.max(np.einsum("ij,ij->i", v1, v1)))),
                0.5 * float(np.linalg.norm(b, axis=0).sum()))
        reach = np.max(np.abs(c - m0), axis=0) + r / widths
        k = np.floor(reach * (1.0 + 1e-9) + 1e-9).astype(np.int64)
        axes = [np.concatenate([[0], np.arange(-kk, kk + 1)[np.arange(-kk, kk + 1) != 0]]) for kk in k]
        offs = np.array(np.meshgrid(*axes, indexing="ij"), dtype=np.float64).reshape(p, -1).T  # 0 first
        lat = np.einsum("ij,kj->ik", offs, b)
        best = np.empty(v.shape[0], dtype=np.int64)
        step = max(1, (1 << 20) // lat.shape[0])
        for a in range(0, v.shape[0], step):
            d = v1[a:a + step, None, :] - lat[None]
            best[a:a + step] = np.argmin(np.einsum("ijk,ijk->ij", d, d), axis=1)  # first: no shift on ties
        out = np.zeros((v.shape[0], 3))
        out[:, self.periodic] = np.einsum("ij,kj->ik", m0 + offs[best], u)
        return out

    def wrap(self, x: np.ndarray) -> np.ndarray:
        """Positions wrapped into the cell along periodic dimensions."""
        x = np.asarray(x, dtype=np.float64)
        s = self.to_fractional(x)
        n = np.floor(s)
        n[:, ~self.periodic] = 0.0
        return x - transform(n, self.h)
