"""``jamanalyze compare``: LAMMPS against the reference engine (the same equations, so
their ensembles must agree), the table and files it writes, and its refusals (exit 2,
one line)."""

from __future__ import annotations

import importlib
import json
import shlex
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from conftest import missing_engine

from jamanalysis.cli import compare as compare_cli
from jamanalysis.runs.compare import QUANTITIES

_main = importlib.import_module("jamanalysis.cli.main")


@pytest.fixture
def jam(monkeypatch):
    """``jamanalyze ARGS...`` in-process, with the ``compare`` command registered."""
    registered = _main._register_optional

    def register(sub):
        registered(sub)
        if "compare" not in sub.choices:
            compare_cli.register(sub)

    monkeypatch.setattr(_main, "_register_optional", register)
    return lambda *args: _main.main([str(a) for a in args])


def test_lammps_and_reference_agree(jam, lmp, tmp_path, monkeypatch, capsys):
    """Method I, N = 80, P = 0.1, μ = 0.2, f_drag 0.1, 3 seeds on each engine."""
    from jamanalysis.backends.reference.backend import ReferenceBackend
    from jamanalysis.runs.params import RunParams
    from jamanalysis.runs.runner import run

    if not ReferenceBackend().is_available():
        missing_engine("the reference engine (numba)")
    monkeypatch.setenv("LAMMPS_COMMAND", shlex.join(lmp))
    jobs = [(b, s) for b in ("reference", "lammps") for s in (1, 2, 3)]

    def one(job):
        b, s = job
        run(RunParams(backend=b, method="I", n=80, mu=0.2, pressure=0.1, drag=0.1, seed=s),
            tmp_path / "sweep" / f"{b}-{s}")

    with ThreadPoolExecutor(2) as pool:  # the engines are processes: two at once
        list(pool.map(one, jobs))
    assert jam("compare", tmp_path / "sweep", "-o", tmp_path / "cmp") == 0
    table = capsys.readouterr().out
    assert "Welch" in table and "rattler rule kcore" in table
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    (group,) = data["groups"]
    assert group["rattler_rule"] == "kcore" and set(group["backends"]) == {"lammps", "reference"}
    (pair,) = group["pairs"]
    rows = {r["quantity"]: r for r in pair["rows"]}
    assert set(rows) == set(QUANTITIES)
    for q, r in rows.items():
        assert r["verdict"] == "agree", (q, r)
        assert r["n_a"] == r["n_b"] == 3
    # the ensembles are those of the runs' own summaries
    for b, side in (("lammps", "a"), ("reference", "b")):
        phis = [json.loads((tmp_path / "sweep" / f"{b}-{s}" / "summary.json").read_text())["phi_all"]
                for s in (1, 2, 3)]
        assert rows["phi_all"][f"mean_{side}"] == pytest.approx(np.mean(phis), rel=1e-12)
        assert rows["phi_all"][f"std_{side}"] == pytest.approx(np.std(phis, ddof=1), rel=1e-9)
        assert 0.7 < np.mean(phis) < 0.8
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 1000
    lines = (tmp_path / "cmp" / "compare.csv").read_text().splitlines()
    assert len(lines) == 1 + len(QUANTITIES) and all(",agree," in x for x in lines[1:])


def _run_dir(path, backend, seed, pressure=1e-2):
    from dataclasses import asdict

    from jamanalysis.runs.params import RunParams
    from jamanalysis.runs.rundir import FORMAT

    path.mkdir(parents=True)
    params = asdict(RunParams(backend=backend, method="I", n=50, mu=0.2, pressure=pressure, stress="iii", seed=seed))
    (path / "manifest.json").write_text(json.dumps({"format": FORMAT, "status": "complete", "parameters": params}))
    (path / "summary.json").write_text(json.dumps({"phi_all": 0.6 + 0.001 * seed, "jammed": True,
                                                   "rattler_rule": "kcore", "final_stage": "Pf", "stages": []}))


def test_table_without_output(jam, tmp_path, capsys):
    for s in range(3):
        _run_dir(tmp_path / "runs" / f"a{s}", "lammps", s)
        _run_dir(tmp_path / "runs" / f"b{s}", "liggghts", s + 1)
    assert jam("compare", tmp_path / "runs") == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("phi_all"))
    assert "agree" in line.split()  # shifted by one seed's step of 0.001 against a spread of 0.001
    assert "too few runs" in next(x for x in out.splitlines() if x.strip().startswith("Z_all"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]  # nothing written


@pytest.mark.parametrize("make, args, msg", [
    (lambda t: None, ["nowhere"], "nowhere: no such directory"),
    (lambda t: (t / "empty").mkdir(), ["empty"], "empty: no run directories"),
    (lambda t: [_run_dir(t / f"r{s}", "lammps", s) for s in range(2)], ["."], "nothing to compare"),
    (lambda t: [_run_dir(t / f"r{s}{b}", b, s) for s in range(2) for b in ("lammps", "reference")]
     and (t / "f").write_text("x"), [".", "-o", "f"], "f: exists and is not a directory"),
    (lambda t: [_run_dir(t / f"r{s}{b}", b, s) for s in range(2) for b in ("lammps", "reference")],
     [".", "-o", "r0lammps/cmp"], "run directory"),
    (lambda t: None, [".", "--alpha", "1.5"], "--alpha"),
])
def test_bad_input_is_one_line_exit_2(jam, tmp_path, capsys, make, args, msg):
    make(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert jam("compare", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jamanalyze: error: ") and msg in err[0], err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
