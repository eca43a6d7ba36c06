"""``jamanalyze moduli``: a run directory (strain probes on LAMMPS beside the stiffness
route) and dumps (the stiffness route alone), the JSON it writes, the progress lines,
and its refusals (exit 2, one line).

The packings are real LAMMPS runs (method I, P = 1e-2, case iii): N = 100 frictionless
for the fast tests, N = 300 with μ = 0.2 for the full command (``-m slow``)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from jamanalysis.moduli import moduli
from jamanalysis.pipeline import iter_frames
from probe_cases import jam  # noqa: F401 (a fixture)
from probe_cases import make_lammps_run as _make

pytestmark = pytest.mark.lammps



@pytest.fixture(scope="module")
def small(lmp, tmp_path_factory):
    return _make(lmp, tmp_path_factory, "small", n=100, mu=0.0, drag=1.0, seed=11)


@pytest.fixture(scope="module")
def frictional(lmp, tmp_path_factory):
    return _make(lmp, tmp_path_factory, "mu02", n=300, mu=0.2, seed=2)


def test_hessian_route_of_run_and_of_dumps(jam, small, tmp_path):
    """``--route hessian`` of the run and the dump form give the stiffness route of the
    final state, as a direct call does."""
    code, out, err = jam("moduli", small, "--route", "hessian", "--json", tmp_path / "run.json")
    assert code == 0, err
    assert "K " in out and "G " in out
    a = json.loads((tmp_path / "run.json").read_text())
    frame, cont = next(iter_frames(small / "final" / "atoms.dump", small / "final" / "contacts.dump"))
    m = moduli(frame, cont, kn=1.0, kt=1.0, mu=0.0)
    assert a["bulk_modulus"] == {"hessian": pytest.approx(m["K"], rel=1e-12)}
    assert a["shear_modulus"]["hessian"] == pytest.approx(m["G"], rel=1e-12)
    assert np.allclose(a["stiffness_tensor"]["hessian"], m["C"], rtol=0, atol=1e-14)
    assert a["Z"] == pytest.approx(m["Z"])
    code, out, err = jam("moduli", small / "final" / "atoms.dump", "--contacts", small / "final" / "contacts.dump",
                         "--mu", "0", "--kn", "1", "--kt", "1", "--json", "-")
    assert code == 0, err
    b = json.loads(out)
    assert b["bulk_modulus"] == a["bulk_modulus"] and b["affine"] == a["affine"]
    assert b["stiffness_tensor"] == a["stiffness_tensor"]


def _one_line_error(code, err, *words):
    assert code == 2
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("jamanalyze: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]


def test_refusals(jam, small, tmp_path):
    _one_line_error(*jam("moduli", tmp_path)[::2], "not a run directory")
    _one_line_error(*jam("moduli", tmp_path / "absent")[::2], "no such file")
    broken = tmp_path / "nofinal"
    shutil.copytree(small, broken)
    (broken / "final" / "atoms.dump").unlink()
    _one_line_error(*jam("moduli", broken, "--route", "hessian")[::2], "no final state")
    _one_line_error(*jam("moduli", broken)[::2], "no final state")
    atoms, contacts = small / "final" / "atoms.dump", small / "final" / "contacts.dump"
    _one_line_error(*jam("moduli", atoms, "--mu", "0")[::2], "--contacts")
    _one_line_error(*jam("moduli", atoms, "--contacts", contacts)[::2], "--mu")
    _one_line_error(*jam("moduli", atoms, "--contacts", contacts, "--mu", "0", "--route", "probe")[::2],
                    "run directory")
    _one_line_error(*jam("moduli", small, "--mu", "0.2")[::2], "--mu")
    _one_line_error(*jam("moduli", small, "--strain", "0.5")[::2], "--strain")
    _one_line_error(*jam("moduli", small, "--strain", "-1e-6")[::2], "--strain")
    _one_line_error(*jam("moduli", small, "--route", "hessian", "--slide-tol", "1.5")[::2], "--slide-tol")
    # a contact dump without forces
    rows = []
    for line in contacts.read_text().splitlines():
        if line.startswith("ITEM: ENTRIES"):
            rows.append("ITEM: ENTRIES c_jam_plocal[1] c_jam_plocal[2]")
        elif len(line.split()) == 8:
            rows.append(" ".join(line.split()[:2]))
        else:
            rows.append(line)
    bare = tmp_path / "bare.dump"
    bare.write_text("\n".join(rows) + "\n")
    _one_line_error(*jam("moduli", atoms, "--contacts", bare, "--mu", "0")[::2], "no forces")
    # the output file is checked before any work
    _one_line_error(*jam("moduli", small, "--json", tmp_path / "no" / "dir.json")[::2], "does not exist")


@pytest.mark.slow
def test_full_command_frictional(jam, frictional, tmp_path):
    """Both routes on N = 300, μ = 0.2: they agree within 5 %, the probes are linear, the
    JSON holds the whole report and the progress went to stderr."""
    out_json = tmp_path / "moduli.json"
    code, out, err = jam("moduli", frictional, "--json", out_json)
    assert code == 0, err
    res = json.loads(out_json.read_text())
    for key in ("bulk_modulus", "shear_modulus", "affine", "stiffness_tensor", "linearity", "sliding_contacts",
                "relative_difference", "Z", "pressure", "notes", "quench", "timings"):
        assert key in res, key
    assert set(res["bulk_modulus"]) == {"strain_probe", "hessian"}
    assert np.shape(res["stiffness_tensor"]["strain_probe"]) == (6, 6)
    assert np.shape(res["stiffness_tensor"]["hessian"]) == (6, 6)
    assert not res["sliding_contacts"]["any"]
    for key in ("bulk_modulus", "shear_modulus", "affine_bulk_modulus", "affine_shear_modulus"):
        assert abs(res["relative_difference"][key]) < 0.05, (key, res["relative_difference"])
    assert abs(res["linearity"]["bulk_modulus"]) < 1e-3 and abs(res["linearity"]["shear_modulus"]) < 1e-3
    summary = json.loads((frictional / "summary.json").read_text())
    assert res["pressure"] == pytest.approx(summary["pressure"], rel=1e-3)
    assert res["Z"] == pytest.approx(summary["Z"], rel=0.02)
    assert res["timings"]["total_seconds"] < 300
    progress = [x for x in err.splitlines() if x.startswith("jamanalyze moduli:")]
    assert any("base relaxed" in x for x in progress) and sum("probe " in x for x in progress) == 24
    assert "strain probe" in out
    print("N=300 mu=0.2 CLI", {k: res[k] for k in ("bulk_modulus", "shear_modulus", "relative_difference",
                                                 "Z", "pressure", "timings")})
