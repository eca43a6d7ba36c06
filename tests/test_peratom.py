"""Per-particle stress and mobilization on contacts worked out by hand, and the per-particle
dump for every kind of cell (the LAMMPS comparison is in test_network_vs_lammps.py)."""

import numpy as np
import pytest

import jamanalysis as ja
from jamanalysis.contacts import Contacts
from jamanalysis.peratom import (PER_PARTICLE_COLUMNS, per_particle_csv, per_particle_dump_frame,
                                 per_particle_table, stress_per_particle, xi_max_per_particle)


def _two_contacts():
    # particles 0-1 along x (F_n = 2, tangential 0.5 along y), 1-2 along z (F_n = 1, no F_t)
    i, j = np.array([0, 1]), np.array([1, 2])
    rij = np.array([[-0.9, 0.0, 0.0], [0.0, 0.0, -1.0]])  # r_i - r_j
    fn = np.array([2.0, 1.0])
    ft = np.array([[0.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    return Contacts(i, j, rij, fn, ft)


def test_stress_of_two_contacts_by_hand():
    c = _two_contacts()
    s = stress_per_particle(4, c)
    # contact 0-1: F on 0 from 1 is F_n r_hat (r_hat = -x) + F_t: (-2, 0.5, 0);
    # r x F: xx = (-0.9)(-2) = 1.8, xy = (-0.9)(0.5) = -0.45; each particle gets -1/2 of it
    # contact 1-2: r = (0, 0, -1), F = (0, 0, -1): zz = 1
    want0 = np.array([-0.9, 0, 0, 0.225, 0, 0])
    want2 = np.array([0, 0, -0.5, 0, 0, 0])
    np.testing.assert_allclose(s[0], want0, atol=1e-15)
    np.testing.assert_allclose(s[1], want0 + want2, atol=1e-15)
    np.testing.assert_allclose(s[2], want2, atol=1e-15)
    np.testing.assert_array_equal(s[3], 0.0)
    # summed: -V times the contact pressure tensor, in LAMMPS order
    p = ja.contact_pressure_tensor(c.rij, c.forces, 1.0)
    np.testing.assert_allclose(s.sum(axis=0), -p[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]], atol=1e-15)


def test_xi_max_by_hand():
    c = _two_contacts()
    xi = xi_max_per_particle(4, c, mu=0.5)
    np.testing.assert_allclose(xi, [0.5, 0.5, 0.0, 0.0])  # 0.5 / (0.5 * 2); particle 3 has none
    with pytest.raises(ValueError):
        xi_max_per_particle(3, Contacts(c.i, c.j, c.rij), 0.5)


def _frame(h, x, types=None):
    n = len(x)
    return ja.Frame(7, ja.Box(h=h, origin=np.array([1.0, -2.0, 0.5])), np.array([30, 10, 20, 40][:n]),
                    np.asarray(x, dtype=float), np.full(n, 0.5), types=types)


def test_table_and_csv():
    c = _two_contacts()
    frame = _frame(np.eye(3) * 5.0, np.zeros((4, 3)))
    z = c.counts(4)
    table = per_particle_table(frame, c, z, np.array([False, False, False, True]), mu=0.5)
    assert list(table) == list(PER_PARTICLE_COLUMNS)
    text = per_particle_csv([(frame, table)], multi=False).splitlines()
    assert text[0] == "id,z,rattler,xi_max,sxx,syy,szz,sxy,sxz,syz"
    assert text[1].split(",")[:4] == ["30", "1", "0", "0.5"]
    assert float(text[2].split(",")[6]) == -0.5  # szz of id 10
    # no forces, no mu: those columns empty; multi-frame: timestep first
    bare = per_particle_table(frame, Contacts(c.i, c.j, c.rij), z, np.zeros(4, bool), mu=None)
    assert bare["xi_max"] is None and bare["sxx"] is None
    rows = per_particle_csv([(frame, bare)], multi=True).splitlines()
    assert rows[0].startswith("timestep,id,") and rows[1] == "7,30,1,0,,,,,,,"


@pytest.mark.parametrize("h", [np.diag([5.0, 6.0, 7.0]),
                               np.array([[5.0, 0.7, -0.4], [0.0, 6.0, 0.3], [0.0, 0.0, 7.0]]),
                               np.array([[5.0, 0.7, -0.4], [0.4, 6.0, 0.3], [-0.2, 0.1, 7.0]])])
def test_dump_reads_back_with_the_same_cell(h, tmp_path):
    c = _two_contacts()
    x = np.array([[1.5, -1.0, 1.0], [2.0, 0.0, 3.0], [3.3, 1.0, 2.0], [4.0, 2.0, 6.0]])
    frame = _frame(h, x, types=np.array([2, 1, 1, 3]))
    table = per_particle_table(frame, c, c.counts(4), np.array([False, False, False, True]), mu=0.5)
    path = tmp_path / "pp.dump"
    path.write_text(per_particle_dump_frame(frame, table))
    back = ja.DumpReader(path, extra=["contacts", "rattler", "xi_max", "sxx", "sxy"]).read("last")
    assert back.timestep == 7
    np.testing.assert_array_equal(back.box.h, frame.box.h)
    np.testing.assert_array_equal(back.box.origin, frame.box.origin)
    assert list(back.ids) == [10, 20, 30, 40]  # sorted by id
    order = np.argsort(frame.ids)
    np.testing.assert_array_equal(back.positions, x[order])
    np.testing.assert_array_equal(back.types, [1, 1, 2, 3])
    np.testing.assert_array_equal(back.extra["contacts"], c.counts(4)[order])
    np.testing.assert_array_equal(back.extra["sxy"], stress_per_particle(4, c)[order, 3])
