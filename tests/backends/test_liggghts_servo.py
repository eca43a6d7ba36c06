"""The LIGGGHTS stress servo: its gain (ε̇_α = (P_αα − P)/(P T_s), T_s = max(P_damp,
t_k k_n/(d P))) read off the engine's own cell at P = 1e-1 … 1e-4, and the stop of a stage
as soon as the shared jammed criterion holds (chunks of 1 % of the stage), checked on the
thermo rows the engine logged."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from conftest import missing_engine

from jamanalysis.backends.base import InitialState, Stage, SystemSpec, evaluate_stop, stop_reason
from jamanalysis.backends.driver import ChunkPlan
from jamanalysis.backends.liggghts import (CHUNK_GROWTH, SLOW_STIFFNESS_TIME, STIFFNESS_TIME, LiggghtsBackend,
                                           LiggghtsProfile, LiggghtsTemplate, servo_time)
from jamanalysis.backends.thermo import THERMO_COLUMNS
from jamanalysis.errors import ParameterError

PRESSURES = (1e-1, 1e-2, 1e-3, 1e-4)


@pytest.fixture(scope="module")
def liggghts():
    exe = LiggghtsProfile().executable()
    if exe is None:
        missing_engine("LIGGGHTS (liggghts)")
    return exe


def test_servo_time_and_chunks():
    system = SystemSpec(n=100, mu=0.2)
    for P in PRESSURES:
        st = Stage(name="Pf", kind="stress", pressure=P, stress="iii")
        assert servo_time(st, system) == max(2.25, 0.2 / P)
        assert servo_time(st, system, SLOW_STIFFNESS_TIME) == max(2.25, 2.0 / P)
    # the stiffness bound scales with k_n and 1/d, not with the time step
    st = Stage(name="Pf", kind="stress", pressure=1e-3, stress="iii")
    big = SystemSpec(n=100, mu=0.2, kn=4.0, dt=0.01, diameters=(2.0,) * 100)
    assert servo_time(st, big) == pytest.approx(STIFFNESS_TIME * 4.0 / (2.0 * 1e-3))
    with pytest.raises(ParameterError):
        servo_time(st, system, 0.0)
    with pytest.raises(ParameterError):
        LiggghtsBackend(stiffness_time=-1.0)
    # 1 % of the steps so far, never below a fifth of the window (450 steps here)
    plan = ChunkPlan.for_stage(st, system, every=50, growth=CHUNK_GROWTH)
    assert [plan.next(s) for s in (0, 45_000, 100_000, 1_000_000)] == [450, 450, 1000, 10_000]
    assert LiggghtsBackend().driver.chunk_growth == CHUNK_GROWTH


@pytest.mark.parametrize("tk", [STIFFNESS_TIME, SLOW_STIFFNESS_TIME])
def test_the_gain_is_the_engine_s(liggghts, tmp_path, tk):
    """While no particle touches (P_αα = 0) each cell length shrinks by (1 − Δt/T_s) a
    step: V_n = V_0 (1 − Δt/T_s)^(3n), read from the engine's thermo at every step (27
    spheres at rest on a cubic lattice of spacing 4: no contact until the cell has shrunk
    fourfold)."""
    system = SystemSpec(n=27, mu=0.2)
    g = np.arange(3) * 4.0 + 2.0
    state = InitialState(length=12.0, positions=np.array([(x, y, z) for z in g for y in g for x in g]),
                         diameters=np.ones(27), velocities=np.zeros((27, 3)), masses=system.masses())
    tpl = LiggghtsTemplate()
    for P in PRESSURES:
        st = Stage(name="Pf", kind="stress", pressure=P, stress="iii")
        d = tmp_path / f"P{P:g}"
        d.mkdir()
        (d / tpl.data).write_text(tpl.data_file(state, system))
        text = tpl.stage_input(st, system, start="data", lengths=(12.0,) * 3, stiffness_time=tk)
        (d / "in.txt").write_text(text + "thermo 1\nrun 60\n")
        proc = subprocess.run(list(liggghts) + ["-in", "in.txt", "-log", "log.txt"], cwd=d, capture_output=True,
                              text=True, stdin=subprocess.DEVNULL, timeout=120)
        assert proc.returncode == 0, proc.stdout[-2000:]
        rows = _rows(d / "log.txt")
        assert rows[0, 0] == 0 and rows[-1, 0] == 60
        free = rows[:, 3] == 0  # no contact, no motion: the servo's dilute rate alone
        assert free.all()
        n, vol = rows[free, 0], rows[free, 10]
        ts = servo_time(st, system, tk)
        np.testing.assert_allclose(vol / vol[0], (1 - system.dt / ts) ** (3 * n), rtol=1e-12)


def _rows(log) -> np.ndarray:
    """The thermo rows of a LIGGGHTS log (every chunk's), each step once."""
    rows = []
    with open(log) as f:
        lines = f.read().splitlines()
    for line in lines:
        w = line.split()
        if len(w) == len(THERMO_COLUMNS):
            try:
                rows.append([float(x) for x in w])
            except ValueError:
                pass
    rows = np.array(rows)
    _, first = np.unique(rows[:, 0], return_index=True)
    return rows[np.sort(first)]


def _check_stage(out, stage: Stage, system: SystemSpec) -> None:
    """The stage jammed at P, and stopped within a chunk of the first row at which the
    stop condition held (the criterion and t >= 2 t_jam), read on its logged rows."""
    import json

    res = json.loads((out / "stages" / "00-Pf" / "result.json").read_text())
    assert res["jammed"] and res["reason"] == "jammed"
    P = stage.pressure
    for c in ("xx", "yy", "zz"):
        assert abs(res["pressure_tensor"][c] - P) <= stage.p_tol * P
    rows = _rows(out / "stages" / "00-Pf" / "log.lammps")
    s = {k: rows[:, j] for j, k in enumerate(THERMO_COLUMNS)}
    assert s["time"][-1] == res["time"]
    first = None
    for i in range(2, len(rows) + 1):
        v = evaluate_stop(stage, system, {k: a[:i] for k, a in s.items()})
        if stop_reason(stage, v, s["time"][i - 1], 0, 10 ** 12) is not None:
            first = s["time"][i - 1]
            break
    assert first is not None
    # a chunk: a fifth of the window or 1 % of the stage
    assert first <= res["time"] <= first + max(stage.window_time / 5, CHUNK_GROWTH * res["time"]) + 1


def _run(tmp_path, P, tk, n=100, seed=1):
    import jamanalysis.runs.runner as runner
    from jamanalysis.runs.params import RunParams

    params = RunParams(backend="liggghts", method="I", n=n, mu=0.2, pressure=P, stress="iii", seed=seed)
    out = tmp_path / f"P{P:g}-tk{tk:g}"
    real = runner.get_backend
    runner.get_backend = lambda name, **kw: LiggghtsBackend(stiffness_time=tk, **kw)
    try:
        runner.run(params, out)
    finally:
        runner.get_backend = real
    assert f"t_k={tk!r}" in (out / "stages" / "00-Pf" / "in.lammps").read_text()
    return out, params.protocol().stages[0], params.system()


@pytest.mark.parametrize("P", [1e-1, 1e-2])
def test_stage_stops_as_soon_as_jammed(liggghts, tmp_path, P):
    out, stage, system = _run(tmp_path, P, STIFFNESS_TIME)
    _check_stage(out, stage, system)


@pytest.mark.slow
@pytest.mark.parametrize("P, tk", [(1e-3, STIFFNESS_TIME), (1e-4, STIFFNESS_TIME), (1e-1, SLOW_STIFFNESS_TIME),
                                   (1e-2, SLOW_STIFFNESS_TIME), (1e-3, SLOW_STIFFNESS_TIME),
                                   (1e-4, SLOW_STIFFNESS_TIME)])
def test_servo_jams_at_every_pressure(liggghts, tmp_path, P, tk):
    """Method I, N = 100: the default and the slower gain jam from P = 1e-1 to 1e-4 (the
    slower gain at P = 1e-4: ~3.5e4 τ of stage)."""
    out, stage, system = _run(tmp_path, P, tk)
    _check_stage(out, stage, system)
    assert math.isfinite(stage.pressure)
