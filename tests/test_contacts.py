"""Contact networks from positions and from local contact dumps.

Expectations are independent of the code under test: lattices with known coordination,
pairs across a face placed by hand, and an O(N^2) brute-force search over all periodic
images (numpy) on random triclinic cells.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from jamanalysis.box import Box
from jamanalysis.contacts import (Contacts, contacts_from_local, contacts_from_positions, ghost_images,
                                  thin_cell)
from jamanalysis.errors import InputError
from jamanalysis.frame import Frame
from jamanalysis.io.dump import LocalFrame

# conventional cubic cells: basis in fractions of the edge, nearest-neighbour distance / edge,
# coordination number
LATTICES = {
    "sc": (np.array([[0.0, 0.0, 0.0]]), 1.0, 6),
    "bcc": (np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]]), np.sqrt(3.0) / 2, 8),
    "fcc": (np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]], float), np.sqrt(0.5), 12),
}
NCELL = 4


def _lattice(kind: str, ncell: int = NCELL):
    """Positions of an ncell^3 block with nearest-neighbour distance 1, and the edge."""
    basis, nn, z = LATTICES[kind]
    a = 1.0 / nn
    g = np.array([[i, j, k] for i in range(ncell) for j in range(ncell) for k in range(ncell)], float)
    return ((g[:, None, :] + basis[None]).reshape(-1, 3)) * a, a


def _rotation(seed=5):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q if np.linalg.det(q) > 0 else -q


def _crystal_frame(kind, cell, diameter, boundary=("pp", "pp", "pp"), seed=0):
    """A lattice in an equivalent periodic cell; ids shuffled."""
    x, a = _lattice(kind)
    L = NCELL * a
    x = x + 0.1 * a  # off the faces
    origin = np.zeros(3)
    h = np.diag([L, L, L])
    if cell == "tilted":  # b and c tilted by whole crystal lattice vectors
        h[0, 1], h[0, 2], h[1, 2] = a, -a, 2 * a
    elif cell == "origin":
        origin = np.array([-3.7, 12.25, 0.5])
        x = x + origin
    box = Box(h=h, origin=origin, boundary=boundary)
    if cell == "rotated":  # a general (not restricted) triclinic cell
        q = _rotation()
        h[0, 1] = a
        box = Box(h=q @ h, boundary=boundary)
        x = x @ q.T
    x = box.wrap(x)
    n = len(x)
    ids = np.random.default_rng(seed).permutation(n) + 1
    return Frame(timestep=0, box=box, ids=ids, positions=x, radii=np.full(n, 0.5 * diameter))


@pytest.mark.parametrize("kind", sorted(LATTICES))
@pytest.mark.parametrize("cell", ["orthogonal", "tilted", "rotated", "origin"])
@pytest.mark.parametrize("scale,touching", [(1 + 1e-6, True), (1 - 1e-6, False)])
def test_lattice_coordination(kind, cell, scale, touching):
    z = LATTICES[kind][2]
    f = _crystal_frame(kind, cell, diameter=scale)
    c = contacts_from_positions(f)
    if touching:
        assert_array_equal(c.counts(f.n), np.full(f.n, z))
        assert c.n == z * f.n // 2
        assert_allclose(c.distance, 1.0, rtol=1e-12, atol=0)
    else:
        assert c.n == 0
    assert np.all(c.i != c.j)


@pytest.mark.parametrize("boundary", [("pp", "pp", "fm"), ("fm", "pp", "pp"), ("pp", "ff", "fs"),
                                      ("fm", "fm", "fm")])
def test_simple_cubic_with_fixed_faces_loses_the_contacts_across_them(boundary):
    # each non-periodic dimension takes one neighbour from particles in its first and last layer
    f = _crystal_frame("sc", "orthogonal", 1 + 1e-6, boundary=boundary)
    layer = np.rint(f.positions - 0.1).astype(int)  # lattice indices 0..NCELL-1
    lost = np.zeros(f.n, int)
    for d, flag in enumerate(boundary):
        if flag != "pp":
            lost += (layer[:, d] == 0) | (layer[:, d] == NCELL - 1)
    assert_array_equal(contacts_from_positions(f).counts(f.n), 6 - lost)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("periodic", [True, False])
def test_pair_across_a_face(axis, periodic):
    # L = 10; particle 1 at 0.1, particle 2 at L - 0.3 along the axis: through the face they
    # are 0.4 apart (< 0.5 = R1 + R2), r_1 - r_2 = 0.1 - (10 - 0.3) + 10 = +0.4
    boundary = ["pp", "pp", "pp"]
    if not periodic:
        boundary[axis] = "fm"
    x = np.full((2, 3), 5.0)
    x[0, axis], x[1, axis] = 0.1, 9.7
    f = Frame(0, Box.from_lammps([0, 0, 0], [10, 10, 10], boundary=tuple(boundary)), np.array([1, 2]), x,
              np.array([0.25, 0.25]))
    c = contacts_from_positions(f)
    if not periodic:
        assert c.n == 0
        return
    assert c.n == 1 and (c.i[0], c.j[0]) == (0, 1)
    want = np.zeros(3)
    want[axis] = 0.4
    assert_allclose(c.rij[0], want, rtol=0, atol=1e-12)


def test_pair_across_a_corner_of_a_tilted_cell():
    # L = 6, xy = 2.5: particle 2 sits at r_1 - (0.3, 0.2, 0.1) + a + b + c.
    box = Box.from_lammps([0, 0, 0], [6, 6, 6], (2.5, 0.0, 0.0))
    r1 = np.array([0.2, 0.3, 0.2])
    r2 = r1 - [0.3, 0.2, 0.1] + [6 + 2.5 + 0, 0 + 6 + 0, 6]
    f = Frame(0, box, np.array([1, 2]), box.wrap(np.array([r1, r2])), np.array([0.2, 0.2]))
    c = contacts_from_positions(f)
    assert c.n == 1
    assert_allclose(c.rij[0], [0.3, 0.2, 0.1], rtol=0, atol=1e-12)
    assert_allclose(c.distance, [np.sqrt(0.14)], rtol=1e-12, atol=0)


def test_touching_is_strict():
    # |r_ij| == R_i + R_j is not a contact (as LAMMPS: rsq < radsum^2); 1e-12 less is
    x = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 1.0], [1.0, 1.0, 2.0 - 1e-12]])
    f = Frame(0, Box.from_lammps([0, 0, 0], [10, 10, 10]), np.array([1, 2, 3]), x, np.full(3, 0.5))
    c = contacts_from_positions(f)
    assert [(int(a), int(b)) for a, b in zip(c.i, c.j)] == [(0, 2)]


def _shortest_images(box: Box, dr: np.ndarray) -> np.ndarray:
    """For each separation, the shortest of its 5^3 images along periodic dimensions."""
    ranges = [np.arange(-2, 3) if p else np.array([0]) for p in box.periodic]
    grid = np.array(np.meshgrid(*ranges, indexing="ij")).reshape(3, -1).T
    cand = np.asarray(dr, float).reshape(-1, 3)[:, None, :] + (grid @ box.h.T)[None]
    k = np.argmin(np.einsum("pkd,pkd->pk", cand, cand), axis=1)
    return cand[np.arange(cand.shape[0]), k]


def _brute_force(box: Box, x: np.ndarray, r: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """{(i, j): r_i - r_j} over i < j for every touching pair, from all N(N-1)/2 pairs."""
    ii, jj = np.triu_indices(len(x), 1)
    best = _shortest_images(box, x[ii] - x[jj])
    touch = np.einsum("pd,pd->p", best, best) < (r[ii] + r[jj]) ** 2
    return {(int(a), int(b)): v for a, b, v in zip(ii[touch], jj[touch], best[touch])}


def _as_dict(c: Contacts) -> dict[tuple[int, int], np.ndarray]:
    out = {}
    for a, b, v in zip(c.i.tolist(), c.j.tolist(), c.rij):
        key = (min(a, b), max(a, b))
        assert key not in out, f"pair {key} listed twice"
        out[key] = v if a < b else -v
    return out


def _random_frame(seed, boundary, n=160):
    rng = np.random.default_rng(seed)
    L = rng.uniform(4.5, 6.0, 3)
    tilt = rng.uniform(-0.45, 0.45, 3) * L[[0, 0, 1]]
    lo = rng.uniform(-5, 5, 3)
    box = Box.from_lammps(lo, lo + L, tilt, boundary)
    radii = rng.uniform(0.3, 0.6, n)
    assert box.perpendicular_widths.min() >= 4 * radii.max()  # minimum image is unique
    s = rng.random((n, 3))
    # along fixed dimensions particles may sit a little outside the cell
    s[:, ~box.periodic] = rng.uniform(-0.1, 1.1, (n, int((~box.periodic).sum())))
    return Frame(timestep=3, box=box, ids=rng.permutation(n) + 100, positions=box.to_cartesian(s), radii=radii)


BOUNDARIES = [("pp", "pp", "pp"), ("pp", "pp", "fm"), ("fm", "pp", "pp"), ("pp", "ff", "ff")]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_positions_agree_with_brute_force_in_random_triclinic_cells(seed, boundary):
    f = _random_frame(seed, boundary)
    want = _brute_force(f.box, f.positions, f.radii)
    got = _as_dict(contacts_from_positions(f))
    assert len(want) > 50  # a meaningful sample, with pairs through the faces
    assert sum(not np.allclose(f.positions[i] - f.positions[j], v) for (i, j), v in want.items()) >= 5
    assert got.keys() == want.keys()
    for key, v in want.items():
        assert_allclose(got[key], v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_contacts_do_not_depend_on_which_image_is_stored(boundary):
    f = _random_frame(7, boundary)
    shift = np.random.default_rng(8).integers(-3, 4, (f.n, 3)) * f.box.periodic
    moved = Frame(f.timestep, f.box, f.ids, f.positions + shift @ f.box.h.T, f.radii)
    a, b = _as_dict(contacts_from_positions(f)), _as_dict(contacts_from_positions(moved))
    assert a.keys() == b.keys() and len(a) > 50
    for key in a:
        assert_allclose(b[key], a[key], rtol=0, atol=1e-11)


def test_cell_thinner_than_twice_the_contact_distance_is_analysed():
    # width 3.1 < 2 x 1.6 (the largest contact distance 2 R_max): a pair could touch
    # through two images; these two (0.7 and 3.1 - 0.7 = 2.4 apart) touch through one
    x = np.array([[0.5, 0.5, 0.5], [1.2, 0.5, 0.5]])
    f = Frame(9, Box.from_lammps([0, 0, 0], [3.1, 10, 10]), np.array([1, 2]), x, np.array([0.8, 0.2]),
              source="small.dump")
    assert thin_cell(f.box, f.radii) == pytest.approx((3.1, 1.6), rel=1e-15)
    c = contacts_from_positions(f)
    assert c.n == 1 and c.extra_images == 0
    assert_allclose(c.rij, [[-0.7, 0.0, 0.0]], rtol=0, atol=1e-15)
    # a narrow fixed dimension is not a thin cell
    f.box = Box.from_lammps([0, 0, 0], [3.1, 10, 10], boundary=("fm", "pp", "pp"))
    assert thin_cell(f.box, f.radii) is None
    c = contacts_from_positions(f)
    assert c.n == 1 and c.extra_images == 0
    assert thin_cell(Box.from_lammps([0, 0, 0], [3.2, 10, 10]), f.radii) is None


def test_pair_touching_through_two_images_is_listed_once():
    # L = 1.5 along x, R = 0.5: 0.7 apart one way, 0.8 the other, both < 1
    x = np.array([[0.2, 5.0, 5.0], [0.9, 5.0, 5.0]])
    f = Frame(0, Box.from_lammps([0, 0, 0], [1.5, 10, 10]), np.array([1, 2]), x, np.full(2, 0.5))
    c = contacts_from_positions(f)
    assert c.n == 1 and (c.i[0], c.j[0]) == (0, 1) and c.extra_images == 1
    assert_allclose(c.rij, [[-0.7, 0.0, 0.0]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("length,images", [(0.9, 1), (0.45, 2), (1.0, 0)])
def test_particle_touching_its_own_image(length, images):
    # d = 1: images at +-L, +-2L, ... closer than 1 touch (one contact per +-L pair)
    f = Frame(0, Box.from_lammps([0, 0, 0], [length, 10, 10]), np.array([1]), np.array([[0.1, 5, 5]]),
              np.array([0.5]))
    c = contacts_from_positions(f)
    assert c.n == 0 and c.extra_images == images


def test_no_contacts_gives_empty_arrays():
    f = Frame(0, Box.from_lammps([0, 0, 0], [10, 10, 10]), np.array([1, 2]),
              np.array([[1.0, 1, 1], [5.0, 5, 5]]), np.array([0.5, 0.5]))
    c = contacts_from_positions(f)
    assert c.n == 0 and c.i.dtype == np.int64 and c.j.dtype == np.int64 and c.rij.shape == (0, 3)
    assert not c.has_forces
    assert_array_equal(c.counts(2), [0, 0])


def test_ghost_images_of_points_near_faces():
    s = np.array([[0.05, 0.5, 0.95], [0.5, 0.5, 0.5]])
    src, shift = ghost_images(s, np.array([True, True, True]), np.full(3, 0.1))
    # point 0 is near the low x face (+1) and the high z face (-1): 3 images; point 1 none
    assert_array_equal(src[:2], [0, 1])
    assert sorted(map(tuple, shift[2:])) == [(0.0, 0.0, -1.0), (1.0, 0.0, -1.0), (1.0, 0.0, 0.0)]
    assert_array_equal(src[2:], [0, 0, 0])
    src, shift = ghost_images(s, np.array([True, True, False]), np.full(3, 0.1))
    assert_array_equal(src, [0, 1, 0])
    assert_array_equal(shift[2], [1.0, 0.0, 0.0])


def test_ghost_images_of_a_margin_wider_than_the_cell():
    # margin 1.3 along x: images of s_x = 0.2 at 0.2 + k in [-1.3, 2.3) are k = -1, 1, 2;
    # of s_x = 0.8: k = -2, -1, 1
    s = np.array([[0.2, 0.5, 0.5], [0.8, 0.5, 0.5]])
    src, shift = ghost_images(s, np.array([True, False, False]), np.array([1.3, 0.0, 0.0]))
    got = sorted((int(a), float(k)) for a, k in zip(src[2:], shift[2:, 0]))
    assert got == [(0, -1.0), (0, 1.0), (0, 2.0), (1, -2.0), (1, -1.0), (1, 1.0)]
    x = s[src, 0] + shift[:, 0]
    assert np.all((x >= -1.3) & (x < 2.3))


# --------------------------------------------------------------------------- from a local dump
def _local(frame: Frame, rows, *, dist=True, timestep=None, fn=None, ft=None, fn_vec=None, overlap=None):
    """A LocalFrame listing pairs (rows of row indices) by id, with their true distances."""
    rows = np.asarray(rows, dtype=np.int64).reshape(-1, 2)
    d = None
    if dist:
        d = np.linalg.norm(_shortest_images(frame.box, frame.positions[rows[:, 0]] - frame.positions[rows[:, 1]]),
                           axis=1)
    return LocalFrame(frame.timestep if timestep is None else timestep, frame.box,
                      frame.ids[rows[:, 0]], frame.ids[rows[:, 1]], d, fn, ft, "c.dump", "frame 0",
                      fn_vec, overlap)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_local_dump_and_positions_find_the_same_contacts(boundary):
    # a pair/local-like listing: every pair within a cutoff larger than contact, shuffled,
    # in either order, some listed twice
    f = _random_frame(11, boundary)
    rng = np.random.default_rng(12)
    ii, jj = np.triu_indices(f.n, 1)
    d = np.linalg.norm(_shortest_images(f.box, f.positions[ii] - f.positions[jj]), axis=1)
    near = d < 1.3 * (f.radii[ii] + f.radii[jj])
    rows = np.column_stack([ii[near], jj[near]])
    swap = rng.random(len(rows)) < 0.5
    rows[swap] = rows[swap][:, ::-1]
    rows = np.concatenate([rows, rows[rng.choice(len(rows), 10, replace=False)]])
    rows = rows[rng.permutation(len(rows))]
    local = _local(f, rows)
    from_local = _as_dict(contacts_from_local(f, local))
    from_pos = _as_dict(contacts_from_positions(f))
    assert len(rows) > len(from_pos) > 50  # non-touching rows were listed and dropped
    assert from_local.keys() == from_pos.keys()
    for key in from_pos:
        assert_allclose(from_local[key], from_pos[key], rtol=0, atol=1e-12)


def _pair_frame():
    # r_1 - r_2 = (-0.8, 0, 0), R_1 + R_2 = 1; particle 3 far away
    x = np.array([[1.0, 1.0, 1.0], [1.8, 1.0, 1.0], [5.0, 5.0, 5.0]])
    return Frame(7, Box.from_lammps([0, 0, 0], [10, 10, 10]), np.array([10, 20, 30]), x, np.full(3, 0.5))


def test_local_repeated_rows_are_kept_once_in_their_first_order():
    f = _pair_frame()
    c = contacts_from_local(f, _local(f, [[1, 0], [0, 1], [1, 0], [0, 2]]))
    assert c.n == 1 and (c.i[0], c.j[0]) == (1, 0)
    assert_allclose(c.rij[0], [0.8, 0.0, 0.0], rtol=0, atol=1e-15)


def test_local_signed_normal_force_and_tangential_force():
    f = _pair_frame()
    ft = np.array([[0.0, 0.5, 0.0], [0.0, 0.0, 7.0]])
    c = contacts_from_local(f, _local(f, [[0, 1], [0, 2]], fn=np.array([3.0, 0.0]), ft=ft))
    assert c.has_forces and c.n == 1
    assert_array_equal(c.fn, [3.0])
    assert_allclose(c.ft_magnitude, [0.5], rtol=1e-15, atol=0)
    # repulsive: the total force on 1 points from 2 to 1, i.e. along r_1 - r_2 = -x
    assert_allclose(c.forces, [[-3.0, 0.5, 0.0]], rtol=1e-15, atol=0)


def test_local_normal_force_vector_is_projected_on_the_separation():
    f = _pair_frame()
    fn_vec = np.array([[-3.0, 0.0, 0.0]])  # 3 along r_1 - r_2
    c = contacts_from_local(f, _local(f, [[0, 1]], ft=np.zeros((1, 3)), fn_vec=fn_vec))
    assert_allclose(c.fn, [3.0], rtol=1e-15, atol=0)


def test_contacts_without_forces_refuse_force_queries():
    f = _pair_frame()
    c = contacts_from_local(f, _local(f, [[0, 1]]))
    assert not c.has_forces and c.fn is None
    with pytest.raises(ValueError):
        c.forces
    with pytest.raises(ValueError):
        c.ft_magnitude


@pytest.mark.parametrize("make,what", [
    (lambda f: _local(f, [[0, 1]], timestep=8), "timestep 8 does not match atom frame timestep 7"),
    (lambda f: LocalFrame(7, f.box, np.array([10]), np.array([99]), None, None, None, "c.dump", "frame 0"),
     "unknown particle id 99"),
    (lambda f: LocalFrame(7, f.box, np.array([20]), np.array([20]), None, None, None, "c.dump", "frame 0"),
     "particle id 20 with itself"),
    (lambda f: LocalFrame(7, f.box, np.array([10]), np.array([20]), np.array([0.81]), None, None,
                          "c.dump", "frame 0"), "distance 0.81"),
    (lambda f: LocalFrame(7, f.box, np.array([10]), np.array([20]), None, None, None, "c.dump", "frame 0",
                          None, np.array([0.3])), "overlap 0.3"),
])
def test_local_frames_that_do_not_belong_to_the_atom_frame(make, what):
    f = _pair_frame()
    with pytest.raises(InputError) as e:
        contacts_from_local(f, make(f))
    assert what in e.value.message
    assert e.value.source == "c.dump" and e.value.where == "frame 0"


def test_local_distance_check_can_be_turned_off():
    f = _pair_frame()
    local = LocalFrame(7, f.box, np.array([10]), np.array([20]), np.array([0.81]), None, None, "c.dump", None,
                       None, np.array([0.3]))
    c = contacts_from_local(f, local, check_distance=False)
    assert c.n == 1  # the separation comes from the positions
    assert_allclose(c.distance, [0.8], rtol=1e-15, atol=0)
    good = LocalFrame(7, f.box, np.array([10]), np.array([20]), np.array([0.8]), None, None, "c.dump", None,
                      None, np.array([0.2]))
    assert contacts_from_local(f, good).n == 1


def test_empty_local_frame():
    f = _pair_frame()
    e = np.zeros(0, dtype=np.int64)
    c = contacts_from_local(f, LocalFrame(7, f.box, e, e.copy(), np.zeros(0), np.zeros(0), np.zeros((0, 3))))
    assert c.n == 0 and c.rij.shape == (0, 3)


# --------------------------------------------------------------------------- Contacts
def test_counts_and_subset():
    rij = np.arange(12.0).reshape(4, 3) + 1
    c = Contacts(np.array([0, 0, 1, 3]), np.array([1, 2, 2, 0]), rij, np.array([1.0, 2, 3, 4]), np.zeros((4, 3)))
    assert_array_equal(c.counts(5), [3, 2, 2, 1, 0])
    s = c.subset(np.array([True, False, True, False]))
    assert_array_equal(s.i, [0, 1])
    assert_array_equal(s.j, [1, 2])
    assert_array_equal(s.rij, rij[[0, 2]])
    assert_array_equal(s.fn, [1.0, 3.0])
    assert s.ft.shape == (2, 3)
    assert_allclose(c.distance[0], np.sqrt(1 + 4 + 9), rtol=1e-15, atol=0)


# --------------------------------------------------------------------------- thin cells
def _images_within(box: Box, x: np.ndarray, r: np.ndarray, reach: float = 1.0) -> dict:
    """Brute force over lattice shifts: {(i, j): [r_i - r_j - h m, ...]} for i <= j, every
    image closer than reach (R_i + R_j); for i == j only m != 0, one of each +-m pair.
    Positions must lie in the cell along periodic dimensions (|s_k(r_i - r_j)| < 1), so an
    image within d = reach 2 R_max has |m_k| < 1 + d / w_k."""
    per = box.periodic
    w = box.perpendicular_widths
    d = reach * 2 * r.max()
    ranges = [np.arange(-int(np.ceil(1 + d / w[k])), int(np.ceil(1 + d / w[k])) + 1) if per[k] else np.array([0])
              for k in range(3)]
    grid = np.array(np.meshgrid(*ranges, indexing="ij"), dtype=float).reshape(3, -1).T
    half = grid[[tuple(m) > (0, 0, 0) for m in grid]]  # one of each +-m, m != 0
    lat = grid @ box.h.T
    out = {}
    for i in range(len(x)):
        for j in range(i, len(x)):
            cand = x[i] - x[j] - (half @ box.h.T if i == j else lat)
            near = np.linalg.norm(cand, axis=1) < reach * (r[i] + r[j])
            if near.any():
                out[(i, j)] = list(cand[near])
    return out


def _touching_images(box, x, r):
    """(pairs {(i, j): minimum-image vector} for i < j, number of further image contacts)."""
    images = _images_within(box, x, r)
    pairs = {k: min(v, key=np.linalg.norm) for k, v in images.items() if k[0] != k[1]}
    extra = sum(len(v) - 1 for k, v in images.items() if k[0] != k[1])
    extra += sum(len(v) for k, v in images.items() if k[0] == k[1])
    return pairs, extra


def _thin_frame(seed, boundary, n=50, lz=(0.7, 1.4), tilt_c=1.0):
    """Random spheres in a strongly tilted cell, lz in the range ``lz`` against R up to 0.6."""
    rng = np.random.default_rng(seed)
    L = np.array([rng.uniform(2.5, 4.0), rng.uniform(2.5, 4.0), rng.uniform(*lz)])
    tilt = rng.uniform(-1.0, 1.0, 3) * L[[0, 0, 1]] * [1.0, tilt_c, tilt_c]
    box = Box.from_lammps([0, 0, 0], L, tilt, boundary)
    radii = rng.uniform(0.3, 0.6, n)
    s = rng.random((n, 3))
    return Frame(timestep=5, box=box, ids=rng.permutation(n) + 1, positions=box.to_cartesian(s), radii=radii)


THIN_BOUNDARIES = [("pp", "pp", "pp"), ("pp", "fm", "pp"), ("fm", "pp", "pp"), ("pp", "pp", "fm")]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("boundary", THIN_BOUNDARIES)
def test_thin_cells_agree_with_brute_force(seed, boundary):
    f = _thin_frame(seed, boundary)
    want, extra = _touching_images(f.box, f.positions, f.radii)
    c = contacts_from_positions(f)
    got = _as_dict(c)
    assert len(want) > 30
    if boundary == ("pp", "pp", "pp"):
        assert thin_cell(f.box, f.radii) is not None and extra > 0
    assert got.keys() == want.keys()
    for key, v in want.items():
        assert_allclose(got[key], v, rtol=0, atol=1e-12)
    assert c.extra_images == extra


def _image_listing(f, rng):
    """A pair/local-like listing of a thin cell: one row per image closer than 1.3 (R_i + R_j),
    a pair's own images included, in either order, shuffled; the row number as its fn."""
    images = _images_within(f.box, f.positions, f.radii, reach=1.3)
    rows, dist, minimum = [], [], {}
    for (i, j), vs in images.items():
        for v in vs:
            swap = i != j and rng.random() < 0.5
            rows.append((j, i) if swap else (i, j))
            dist.append(np.linalg.norm(v))
        if i != j:
            minimum[(i, j)] = len(rows) - len(vs) + int(np.argmin(np.linalg.norm(vs, axis=1)))
    order = rng.permutation(len(rows))
    rows, dist = np.array(rows)[order], np.array(dist)[order]
    where = np.argsort(order)  # new position of each row
    fn = np.arange(len(rows), dtype=float)
    return rows, dist, fn, {k: fn[where[m]] for k, m in minimum.items()}


@pytest.mark.parametrize("seed", [1, 2])
def test_local_dump_of_a_thin_cell_lists_further_images(seed):
    # c nearly upright and lz 0.5 to 0.7: the larger spheres touch their own images too
    f = _thin_frame(seed, ("pp", "pp", "pp"), lz=(0.5, 0.7), tilt_c=0.2)
    rows, dist, fn, fn_of_minimum = _image_listing(f, np.random.default_rng(seed + 10))
    from_pos = contacts_from_positions(f)
    _, extra = _touching_images(f.box, f.positions, f.radii)
    assert np.any(rows[:, 0] == rows[:, 1]) and extra > 0
    ids1, ids2 = f.ids[rows[:, 0]], f.ids[rows[:, 1]]
    c = contacts_from_local(f, LocalFrame(5, f.box, ids1, ids2, dist, fn, np.zeros((len(rows), 3)), "c.dump"))
    assert _as_dict(c).keys() == _as_dict(from_pos).keys()
    for key, v in _as_dict(c).items():
        assert_allclose(v, _as_dict(from_pos)[key], rtol=0, atol=1e-12)
    assert c.extra_images == from_pos.extra_images == extra
    # each contact carries the forces of the row of its minimum image
    for a, b, fa in zip(c.i.tolist(), c.j.tolist(), c.fn.tolist()):
        assert fa == fn_of_minimum[(min(a, b), max(a, b))]
    # the overlap tells the images apart as the distance does
    rs = f.radii[rows[:, 0]] + f.radii[rows[:, 1]]
    by_overlap = contacts_from_local(f, LocalFrame(5, f.box, ids1, ids2, None, None, None, "c.dump",
                                                   overlap=rs - dist))
    assert _as_dict(by_overlap).keys() == _as_dict(from_pos).keys() and by_overlap.extra_images == extra
    # without either the pairs are still found once each, the further images not counted
    blind = contacts_from_local(f, LocalFrame(5, f.box, ids1, ids2, None, None, None, "c.dump"))
    assert _as_dict(blind).keys() == _as_dict(from_pos).keys() and blind.extra_images is None
    # a distance that matches no image is still an error
    bad = dist.copy()
    bad[np.argmax(rows[:, 0] != rows[:, 1])] += 0.01
    with pytest.raises(InputError, match="frames do not match"):
        contacts_from_local(f, LocalFrame(5, f.box, ids1, ids2, bad, None, None, "c.dump"))


def test_local_dump_of_a_wide_cell_counts_no_further_images():
    f = _pair_frame()
    c = contacts_from_local(f, _local(f, [[0, 1], [0, 2]]))
    assert c.n == 1 and c.extra_images == 0


# --------------------------------------------------------------------------- against LAMMPS
THIN_DATA = Path(__file__).resolve().parent / "data"

LAMMPS_CONTACTS = """\
units lj
dimension 3
boundary p p p
atom_style sphere
atom_modify map array
newton on
comm_modify vel yes
read_data frame.data
pair_style gran/hooke/history 1.0 1.0 0.5 0.5 0.2 1
pair_coeff * *
neighbor 0.3 bin
compute contact all contact/atom
compute plocal all property/local patom1 patom2
compute pair all pair/local dist
dump atoms all custom 1 atoms.dump id type radius x y z
dump_modify atoms format float %.17g
dump ref all custom 1 ref.dump id c_contact
dump_modify ref sort id
dump local all local 1 contacts.dump c_plocal[1] c_plocal[2] c_pair
dump_modify local format float %.17g
run 0
"""


def _lammps_contacts(lmp, directory: Path, f: Frame):
    """Run LAMMPS on a frame (a data file, positions and box at %.17g): its own dumps of the
    frame and of pair/local, read back, and compute contact/atom by id."""
    from jamanalysis.io.dump import DumpReader, LocalDumpReader
    from lammps_cases import run_lammps

    b = f.box
    lo, hi = b.origin, b.origin + np.diag(b.h)
    lines = ["frame", "", f"{f.n} atoms", "1 atom types", ""]
    lines += [f"{float(lo[k])!r} {float(hi[k])!r} {'xyz'[k]}lo {'xyz'[k]}hi" for k in range(3)]
    lines += [" ".join(repr(float(t)) for t in b.tilts) + " xy xz yz", "", "Atoms # sphere", ""]
    for k in range(f.n):
        lines.append(f"{int(f.ids[k])} 1 {float(2 * f.radii[k])!r} 1.0 " + " ".join(repr(float(v)) for v in f.positions[k]))
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "frame.data").write_text("\n".join(lines) + "\n")
    (directory / "in.contacts").write_text(LAMMPS_CONTACTS)
    run_lammps(lmp, directory / "in.contacts", directory, {})
    frame = DumpReader(directory / "atoms.dump").read("last")
    local = next(LocalDumpReader(directory / "contacts.dump").frames({frame.timestep}))
    ref = np.loadtxt(directory / "ref.dump", skiprows=9, ndmin=2)
    return frame, local, dict(zip(ref[:, 0].astype(int).tolist(), ref[:, 1].astype(int).tolist()))


def _stored_thin_frame():
    """The final frame of a stress-controlled LAMMPS run (N = 200, mu = 0.2, P = 1e-2) that
    ended in a thin, strongly tilted cell: widths 8.06, 2.18, 1.79 against d = 1."""
    from jamanalysis.pipeline import iter_frames

    return next(iter_frames(THIN_DATA / "thin_tilted_cell_atoms.dump.gz",
                            THIN_DATA / "thin_tilted_cell_contacts.dump.gz"))


def test_stored_thin_cell_contact_dump_and_positions_agree():
    f, c = _stored_thin_frame()
    assert thin_cell(f.box, f.radii) == pytest.approx((1.78932938, 1.0), rel=1e-8)
    p = contacts_from_positions(f)
    assert c.n == p.n == 596 and c.extra_images == p.extra_images == 0
    assert _as_dict(c).keys() == _as_dict(p).keys()
    want, extra = _touching_images(f.box, f.box.wrap(f.positions), f.radii)
    assert want.keys() == _as_dict(p).keys() and extra == 0
    # 53 of these contacts are not the rounded fractional coordinates' image
    dr = f.positions[c.i] - f.positions[c.j]
    rounded = dr - np.rint(np.linalg.solve(f.box.h, dr.T).T) @ f.box.h.T
    assert np.sum(np.abs(np.linalg.norm(rounded, axis=1) - c.distance) > 1e-9) == 53


@pytest.mark.parametrize("case", ["stored", "pairs", "own-images"])
def test_thin_cell_contacts_equal_lammps_contact_atom(lmp, tmp_path, case):
    if case == "stored":
        f, _ = _stored_thin_frame()
    else:  # random spheres (d in [0.9, 1.1]) in a thin cell: 1.25 or 0.8 high
        rng = np.random.default_rng(5)
        lz, n, tilt = (1.25, 40, (1.1, -0.9, 0.5)) if case == "pairs" else (0.8, 10, (1.1, 0.0, 0.0))
        box = Box.from_lammps([0, 0, 0], [4.0, 3.5, lz], tilt)
        f = Frame(0, box, np.arange(1, n + 1), box.to_cartesian(rng.random((n, 3))), rng.uniform(0.45, 0.55, n))
    frame, local, z_lammps = _lammps_contacts(lmp, tmp_path / case, f)
    c, p = contacts_from_local(frame, local), contacts_from_positions(frame)
    assert _as_dict(c).keys() == _as_dict(p).keys()
    assert c.extra_images == p.extra_images
    # LAMMPS counts every touching image (a particle's own image twice: +-L)
    images = _images_within(frame.box, frame.box.wrap(frame.positions), frame.radii)
    z_images = np.zeros(frame.n, int)
    for (i, j), vs in images.items():
        z_images[i] += len(vs)
        z_images[j] += len(vs)
    assert {int(k): int(v) for k, v in zip(frame.ids, z_images)} == z_lammps
    assert sum(z_lammps.values()) == 2 * (p.n + p.extra_images)
    if case == "stored":
        assert p.extra_images == 0
        assert dict(zip(frame.ids.tolist(), p.counts(frame.n).tolist())) == z_lammps
    else:
        assert p.extra_images > 0
        assert (case == "own-images") == bool(np.any(local.id1 == local.id2))
