"""Fabric tensors on networks whose tensors are known in closed form, and their behaviour
under rotation (the LAMMPS comparison is in test_network_vs_lammps.py)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import jamanalysis as ja
from jamanalysis.contacts import Contacts
from jamanalysis.fabric import FABRIC_KEYS, anisotropy, fabric_record, fabric_records, fabric_tensors, second_moment

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)


def _dev(t):
    return t - np.trace(t) / 3 * np.eye(3)


def test_contacts_along_one_axis():
    rij = np.array([[0, 0, 1.0], [0, 0, -0.9], [0, 0, 1.1]])
    t = fabric_tensors(rij, fn=np.array([1.0, 2.0, 3.0]), ft_mag=np.array([0.5, 0.0, 0.1]))
    uni = np.diag([-1.0, -1.0, 2.0]) / 3
    np.testing.assert_allclose(t["second_moment"], np.diag([0, 0, 1.0]), atol=1e-15)
    np.testing.assert_allclose(t["contact"], 7.5 * uni, atol=1e-14)
    # every contact has the same direction: each weighted tensor is proportional to n n
    for key in ("branch", "force_normal"):
        np.testing.assert_allclose(t[key], 7.5 * uni, atol=1e-14)
    # T / tr(N) = (sum ft) / (sum fn) times n n: a_t = 5 (0.6 / 6) dev(n n)
    np.testing.assert_allclose(t["force_tangential"], 5 * 0.1 * uni, atol=1e-14)
    assert anisotropy(t["contact"]) == pytest.approx(7.5)


def test_isotropic_network_with_anisotropic_forces():
    # one contact along each of ±x, ±y, ±z: a_c = 0, so every weight is 1 / N_c
    lengths = np.array([1.0, 1.0, 0.8, 0.8, 1.2, 1.2])
    fn = np.array([3.0, 3.0, 1.0, 1.0, 2.0, 2.0])
    ft = np.array([0.3, 0.3, 0.0, 0.0, 0.6, 0.6])
    t = fabric_tensors(AXES * lengths[:, None], fn, ft)
    np.testing.assert_allclose(t["second_moment"], np.eye(3) / 3, atol=1e-15)
    np.testing.assert_allclose(t["contact"], 0.0, atol=1e-14)
    d = np.diag([1.0, 0.8, 1.2])
    np.testing.assert_allclose(t["branch"], 7.5 * _dev(d) / np.trace(d), atol=1e-14)
    f = np.diag([3.0, 1.0, 2.0])
    np.testing.assert_allclose(t["force_normal"], 7.5 * _dev(f) / np.trace(f), atol=1e-14)
    np.testing.assert_allclose(t["force_tangential"], 5 * _dev(np.diag([0.3, 0.0, 0.6])) / np.trace(f), atol=1e-14)


def test_tensors_rotate_with_the_network():
    rng = np.random.default_rng(3)
    rij = rng.normal(size=(200, 3)) * np.array([1.0, 0.7, 1.4])
    fn = rng.random(200)
    ft = 0.3 * rng.random(200)
    rot = Rotation.from_euler("zyx", [0.4, -1.1, 2.0]).as_matrix()
    a = fabric_tensors(rij, fn, ft)
    b = fabric_tensors(rij @ rot.T, fn, ft)
    for key in ("second_moment", *FABRIC_KEYS):
        np.testing.assert_allclose(b[key], rot @ a[key] @ rot.T, atol=1e-13)
        assert np.trace(a[key]) == pytest.approx(1.0 if key == "second_moment" else 0.0, abs=1e-13)
    # the sign of a branch vector does not matter
    flip = np.where(rng.random(200) < 0.5, -1.0, 1.0)[:, None]
    c = fabric_tensors(rij * flip, fn, ft)
    for key in FABRIC_KEYS:
        np.testing.assert_allclose(c[key], a[key], atol=1e-14)
    np.testing.assert_allclose(second_moment(rij), a["second_moment"], atol=1e-15)


def test_anisotropy_of_an_axisymmetric_tensor():
    for alpha in (0.3, -1.7):
        assert anisotropy(alpha * np.diag([-1.0, -1.0, 2.0]) / 3) == pytest.approx(abs(alpha))
    assert anisotropy(np.eye(3)) == pytest.approx(0.0)  # only the deviatoric part counts
    assert anisotropy(None) is None


def test_record_without_forces_or_contacts():
    rij = AXES[:4] * 1.0
    c = Contacts(np.arange(4), np.arange(4) + 4, rij)
    rec = fabric_record(c)
    assert rec["n_contacts"] == 4
    assert len(rec["contact"]) == len(rec["branch"]) == len(rec["second_moment"]) == 6
    # xx, yy, zz, xy, xz, yz: contacts in the xy plane only
    assert rec["second_moment"] == pytest.approx([0.5, 0.5, 0.0, 0.0, 0.0, 0.0])
    assert rec["force_normal"] is None and rec["force_tangential"] is None
    assert rec["anisotropy"]["force_normal"] is None
    empty = fabric_record(c, np.zeros(4, dtype=bool))
    assert empty["n_contacts"] == 0 and all(empty[k] is None for k in FABRIC_KEYS)
    # zero normal forces: the force tensors are undefined, not 0/0
    z = fabric_record(Contacts(c.i, c.j, rij, np.zeros(4), np.zeros((4, 3))))
    assert z["force_normal"] is None and z["force_tangential"] is None and z["contact"] is not None


def test_analyze_record_has_fabric_of_all_and_of_the_backbone():
    # an fcc crystal (12 contacts each) in which one particle is too small to touch: the one
    # rattler, without contacts, so that the backbone has every contact
    a = np.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array([[i, j, k] for i in range(3) for j in range(3) for k in range(3)])
    x = ((g[:, None, :] + basis[None]).reshape(-1, 3)) * a
    n = len(x)
    box = ja.Box.from_lammps([0, 0, 0], [3 * a] * 3)
    radii = np.full(n, 0.5 * (1 + 1e-6))
    radii[7] = 0.3
    frame = ja.Frame(0, box, np.arange(1, n + 1), x, radii)
    rec = ja.analyze(frame, min_contacts=4)
    assert rec["n_rattlers"] == 1 and rec["n_contacts"] == 6 * n - 12
    # the cubic symmetry of fcc: an isotropic second moment
    assert rec["fabric"]["second_moment"] == pytest.approx([1 / 3] * 3 + [0.0] * 3, abs=1e-12)
    assert rec["fabric"]["contact"] == pytest.approx([0.0] * 6, abs=1e-11)
    assert rec["fabric_backbone"] == rec["fabric"]


def test_records_of_all_and_a_subset_in_one_pass():
    rng = np.random.default_rng(9)
    m = 300
    rij = rng.normal(size=(m, 3))
    c = Contacts(np.arange(m), np.arange(m) + m, rij, rng.random(m), 0.2 * rng.normal(size=(m, 3)))
    keep = rng.random(m) < 0.7
    both, sub = fabric_records(c, keep)
    assert both == fabric_record(c)
    assert sub == fabric_record(c, keep)
    assert sub["n_contacts"] == keep.sum() and sub != both
    same, again = fabric_records(c, np.ones(m, dtype=bool))
    assert same == again == both and again is not same
