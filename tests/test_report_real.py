"""The report of a real multi-run directory: runs made by `jamanalyze run` on LAMMPS (small
and quick), every figure kind present and non-empty, and the page clean in headless Chromium."""

import shlex

import pytest

from jamanalysis.cli import main
from test_report import _Root, check_report, dump_dom

pytestmark = pytest.mark.lammps

FAST = ["--n", "100", "--mu", "0.2", "--drag", "1"]


def test_report_of_real_runs(lmp, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LAMMPS_COMMAND", shlex.join(lmp))
    runs = tmp_path / "runs"
    for p in ("1e-1", "1e-2"):
        for seed in ("1", "2"):
            assert main(["run", "--backend", "lammps", "--method", "I", "--pressure", p, "--seed", seed, *FAST,
                         "--out", str(runs / f"I-{p}-{seed}")]) == 0
    assert main(["run", "--backend", "lammps", "--method", "III", "--p0", "1e-1", "--pressure", "1e-2",
                 "--cycles", "5", "--seed", "1", *FAST, "--out", str(runs / "III")]) == 0
    capsys.readouterr()
    assert main(["report", str(runs), "-o", str(tmp_path / "rep")]) == 0
    data = check_report(tmp_path / "rep")
    names = [f["name"] for f in data["figures"]]
    for kind in ("phi_vs_P", "Z_vs_P", "mobilization", "phi_vs_fslide"):
        assert kind in names, (kind, names)
    for prefix in ("phi_vs_cycles", "thermo_", "stress_"):
        assert any(n.startswith(prefix) for n in names), (prefix, names)
    root = _Root()
    root.feed(dump_dom(tmp_path / "rep" / "report.html", tmp_path / "profile"))
    attrs = root.attrs or {}
    assert attrs.get("data-loaded") == "yes"
    assert attrs.get("data-broken-images") == "", attrs.get("data-broken-images")
    assert "data-script-errors" not in attrs
    assert int(attrs["data-images"]) == len(data["figures"])
