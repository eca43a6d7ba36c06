"""Contact networks: from positions (minimum image along periodic dimensions, triclinic
cells) or from a local contact dump (rows that do not touch are dropped).

Both paths compute the separation r_ij = r_i − r_j from the frame's float64 positions, so
they find the same contacts.

Each pair is listed once, through its minimum image. In a periodic cell thinner than twice
the largest contact distance (:func:`thin_cell`) two particles may touch through two images
at once, or a particle its own image; such further contacts are not listed, and
:attr:`Contacts.extra_images` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._cores import native_kernels
from .box import Box, transform
from .errors import InputError
from .frame import Frame
from .io.dump import DumpPrecision, LocalFrame

__all__ = ["Contacts", "contacts_from_positions", "contacts_from_local", "ghost_images", "thin_cell"]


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
    extra_images
        Contacts through a further periodic image that the list leaves out: a second
        (third, ...) image of a listed pair, or a particle's own image. Possible only in a
        cell thinner than twice the largest contact distance (:func:`thin_cell`), 0 in any
        other; ``None`` where not known (contacts built elsewhere, a contact dump of a thin
        cell without distances).
    precision
        How far the written numbers decide the contacts, when built with a
        :class:`~jamanalysis.io.dump.DumpPrecision`: ``digits`` and ``box_digits`` as written,
        ``ambiguous_pairs`` the pairs with | |r_ij| − (R_i + R_j) | within the rounding's
        band (they may touch in the exact numbers and not in the written ones, or the other
        way round); ``None`` otherwise.
    """

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    fn: np.ndarray | None = None
    ft: np.ndarray | None = None
    extra_images: int | None = None
    precision: dict | None = None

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
        shift (N_total, 3): every image whose coordinate along a periodic dimension d lies
        in [−margin_d, 1 + margin_d), shifts by more than one cell included where the
        margin exceeds a cell.
    """
    src = np.arange(s.shape[0])
    shift = np.zeros((s.shape[0], 3))
    pts = s
    for d in range(3):
        if not periodic[d]:
            continue
        m = margin[d]
        add_src, add_shift, add_pts = [src], [shift], [pts]
        for k in range(1, int(np.ceil(m)) + 1):
            # image +k of a point at s is inside when s + k < 1 + m, image -k when s - k >= -m
            for sign, sel in ((1.0, pts[:, d] < 1.0 + m - k), (-1.0, pts[:, d] >= k - m)):
                add_src.append(src[sel])
                sh = shift[sel].copy()
                sh[:, d] += sign * k
                add_shift.append(sh)
                p = pts[sel].copy()
                p[:, d] += sign * k
                add_pts.append(p)
        src = np.concatenate(add_src)
        shift = np.concatenate(add_shift)
        pts = np.concatenate(add_pts)
    return src, shift


def thin_cell(box: Box, radii: np.ndarray) -> tuple[float, float] | None:
    """Whether a cell is too thin for one image per pair.

    Returns (w, d_max), the smallest perpendicular width of the periodic dimensions and the
    largest contact distance 2 max(R), when w < 2 d_max: two particles may then touch
    through two periodic images at once (two images of one particle are a lattice vector,
    at least w, apart), or a particle its own image when w < d_max. None otherwise (and
    without periodic dimensions or particles).
    """
    per = box.periodic
    radii = np.asarray(radii)
    if not per.any() or radii.size == 0:
        return None
    w = float(np.min(box.perpendicular_widths[per]))
    d_max = 2.0 * float(np.max(radii))
    return (w, d_max) if w < 2.0 * d_max else None


def _empty(precision: DumpPrecision | None) -> Contacts:
    e = np.zeros(0, dtype=np.int64)
    return Contacts(e, e.copy(), np.zeros((0, 3)), extra_images=0,
                    precision=None if precision is None else precision.record(0))


def _ambiguous(frame: Frame, i, j, rij, d, rs, precision: DumpPrecision, band_max: float) -> int:
    """How many of the pairs (i, j) (separations ``rij``, lengths ``d``, contact distances
    ``rs``) lie within the rounding band of contact: | d − rs | <= band of the pair."""
    near = np.flatnonzero(np.abs(d - rs) <= band_max)
    if near.size == 0:
        return 0
    ii, jj = i[near], j[near]
    band = precision.pair_band(frame.box, frame.positions[ii], frame.positions[jj], frame.radii[ii],
                               frame.radii[jj], rij[near])
    return int(np.count_nonzero(np.abs(d[near] - rs[near]) <= band))


def contacts_from_positions(frame: Frame, *, precision: DumpPrecision | None = None,
                            search: str = "auto") -> Contacts:
    """All touching pairs (|r_ij| < R_i + R_j) of a frame, minimum image along periodic
    dimensions.

    With ``precision`` (the digits the frame was written with), the pairs that the rounding
    cannot decide are counted too (:attr:`Contacts.precision`): the search then reaches
    the largest rounding band beyond contact.

    Neighbour search (``search="auto"``): cell lists in fractional coordinates, compiled
    (:func:`_cell_list_touching`), wherever the compiled kernels were built and the cell
    holds at least three search cells along each periodic dimension; otherwise
    (``search="kdtree"`` forces it) positions are wrapped, periodic images within the largest contact
    distance of each face are added as ghosts, and a k-d tree (scipy's ``cKDTree``, which
    handles only orthogonal periodic boxes itself) finds candidate pairs among originals
    and ghosts; each pair is kept once, with the separation computed in float64. In a cell
    thinner than twice the largest contact distance (:func:`thin_cell`) every touching
    image is found: a pair is listed once, through its minimum image, and the further
    images are counted in :attr:`Contacts.extra_images`.
    """
    box = frame.box
    n = frame.n
    if n == 0:
        return _empty(precision)
    cutoff = 2.0 * float(frame.radii.max())
    band_max = 0.0
    if precision is not None:
        band_max = precision.max_band(box, frame.positions, frame.radii, cutoff)
        cutoff += band_max
    widths = box.perpendicular_widths
    per = box.periodic
    thin = thin_cell(box, frame.radii) is not None
    s = box.to_fractional(frame.positions)
    wrap = np.floor(s[:, per])
    s[:, per] -= wrap
    over = s[:, per] >= 1.0  # guard rounding up to 1.0
    s[:, per] = np.where(over, 0.0, s[:, per])
    wrap += over
    if not thin and search != "kdtree":
        c = _cell_list_touching(frame, s, wrap, cutoff, precision, band_max)
        if c is not None:
            return c
    margin = np.where(per, cutoff / widths, 0.0)
    src, shift = ghost_images(s, per, margin)
    g_src, g_shift = src[n:], shift[n:]
    wrapped = box.to_cartesian(s)
    del s
    pts = np.concatenate([wrapped, wrapped[g_src] + transform(g_shift, box.h)])
    del wrapped
    # The k-d tree path: thin cells and installs without the compiled kernels. Imported
    # here (0.45 s), as the other paths do not need it. A numba cell list was tried first
    # (0.37-0.49 s against the tree's 0.42-0.60 s on the 409,600-particle frame, but 0.6 s
    # to import numba and 0.5 s to load its cached kernel); the C kernel of
    # _cell_list_touching takes 0.10-0.14 s and imports in microseconds.
    from scipy.spatial import cKDTree

    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(cutoff, output_type="ndarray")  # each with a < b
    del tree, pts
    if pairs.shape[0] == 0:
        return _empty(precision)
    a, b = pairs[:, 0], pairs[:, 1]
    # originals come first, so a is the original whenever one of the two is. A pair with a
    # ghost appears twice (i with an image of j, j with an image of i): keep it once.
    ghost = b >= n
    sb = b.copy()
    sb[ghost] = g_src[b[ghost] - n]
    if thin:
        w = np.zeros((n, 3))
        w[:, per] = wrap
        return _thin_cell_touching(frame, a, b, sb, ghost, g_shift, w, precision, band_max)
    keep = (a < n) & (~ghost | (a < sb))
    i = a[keep].astype(np.int64)
    j = sb[keep].astype(np.int64)
    del pairs, a, b, sb, keep, ghost
    c = _touching(frame, i, j, precision=precision, band_max=band_max)
    c.extra_images = 0  # two images of a particle are at least 2 cutoffs apart: one can touch
    return c


def _cells(box: Box, s: np.ndarray, cutoff: float, n: int):
    """Search cells per dimension (each at least ``cutoff`` wide across), the fractional
    range they cover, or None when a periodic dimension holds fewer than three."""
    if not cutoff > 0.0:  # point particles: no cell size (the k-d tree finds no contact)
        return None
    widths = box.perpendicular_widths
    per = box.periodic
    lo = np.zeros(3)
    span = np.ones(3)
    for d in range(3):
        if not per[d]:  # the particles' own extent; unwrapped
            lo[d] = float(s[:, d].min())
            span[d] = max(float(s[:, d].max()) - lo[d], 1e-300)
    extent = span * widths
    nc = np.maximum(np.floor(extent / cutoff), 1.0)
    if np.any(nc[per] < 3):
        return None
    # no more cells than ~2 per particle: larger cells are still correct, only slower
    over = float(np.prod(nc)) / max(2.0 * n, 27.0)
    if over > 1.0:
        nc = np.maximum(np.floor(nc / over ** (1.0 / 3.0)), np.where(per, 3.0, 1.0))
    return nc.astype(np.int64), lo, span


def _cell_list_touching(frame: Frame, s: np.ndarray, wrap: np.ndarray, cutoff: float,
                        precision: DumpPrecision | None, band_max: float) -> Contacts | None:
    """Contacts by the compiled cell-list search (each pair once, i < j, through the image
    the cells found it, which is the minimum image in a cell at least three search cells
    across). The separations are r_i − r_j − h k from the positions as read, k the integer
    image counts, as :meth:`Box.minimum_image` computes them. None when the kernels are
    missing or the cell too thin for them."""
    mod = native_kernels()
    if mod is None:
        return None
    n = frame.n
    box = frame.box
    cells = _cells(box, s, cutoff, n)
    if cells is None:
        return None
    nc, lo, span = cells
    pos = np.ascontiguousarray(frame.positions, dtype=np.float64)
    radii = np.ascontiguousarray(frame.radii, dtype=np.float64)
    w = np.zeros((n, 3))
    w[:, box.periodic] = wrap
    args = (pos, np.ascontiguousarray(s), w, radii, np.ascontiguousarray(box.h),
            box.periodic.astype(np.int32), nc, lo, span, float(band_max))
    from ._cores import spare_cores

    threads = min(spare_cores(), 8) if n >= 20000 else 1
    cap = 4 * n + 1024
    while True:
        i = np.empty(cap, dtype=np.int64)
        j = np.empty(cap, dtype=np.int64)
        d = np.empty((cap, 3))
        found = mod.pairs(*args, i, j, d, threads)
        if found <= cap:
            break
        cap = found
    if found == 0:
        return _empty(precision)
    i, j, d = i[:found], j[:found], d[:found]
    rs = radii[i] + radii[j]
    d2 = np.einsum("ij,ij->i", d, d)
    touch = d2 < rs * rs
    rec = None
    if precision is not None:
        rec = precision.record(_ambiguous(frame, i, j, d, np.sqrt(d2), rs, precision, band_max))
    if not touch.all():
        i, j, d = i[touch], j[touch], d[touch]
    c = Contacts(i, j, d, precision=rec)
    c.extra_images = 0  # two images of a particle are at least 3 cutoffs apart: one can touch
    return c


def _thin_cell_touching(frame: Frame, a, b, sb, ghost, g_shift, wrap, precision=None, band_max=0.0) -> Contacts:
    """Contacts among the k-d tree's candidates in a thin cell, where a pair may touch
    through several images (each a candidate of its own) and a particle its own image.

    Each candidate's image is known: the stored positions were moved by −h·wrap into the
    cell and the ghost by h·shift, so candidate (i, image of j) is r_i − r_j − h k with
    k = wrap_i − wrap_j + shift. The pairs touching through any image are listed once, by
    :func:`_touching` (minimum image, the closest, so touching whenever any image does).
    """
    n = frame.n
    keep = (a < n) & (~ghost | (a <= sb))  # a == sb: a particle and its own image
    a, b, sb, ghost = a[keep], b[keep], sb[keep], ghost[keep]
    k = wrap[a] - wrap[sb]
    k[ghost] += g_shift[b[ghost] - n]
    d = frame.positions[a] - frame.positions[sb] - transform(k, frame.box.h)
    rs = frame.radii[a] + frame.radii[sb]
    touch = np.einsum("ij,ij->i", d, d) < rs * rs
    ambiguous = None
    if precision is not None:  # each image a pair of its own: the band counts it through its k
        ambiguous = _ambiguous(frame, a, sb, d, np.sqrt(np.einsum("ij,ij->i", d, d)), rs, precision, band_max)
    # a particle touching its image at +L also touches the one at −L: found from both ends
    n_self = int(np.count_nonzero(touch & (a == sb))) // 2
    pair = touch & (a != sb)
    key = a[pair].astype(np.int64) * np.int64(n) + sb[pair]
    _, first, count = np.unique(key, return_index=True, return_counts=True)
    first = np.sort(first)
    c = _touching(frame, a[pair][first].astype(np.int64), sb[pair][first].astype(np.int64))
    c.extra_images = int(np.sum(count - 1)) + n_self
    if precision is not None:
        c.precision = precision.record(ambiguous)
    return c


def _touching(frame: Frame, i: np.ndarray, j: np.ndarray, fn=None, ft=None, precision=None,
              band_max: float = 0.0) -> Contacts:
    """Contacts among candidate pairs: |r_ij| < R_i + R_j (strict, as LAMMPS), with r_ij the
    float64 minimum image of the frame's positions (the same arithmetic for every path);
    with ``precision``, the candidates within the rounding band of contact counted."""
    rij = frame.box.minimum_image(frame.positions[i] - frame.positions[j])
    rs = frame.radii[i] + frame.radii[j]
    d2 = np.einsum("ij,ij->i", rij, rij)
    touch = d2 < rs * rs
    rec = None
    if precision is not None:
        rec = precision.record(_ambiguous(frame, i, j, rij, np.sqrt(d2), rs, precision, band_max))
    if touch.all():
        return Contacts(i, j, rij, fn, ft, precision=rec)
    return Contacts(i[touch], j[touch], rij[touch], None if fn is None else fn[touch],
                    None if ft is None else ft[touch], precision=rec)


def contacts_from_local(frame: Frame, local: LocalFrame, *, check_distance: bool = True,
                        precision: DumpPrecision | None = None) -> Contacts:
    """Contacts listed in a local dump frame, with separations from the atom frame.

    Rows with |r_ij| ≥ R_i + R_j are dropped (``pair/local`` lists every neighbour within
    the force cutoff), as are repeated rows of the same pair. An unknown id is an error, and
    so is a ``dist`` column that disagrees with the positions (a sign of frames that do not
    belong together).

    In a cell thinner than twice the largest contact distance (:func:`thin_cell`) a row may
    list a pair through a further image than its minimum one, or a particle and its own
    image: such rows (told apart by their distance, when the dump has ``dist`` or the
    overlap) are left out of the list, as the position path leaves them out, and counted in
    :attr:`Contacts.extra_images` when touching.

    With ``precision`` (the digits the atom frame was written with), the listed rows that
    the rounding of the positions cannot decide are counted (:attr:`Contacts.precision`).
    """
    src, where = local.source, local.where
    if local.timestep != frame.timestep:
        raise InputError(src, f"contact frame timestep {local.timestep} does not match atom frame "
                         f"timestep {frame.timestep}", where)
    if frame.n == 0:
        if local.n:
            raise InputError(src, f"contact names unknown particle id {int(local.id1[0])} "
                             "(the atom frame has no atoms)", where)
        return _empty(precision)
    i = frame.index_of(local.id1, src, where)
    j = frame.index_of(local.id2, src, where)
    thin = thin_cell(frame.box, frame.radii) is not None
    same = i == j
    if np.any(same) and not thin:
        raise InputError(src, f"contact of particle id {int(local.id1[same][0])} with itself", where)
    rij = frame.box.minimum_image(frame.positions[i] - frame.positions[j])
    d2 = np.einsum("ij,ij->i", rij, rij)
    d = np.sqrt(d2)
    rs = frame.radii[i] + frame.radii[j]
    # LIGGGHTS writes the dump's box bounds with %g (6 digits): a separation across the
    # periodic boundary carries that rounding, so the overlap check allows for it
    tol_overlap = 1e-6 * rs + 1e-5 * float(np.max(frame.box.lengths)) if d.size else rs
    other = same.copy()  # rows through a further image, or of a particle and its own image
    extra = 0
    if thin:
        listed = tol = None
        if local.dist is not None:
            listed, tol = local.dist, 1e-6 * rs
        elif local.overlap is not None:
            listed, tol = rs - local.overlap, tol_overlap
        extra = None
        if listed is not None and check_distance and d.size:
            idx = np.flatnonzero(same | (np.abs(d - listed) > tol))
            if idx.size:
                dimg = _other_image_distance(frame.box, rij[idx], listed[idx], tol[idx])
                hit = np.abs(dimg - listed[idx]) <= tol[idx]
                other[idx] = hit
                extra = int(np.count_nonzero(hit & (dimg < rs[idx])))
            else:
                extra = 0
    if precision is not None and d.size:  # positions written with few digits: their rounding allowed for
        slack = precision.max_band(frame.box, frame.positions, frame.radii, 2.0 * float(frame.radii.max()))
    else:
        slack = 0.0
    if check_distance and local.dist is not None and d.size:
        bad = (np.abs(d - local.dist) > np.maximum(1e-6 * rs, slack)) & ~other
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise InputError(src, f"contact distance {local.dist[k]:.6g} of ids {int(local.id1[k])}-{int(local.id2[k])} "
                             f"disagrees with the atom positions ({d[k]:.6g}): frames do not match", where)
    if check_distance and local.overlap is not None and d.size:
        bad = (np.abs((rs - d) - local.overlap) > tol_overlap + slack) & ~other
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise InputError(src, f"contact overlap {local.overlap[k]:.6g} of ids {int(local.id1[k])}-{int(local.id2[k])} "
                             f"disagrees with the atom positions ({rs[k] - d[k]:.6g}): frames do not match", where)
    touch = (d2 < rs * rs) & ~other  # the same test as the position path (and LAMMPS)
    rec = None
    if precision is not None:
        band_max = slack
        if other.any():
            rows = np.flatnonzero(~other)
            amb = _ambiguous(frame, i[rows], j[rows], rij[rows], d[rows], rs[rows], precision, band_max)
        else:
            amb = _ambiguous(frame, i, j, rij, d, rs, precision, band_max)
        rec = precision.record(amb)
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
    return Contacts(i[keep].astype(np.int64), j[keep].astype(np.int64), rij[keep], fn, ft, extra, rec)


def _other_image_distance(box: Box, v: np.ndarray, want: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """For each minimum-image separation v (M, 3), the length of its image v − h m, m ≠ 0
    along periodic dimensions, that comes closest to ``want`` (M,).

    Every image no longer than R = max(want + tol) is tried, so every image that matches
    ``want`` within ``tol`` is: for such an image x, m = s(v) − s(x) in fractional
    coordinates, and |s_k(y)| ≤ |y| / w_k (w_k the perpendicular width), so
    |m_k| ≤ (|v| + R) / w_k."""
    per = box.periodic
    v = np.asarray(v, dtype=np.float64)
    reach = float(np.max(want + tol)) * (1.0 + 1e-9)
    vmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v))))
    w = box.perpendicular_widths
    kmax = np.where(per, np.floor((vmax + reach) / w * (1.0 + 1e-9)), 0.0).astype(np.int64)
    grid = np.array(np.meshgrid(*[np.arange(-k, k + 1) for k in kmax], indexing="ij"),
                    dtype=np.float64).reshape(3, -1).T
    grid = grid[np.any(grid != 0, axis=1)]
    out = np.full(v.shape[0], np.inf)
    if grid.shape[0] == 0:
        return out
    lat = transform(grid, box.h)
    step = max(1, (1 << 20) // lat.shape[0])
    for a in range(0, v.shape[0], step):
        x = v[a:a + step, None, :] - lat[None]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", x, x))
        best = np.argmin(np.abs(dist - want[a:a + step, None]), axis=1)
        out[a:a + step] = dist[np.arange(dist.shape[0]), best]
    return out
