"""Engines run as subprocesses: finding the command (:class:`CommandProfile`) and running
it (:class:`EngineProcess`).

:class:`EngineProcess` starts the engine from an argv list (never through a shell) in the
stage directory, with stdout and stderr merged and read line by line by a thread into a
queue: the engine never blocks on a full pipe, and the caller waits for the next line
with a time limit, so that a wall-clock timeout is checked while the engine is silent.
A stdin pipe (for engines that read their commands from it) is optional. The engine runs
in its own session, i.e. its own process group, and a kill reaches the whole group
(``mpiexec`` and its ranks, the engine under ``stdbuf``): on a timeout, after an engine
error, and on any exception in the caller — a ``KeyboardInterrupt``, or the SIGTERM that
the command line turns into one — so no engine outlives its run.

An engine also dies with the process that started it, however that process ends (SIGKILL,
a crash: nothing of it runs to kill the engine). Two things see to it, because either alone
leaves a gap:

* on Linux, ``PR_SET_PDEATHSIG`` (:func:`die_with_parent`): the kernel signals the
  engine's process when its parent dies. It reaches only that one process; the engine is
  often a launcher of the real binary (``mpiexec`` and its ranks, the pip wheel's ``lmp``
  script that runs the ``lmp`` binary as its own child), whose children would live on;
* a watchdog (:class:`ParentWatch`): a ``/bin/sh`` that waits on a pipe only this process
  writes; at end-of-file without the word that the engine ended, i.e. when this process is
  gone, it kills the engine's whole process group. POSIX, not only Linux.

When the engine's own process ends while others of its group still hold its output open
(the binary under a launcher that was killed), the rest of the group is killed too, so the
end of the engine is seen at once. :func:`run_tied` runs any command tied the same way to
this process (a sweep's runs).
"""

from __future__ import annotations

import os
import queue
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
import weakref
from collections import deque
from pathlib import Path

from jamanalysis.errors import BackendError

from .base import Profile

__all__ = ["EngineProcess", "CommandProfile", "ParentWatch", "die_with_parent", "run_tied", "signal_text"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def signal_text(signum: int) -> str:
    """``signal SIGSEGV (signal 11)``: a signal by name and number."""
    try:
        name = signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
    return f"signal {name} (signal {signum})"


def die_with_parent(sig: int = signal.SIGKILL):
    """A ``preexec_fn`` for :class:`subprocess.Popen` (or ``None`` off Linux) that asks the
    kernel to send ``sig`` to the child when its parent dies (``PR_SET_PDEATHSIG``).

    The parent is the *thread* that started the child: start it from a thread that waits
    for it (as the runner and a sweep do), never from one that ends first. ``prctl`` is
    looked up here, before the fork, so the child only makes the call (``preexec_fn`` runs
    between fork and exec, where little is safe). A parent that died before the call is
    seen by the child's ``getppid`` and the child ends at once.
    """
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return None
    parent = os.getpid()
    signum = int(sig)

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0)
        if os.getppid() != parent:  # the parent is already gone: no signal will come
            os.kill(os.getpid(), signum)
    return preexec


# reads a line; at end-of-file (the process holding the pipe's other end is gone) kills the
# target. "$1" is checked to be a number > 1 before any kill: kill -9 -1 would be everything.
_WATCH = ('case "$1" in ""|*[!0-9]*) exit 0;; esac; [ "$1" -gt 1 ] || exit 0; '
          'read _ || kill -"$2" "$3$1" 2>/dev/null')


class ParentWatch:
    """A watchdog that kills a process (or its whole group) if this process dies.

    A ``/bin/sh`` in its own session waits on a pipe whose other end only this process
    holds. :meth:`release` (the target ended normally) writes a line and the watchdog exits;
    if this process dies first, the kernel closes the pipe, the read ends without a line
    and the watchdog sends ``sig`` to the target.

    Parameters
    ----------
    pid
        The target process (for ``group=True`` the leader of its process group).
    sig
        The signal to send.
    group
        Kill the target's whole process group.
    """

    def __init__(self, pid: int, sig: int = signal.SIGKILL, *, group: bool = False):
        self.proc: subprocess.Popen | None = None
        if os.name != "posix" or not os.path.exists("/bin/sh") or int(pid) <= 1:
            return
        try:
            self.proc = subprocess.Popen(["/bin/sh", "-c", _WATCH, "jamanalysis-watch", str(int(pid)),
                                          str(int(sig)), "-" if group else ""],
                                         stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError:  # pragma: no cover - no shell: PR_SET_PDEATHSIG alone
            self.proc = None

    def release(self) -> None:
        """The target ended: the watchdog exits without a kill. Idempotent."""
        p, self.proc = self.proc, None
        if p is None:
            return
        try:
            p.stdin.write(b"ended\n")
            p.stdin.close()
        except OSError:
            pass
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:  # pragma: no cover
            p.kill()
            p.wait()


def run_tied(argv: list[str], *, sig: int = signal.SIGTERM, **popen) -> int:
    """Run ``argv`` to its end, as :func:`subprocess.call` does, tied to this process: if
    this process dies the command gets ``sig`` (:func:`die_with_parent` and a
    :class:`ParentWatch`). Returns its exit status (negative: killed by that signal)."""
    proc = subprocess.Popen(argv, preexec_fn=die_with_parent(sig), **popen)
    watch = ParentWatch(proc.pid, sig)
    try:
        return proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        watch.release()


class EngineProcess:
    """One engine subprocess whose output is read by a thread.

    Parameters
    ----------
    argv
        The command line (a list: no shell).
    cwd
        The directory it runs in (the stage directory).
    stdin
        Give the engine a stdin pipe (:meth:`send`); otherwise its stdin is ``/dev/null``.
    env
        The environment (default: this process's).
    timeout
        Wall-clock limit in seconds from the start (``None``: none). :meth:`readline`
        kills the engine and raises :class:`BackendError` once it has passed.
    label
        The engine's name in messages (``"LAMMPS"``).
    where
        Context appended to messages (``"in stage Pf"``).
    pid_file
        A file name in ``cwd`` that holds the engine's process id while it runs.
    """

    def __init__(self, argv: list[str], cwd: str | os.PathLike, *, stdin: bool = False, env: dict | None = None,
                 timeout: float | None = None, label: str = "engine", where: str = "",
                 pid_file: str | None = None):
        self.argv = [str(a) for a in argv]
        self.cwd = Path(cwd)
        self.timeout = timeout
        self.label = label
        self.where = where
        self.lines: queue.Queue = queue.Queue()
        self.tail: deque[str] = deque(maxlen=200)
        self.errors: list[str] = []
        self._pid_file = None if pid_file is None else self.cwd / pid_file
        self.started = time.perf_counter()
        # its own session (the kills reach its group) that dies with this process (module notes)
        self.proc = subprocess.Popen(self.argv, cwd=self.cwd, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     start_new_session=True, env=env, preexec_fn=die_with_parent(signal.SIGKILL))
        self.watch = ParentWatch(self.proc.pid, signal.SIGKILL, group=True)
        # an engine object dropped without close(): its watchdog must not outlive it (it
        # would kill whatever group has that id once this process ends)
        weakref.finalize(self, self.watch.release)
        if self._pid_file is not None:
            self._pid_file.write_text(f"{self.proc.pid}\n")
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    # ------------------------------------------------------------------ I/O
    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def send(self, text: str) -> None:
        """Write ``text`` to the engine's stdin (a dead engine is seen as the end of its output)."""
        try:
            self.proc.stdin.write(text)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, AttributeError):
            pass

    def readline(self, wait: float = 0.5) -> str | None:
        """The next output line (with its newline); ``""`` when none came within ``wait``
        seconds; ``None`` at the end of the output. Lines are kept for
        :meth:`engine_line`. Past the timeout the engine is killed and
        :class:`BackendError` raised."""
        try:
            line = self.lines.get(timeout=wait)
        except queue.Empty:
            line = ""
            self._end_orphans()
            if self.proc.poll() is not None and not self.reader.is_alive() and self.lines.empty():
                line = None
        if line:
            self.tail.append(line.rstrip("\n"))
            s = line.strip()
            if s.startswith("ERROR") and len(self.errors) < 5:
                self.errors.append(s)
        if self.timeout is not None and time.perf_counter() - self.started > self.timeout:
            self.kill()
            self.close(timeout=5)
            raise BackendError(self._text(f"{self.label} timed out after {self.timeout:g} s"), command=self.argv,
                               directory=str(self.cwd), returncode=self.proc.returncode)
        return line

    # ------------------------------------------------------------------ ending
    @property
    def returncode(self) -> int | None:
        return self.proc.returncode

    def running(self) -> bool:
        return self.proc.poll() is None

    def _end_orphans(self) -> None:
        """The engine's own process has ended but its output is still open: kill the rest of
        its group (the binary under a launcher that died). Its exit is looked at without
        reaping it (``WNOWAIT``), so that the group's id cannot be anyone else's yet."""
        if self.proc.returncode is not None or not self.reader.is_alive() or not hasattr(os, "waitid"):
            return
        try:
            ended = os.waitid(os.P_PID, self.proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except OSError:
            return
        if ended is not None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except OSError:
                pass

    def kill(self) -> None:
        """Kill the engine's whole process group (SIGKILL) and reap it."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                self.proc.kill()
        self.proc.wait()

    def close(self, timeout: float | None = 60.0) -> int:
        """Close stdin, wait for the engine to end (killing it after ``timeout`` s), close
        its pipes; the exit status (negative: killed by that signal). Idempotent."""
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            rc = self.proc.returncode
        self.reader.join(timeout=5)
        try:
            self.proc.stdout.close()
        except OSError:
            pass
        self.watch.release()
        if self._pid_file is not None:
            try:
                self._pid_file.unlink()
            except OSError:
                pass
        return rc

    def __enter__(self) -> "EngineProcess":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.kill()  # an interrupt (or SIGTERM) or an error in the caller: no orphan engine
        self.close(timeout=5)

    # ------------------------------------------------------------------ errors
    def _text(self, message: str) -> str:
        return f"{message} {self.where}" if self.where else message

    def engine_line(self) -> str:
        """The engine's own error line, else its exit status and last output line."""
        if self.errors:
            return self.errors[0]
        rc = self.proc.returncode
        line = (f"engine exited with status {rc}" if rc is None or rc >= 0
                else f"engine killed by {signal_text(-rc)}")
        last = [x for x in self.tail if x.strip()][-1:]
        if last:
            line += f" (last output: {last[0].strip()[:200]})"
        return line

    def failure(self, message: str) -> BackendError:
        """Kill the engine (if still running) and the :class:`BackendError` of its failure,
        with the command, directory, exit status and the engine's own error line."""
        self.kill()
        self.close(timeout=5)
        return BackendError(message, command=self.argv, directory=str(self.cwd), returncode=self.proc.returncode,
                            engine_line=self.engine_line())


class CommandProfile(Profile):
    """Launching an engine that is a command: the explicit ``command``, else the
    environment variable :attr:`env_var` (split like a shell would), else
    :meth:`search`. The version is read from the engine's start-up banner
    (:meth:`note_banner`, fed with its output lines) once a stage has started."""

    #: Environment variable that may hold the engine's command.
    env_var: str = ""

    def __init__(self, command: list[str] | None = None, timeout: float | None = None):
        self._command = list(command) if command else None
        self.timeout = timeout
        self._version: str | None = None

    def search(self) -> list[str] | None:
        """The engine's command when neither given nor in the environment."""
        return None

    def executable(self) -> list[str] | None:
        """The argv prefix of the engine, ``None`` when it is not found."""
        if self._command:
            return list(self._command)
        env = os.environ.get(self.env_var) if self.env_var else None
        if env:
            return shlex.split(env)
        return self.search()

    def is_available(self) -> bool:
        exe = self.executable()
        if not exe:
            return False
        return (os.path.isfile(exe[0]) and os.access(exe[0], os.X_OK)) or shutil.which(exe[0]) is not None

    @staticmethod
    def banner_version(line: str) -> str | None:
        """The version named by the engine's start-up banner line, if ``line`` is it."""
        return None

    def note_banner(self, line: str) -> None:
        """Take the version from ``line`` if it is the banner and none is known yet."""
        if self._version is None:
            self._version = self.banner_version(line)

    def known_version(self) -> str | None:
        return self._version
