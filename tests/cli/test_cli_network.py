"""`jamanalyze analyze`: the fabric fields of the JSON, `--per-particle` as CSV and as a
LAMMPS dump (every frame of `--frame all`), and `--structure`."""

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import jamanalysis as ja
from jamanalysis.cli import main
from conftest import DATA
from dumpgen import atom_frame_text, fcc, local_frame_text, write

EXAMPLE = DATA / "example"
FABRIC = {"contact", "branch", "force_normal", "force_tangential"}


def test_json_has_fabric_of_all_contacts_and_of_the_backbone(capsys):
    code = main(["analyze", str(EXAMPLE / "atoms.dump"), "--contacts", str(EXAMPLE / "contacts.dump"),
                 "--mu", "0.2", "--json", "out.json"])
    assert code == 0, capsys.readouterr().err
    rec = json.loads(Path("out.json").read_text())
    for key in ("fabric", "fabric_backbone"):
        assert FABRIC <= set(rec[key])
        for t in FABRIC:
            assert len(rec[key][t]) == 6
            assert sum(rec[key][t][:3]) == pytest.approx(0.0, abs=1e-12)  # traceless
        assert sum(rec[key]["second_moment"][:3]) == pytest.approx(1.0)
    assert rec["fabric"]["n_contacts"] == rec["n_contacts"]
    assert rec["fabric_backbone"]["n_contacts"] == round(rec["Z"] * (rec["n_particles"] - rec["n_rattlers"]) / 2)
    # without a contact dump: the geometric tensors only
    assert main(["analyze", str(EXAMPLE / "atoms.dump"), "--mu", "0.2", "--json", "geo.json"]) == 0
    geo = json.loads(Path("geo.json").read_text())
    assert geo["fabric"]["contact"] == pytest.approx(rec["fabric"]["contact"], abs=1e-14)
    assert geo["fabric"]["force_normal"] is None and geo["fabric_backbone"]["force_tangential"] is None


def test_per_particle_csv_columns(capsys):
    code = main(["analyze", str(EXAMPLE / "atoms.dump"), "--contacts", str(EXAMPLE / "contacts.dump"),
                 "--mu", "0.2", "--json", "out.json", "--per-particle", "pp.csv"])
    assert code == 0, capsys.readouterr().err
    rec = json.loads(Path("out.json").read_text())
    with Path("pp.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["id", "z", "rattler", "xi_max", "sxx", "syy", "szz", "sxy", "sxz", "syz"]
    # the per-particle stresses add up to -V times the contact pressure tensor
    v = rec["volume"]
    for c in ("xx", "yy", "zz", "xy", "xz", "yz"):
        total = sum(float(r["s" + c]) for r in rows)
        assert total == pytest.approx(-v * rec["pressure_tensor"][c], rel=1e-9, abs=1e-12)
    xi = np.array([float(r["xi_max"]) for r in rows])
    z = np.array([int(r["z"]) for r in rows])
    assert np.all(xi[z == 0] == 0) and 0 < xi.max() <= 1 + 1e-9


def _frames(tmp_path):
    a = np.sqrt(2.0)
    x = fcc(3, a)
    n, L = len(x), 3 * a
    text = ctext = ""
    for ts in (0, 50):
        rows = np.column_stack([np.arange(1, n + 1), np.full(n, 0.5 * (1 + 1e-6)), x + 1e-3 * ts])
        text += atom_frame_text(ts, [0, 0, 0], [L, L, L], ["id", "radius", "x", "y", "z"], rows, tilt=(0.3, 0, 0))
        ctext += local_frame_text(ts, [0, 0, 0], [L, L, L], ["c_1[1]", "c_1[2]"], [[1, 2]], tilt=(0.3, 0, 0))
    return write(tmp_path / "a.dump", text), write(tmp_path / "c.dump", ctext)


def test_per_particle_dump_of_every_frame(tmp_path, capsys):
    atoms, _ = _frames(tmp_path)
    code = main(["analyze", str(atoms), "--frame", "all", "--min-contacts", "0", "--per-particle", "pp.dump",
                 "--json", "all.json"])
    assert code == 0, capsys.readouterr().err
    recs = json.loads(Path("all.json").read_text())
    frames = list(ja.DumpReader("pp.dump", extra=["contacts", "rattler"]))
    src = list(ja.DumpReader(atoms))
    assert [f.timestep for f in frames] == [0, 50]
    for got, want, rec in zip(frames, src, recs):
        assert np.array_equal(got.box.h, want.box.h)
        assert np.array_equal(got.positions, want.positions)
        assert got.extra["contacts"].sum() == 2 * rec["n_contacts"] > 0
        assert np.array_equal(got.extra["contacts"], ja.contacts_from_positions(want).counts(want.n))
    with pytest.raises(ja.InputError, match="sxx"):  # no forces: the stress columns left out
        ja.DumpReader("pp.dump", extra=["sxx"]).read("last")
    # CSV of every frame: a leading timestep column
    assert main(["analyze", str(atoms), "--frame", "all", "--min-contacts", "0", "--per-particle", "pp.csv"]) == 0
    with Path("pp.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["timestep"] for r in rows} == {"0", "50"} and rows[0]["sxx"] == ""


def test_structure_json(capsys):
    pytest.importorskip("freud")
    code = main(["analyze", str(EXAMPLE / "atoms.dump"), "--mu", "0.2", "--structure", "s.json"])
    assert code == 0, capsys.readouterr().err
    rec = json.loads(Path("s.json").read_text())
    r, g = np.array(rec["r"]), np.array(rec["g"])
    assert rec["n_particles"] == 500
    # monodisperse d = 1: nothing inside a diameter (up to the overlaps), the first peak at contact
    assert np.all(g[r < 0.98] == 0) and 0.98 < r[np.argmax(g)] < 1.04
    q = np.array(rec["q"])
    s = np.array([np.nan if v is None else v for v in rec["S"]])
    assert 5.5 < q[np.nanargmax(s)] < 8.0  # the main peak near 2 pi / d


def test_structure_without_freud_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "freud", None)
    code = main(["analyze", str(EXAMPLE / "atoms.dump"), "--structure", "s.json", "--json", "out.json"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("jamanalyze: error: --structure:") and "freud-analysis" in err
    assert len(err.strip().splitlines()) == 1
    assert not Path("s.json").exists() and not Path("out.json").exists()
