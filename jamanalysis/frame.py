"""A frame: one snapshot of a packing (positions, radii, cell, optional dynamics)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .box import Box, transform
from .errors import InputError

__all__ = ["Frame"]


@dataclass
class Frame:
    """One snapshot of spheres in a cell. All arrays are float64 (ids int64), ordered alike.

    Attributes
    ----------
    timestep
        Engine timestep of the snapshot.
    box
        The cell.
    ids
        (N,) int64 particle ids, unique.
    positions
        (N, 3) float64 Cartesian positions (wrapped or not; analyses use minimum images).
    radii
        (N,) float64 radii.
    masses, velocities, omegas, types, images
        Optional per-particle data (``None`` when the source does not have them).
    source
        Where the frame came from (file name), for messages.
    extra
        Other per-particle columns of the source, by name (e.g. ``c_contact``).
    """

    timestep: int
    box: Box
    ids: np.ndarray
    positions: np.ndarray
    radii: np.ndarray
    masses: np.ndarray | None = None
    velocities: np.ndarray | None = None
    omegas: np.ndarray | None = None
    types: np.ndarray | None = None
    images: np.ndarray | None = None
    source: str | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """int: number of particles."""
        return int(self.ids.shape[0])

    @property
    def diameters(self) -> np.ndarray:
        """(N,) float: particle diameters."""
        return 2.0 * self.radii

    @property
    def unwrapped_positions(self) -> np.ndarray:
        """(N, 3) float: positions with image flags applied (as given when there are none)."""
        if self.images is None:
            return self.positions
        return self.positions + transform(self.images, self.box.h)

    def validate(self) -> "Frame":
        """Check the physical sanity of the frame; raise :class:`InputError` if broken."""
        where = f"timestep {self.timestep}"
        src = self.source
        if self.box.volume <= 0 or not np.isfinite(self.box.volume):
            raise InputError(src, f"cell volume is {self.box.volume:g}; it must be positive", where)
        if self.n == 0:
            raise InputError(src, "frame has no particles", where)
        order = np.argsort(self.ids, kind="stable")
        sid = self.ids[order]
        dup = np.flatnonzero(sid[1:] == sid[:-1])
        if dup.size:
            raise InputError(src, f"duplicated particle id {int(sid[dup[0]])}", where)
        self._order = order
        for name in ("positions", "radii", "masses", "velocities", "omegas"):
            a = getattr(self, name)
            if a is not None and not np.all(np.isfinite(a)):
                bad = int(self.ids[np.flatnonzero(~np.isfinite(a.reshape(self.n, -1)).all(axis=1))[0]])
                raise InputError(src, f"non-finite value (NaN or inf) in {name}, particle id {bad}", where)
        if np.any(self.radii <= 0):
            bad = int(self.ids[np.flatnonzero(self.radii <= 0)[0]])
            raise InputError(src, f"radius must be positive (particle id {bad})", where)
        if self.masses is not None and np.any(self.masses <= 0):
            bad = int(self.ids[np.flatnonzero(self.masses <= 0)[0]])
            raise InputError(src, f"mass must be positive (particle id {bad})", where)
        return self

    def index_of(self, ids: np.ndarray, source=None, where=None) -> np.ndarray:
        """Row indices of the given particle ids; :class:`InputError` for an unknown id."""
        ids = np.asarray(ids, dtype=np.int64)
        lo, hi = int(self.ids.min()), int(self.ids.max())
        if ids.size and hi - lo < 4 * self.n + 1024:
            # dense ids (the usual 1..N): a lookup table
            table = np.full(hi - lo + 1, -1, dtype=np.int64)
            table[self.ids - lo] = np.arange(self.n)
            inside = (ids >= lo) & (ids <= hi)
            out = np.full(ids.shape[0], -1, dtype=np.int64)
            out[inside] = table[ids[inside] - lo]
            bad = out < 0
            if bad.any():
                raise InputError(source, f"contact names unknown particle id {int(ids[bad][0])}", where)
            return out
        order = getattr(self, "_order", None)
        if order is None or order.shape[0] != self.n:
            order = np.argsort(self.ids, kind="stable")
        sorted_ids = self.ids[order]
        pos = np.searchsorted(sorted_ids, ids)
        pos = np.minimum(pos, sorted_ids.shape[0] - 1)
        ok = sorted_ids[pos] == ids
        if not np.all(ok):
            bad = int(np.asarray(ids)[~ok][0])
            raise InputError(source, f"contact names unknown particle id {bad}", where)
        return order[pos]

    def masses_or_default(self) -> np.ndarray:
        """(N,) float: masses, or m = d³ (unit density such that d = 1 has m = 1) if absent."""
        if self.masses is not None:
            return self.masses
        return self.diameters ** 3
