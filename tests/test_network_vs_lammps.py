"""Fabric tensors and per-particle stress against LAMMPS's own computes on a packing LAMMPS
makes in the test (``data/inputs/network.in``: N = 200, Hertz-Mindlin with μ = 0.4,
compressed under nph/sphere tri in a tilted cell, then a static frame): ``compute fabric
radius contact branch force/normal force/tangential`` over all particles and over the
non-rattlers of ``compute rattlers/atom radius 4``, and ``compute stress/atom NULL pair``,
all of the same frame, written at ``%.17g``."""

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

import jamanalysis as ja
from jamanalysis.cli import main
from jamanalysis.fabric import FABRIC_KEYS
from lammps_cases import INPUTS, read_dump_frames, run_lammps

pytestmark = pytest.mark.lammps

MU = 0.4
STRESS = ("sxx", "syy", "szz", "sxy", "sxz", "syz")


@pytest.fixture(scope="module")
def case(lmp, tmp_path_factory):
    d = tmp_path_factory.mktemp("network")
    run_lammps(lmp, INPUTS / "network.in", d, {"seed": 1234, "mu": MU})
    lines = {}
    for line in (d / "fabric.txt").read_text().splitlines():
        words = line.split()
        lines[words[0]] = words[1:]
    ref = read_dump_frames(d / "stress.dump")[0]
    cols = ref["columns"]
    data = ref["data"]
    return {
        "dir": d, "atoms": d / "atoms.dump", "contacts": d / "contacts.dump", "step": int(lines["step"][0]),
        "fabric": np.array(lines["all"], dtype=float).reshape(4, 6),
        "fabric_backbone": np.array(lines["backbone"], dtype=float).reshape(4, 6),
        "ids": data[:, cols.index("id")].astype(np.int64),
        "stress": data[:, [cols.index(f"c_sa[{k}]") for k in range(1, 7)]],
        "rattler": data[:, cols.index("c_r4")] > 0.5,
    }


def _close(ours, ref, rel=1e-9):
    ours = np.asarray(ours, dtype=float)
    assert ours.shape == ref.shape
    scale = np.max(np.abs(ref))
    assert scale > 0
    err = np.max(np.abs(ours - ref)) / scale
    assert err <= rel, f"max deviation {err:.3g} of the largest component"


def test_the_case_is_a_real_frictional_network(case):
    frame, c = next(ja.iter_frames(case["atoms"], case["contacts"]))
    assert frame.timestep == case["step"]
    assert c.n > 2 * frame.n  # Z > 4
    assert np.max(c.ft_magnitude) > 0.1 * np.max(c.fn)  # real tangential forces
    assert case["rattler"].any()  # so the backbone is not all contacts
    assert not np.allclose(case["fabric"], case["fabric_backbone"])


def test_fabric_equals_compute_fabric(case):
    frame, c = next(ja.iter_frames(case["atoms"], case["contacts"]))
    rec = ja.analyze(frame, c, mu=MU)
    assert rec["rattler_rule"] == "kcore" and rec["min_contacts"] == 4
    for k, key in enumerate(FABRIC_KEYS):
        _close(rec["fabric"][key], case["fabric"][k])
        _close(rec["fabric_backbone"][key], case["fabric_backbone"][k])
    assert rec["fabric"]["n_contacts"] == rec["n_contacts"]
    # the backbone is the non-rattlers of rattlers/atom radius 4
    mask = ja.Packing(mu=MU).compute(frame, c).rattler
    assert np.array_equal(mask[frame.index_of(case["ids"])], case["rattler"])


def test_fabric_from_positions_has_contact_and_branch_only(case):
    frame = ja.read_frame(case["atoms"])
    rec = ja.analyze(frame, mu=MU)
    for k, key in enumerate(FABRIC_KEYS[:2]):
        _close(rec["fabric"][key], case["fabric"][k])
        _close(rec["fabric_backbone"][key], case["fabric_backbone"][k])
    assert rec["fabric"]["force_normal"] is None and rec["fabric"]["force_tangential"] is None
    assert rec["fabric"]["anisotropy"]["contact"] > 0


def _csv(path):
    with Path(path).open() as fh:
        return list(csv.DictReader(fh))


def test_per_particle_stress_equals_stress_atom(case, capsys):
    code = main(["analyze", str(case["atoms"]), "--contacts", str(case["contacts"]), "--mu", str(MU),
                 "--json", "rec.json", "--per-particle", "pp.csv"])
    assert code == 0, capsys.readouterr().err
    rows = _csv("pp.csv")
    by_id = {int(r["id"]): r for r in rows}
    ours = np.array([[float(by_id[i][s]) for s in STRESS] for i in case["ids"]])
    _close(ours, case["stress"])
    assert np.array_equal(np.array([by_id[i]["rattler"] == "1" for i in case["ids"]]), case["rattler"])
    xi = np.array([float(r["xi_max"]) for r in rows])
    assert 0 < xi.max() <= 1 + 1e-9


def test_per_particle_without_forces_has_empty_stress(case, capsys):
    assert main(["analyze", str(case["atoms"]), "--mu", str(MU), "--per-particle", "pp.csv"]) == 0
    rows = _csv("pp.csv")
    assert all(r["sxx"] == "" and r["xi_max"] == "" for r in rows)
    assert sum(int(r["z"]) for r in rows) > 0


def test_per_particle_dump_reads_back_in_lammps(case, lmp, capsys):
    code = main(["analyze", str(case["atoms"]), "--contacts", str(case["contacts"]), "--mu", str(MU),
                 "--per-particle", "pp.dump"])
    assert code == 0, capsys.readouterr().err
    # independent reader: the columns and LAMMPS's stress/atom
    fr = read_dump_frames(Path("pp.dump"))[0]
    cols = fr["columns"]
    assert cols == ["id", "type", "x", "y", "z", "radius", "contacts", "rattler", "xi_max", *STRESS]
    assert fr["box_header"][:3] == ["xy", "xz", "yz"]
    ids = fr["data"][:, 0].astype(np.int64)
    assert np.array_equal(ids, np.sort(ids)) and np.array_equal(ids, case["ids"])
    _close(fr["data"][:, [cols.index(s) for s in STRESS]], case["stress"])
    # the package's reader: the same cell and positions as the input dump
    src, back = ja.read_frame(case["atoms"]), ja.read_frame("pp.dump")
    assert np.array_equal(back.box.h, src.box.h) and np.array_equal(back.box.origin, src.box.origin)
    assert np.array_equal(back.positions, src.positions[src.index_of(back.ids)])
    # LAMMPS reads it: read_dump into a tilted box, the cell and atom count it reports
    Path("in.read").write_text(
        "units lj\natom_style sphere\nregion b prism 0 1 0 1 0 1 0 0 0\ncreate_box 1 b\n"
        f"read_dump pp.dump {case['step']} x y z box yes add keep\n"
        'print "got $(atoms) $(lx:%.17g) $(xy:%.17g) $(xz:%.17g) $(yz:%.17g)" file got.txt\n')
    subprocess.run(list(lmp) + ["-in", "in.read", "-log", "none", "-screen", "none"], check=True)
    n, lx, xy, xz, yz = Path("got.txt").read_text().split()[1:]
    assert int(n) == src.n
    np.testing.assert_allclose([float(lx), float(xy), float(xz), float(yz)],
                               [src.box.h[0, 0], *src.box.tilts], rtol=1e-14)
