"""Contact networks: from positions (minimum image along periodic dimensions, triclinic
cells) or from a local contact dump (rows that do not touch are dropped).

Both paths compute the separation r_ij = r_i − r_j from the frame's float64 positions, so
they find the same contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import transform
from .errors import InputError
from .frame import Frame
from .io.dump import LocalFrame

__all__ = ["Contacts", "contacts_from_positions", "contacts_from_local", "ghost_images"]


@dataclass
class Contacts:
    """Pairwise contacts of a frame.

    Attributes
    ----------
    i, j
        (M,) int64 row indices into the frame's arrays (not ids), i != j, each pair once.
    rij
        (M, 3) float64 minimum-image separation r_i − r_j.
    fn
        (M,) float64 signed normal force magnitude (repulsive positive, damping included),
        or ``None`` when the contacts come from positions.
    ft
        (M, 3) float64 tangential force on i from j, or ``None``.
    """

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    fn: np.ndarray | None = None
    ft: np.ndarray | None = None

    @property
    def n(self) -> int:
        """int: number of contacts."""
        return int(self.i.shape[0])

    @property
    def distance(self) -> np.ndarray:
        """(M,) float: centre distances |r_ij|."""
        return np.sqrt(np.einsum("ij,ij->i", self.rij, self.rij))

    @property
    def has_forces(self) -> bool:
        """bool: whether normal and tangential forces are known."""
        return self.fn is not None and self.ft is not None

    @property
    def forces(self) -> np.ndarray:
        """(M, 3) float: total force on i from j, F_n r̂_ij + F_t."""
        if not self.has_forces:
            raise ValueError("these contacts carry no forces")
        return self.rij * (self.fn / self.distance)[:, None] + self.ft

    @property
    def ft_magnitude(self) -> np.ndarray:
        """(M,) float: |F_t|."""
        if self.ft is None:
            raise ValueError("these contacts carry no forces")
        return np.sqrt(np.einsum("ij,ij->i", self.ft, self.ft))

    def counts(self, n: int) -> np.ndarray:
        """(n,) int: number of contacts of each particle (Z_i)."""
        return np.bincount(self.i, minlength=n) + np.bincount(self.j, minlength=n)

    def subset(self, keep: np.ndarray) -> "Contacts":
        """Contacts selected by a boolean mask."""
        return Contacts(self.i[keep], self.j[keep], self.rij[keep],
                        None if self.fn is None else self.fn[keep],
                        None if self.ft is None else self.ft[keep])


def ghost_images(s: np.ndarray, periodic: np.ndarray, margin: np.ndarray):
    """Periodic images of points within ``margin`` (fractional) of each periodic face.

    Parameters
    ----------
    s
        (N, 3) fractional coordinates wrapped into [0, 1) along periodic dimensions.
    periodic
        (3,) bool.
    margin
        (3,) fractional widths of the ghost shells.

    Returns
    -------
    src, shift
        Source row of every point (originals first, then ghosts) and its integer image
        shift (N_total, 3).
    """
    src = np.arange(s.shape[0])
    shift = np.zeros((s.shape[0], 3))
    pts = s
    for d in range(3):
        if not periodic[d]:
            continue
        m = margin[d]
        lo = pts[:, d] < m
        hi = pts[:, d] >= 1.0 - m
        add_src = np.concatenate([src[lo], src[hi]])
        add_shift = np.concatenate([shift[lo], shift[hi]])
        add_shift[: lo.sum(), d] += 1.0
        add_shift[lo.sum():, d] -= 1.0
        add_pts = np.concatenate([pts[lo], pts[hi]])
        add_pts[: lo.sum(), d] += 1.0
        add_pts[lo.sum():, d] -= 1.0
        src = np.concatenate([src, add_src])
        shift = np.concatenate([shift, add_shift])
        pts = np.concatenate([pts, add_pts])
    return src, shift


def contacts_from_positions(frame: Frame) -> Contacts:
    """All touching pairs (|r_ij| < R_i + R_j) of a frame, minimum image along periodic
    dimensions.

    Neighbour search: positions are wrapped, periodic images within the largest contact
    distance of each face are added as ghosts, and a k-d tree (scipy's ``cKDTree``, which
    handles only orthogonal periodic boxes itself) finds candidate pairs among originals
    and ghosts; each pair is kept once, with the separation computed in float64.
    """
    box = frame.box
    n = frame.n
    cutoff = 2.0 * float(frame.radii.max())
    widths = box.perpendicular_widths
    per = box.periodic
    if np.any(per & (widths < 2.0 * cutoff)):
        raise InputError(frame.source, f"cell too small for minimum-image contacts: a periodic width "
                         f"{widths[per].min():g} is below twice the largest contact distance {cutoff:g}",
                         f"timestep {frame.timestep}")
    s = box.to_fractional(frame.positions)
    s[:, per] -= np.floor(s[:, per])
    s[:, per] = np.where(s[:, per] >= 1.0, 0.0, s[:, per])  # guard rounding up to 1.0
    margin = np.where(per, cutoff / widths, 0.0)
    src, shift = ghost_images(s, per, margin)
    g_src, g_shift = src[n:], shift[n:]
    wrapped = box.to_cartesian(s)
    del s
    pts = np.concatenate([wrapped, wrapped[g_src] + transform(g_shift, box.h)])
    del wrapped
    from scipy.spatial import cKDTree  # imported here: the contact-dump path does not need it

    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(cutoff, output_type="ndarray")  # each with a < b
    del tree, pts
    if pairs.shape[0] == 0:
        e = np.zeros(0, dtype=np.int64)
        return Contacts(e, e.copy(), np.zeros((0, 3)))
    a, b = pairs[:, 0], pairs[:, 1]
    # originals come first, so a is the original whenever one of the two is. A pair with a
    # ghost appears twice (i with an image of j, j with an image of i): keep it once.
    ghost = b >= n
    sb = b.copy()
    sb[ghost] = g_src[b[ghost] - n]
    keep = (a < n) & (~ghost | (a < sb))
    i = a[keep].astype(np.int64)
    j = sb[keep].astype(np.int64)
    del pairs, a, b, sb, keep, ghost
    return _touching(frame, i, j)


def _touching(frame: Frame, i: np.ndarray, j: np.ndarray, fn=None, ft=None) -> Contacts:
    """Contacts among candidate pairs: |r_ij| < R_i + R_j (strict, as LAMMPS), with r_ij the
    float64 minimum image of the frame's positions (the same arithmetic for every path)."""
    rij = frame.box.minimum_image(frame.positions[i] - frame.positions[j])
    rs = frame.radii[i] + frame.radii[j]
    touch = np.einsum("ij,ij->i", rij, rij) < rs * rs
    if touch.all():
        return Contacts(i, j, rij, fn, ft)
    return Contacts(i[touch], j[touch], rij[touch], None if fn is None else fn[touch],
                    None if ft is None else ft[touch])


def contacts_from_local(frame: Frame, local: LocalFrame, *, check_distance: bool = True) -> Contacts:
    """Contacts listed in a local dump frame, with separations from the atom frame.

    Rows with |r_ij| ≥ R_i + R_j are dropped (``pair/local`` lists every neighbour within
    the force cutoff), as are repeated rows of the same pair. An unknown id is an error, and
    so is a ``dist`` column that disagrees with the positions (a sign of frames that do not
    belong together).
    """
    src, where = local.source, local.where
    if local.timestep != frame.timestep:
        raise InputError(src, f"contact frame timestep {local.timestep} does not match atom frame "
                         f"timestep {frame.timestep}", where)
    i = frame.index_of(local.id1, src, where)
    j = frame.index_of(local.id2, src, where)
    if np.any(i == j):
        raise InputError(src, f"contact of particle id {int(local.id1[i == j][0])} with itself", where)
    rij = frame.box.minimum_image(frame.positions[i] - frame.positions[j])
    d2 = np.einsum("ij,ij->i", rij, rij)
    d = np.sqrt(d2)
    rs = frame.radii[i] + frame.radii[j]
    if check_distance and local.dist is not None and d.size:
        bad = np.abs(d - local.dist) > 1e-6 * rs
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise InputError(src, f"contact distance {local.dist[k]:.6g} of ids {int(local.id1[k])}-{int(local.id2[k])} "
                             f"disagrees with the atom positions ({d[k]:.6g}): frames do not match", where)
    if check_distance and local.overlap is not None and d.size:
        # LIGGGHTS writes the dump's box bounds with %g (6 digits): a separation across the
        # periodic boundary carries that rounding, so the check allows for it
        tol = 1e-6 * rs + 1e-5 * float(np.max(frame.box.lengths))
        bad = np.abs((rs - d) - local.overlap) > tol
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise InputError(src, f"contact overlap {local.overlap[k]:.6g} of ids {int(local.id1[k])}-{int(local.id2[k])} "
                             f"disagrees with the atom positions ({rs[k] - d[k]:.6g}): frames do not match", where)
    touch = d2 < rs * rs  # the same test as the position path (and LAMMPS)
    # drop repeated rows of the same unordered pair (a sort finds whether there are any)
    key = np.minimum(i, j) * np.int64(frame.n) + np.maximum(i, j)
    sk = np.sort(key[touch])
    if sk.size and np.any(sk[1:] == sk[:-1]):
        first = np.zeros(key.shape[0], dtype=bool)
        _, idx = np.unique(np.where(touch, key, -1), return_index=True)
        first[idx] = True
        keep = touch & first
    else:
        keep = touch
    fn = None if local.fn is None else local.fn[keep]
    if fn is None and local.fn_vec is not None:
        # the signed normal force: the normal force on particle 1 projected on r_1 − r_2
        # (repulsive positive, as LAMMPS's pair/local ``force``)
        fn = np.einsum("ij,ij->i", local.fn_vec[keep], rij[keep]) / d[keep]
    ft = None if local.ft is None else local.ft[keep]
    return Contacts(i[keep].astype(np.int64), j[keep].astype(np.int64), rij[keep], fn, ft)
