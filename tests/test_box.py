"""Box: construction from LAMMPS parameters and cells, derived geometry, coordinate
transforms and minimum images, checked against values worked out by hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from jamanalysis.box import Box, transform

EXACT = dict(rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- construction
def test_from_lammps_puts_edge_vectors_in_columns():
    b = Box.from_lammps([1.0, -2.0, 0.5], [11.0, 6.0, 6.5], (2.0, -1.0, 3.0), ("pp", "pp", "fm"))
    # a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz) with lx, ly, lz = 10, 8, 6
    assert_array_equal(b.h, [[10.0, 2.0, -1.0], [0.0, 8.0, 3.0], [0.0, 0.0, 6.0]])
    assert_array_equal(b.origin, [1.0, -2.0, 0.5])
    assert b.boundary == ("pp", "pp", "fm")
    assert_array_equal(b.tilts, [2.0, -1.0, 3.0])
    assert b.is_triclinic


@pytest.mark.parametrize("tilt,bounds", [
    # xlo_bound = xlo + min(0, xy, xz, xy + xz), xhi_bound = xhi + max(...), ylo/yhi with yz
    ((2.0, -1.0, 3.0), [[-1.0, 12.0], [0.0, 11.0], [0.0, 6.0]]),
    ((-2.0, -1.0, -3.0), [[-3.0, 10.0], [-3.0, 8.0], [0.0, 6.0]]),
    ((0.0, 0.0, 0.0), [[0.0, 10.0], [0.0, 8.0], [0.0, 6.0]]),
])
def test_from_lammps_bounding_removes_the_tilt_extents(tilt, bounds):
    b = Box.from_lammps_bounding(bounds, tilt=tilt)
    assert_allclose(b.origin, [0.0, 0.0, 0.0], **EXACT)
    assert_allclose(b.h, [[10.0, tilt[0], tilt[1]], [0.0, 8.0, tilt[2]], [0.0, 0.0, 6.0]], **EXACT)


def test_from_lammps_bounding_orthogonal_keeps_bounds():
    b = Box.from_lammps_bounding([[-1.0, 3.0], [2.0, 7.0], [0.0, 1.5]], boundary=("pp", "fs", "fm"))
    assert_array_equal(b.origin, [-1.0, 2.0, 0.0])
    assert_array_equal(np.diag(b.h), [4.0, 5.0, 1.5])
    assert not b.is_triclinic
    assert b.boundary == ("pp", "fs", "fm")


def test_from_cell_takes_rows_as_edge_vectors():
    cell = [[2.0, 1.0, 0.0], [0.0, 3.0, 1.0], [1.0, 0.0, 4.0]]
    b = Box.from_cell(cell, origin=(1.0, 2.0, 3.0), pbc=(True, False, True))
    assert_array_equal(b.h[:, 0], [2.0, 1.0, 0.0])
    assert_array_equal(b.h[:, 2], [1.0, 0.0, 4.0])
    assert_array_equal(b.cell, cell)
    assert b.boundary == ("pp", "ff", "pp")
    assert_array_equal(b.periodic, [True, False, True])
    assert Box.from_cell(np.eye(3), pbc=False).boundary == ("ff", "ff", "ff")


def test_box_is_immutable_and_does_not_alias_its_inputs():
    h = np.diag([1.0, 2.0, 3.0])
    o = np.zeros(3)
    b = Box(h=h, origin=o)
    h[0, 0] = 99.0
    o[0] = 99.0
    assert b.h[0, 0] == 1.0 and b.origin[0] == 0.0
    with pytest.raises(ValueError):
        b.h[0, 0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.boundary = ("ff", "ff", "ff")


def test_equal_boxes_compare_equal():
    a = Box.from_lammps([0, 0, 0], [2, 3, 4], (0.5, 0, 0))
    b = Box.from_lammps([0, 0, 0], [2, 3, 4], (0.5, 0, 0))
    assert a == b
    assert a != Box.from_lammps([0, 0, 0], [2, 3, 5])
    assert hash(a) == hash(b) and len({a, b}) == 1


# --------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("cell,volume", [
    # rows a, b, c; volume a . (b x c) expanded by hand
    ([[2, 1, 0], [0, 3, 1], [1, 0, 4]], 2 * (3 * 4 - 1 * 0) - 1 * (0 * 4 - 1 * 1) + 0),  # 25
    ([[4, 0, 0], [1, 5, 0], [-2, 1.5, 6]], 4 * 5 * 6),  # restricted triclinic: lx ly lz
    ([[3, 0, 0], [0, 3, 0], [0, 0, 3]], 27),
    ([[0, 1, 1], [1, 0, 1], [1, 1, 0]], 2),  # fcc primitive cell of a cube of edge 2: 8 / 4
])
def test_volume_of_a_cell_from_its_lattice_vectors(cell, volume):
    assert_allclose(Box.from_cell(cell).volume, volume, rtol=1e-14, atol=0)


def test_volume_does_not_depend_on_tilt_or_rotation():
    b = Box.from_lammps([0, 0, 0], [10, 8, 6], (4.0, -3.0, 2.5))
    assert_allclose(b.volume, 480.0, rtol=1e-14, atol=0)
    t = np.radians(30.0)
    rz = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    assert_allclose(Box(h=rz @ b.h).volume, 480.0, rtol=1e-13, atol=0)


def test_lengths_angles_widths_of_a_tilted_cell():
    # a = (1, 0, 0), b = (1, 1, 0), c = (0, 0, 2)
    b = Box.from_lammps([0, 0, 0], [1, 1, 2], (1.0, 0.0, 0.0))
    assert_allclose(b.lengths, [1.0, np.sqrt(2.0), 2.0], rtol=1e-14, atol=0)
    assert_allclose(b.angles, [90.0, 90.0, 45.0], rtol=1e-12, atol=0)
    assert_allclose(b.dimensions, [1.0, np.sqrt(2.0), 2.0, 90.0, 90.0, 45.0], rtol=1e-12, atol=0)
    # distance between opposite faces = V / |area of the face|: x faces span b and c,
    # |b x c| = |(2, -2, 0)| = 2 sqrt 2, V = 2, so the width is 1 / sqrt 2
    assert_allclose(b.perpendicular_widths, [1 / np.sqrt(2.0), 1.0, 2.0], rtol=1e-14, atol=0)


def test_is_triclinic_detects_any_off_diagonal_element():
    assert not Box(h=np.diag([1.0, 2.0, 3.0])).is_triclinic
    h = np.diag([1.0, 2.0, 3.0])
    h[2, 0] = 0.1  # lower triangle (a general, not restricted, cell)
    assert Box(h=h).is_triclinic


@pytest.mark.parametrize("flags,periodic", [
    (("pp", "pp", "pp"), [True, True, True]),
    (("pp", "pp", "fm"), [True, True, False]),
    (("ff", "pp", "ss"), [False, True, False]),
    (("fm", "fs", "mm"), [False, False, False]),
])
def test_periodic_flags(flags, periodic):
    assert_array_equal(Box(h=np.eye(3), boundary=flags).periodic, periodic)


# --------------------------------------------------------------------------- transforms
def test_transform_maps_row_vectors():
    m = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0], [4.0, 0.0, 1.0]])
    x = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    assert_array_equal(transform(x, m), [[1.0, 0.0, 4.0], [2.0, 1.0, 0.0], [3.0, 4.0, 5.0]])
    assert transform(np.ones(3), m).shape == (3,)


def test_fractional_and_cartesian_coordinates():
    b = Box.from_lammps([1.0, 2.0, 3.0], [11.0, 10.0, 9.0], (2.0, -1.0, 3.0))
    # s = (0.5, 0.25, 0.5): x = origin + 0.5 a + 0.25 b + 0.5 c
    #   = (1, 2, 3) + (5, 0, 0) + (0.5, 2, 0) + (-0.5, 1.5, 3) = (6, 5.5, 6)
    assert_allclose(b.to_cartesian(np.array([[0.5, 0.25, 0.5]])), [[6.0, 5.5, 6.0]], **EXACT)
    assert_allclose(b.to_fractional(np.array([[6.0, 5.5, 6.0]])), [[0.5, 0.25, 0.5]], **EXACT)
    s = np.random.default_rng(1).uniform(-2, 3, (50, 3))
    assert_allclose(b.to_fractional(b.to_cartesian(s)), s, rtol=0, atol=1e-13)


@pytest.mark.parametrize("boundary,dr,expected", [
    # cell 10 x 8 x 6: subtract the nearest multiple of each edge in periodic dimensions
    (("pp", "pp", "pp"), [9.0, -5.0, 2.5], [-1.0, 3.0, 2.5]),
    (("pp", "pp", "pp"), [9.0, -5.0, 5.5], [-1.0, 3.0, -0.5]),
    (("pp", "pp", "fm"), [9.0, -5.0, 5.5], [-1.0, 3.0, 5.5]),
    (("ff", "pp", "fm"), [9.0, -5.0, 5.5], [9.0, 3.0, 5.5]),
    (("pp", "pp", "pp"), [-21.0, 17.0, -13.0], [-1.0, 1.0, -1.0]),  # several images away
    (("pp", "pp", "pp"), [0.3, -0.2, 0.1], [0.3, -0.2, 0.1]),
])
def test_minimum_image_orthogonal(boundary, dr, expected):
    b = Box.from_lammps([0, 0, 0], [10, 8, 6], boundary=boundary)
    assert_allclose(b.minimum_image(np.array([dr])), [expected], **EXACT)


@pytest.mark.parametrize("boundary,dr,expected", [
    # L = 10, xy = 3: dr = (2, 9, 0) has s_y = 0.9 -> subtract b = (3, 10, 0)
    (("pp", "pp", "pp"), [2.0, 9.0, 0.0], [-1.0, -1.0, 0.0]),
    # only x periodic: the y component stays, and so does the x one (s_x = -0.07)
    (("pp", "fm", "fm"), [2.0, 9.0, 0.0], [2.0, 9.0, 0.0]),
    # (0.3, -0.2, 0.1) + a - b + c with b = (3, 10, 0), c = (-4, 2, 10)
    (("pp", "pp", "pp"), [0.3 + 10 - 3 - 4, -0.2 - 10 + 2, 0.1 + 10], [0.3, -0.2, 0.1]),
    # the same across the z face only, z not periodic: nothing is subtracted
    (("pp", "pp", "fm"), [0.3 - 4, -0.2 + 2, 0.1 + 10], [0.3 - 4, -0.2 + 2, 0.1 + 10]),
    # y periodic only: (0.3, -0.2, 0.1) + 2 b
    (("fm", "pp", "fm"), [0.3 + 6, -0.2 + 20, 0.1], [0.3, -0.2, 0.1]),
])
def test_minimum_image_triclinic(boundary, dr, expected):
    b = Box.from_lammps([0, 0, 0], [10, 10, 10], (3.0, -4.0, 2.0), boundary)
    assert_allclose(b.minimum_image(np.array([dr])), [expected], rtol=0, atol=1e-13)


def test_lattice_shift_counts_images_in_periodic_dimensions_only():
    b = Box.from_lammps([0, 0, 0], [10, 10, 10], (3.0, -4.0, 2.0), ("pp", "pp", "fm"))
    n = np.array([[1.0, -2.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 1.0, 0.0]])
    small = np.array([[0.1, 0.2, -0.3], [0.4, -0.1, 0.2], [-0.2, 0.3, 0.1]])
    got = b.lattice_shift(small + transform(n, b.h))
    assert_array_equal(got, n)
    # across the fixed z faces nothing is subtracted along z: dr = small + c keeps its
    # z = 10 + 0.1 whatever the tilt of c = (-4, 2, 10)
    dr = small[:1] + b.h[:, 2]
    assert b.lattice_shift(dr)[0, 2] == 0.0
    assert b.minimum_image(dr)[0, 2] == dr[0, 2]


def test_minimum_image_keeps_small_separations_exact():
    # a separation not crossing a face is returned bit for bit
    b = Box.from_lammps([0, 0, 0], [7, 7, 7], (1.3, 0.0, 0.0))
    dr = np.array([[1e-9, -3e-12, 0.25], [0.1, 0.2, 0.3]])
    assert_array_equal(b.minimum_image(dr), dr)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_minimum_image_is_the_shortest_image_for_short_vectors(seed):
    # Brute force over 5^3 images for vectors shorter than half the smallest
    # perpendicular width (where the minimum image is unique).
    rng = np.random.default_rng(seed)
    L = rng.uniform(5, 8, 3)
    tilt = rng.uniform(-0.5, 0.5, 3) * L[[0, 0, 1]]
    b = Box.from_lammps([0, 0, 0], L, tilt)
    w = b.perpendicular_widths.min()
    u = rng.normal(size=(200, 3))
    short = u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(0, 0.49 * w, (200, 1))
    n = rng.integers(-3, 4, (200, 3))
    dr = short + transform(n, b.h)
    grid = np.array(np.meshgrid(*[np.arange(-2, 3)] * 3, indexing="ij")).reshape(3, -1).T
    cand = b.minimum_image(dr)[:, None, :] - transform(grid, b.h)[None]
    best = cand[np.arange(200), np.argmin(np.einsum("ijk,ijk->ij", cand, cand), axis=1)]
    assert_allclose(b.minimum_image(dr), best, rtol=0, atol=1e-12)
    assert_allclose(b.minimum_image(dr), short, rtol=0, atol=1e-12)


def test_minimum_image_of_a_long_vector_in_a_tilted_cell():
    # unit cell with xy = 0.5: (0.6, 0.4, 0) rounds to itself (|.| = 0.721), but
    # (0.6, 0.4, 0) - a = (-0.4, 0.4, 0) is shorter (0.566), and no other image is
    b = Box.from_lammps([0, 0, 0], [1, 1, 1], (0.5, 0.0, 0.0))
    got = b.minimum_image(np.array([[0.6, 0.4, 0.0]]))
    assert_allclose(got, [[-0.4, 0.4, 0.0]], rtol=0, atol=1e-15)
    assert_array_equal(b.lattice_shift(np.array([[0.6, 0.4, 0.0]])), [[1.0, 0.0, 0.0]])
    assert_allclose(b.minimum_image(np.array([0.6, 0.4, 0.0])), [-0.4, 0.4, 0.0], rtol=0, atol=1e-15)


def _brute_force_images(b: Box, dr: np.ndarray, k: int) -> np.ndarray:
    """Shortest of dr - h (n0 + n) over every n in [-k, k]^3 (0 along non-periodic
    dimensions), n0 the rounded least-squares coordinates of dr on the periodic edges;
    checks that no answer sits on the search box's edge, where a shorter image might lie
    outside."""
    ranges = [np.arange(-k, k + 1) if p else np.array([0]) for p in b.periodic]
    grid = np.array(np.meshgrid(*ranges, indexing="ij"), dtype=float).reshape(3, -1).T
    lat = grid @ b.h.T
    n0 = np.zeros_like(dr)
    n0[:, b.periodic] = np.rint(np.linalg.lstsq(b.h[:, b.periodic], dr.T, rcond=None)[0].T)
    start = dr - n0 @ b.h.T
    out = np.empty_like(dr)
    for a in range(0, dr.shape[0], 50):
        cand = start[a:a + 50, None, :] - lat[None]
        best = np.argmin(np.einsum("ijk,ijk->ij", cand, cand), axis=1)
        assert np.all(np.abs(grid[best]) < k), "search box too small for the brute force"
        out[a:a + 50] = cand[np.arange(cand.shape[0]), best]
    return out


def _check_against_brute_force(b: Box, dr: np.ndarray, k: int) -> None:
    got = b.minimum_image(dr)
    want = _brute_force_images(b, dr, k)
    assert_allclose(np.linalg.norm(got, axis=1), np.linalg.norm(want, axis=1), rtol=1e-12, atol=1e-12)
    # the answer is an image of dr, through an integer shift along periodic dimensions only
    n = b.lattice_shift(dr)
    assert_array_equal(n, np.rint(n))
    assert np.all(n[:, ~b.periodic] == 0)
    assert_allclose(dr - n @ b.h.T, got, rtol=0, atol=1e-12 * (1 + np.abs(dr).max()))
    # lattice vectors without a z component leave z alone (a, b of a restricted triclinic cell)
    lat_z = b.h[2, b.periodic]
    if np.all(lat_z == 0):
        assert_array_equal(got[:, 2], dr[:, 2])


STRONG_BOUNDARIES = [("pp", "pp", "pp"), ("pp", "pp", "fm"), ("fm", "pp", "pp"), ("pp", "fm", "fm")]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("boundary", STRONG_BOUNDARIES)
def test_minimum_image_equals_brute_force_in_strongly_tilted_cells(seed, boundary):
    # edges 0.5 to 6 (anisotropic), tilts up to 1.5 edges (beyond LAMMPS's half-edge
    # limit), vectors anywhere within a few cells
    rng = np.random.default_rng(100 + seed)
    L = rng.uniform(0.5, 6.0, 3)
    tilt = rng.uniform(-1.5, 1.5, 3) * L[[0, 0, 1]]
    b = Box.from_lammps([0, 0, 0], L, tilt, boundary)
    dr = rng.uniform(-1, 1, (300, 3)) * 2.5 * np.abs(b.h).sum(axis=1)
    _check_against_brute_force(b, dr, 12)


@pytest.mark.parametrize("seed", range(4))
def test_minimum_image_equals_brute_force_in_general_thin_cells(seed):
    # a general (rotated, not upper-triangular) cell, one edge 5 to 20 times shorter
    rng = np.random.default_rng(200 + seed)
    L = np.array([rng.uniform(1, 4), rng.uniform(1, 4), rng.uniform(0.2, 0.4)])
    tilt = rng.uniform(-1.0, 1.0, 3) * L[[0, 0, 1]]
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    b = Box(h=q @ Box.from_lammps([0, 0, 0], L, tilt).h)
    dr = rng.normal(size=(300, 3)) * 3.0
    _check_against_brute_force(b, dr, 12)


def test_minimum_image_in_the_cell_of_a_stress_controlled_run():
    # the cell a stress-controlled run (N = 200, P = 1e-2) ended in: widths 8.06, 2.18,
    # 1.79 against edges 40.8, 8.9, 8.2; rounding missed 53 of its 596 contacts
    b = Box.from_lammps([0, 0, 0], [40.8431469, 2.29012566, 1.78932938], (-8.6050019, 7.99120785, -0.58061076))
    rng = np.random.default_rng(3)
    s = rng.random((400, 3)) - rng.random((400, 3))
    _check_against_brute_force(b, s @ b.h.T, 8)
    # a contact of length ~1 across the faces, in every stored image of its two ends
    v = np.array([0.3, -0.5, 0.8])
    v *= 0.997 / np.linalg.norm(v)
    n = rng.integers(-2, 3, (50, 3)).astype(float)
    got = b.minimum_image(v + n @ b.h.T)
    assert_allclose(got, np.broadcast_to(v, got.shape), rtol=0, atol=1e-12)


@pytest.mark.parametrize("whole", [7, -40, 1000])
def test_minimum_image_does_not_depend_on_how_the_lattice_is_written(whole):
    # b' = b + whole * a spans the same lattice as b: a cell tilted by many edges has the
    # minimum images of the untilted one (found there by brute force)
    rng = np.random.default_rng(whole % 97)
    L = np.array([1.3, 0.9, 0.7])
    tilt = np.array([0.31, -0.2, 0.25])
    plain = Box.from_lammps([0, 0, 0], L, tilt)
    skew = Box.from_lammps([0, 0, 0], L, (tilt[0] + whole * L[0], tilt[1], tilt[2]))
    dr = rng.uniform(-4, 4, (300, 3))
    got = skew.minimum_image(dr)
    want = _brute_force_images(plain, dr, 10)
    assert_allclose(np.linalg.norm(got, axis=1), np.linalg.norm(want, axis=1), rtol=1e-9, atol=1e-9)


def test_minimum_image_keeps_precision_on_the_search_path():
    # unit cell with xy = 0.5: rounding takes (0.6, 0.4, 3) to (0.6, 0.4, 0), the search to
    # (0.6, 0.4, 3) - a - 3c. Each subtraction is exact in floating point (Sterbenz), so a
    # result taken from the Cartesian difference is exact to the last bit.
    b = Box.from_lammps([0, 0, 0], [1, 1, 1], (0.5, 0.0, 0.0))
    dr = np.array([[0.6 + 1e-13, 0.4 - 3e-14, 3.0 + 2e-15]])
    assert_array_equal(b.lattice_shift(dr), [[1.0, 0.0, 3.0]])
    assert_array_equal(b.minimum_image(dr), [[dr[0, 0] - 1.0, dr[0, 1], dr[0, 2] - 3.0]])


def test_wrap_puts_positions_in_the_cell_along_periodic_dimensions():
    b = Box.from_lammps([1.0, 2.0, 3.0], [11.0, 10.0, 9.0], (2.0, -1.0, 3.0), ("pp", "pp", "fm"))
    s = np.array([[1.25, -0.5, 1.5], [0.5, 0.5, -0.25], [-2.75, 3.5, 0.5]])
    w = b.wrap(b.to_cartesian(s))
    # periodic dims: s - floor(s); z: kept as given
    want = np.array([[0.25, 0.5, 1.5], [0.5, 0.5, -0.25], [0.25, 0.5, 0.5]])
    assert_allclose(b.to_fractional(w), want, rtol=0, atol=1e-13)
