"""Strain probes of a reference-engine state, as a program: ``python -m
jamanalysis.backends.reference.probe PROBE.json`` (``jamanalysis.runs.probes`` writes the
file and starts the processes; ``docs/moduli.md``, "Strain probes").

The same steps as the LAMMPS inputs of the probes, on the engine's own state file
(``state.restart``: particles, cell, tangential histories):

* **base** (a run without ``deformation``): the state is read, the cell made triclinic
  (it may tilt; a rectilinear cell stays as it is), the packing quenched at fixed cell —
  ``fix nve/sphere`` + ``fix viscous γ`` + ``fix viscous/sphere γ``
  (:func:`.strain.quench`), stopped once the largest |F_i| and |T_i|/R_i is below each
  tolerance in turn, every ``halt_every`` steps as ``fix halt``; each level starts as a
  LAMMPS ``run`` (set-up: forces recomputed without advancing the histories, the drag
  applied). The relaxed state is dumped at the set-up of a ``run 0`` and saved (``save``).
* **probe** (a run with ``deformation`` F, 3 × 3 upper triangular): the state is read,
  velocities and spins set to zero, the cell and the particles strained affinely about the
  cell's lower corner (h → F h, fractional coordinates kept: ``change_box ... remap``),
  then the *affine step* (:func:`.strain.affine_history`: the histories advance by the
  affine relative tangential displacement, LAMMPS's ``run 1`` with ``fix deform ... remap
  v`` and no integrator; the step counter advances by one), a ``run 0`` (the affine stress,
  dumped to ``DIRECTORY/affine``), the quench as the base's, and the dumps of the relaxed
  state in ``DIRECTORY``.

The probe file::

    {"format": "jamanalysis-reference-probe/1", "state": "base.restart", "threads": 1,
     "damping": 0.1, "tolerances": [t1, t2], "max_steps": 400000, "halt_every": 10,
     "step_time": 1e4,
     "runs": [{"label": "xx+", "directory": "probe-xxp", "deformation": [[...], ...]}, ...]}

Paths are relative to the file's folder. Every run of the file starts from ``state``.

Stdout: one line per stress, as the LAMMPS inputs print them: ``JAMPROBE LABEL level=L
step=S res=R ke=KE pxx=... pyz=... xlo=... yz=... vol=V`` (floats in ``repr``: exact),
level 0 the state before the quench (the base as read, a probe after its affine step),
level k after the quench to the k-th tolerance; the pressures are the contact virial / V
(``compute pressure NULL virial``) of the last force evaluation. ``ERROR: ...`` and exit
status 1 on failure.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from . import lmpio, strain
from .engine import Engine, EngineError

__all__ = ["MARK", "PRESSURE", "CELL", "load", "deform", "affine_step", "quench", "record", "line", "dump",
           "run_file", "main"]

MARK = "JAMPROBE"
#: The pressure components of a record, in the engine's virial order.
PRESSURE = ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz")
#: The cell of a record (LAMMPS's thermo keywords).
CELL = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi", "lx", "ly", "lz", "xy", "xz", "yz")


def load(path, threads: int | None = None) -> Engine:
    """The engine of a state file at fixed cell, its cell free to tilt (``change_box all
    triclinic``), the step counter kept (``read_restart``)."""
    eng = Engine.from_state(Engine.load_state(path), threads=threads)
    eng.triclinic = True
    eng.set_fixed_cell()
    return eng


def deform(eng: Engine, F) -> None:
    """Strain the cell and the particles affinely: h → F h about the cell's lower corner,
    every particle keeping its fractional coordinates (``change_box ... remap``). ``F``
    must keep the cell upper triangular."""
    F = np.asarray(F, dtype=float)
    if F.shape != (3, 3) or not np.all(np.isfinite(F)) or np.any(F[np.tril_indices(3, -1)] != 0):
        raise EngineError("the deformation must be a finite upper-triangular 3 x 3 matrix")
    s = eng._fractional()
    b = eng.box
    H0 = np.array([[b[3] - b[0], b[8], b[7]], [0.0, b[4] - b[1], b[6]], [0.0, 0.0, b[5] - b[2]]])
    H1 = F @ H0
    lo = b[0:3].copy()
    b[3:6] = lo + np.diag(H1)
    b[6], b[7], b[8] = H1[1, 2], H1[0, 2], H1[0, 1]
    if np.any(b[6:9] != 0) and not eng.triclinic:
        raise EngineError("a tilt needs a triclinic cell")
    h = eng.h
    eng.x[:, 0] = h[0] * s[:, 0] + h[5] * s[:, 1] + h[4] * s[:, 2] + b[0]
    eng.x[:, 1] = h[1] * s[:, 1] + h[3] * s[:, 2] + b[1]
    eng.x[:, 2] = h[2] * s[:, 2] + b[2]
    eng._check_cell()


def affine_step(eng: Engine, F, step_time: float) -> int:
    """The affine step of a strain F just applied (module notes): over a time
    ``step_time`` the field v = G x, G = (F − I)/T, with the spin of W = ½(G − Gᵀ); the
    histories of the touching pairs advance, nothing moves. Returns the pairs capped."""
    G = (np.asarray(F, dtype=float) - np.eye(3)) / float(step_time)
    W = 0.5 * (G - G.T)
    spin = np.array([W[2, 1], W[0, 2], W[1, 0]])
    eng.v[:] = 0.0
    eng.om[:] = 0.0
    eng.setup()  # the list at the strained positions (a run's set-up: no history advanced)
    from .geometry import image_shifts

    p = eng.prm
    capped = strain.affine_history(eng.pk, eng.off, eng.nbr, eng.ncode, eng.shear, image_shifts(eng.h),
                                   np.ascontiguousarray(G), spin, float(step_time), p[0], p[1], p[2], p[3], p[4])
    eng.step += 1
    return int(capped)


def quench(eng: Engine, damping: float, tol: float, max_steps: int, every: int = 10) -> tuple[int, bool]:
    """One quench level (``run MAX`` with ``fix halt EVERY v_res < tol``), from the set-up
    of a run. Returns (steps, halted)."""
    eng.setup()
    strain.apply_drag(eng.pk, eng.ft, float(damping))
    left = int(max_steps)
    pending = False
    steps = 0
    while left > 0:
        status, done, _ = strain.quench(
            eng.pk, eng.ft, eng.box, eng.off, eng.nbr, eng.ncode, eng.shear, eng.xhold, eng.box_hold, eng.bounds,
            eng.reach, eng.rowid, eng.buf, eng.vir_t, eng.virial, eng.ksph, eng.prm, float(damping), float(tol),
            left, pending, eng.step, int(every))
        pending = False
        eng.step += done
        steps += done
        left -= done
        if status == strain.ST_HALT:
            return steps, True
        if status == strain.ST_REBUILD:
            eng.rebuild()
            pending = True
        elif status == strain.ST_NONFINITE:
            raise EngineError(f"non-finite positions in the quench at step {eng.step + 1}")
    return steps, False


def record(eng: Engine, label: str, level: int) -> dict:
    """The stress record of the current state (the module's stdout line, as a dict)."""
    b = eng.box
    vol = eng.volume
    tr, _ = eng.kinetic()
    out = {"label": label, "level": int(level), "step": int(eng.step), "res": float(strain.residual(eng.pk, eng.ft)),
           "ke": float(0.5 * (tr[0] + tr[1] + tr[2]))}
    out.update({k: float(v) / vol for k, v in zip(PRESSURE, eng.virial)})
    h = eng.h
    out.update(xlo=float(b[0]), xhi=float(b[3]), ylo=float(b[1]), yhi=float(b[4]), zlo=float(b[2]), zhi=float(b[5]),
               lx=float(h[0]), ly=float(h[1]), lz=float(h[2]), xy=float(b[8]), xz=float(b[7]), yz=float(b[6]),
               vol=float(vol))
    return out


def line(rec: dict) -> str:
    """The stdout line of a record (module notes)."""
    words = [MARK, rec["label"]] + [f"{k}={rec[k]!r}" for k in rec if k != "label"]
    return " ".join(words)


def dump(eng: Engine, directory) -> None:
    """Atom and contact dumps of the state at the set-up of a ``run 0``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    eng.setup()
    lmpio.write_atoms_dump(directory / "atoms.dump", eng.step, eng.box, eng.triclinic, eng.tag, eng.radius,
                           eng.mass, eng.x, eng.v, eng.om)
    i1, i2, vals = eng.contacts()
    lmpio.write_contacts_dump(directory / "contacts.dump", eng.step, eng.box, eng.triclinic, i1, i2, vals)


def run_file(spec: dict, folder: Path, out=sys.stdout) -> None:
    """Every run of a probe file (module notes), its records printed to ``out``."""
    if spec.get("format") != "jamanalysis-reference-probe/1":
        raise EngineError("not a reference-engine probe file")
    folder = Path(folder)
    state = folder / spec["state"]
    damping = float(spec["damping"])
    tols = [float(t) for t in spec["tolerances"]]
    max_steps = int(spec["max_steps"])
    every = int(spec.get("halt_every", 10))
    step_time = float(spec.get("step_time", 1e4))
    threads = spec.get("threads")
    if not (damping > 0 and tols and all(t > 0 for t in tols) and max_steps > 0 and every > 0 and step_time > 0):
        raise EngineError("need damping > 0, tolerances > 0, max_steps > 0, halt_every > 0, step_time > 0")

    def emit(rec):
        print(line(rec), file=out, flush=True)

    for r in spec["runs"]:
        label = str(r["label"])
        if not label or any(c.isspace() for c in label):
            raise EngineError(f"bad run label {label!r}")
        eng = load(state, threads)
        directory = folder / r["directory"]
        F = r.get("deformation")
        if F is None:
            eng.setup()
        else:
            eng.v[:] = 0.0
            eng.om[:] = 0.0
            eng.setup()
            deform(eng, F)
            affine_step(eng, F, step_time)
            dump(eng, directory / "affine")  # a run 0: the record below is of its set-up
        emit(record(eng, label, 0))
        t0 = time.perf_counter()
        for level, tol in enumerate(tols, start=1):
            quench(eng, damping, tol, max_steps, every)
            emit(record(eng, label, level))
        dump(eng, directory)
        if r.get("save"):
            eng.save(folder / r["save"])
        print(f"progress: {label} relaxed in {time.perf_counter() - t0:.2f} s", file=out, flush=True)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m jamanalysis.backends.reference.probe PROBE.json", file=sys.stderr)
        return 2
    path = Path(argv[0])
    try:
        run_file(json.loads(path.read_text()), path.parent)
    except (EngineError, OSError, ValueError, KeyError, TypeError) as e:
        msg = " ".join(str(e).split())
        print(f"ERROR: {type(e).__name__}: {msg}", flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
