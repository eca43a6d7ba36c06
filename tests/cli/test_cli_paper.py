"""``jamanalyze paper``: presets, dry run, a real (small) paper sweep with its page and claims."""

import csv
import json
import shlex
from pathlib import Path

import pytest

from jamanalysis.cli import main
from jamanalysis.paper import SCALES, preset_path
from jamanalysis.paper.claims import CLAIMS
from jamanalysis.runs.sweep import load_sweep

MINI = """
[run]
backend = "lammps"
n = 60
mu = 0.2
drag = 0.5
rattlers = "backbone"
max_time = 2e4

[seeds]
list = [1, 2]

[[block]]
name = "fig3A"
run = { method = "I" }
sweep = { pressure = [1e-1, 3e-2, 1e-2] }

[[block]]
name = "fig8"
run = { method = "I" }
sweep = { pressure = [1e-1, 1e-2] }
"""


@pytest.mark.parametrize("scale", SCALES)
def test_every_preset_is_a_sweep_of_figure_blocks(scale):
    runs = load_sweep(preset_path(scale))
    blocks = {b for r in runs for b in r.blocks}
    figs = {b.split("-")[0] for b in blocks}
    assert figs == {"fig2", "fig3A", "fig3B", "fig3C", "fig5", "fig6", "fig7", "fig8"}, figs
    assert all(r.params.rattlers == "backbone" for r in runs)
    assert len({r.name for r in runs}) == len(runs)


def test_dry_run_prints_runs_and_an_estimate_and_writes_nothing(capsys, tmp_path):
    assert main(["paper", "--scale", "tiny", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "runs from 11 blocks" in out and "estimated cost:" in out and "core-hours" in out
    assert list(tmp_path.iterdir()) == []


def test_the_printed_preset_can_be_edited_and_used(capsys):
    assert main(["paper", "--scale", "small", "--print-preset"]) == 0
    text = capsys.readouterr().out
    Path("mine.toml").write_text(text.replace("n = 1000", "n = 500"))
    assert main(["paper", "--preset", "mine.toml", "--dry-run"]) == 0
    assert "runs from 12 blocks" in capsys.readouterr().out
    assert all(r.params.n == 500 for r in load_sweep("mine.toml"))


@pytest.mark.parametrize("args,words", [
    (["--figures", "9", "--dry-run"], "--figures: unknown figure '9'"),
    (["--preset", "plain.toml", "--dry-run"], "needs [[block]] tables"),
    ([], "the following arguments are required: --out"),
])
def test_bad_arguments_exit_2_with_one_line(args, words, capsys):
    Path("plain.toml").write_text('[run]\nmethod = "I"\nn = 10\nmu = 0.2\npressure = 0.1\n')
    assert main(["paper", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jamanalyze: error: ") and words in err, err


@pytest.fixture
def lammps_env(lmp, monkeypatch):
    monkeypatch.setenv("LAMMPS_COMMAND", shlex.join(lmp))


@pytest.mark.lammps
def test_a_paper_sweep_writes_page_figures_claims_and_resumes(lammps_env, capsys):
    Path("mini.toml").write_text(MINI)
    assert main(["paper", "--preset", "mini.toml", "--out", "P", "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "[paper] wrote P/report.html" in err, err
    out = Path("P")
    claims = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in claims] == list(CLAIMS)
    assert {c["verdict"] for c in claims} <= {"holds", "fails", "inconclusive"}
    by = {c["id"]: c for c in claims}
    # method I over one decade of pressure, two seeds per point: the evidence is the runs' own numbers
    pts = by["I_phi_monotonic"]["evidence"]["series"][0]["points"]
    assert [p["x"] for p in pts] == [1e-2, 3e-2, 1e-1] and all(p["n"] == 2 for p in pts)
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    for p in pts:
        phis = [float(r["phi"]) for r in rows if float(r["pressure"]) == p["x"]]
        assert len(phis) == 2 and abs(sum(phis) / 2 - p["mean"]) < 1e-12
    assert all(r["rattler_rule"] == "backbone" for r in rows)
    # a figure without runs is inconclusive with its reason, never a verdict
    assert by["II_phi_minimum"]["verdict"] == "inconclusive"
    html = (out / "report.html").read_text()
    assert "Fig. 3A" in html and "Fig. 8" in html and 'id="claim-I_phi_monotonic"' in html
    assert (out / "figures" / "fig3A.png").is_file() and (out / "figures" / "fig8.png").is_file()
    paper = json.loads((out / "paper.json").read_text())
    assert paper["counts"]["complete"] == 6 and paper["rattlers"] == "backbone"
    with open(out / "ensemble.csv") as f:
        assert "pressure" in next(csv.reader(f))
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")}
    assert main(["paper", "--preset", "mini.toml", "--out", "P", "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert err.count("complete already") == 6, err
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert main(["paper", "--preset", "mini.toml", "--out", "P", "--report-only", "--figures", "3A"]) == 0
    assert not (out / "figures" / "fig8.png").exists() and (out / "figures" / "fig3A.png").is_file()


@pytest.mark.slow
@pytest.mark.lammps
def test_the_tiny_scale_makes_every_figure_and_judges_every_claim(lammps_env, capsys):
    # what a newcomer runs first (about 15 minutes on 2 cores)
    assert main(["paper", "--scale", "tiny", "--out", "T"]) == 0
    paper = json.loads(Path("T/paper.json").read_text())
    assert paper["counts"]["complete"] == paper["counts"]["runs"] == len(load_sweep(preset_path("tiny")))
    assert {f["name"] for f in paper["figures"]} == {f"fig{f}" for f in ("2", "3A", "3B", "3C", "4", "5", "6", "7", "8")}
    claims = json.loads(Path("T/claims.json").read_text())
    assert [c["id"] for c in claims] == list(CLAIMS)
    for c in claims:
        assert c["verdict"] in ("holds", "fails", "inconclusive") and c["rule"] and c["evidence"]
    assert all(r == "backbone" for r in {p["rattler_rule"] for p in paper["packings"]})
