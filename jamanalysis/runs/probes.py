"""Elastic moduli of a run's final packing by strain probes on the run's engine (LAMMPS or
the reference engine), and the report that sets them beside the stiffness-matrix route
(:func:`jamanalysis.moduli.moduli`).

The probes (docs/moduli.md, "Strain probes"), as the LAMMPS inputs run them; the reference
engine runs the same steps on its own state file (``python -m
jamanalysis.backends.reference.probe``, :mod:`jamanalysis.backends.reference.probe`; see
"The reference engine" below)

1. *Base.* The final stage's ``state.restart`` (atoms, cell, velocities, spins and the
   tangential contact history) is read by LAMMPS, the cell made triclinic
   (``change_box all triclinic``) and the packing quenched **at fixed cell**: ``fix
   nve/sphere`` with ``fix viscous`` and ``fix viscous/sphere`` (damping γ, default
   :data:`DAMPING` = 0.1 m/τ, and γ for the spins), stopped by ``fix halt`` once the
   largest force and torque/radius on any particle is below ``force_tol`` × ⟨F_n⟩
   (⟨F_n⟩ the mean normal force of the final contacts; default :data:`FORCE_TOL` =
   1e-9), then run on to a tolerance :data:`TIGHTEN` (100) times smaller. The stress at
   the first tolerance minus the stress at the second is the *quench noise* (the error of
   the first, measured); the second is the stress used. The relaxed base is dumped (atom
   and contact dumps in the run directory's formats) and written as a restart.
2. *Probes.* For each Voigt strain component b (:data:`jamanalysis.moduli.VOIGT`: xx yy zz
   yz xz xy, engineering shear strains) and each of ``+ε, −ε`` (and ``±ε/2`` for the
   linearity check) one LAMMPS process reads the base restart, sets velocities and spins
   to zero and strains the packing affinely, cell and particles (``change_box ...
   remap``): a normal strain scales the cell's edge (and the tilts that follow it), a
   shear strain adds a tilt (``yz``: y += γ z, ``xz``: x += γ z, ``xy``: x += γ y). A
   remap moves the particles but not the contacts' tangential histories, which LAMMPS
   advances only from relative velocities; a quasi-static strain loads them. So an
   *affine step* follows: the particles get the affine velocities v_a = (ε/T) x_c
   (and, for a tilt, the spin of its rotation part), the cell the matching velocity
   (``fix deform ... remap v``, which gives the periodic images the cell's velocity) and
   one time step T = :data:`STEP_DT` runs with no integrator: nothing moves, each history
   advances by the affine relative tangential displacement, projected on the new tangent
   plane, and the contacts' dashpots, ∝ ε/T, stay negligible. The cell is set back to the
   strained one. The stress at that instant (``run 0``) is the *affine* response; then the
   packing is quenched at the new fixed cell as the base was.
3. *Stress.* ``compute pressure NULL virial`` (the contact virial, pressure positive);
   σ = −P (tension positive, the convention of :func:`jamanalysis.moduli.moduli`). LAMMPS
   keeps six components of Σ r ⊗ F, r_a F_b for a ≤ b; with tangential forces that tensor
   is symmetric only where the torques balance. It is the relaxed moduli's stress; the
   affine ones (torques out of balance) take the symmetric part −(1/V) Σ sym(r ⊗ F) of
   the contact forces dumped at that instant, and the relaxed tensor from the dumps is
   reported beside the virial one (``stress_check``).
   A tilt is a simple shear, F = I + γ e_a e_cᵀ = (I + W)(I + ε) to first order: its stress
   is the pure-shear stress rotated by W, so the pre-stress term W σ₀ − σ₀ W is
   subtracted (σ₀ the base stress) to give the response to the symmetric strain, as the
   stiffness route defines it.
4. *Moduli.* C_ab = (σ_a(+ε_b) − σ_a(−ε_b)) / (2 ε) (the actual strain read back from
   the deformed cell), K = (1/9) Σ_{a,b ≤ zz} C_ab, G = the mean of ½ e_k · C · e_k
   over the five orthonormal deviatoric strains (xx−yy, xx+yy−2zz, yz, xz, xy), as
   :func:`jamanalysis.moduli.moduli` defines them.

Checks reported with the moduli: the linearity (C at ε against C at ε/2), the one-sided
differences (σ(±ε) − σ₀)/(±ε) against each other, the quench noise of every relaxation
against K ε / 100, and the contacts that slide: at the Coulomb cap (|F_t| ≥ (1 − tol) μ
F_n, from the contact dumps of ``compute pair/local``) after a probe but not before it,
or the reverse, and the contacts made or lost.

The probes run in ``jobs`` LAMMPS processes at once, one process per probe, each tied to
this process (:class:`jamanalysis.backends.process.EngineProcess`).

The quasi-static path (``path="quasistatic"``, LAMMPS only). Step 2 above applies the
strain in one jump; where contacts sit at the Coulomb cap that gives the response to a step
strain, not the linear branch the stiffness route computes (docs/moduli.md, "The sliding
branch against quasi-static strain probes"). On this path each probe instead deforms the
cell by the same F (``fix deform ... erate ... remap v``, the tilts of a scaled row
following it) with the particles started on the affine velocity field and the spin of a
tilt's rotation, ``fix nve/sphere`` and the contacts' dashpots only, through the segments
:data:`QS_SCHEDULE`: 0.9 ε at 10 × the final rate, then 0.1 ε at the final rate |ε| ×
:data:`QS_RATE` (1e-3 / τ: 190 τ per probe whatever ε). The lag of the packing behind the
cell when the loading stops, which takes the sliding contacts off the cap in the quench,
is ∝ the final rate, so the final rate scales with ε; the faster first segment only saves
time, its lag decaying over the last one. Then velocities and spins are zeroed and the
packing quenched and read as on the step path. The affine response (``C_affine``) is the
step path's, from a second, short process per probe (the affine step and its dumps, no
quench).

The reference engine. A run of the ``reference`` backend keeps its final state as the
engine's ``state.restart`` (an ``.npz`` archive: particles, cell, tangential histories),
which LAMMPS cannot read; its probes run on the engine itself, with the same steps,
tolerances and records: the base quench (``fix nve/sphere`` + ``fix viscous`` + ``fix
viscous/sphere`` at fixed cell, stopped as ``fix halt`` every 10 steps; each tolerance
level from a run's set-up), the strain as ``change_box ... remap`` (h → F h about the
cell's lower corner, fractional coordinates kept), the affine step as a kernel that
advances every touching pair's history by its relative tangential velocity in the field
v = ((F − I)/T) x with the spin of its rotation part over T = :data:`STEP_DT` (projected on
the tangent plane and capped as the pair loop does: LAMMPS's ``run 1`` with ``fix deform
... remap v``), the stress the contact virial / V. The engine reads a state exactly
(loading and continuing is bit for bit the same as continuing in memory), so one process
runs several probes, each from the saved base: ``jobs`` processes at once share the 24
probes, each on one Numba thread.
"""

from __future__ import annotations

import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from jamanalysis.errors import BackendError, InputError, ParameterError

__all__ = ["DAMPING", "FORCE_TOL", "TIGHTEN", "MAX_STEPS", "DEFAULT_STRAIN", "STEP_DT", "ROUTES", "PROBE_BACKENDS",
           "PATHS", "QS_RATE", "QS_SCHEDULE",
           "RunState", "locate", "strain_probes", "probe_moduli", "hessian_section", "dumps_moduli",
           "isotropic_moduli"]

#: Viscous damping γ of the quench (``fix viscous`` and ``fix viscous/sphere``), m/τ.
DAMPING = 0.1
#: The quench stops when max_i |F_i| and max_i |T_i| / R_i are below this times ⟨F_n⟩.
FORCE_TOL = 1e-9
#: The second quench tolerance is FORCE_TOL / TIGHTEN; the stress change between the two
#: is the measured quench noise.
TIGHTEN = 100.0
#: Most time steps of one quench level before it is given up (reported, not an error).
MAX_STEPS = 400_000
#: Default strain amplitude ε.
DEFAULT_STRAIN = 1e-6
#: The routes of :func:`probe_moduli`.
ROUTES = ("both", "probe", "hessian")
#: The backends whose run directories the strain probes read (a run without a backend
#: name is a LAMMPS run).
PROBE_BACKENDS = ("lammps", "reference")

_VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")
_VOIGT_INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
# the shear probes' displacement gradient entry (a, c): u_a = γ x_c (LAMMPS's tilts)
_SHEAR = {"yz": (1, 2), "xz": (0, 2), "xy": (0, 1)}
_DEVIATORIC = (
    np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0]) / math.sqrt(2.0),
    np.array([1.0, 1.0, -2.0, 0.0, 0.0, 0.0]) / math.sqrt(6.0),
    np.array([0.0, 0.0, 0.0, math.sqrt(2.0), 0.0, 0.0]),
    np.array([0.0, 0.0, 0.0, 0.0, math.sqrt(2.0), 0.0]),
    np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.sqrt(2.0)]),
)
_MARK = "JAMPROBE"
_PRESSURE = ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz")
_CELL = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi", "lx", "ly", "lz", "xy", "xz", "yz")


def _g(x: float) -> str:
    return repr(float(x))


def isotropic_moduli(C: np.ndarray) -> tuple[float, float]:
    """(K, G) of a 6 × 6 Voigt stiffness tensor: K = (1/9) Σ_{a,b ≤ zz} C_ab; G the mean of
    ½ e_k · C · e_k over five orthonormal deviatoric strains."""
    C = np.asarray(C, dtype=float)
    return float(np.sum(C[:3, :3]) / 9.0), float(np.mean([0.5 * v @ C @ v for v in _DEVIATORIC]))


def _check_strain(strain) -> None:
    if not (isinstance(strain, (int, float)) and math.isfinite(strain) and strain > 0):
        raise ParameterError("strain", f"must be a finite positive number, not {strain!r}")
    if strain > 1e-2:
        raise ParameterError("strain", f"must be small (at most 1e-2), not {strain!r}")


def _check_path(path) -> None:
    if path not in PATHS:
        raise ParameterError("probe_path", f"unknown path {path!r} (choose from {', '.join(PATHS)})")


def _check_options(slide_tol, sliding) -> None:
    from jamanalysis.moduli import SLIDING_MODELS

    if not (isinstance(slide_tol, (int, float)) and 0.0 <= slide_tol < 1.0):
        raise ParameterError("slide_tol", f"must be in [0, 1), not {slide_tol!r}")
    if sliding not in SLIDING_MODELS:
        raise ParameterError("sliding", f"unknown model {sliding!r} (choose from {', '.join(SLIDING_MODELS)})")


# ----------------------------------------------------------------------------- the run
@dataclass
class RunState:
    """What the probes need of a run directory (:func:`locate`)."""

    path: Path
    backend: str | None
    state: Path | None           # the final stage's restart (LAMMPS's, or the reference engine's .npz)
    atoms: Path                  # final/atoms.dump
    contacts: Path               # final/contacts.dump
    mu: float
    kn: float
    kt: float
    dt: float
    final_stage: str | None


def locate(run_dir: str | os.PathLike, *, need_state: bool = True) -> RunState:
    """The final state of a run directory, checked.

    Raises
    ------
    InputError
        Not a run directory, a run that is not complete, no final dumps, or (with
        ``need_state``) a final stage without a restart.
    ParameterError
        ``route``: with ``need_state``, a run of a backend the probes do not run on
        (:data:`PROBE_BACKENDS`; the stiffness route needs no engine).
    """
    from jamanalysis.runs.rundir import RunDir

    rd = RunDir(run_dir)
    if not rd.path.is_dir():
        raise InputError(rd.path, "not a directory")
    if not rd.exists():
        raise InputError(rd.path, "not a run directory (no manifest.json or summary.json)")
    status = rd.status()
    if status != "complete":
        raise InputError(rd.path, f"the run is {status}, not complete: it has no final state")
    m = rd.read_manifest()
    if m is None:
        raise InputError(rd.path, "no manifest.json: the run's parameters are unknown")
    if not rd.final_atoms.is_file() or not rd.final_contacts.is_file():
        raise InputError(rd.final_dir, "no final state (final/atoms.dump and final/contacts.dump)")
    params = rd.parameters
    system = m.system if isinstance(m.system, dict) else {}
    try:
        mu = float(system.get("mu", params.get("mu")))
        kn = float(system.get("kn", 1.0))
        kt = float(system.get("kt", 1.0))
        dt = float(system.get("dt", params.get("dt", 0.02)))
    except (TypeError, ValueError):
        raise InputError(rd.manifest_path, "no readable mu, kn, kt, dt in the manifest") from None
    state = None
    entry = next((s for s in reversed(m.stages) if s.name == m.final_stage and s.status == "complete"), None)
    if entry is not None:
        p = rd.stage_file(entry, "state")
        state = p if p.is_file() else None
    backend = m.backend_name
    if need_state:
        if backend is not None and backend not in PROBE_BACKENDS:
            raise ParameterError("route", f"strain probes run on the LAMMPS and reference engines, not on this "
                                          f"run's backend {backend!r} ({rd.path}): choose the stiffness route, "
                                          f"hessian")
        if state is None:
            raise InputError(rd.path, f"no restart of the final stage {m.final_stage!r} (stages/NN-NAME/state.restart)")
    return RunState(path=rd.path, backend=backend, state=state, atoms=rd.final_atoms, contacts=rd.final_contacts,
                    mu=mu, kn=kn, kt=kt, dt=dt, final_stage=m.final_stage)


def _read_packing(atoms: str | os.PathLike, contacts: str | os.PathLike):
    """(frame, contacts) of the last frame of a dump pair; contacts must carry forces."""
    from jamanalysis.pipeline import iter_frames

    frame, cont = next(iter_frames(atoms, contacts))
    if cont.n and not cont.has_forces:
        raise InputError(contacts, "the contact dump has no forces (need the normal force and the tangential "
                                   "force vector, e.g. compute pair/local dist force p1 p2 p3 p4)")
    return frame, cont


# ----------------------------------------------------------------------------- LAMMPS input
def _settings(dt: float) -> list[str]:
    return ["comm_modify vel yes", "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes",
            f"timestep {_g(dt)}", "thermo_modify norm no flush yes format float %.17g", "thermo 0"]


def _monitor() -> list[str]:
    return [
        "compute jam_pv all pressure NULL virial",
        "compute jam_tq all property/atom tqx tqy tqz",
        "variable jam_f atom sqrt(fx*fx+fy*fy+fz*fz)",
        "variable jam_t atom sqrt(c_jam_tq[1]*c_jam_tq[1]+c_jam_tq[2]*c_jam_tq[2]+c_jam_tq[3]*c_jam_tq[3])/radius",
        "compute jam_max all reduce max v_jam_f v_jam_t",
        "variable jam_res equal 0.5*(c_jam_max[1]+c_jam_max[2]+abs(c_jam_max[1]-c_jam_max[2]))",
        "thermo_style custom step ke v_jam_res c_jam_pv[1] c_jam_pv[2] c_jam_pv[3] c_jam_pv[4] c_jam_pv[5] "
        "c_jam_pv[6] vol",
    ]


def _report(label: str, level: int) -> str:
    vals = " ".join(f"{k}=$(c_jam_pv[{i + 1}]:%.17g)" for i, k in enumerate(_PRESSURE))
    cell = " ".join(f"{k}=$({k}:%.17g)" for k in _CELL)
    return (f'print "{_MARK} {label} level={level} step=$(step) res=$(v_jam_res:%.17g) ke=$(ke:%.17g) '
            f'{vals} {cell} vol=$(vol:%.17g)"')


def _quench(label: str, damping: float, tols: tuple[float, ...], max_steps: int) -> list[str]:
    out = ["fix jam_nve all nve/sphere", f"fix jam_visc all viscous {_g(damping)}",
           f"fix jam_vsph all viscous/sphere {_g(damping)}"]
    for level, tol in enumerate(tols, start=1):
        out += [f"fix jam_halt all halt 10 v_jam_res < {_g(tol)} error continue message no",
                f"run {int(max_steps)}", "unfix jam_halt", _report(label, level)]
    return out


def _dumps(directory: str, computes: bool = True) -> list[str]:
    """Atom and contact dumps of the current state (the run directory's formats) at the
    set-up of a ``run 0``."""
    from jamanalysis.backends.lammps import ATOM_COLUMNS, CONTACT_COLUMNS

    return [
        *(["compute jam_plocal all property/local patom1 patom2",
           "compute jam_pair all pair/local dist force p1 p2 p3 p4"] if computes else []),
        f"dump jam_atoms all custom 1 {directory}/atoms.dump {' '.join(ATOM_COLUMNS)}",
        "dump_modify jam_atoms format float %.17g sort id",
        f"dump jam_contacts all local 1 {directory}/contacts.dump {' '.join(CONTACT_COLUMNS)}",
        "dump_modify jam_contacts format float %.17g",
        "run 0", "undump jam_atoms", "undump jam_contacts",
    ]


def _box_words(cell: np.ndarray, lo: np.ndarray) -> str:
    """``x final ... xy final ...`` of the cell matrix ``cell`` (columns a, b, c; LAMMPS's
    upper-triangular form) with its lower corner at ``lo``."""
    hi = lo + np.diag(cell)
    return (f"x final {_g(lo[0])} {_g(hi[0])} y final {_g(lo[1])} {_g(hi[1])} z final {_g(lo[2])} {_g(hi[2])} "
            f"xy final {_g(cell[0, 1])} xz final {_g(cell[0, 2])} yz final {_g(cell[1, 2])}")


def _exact_box_words(rec: dict) -> str:
    """The box of a record, written with LAMMPS's own bounds (no rounding)."""
    return (f"x final {_g(rec['xlo'])} {_g(rec['xhi'])} y final {_g(rec['ylo'])} {_g(rec['yhi'])} "
            f"z final {_g(rec['zlo'])} {_g(rec['zhi'])} xy final {_g(rec['xy'])} xz final {_g(rec['xz'])} "
            f"yz final {_g(rec['yz'])}")


@dataclass
class _Probe:
    component: str
    sign: int
    scale: float          # 1 (ε) or 0.5 (ε/2)
    strain: float         # signed nominal strain

    @property
    def label(self) -> str:
        return f"{self.component}{'+' if self.sign > 0 else '-'}{'h' if self.scale != 1 else ''}"

    @property
    def directory(self) -> str:
        return f"probe-{self.label.replace('+', 'p').replace('-', 'm')}"


def _base_input(state: str, dt: float, damping: float, tols, max_steps: int) -> str:
    out = ["# jamanalysis strain probes: quench of the final state at fixed cell",
           f"read_restart {state}", *_settings(dt), "run 0 post no", "change_box all triclinic",
           *_monitor(), "run 0 post no", _report("base", 0), *_quench("base", damping, tols, max_steps),
           *_dumps("base"), "write_restart base.restart", ""]
    return "\n".join(out)


#: The affine step's time step, τ: its relative velocities are ε d / STEP_DT, so the
#: contacts' dashpot forces in it (γ m ε d / STEP_DT) stay far below any tangential force.
STEP_DT = 1.0e4


def _probe_input(p: _Probe, base: dict, dt: float, damping: float, tols, max_steps: int) -> str:
    """One probe's input (module docstring, step 2). One probe per LAMMPS process:
    ``clear`` and a second ``read_restart`` in the same process do not give back the same
    frictional packing (measured: contacts appear that the restart does not hold)."""
    out = _step_lines(p, base, dt)
    out += [*_quench(p.label, damping, tols, max_steps), *_dumps(p.directory, computes=False), ""]
    return "\n".join(out)


def _step_lines(p: _Probe, base: dict, dt: float) -> list[str]:
    """The step path's input up to the affine response (its record, level 0, and dumps)."""
    a, c = _VOIGT_INDEX[_VOIGT.index(p.component)]
    H0 = _cell(base)
    F = np.eye(3)
    F[a, c] += p.strain
    lo = np.array([base["xlo"], base["ylo"], base["zlo"]])
    H1 = F @ H0
    new = _box_words(H1, lo)
    again = _box_words(2.0 * H1 - H0, lo)  # the cell's velocity in the step: the same increment
    rate = p.strain / STEP_DT
    vel = ["NULL", "NULL", "NULL"]
    vel[a] = "v_jam_vaff"
    # a tilt is a simple shear: strain plus the rotation W (W_ac = ε/2 = −W_ca); the
    # particles spin with it in the step, so that the rotation does not slide the contacts
    W = np.zeros((3, 3))
    if a != c:
        W[a, c], W[c, a] = 0.5 * rate, -0.5 * rate
    spin = (W[2, 1], W[0, 2], W[1, 0])
    out = [f"# jamanalysis strain probe {p.label}: {p.component} strain {p.strain!r} of the relaxed base, "
           "quench at fixed cell", "read_restart base.restart",
           *_settings(dt), "run 0 post no", "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0",
           *_monitor(),
           "# the particles follow the cell affinely (the tangential histories stay)",
           f"change_box all {new} remap units box",
           "# the affine step: the histories advance by the affine tangential displacement",
           f"variable jam_vaff atom {_g(rate)}*{'xyz'[c]}",
           f"velocity all set {' '.join(vel)} units box",
           f"set group all omega {_g(spin[0])} {_g(spin[1])} {_g(spin[2])}",
           f"timestep {_g(STEP_DT)}",
           f"fix jam_def all deform 1 {again} remap v units box flip no",
           "run 1 post no", "unfix jam_def", "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0",
           f"timestep {_g(dt)}", f"change_box all {new} units box",
           "run 0 post no", _report(p.label, 0), *_dumps(f"{p.directory}/affine")]
    return out


#: The quasi-static path's final loading rate per unit probe strain, 1/τ: the probe's last
#: segment runs at |ε| × QS_RATE (1e-8 / τ at ε = 1e-5, docs/moduli.md).
QS_RATE = 1e-3
#: The quasi-static path's segments: (fraction of the probe strain, rate in units of the
#: final rate); the lag of the packing behind the cell when the loading stops is ∝ the
#: final rate, and the slow last segment is long enough for the lag of the faster one to
#: decay.
QS_SCHEDULE = ((0.9, 10.0), (0.1, 1.0))
#: The strain probes' loading paths (:func:`strain_probes`).
PATHS = ("step", "quasistatic")
_LOADED = "@loaded"


def _qs_segments(strain: float, dt: float, schedule=None, rate: float | None = None) -> list[dict]:
    """The quasi-static loading of a signed probe strain: one dict per segment (strain,
    rate, steps), the steps rounded so that the segments' strains add up to ``strain``
    exactly (LAMMPS's erate over ``steps`` × ``dt``)."""
    schedule = QS_SCHEDULE if schedule is None else schedule
    final = abs(strain) * (QS_RATE if rate is None else rate)
    out = []
    for frac, mult in schedule:
        seg = strain * frac
        steps = max(1, int(round(abs(seg) / (final * mult * dt))))
        out.append({"strain": seg, "rate": seg / (steps * dt), "steps": steps})
    return out


def _deform_style(component: str, rate: float, base: dict) -> str:
    """``fix deform`` parameters that deform the cell at ``rate`` by the step path's F =
    I + ε e_a e_cᵀ (H → F H: row a of the cell plus ε times row c): a normal strain
    scales its edge and the tilts of its row (x: xy, xz; y: yz), ``xy`` moves xz with it by
    γ yz. A tilt's erate is its rate over the perpendicular edge."""
    a, c = _VOIGT_INDEX[_VOIGT.index(component)]
    parts = []
    if a == c:
        parts.append(f"{'xyz'[a]} erate {_g(rate)}")
        tilts = {0: (("xy", "ly"), ("xz", "lz")), 1: (("yz", "lz"),), 2: ()}[a]
        parts += [f"{t} erate {_g(rate * base[t] / base[edge])}" for t, edge in tilts if base[t] != 0.0]
    else:
        parts.append(f"{component} erate {_g(rate)}")
        if component == "xy" and base["yz"] != 0.0:
            parts.append(f"xz erate {_g(rate * base['yz'] / base['lz'])}")
    return " ".join(parts)


def _qs_input(p: _Probe, base: dict, dt: float, damping: float, tols, max_steps: int, segments) -> str:
    """One probe's input on the quasi-static path: the cell deformed by ``fix deform ...
    erate ... remap v`` through ``segments`` (:func:`_qs_segments`), the particles started on
    the affine velocity profile (and the spin of a tilt's rotation), ``fix nve/sphere``
    with the contacts' dashpots only, each segment's velocities and spins scaled by its
    rate over the previous one; then velocities and spins set to zero, the loaded state
    reported (label ``LABEL@loaded``, level 0) and the packing quenched at the strained
    cell as on the step path."""
    a, c = _VOIGT_INDEX[_VOIGT.index(p.component)]
    out = [f"# jamanalysis strain probe {p.label}: {p.component} strain {p.strain!r} of the relaxed base, loaded "
           "quasi-statically (fix deform), quench at fixed cell", "read_restart base.restart",
           *_settings(dt), "run 0 post no", "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0",
           *_monitor(), "compute jam_om all property/atom omegax omegay omegaz", "fix jam_load all nve/sphere"]
    prev = None
    for seg in segments:
        r = seg["rate"]
        if prev is None:
            vel = ["NULL", "NULL", "NULL"]
            vel[a] = "v_jam_vaff"
            spin = (0.0, 0.0, 0.0)
            if a != c:
                W = np.zeros((3, 3))
                W[a, c], W[c, a] = 0.5 * r, -0.5 * r
                spin = (W[2, 1], W[0, 2], W[1, 0])
            out += ["# the affine velocity field of the deformation, and the spin of its rotation part",
                    f"variable jam_vaff atom {_g(r)}*{'xyz'[c]}", f"velocity all set {' '.join(vel)} units box",
                    f"set group all omega {_g(spin[0])} {_g(spin[1])} {_g(spin[2])}"]
        else:
            out += ["# the same flow, slower", f"variable jam_s equal {_g(r / prev)}",
                    *(f"variable jam_v{k} atom v{k}*v_jam_s" for k in "xyz"),
                    "velocity all set v_jam_vx v_jam_vy v_jam_vz",
                    *(f"variable jam_w{k} atom c_jam_om[{n + 1}]*v_jam_s" for n, k in enumerate("xyz")),
                    "set group all omega v_jam_wx v_jam_wy v_jam_wz"]
        style = _deform_style(p.component, r, base)
        out += [f"fix jam_def all deform 1 {style} remap v flip no", f"run {int(seg['steps'])} post no",
                "unfix jam_def"]
        prev = r
    out += ["unfix jam_load", "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0", "run 0 post no",
            _report(p.label + _LOADED, 0), *_quench(p.label, damping, tols, max_steps), *_dumps(p.directory), ""]
    return "\n".join(out)


def _affine_input(p: _Probe, base: dict, dt: float) -> str:
    """The step path's affine response alone (no quench): the quasi-static path's affine
    moduli."""
    return "\n".join(_step_lines(p, base, dt) + [""])


def _parse(line: str) -> dict | None:
    if not line.startswith(_MARK):
        return None
    words = line.split()
    out = {"label": words[1]}
    for w in words[2:]:
        k, _, v = w.partition("=")
        out[k] = float(v)
    out["level"] = int(out["level"])
    out["step"] = int(out["step"])
    return out


@dataclass
class _Job:
    """One engine process: its command line (run in the work folder), environment,
    name in messages, and the input file it reads."""

    argv: list[str]
    env: dict | None
    label: str
    input: str


def _run_engine(job: _Job, cwd: Path, timeout: float | None, on_record, engine: str) -> list[dict]:
    from jamanalysis.backends.process import EngineProcess

    records = []
    with EngineProcess(job.argv, cwd, env=job.env, timeout=timeout, label=engine, where=f"({job.label})") as eng:
        while True:
            line = eng.readline(wait=1.0)
            if line is None:
                break
            rec = _parse(line.strip()) if line else None
            if rec is not None:
                records.append(rec)
                on_record(rec)
        rc = eng.close()
        if rc != 0 or eng.errors:
            raise eng.failure(f"{engine} failed ({job.label}; input {cwd / job.input})")
    return records


class _LammpsProbes:
    """The probes as LAMMPS inputs (module docstring), one process per probe."""

    backend = "lammps"
    engine = "LAMMPS"
    method = "fix nve/sphere + fix viscous + fix viscous/sphere at fixed cell, stopped by fix halt"

    def __init__(self, argv: list[str]):
        self.argv = list(argv)

    def _job(self, name: str, label: str) -> _Job:
        return _Job(self.argv + ["-in", f"{name}.in", "-log", f"{name}.log", "-echo", "none", "-nocite"], None,
                    label, f"{name}.in")

    def base(self, work: Path, run: RunState, damping, tols, max_steps) -> _Job:
        from jamanalysis._util import atomic_copy, atomic_write_text

        atomic_copy(run.state, work / "final.restart")
        atomic_write_text(work / "base.in", _base_input("final.restart", run.dt, damping, tols, max_steps))
        return self._job("base", "base quench")

    def probes(self, work: Path, run: RunState, probes, base: dict, damping, tols, max_steps, jobs,
               path: str = "step", loading: dict | None = None) -> list[_Job]:
        from jamanalysis._util import atomic_write_text

        out = []
        for p in probes:
            if path == "quasistatic":
                # the loading in one process, the affine response (the step path's, no
                # quench) in another: one read_restart per process
                text = _qs_input(p, base, run.dt, damping, tols, max_steps, loading[p.label])
                atomic_write_text(work / f"{p.directory}.in", text)
                out.append(self._job(p.directory, f"probe {p.label}"))
                atomic_write_text(work / f"{p.directory}-affine.in", _affine_input(p, base, run.dt))
                out.append(self._job(f"{p.directory}-affine", f"probe {p.label}, affine response"))
                continue
            atomic_write_text(work / f"{p.directory}.in", _probe_input(p, base, run.dt, damping, tols, max_steps))
            out.append(self._job(p.directory, f"probe {p.label}"))
        return out


class _ReferenceProbes:
    """The probes on the reference engine (module docstring): probe files of
    :mod:`jamanalysis.backends.reference.probe`, the probes shared among ``jobs``
    processes of one Numba thread each."""

    backend = "reference"
    engine = "reference engine"
    method = ("nve/sphere + viscous drag on forces and torques (fix viscous, fix viscous/sphere) at fixed cell, "
              "stopped as fix halt (reference engine)")

    def __init__(self, python: str | None = None):
        from jamanalysis.backends.reference.backend import ReferenceProfile

        self.profile = ReferenceProfile(python=python)
        if not self.profile.is_available():
            raise BackendError("the reference engine needs numba (pip install 'jamanalysis[reference]')")
        self.env = self.profile.environment(1)

    def _write(self, work: Path, name: str, state: str, runs: list[dict], damping, tols, max_steps) -> str:
        import json

        from jamanalysis._util import atomic_write_text

        spec = {"format": "jamanalysis-reference-probe/1", "state": state, "threads": 1,
                "damping": float(damping), "tolerances": [float(t) for t in tols], "max_steps": int(max_steps),
                "halt_every": 10, "step_time": STEP_DT, "runs": runs}
        atomic_write_text(work / f"{name}.json", json.dumps(spec, indent=1) + "\n")
        return f"{name}.json"

    def _job(self, name: str, label: str) -> _Job:
        return _Job([self.profile.python, "-m", "jamanalysis.backends.reference.probe", name], self.env, label, name)

    def base(self, work: Path, run: RunState, damping, tols, max_steps) -> _Job:
        from jamanalysis._util import atomic_copy

        atomic_copy(run.state, work / "final.restart")
        name = self._write(work, "base", "final.restart",
                           [{"label": "base", "directory": "base", "save": "base.restart"}], damping, tols, max_steps)
        return self._job(name, "base quench")

    def probes(self, work: Path, run: RunState, probes, base: dict, damping, tols, max_steps, jobs) -> list[_Job]:
        out = []
        for k in range(min(jobs, len(probes))):
            group = probes[k::jobs]
            runs = []
            for p in group:
                a, c = _VOIGT_INDEX[_VOIGT.index(p.component)]
                F = np.eye(3)
                F[a, c] += p.strain
                runs.append({"label": p.label, "directory": p.directory, "deformation": F.tolist()})
            name = self._write(work, f"probes-{k + 1}", "base.restart", runs, damping, tols, max_steps)
            out.append(self._job(name, f"probes {', '.join(p.label for p in group)}"))
        return out


# ----------------------------------------------------------------------------- the probes
def _stress(rec: dict) -> np.ndarray:
    """The tension-positive 3 × 3 stress of a record (−P of ``compute pressure``)."""
    p = [rec[k] for k in _PRESSURE]
    return -np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])


def _voigt(s: np.ndarray) -> np.ndarray:
    return np.array([s[a, b] for a, b in _VOIGT_INDEX])


def _cell(rec: dict) -> np.ndarray:
    """The cell matrix (columns a, b, c) of a record."""
    return np.array([[rec["lx"], rec["xy"], rec["xz"]], [0.0, rec["ly"], rec["yz"]], [0.0, 0.0, rec["lz"]]])


def _actual_strain(base: dict, rec: dict, component: str) -> float:
    grad = _cell(rec) @ np.linalg.inv(_cell(base)) - np.eye(3)
    a, c = _VOIGT_INDEX[_VOIGT.index(component)]
    return float(grad[a, c])


def _spin_term(component: str, sigma0: np.ndarray) -> np.ndarray:
    """W σ₀ − σ₀ W (Voigt) of a unit simple shear of ``component`` (W its spin)."""
    if component not in _SHEAR:
        return np.zeros(6)
    a, c = _SHEAR[component]
    W = np.zeros((3, 3))
    W[a, c], W[c, a] = 0.5, -0.5
    return _voigt(W @ sigma0 - sigma0 @ W)


def _contact_state(frame, cont, mu: float, slide_tol: float) -> dict:
    """Touching contacts by id pair: (at the Coulomb cap, |F_t| / (μ F_n))."""
    ids = frame.ids
    fn = np.asarray(cont.fn, dtype=float)
    ftm = np.asarray(cont.ft_magnitude, dtype=float) if cont.ft is not None else np.zeros_like(fn)
    out = {}
    for k in np.flatnonzero(fn > 0):
        a, b = int(ids[cont.i[k]]), int(ids[cont.j[k]])
        ratio = float(ftm[k] / (mu * fn[k])) if mu > 0 else 0.0
        out[(min(a, b), max(a, b))] = (mu > 0 and ratio >= 1.0 - slide_tol, ratio)
    return out


def _compare_contacts(before: dict, after: dict) -> dict:
    b_cap = {k for k, v in before.items() if v[0]}
    a_cap = {k for k, v in after.items() if v[0]}
    common = set(before) & set(after)
    return {"at_cap": len(a_cap), "reached_cap": len(a_cap - b_cap), "left_cap": len(b_cap - a_cap),
            "made": len(set(after) - set(before)), "lost": len(set(before) - set(after)),
            "max_ratio": max((after[k][1] for k in after), default=0.0),
            "max_ratio_change": max((abs(after[k][1] - before[k][1]) for k in common), default=0.0)}


def strain_probes(run_dir: str | os.PathLike, *, strain: float = DEFAULT_STRAIN, damping: float = DAMPING,
                  force_tol: float = FORCE_TOL, slide_tol: float = 0.01, jobs: int | None = None,
                  max_steps: int = MAX_STEPS, workdir: str | os.PathLike | None = None,
                  progress: Callable[[str], None] | None = None, timeout: float | None = None,
                  lmp: list[str] | None = None, path: str = "step") -> dict:
    """Strain probes of a run directory's final state on its engine, LAMMPS or the
    reference engine (module docstring).

    Parameters
    ----------
    run_dir
        A complete run directory of the LAMMPS or the reference backend.
    strain
        ε, the amplitude of each strain component (the linearity check adds ε/2).
    damping
        γ of ``fix viscous`` and ``fix viscous/sphere`` (or the reference engine's same
        drag) during every quench.
    force_tol
        Quench tolerance: largest |F_i| and |T_i|/R_i below ``force_tol`` ⟨F_n⟩, then
        ``force_tol / TIGHTEN`` for the stress used and the noise measurement.
    slide_tol
        A contact is at the Coulomb cap when |F_t| ≥ (1 − ``slide_tol``) μ F_n.
    jobs
        Engine processes at once (default: min(2, CPUs)): LAMMPS, one per probe; the
        reference engine, the probes shared among them.
    max_steps
        Most time steps of one quench level.
    workdir
        Where the engine inputs, logs, dumps and the base restart are written (kept); by
        default a temporary directory, removed afterwards.
    progress
        Receives one line per finished relaxation.
    timeout
        Wall-clock limit of each engine process, seconds.
    lmp
        The argv prefix of LAMMPS (default: :class:`jamanalysis.backends.lammps.LammpsProfile`);
        not used for a run of the reference backend.
    path
        How each probe strain is applied (:data:`PATHS`): ``"step"`` (default), one affine
        jump of the cell, particles and histories, then the quench (module docstring);
        ``"quasistatic"`` (LAMMPS only), the cell deformed slowly by ``fix deform ...
        erate ... remap v`` (:func:`_qs_input`; segments :data:`QS_SCHEDULE`, final rate
        |ε| × :data:`QS_RATE`), then the same quench and stress readout. The two agree where
        no contact is at the Coulomb cap; with contacts at the cap the step path gives the
        response to a step strain and the quasi-static one the linear branch that the
        stiffness route computes (docs/moduli.md). On the quasi-static path the affine
        moduli are still the step path's affine response (a separate process per probe).

    Returns
    -------
    dict
        ``C`` (6 × 6 at ε, from ``compute pressure``), ``C_half`` (at ε/2),
        ``C_symmetric`` (at ε, the symmetric stress of the dumped contacts), ``C_affine``
        (after the affine step, symmetric stress of the dumps), ``C_affine_virial`` (the
        same from ``compute pressure``), ``C_plus``, ``C_minus`` (one-sided), ``K``,
        ``G``, ``K_half``, ``G_half``, ``K_affine``, ``G_affine``, ``strain``, ``sigma0``
        (Voigt, tension positive), ``pressure`` (base, −tr σ₀/3), ``linearity``,
        ``one_sided``, ``stress_check`` (virial against dumps), ``quench`` (method,
        tolerances, steps, measured noise), ``sliding`` (contacts at the cap, made, lost,
        per probe), ``probes`` (per probe: strain, steps, residuals, stresses), ``base``
        (paths of the relaxed base's dumps, while ``workdir`` exists), ``backend`` (the
        engine that ran the probes: ``"lammps"`` or ``"reference"``), ``path``,
        ``loading`` (the quasi-static path's schedule, ``None`` on the step path),
        ``timings``, ``notes``.

    Raises
    ------
    InputError
        A run directory that cannot be probed (:func:`locate`).
    ParameterError
        A bad strain, damping, tolerance or job count; ``route``: a run of another backend
        (:data:`PROBE_BACKENDS`); ``probe_path``: an unknown path, or ``"quasistatic"`` on a
        run of the reference engine.
    BackendError
        The engine missing or failing.
    """
    _check_strain(strain)
    _check_path(path)
    for name, v in (("damping", damping), ("force_tol", force_tol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError(name, f"must be a finite positive number, not {v!r}")
    _check_options(slide_tol, "slip")
    if jobs is None:
        jobs = max(1, min(2, os.cpu_count() or 1))
    if int(jobs) != jobs or jobs < 1:
        raise ParameterError("jobs", f"must be a positive integer, not {jobs!r}")
    run = locate(run_dir)
    if run.backend == "reference" and path != "step":
        raise ParameterError("probe_path", f"the {path} path runs on LAMMPS only, not on the reference engine of "
                                           f"this run ({run.path}): use the step path")
    if run.backend == "reference":
        engine = _ReferenceProbes()
    else:
        from jamanalysis.backends.lammps import LammpsProfile

        argv = list(lmp) if lmp else LammpsProfile().lmp()
        if not argv:
            raise BackendError("LAMMPS (lmp) not found: install the lammps wheel or set LAMMPS_COMMAND")
        engine = _LammpsProbes(argv)
    say = progress or (lambda _m: None)
    frame0, cont0 = _read_packing(run.atoms, run.contacts)
    fn0 = np.asarray(cont0.fn, dtype=float)
    fscale = float(np.mean(fn0[fn0 > 0])) if np.any(fn0 > 0) else 0.0
    if not fscale > 0:
        raise InputError(run.contacts, "no loaded contact in the final state: nothing to probe")
    tols = (force_tol * fscale, force_tol * fscale / TIGHTEN)
    t_start = time.perf_counter()
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="jam-probes-")
        work = Path(tmp.name)
    else:
        work = Path(workdir)
        work.mkdir(parents=True, exist_ok=True)
    try:
        return _probe_all(run, work, engine, strain, damping, tols, force_tol, fscale, slide_tol, int(jobs),
                          int(max_steps), say, timeout, t_start, keep=tmp is None, path=path)
    finally:
        if tmp is not None:
            tmp.cleanup()


def _probe_all(run: RunState, work: Path, engine, strain, damping, tols, force_tol, fscale, slide_tol, jobs,
               max_steps, say, timeout, t_start, keep: bool, path: str = "step") -> dict:
    (work / "base").mkdir(exist_ok=True)
    job = engine.base(work, run, damping, tols, max_steps)
    t0 = time.perf_counter()

    first = {}

    def on_base(rec):
        first.setdefault("step", rec["step"])
        if rec["level"] == len(tols):
            say(f"base relaxed at fixed cell: {rec['step'] - first['step']} steps, residual force "
                f"{rec['res']:.2e}, pressure {-np.trace(_stress(rec)) / 3:.6g}")

    base_recs = _run_engine(job, work, timeout, on_base, engine.engine)
    t_base = time.perf_counter() - t0
    base = {r["level"]: r for r in base_recs}
    if len(tols) not in base:
        raise BackendError(f"{engine.engine} ended the base quench without its stress (see {work})")
    probes = [_Probe(c, s, h, s * h * strain) for h in (1.0, 0.5) for c in _VOIGT for s in (1, -1)]
    for p in probes:
        (work / p.directory / "affine").mkdir(parents=True, exist_ok=True)
    if path == "step":
        loading = None
        pending = list(reversed(engine.probes(work, run, probes, base[len(tols)], damping, tols, max_steps, jobs)))
    else:
        loading = {p.label: _qs_segments(p.strain, run.dt) for p in probes}
        pending = list(reversed(engine.probes(work, run, probes, base[len(tols)], damping, tols, max_steps, jobs,
                                              path=path, loading=loading)))
    results: dict[str, dict] = {}
    errors: list[BaseException] = []
    lock = threading.Lock()
    done = [0]

    def on_probe(rec):
        with lock:
            results.setdefault(rec["label"], {})[rec["level"]] = rec
            if rec["level"] == len(tols):
                done[0] += 1
                say(f"probe {done[0]}/{len(probes)} {rec['label']}: relaxed, residual force {rec['res']:.2e}")

    def worker():
        while True:
            with lock:
                if errors or not pending:
                    return
                job = pending.pop()
            try:
                _run_engine(job, work, timeout, on_probe, engine.engine)
            except BaseException as e:  # reported by the caller's thread
                with lock:
                    errors.append(e)
                return

    t0 = time.perf_counter()
    threads = [threading.Thread(target=worker, daemon=True) for _ in range(min(jobs, len(pending)))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    t_probes = time.perf_counter() - t0
    if errors:
        raise errors[0]
    loaded = {lab[:-len(_LOADED)]: results.pop(lab)[0] for lab in list(results) if lab.endswith(_LOADED)}
    missing = [p.label for p in probes if len(tols) not in results.get(p.label, {})
               or 0 not in results[p.label] or (path != "step" and p.label not in loaded)]
    if missing:
        raise BackendError(f"{engine.engine} gave no relaxed stress for the probes {', '.join(missing)} "
                           f"(see {work})")

    out = _analyse(run, work, engine, probes, base, results, strain, damping, tols, force_tol, fscale, slide_tol,
                   jobs, max_steps, keep, {"base_seconds": t_base, "probe_seconds": t_probes, "jobs": jobs,
                                     "total_seconds": time.perf_counter() - t_start}, loaded=loaded)
    out["path"] = path
    out["loading"] = None if loading is None else {
        "final_rate_per_strain": QS_RATE, "schedule": [list(x) for x in QS_SCHEDULE],
        "duration": float(sum(seg["steps"] for seg in loading[probes[0].label]) * run.dt),
        "segments": loading}
    return out


def _dump_stress(frame, cont) -> np.ndarray:
    """The symmetric tension-positive contact stress −(1/V) Σ sym(r ⊗ F) of dumped contact
    forces (r = x_i − x_j from the atom positions, F = F_n r̂ + F_t on i)."""
    if cont.n == 0:
        return np.zeros((3, 3))
    S = np.einsum("ma,mb->ab", np.asarray(cont.rij, dtype=float), cont.forces)
    return -0.5 * (S + S.T) / float(frame.box.volume)


def _analyse(run, work, engine, probes, base, results, strain, damping, tols, force_tol, fscale, slide_tol, jobs,
             max_steps, keep, timings, loaded: dict | None = None) -> dict:
    L = len(tols)
    notes = []
    sigma0 = _stress(base[L])
    # the stress change from the first quench tolerance to the second: the measured noise
    noise = {"base": float(np.max(np.abs(_voigt(_stress(base[1]) - sigma0))))}
    unconverged = [lab for lab, r in [("base", base)] + sorted(results.items())
                   if any(r[lv]["res"] > tols[lv - 1] for lv in range(1, L + 1))]
    bframe, bcont = _read_packing(work / "base" / "atoms.dump", work / "base" / "contacts.dump")
    sigma0_dump = _dump_stress(bframe, bcont)
    before = _contact_state(bframe, bcont, run.mu, slide_tol)
    rows, per = {}, {}
    for p in probes:
        r = results[p.label]
        f, c = _read_packing(work / p.directory / "atoms.dump", work / p.directory / "contacts.dump")
        fa, ca = _read_packing(work / p.directory / "affine" / "atoms.dump",
                               work / p.directory / "affine" / "contacts.dump")
        per[p.label] = _compare_contacts(before, _contact_state(f, c, run.mu, slide_tol))
        # the quench starts after the affine step (step path) or the loading (quasi-static)
        r0 = loaded[p.label] if loaded else r[0]
        rows[p.label] = {
            "component": p.component, "strain": _actual_strain(base[L], r[L], p.component),
            "nominal_strain": p.strain, "steps": r[L]["step"] - r0["step"],
            "steps_first_tolerance": r[1]["step"] - r0["step"], "residual_force": r[L]["res"],
            "stress": _voigt(_stress(r[L])), "stress_affine": _voigt(_stress(r[0])),
            "stress_dump": _voigt(_dump_stress(f, c)), "stress_affine_dump": _voigt(_dump_stress(fa, ca)),
            "noise": float(np.max(np.abs(_voigt(_stress(r[1]) - _stress(r[L]))))),
        }
        if loaded:
            rows[p.label]["loading_steps"] = r0["step"] - base[L]["step"]
            rows[p.label]["stress_loaded"] = _voigt(_stress(r0))
    noise["probes"] = max(row["noise"] for row in rows.values())

    def pair(comp, scale):
        return rows[_Probe(comp, 1, scale, 0).label], rows[_Probe(comp, -1, scale, 0).label]

    def tensor(scale: float, key: str, s0: np.ndarray) -> np.ndarray:
        C = np.zeros((6, 6))
        for b, comp in enumerate(_VOIGT):
            plus, minus = pair(comp, scale)
            C[:, b] = (plus[key] - minus[key]) / (plus["strain"] - minus["strain"]) - _spin_term(comp, s0)
        return C

    def one_sided(sign: int) -> np.ndarray:
        C = np.zeros((6, 6))
        for b, comp in enumerate(_VOIGT):
            row = pair(comp, 1.0)[0 if sign > 0 else 1]
            C[:, b] = (row["stress"] - _voigt(sigma0)) / row["strain"] - _spin_term(comp, sigma0)
        return C

    C, C_half = tensor(1.0, "stress", sigma0), tensor(0.5, "stress", sigma0)
    C_sym = tensor(1.0, "stress_dump", sigma0_dump)
    C_aff = tensor(1.0, "stress_affine_dump", sigma0_dump)
    C_aff_virial = tensor(1.0, "stress_affine", sigma0)
    Cp, Cm = one_sided(1), one_sided(-1)
    K, G = isotropic_moduli(C)
    Kh, Gh = isotropic_moduli(C_half)
    Ka, Ga = isotropic_moduli(C_aff)
    Kp, Gp = isotropic_moduli(Cp)
    Km, Gm = isotropic_moduli(Cm)
    norm = float(np.linalg.norm(C))

    def rel(x, y):
        return float((x - y) / abs(y)) if y else None

    linearity = {
        "strain": strain, "half_strain": strain / 2, "bulk_modulus": rel(Kh, K), "shear_modulus": rel(Gh, G),
        "stiffness_tensor": float(np.linalg.norm(C_half - C) / norm) if norm else None,
        "bulk_modulus_half": Kh, "shear_modulus_half": Gh,
    }
    sided = {"bulk_modulus": {"plus": Kp, "minus": Km}, "shear_modulus": {"plus": Gp, "minus": Gm},
             "stiffness_tensor": float(np.linalg.norm(Cp - Cm) / norm) if norm else None}
    Ks, Gs = isotropic_moduli(C_sym)
    stress_check = {
        "base": float(np.max(np.abs(_voigt(sigma0_dump - sigma0)))),
        "relaxed_bulk_modulus": rel(Ks, K), "relaxed_shear_modulus": rel(Gs, G),
        "relaxed_stiffness_tensor": float(np.linalg.norm(C_sym - C) / norm) if norm else None,
        "affine_stiffness_tensor": float(np.linalg.norm(C_aff_virial - C_aff) / np.linalg.norm(C_aff)),
    }
    target = abs(K) * strain / 100.0
    target_g = abs(G) * strain / 100.0
    worst = max(noise["base"], noise["probes"])
    if worst > target:
        notes.append(f"the measured quench noise {worst:.2e} is above K eps / 100 = {target:.2e}: lower the force "
                     f"tolerance or raise the strain")
    elif worst > target_g:
        notes.append(f"the measured quench noise {worst:.2e} is below K eps / 100 but above G eps / 100 = "
                     f"{target_g:.2e}")
    if unconverged:
        notes.append(f"quench stopped at {max_steps} steps before the force tolerance: {', '.join(unconverged)}")
    full = [p.label for p in probes if p.scale == 1.0]
    sliding = {
        "slide_tol": slide_tol, "mu": run.mu, "base_at_cap": sum(1 for v in before.values() if v[0]),
        "base_max_ratio": max((v[1] for v in before.values()), default=0.0),
        "reached_cap": max(per[k]["reached_cap"] for k in full), "left_cap": max(per[k]["left_cap"] for k in full),
        "made": max(per[k]["made"] for k in full), "lost": max(per[k]["lost"] for k in full),
        "any": any(per[k]["reached_cap"] or per[k]["left_cap"] for k in full),
        "probes": per,
    }
    if sliding["any"]:
        notes.append("contacts reach or leave the Coulomb cap during the probes: the strain-probe moduli average "
                     "loading and unloading branches")
    if sliding["made"] or sliding["lost"]:
        notes.append(f"contacts change during the probes (up to {sliding['made']} made, {sliding['lost']} lost)")
    return {
        "C": C, "C_half": C_half, "C_affine": C_aff, "C_affine_virial": C_aff_virial, "C_symmetric": C_sym,
        "C_plus": Cp, "C_minus": Cm,
        "K": K, "G": G, "K_half": Kh, "G_half": Gh, "K_affine": Ka, "G_affine": Ga,
        "strain": strain, "sigma0": _voigt(sigma0), "pressure": float(-np.trace(sigma0) / 3.0),
        "linearity": linearity, "one_sided": sided, "stress_check": stress_check,
        "quench": {
            "method": engine.method,
            "damping": damping, "force_tol": force_tol, "force_scale": fscale,
            "force_tolerances": list(tols), "tighten": TIGHTEN, "max_steps": max_steps,
            "stress_noise": noise, "target_noise": target, "noise_over_target": worst / target if target else None,
            "base_steps": base[L]["step"] - base[0]["step"], "base_steps_first_tolerance": base[1]["step"] - base[0]["step"],
            "base_residual_force": base[L]["res"], "base_stress": _voigt(sigma0),
            "base_pressure_before": float(-np.trace(_stress(base[0])) / 3.0),
            "probe_steps_max": max(r["steps"] for r in rows.values()),
            "probe_steps_mean": float(np.mean([r["steps"] for r in rows.values()])),
            "unconverged": unconverged,
        },
        "sliding": sliding, "probes": rows,
        "base": {"atoms": str(work / "base" / "atoms.dump"), "contacts": str(work / "base" / "contacts.dump"),
                 "kept": keep},
        "backend": engine.backend, "timings": timings, "notes": notes, "run": run,
    }


# ----------------------------------------------------------------------------- the report
def hessian_section(frame, contacts, *, mu: float, kn: float, kt: float, sliding: str = "slip",
                    slide_tol: float = 0.01) -> dict:
    """:func:`jamanalysis.moduli.moduli` of a packing, its zero modes counted where it does
    so by default (a floppy mode then leads it to the pseudo-inverse, which leaves the mode
    out; the bordered LU alone would not), with dense LAPACK on one thread (many threads on
    a loaded machine are several times slower: 31 s against 6.8 s for N = 300, μ = 0.2)."""
    from contextlib import nullcontext

    from jamanalysis.moduli import moduli

    import scipy.linalg  # noqa: F401 - loaded first: a thread limit reaches only loaded libraries
    import scipy.sparse.linalg  # noqa: F401

    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scipy's usual installs
        limit = nullcontext()
    else:
        limit = threadpool_limits(1)
    t0 = time.perf_counter()
    with limit:
        m = moduli(frame, contacts, kn=kn, kt=kt, mu=mu, sliding=sliding, slide_tol=slide_tol)
    m["seconds"] = time.perf_counter() - t0
    return m


def _rel(a, b):
    if a is None or b is None or b == 0:
        return None
    return float((a - b) / abs(b))


def _assemble(probe: dict | None, hess: dict | None, *, mu, kn, kt, sliding_model, notes, extra) -> dict:
    def both(p, h):
        out = {}
        if probe is not None:
            out["strain_probe"] = p
        if hess is not None:
            out["hessian"] = h
        return out

    out = {
        "bulk_modulus": both(probe and probe["K"], hess and hess["K"]),
        "shear_modulus": both(probe and probe["G"], hess and hess["G"]),
        "affine": {
            "bulk_modulus": both(probe and probe["K_affine"], hess and hess["K_affine"]),
            "shear_modulus": both(probe and probe["G_affine"], hess and hess["G_affine"]),
            "stiffness_tensor": both(probe and probe["C_affine"], hess and hess["C_affine"]),
        },
        "stiffness_tensor": both(probe and probe["C"], hess and hess["C"]),
        "voigt": list(_VOIGT),
    }
    if probe is not None:
        out["linearity"] = probe["linearity"]
        out["one_sided"] = probe["one_sided"]
        out["stress_check"] = probe["stress_check"]
        out["sliding_contacts"] = {k: v for k, v in probe["sliding"].items()}
        out["quench"] = probe["quench"]
        out["strain"] = probe["strain"]
        out["probes"] = probe["probes"]
    if hess is not None:
        out.setdefault("sliding_contacts", {})["hessian"] = {"model": sliding_model, "n_sliding": hess["n_sliding"]}
    if probe is not None and hess is not None:
        out["relative_difference"] = {
            "bulk_modulus": _rel(probe["K"], hess["K"]), "shear_modulus": _rel(probe["G"], hess["G"]),
            "stiffness_tensor": float(np.linalg.norm(probe["C"] - hess["C"]) / np.linalg.norm(hess["C"])),
            "stiffness_tensor_symmetric": float(np.linalg.norm(probe["C_symmetric"] - hess["C"])
                                                / np.linalg.norm(hess["C"])),
            "affine_bulk_modulus": _rel(probe["K_affine"], hess["K_affine"]),
            "affine_shear_modulus": _rel(probe["G_affine"], hess["G_affine"]),
            "affine_stiffness_tensor": float(np.linalg.norm(probe["C_affine"] - hess["C_affine"])
                                             / np.linalg.norm(hess["C_affine"])),
        }
    out["Z"] = hess["Z"] if hess is not None else extra.pop("Z", None)
    out["pressure"] = probe["pressure"] if probe is not None else hess["pressure"]
    out["mu"], out["kn"], out["kt"] = mu, kn, kt
    if hess is not None:
        out["hessian"] = {k: hess.get(k) for k in ("n_particles", "n_contacts", "n_rattlers", "dof", "solver",
                                                   "residual", "symmetric", "pressure", "zero_modes",
                                                   "zero_modes_trivial", "floppy_modes", "seconds")}
        out["hessian"]["sliding_model"] = sliding_model
    out.update(extra)
    out["notes"] = notes
    return _plain(out)


def _plain(obj):
    """Arrays to lists, recursively (JSON-ready; NaN is left to the writer)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _z_of(frame, cont, mu: float, kt: float) -> float:
    from jamanalysis.moduli import mechanical_rattlers

    fn = np.asarray(cont.fn, dtype=float)
    touch = fn > 0
    i, j = np.asarray(cont.i)[touch], np.asarray(cont.j)[touch]
    r = mechanical_rattlers(frame.n, i, j, mu > 0 and kt > 0)
    keep = ~r[i] & ~r[j]
    n = int(np.count_nonzero(~r))
    return 2.0 * int(np.count_nonzero(keep)) / n if n else float("nan")


def probe_moduli(run_dir: str | os.PathLike, *, route: str = "both", strain: float = DEFAULT_STRAIN,
                 sliding: str = "slip", slide_tol: float = 0.01, progress: Callable[[str], None] | None = None,
                 path: str = "step", **probe_kw) -> dict:
    """The elastic moduli of a run directory's final packing by the strain probes
    (:func:`strain_probes`) and/or the stiffness matrix (:func:`jamanalysis.moduli.moduli`),
    as one JSON-ready dict (docs/moduli.md).

    ``route``: ``"both"`` (the stiffness route on the probes' relaxed base, so both see
    the same packing), ``"probe"``, or ``"hessian"`` (on ``final/``, no engine).
    ``path``: the probes' loading path (:func:`strain_probes`), recorded as
    ``probe_path`` (``None`` on the hessian route, which runs no probe).
    """
    if route not in ROUTES:
        raise ParameterError("route", f"unknown route {route!r} (choose from {', '.join(ROUTES)})")
    _check_options(slide_tol, sliding)
    _check_strain(strain)
    _check_path(path)
    say = progress or (lambda _m: None)
    run = locate(run_dir, need_state=route != "hessian")
    notes: list[str] = []
    # the run's backend, and the engine that ran the probes (None: no probes)
    extra: dict = {"run_dir": str(run.path), "backend": run.backend, "probe_backend": None,
                   "probe_path": None if route == "hessian" else path}
    probe = hess = None
    t0 = time.perf_counter()
    if route == "hessian":
        frame, cont = _read_packing(run.atoms, run.contacts)
        say("stiffness route on the final state")
        hess = hessian_section(frame, cont, mu=run.mu, kn=run.kn, kt=run.kt, sliding=sliding, slide_tol=slide_tol)
        notes.append("stiffness route on final/ (the run's last state, not quenched at fixed cell)")
    else:
        with tempfile.TemporaryDirectory(prefix="jam-probes-") as work:
            kw = dict(probe_kw)
            if kw.get("workdir") is None:
                kw["workdir"] = work
            probe = strain_probes(run.path, strain=strain, slide_tol=slide_tol, progress=progress, path=path, **kw)
            frame, cont = _read_packing(probe["base"]["atoms"], probe["base"]["contacts"])
            if route == "both":
                say("stiffness route on the relaxed base")
                hess = hessian_section(frame, cont, mu=run.mu, kn=run.kn, kt=run.kt, sliding=sliding,
                                       slide_tol=slide_tol)
                notes.append("both routes on the same packing: the final state quenched at fixed cell")
            else:
                extra["Z"] = _z_of(frame, cont, run.mu, run.kt)
        notes += probe.pop("notes")
        extra["probe_backend"] = probe.pop("backend")
        probe.pop("path")
        extra["loading"] = probe.pop("loading")
        probe.pop("run")
        probe.pop("base")
        extra["timings"] = probe.pop("timings")
    if hess is not None:
        extra.setdefault("timings", {})["hessian_seconds"] = hess["seconds"]
        if hess["n_sliding"]:
            notes.append(f"{hess['n_sliding']} contacts at the Coulomb cap in the stiffness route "
                         f"(sliding model {sliding!r})")
    extra.setdefault("timings", {})["total_seconds"] = time.perf_counter() - t0
    return _assemble(probe, hess, mu=run.mu, kn=run.kn, kt=run.kt, sliding_model=sliding, notes=notes, extra=extra)


def dumps_moduli(atoms: str | os.PathLike, contacts: str | os.PathLike, *, mu: float, kn: float = 1.0,
                 kt: float = 1.0, sliding: str = "slip", slide_tol: float = 0.01) -> dict:
    """The stiffness route alone on an atom dump and a contact dump (last frame), in the
    layout of :func:`probe_moduli`."""
    _check_options(slide_tol, sliding)
    frame, cont = _read_packing(atoms, contacts)
    hess = hessian_section(frame, cont, mu=mu, kn=kn, kt=kt, sliding=sliding, slide_tol=slide_tol)
    extra = {"atoms": os.fspath(atoms), "contacts": os.fspath(contacts),
             "timings": {"hessian_seconds": hess["seconds"]}}
    notes = []
    if hess["n_sliding"]:
        notes.append(f"{hess['n_sliding']} contacts at the Coulomb cap (sliding model {sliding!r})")
    return _assemble(None, hess, mu=mu, kn=kn, kt=kt, sliding_model=sliding, notes=notes, extra=extra)
