"""The quasi-static loading path of the LAMMPS strain probes (``path="quasistatic"`` of
:func:`jamanalysis.runs.probes.strain_probes`, ``jamanalyze moduli --probe-path``) against
the step path and the stiffness-matrix route (:func:`jamanalysis.moduli.moduli`, a linear
solve of the contact network, no engine, called here on the probes' quenched base).

* Frictionless, N = 100: no contact can sit at a Coulomb cap, so the quasi-static path
  must give the stiffness route's moduli (fast, through ``jamanalyze moduli``), and the
  step path the same (``-m slow``: a second set of probes).
* μ = 0.05, N = 300 (``-m slow``): a LAMMPS run sheared quasi-statically in LAMMPS by
  γ_xy = 1e-3 (the input is written here: ``fix deform ... erate ... remap v``, the
  particles on the affine velocity profile, contact dashpots only, the rate lowered
  before the end) and quenched at fixed cell, so that a third of its contacts sit at the
  cap. The quasi-static probes must follow the stiffness route's ``slip`` branch with the
  contacts that slid in each probe (those at the cap in the base that end at it again)
  column by column; the step path, which jumps the strain and then relaxes, must not
  (docs/moduli.md, "The sliding branch against quasi-static strain probes").
"""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import shlex
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from jamanalysis.cli import moduli as moduli_cli
from jamanalysis.errors import ParameterError
from jamanalysis.moduli import VOIGT, moduli
from jamanalysis.pipeline import iter_frames
from jamanalysis.runs.params import RunParams
from jamanalysis.runs.probes import locate, probe_moduli, strain_probes
from jamanalysis.runs.runner import run
from probe_cases import INDEX as _INDEX
from probe_cases import jam  # noqa: F401 (a fixture)
from probe_cases import make_lammps_run as _make

pytestmark = pytest.mark.lammps

_main = importlib.import_module("jamanalysis.cli.main")


def _base(work: Path):
    return next(iter_frames(work / "base" / "atoms.dump", work / "base" / "contacts.dump"))


# ------------------------------------------------------------------------ fast
@pytest.fixture(scope="module")
def small(lmp, tmp_path_factory):
    """N = 100 frictionless."""
    return _make(lmp, tmp_path_factory, "qs-small", n=100, mu=0.0, drag=1.0, seed=7)


@pytest.fixture(scope="module")
def small_qs(small, lmp, tmp_path_factory):
    """``jamanalyze moduli RUN --probe-path quasistatic --route probe --json``: (report,
    its work folder, the table printed)."""
    work = tmp_path_factory.mktemp("qs-small-probes")
    registered = _main._register_optional

    def register(sub):
        registered(sub)
        if "moduli" not in sub.choices:
            moduli_cli.register(sub)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_main, "_register_optional", register)
        mp.setenv("LAMMPS_COMMAND", shlex.join(lmp))
        out = work / "qs.json"
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = _main.main(["moduli", str(small), "--probe-path", "quasistatic", "--route", "probe",
                               "--workdir", str(work / "qs"), "--json", str(out)])
        assert code == 0
    return json.loads(out.read_text()), work / "qs", buf.getvalue()


def _kg(rep):
    return rep["bulk_modulus"]["strain_probe"], rep["shear_modulus"]["strain_probe"]


def test_quasistatic_frictionless(small_qs):
    """The quasi-static path (command line) against the stiffness route on its quenched
    base: no contact at a cap, the linear response (measured: 3e-8 and 1.4e-6)."""
    qs, work, table = small_qs
    assert "quasistatic path" in table
    assert qs["probe_path"] == "quasistatic"
    # every probe was loaded by fix deform over the schedule's steps, slower at the end
    seg = qs["loading"]["segments"]["xy+"]
    assert len(seg) >= 2 and seg[-1]["rate"] < seg[0]["rate"]
    assert all(row["loading_steps"] == sum(s["steps"] for s in qs["loading"]["segments"][lab])
               for lab, row in qs["probes"].items())
    assert all(abs(row["strain"] - row["nominal_strain"]) < 1e-6 * abs(row["nominal_strain"])
               for row in qs["probes"].values())
    frame, cont = _base(work)
    m = moduli(frame, cont, kn=1.0, kt=1.0, mu=0.0)
    K, G = _kg(qs)
    print("N=100 mu=0 quasistatic: K", K, m["K"], "G", G, m["G"], "seconds", qs["timings"]["total_seconds"])
    assert abs(K / m["K"] - 1) < 1e-3 and abs(G / m["G"] - 1) < 1e-3, (K, m["K"], G, m["G"])


@pytest.mark.slow
def test_paths_agree_frictionless(small, small_qs, lmp, tmp_path):
    """The step path against the quasi-static one and the stiffness route, on the same
    quenched base (measured: K and G within 1e-6)."""
    qs, qwork, _ = small_qs
    step = probe_moduli(small, route="probe", workdir=tmp_path / "step", lmp=lmp)
    assert step["probe_path"] == "step" and step["loading"] is None
    frame, cont = _base(tmp_path / "step")
    assert np.array_equal(frame.positions, _base(qwork)[0].positions)   # the same base quench
    m = moduli(frame, cont, kn=1.0, kt=1.0, mu=0.0)
    (Ks, Gs), (Kq, Gq) = _kg(step), _kg(qs)
    print("N=100 mu=0: K", Ks, Kq, m["K"], "G", Gs, Gq, m["G"], "seconds", step["timings"]["total_seconds"],
          qs["timings"]["total_seconds"])
    assert abs(Kq / Ks - 1) < 1e-3 and abs(Gq / Gs - 1) < 1e-3
    assert abs(Ks / m["K"] - 1) < 1e-3 and abs(Gs / m["G"] - 1) < 1e-3
    # the affine response is the step path's on both paths
    assert np.allclose(qs["affine"]["stiffness_tensor"]["strain_probe"],
                       step["affine"]["stiffness_tensor"]["strain_probe"], rtol=0, atol=1e-9)


def test_refusals(small, jam, tmp_path):
    with pytest.raises(ParameterError, match="unknown path"):
        strain_probes(small, path="slow")
    code, out, err = jam("moduli", small / "final" / "atoms.dump", "--contacts", small / "final" / "contacts.dump",
                         "--mu", "0", "--probe-path", "quasistatic")
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2 and len(lines) == 1 and "--probe-path" in lines[0], err


def test_reference_engine_refuses_quasistatic(jam, tmp_path_factory):
    pytest.importorskip("numba")
    out = tmp_path_factory.mktemp("qs-ref") / "run"
    assert run(RunParams(backend="reference", method="I", n=100, mu=0.2, drag=1.0, pressure=1e-2, stress="iii",
                         seed=7), out)["jammed"]
    with pytest.raises(ParameterError, match="LAMMPS only") as e:
        strain_probes(out, path="quasistatic")
    assert e.value.param == "probe_path"
    code, _, err = jam("moduli", out, "--probe-path", "quasistatic")
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2 and len(lines) == 1 and "--probe-path" in lines[0] and "LAMMPS only" in lines[0], err


# ------------------------------------------------------------------------ contacts at the cap
MU = 0.05
EPS = 1e-5
DT = 0.02
#: the pre-shear: (strain, rate) segments, the rate lowered before the end so that the
#: sliding contacts stay at the cap when the motion stops
PRESHEAR = ((1e-3, 1e-6), (1e-5, 1e-7), (2e-6, 1e-8))


def _preshear_input(restart: str, out_dir: str, save: str) -> str:
    """Read ``restart``, shear xy quasi-statically through PRESHEAR, quench at fixed cell
    (largest force and torque/radius below 1e-13), dump, save."""
    out = [f"read_restart {restart}", "comm_modify vel yes", "neighbor 0.3 bin",
           "neigh_modify delay 0 every 1 check yes", f"timestep {DT!r}", "thermo 0", "change_box all triclinic",
           "compute s_tq all property/atom tqx tqy tqz", "compute s_om all property/atom omegax omegay omegaz",
           "variable s_f atom sqrt(fx*fx+fy*fy+fz*fz)",
           "variable s_t atom sqrt(c_s_tq[1]*c_s_tq[1]+c_s_tq[2]*c_s_tq[2]+c_s_tq[3]*c_s_tq[3])/radius",
           "compute s_max all reduce max v_s_f v_s_t",
           "variable s_res equal 0.5*(c_s_max[1]+c_s_max[2]+abs(c_s_max[1]-c_s_max[2]))",
           "thermo_style custom step ke v_s_res", "velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0",
           "fix s_nve all nve/sphere"]
    prev = None
    for strain, rate in PRESHEAR:
        if prev is None:   # the affine flow x += γ y and the spin of its rotation, −γ/2 about z
            out += [f"variable s_vx atom {rate!r}*y", "velocity all set v_s_vx NULL NULL units box",
                    f"set group all omega 0.0 0.0 {-0.5 * rate!r}"]
        else:              # the same flow, slower
            out += [f"variable s_k equal {rate / prev!r}"]
            out += [f"variable s_v{k} atom v{k}*v_s_k" for k in "xyz"]
            out += ["velocity all set v_s_vx v_s_vy v_s_vz"]
            out += [f"variable s_w{k} atom c_s_om[{n + 1}]*v_s_k" for n, k in enumerate("xyz")]
            out += ["set group all omega v_s_wx v_s_wy v_s_wz"]
        out += [f"fix s_def all deform 1 xy erate {rate!r} remap v flip no",
                f"run {int(round(strain / (rate * DT)))}", "unfix s_def"]
        prev = rate
    out += ["velocity all set 0.0 0.0 0.0", "set group all omega 0.0 0.0 0.0", "fix s_visc all viscous 0.1",
            "fix s_vsph all viscous/sphere 0.1", "fix s_halt all halt 10 v_s_res < 1e-13 error continue message no",
            "run 1000000", 'print "PRESHEAR res=$(v_s_res:%.17g)"',
            "compute s_pl all property/local patom1 patom2", "compute s_pair all pair/local dist force p1 p2 p3 p4",
            f"dump s_a all custom 1 {out_dir}/atoms.dump id type radius mass x y z vx vy vz omegax omegay omegaz",
            "dump_modify s_a format float %.17g sort id",
            f"dump s_c all local 1 {out_dir}/contacts.dump c_s_pl[1] c_s_pl[2] c_s_pair[1] c_s_pair[2] "
            "c_s_pair[3] c_s_pair[4] c_s_pair[5] c_s_pair[6]",
            "dump_modify s_c format float %.17g", "run 0", "undump s_a", "undump s_c", f"write_restart {save}"]
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def capped(lmp, tmp_path_factory):
    """A run directory whose final state is the pre-sheared packing (its restart and dumps
    in place of the run's own)."""
    d = _make(lmp, tmp_path_factory, "qs-mu005", n=300, mu=MU, seed=1)
    work = tmp_path_factory.mktemp("qs-preshear")
    (work / "out").mkdir()
    (work / "pre.in").write_text(_preshear_input(str(locate(d).state), "out", "pre.restart"))
    p = subprocess.run([*lmp, "-in", "pre.in", "-log", "pre.log", "-echo", "none", "-nocite", "-screen", "none"],
                       cwd=work, capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    res = [float(x.split("=")[1]) for x in (work / "pre.log").read_text().splitlines() if x.startswith("PRESHEAR")]
    assert res and res[-1] < 1e-13
    shutil.copy(work / "pre.restart", locate(d).state)
    for name in ("atoms.dump", "contacts.dump"):
        shutil.copy(work / "out" / name, d / "final" / name)
    return d


def _gaps(directory: Path) -> dict:
    """By id pair, the distance μ F_n − |F_t| of each touching contact from the cap."""
    frame, cont = next(iter_frames(directory / "atoms.dump", directory / "contacts.dump"))
    ids = frame.ids
    fn = np.asarray(cont.fn)
    ft = np.linalg.norm(np.asarray(cont.ft), axis=1)
    return {(min(ids[a], ids[b]), max(ids[a], ids[b])): MU * fn[k] - ft[k]
            for k, (a, b) in enumerate(zip(cont.i, cont.j)) if fn[k] > 0}


@pytest.mark.slow
def test_quasistatic_path_follows_the_slip_branch(capped, lmp, tmp_path):
    wq, ws = tmp_path / "qs", tmp_path / "step"
    qs = strain_probes(capped, strain=EPS, path="quasistatic", workdir=wq, lmp=lmp)
    step = strain_probes(capped, strain=EPS, path="step", workdir=ws, lmp=lmp)
    frame, cont = _base(wq)
    ids = frame.ids
    keys = [(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in zip(cont.i, cont.j)]
    fn = np.asarray(cont.fn)
    base_gap = _gaps(wq / "base")
    at_cap = np.array([base_gap.get(k, np.inf) <= 0.01 * MU * f for k, f in zip(keys, fn)])
    assert at_cap.sum() > 200      # the pre-shear left many contacts at the cap (measured 334 of 987)
    slid_tol = 1e-3 * 1.0 * EPS * 1.0    # k_t ε d: a contact that slid ends within this of the cap
    err = 0.0
    for b, comp in enumerate(VOIGT):
        for sign, C in ((1, qs["C_plus"]), (-1, qs["C_minus"])):
            label = f"{comp}{'+' if sign > 0 else '-'}"
            gap = _gaps(wq / f"probe-{comp}{'p' if sign > 0 else 'm'}")
            slid = np.array([a and gap.get(k, np.inf) < slid_tol for k, a in zip(keys, at_cap)])
            assert 0 < slid.sum() < at_cap.sum(), label
            m = moduli(frame, cont, kn=1.0, kt=1.0, mu=MU, sliding="slip", slide_mask=slid)
            col = np.asarray(C)[:, b]
            e = float(np.max(np.abs(m["C"][:, b] - col)) / np.max(np.abs(col)))
            print(f"{label}: slid {int(slid.sum())} of {int(at_cap.sum())}, C_bb probe {col[b]:.5f} stiffness "
                  f"{m['C'][b, b]:.5f}, column difference {e:.1e}")
            err = max(err, e)
    # measured 4.6e-3 with the documented probes (1000 τ at 1e-8 / τ)
    assert err < 1e-2, err
    # the step path: the response to a step strain, C_xy,xy (xy+) 0.1614 against 0.2010
    k = VOIGT.index("xy")
    miss = step["C_plus"][k, k] / qs["C_plus"][k, k] - 1
    print("C_xy,xy (xy+): quasistatic", qs["C_plus"][k, k], "step", step["C_plus"][k, k], "seconds",
          qs["timings"]["total_seconds"], step["timings"]["total_seconds"])
    assert miss < -0.05, miss
