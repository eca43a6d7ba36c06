"""A sweep on a real Dask cluster (a ``dask scheduler`` and two ``dask worker`` processes on
loopback, real LAMMPS) survives one of its workers killed (SIGKILL) while it runs a run:
Dask runs the task again on the other worker, the run resumes from its last completed
stage, and the sweep's ``results.csv`` is, run for run, that of the same sweep run
without a fault (the engine is deterministic in serial and a resumed stage starts from its
restart file, so every number but the wall time is the same to the last digit).

Whether a process is alive and which process is whose parent are read from ``/proc``.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jamanalysis.runs.events import read_events

pytest.importorskip("distributed")
pytestmark = [pytest.mark.lammps, pytest.mark.slow]

DASK = Path(sys.executable).with_name("dask")
#: 4 runs of method II (stages P0 and Pf), N = 60; ke_tol = 1e-30 never stops a stage early,
#: so each lasts max_time = 1000 (~2 s of engine time alone): time to kill one mid-stage
SWEEP = ('[run]\nbackend = "lammps"\nmethod = "II"\nn = 60\nmu = 0.2\np0 = 1e-1\ndrag = 0.3\n'
         "ke_tol = 1e-30\nmax_time = 1000\n"
         "[sweep]\npressure = [1e-2, 2e-2]\n[seeds]\nlist = [1, 2]\n")


def _ppid(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def _ancestor(pid: int, among: set[int]) -> int | None:
    """The process of ``among`` that ``pid`` descends from, if any."""
    seen = 0
    while pid and pid > 1 and seen < 64:
        if pid in among:
            return pid
        pid = _ppid(pid) or 0
        seen += 1
    return None


def _wait_for(cond, seconds: float, what: str):
    end = time.time() + seconds
    while not (got := cond()):
        assert time.time() < end, f"timed out waiting for {what}"
        time.sleep(0.05)
    return got


@pytest.fixture
def cluster(lmp):
    yield from _cluster(lmp, {})


@pytest.fixture
def strict_cluster(lmp):
    """A cluster whose scheduler gives up on a task at its first dead worker."""
    yield from _cluster(lmp, {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"})


def _cluster(lmp, extra: dict):
    """A scheduler and two single-thread workers (no nanny: a killed worker stays dead)."""
    env = dict(os.environ, LAMMPS_COMMAND=shlex.join(lmp), **extra)
    procs: list[subprocess.Popen] = []
    logs = []

    def start(args, name):
        log = open(name, "w")
        logs.append(log)
        p = subprocess.Popen([str(DASK), *args], env=env, stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL)
        procs.append(p)
        return p

    try:
        start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", "scheduler.json"], "scheduler.log")
        info = _wait_for(lambda: Path("scheduler.json").is_file() and _read_json("scheduler.json"), 60,
                         "the scheduler's file")
        address = info["address"]
        workers = [start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                          "--host", "127.0.0.1", "--name", f"w{i}"], f"worker{i}.log") for i in (1, 2)]
        yield {"address": address, "workers": workers, "env": env}
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in logs:
            log.close()


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _until_two_workers(address: str) -> None:
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)


def _results(path: Path):
    import pandas as pd

    # wall_seconds is how long it took, the one number a fault changes
    return pd.read_csv(path).drop(columns=["wall_seconds"]).sort_values("run").reset_index(drop=True)


def _sweep_killing_a_worker(cluster) -> tuple[int, str, int]:
    """Run the sweep on ``cluster``, SIGKILL the worker of a run in its stage Pf; returns the
    sweep's exit status, that run's name and the killed worker's pid."""
    env = cluster["env"]
    Path("s.toml").write_text(SWEEP)
    _until_two_workers(cluster["address"])
    workers = {p.pid: p for p in cluster["workers"]}
    runs = Path("sw/runs")
    err = open("sweep.err", "w")
    sweep = subprocess.Popen([sys.executable, "-m", "jamanalysis.cli", "sweep", "s.toml", "--out", "sw",
                              "--scheduler", cluster["address"]], env=env, stdout=subprocess.DEVNULL,
                             stderr=err)
    try:
        # a run in its second stage (P0 complete), its engine under one of the two workers
        def victim():
            assert sweep.poll() is None, Path("sweep.err").read_text()
            for pid_file in runs.glob("*/stages/01-Pf/engine.pid"):
                try:
                    engine = int(pid_file.read_text())
                except (OSError, ValueError):
                    continue
                w = _ancestor(engine, set(workers))
                if w is not None and _alive(engine):
                    return pid_file.parents[2].name, engine, w
            return None

        name, engine, worker = _wait_for(victim, 240, "a run's stage Pf on a worker")
        os.kill(worker, signal.SIGKILL)
        workers[worker].wait()
        _wait_for(lambda: not _alive(engine), 10, "the killed worker's engine to stop")
        rc = sweep.wait(timeout=400)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
        err.close()
    assert "Traceback" not in Path("sweep.err").read_text()
    (survivor,) = [p for p in workers.values() if p.pid != worker]
    assert survivor.poll() is None  # the other worker finished the sweep
    return rc, name, worker


def test_a_killed_dask_worker_has_its_run_resumed_on_the_other(cluster):
    env = cluster["env"]
    runs = Path("sw/runs")
    rc, name, _ = _sweep_killing_a_worker(cluster)
    assert rc == 0, Path("sweep.err").read_text()

    starts = [e for e in read_events(runs / name / "events.jsonl") if e["kind"] == "start"]
    assert [e["resumed"] for e in starts] == [False, True], starts  # run again once, as a resume
    assert starts[1]["kept"] == 1  # of its completed stage P0
    for d in runs.iterdir():
        kinds = [e["kind"] for e in read_events(d / "events.jsonl")]
        assert kinds.count("done") == 1, (d.name, kinds)

    # the same sweep without a fault, on this machine
    p = subprocess.run([sys.executable, "-m", "jamanalysis.cli", "sweep", "s.toml", "--out", "ref",
                        "--workers", "2"], env=env, capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stderr
    got, want = _results(Path("sw/results.csv")), _results(Path("ref/results.csv"))
    assert len(got) == 4 and (got["status"] == "complete").all()
    import pandas as pd

    pd.testing.assert_frame_equal(got, want, check_exact=True)
    for d in runs.iterdir():  # and the packings themselves, byte for byte
        assert (d / "final/atoms.dump").read_bytes() == (Path("ref/runs") / d.name / "final/atoms.dump").read_bytes()


def test_a_task_dask_gives_up_on_is_a_failed_run_and_the_rerun_resumes_it(strict_cluster):
    """allowed-failures = 0: the scheduler gives the task up (KilledWorker) at once. The
    sweep reports that run failed (exit 3, one line) rather than stopping with a traceback,
    finishes the others and writes its tables; the same command again resumes the run from
    its completed stage."""
    import pandas as pd

    runs = Path("sw/runs")
    rc, name, _ = _sweep_killing_a_worker(strict_cluster)
    text = Path("sweep.err").read_text()
    assert rc == 3, text
    errors = [x for x in text.splitlines() if x.startswith("jamanalyze: error:")]
    assert len(errors) == 1 and name in errors[0], text
    table = pd.read_csv("sw/results.csv").set_index("run")
    assert table.loc[name, "status"] != "complete"
    # the worker also held the next task (Dask gives a worker 2 at a time): given up too,
    # never started (pending); the other worker's runs complete
    others = set(table.drop(index=name)["status"])
    assert "complete" in others and others <= {"complete", "pending"}, table["status"]
    p = subprocess.run([sys.executable, "-m", "jamanalysis.cli", "sweep", "s.toml", "--out", "sw",
                        "--scheduler", strict_cluster["address"]], env=strict_cluster["env"], capture_output=True,
                       text=True, timeout=400)
    assert p.returncode == 0, p.stderr
    assert (pd.read_csv("sw/results.csv")["status"] == "complete").all()
    starts = [e for e in read_events(runs / name / "events.jsonl") if e["kind"] == "start"]
    assert [e["resumed"] for e in starts] == [False, True] and starts[1]["kept"] == 1, starts
