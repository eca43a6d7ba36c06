"""Driving one stage on an engine that reads its commands from stdin and prints thermo
rows on stdout (LAMMPS, LIGGGHTS), shared by those backends.

:class:`StageDriver` is given an engine's template, profile and command line once; each
stage comes as an explicit :class:`StageContext` (the stage, the system, its directory,
the previous state) together with the stage's setup input, written by the backend from
its template. The driver:

* starts the engine (:class:`~jamanalysis.backends.process.EngineProcess`, one process
  per stage, under ``mpiexec`` rank 0 reads the pipe) and sends the setup;
* sends ``run`` chunks (the first with setup, the rest ``pre no post no``: no extra
  neighbor/force work between chunks) and, after each, checks the thermo rows streamed on
  the engine's stdout against the stop condition
  (:func:`jamanalysis.backends.base.evaluate_stop`, :func:`~jamanalysis.backends.base.stop_reason`);
* sends the template's final input (the final state dumped at the setup of a ``run 0``,
  then the restart file) and waits for a marker it prints after it;
* writes every command sent, in order, to the stage's ``in.lammps``: the engine run with
  ``-in in.lammps`` in the stage directory replays the stage exactly (this is what
  ``bench/bench_run.py`` compares against).

Chunks grow with the stage time (:class:`ChunkPlan`: 10 % of the elapsed steps, at least
a fifth of the window; a backend may ask for another fraction, ``chunk_growth``), so the
stop is at most ~10 % later than the earliest possible one and the per-chunk cost stays
negligible. The reference engine runs the same plan inside its own process.
"""

from __future__ import annotations

import importlib
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from jamanalysis._util import atomic_write_text, dumps_json
from jamanalysis.errors import BackendError

from .base import ProgressFn, Stage, StageResult, SystemSpec, evaluate_stop, stop_reason
from .process import CommandProfile, EngineProcess
from .thermo import TENSOR, THERMO_COLUMNS, ThermoSeries, parse_row, row_message, row_numbers

__all__ = ["StageContext", "StageDriver", "ChunkPlan", "NOT_JAMMED", "stage_result", "start_message", "done_message"]

#: Printed by the engine after the final input: everything before it has been done.
DONE_MARKER = "@@jamanalysis-stage-done@@"


@dataclass(frozen=True)
class StageContext:
    """Everything about one stage run: what :meth:`Backend.run_stage` was given.

    Attributes
    ----------
    stage, system
        The stage and the system.
    directory
        The stage directory (created by :meth:`StageDriver.clear`).
    previous
        The previous stage's state file (``None``: start from the initial state).
    target_phi
        φ_all after the affine change of the cell (volume stages).
    ranks
        MPI ranks.
    label
        The stage's name in progress lines.
    progress
        Receives progress lines (``None``: quiet).
    """

    stage: Stage
    system: SystemSpec
    directory: Path
    previous: Path | None = None
    target_phi: float | None = None
    ranks: int = 1
    label: str = ""
    progress: ProgressFn | None = None

    def say(self, message: str, **numbers: float) -> None:
        """Report progress: the line, and the numbers it shows (``t ke pressure phi``) as
        keywords, so that a consumer never parses the text."""
        if self.progress is not None:
            self.progress(f"[{self.label}] {message}", **numbers)

    def previous_relative(self) -> str | None:
        """The previous state file relative to the stage directory (the engine runs there)."""
        if self.previous is None:
            return None
        return os.path.relpath(Path(self.previous).resolve(), Path(self.directory).resolve())


@dataclass(frozen=True)
class ChunkPlan:
    """The ``run`` chunks of a stage: each ``growth`` (10 %) of the steps so far, at least
    a fifth of the window and at most 50000 steps (both multiples of the thermo interval),
    never past the time cap."""

    every: int
    min_chunk: int
    max_chunk: int
    cap_steps: int
    growth: float = 0.1

    @classmethod
    def for_stage(cls, stage: Stage, system: SystemSpec, every: int, growth: float = 0.1) -> "ChunkPlan":
        window_steps = stage.window_time / system.dt
        min_chunk = max(every, int(math.ceil(window_steps / 5 / every)) * every)
        max_chunk = max(min_chunk, 50000 // every * every)
        cap_steps = int(math.ceil(stage.max_time / system.dt / every)) * every
        return cls(every=every, min_chunk=min_chunk, max_chunk=max_chunk, cap_steps=cap_steps, growth=growth)

    def next(self, steps: int) -> int:
        """The length of the chunk after ``steps`` steps."""
        return min(max(self.min_chunk, int(self.growth * steps) // self.every * self.every), self.max_chunk,
                   self.cap_steps - steps)


NOT_JAMMED = {"jammed": False, "stable": False, "t_jam": float("nan"), "unstable": False}


def start_message(stage: Stage, target_phi: float | None) -> str:
    """The progress line at the start of a stage."""
    return "start: " + (f"{stage.kind} P={stage.pressure:g} case {stage.stress}" if stage.kind == "stress"
                        else f"{stage.kind} phi={target_phi:.5f}")


def done_message(res: StageResult) -> str:
    """The progress line at the end of a stage."""
    return (f"done: {res.reason}; t={res.time:.6g} steps={res.steps} P={res.pressure:.4e} "
            f"phi_all={res.phi_all:.5f} t_jam={'-' if res.t_jam is None else f'{res.t_jam:.4g}'} "
            f"wall={res.wall_seconds:.1f}s")


def stage_result(stage: Stage, system: SystemSpec, verdict: dict, last: dict, *, reason: str, wall: float,
                 target_phi: float | None, files: dict) -> StageResult:
    """The :class:`StageResult` of a finished stage from the stop condition's last
    ``verdict`` and the thermo row ``last`` (column name → value) of the final state."""
    tj = verdict["t_jam"]
    return StageResult(
        name=stage.name, status="complete", jammed=bool(verdict["jammed"]), stable=bool(verdict["stable"]),
        t_jam=tj if math.isfinite(tj) else None, time=last["time"], steps=int(last["step"]),
        atom_steps=int(last["step"]) * system.n, wall_seconds=wall,
        min_time_reached=(not math.isfinite(tj)) or last["time"] >= stage.min_tjam * tj,
        reason=reason, phi_all=system.particle_volume / last["vol"], pressure=last["press"],
        pressure_tensor={c: last[k] for c, k in TENSOR}, target_phi=target_phi, files=files)


def _prewarm() -> None:
    for name in ("jamanalysis.jamming", "jamanalysis.pipeline", "jamanalysis.analysis"):
        try:
            importlib.import_module(name)
        except Exception:  # pragma: no cover - the import is retried (and reported) where used
            return


class StageDriver:
    """Runs stages on one stdin-driven engine.

    Parameters
    ----------
    template
        Writes the final input (:meth:`final_input`), the ``run`` commands
        (:meth:`run_command`), the thermo interval (:meth:`thermo_every`) and names the
        final files (``atoms``, ``contacts``, ``restart``).
    profile
        Launches the engine; its timeout applies to each stage, and it learns the
        version from the engine's banner.
    label
        The engine's name in messages (``"LAMMPS"``).
    argv
        ``argv(ranks)``: the engine's command line (its commands come on stdin).
    quit_command
        Sent after the final input (then stdin is closed).
    finish
        ``finish(ctx, argv)``: brings the engine's final files into the stage's formats
        (``None``: they are written as they are).
    scratch
        Further files of a previous attempt to remove before a stage.
    progress_interval
        Seconds between progress lines.
    chunk_growth
        The :class:`ChunkPlan`'s growth: a chunk is this fraction of the steps so far (a
        stage stops at most that fraction after the first check that could stop it).
    """

    def __init__(self, template, profile: CommandProfile, *, label: str, argv: Callable[[int], list[str]],
                 quit_command: str = "quit\n", finish: Callable[[StageContext, list[str]], None] | None = None,
                 scratch: tuple[str, ...] = (), progress_interval: float = 2.0, chunk_growth: float = 0.1):
        self.template = template
        self.profile = profile
        self.label = label
        self.argv = argv
        self.quit_command = quit_command
        self.finish = finish
        self.scratch = tuple(scratch)
        self.progress_interval = progress_interval
        self.chunk_growth = float(chunk_growth)

    def clear(self, ctx: StageContext) -> None:
        """Create the stage directory and remove the outputs of an earlier attempt."""
        tpl = self.template
        ctx.directory.mkdir(parents=True, exist_ok=True)
        for name in (tpl.atoms, tpl.contacts, tpl.restart, "log.lammps", "in.lammps", "result.json",
                     *self.scratch):
            try:
                (ctx.directory / name).unlink()
            except FileNotFoundError:
                pass

    def run(self, ctx: StageContext, setup: str) -> StageResult:
        """Run the stage from its ``setup`` input (everything up to the first ``run``);
        writes ``in.lammps``, the final files and ``result.json``; returns the result.
        Raises :class:`BackendError` when the engine fails, times out or leaves a file out."""
        stage, system, directory, tpl = ctx.stage, ctx.system, ctx.directory, self.template
        argv = self.argv(ctx.ranks)
        plan = ChunkPlan.for_stage(stage, system, tpl.thermo_every(system), self.chunk_growth)
        sent = [setup]
        series = ThermoSeries()
        final_row: list[float] = []
        verdict, reason = dict(NOT_JAMMED), ""
        start = time.perf_counter()
        ctx.say(start_message(stage, ctx.target_phi))
        engine = EngineProcess(argv, directory, stdin=True, timeout=self.profile.timeout, label=self.label,
                               where=f"in stage {stage.name}", pid_file="engine.pid")
        # Modules needed after the engine is started (stop condition) and after it ends
        # (analysis: pandas, scipy) are imported on another thread while the engine runs.
        threading.Thread(target=_prewarm, daemon=True).start()
        last_progress = 0.0

        def fail():
            atomic_write_text(directory / "in.lammps", "".join(sent))
            raise engine.failure(f"{self.label} failed in stage {stage.name} ({directory})")

        def wait_for(step_target: int | None, marker: str | None = None):
            nonlocal last_progress
            while True:
                line = engine.readline()
                if line is None:
                    fail()
                if line:
                    # the banner names the version: no separate `-h` run needed
                    self.profile.note_banner(line)
                    if marker is not None and line.strip() == marker:
                        return
                    row = parse_row(line, len(THERMO_COLUMNS))
                    if row is not None:
                        if marker is not None:
                            final_row[:] = row  # the run 0 row of the dumped state
                        series.add(row)
                        if step_target is not None and int(row[0]) >= step_target:
                            return
                    elif line.startswith("ERROR"):
                        fail()
                now = time.perf_counter()
                if ctx.progress and series.rows and now - last_progress >= self.progress_interval:
                    last_progress = now
                    ctx.say(row_message(series.rows[-1], system.particle_volume),
                            **row_numbers(series.rows[-1], system.particle_volume))

        with engine:
            try:
                engine.send(setup)
                steps, first = 0, True
                while True:
                    n = plan.next(steps)
                    cmd = tpl.run_command(n, first)
                    sent.append(cmd)
                    engine.send(cmd)
                    first = False
                    steps += n
                    wait_for(steps)
                    verdict = evaluate_stop(stage, system, series.arrays())
                    reason = stop_reason(stage, verdict, series.rows[-1][1], steps, plan.cap_steps)
                    if reason is not None:
                        break
                final = tpl.final_input()
                sent.append(final)
                engine.send(final + f'print "{DONE_MARKER}"\n')
                wait_for(None, marker=DONE_MARKER)
                engine.send(self.quit_command)
                if engine.close() != 0:
                    fail()
            except BackendError:
                if not (directory / "in.lammps").is_file():
                    atomic_write_text(directory / "in.lammps", "".join(sent))  # e.g. after a timeout
                raise
        wall = time.perf_counter() - start
        atomic_write_text(directory / "in.lammps", "".join(sent))
        if self.finish is not None:
            self.finish(ctx, argv)
        for f in (tpl.atoms, tpl.contacts, tpl.restart):
            if not (directory / f).is_file():
                raise BackendError(f"{self.label} did not write {f} in stage {stage.name}", command=argv,
                                   directory=str(directory))
        s = series.arrays()
        last = {k: float(v[-1]) for k, v in s.items()}
        if final_row:
            last = dict(zip(THERMO_COLUMNS, (float(v) for v in final_row)))
        res = stage_result(stage, system, verdict, last, reason=reason, wall=wall, target_phi=ctx.target_phi,
                           files={"atoms": tpl.atoms, "contacts": tpl.contacts, "log": "log.lammps",
                                  "input": "in.lammps", "state": tpl.restart})
        ctx.say(done_message(res))
        atomic_write_text(directory / "result.json", dumps_json(res.to_dict()))
        return res
