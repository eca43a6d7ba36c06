"""The compiled kernels (jamanalysis._native) against the pure-Python paths they replace.

The contact search by cell lists is compared with the k-d tree path and with an O(N^2)
search over all periodic images written here; the iterated rattler removal with the numpy
rounds. Without the kernels (an install without a C compiler) these tests skip locally and
fail in CI, where the package is built with them.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from jamanalysis import _cores, analysis, contacts
from jamanalysis.box import Box
from jamanalysis.contacts import contacts_from_positions
from jamanalysis.frame import Frame

from conftest import missing_engine


@pytest.fixture(scope="module")
def native():
    mod = _cores.native_kernels()
    if mod is None:
        missing_engine("the compiled kernels (jamanalysis._native)")
    return mod


def _frame(seed, boundary, n=400, poly=0.3, tilt=0.45):
    """Random spheres in a random (triclinic) cell wide enough for several search cells."""
    rng = np.random.default_rng(seed)
    L = rng.uniform(7.0, 10.0, 3)
    t = rng.uniform(-tilt, tilt, 3) * L[[0, 0, 1]]
    lo = rng.uniform(-5, 5, 3)
    box = Box.from_lammps(lo, lo + L, t, boundary)
    radii = rng.uniform(0.5 - poly / 2, 0.5 + poly / 2, n)
    s = rng.random((n, 3))
    s[:, ~box.periodic] = rng.uniform(-0.1, 1.1, (n, int((~box.periodic).sum())))
    x = box.to_cartesian(s)
    # some particles stored through another periodic image, as unwrapped dumps have them
    x += (rng.integers(-2, 3, (n, 3)) * box.periodic) @ box.h.T
    return Frame(timestep=1, box=box, ids=rng.permutation(n) + 1, positions=x, radii=radii)


def _in_cell(box: Box, x):
    """x with its periodic coordinates brought into the cell (the same separations up to a
    lattice vector)."""
    s = box.to_fractional(x)
    s[:, box.periodic] -= np.floor(s[:, box.periodic])
    return box.to_cartesian(s)


def _brute(box: Box, x, r):
    """Touching pairs i < j through their shortest image (all 5^3 images tried)."""
    x = _in_cell(box, x)
    ii, jj = np.triu_indices(len(x), 1)
    ranges = [np.arange(-2, 3) if p else np.array([0]) for p in box.periodic]
    grid = np.array(np.meshgrid(*ranges, indexing="ij")).reshape(3, -1).T @ box.h.T
    best = None
    for g in grid:
        d = x[ii] - x[jj] + g
        if best is None:
            best = d
        else:
            closer = np.einsum("pd,pd->p", d, d) < np.einsum("pd,pd->p", best, best)
            best[closer] = d[closer]
    touch = np.einsum("pd,pd->p", best, best) < (r[ii] + r[jj]) ** 2
    return {(int(a), int(b)): v for a, b, v in zip(ii[touch], jj[touch], best[touch])}


def _pairs(c):
    out = {}
    for a, b, v in zip(c.i.tolist(), c.j.tolist(), c.rij):
        assert a < b
        assert (a, b) not in out
        out[(a, b)] = v
    return out


BOUNDARIES = [("pp", "pp", "pp"), ("pp", "pp", "fm"), ("fm", "pp", "pp"), ("pp", "ff", "ff"), ("fm", "fm", "fm")]


@pytest.mark.parametrize("seed", [11, 12, 13])
@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_cell_lists_find_the_pairs_of_a_search_over_all_images(native, seed, boundary):
    f = _frame(seed, boundary)
    s = f.box.to_fractional(f.positions)
    per = f.box.periodic
    wrap = np.floor(s[:, per])
    s[:, per] -= wrap
    got = contacts._cell_list_touching(f, s, wrap, 2 * f.radii.max(), None, 0.0)
    assert got is not None  # the compiled path ran
    want = _brute(f.box, f.positions, f.radii)
    assert len(want) > 150
    g = _pairs(got)
    assert g.keys() == want.keys()
    for k, v in want.items():
        np.testing.assert_allclose(g[k], v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [21, 22])
@pytest.mark.parametrize("boundary", BOUNDARIES[:3])
def test_cell_lists_and_kdtree_agree(native, seed, boundary):
    f = _frame(seed, boundary, n=3000)
    a = contacts_from_positions(f)
    b = contacts_from_positions(f, search="kdtree")
    ka, kb = a.i * f.n + a.j, b.i * f.n + b.j
    oa, ob = np.argsort(ka), np.argsort(kb)
    assert_array_equal(ka[oa], kb[ob])
    # the same arithmetic, r_i - r_j - h k from the positions as read, up to the order of
    # the sum h k (particles stored up to 4 cells apart here)
    np.testing.assert_allclose(a.rij[oa], b.rij[ob], rtol=0, atol=1e-14 * np.abs(f.box.h).max())
    assert a.extra_images == b.extra_images == 0


def test_precision_band_counts_agree(native, tmp_path):
    """Pairs the rounding cannot decide: the same count by both searches, on a dump written
    with LAMMPS's default %g (6 digits) and pairs placed at contact."""
    f = _frame(31, ("pp", "pp", "pp"), n=2000, tilt=0.0)
    x = _in_cell(f.box, f.positions)
    r = f.radii.copy()
    # the second of each of 200 pairs moved to touch the first within a part in 1e6
    rng = np.random.default_rng(3)
    for a in range(0, 400, 2):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        x[a + 1] = x[a] + u * (r[a] + r[a + 1]) * (1 + rng.uniform(-1e-6, 1e-6))
    lo, hi = f.box.origin, f.box.origin + np.diag(f.box.h)
    lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(f.n), "ITEM: BOX BOUNDS pp pp pp"]
    lines += [f"{lo[d]:.17g} {hi[d]:.17g}" for d in range(3)]
    lines.append("ITEM: ATOMS id type radius x y z")
    lines += [f"{k + 1} 1 {r[k]:g} {x[k, 0]:g} {x[k, 1]:g} {x[k, 2]:g}" for k in range(f.n)]
    path = tmp_path / "g.dump"
    path.write_text("\n".join(lines) + "\n")
    from jamanalysis.io.dump import DumpReader
    g, prec = next(DumpReader(path).frames_and_precision("last"))
    assert prec.digits == 6
    a = contacts_from_positions(g, precision=prec)
    b = contacts_from_positions(g, precision=prec, search="kdtree")
    assert a.n == b.n
    assert a.precision == b.precision
    assert a.precision["ambiguous_pairs"] >= 100


def test_a_full_output_buffer_is_retried(native):
    """More pairs than the first guess of room (4 N + 1024): all are found."""
    rng = np.random.default_rng(4)
    n = 300
    box = Box.from_lammps(np.zeros(3), np.full(3, 6.0), np.zeros(3), ("pp", "pp", "pp"))
    x = rng.random((n, 3)) * 6.0
    f = Frame(timestep=0, box=box, ids=np.arange(1, n + 1), positions=x, radii=np.full(n, 1.0))
    s = box.to_fractional(x)
    got = contacts._cell_list_touching(f, s, np.zeros((n, 3)), 2.0, None, 0.0)
    assert got is not None and got.n > 4 * n + 1024
    assert set(_pairs(got)) == set(_brute(box, x, f.radii))


def test_kernel_reports_the_count_beyond_its_room(native):
    box = Box.from_lammps(np.zeros(3), np.full(3, 6.0), np.zeros(3), ("pp", "pp", "pp"))
    x = np.random.default_rng(5).random((200, 3)) * 6.0
    r = np.full(200, 0.8)
    i = np.full(10, -7, dtype=np.int64)
    j = i.copy()
    d = np.zeros((10, 3))
    args = (x, box.to_fractional(x), np.zeros((200, 3)), r, np.ascontiguousarray(box.h),
            np.ones(3, dtype=np.int32), np.array([3, 3, 3]), np.zeros(3), np.ones(3), 0.0)
    want = len(_brute(box, x, r))
    for threads in (1, 3):
        room = native.pairs(*args, i, j, d, threads)
        assert room > max(10, want - 1)  # more room asked for
        for _ in range(5):  # as the caller does: ask again with the room asked for
            big = [np.empty(room, dtype=np.int64), np.empty(room, dtype=np.int64), np.empty((room, 3))]
            got = native.pairs(*args, *big, threads)
            if got <= room:
                break
            room = got
        assert got == want  # then all found
        assert set(zip(big[0][:got].tolist(), big[1][:got].tolist())) == set(_brute(box, x, r))


@pytest.mark.parametrize("boundary", [("pp", "pp", "pp"), ("fm", "pp", "pp")])
def test_threads_give_the_same_pairs_in_the_same_order(native, boundary):
    f = _frame(41, boundary, n=4000)
    s = f.box.to_fractional(f.positions)
    per = f.box.periodic
    wrap = np.zeros((f.n, 3))
    wrap[:, per] = np.floor(s[:, per])
    s[:, per] -= wrap[:, per]
    nc, lo, span = contacts._cells(f.box, s, 2 * f.radii.max(), f.n)
    out = []
    args = (f.positions, s, wrap, f.radii, np.ascontiguousarray(f.box.h), per.astype(np.int32), nc, lo, span, 0.0)
    cap = 2 * native.pairs(*args, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty((0, 3)))
    assert cap > 10000
    for threads in (1, 2, 3, 7):
        i, j, d = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty((cap, 3))
        m = native.pairs(*args, i, j, d, threads)
        assert m <= cap
        out.append((i[:m], j[:m], d[:m]))
    for i, j, d in out[1:]:
        assert_array_equal(i, out[0][0])
        assert_array_equal(j, out[0][1])
        assert_array_equal(d, out[0][2])


def test_too_few_periodic_cells_are_refused(native):
    x = np.zeros((2, 3))
    with pytest.raises(ValueError):
        native.pairs(x, x, x, np.ones(2), np.eye(3), np.ones(3, dtype=np.int32), np.array([2, 3, 3]),
                     np.zeros(3), np.ones(3), 0.0, np.zeros(4, dtype=np.int64), np.zeros(4, dtype=np.int64),
                     np.zeros((4, 3)))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("max_rounds", [None, 1, 2, 3])
def test_peel_equals_the_numpy_rounds(native, seed, max_rounds):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 400))
    m = int(rng.integers(n, 4 * n))
    i = rng.integers(0, n, m)
    j = rng.integers(0, n, m)
    keep = i != j
    i, j = i[keep], j[keep]
    for k in (2, 3, 4, 6):
        got, rounds = analysis._peel(n, i, j, k, max_rounds)
        want, want_rounds = analysis._peel_numpy(n, i, j, k, max_rounds)
        assert_array_equal(got, want)
        assert rounds == want_rounds


def test_peel_of_a_chain_takes_one_round_per_link(native):
    """A path of n particles under z_min = 2 loses its two ends each round."""
    n = 9
    i = np.arange(n - 1)
    got, rounds = analysis._peel(n, i, i + 1, 2, None)
    assert got.all() and rounds == 5
    got, rounds = analysis._peel(n, i, i + 1, 2, 2)
    assert_array_equal(got, [True, True, False, False, False, False, False, True, True]) and rounds == 2


def test_newline_scan_equals_numpy(native):
    from jamanalysis.io import _lines

    rng = np.random.default_rng(9)
    buf = bytes(rng.choice([ord("a"), ord(" "), 10], size=20000, p=[0.8, 0.15, 0.05]).astype(np.uint8))
    for _ in range(200):
        pos = int(rng.integers(0, len(buf)))
        end = int(rng.integers(pos, len(buf) + 1))
        need = int(rng.integers(0, 60))
        nl = np.flatnonzero(np.frombuffer(buf, dtype=np.uint8)[pos:end] == 10)
        want = (pos + int(nl[need - 1]) + 1, need) if 0 < need <= nl.size else (end if need else pos, min(need, nl.size))
        assert native.newlines(buf, pos, end, need) == want
        assert _lines._nth_newline(buf, pos, end, need) == want


@pytest.mark.parametrize("forces", ["none", "normal", "both"])
@pytest.mark.parametrize("subset", ["all", "most", "none"])
def test_fabric_sums_equal_the_numpy_tensors(native, forces, subset):
    from jamanalysis import fabric

    rng = np.random.default_rng({"none": 1, "normal": 2, "both": 3}[forces])
    m = 5000
    rij = rng.normal(size=(m, 3)) * [1.0, 0.8, 1.3]  # anisotropic directions
    rij *= rng.uniform(0.9, 1.1, (m, 1)) / np.linalg.norm(rij, axis=1, keepdims=True)
    fn = rng.exponential(size=m) * (1 + rij[:, 2] ** 2) if forces != "none" else None
    ft = rng.exponential(size=m) * 0.2 if forces == "both" else None
    keep = {"all": np.ones(m, bool), "most": rng.random(m) < 0.8, "none": np.zeros(m, bool)}[subset]
    got = fabric._records_native(native, rij, fn, ft, keep)
    r, nn = fabric._products(rij)
    want = (fabric._record(fabric._tensors(nn, r, fn, ft), m),
            fabric._record(fabric._tensors(nn[:, keep], r[keep], None if fn is None else fn[keep],
                                           None if ft is None else ft[keep]), int(keep.sum())))
    for g, w in zip(got, want):
        assert g["n_contacts"] == w["n_contacts"]
        for key in (*fabric.FABRIC_KEYS, "second_moment"):
            if w[key] is None:
                assert g[key] is None, key
            else:
                np.testing.assert_allclose(g[key], w[key], rtol=0, atol=1e-12 * max(np.abs(w[key]).max(), 1e-300))
        for key, v in w["anisotropy"].items():
            assert (g["anisotropy"][key] is None) == (v is None)
            if v is not None:
                assert abs(g["anisotropy"][key] - v) <= 1e-12 * max(v, 1e-300)


def test_point_particles_and_a_dilute_cell(native):
    """Radius 0 (no cell size: the k-d tree path, no contacts) and a few particles in a
    large cell (the cells' number capped; the pairs still all found)."""
    box = Box.from_lammps(np.zeros(3), np.full(3, 50.0), np.zeros(3), ("pp", "pp", "pp"))
    x = np.random.default_rng(2).random((40, 3)) * 50.0
    f = Frame(timestep=0, box=box, ids=np.arange(1, 41), positions=x, radii=np.zeros(40))
    assert contacts_from_positions(f).n == 0
    x[1] = x[0] + [0.3, 0.2, -0.1]
    x[5] = x[4] + [49.5, 0.0, 0.0]  # through the face
    f = Frame(timestep=0, box=box, ids=np.arange(1, 41), positions=x, radii=np.full(40, 0.5))
    got = contacts_from_positions(f)
    assert set(_pairs(got)) == set(_brute(box, x, f.radii)) >= {(0, 1), (4, 5)}
