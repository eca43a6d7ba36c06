"""g(r) and S(q) of particle centres: g(r) against a brute-force histogram of
minimum-image distances (all 27 images) in a tilted cell and the neighbour shells of a
simple cubic lattice; S(q) against the Bragg condition of a simple cubic lattice and a
second, pairwise evaluation of the same wave vectors; both invariant under a rotation of
the cell."""

import sys

import numpy as np
import pytest

import jamanalysis as ja
from jamanalysis.errors import InputError, ParameterError
from jamanalysis.structure import radial_distribution, structure, structure_factor

freud = pytest.importorskip("freud")  # the structure extra; installed by make's '.[all]'

H_TILTED = np.array([[6.0, 1.2, -0.8], [0.0, 5.5, 0.9], [0.0, 0.0, 6.3]])


def _frame(h, s, radius=0.5, origin=(0.0, 0.0, 0.0)):
    box = ja.Box(h=h, origin=np.asarray(origin, dtype=float))
    n = len(s)
    return ja.Frame(0, box, np.arange(1, n + 1), np.asarray(origin) + s @ np.asarray(h).T, np.full(n, radius))


def _pair_distances(h, s, r_max):
    """Every pair distance below r_max over the 27 images (at most one image of a pair is
    that close when r_max is below half the smallest cell width)."""
    out = []
    imgs = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)], dtype=float)
    for i in range(len(s) - 1):
        ds = s[i + 1:] - s[i]
        ds -= np.rint(ds)
        for img in imgs:
            r = np.linalg.norm((ds + img) @ h.T, axis=1)
            out.append(r[r < r_max])
    return np.concatenate(out)


def test_rdf_equals_histogram_of_minimum_image_distances():
    rng = np.random.default_rng(11)
    n = 150
    s = rng.random((n, 3))
    frame = _frame(H_TILTED, s, origin=(-2.0, 1.0, 0.5))
    r_max, bins = 2.6, 52
    assert r_max < 0.5 * frame.box.perpendicular_widths.min()
    g = radial_distribution(frame, r_max, bins)
    r = _pair_distances(H_TILTED, s, r_max)
    edges = g["r_edges"]
    counts, _ = np.histogram(r, bins=edges)
    shell = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    norm = frame.box.volume / (n * (n - 1)) / shell  # g per unordered pair in the bin: 2 * norm
    expect = 2.0 * counts * norm
    # freud works in float32: a distance within 1e-5 of a bin edge may land next door
    near = np.abs(r[:, None] - edges[None, 1:-1]) < 1e-5 * r_max
    slack = np.zeros(bins)
    for k in np.flatnonzero(near.any(axis=0)):
        slack[k:k + 2] += 2.0 * norm[k:k + 2] * near[:, k].sum()
    assert np.all(np.abs(g["g"] - expect) <= 1e-5 * np.abs(expect) + 1e-6 + slack)
    assert counts.sum() > 1000
    np.testing.assert_allclose(g["r"], 0.5 * (edges[1:] + edges[:-1]))


def _simple_cubic(n, a):
    g = np.arange(n)
    s = (np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + 0.25) / n
    return _frame(np.eye(3) * n * a, s)


def test_rdf_of_a_simple_cubic_lattice_counts_its_shells():
    a, n = 1.1, 6
    frame = _simple_cubic(n, a)
    g = radial_distribution(frame, 1.9 * a, 39)  # the shells off the bin edges
    edges = g["r_edges"]
    shell = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    neighbours = g["g"] * shell * (frame.n - 1) / frame.box.volume
    # 6 at a, 12 at sqrt(2) a, 8 at sqrt(3) a (then 6 at 2a, beyond r_max), nothing between
    for dist, z in ((a, 6), (np.sqrt(2) * a, 12), (np.sqrt(3) * a, 8)):
        k = np.searchsorted(edges, dist) - 1
        assert neighbours[k] == pytest.approx(z, rel=1e-5)
    assert neighbours.sum() == pytest.approx(26, rel=1e-5)


def test_structure_factor_of_a_simple_cubic_lattice_has_bragg_peaks():
    a, n = 1.3, 4
    frame = _simple_cubic(n, a)
    q_max = 3 * 2 * np.pi / a + 0.2
    sq = structure_factor(frame, q_max, bins=60, vectors_per_bin=None)
    # the wave vectors of the cell, counted apart: 2 pi m / L, one of each ±m
    g = np.arange(-40, 41)
    m = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    q = 2 * np.pi * np.linalg.norm(m, axis=1) / (n * a)
    edges = sq["q_edges"]
    inside = (q > 0) & (q < edges[-1])
    all_counts = np.histogram(q[inside], bins=edges)[0] // 2
    bragg = inside & np.all(m % n == 0, axis=1)  # reciprocal lattice vectors of the crystal
    bragg_counts = np.histogram(q[bragg], bins=edges)[0] // 2
    assert np.array_equal(sq["n_vectors"], all_counts)
    # S = N on a Bragg vector, 0 on every other one: a bin's mean is N (Bragg / all)
    with np.errstate(invalid="ignore"):
        expect = frame.n * bragg_counts / all_counts
    ok = all_counts > 0
    np.testing.assert_allclose(sq["S"][ok], expect[ok], atol=1e-5 * frame.n)  # float32 sines
    assert np.all(np.isnan(sq["S"][~ok]))
    first = np.searchsorted(edges, 2 * np.pi / a) - 1
    assert bragg_counts[first] == 3 and sq["S"][first] > 0
    assert bragg_counts[:first].sum() == 0


def test_structure_factor_equals_a_pairwise_sum():
    rng = np.random.default_rng(5)
    n = 60
    s = rng.random((n, 3))
    frame = _frame(H_TILTED, s)
    sq = structure_factor(frame, 6.0, bins=12, vectors_per_bin=None)
    # S(q) = (1/N) sum_ij cos(q . r_ij), over the same wave vectors, binned by |q|
    recip = 2 * np.pi * np.linalg.inv(H_TILTED).T
    g = np.arange(-8, 9)
    m = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    qv = m @ recip.T
    qm = np.linalg.norm(qv, axis=1)
    keep = (qm > 0) & (qm < 6.0)
    qv, qm = qv[keep], qm[keep]
    x = frame.positions
    dx = x[:, None, :] - x[None, :, :]
    sk = np.array([np.cos(dx @ k).sum() / n for k in qv])
    b = np.searchsorted(sq["q_edges"], qm, side="right") - 1
    expect = np.array([sk[b == k].mean() if np.any(b == k) else np.nan for k in range(12)])
    np.testing.assert_allclose(sq["S"], expect, rtol=1e-5, atol=1e-5, equal_nan=True)
    assert np.array_equal(sq["n_vectors"], np.bincount(b, minlength=12) // 2)


def test_thinned_structure_factor_is_reproducible():
    rng = np.random.default_rng(2)
    frame = _frame(H_TILTED, rng.random((80, 3)))
    a = structure_factor(frame, 12.0, bins=10, vectors_per_bin=40, seed=3)
    b = structure_factor(frame, 12.0, bins=10, vectors_per_bin=40, seed=3)
    np.testing.assert_array_equal(a["S"], b["S"])
    full = structure_factor(frame, 12.0, bins=10, vectors_per_bin=None)
    crowded = full["n_vectors"] > 400
    assert crowded.sum() >= 3
    assert np.all(np.abs(a["n_vectors"][crowded] - 40) < 20)  # about 40 each
    assert np.array_equal(a["n_vectors"][full["n_vectors"] <= 40], full["n_vectors"][full["n_vectors"] <= 40])


def test_rotated_cell_gives_the_same_structure():
    rng = np.random.default_rng(8)
    s = rng.random((90, 3))
    upright = _frame(H_TILTED, s)
    c, sn = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, c, sn], [0, -sn, c]])
    turned = _frame(rot @ H_TILTED, s)  # a general cell, not upper triangular
    assert np.any(np.tril(turned.box.h, -1) != 0)
    g1, g2 = radial_distribution(upright, 2.5, 25), radial_distribution(turned, 2.5, 25)
    np.testing.assert_allclose(g1["g"], g2["g"], rtol=1e-4, atol=1e-4)
    s1 = structure_factor(upright, 8.0, 10, vectors_per_bin=None)
    s2 = structure_factor(turned, 8.0, 10, vectors_per_bin=None)
    np.testing.assert_allclose(s1["S"], s2["S"], rtol=1e-5, atol=1e-5, equal_nan=True)


def test_structure_record_and_bad_input():
    rng = np.random.default_rng(4)
    frame = _frame(H_TILTED, rng.random((50, 3)))
    rec = structure(frame, r_max=2.0, r_bins=20, q_max=8.0, q_bins=8)
    assert set(rec) >= {"timestep", "n_particles", "density", "r", "g", "q", "S", "n_vectors"}
    assert len(rec["r"]) == len(rec["g"]) == 20 and len(rec["q"]) == len(rec["S"]) == 8
    with pytest.raises(ParameterError) as e:
        radial_distribution(frame, r_max=3.0)  # beyond half the smallest width
    assert e.value.param == "r_max"
    bed = ja.Frame(0, ja.Box(h=H_TILTED, boundary=("pp", "pp", "fm")), frame.ids, frame.positions, frame.radii)
    with pytest.raises(InputError):
        structure_factor(bed)


def test_missing_freud_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "freud", None)
    rng = np.random.default_rng(4)
    with pytest.raises(ImportError, match="freud-analysis"):
        radial_distribution(_frame(H_TILTED, rng.random((20, 3))))
