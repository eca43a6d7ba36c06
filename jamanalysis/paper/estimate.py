"""How long a paper sweep takes: a cost model per stage, calibrated on measured runs.

A stress stage at applied pressure P runs for T(P) = T₀ + c/P simulated τ (the jam
criterion needs the kinetic energy to decay, T₀, and t_jam ∝ 1/P), capped by the stage's
``max_time``; a volume stage (method V) for T_vol. Its cost is N · T/Δt atom-steps at a
throughput R atom-steps per second per core (one rank). :data:`MODEL` holds the constants
measured on LAMMPS runs (``calibrate`` refits them from any sweep directory's manifests:
``python -m jamanalysis.paper.estimate DIR...``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

__all__ = ["MODEL", "stage_times", "run_seconds", "estimate", "calibrate", "format_estimate"]

#: T0 (tau), c (tau * pressure), T_vol (tau per volume step), R (atom-steps / s / core):
#: from LAMMPS runs of the tiny and small presets (N = 200 and 1000, f_drag = 0 and 0.1-1,
#: P = 1e-3 … 1e-2); see docs/paper.md.
MODEL = {"T0": 6000.0, "c": 2.0, "T_vol": 3000.0, "R": 4.0e6}


def stage_times(params: dict) -> list[float]:
    """The estimated simulated time (τ) of each stage of a run (its protocol's stages)."""
    from jamanalysis.backends.protocols import build_protocol, default_max_time

    proto = build_protocol(params["method"], params["pressure"], p0=params.get("p0"), cycles=params.get("cycles"),
                           steps=params.get("steps"), dphi=params.get("dphi"),
                           max_volume_steps=params.get("max_volume_steps"))
    cap = params.get("max_time")
    out = []
    n_vol = 0
    for st in proto.stages:
        if st.kind == "volume":
            n_vol += 1
            if n_vol > 6:  # the decompression stops when P <= P_f: a few steps of 0.01 at these pressures
                continue
            out.append(MODEL["T_vol"])
            continue
        p = st.pressure
        t = MODEL["T0"] + MODEL["c"] / p
        out.append(min(t, cap if cap else default_max_time(p)))
    return out


def run_seconds(params: dict) -> float:
    """Estimated core-seconds of one run."""
    steps = sum(stage_times(params)) / float(params.get("dt") or 0.02)
    return params["n"] * steps / MODEL["R"] * max(1, int(params.get("ranks") or 1))


def estimate(runs) -> dict:
    """Runs, core-hours and per-block core-hours of a sweep's runs (``SweepRun`` list)."""
    per_block: dict[str, float] = {}
    total = 0.0
    for r in runs:
        s = run_seconds(r.params.to_dict() if hasattr(r.params, "to_dict") else dict(r.params))
        total += s
        for b in r.blocks or ["-"]:
            per_block[b] = per_block.get(b, 0.0) + s
    return {"runs": len(runs), "core_hours": total / 3600.0, "blocks": {k: v / 3600.0 for k, v in per_block.items()}}


def format_estimate(est: dict, cores: int) -> str:
    lines = [f"estimated cost: {est['core_hours']:.2f} core-hours for {est['runs']} runs "
             f"(about {est['core_hours'] / max(cores, 1):.2f} h on {cores} cores); per block (shared runs counted "
             "in each):"]
    for b, h in est["blocks"].items():
        lines.append(f"  {b:<14s} {h:8.2f} core-h")
    lines.append(f"model: stress stage T = {MODEL['T0']:g} + {MODEL['c']:g}/P tau (capped), volume step "
                 f"{MODEL['T_vol']:g} tau, {MODEL['R']:.3g} atom-steps/s per core")
    return "\n".join(lines) + "\n"


def calibrate(dirs) -> dict:
    """Fit the model to measured stages of run directories below ``dirs``: T₀, c by least
    squares of the stress stages' simulated time against 1/P, R from atom-steps / wall."""
    import numpy as np

    ts, invp, steps, walls, vols = [], [], [], [], []
    for d in dirs:
        for m in Path(d).rglob("manifest.json"):
            try:
                obj = json.loads(m.read_text())
            except (OSError, ValueError):
                continue
            n = (obj.get("parameters") or obj.get("params") or {}).get("n")
            for st in obj.get("stages", []):
                w, nsteps = st.get("wall_seconds"), st.get("steps")
                tgt = st.get("target") or {}
                if not (isinstance(w, (int, float)) and nsteps and n):
                    continue
                steps.append(n * nsteps)
                walls.append(w)
                t = st.get("time")
                if tgt.get("kind") == "stress" and t:
                    ts.append(t)
                    invp.append(1.0 / tgt["pressure"])
                elif t:
                    vols.append(t)
    out = {"stages": len(walls)}
    if len(ts) >= 2:
        A = np.vstack([np.ones(len(ts)), invp]).T
        (t0, c), *_ = np.linalg.lstsq(A, np.array(ts), rcond=None)
        out.update(T0=float(t0), c=float(c))
    if vols:
        out["T_vol"] = float(np.mean(vols))
    if walls:
        out["R"] = float(np.sum(steps) / np.sum(walls))
    return out


if __name__ == "__main__":  # pragma: no cover - a measurement tool
    print(json.dumps(calibrate(sys.argv[1:]), indent=1))

