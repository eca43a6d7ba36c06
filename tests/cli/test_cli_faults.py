"""The command line under faults: a second ``run`` or ``sweep`` on a directory another live
process writes is refused at once (exit 2, one line naming the holder) and the first is
unharmed (real LAMMPS runs); a write the system refuses exits 4 with one line (the
file-size limit set with RLIMIT_FSIZE); ``--redo-stage`` needs ``--resume``."""

from __future__ import annotations

import json
import os
import resource
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jamanalysis.cli import main
from jamanalysis.runs.events import read_events
from jamanalysis.runs.locks import held

ROOT = Path(__file__).resolve().parents[2]
#: method II, N = 60, f_drag = 0.3: ~4 s, long enough to act while it runs
# the criterion never holds (--ke-tol 1e-30): each stage runs to its cap, so the first process
# is still running (~4 s a stage) while the test's refused ones come and go; a run that jams
# early could end between the two refusals and turn "in use" into "already holds a run"
RUN = ["--method", "II", "--n", "60", "--mu", "0.2", "--p0", "1e-1", "--pressure", "1e-2", "--drag", "0.3",
       "--seed", "3", "--ke-tol", "1e-30", "--max-time", "4000"]


@pytest.fixture
def env(lmp, monkeypatch):
    monkeypatch.setenv("LAMMPS_COMMAND", shlex.join(lmp))
    return dict(os.environ)


def _start(args, env) -> subprocess.Popen:
    with open("first.err", "w") as f:
        return subprocess.Popen([sys.executable, "-m", "jamanalysis.cli", *map(str, args)], env=env,
                                stdout=subprocess.DEVNULL, stderr=f)


def _wait_for(cond, what: str, seconds: float = 120.0) -> None:
    end = time.time() + seconds
    while not cond():
        assert time.time() < end, f"timed out waiting for {what}"
        time.sleep(0.02)


def _refused(args, capsys, holder: int, lock: str) -> str:
    t = time.monotonic()
    code = main(args)
    took = time.monotonic() - t
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1, err
    assert f"is in use by another process: pid {holder} on host {socket.gethostname()} since " in err, err
    assert f"(it holds {lock}); wait for it to end, or stop it" in err, err
    assert took < 5, took  # at once, not when the first one ends
    return err


@pytest.mark.lammps
def test_a_second_run_on_a_running_directory_is_refused(env, capsys):
    first = _start(["run", *RUN, "--out", "run"], env)
    _wait_for(lambda: Path("run/stages/00-P0/engine.pid").is_file() or first.poll() is not None, "the first run")
    assert first.poll() is None, Path("first.err").read_text()
    err = _refused(["run", *RUN, "--out", "run", "--resume"], capsys, first.pid, "run.lock")
    assert err.startswith("jamanalyze: error: run: ")
    _refused(["run", *RUN, "--out", "run"], capsys, first.pid, "run.lock")  # (not: "already holds a run")
    assert first.wait(120) == 0, Path("first.err").read_text()  # unharmed
    m = json.loads(Path("run/manifest.json").read_text())
    assert m["status"] == "complete" and [s["status"] for s in m["stages"]] == ["complete", "complete"]
    assert m["command"][:2] == ["jamanalyze", "run"] and "--resume" not in m["command"]
    kinds = [e["kind"] for e in read_events("run/events.jsonl")]
    assert kinds.count("start") == 1 and "error" not in kinds  # the refused ones wrote nothing
    assert Path("run/run.lock").read_text() == "" and held("run/run.lock") is False


@pytest.mark.lammps
def test_a_second_sweep_on_a_running_sweep_directory_is_refused(env, capsys):
    spec = Path("s.toml")
    spec.write_text('[run]\nmethod = "II"\nn = 60\nmu = 0.2\np0 = 1e-1\ndrag = 0.3\nke_tol = 1e-30\nmax_time = 4000\n'
                    '[sweep]\npressure = [1e-2]\n')
    first = _start(["sweep", spec, "--out", "sw"], env)
    _wait_for(lambda: held("sw/sweep.lock") or first.poll() is not None, "the first sweep")
    assert first.poll() is None, Path("first.err").read_text()
    err = _refused(["sweep", str(spec), "--out", "sw"], capsys, first.pid, "sweep.lock")
    assert err.startswith("jamanalyze: error: sw: ")
    assert first.wait(120) == 0, Path("first.err").read_text()
    assert "FAILED" not in Path("first.err").read_text()
    import pandas as pd
    assert pd.read_csv("sw/results.csv")["status"].tolist() == ["complete"]


def _fsize(limit: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # (Python ignores it anyway): EFBIG, not death
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    return preexec


def test_a_refused_write_exits_4_with_one_line_and_leaves_the_old_file():
    atoms = ROOT / "data/example/atoms.dump"
    Path("z.csv").write_text("an earlier result\n")
    p = subprocess.run([sys.executable, "-m", "jamanalysis.cli", "analyze", str(atoms), "--per-particle", "z.csv"],
                       capture_output=True, text=True, timeout=120, preexec_fn=_fsize(2000))
    assert p.returncode == 4, p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == ["jamanalyze: error: cannot write: file too large (over the file-size limit, ulimit -f)"], p.stderr
    assert Path("z.csv").read_text() == "an earlier result\n"  # written atomically: intact
    assert not [f for f in os.listdir(".") if f.endswith(".tmp")]
    # without the limit it is written (and is larger than the limit was)
    p = subprocess.run([sys.executable, "-m", "jamanalysis.cli", "analyze", str(atoms), "--per-particle", "z.csv"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert Path("z.csv").stat().st_size > 2000


def test_redo_stage_needs_resume(capsys):
    code = main(["run", "--method", "II", "--n", "20", "--mu", "0.2", "--pressure", "1e-2", "--out", "x",
                 "--redo-stage", "Pf"])
    err = capsys.readouterr().err
    assert code == 2 and err == "jamanalyze: error: --redo-stage: needs --resume (a new run runs every stage)\n"
    assert not Path("x").exists()
