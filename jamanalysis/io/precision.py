"""How finely a dump's numbers were written, and which contact decisions that leaves open.

Each frame records how many significant digits its coordinates and box bounds
were written with (:class:`DumpPrecision`), from a sample of its rows, so that the
contact decisions the rounding cannot make can be counted.

A dump written with ``%g`` (6 significant digits: the default float format of LAMMPS's
``dump custom`` and of LIGGGHTS) places every coordinate only within half a unit of its
last digit; a pair whose centre distance lies that close to R_i + R_j may touch or not.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..box import Box

__all__ = ["DumpPrecision"]


_NUMBER = re.compile(rb"[-+]?(\d*)(?:\.(\d*))?(?:[eE]([-+]?\d+))?")


def _written_digits(tokens) -> tuple[int | None, int | None]:
    """(significant digits, decimal exponent of the finest last digit) over number tokens
    as written; (None, None) when none says (only zeros, nan, inf)."""
    best = None
    finest = None
    for tok in tokens:
        m = _NUMBER.fullmatch(tok)
        if m is None:
            continue
        ip, fp, ex = m.group(1), m.group(2) or b"", m.group(3)
        digits = (ip + fp).lstrip(b"0")
        if not digits:
            continue  # zero: exact however it was written
        last = -len(fp) + (int(ex) if ex else 0)
        best = len(digits) if best is None else max(best, len(digits))
        finest = last if finest is None else min(finest, last)
    return best, finest


def _value_error(x, digits: int | None, finest: int | None) -> np.ndarray:
    """Bound on |written − exact| of values written with ``digits`` significant digits,
    none finer than 10**finest: half a unit of the last digit, 0.5·10**max(E − D + 1, F)
    with E the value's decimal exponent. Right for %.Dg and %.De formats (D digits
    wherever the point is) and for %.Pf ones (a fixed last place) alike."""
    x = np.abs(np.asarray(x, dtype=np.float64))
    if digits is None:
        return np.zeros_like(x)
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(x))
    place = e - digits + 1
    if finest is not None:
        place = np.maximum(place, finest)
    out = 0.5 * 10.0 ** place * (1 + 1e-9)  # (the exponent may be one low at a power of ten)
    out[x == 0] = 0.0 if finest is None else 0.5 * 10.0 ** finest
    return out


#: float64 arithmetic on the separations (a few ulp of the coordinates and cell), counted
#: in every band
_ARITH_ULPS = 32 * np.finfo(np.float64).eps


@dataclass(frozen=True)
class DumpPrecision:
    """How finely a frame's numbers were written, and what that leaves undecided.

    A dump written with ``%g`` (LAMMPS's and LIGGGHTS's default: 6 significant digits)
    places each coordinate only within half a unit of its last digit. A pair whose centre
    distance lies that close to R_i + R_j may touch or not: :meth:`pair_band` bounds the
    error of |r_ij| − (R_i + R_j) for a pair, from the digits of the coordinates, of the
    radii (the same float format) and of the box bounds (for pairs through a periodic image).

    Attributes
    ----------
    digits
        Significant digits of the coordinates, the longest mantissa in a sample of rows
        (start, middle and end of the frame); None when the sample has no non-zero number.
    finest
        Decimal exponent of the finest last digit in the sample (a fixed ``%.Pf`` format's
        −P); None as for ``digits``.
    box_digits
        Significant digits of the box bounds (17 from LAMMPS, 6 from LIGGGHTS).
    cell_error
        (3,) bound on the error of each cell vector a, b, c that the bounds' rounding makes.
    scaled
        Whether the coordinates were written scaled (``xs``, ``xsu``): their error then
        scales with the cell.
    radius_column
        ``"radius"``, ``"diameter"`` or None (a radius given, exact).
    """

    digits: int | None
    finest: int | None
    box_digits: int
    cell_error: np.ndarray
    scaled: bool = False
    radius_column: str | None = "radius"

    def _coordinate_error(self, x: np.ndarray) -> np.ndarray:
        return _value_error(x, self.digits, self.finest)

    def _radius_error(self, r: np.ndarray) -> np.ndarray:
        if self.radius_column == "radius":
            return self._coordinate_error(r)
        if self.radius_column == "diameter":
            return 0.5 * self._coordinate_error(2.0 * np.asarray(r))
        return np.zeros_like(np.asarray(r, dtype=np.float64))

    def pair_band(self, box: Box, xi: np.ndarray, xj: np.ndarray, ri: np.ndarray, rj: np.ndarray,
                  rij: np.ndarray) -> np.ndarray:
        """(M,) bound on the error of |r_ij| − (R_i + R_j) of pairs (positions ``xi``, ``xj``,
        radii ``ri``, ``rj``, minimum-image separation ``rij``) that the rounding of the
        written numbers makes. A pair with | |r_ij| − (R_i + R_j) | within it may touch in
        the exact numbers while it does not in the written ones, or the other way round."""
        h = box.h
        hinv = np.linalg.inv(h)
        if self.scaled:
            si, sj = xi @ hinv.T, xj @ hinv.T
            es = self._coordinate_error(si) + self._coordinate_error(sj)
            dx = np.abs(h)[None] @ es[..., None]
            pos = np.sqrt(np.einsum("ij,ij->i", dx[..., 0], dx[..., 0]))
            through = np.abs(rij @ hinv.T)  # r = h u: the cell's error enters as |u|
        else:
            ex = self._coordinate_error(xi) + self._coordinate_error(xj)
            pos = np.sqrt(np.einsum("ij,ij->i", ex, ex))
            through = np.abs(np.rint((xi - xj - rij) @ hinv.T))  # the image: r = x_i − x_j − h k
        cell = through @ self.cell_error
        rad = self._radius_error(ri) + self._radius_error(rj)
        scale = np.abs(xi).max(axis=1) + np.abs(xj).max(axis=1) + through @ box.lengths
        return (pos + cell + rad + _ARITH_ULPS * scale) * (1 + 1e-6)

    def max_band(self, box: Box, positions: np.ndarray, radii: np.ndarray, cutoff: float) -> float:
        """An upper bound of :meth:`pair_band` over the pairs closer than ``cutoff``."""
        if positions.shape[0] == 0:
            return 0.0
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        big = np.maximum(np.abs(lo), np.abs(hi))
        # image index of a pair: |k_d| <= the spread of the fractional coordinates + 1, the
        # spread bounded from the positions' bounding box (s = h^-1 (x - origin) is linear)
        hinv = np.linalg.inv(box.h)
        spread = np.abs(hinv) @ (hi - lo)
        kmax = np.ceil(spread + 1.0)
        s = np.abs(hinv) @ (big + np.abs(box.origin))  # bound of |s|
        if self.scaled:
            es = 2 * self._coordinate_error(np.maximum(s, 1.0))
            pos = float(np.linalg.norm(np.abs(box.h) @ es))
            kmax = np.minimum(kmax, cutoff / box.perpendicular_widths + 1.0)
        else:
            pos = float(np.linalg.norm(2 * self._coordinate_error(big)))
        rad = 2 * float(self._radius_error(np.array([np.max(radii)]))[0])
        scale = 2 * float(big.max()) + float(kmax @ box.lengths)
        return (pos + float(kmax @ self.cell_error) + rad + _ARITH_ULPS * scale) * (1 + 1e-6)

    def record(self, ambiguous: int | None) -> dict:
        """The record's ``precision`` field."""
        return {"digits": self.digits, "box_digits": self.box_digits, "ambiguous_pairs": ambiguous}


def _sample_rows(data, width: int = 1 << 13) -> list[bytes]:
    """Whole lines from three windows of the frame's text: its start, middle and end."""
    size = len(data)
    lines = []
    for start in sorted({0, max(0, size // 2 - width // 2), max(0, size - width)}):
        chunk = bytes(data[start:start + width])
        parts = chunk.split(b"\n")
        if start > 0:
            parts = parts[1:]  # the window starts inside a line
        if start + width < size:
            parts = parts[:-1]  # and ends inside one
        lines.extend(parts)
    return lines


def _frame_precision(data, header, columns: Sequence[str], scaled: bool,
                     radius_column: str | None) -> DumpPrecision:
    """The precision of a frame's coordinates (columns ``columns``) from a sample of rows."""
    idx = [header.columns.index(c) for c in columns]
    ncol = len(header.columns)
    tokens = []
    for line in _sample_rows(data):
        words = line.split()
        if len(words) == ncol:
            tokens.extend(words[k] for k in idx)
    digits, finest = _written_digits(tokens)
    return DumpPrecision(digits, finest, header.box_digits, header.cell_error, scaled, radius_column)
