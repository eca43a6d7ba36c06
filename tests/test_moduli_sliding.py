"""The sliding branch of the stiffness route (:func:`jamanalysis.moduli.moduli` with
``slide_mask``) against quasi-static strain probes on LAMMPS in which contacts slide.

The packing: a LAMMPS run (method I, N = 300, μ = 0.05, P = 1e-2, case iii), then sheared
quasi-statically in LAMMPS by γ_xy = 1e-3 (written here: ``fix deform ... erate`` with
``remap v``, the particles started on the affine velocity profile and spin, contact
dashpots only, the rate lowered step by step to 1e-8 / τ before the end) and quenched at
fixed cell. A third of its contacts are then at the Coulomb cap, loaded along the shear.

The probes, each from that state: the same quasi-static loading by ε = ±1e-5 of one Voigt
component at the rate 1e-8 / τ, then a quench at fixed cell; C's column is
(σ(ε) − σ₀)/ε (a tilt's rotated pre-stress subtracted, as in ``jamanalysis.runs.probes``).
The contacts that slid are those of the base at the cap that end at it again (μ F_n − |F_t|
below 1e-3 k_t ε d = 1e-8; most that slid end within 1e-9, the lag of the final quench,
and any threshold from 3e-9 to 1e-7 gives the same agreement to 7e-3). The stiffness
route, given exactly those as sliding (``slide_mask``; the others stick), must give the
probe's column; the same contacts sliding without tangential stiffness
(``sliding="free"``), or every contact at the cap sticking, or every one sliding, must not.

A strain probe that jumps the particles affinely and then relaxes them (the method of
``jamanalysis.runs.probes``) is not used here: its affine step takes the contacts at the
cap over it, and the relaxation that follows unloads most of them again (docs/moduli.md).
"""

from __future__ import annotations

import math
import os
import shlex
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from jamanalysis.moduli import VOIGT, moduli
from jamanalysis.pipeline import iter_frames
from jamanalysis.runs.params import RunParams
from jamanalysis.runs.probes import locate
from jamanalysis.runs.runner import run

pytestmark = [pytest.mark.lammps, pytest.mark.slow]

MU = 0.05
EPS = 1e-5
RATE = 1e-8
#: the pre-shear: (strain, rate) segments, the rate lowered before the end so that the
#: sliding contacts stay at the cap when the motion stops
PRESHEAR = ((1e-3, 1e-6), (1e-5, 1e-7), (2e-6, 1e-8))
DT = 0.02
_INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
_MARK = "QSPROBE"
_PRESS = ("pxx", "pyy", "pzz", "pxy", "pxz", "pyz")
_CELL = ("lx", "ly", "lz", "xy", "xz", "yz")


def _g(x: float) -> str:
    return repr(float(x))


def _input(restart: str, comp: str, segments, out_dir: str, save: str | None) -> str:
    """LAMMPS input: read ``restart``, deform the cell in ``comp`` quasi-statically through
    ``segments`` ((strain, rate), signed strains), quench at fixed cell, dump, save."""
    a, c = _INDEX[VOIGT.index(comp)]
    report = (f'print "{_MARK} ' + " ".join(f"{k}=$(c_qs_pv[{n + 1}]:%.17g)" for n, k in enumerate(_PRESS))
              + " " + " ".join(f"{k}=$({k}:%.17g)" for k in _CELL) + ' res=$(v_qs_res:%.17g)"')
    out = [f"read_restart {restart}", "comm_modify vel yes", "neighbor 0.3 bin",
           "neigh_modify delay 0 every 1 check yes", f"timestep {_g(DT)}", "thermo 0",
           "thermo_modify norm no format float %.17g", "change_box all triclinic",
           "compute qs_pv all pressure NULL virial", "compute qs_tq all property/atom tqx tqy tqz",
           "compute qs_om all property/atom omegax omegay omegaz",
           "variable qs_f atom sqrt(fx*fx+fy*fy+fz*fz)",
           "variable qs_t atom sqrt(c_qs_tq[1]*c_qs_tq[1]+c_qs_tq[2]*c_qs_tq[2]+c_qs_tq[3]*c_qs_tq[3])/radius",
           "compute qs_max all reduce max v_qs_f v_qs_t",
           "variable qs_res equal 0.5*(c_qs_max[1]+c_qs_max[2]+abs(c_qs_max[1]-c_qs_max[2]))",
           "thermo_style custom step ke v_qs_res", "run 0 post no", report,
           "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0", "fix qs_nve all nve/sphere"]
    prev = None
    for strain, rate in segments:
        r = rate if strain > 0 else -rate
        steps = int(round(abs(strain) / (rate * DT)))
        if prev is None:
            # the affine velocity field of the deformation, and the spin of its rotation part
            vel = ["NULL"] * 3
            vel[a] = "v_qs_vaff"
            spin = [0.0, 0.0, 0.0]
            if a != c:
                w = np.zeros((3, 3))
                w[a, c], w[c, a] = 0.5 * r, -0.5 * r
                spin = [w[2, 1], w[0, 2], w[1, 0]]
            out += [f"variable qs_vaff atom {_g(r)}*{'xyz'[c]}", f"velocity all set {' '.join(vel)} units box",
                    f"set group all omega {' '.join(_g(s) for s in spin)}"]
        else:  # the same flow, slower
            out += [f"variable qs_s equal {_g(r / prev)}"]
            out += [f"variable qs_v{k} atom v{k}*v_qs_s" for k in "xyz"]
            out += ["velocity all set v_qs_vx v_qs_vy v_qs_vz"]
            out += [f"variable qs_w{k} atom c_qs_om[{n + 1}]*v_qs_s" for n, k in enumerate("xyz")]
            out += ["set group all omega v_qs_wx v_qs_wy v_qs_wz"]
        style = f"{comp} erate {_g(r)}" if a != c else f"{'xyz'[a]} erate {_g(r)}"
        out += [f"fix qs_def all deform 1 {style} remap v flip no", f"run {steps}", "unfix qs_def"]
        prev = r
    out += ["velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0", "fix qs_visc all viscous 0.1",
            "fix qs_vsph all viscous/sphere 0.1", "fix qs_halt all halt 10 v_qs_res < 1e-13 error continue message no",
            "run 1000000", "unfix qs_halt", report,
            "compute qs_pl all property/local patom1 patom2", "compute qs_pair all pair/local dist force p1 p2 p3 p4",
            f"dump qs_a all custom 1 {out_dir}/atoms.dump id type radius mass x y z vx vy vz omegax omegay omegaz",
            "dump_modify qs_a format float %.17g sort id",
            f"dump qs_c all local 1 {out_dir}/contacts.dump c_qs_pl[1] c_qs_pl[2] c_qs_pair[1] c_qs_pair[2] "
            "c_qs_pair[3] c_qs_pair[4] c_qs_pair[5] c_qs_pair[6]",
            "dump_modify qs_c format float %.17g", "run 0", "undump qs_a", "undump qs_c"]
    if save:
        out.append(f"write_restart {save}")
    return "\n".join(out) + "\n"


def _lammps(lmp, work: Path, name: str, text: str) -> list[dict]:
    (work / name).mkdir(parents=True, exist_ok=True)
    (work / f"{name}.in").write_text(text)
    p = subprocess.run([*lmp, "-in", f"{name}.in", "-log", f"{name}.log", "-echo", "none", "-nocite",
                        "-screen", "none"], cwd=work, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    recs = []
    for line in (work / f"{name}.log").read_text().splitlines():
        if line.startswith(_MARK):
            recs.append({k: float(v) for k, v in (w.split("=") for w in line.split()[1:])})
    assert len(recs) == 2
    assert recs[1]["res"] < 1e-13
    return recs


def _stress(rec) -> np.ndarray:
    p = [rec[k] for k in _PRESS]
    return -np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])


def _cell(rec) -> np.ndarray:
    return np.array([[rec["lx"], rec["xy"], rec["xz"]], [0.0, rec["ly"], rec["yz"]], [0.0, 0.0, rec["lz"]]])


def _voigt(s) -> np.ndarray:
    return np.array([s[a, b] for a, b in _INDEX])


def _column(base, rec, comp) -> np.ndarray:
    """(σ − σ₀)/ε of one probe in Voigt order, less W σ₀ − σ₀ W for a tilt."""
    a, c = _INDEX[VOIGT.index(comp)]
    eps = (_cell(rec) @ np.linalg.inv(_cell(base)) - np.eye(3))[a, c]
    s0 = _stress(base)
    col = _voigt(_stress(rec) - s0) / eps
    if a != c:
        w = np.zeros((3, 3))
        w[a, c], w[c, a] = 0.5, -0.5
        col -= _voigt(w @ s0 - s0 @ w)
    return col


def _isotropic(C: np.ndarray) -> tuple[float, float]:
    """K = (1/9) Σ_{a,b ≤ zz} C_ab and G, the mean of ½ e : C : e over an orthonormal basis
    of the deviatoric strains (engineering Voigt vectors), here a rotated one: the
    isotropic average does not depend on the basis."""
    t = 1.0 / math.sqrt(2.0)
    basis = [np.array([0.0, t, -t, 0, 0, 0]), np.array([2.0, -1.0, -1.0, 0, 0, 0]) / math.sqrt(6.0)]
    for k in range(3, 6):
        e = np.zeros(6)
        e[k] = math.sqrt(2.0)
        basis.append(e)
    return float(np.sum(C[:3, :3]) / 9.0), float(np.mean([0.5 * e @ C @ e for e in basis]))


def _gaps(directory: Path):
    """Frame, contacts, and by id pair the distance μ F_n − |F_t| from the cap."""
    frame, cont = next(iter_frames(directory / "atoms.dump", directory / "contacts.dump"))
    ids = frame.ids
    fn = np.asarray(cont.fn)
    ft = np.linalg.norm(np.asarray(cont.ft), axis=1)
    gap = {(min(ids[a], ids[b]), max(ids[a], ids[b])): MU * fn[k] - ft[k]
           for k, (a, b) in enumerate(zip(cont.i, cont.j)) if fn[k] > 0}
    return frame, cont, gap


@pytest.fixture(scope="module")
def sheared(lmp, tmp_path_factory):
    out = tmp_path_factory.mktemp("mu005") / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAMMPS_COMMAND", shlex.join(lmp))
        summary = run(RunParams(backend="lammps", method="I", n=300, mu=MU, pressure=1e-2, stress="iii", seed=1),
                      out)
    assert summary["jammed"]
    work = tmp_path_factory.mktemp("qs")
    state = str(locate(out).state)
    _lammps(lmp, work, "base", _input(state, "xy", PRESHEAR, "base", "base.restart"))
    labels = [(comp, sign) for comp in VOIGT for sign in (1, -1)]

    def probe(cs):
        comp, sign = cs
        name = f"{comp}{'p' if sign > 0 else 'm'}"
        return name, _lammps(lmp, work, name, _input("base.restart", comp, [(sign * EPS, RATE)], name, None))

    with ThreadPoolExecutor(min(2, os.cpu_count() or 1)) as ex:
        recs = dict(ex.map(probe, labels))
    return work, recs


def test_sliding_branch_matches_quasi_static_probes(sheared):
    work, recs = sheared
    frame, cont, base_gap = _gaps(work / "base")
    ids = frame.ids
    keys = [(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in zip(cont.i, cont.j)]
    row = {k: n for n, k in enumerate(keys)}
    fn = np.asarray(cont.fn)
    at_cap = np.array([base_gap.get(k, np.inf) <= 0.01 * MU * f for k, f in zip(keys, fn)])
    assert at_cap.sum() > 200  # the pre-shear left many contacts at the cap (measured 334 of 987)
    kw = dict(kn=1.0, kt=1.0, mu=MU)
    stick = moduli(frame, cont, sliding="stick", **kw)
    slip_all = moduli(frame, cont, sliding="slip", **kw)
    assert slip_all["n_sliding"] == at_cap.sum()
    slid_tol = 1e-3 * 1.0 * EPS * 1.0  # k_t ε d
    branch = {s: np.zeros((6, 6)) for s in (1, -1)}
    probe_c = {s: np.zeros((6, 6)) for s in (1, -1)}
    err = {"mask": 0.0, "free": 0.0, "stick": 0.0, "slip_all": 0.0}
    for b, comp in enumerate(VOIGT):
        for sign in (1, -1):
            name = f"{comp}{'p' if sign > 0 else 'm'}"
            base, final = recs[name]
            col = _column(base, final, comp)
            _, _, gap = _gaps(work / name)
            slid = np.array([a and gap.get(k, np.inf) < slid_tol for k, a in zip(keys, at_cap)])
            # contacts that reach the cap from below are not in the linear branch: few here
            reached = sum(1 for k, g in gap.items() if g < slid_tol and not (k in row and at_cap[row[k]]))
            assert reached <= 3
            assert 0 < slid.sum() < at_cap.sum()
            m = moduli(frame, cont, sliding="slip", slide_mask=slid, **kw)
            assert m["n_sliding"] == slid.sum()
            free = moduli(frame, cont, sliding="free", slide_mask=slid, **kw)
            scale = np.max(np.abs(col))
            for key, C in (("mask", m["C"]), ("free", free["C"]), ("stick", stick["C"]),
                           ("slip_all", slip_all["C"])):
                err[key] = max(err[key], float(np.max(np.abs(C[:, b] - col)) / scale))
            branch[sign][:, b] = m["C"][:, b]
            probe_c[sign][:, b] = col
    print("sliding branch vs quasi-static probes: largest column error", err, "at cap", int(at_cap.sum()))
    # measured: 4.6e-3 (LAMMPS's slip law for the contacts that slid), against 0.21 for the
    # same contacts sliding freely (no tangential stiffness across the slip), and 1.5 and
    # 0.6 when all the contacts at the cap stick or all slide
    assert err["mask"] < 1e-2, err
    assert min(err["free"], err["stick"], err["slip_all"]) > 0.1, err
    # the moduli of each loading branch (measured: K 4e-4, G 3.5e-3 and 2.6e-3)
    for sign in (1, -1):
        Kh, Gh = _isotropic(branch[sign])
        Kp, Gp = _isotropic(probe_c[sign])
        print(f"branch {sign:+d}: K {Kp:.6f} (probe) {Kh:.6f} (stiffness), G {Gp:.6f} {Gh:.6f}; "
              f"G stick {stick['G']:.6f}, all sliding {slip_all['G']:.6f}")
        assert Kh == pytest.approx(Kp, rel=2e-3)
        assert Gh == pytest.approx(Gp, rel=1e-2)
        assert abs(stick["G"] / Gp - 1) > 0.1 and abs(slip_all["G"] / Gp - 1) > 0.1
