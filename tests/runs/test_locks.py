"""One writer per directory (:mod:`jamanalysis.runs.locks`): the holder's record, the
refusal naming it, a stale lock of a killed process taken over (by exactly one of several
processes racing for it), the record-only fallback where the file system has no locks;
and the engine watchdogs of :mod:`jamanalysis.backends.process` (a process and its
children die with the process that started them)."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jamanalysis.runs import locks
from jamanalysis.runs.locks import DirBusy, held, hold, read_holder

HOLD = ("import sys, time\nfrom jamanalysis.runs.locks import hold\n"
        "with hold(sys.argv[1]):\n    print('held', flush=True)\n    sys.stdin.read()\n")


def _holder(path: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_gone(pids, seconds: float = 5.0) -> bool:
    end = time.time() + seconds
    while time.time() < end:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.02)
    return False


def test_a_held_lock_is_refused_naming_its_holder(tmp_path):
    lock = tmp_path / "run.lock"
    p = _holder(lock)
    try:
        assert held(lock) is True
        record = json.loads(lock.read_text())
        assert record["pid"] == p.pid and record["host"] == socket.gethostname()
        assert "-c" in record["command"] and record["since"].endswith("+00:00")
        t = time.monotonic()
        with pytest.raises(DirBusy) as e:
            with hold(lock, wait=0.2):
                pytest.fail("two holders")
        assert time.monotonic() - t < 2.0  # at once, not after the holder ends
        assert e.value.source == str(tmp_path) and e.value.holder.pid == p.pid
        msg = str(e.value)
        assert len(msg.splitlines()) == 1
        assert f"is in use by another process: pid {p.pid} on host {socket.gethostname()} since " in msg
        assert "(it holds run.lock)" in msg
        assert json.loads(lock.read_text())["pid"] == p.pid  # the refused one wrote nothing
    finally:
        p.communicate("", timeout=30)
    assert p.returncode == 0
    assert held(lock) is False and lock.read_text() == ""  # released: the record emptied, the file kept


def test_the_stale_lock_of_a_killed_process_is_taken_over(tmp_path):
    lock = tmp_path / "run.lock"
    p = _holder(lock)
    p.kill()  # SIGKILL: it cannot release anything
    p.wait()
    p.stdin.close()
    p.stdout.close()
    assert read_holder(lock).pid == p.pid  # its record is left...
    assert read_holder(lock).alive() is False
    assert held(lock) is False  # ...but the kernel dropped its lock
    with hold(lock, wait=0):
        assert read_holder(lock).pid == os.getpid()
    assert lock.read_text() == ""


def test_of_processes_racing_for_a_stale_lock_exactly_one_gets_it(tmp_path):
    lock = tmp_path / "run.lock"
    lock.write_text(json.dumps({"pid": 2 ** 22 + 12345, "host": socket.gethostname()}) + "\n")  # no such pid
    go = tmp_path / "go"
    code = ("import os, sys, time\nfrom pathlib import Path\nfrom jamanalysis.runs.locks import DirBusy, hold\n"
            "go = Path(sys.argv[2])\n"
            "while not go.exists(): time.sleep(0.001)\n"
            "try:\n    with hold(sys.argv[1], wait=0):\n        print('won', flush=True); time.sleep(1.5)\n"
            "except DirBusy as e:\n    print('lost', e.holder.pid if e.holder else None, flush=True)\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(lock), str(go)], stdout=subprocess.PIPE, text=True)
             for _ in range(4)]
    time.sleep(1.0)  # all started and waiting
    go.touch()
    out = {p.pid: p.communicate(timeout=60)[0].split() for p in procs}
    winners = [pid for pid, words in out.items() if words == ["won"]]
    assert len(winners) == 1, out
    assert all(words == ["lost", str(winners[0])] for pid, words in out.items() if pid != winners[0]), out


def test_without_flock_the_record_decides(tmp_path, monkeypatch):
    import fcntl

    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")
    monkeypatch.setattr(fcntl, "flock", no_flock)
    lock = tmp_path / "run.lock"
    assert held(lock) is False  # no file
    lock.write_text("")
    assert held(lock) is None  # the file system cannot tell
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock.write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname()}))
        with pytest.raises(DirBusy, match=f"pid {sleeper.pid} on host"):
            with hold(lock, wait=0):
                pass
    finally:
        sleeper.kill()
        sleeper.wait()
    with hold(lock, wait=0):  # its process has ended: stale, taken over
        assert read_holder(lock).pid == os.getpid()
    lock.write_text(f"{sleeper.pid} elsewhere.example\n")  # the record of an older version, another host
    with pytest.raises(DirBusy) as e:
        with hold(lock, wait=0):
            pass
    assert "this file system has no locks: if that process has ended, remove" in str(e.value)
    assert e.value.holder == locks.Holder(pid=sleeper.pid, host="elsewhere.example")


# --------------------------------------------------------------------------- watchdogs
START = """
import sys, time
from jamanalysis.backends.process import EngineProcess
eng = EngineProcess(["/bin/sh", "-c", "sleep 120 & echo $! > child.pid; echo started; wait"], sys.argv[1])
while eng.readline(wait=5) != "started\\n":
    pass
print(eng.proc.pid, flush=True)
time.sleep(120)
"""


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_an_engine_and_its_children_die_with_the_process_that_started_it(tmp_path):
    p = subprocess.Popen([sys.executable, "-c", START, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    engine = int(p.stdout.readline())
    child = int((tmp_path / "child.pid").read_text())
    assert _alive(engine) and _alive(child) and os.getpgid(child) == engine
    p.kill()  # SIGKILL: the parent runs no code of its own
    p.wait()
    p.stdout.close()
    assert _wait_gone([engine, child]), "the engine or its child outlived its parent"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_tied_command_gets_sigterm_when_its_parent_dies(tmp_path):
    code = ("import sys\nfrom jamanalysis.backends.process import run_tied\n"
            "run_tied([sys.executable, '-c', sys.argv[1]])\n")
    child = ("import os, signal, sys, time\n"
             "signal.signal(signal.SIGTERM, lambda *a: (open('got-term', 'w').close(), sys.exit(0)))\n"
             "open('child.pid', 'w').write(str(os.getpid()))\ntime.sleep(120)\n")
    p = subprocess.Popen([sys.executable, "-c", code, child], cwd=tmp_path)
    pid_file = tmp_path / "child.pid"
    end = time.time() + 30
    while not (pid_file.is_file() and pid_file.read_text()) and time.time() < end:
        time.sleep(0.02)
    pid = int(pid_file.read_text())
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert _wait_gone([pid])
    assert (tmp_path / "got-term").exists()  # SIGTERM, so that it could stop cleanly


def test_a_released_watchdog_kills_nothing(tmp_path):
    from jamanalysis.backends.process import ParentWatch

    sleeper = subprocess.Popen(["sleep", "30"], start_new_session=True)
    try:
        w = ParentWatch(sleeper.pid, group=True)
        w.release()
        time.sleep(0.2)
        assert sleeper.poll() is None  # still running
        # a watchdog is never armed on pid 0 or 1 (kill -9 -1 would be every process)
        assert ParentWatch(1, group=True).proc is None and ParentWatch(0).proc is None
    finally:
        sleeper.kill()
        sleeper.wait()
