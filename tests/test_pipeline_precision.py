"""Contacts from dumps written with few digits, against LAMMPS's own contact/atom: every
pair whose contact status differs from the simulation's lies in the rounding band the
record counts (``precision.ambiguous_pairs``).

One LAMMPS run writes the same frame three times: with LAMMPS's default float format
(``%g``, 6 significant digits), with ``%.4g`` (so that the rounding changes some pairs for
certain), and with ``%.17g`` (every digit), beside ``compute contact/atom`` and a contact
dump of that frame.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lammps_cases import read_dump_frames, run_lammps
from jamanalysis.cli import main
from jamanalysis.contacts import contacts_from_positions
from jamanalysis.io.dump import DumpReader
from jamanalysis.pipeline import iter_frames

pytestmark = pytest.mark.lammps
NRUN = 30000

# A polydisperse frictional packing compressed in a tilted cell, then one frame written
# three ways. d in [0.8, 1.2]; P = 1e-3 with k_n = 1 gives overlaps ~1e-3 of a diameter.
INPUT = """
units           lj
dimension       3
boundary        p p p
atom_style      sphere
atom_modify     map array
newton          on
comm_modify     vel yes
variable        L equal (${N}*PI/6.0*1.04/0.3)^(1.0/3.0)
variable        t equal 0.15*${L}
region          box prism 0 ${L} 0 ${L} 0 ${L} ${t} 0 0
create_box      1 box
create_atoms    1 random ${N} ${seed} NULL overlap 1.0 maxtry 200
variable        dran atom 0.8+0.4*random(0,1,${seed})
set             group all diameter v_dran
set             group all density 1.9098593171027440
pair_style      gran/hooke/history 1.0 1.0 0.5 0.5 0.3 1
pair_coeff      * *
neighbor        0.3 bin
neigh_modify    delay 0 every 1 check yes
timestep        0.02
fix             baro all nph/sphere tri 1e-3 1e-3 0.5 pchain 0 ptemp 1.0 drag 1.0
run             ${nrun}
unfix           baro
fix             nve all nve/sphere
compute         contact all contact/atom
compute         plocal all property/local patom1 patom2
compute         pair all pair/local dist force p1 p2 p3 p4
dump            g all custom 1 atoms_g.dump id type radius x y z
dump            g4 all custom 1 atoms_4g.dump id type radius x y z
dump_modify     g4 format float %.4g
dump            full all custom 1 atoms_17g.dump id type radius x y z
dump_modify     full format float %.17g
dump            ref all custom 1 ref.dump id c_contact
dump_modify     ref sort id
dump            local all local 1 contacts.dump c_plocal[1] c_plocal[2] c_pair[1] c_pair[2] c_pair[3] c_pair[4] c_pair[5] c_pair[6]
dump_modify     local format float %.17g
run             0
"""


@pytest.fixture(scope="module")
def written(lmp, tmp_path_factory):
    d = tmp_path_factory.mktemp("precision")
    (d / "in.precision").write_text(INPUT)
    run_lammps(lmp, d / "in.precision", d, dict(N=400, seed=31, nrun=NRUN))
    ref = read_dump_frames(d / "ref.dump")[0]
    cols = ref["columns"]
    z = dict(zip(ref["data"][:, cols.index("id")].astype(int), np.rint(ref["data"][:, cols.index("c_contact")])))
    return d, z


def _pairs(frame, contacts) -> set[tuple[int, int]]:
    a, b = frame.ids[contacts.i], frame.ids[contacts.j]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))


def _z(frame, contacts) -> dict[int, int]:
    return dict(zip(frame.ids.tolist(), contacts.counts(frame.n).tolist()))


def test_every_digit_reproduces_lammps_exactly(written):
    d, z_lammps = written
    frame, prec = next(DumpReader(d / "atoms_17g.dump").frames_and_precision("all"))
    c = contacts_from_positions(frame, precision=prec)
    assert prec.digits == 17 and prec.box_digits == 17
    assert _z(frame, c) == z_lammps
    assert c.precision["ambiguous_pairs"] == 0


@pytest.mark.parametrize("name, digits", [("atoms_g.dump", 6), ("atoms_4g.dump", 4)])
def test_the_band_covers_every_pair_the_rounding_changes(written, name, digits):
    d, z_lammps = written
    exact_frame, exact_prec = next(DumpReader(d / "atoms_17g.dump").frames_and_precision("all"))
    exact = _pairs(exact_frame, contacts_from_positions(exact_frame, precision=exact_prec))
    frame, prec = next(DumpReader(d / name).frames_and_precision("all"))
    assert prec.digits == digits
    c = contacts_from_positions(frame, precision=prec)
    changed = exact ^ _pairs(frame, c)
    ambiguous = c.precision["ambiguous_pairs"]
    assert len(changed) <= ambiguous
    # each changed pair is within its band, in the rounded numbers the file holds
    index = {int(p): k for k, p in enumerate(frame.ids)}
    i = np.array([index[a] for a, _ in sorted(changed)], dtype=np.int64)
    j = np.array([index[b] for _, b in sorted(changed)], dtype=np.int64)
    if changed:
        rij = frame.box.minimum_image(frame.positions[i] - frame.positions[j])
        gap = np.abs(np.linalg.norm(rij, axis=1) - (frame.radii[i] + frame.radii[j]))
        band = prec.pair_band(frame.box, frame.positions[i], frame.positions[j], frame.radii[i],
                              frame.radii[j], rij)
        assert np.all(gap <= band)
    # against LAMMPS's contact/atom: the per-particle counts differ by at most two per
    # ambiguous pair (one for each of its particles)
    z = _z(frame, c)
    assert sum(abs(z[k] - z_lammps[k]) for k in z) <= 2 * ambiguous
    if digits == 4:
        assert changed, "%.4g should move some pair across contact (the test would prove nothing)"
        assert ambiguous > 0
    # and the band is no wider than the format allows: a D-digit coordinate below 10**E is
    # within 0.5e(E-D) of the exact one, a radius below 1 within 0.5e(-D), so every
    # ambiguous pair lies within tol of contact, counted here with radii grown and shrunk
    e_x = 0.5 * 10.0 ** (np.floor(np.log10(np.abs(frame.positions).max())) - digits + 1)
    tol = 1.01 * (2 * np.sqrt(3.0) * e_x + 2 * 0.5 * 10.0 ** -digits)
    near = []
    for grow in (0.5 * tol, -0.5 * tol):
        g = type(frame)(frame.timestep, frame.box, frame.ids, frame.positions, frame.radii + grow)
        near.append(contacts_from_positions(g).n)
    assert ambiguous <= near[0] - near[1]


def test_contact_dump_with_a_g_atom_dump_is_read_and_counted(written):
    # the contact dump's distances (every digit) disagree with the %g positions by their
    # rounding: not an error; the rows the rounding cannot decide are counted
    d, z_lammps = written
    (f, c), = list(iter_frames(d / "atoms_4g.dump", d / "contacts.dump"))
    assert c.precision["digits"] == 4 and c.precision["ambiguous_pairs"] >= 0
    z = _z(f, c)
    assert sum(abs(z[k] - z_lammps[k]) for k in z) <= 2 * c.precision["ambiguous_pairs"]


def test_json_precision_field_and_note(written, capsys):
    d, _ = written
    assert main(["analyze", str(d / "atoms_4g.dump"), "--json", "out.json"]) == 0
    rec = json.loads(Path("out.json").read_text())
    assert rec["precision"]["digits"] == 4 and rec["precision"]["box_digits"] == 17
    assert rec["precision"]["ambiguous_pairs"] > 0
    err = capsys.readouterr().err
    assert "4 significant digits" in err and "%.17g" in err
    assert main(["analyze", str(d / "atoms_17g.dump"), "--json", "full.json"]) == 0
    full = json.loads(Path("full.json").read_text())
    assert full["precision"] == {"digits": 17, "box_digits": 17, "ambiguous_pairs": 0}
    assert not any("significant digits" in n for n in full["notes"])
