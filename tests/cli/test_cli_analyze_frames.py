"""`jamanalyze analyze --frame all` on trajectories: empty frames, worker processes
(``--jobs``) giving the same bytes as one process, errors in later frames, memory that
does not grow with the number of frames, progress lines."""

from __future__ import annotations

import io
import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from dumpgen import atom_frame_text, fcc, local_frame_text, write
from jamanalysis.cli import main
from jamanalysis.cli.main import _Progress
from jamanalysis.pipeline import map_frames

COLS = ["id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz"]
CCOLS = [f"c_c[{k}]" for k in range(1, 9)]
NC = 3
A = np.sqrt(2.0)


def _frame_rows(k: int, n_cells: int = NC):
    """fcc, nearest neighbours 1 apart, every frame a little different (radii grow from
    just below to just above contact; small thermal velocities)."""
    rng = np.random.default_rng(k)
    x = fcc(n_cells, A) + 0.1 * A + rng.normal(0, 1e-4, (4 * n_cells ** 3, 3))
    n = len(x)
    r = 0.5 * (1 + 1e-3 * (k % 3 - 0.5))
    return np.column_stack([np.arange(1, n + 1), np.ones(n), np.full(n, r), np.ones(n), x,
                            rng.normal(0, 1e-3, (n, 3))]), n_cells * A


def _trajectory(frames: int, n_cells: int = NC, empty_first: bool = False) -> str:
    text = ""
    for k in range(frames):
        rows, L = _frame_rows(k, n_cells)
        if empty_first and k == 0:
            rows = np.zeros((0, len(COLS)))
        text += atom_frame_text(100 * k, [0, 0, 0], [L, L, L], COLS, rows)
    return text


def _contacts(frames: int, empty_first: bool = False) -> str:
    text = ""
    for k in range(frames):
        rows, L = _frame_rows(k)
        x, r = rows[:, 4:7], rows[:, 2]
        i, j = np.triu_indices(len(x), 1)
        dr = x[i] - x[j]
        dr -= L * np.rint(dr / L)
        d = np.linalg.norm(dr, axis=1)
        near = d < 1.05
        m = int(near.sum())
        c = np.column_stack([i[near] + 1, j[near] + 1, d[near], np.where(d[near] < 2 * r[0], 1e-3, 0.0),
                             np.full((m, 3), 1e-5), np.full(m, np.sqrt(3) * 1e-5)])
        if empty_first and k == 0:
            c = np.zeros((0, 8))
        text += local_frame_text(100 * k, [0, 0, 0], [L, L, L], CCOLS, c)
    return text


def test_empty_first_frame_is_reported_and_the_rest_analysed(tmp_path, capsys):
    atoms = write(tmp_path / "pour.dump", _trajectory(3, empty_first=True))
    local = write(tmp_path / "pour.local", _contacts(3, empty_first=True))
    for extra in ([], ["--contacts", str(local)]):
        code = main(["analyze", str(atoms), *extra, "--frame", "all", "--mu", "0.3", "--json", "out.json"])
        out = capsys.readouterr()
        assert code == 0, out.err
        recs = json.loads(Path("out.json").read_text())
        assert [r["n_particles"] for r in recs] == [0, 108, 108]
        empty = recs[0]
        assert empty["timestep"] == 0 and empty["n_contacts"] == 0
        for key in ("phi", "phi_all", "Z", "Z_all", "n_rattlers", "rattler_fraction", "pressure", "fabric"):
            assert empty[key] is None, key
        assert any("no particles" in n for n in empty["notes"])
        assert "no particles" in out.err
        assert recs[1]["Z_all"] is not None and recs[1]["phi_all"] > 0
        assert set(recs[1]) == set(empty)  # the same fields, null where there is nothing


def test_empty_last_frame_alone(tmp_path, capsys):
    p = write(tmp_path / "e.dump", _trajectory(1, empty_first=True))
    assert main(["analyze", str(p), "--json", "-"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["n_particles"] == 0 and rec["Z"] is None


@pytest.mark.parametrize("gz", [False, True])
@pytest.mark.parametrize("with_contacts", [False, True])
def test_jobs_give_the_same_bytes(tmp_path, gz, with_contacts):
    atoms = write(tmp_path / ("t.dump.gz" if gz else "t.dump"), _trajectory(7))
    extra = ["--contacts", str(write(tmp_path / "t.local", _contacts(7)))] if with_contacts else []
    outs = []
    for jobs in ("1", "2", "3"):
        assert main(["analyze", str(atoms), *extra, "--frame", "all", "--mu", "0.3", "--jobs", jobs,
                     "--json", f"j{jobs}.json", "--per-particle", f"p{jobs}.csv"]) == 0
        outs.append((Path(f"j{jobs}.json").read_bytes(), Path(f"p{jobs}.csv").read_bytes()))
    assert outs[0] == outs[1] == outs[2]
    recs = json.loads(outs[0][0])
    assert [r["timestep"] for r in recs] == [100 * k for k in range(7)]
    # the frames differ (the radii change): each record is its own frame's
    assert len({r["n_contacts"] for r in recs}) > 1


def test_a_fault_in_a_later_frame_is_the_same_error_with_jobs(tmp_path, capsys):
    text = _trajectory(6)
    lines = text.splitlines(keepends=True)
    per = len(lines) // 6
    lines[4 * per + 9 + 5] = "3 1 0.5 1 1.0 oops 2.0 0 0 0\n"  # frame 4, a data line
    p = write(tmp_path / "bad.dump", "".join(lines))
    errs = []
    for jobs in ("1", "2"):
        assert main(["analyze", str(p), "--frame", "all", "--jobs", jobs, "--json", f"o{jobs}.json"]) == 2
        errs.append(capsys.readouterr().err)
        assert not Path(f"o{jobs}.json").exists()
    assert errs[0] == errs[1]
    assert "frame 4, timestep 400" in errs[0]


def test_truncated_trajectory_with_jobs(tmp_path, capsys):
    text = _trajectory(5)
    p = write(tmp_path / "cut.dump", text[: len(text) - 200])
    assert main(["analyze", str(p), "--frame", "all", "--jobs", "2"]) == 2
    assert "ends inside a frame" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".dump", ".dump.gz"])
def test_memory_does_not_grow_with_the_number_of_frames(tmp_path, suffix):
    # each frame 2048 particles, ~330 kB of text: 20 frames hold 4x the data of 5
    short = write(tmp_path / f"short{suffix}", _trajectory(5, n_cells=8))
    long = write(tmp_path / f"long{suffix}", _trajectory(20, n_cells=8))
    frame_bytes = len(_trajectory(1, n_cells=8))
    p5, p20 = _peak(short, _positions), _peak(long, _positions)
    assert p20 < p5 + frame_bytes, (p5, p20, frame_bytes)


def test_worker_processes_hold_a_bounded_number_of_frames(tmp_path):
    # gzip: the frames' text goes to the workers through this process; no more than a few
    # frames are in flight whatever the length of the file
    short = write(tmp_path / "short.dump.gz", _trajectory(6, n_cells=8))
    long = write(tmp_path / "long.dump.gz", _trajectory(24, n_cells=8))
    frame_bytes = len(_trajectory(1, n_cells=8))
    p6, p24 = _peak(short, _count, jobs=2), _peak(long, _count, jobs=2)
    assert p24 < p6 + 2 * frame_bytes, (p6, p24, frame_bytes)


def _positions(frame, contacts):
    return contacts.n


def _count(frame, contacts):  # (module-level: the workers receive it by pickling where not forked)
    return contacts.n


def _peak(path: Path, fn, jobs: int = 1) -> int:
    list(map_frames(fn, path, frame=0))  # imports and caches first
    tracemalloc.start()
    try:
        n = sum(1 for _ in map_frames(fn, path, frame="all", jobs=jobs))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert n > 0
    return peak


def test_progress_lines_only_for_long_runs():
    s = io.StringIO()
    p = _Progress(s)
    p(1, 100, 0.1)
    assert s.getvalue() == ""  # the first 2 s print nothing
    p.start -= 3.0
    p(2, 200, 0.5)
    assert s.getvalue() == "jamanalyze: 2 frame(s) analysed (timestep 200, 50% of the file, 3 s)\n"
    p(3, 300, 0.6)  # not a tty: a line every 10 s at most
    assert s.getvalue().count("\n") == 1
    p.last -= 11.0
    p(4, 400, None)
    assert s.getvalue().splitlines()[-1] == "jamanalyze: 4 frame(s) analysed (timestep 400, 3 s)"


def test_notes_that_differ_in_numbers_are_printed_once(capsys):
    from jamanalysis.cli.main import _print_notes

    recs = [{"timestep": t, "rattler_cascade": False,
             "notes": [f"timestep {t}: the frame has no particles", "set mu"]} for t in (0, 10, 20)]
    _print_notes(recs, [None] * 3)
    err = capsys.readouterr().err.splitlines()
    assert err == ["jamanalyze: note: timestep 0: the frame has no particles", "jamanalyze: note: set mu",
                   "jamanalyze: note: 2 more frame(s) had the note 'timestep 0: the frame has no particles' "
                   "with other numbers"]
