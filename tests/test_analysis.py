"""Analyses against second algorithms and analytic cases: rattlers, mobilization, stress."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

import jamanalysis as ja
from jamanalysis.analysis import remove_rattlers, mobilization
from jamanalysis.box import Box
from jamanalysis.contacts import Contacts
from jamanalysis.errors import ParameterError
from jamanalysis.frame import Frame


def _one_at_a_time(n, pairs, k):
    """Second algorithm: remove one under-coordinated particle at a time (the k-core)."""
    alive = set(range(n))
    nbrs = {a: set() for a in range(n)}
    for a, b in pairs:
        nbrs[a].add(b)
        nbrs[b].add(a)
    changed = True
    while changed:
        changed = False
        for a in sorted(alive):
            if len(nbrs[a] & alive) < k:
                alive.discard(a)
                changed = True
                break
    out = np.ones(n, dtype=bool)
    out[list(alive)] = False
    return out


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 40), data=st.data(), k=st.integers(0, 7))
def test_rattlers_match_sequential_removal(n, data, k):
    all_pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    pairs = data.draw(st.lists(st.sampled_from(all_pairs), unique=True, max_size=120)) if all_pairs else []
    i = np.array([p[0] for p in pairs], dtype=np.int64)
    j = np.array([p[1] for p in pairs], dtype=np.int64)
    mask, _ = remove_rattlers(n, i, j, k)
    assert np.array_equal(mask, _one_at_a_time(n, pairs, k))


def test_rattler_cascade_on_a_chain():
    # a ring where every particle has 2 contacts plus a dangling tail: with k=2 the tail
    # unravels one particle per round; with k=3 everything goes (cascade)
    ring = [(a, (a + 1) % 6) for a in range(6)]
    tail = [(0, 6), (6, 7), (7, 8)]
    pairs = np.array(ring + tail)
    mask, rounds = remove_rattlers(9, pairs[:, 0], pairs[:, 1], 2)
    assert mask.tolist() == [False] * 6 + [True] * 3
    assert rounds == 3
    mask, _ = remove_rattlers(9, pairs[:, 0], pairs[:, 1], 3)
    assert mask.all()


def _two_sphere_frame(overlap=0.01, v=None):
    box = Box.from_lammps([0, 0, 0], [10, 10, 10])
    pos = np.array([[5.0, 5.0, 5.0], [5.0 + 1.0 - overlap, 5.0, 5.0]])
    return Frame(0, box, np.array([1, 2]), pos, np.array([0.5, 0.5]), masses=np.array([1.0, 1.0]),
                 velocities=v)


def test_pressure_of_two_overlapping_spheres():
    # Hookean normal force k_n δ along the x axis: only P_xx = -(x1-x2) F / V, positive
    f = _two_sphere_frame(0.01)
    r = 1.0 - 0.01
    c = Contacts(np.array([0]), np.array([1]), np.array([[-r, 0.0, 0.0]]),
                 fn=np.array([0.01]), ft=np.array([[0.0, 0.002, 0.0]]))
    rec = ja.analyze(f, c, mu=0.5, min_contacts=1)
    V = 1000.0
    assert_allclose(rec["pressure_tensor"]["xx"], r * 0.01 / V, rtol=1e-14)
    # force on 1 from 2 is (-0.01, 0.002, 0): P_xy = r_x F_y / V = (-r)(0.002)/V
    assert_allclose(rec["pressure_tensor"]["xy"], -r * 0.002 / V, rtol=1e-14)
    assert rec["pressure_tensor"]["yy"] == 0.0
    assert_allclose(rec["pressure"], r * 0.01 / V / 3, rtol=1e-14)
    assert_allclose(rec["f_slide"], 0.0)
    # mobilization: |F_t| / (mu F_n) = 0.002 / 0.005 = 0.4: all in the bin holding 0.4
    p, e = np.array(rec["mobilization"]["p"]), np.array(rec["mobilization"]["edges"])
    i = int(np.flatnonzero(p)[0])
    assert p.sum() == pytest.approx(1.0) and p[i] == 1.0 and e[i] <= 0.4 < e[i + 1]


def test_kinetic_pressure_tensor():
    v = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 3.0]])
    f = _two_sphere_frame(v=v)
    rec = ja.analyze(f, mu=0.1, min_contacts=0)
    k = rec["kinetic_pressure_tensor"]
    assert_allclose([k["xx"], k["yy"], k["zz"], k["xy"], k["xz"], k["yz"]],
                    np.array([1.0, 5.0, 9.0, 2.0, 0.0, -3.0]) / 1000.0, rtol=1e-14)
    assert rec["pressure"] is None  # no contact forces: no total pressure


def test_mobilization_histogram_and_slide_fraction():
    fn = np.array([1.0, 1.0, 2.0, 1.0, -1.0])
    ft = np.array([0.1, 0.0985, 0.05, 0.0, 0.1000000001])  # mu = 0.1: xi = 1, .985, .25, 0, ~1
    m = mobilization(fn, ft, 0.1, bins=4, slide_tol=0.01)
    # 4 equal bins on [0, 0.99), then the f_slide band [0.99, 1]
    assert m["edges"] == pytest.approx([0.0, 0.2475, 0.495, 0.7425, 0.99, 1.0], abs=1e-15)
    assert m["f_slide"] == pytest.approx(2 / 5)
    assert m["p"] == pytest.approx([0.2, 0.2, 0.0, 0.2, 0.4])
    assert sum(m["p"]) == pytest.approx(1.0)


def _xi_contacts(xi, mu=0.5):
    """Contacts with the given mobilizations ξ (F_n of both signs, as engines write them)."""
    xi = np.asarray(xi, dtype=float)
    fn = np.linspace(1.0, 3.0, xi.size) * np.where(np.arange(xi.size) % 2, -1.0, 1.0)
    return fn, xi * mu * np.abs(fn), mu


@pytest.mark.parametrize("tol", [0.01, 0.05])
def test_mobilization_default_bins_end_in_the_slide_band(tol):
    m = mobilization(*_xi_contacts([0.5]), slide_tol=tol)
    e = np.array(m["edges"])
    assert e[0] == 0.0 and e[-1] == 1.0 and np.all(np.diff(e) > 0)
    assert e[-2] == pytest.approx(1.0 - tol, abs=1e-15)  # the last bin is [1 - tol, 1]
    assert len(m["p"]) == e.size - 1
    assert np.diff(e)[:-1] == pytest.approx(0.01, abs=1e-12)  # 0.01 bins below the band
    assert e.size - 1 == {0.01: 100, 0.05: 96}[tol]


def test_mobilization_last_bin_is_f_slide():
    # 10 contacts: 3 at the Coulomb limit, 1 at 0.995 (in the band for tol 0.01),
    # 1 just below the band, the rest well below
    xi = [1.0, 1.0, 1.0, 0.995, 0.985, 0.7, 0.5, 0.3, 0.1, 0.0]
    m = mobilization(*_xi_contacts(xi), slide_tol=0.01)
    assert m["f_slide"] == pytest.approx(0.4)
    assert m["p"][-1] == m["f_slide"]
    assert sum(m["p"]) == pytest.approx(1.0, abs=1e-14)
    p, e = np.array(m["p"]), np.array(m["edges"])
    assert p[np.searchsorted(e, 0.985, side="right") - 1] == pytest.approx(0.1)  # [0.98, 0.99)
    assert p[0] == pytest.approx(0.1)  # ξ = 0
    # a wider band takes 0.985 in too
    m5 = mobilization(*_xi_contacts(xi), slide_tol=0.05)
    assert m5["f_slide"] == pytest.approx(0.5) and m5["p"][-1] == m5["f_slide"]
    # rounding above the cap is clipped into the band and counted as sliding
    m = mobilization(*_xi_contacts([1.0 + 1e-9, 0.2]))
    assert m["p"][-1] == m["f_slide"] == 0.5


def test_mobilization_rejects_bad_parameters():
    fn, ft, mu = _xi_contacts([0.5])
    with pytest.raises(ParameterError) as e:
        mobilization(fn, ft, mu, slide_tol=1.0)
    assert e.value.param == "slide_tol"
    with pytest.raises(ParameterError) as e:
        mobilization(fn, ft, mu, bins=0)
    assert e.value.param == "bins"
    empty = mobilization(np.zeros(0), np.zeros(0), mu)
    assert len(empty["p"]) == len(empty["edges"]) - 1 and np.isnan(empty["f_slide"])


def test_all_rattlers_is_reported_not_zero_phi():
    f = _two_sphere_frame()
    with pytest.warns(ja.RattlerCascadeWarning):
        rec = ja.analyze(f, mu=0.0)
    assert rec["rattler_cascade"] is True
    assert rec["phi"] is None and rec["Z"] is None
    assert rec["phi_all"] > 0


def _cascade_warnings(fn):
    """Run ``fn`` with every warning recorded; returns (its value, the cascade warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = fn()
    return value, [w for w in caught if issubclass(w.category, ja.RattlerCascadeWarning)]


def test_cascade_warns_once_by_default_and_not_when_quiet():
    f = _two_sphere_frame()  # one contact each: the frictionless rule z_i < 6 removes both
    p, caught = _cascade_warnings(lambda: ja.Packing(mu=0.0).compute(f))
    assert len(caught) == 1
    assert caught[0].filename == __file__  # points at the caller of compute
    assert p.rattler_cascade is True
    assert str(caught[0].message) == p.cascade_note
    assert p.record["notes"].count(p.cascade_note) == 1
    rec, caught = _cascade_warnings(lambda: ja.analyze(f, mu=0.0))
    assert len(caught) == 1 and caught[0].filename == __file__
    assert str(caught[0].message) in rec["notes"]

    # quiet: no warning at all, the record reports the same cascade
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = ja.Packing(mu=0.0, warn=False).compute(f)
        qrec = ja.analyze(f, mu=0.0, warn=False)
    assert q.rattler_cascade is True and q.cascade_note == p.cascade_note
    assert q.record["notes"] == p.record["notes"] == qrec["notes"]
    assert qrec["rattler_cascade"] is True and set(qrec) == set(rec)


def test_no_cascade_no_warning_no_note():
    f = _two_sphere_frame()
    p, caught = _cascade_warnings(lambda: ja.Packing(mu=0.5, min_contacts=1).compute(f))
    assert caught == [] and p.rattler_cascade is False and p.cascade_note is None
    assert not any("cascade" in n for n in p.record["notes"])


# --------------------------------------------------------------------------- thin cells
def test_thin_cell_is_analysed_and_noted():
    # the final frame of a stress-controlled LAMMPS run (N = 200, mu = 0.2, P = 1e-2) in a
    # cell 1.79 thin against d = 1: rounding fractional coordinates missed 53 of its 596
    # contacts, so the contact dump's distances disagreed with the positions
    from pathlib import Path

    from jamanalysis.pipeline import iter_frames

    data = Path(__file__).resolve().parent / "data"
    f, c = next(iter_frames(data / "thin_tilted_cell_atoms.dump.gz", data / "thin_tilted_cell_contacts.dump.gz"))
    from_dump = ja.Packing(mu=0.2).compute(f, c)
    from_positions = ja.Packing(mu=0.2).compute(f)
    for p in (from_dump, from_positions):
        assert p.record["n_contacts"] == 596 and p.Z_all == pytest.approx(2 * 596 / 200, rel=1e-15)
        note = p.thin_cell_note
        assert note in p.record["notes"]
        assert "width 1.78933 < 2 x 1" in note and "no pair here does" in note
    assert from_dump.Z == from_positions.Z
    assert_allclose(from_dump.record["pressure"], 1e-2, rtol=1e-4)  # the run's target pressure


def test_thin_cell_note_counts_the_contacts_left_out():
    # x periodic with L = 1.5, R = 0.5: 0.7 apart one way and 0.8 the other, and each
    # particle 1.5 from its own image: one pair, one further image contact
    x = np.array([[0.2, 5.0, 5.0], [0.9, 5.0, 5.0]])
    f = Frame(0, Box.from_lammps([0, 0, 0], [1.5, 10, 10]), np.array([1, 2]), x, np.full(2, 0.5))
    rec = ja.analyze(f, mu=0.0, min_contacts=0)
    assert rec["n_contacts"] == 1
    (note,) = [n for n in rec["notes"] if "thinner" in n]
    assert "width 1.5 < 2 x 1" in note and "1 such contact(s)" in note
    # unknown for contacts that do not say
    p = ja.Packing(mu=0.0, min_contacts=0).compute(f, Contacts(np.array([0]), np.array([1]), np.array([[-0.7, 0, 0]])))
    assert "not known" in p.thin_cell_note
    # a cell wide enough has no such note
    f.box = Box.from_lammps([0, 0, 0], [2.0, 10, 10])
    p = ja.Packing(mu=0.0, min_contacts=0).compute(f)
    assert p.thin_cell_note is None and not any("thinner" in n for n in p.record["notes"])
