"""Strain probes on the reference engine (:mod:`jamanalysis.runs.probes` on runs of the
``reference`` backend, :mod:`jamanalysis.backends.reference.probe`) against independent
references: the stiffness-matrix route (:func:`jamanalysis.moduli.moduli`, a linear solve
of the contact network, no engine), the affine stress of Hookean normal forces computed
here by finite differences of the contact stress under an affine map, and, for the affine
step of the tangential histories, the tangential displacement of the contact points
written out here.

The packings are real reference-engine runs (method I, P = 1e-2, case iii). The fast test
uses N = 100, μ = 0.2 (f_drag = 1); the N = 300 packings at μ = 0 and μ = 0.2 are
``-m slow``, and so is the comparison of the report's keys with a LAMMPS run's
(``-m lammps``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("numba")

from jamanalysis.backends.reference import probe as refprobe  # noqa: E402
from jamanalysis.backends.reference.engine import Engine  # noqa: E402
from jamanalysis.errors import ParameterError  # noqa: E402
from jamanalysis.moduli import VOIGT, moduli  # noqa: E402
from jamanalysis.pipeline import iter_frames  # noqa: E402
from jamanalysis.runs.params import RunParams  # noqa: E402
from jamanalysis.runs.probes import locate, probe_moduli, strain_probes  # noqa: E402
from jamanalysis.runs.runner import run  # noqa: E402
from probe_cases import INDEX as _INDEX  # noqa: E402
from probe_cases import kg as _kg  # noqa: E402
from probe_cases import make_reference_run as _make  # noqa: E402
from probe_cases import probe_figures as _figures  # noqa: E402



def _probe(tmp_path_factory, rundir, name, **kw):
    """The report of both routes, its engine files kept, and the quenched base it probed."""
    work = tmp_path_factory.mktemp(name)
    rep = probe_moduli(rundir, route="both", workdir=work, **kw)
    frame, cont = next(iter_frames(work / "base" / "atoms.dump", work / "base" / "contacts.dump"))
    return rep, frame, cont, work


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """N = 100, μ = 0.2, and its probes."""
    d = _make(tmp_path_factory, "ref-small", n=100, mu=0.2, drag=1.0, seed=7)
    return (d, *_probe(tmp_path_factory, d, "ref-small-probes"))


@pytest.fixture(scope="module")
def frictionless(tmp_path_factory):
    d = _make(tmp_path_factory, "ref-mu0", n=300, mu=0.0, seed=1)
    return (d, *_probe(tmp_path_factory, d, "ref-mu0-probes"))


@pytest.fixture(scope="module")
def frictional(tmp_path_factory):
    d = _make(tmp_path_factory, "ref-mu02", n=300, mu=0.2, seed=1)
    return (d, *_probe(tmp_path_factory, d, "ref-mu02-probes"))


# ------------------------------------------------------------------------ references
def _normal_stress(r, radsum, V, kn=1.0):
    """−(1/V) Σ F_n r̂ ⊗ r (tension positive) of Hookean normal forces of contact vectors r."""
    d = np.linalg.norm(r, axis=1)
    fn = kn * (radsum - d)
    return -np.einsum("m,ma,mb->ab", fn / d, r, r) / V


def _affine_normal_tensor(frame, cont, h=1e-6, kn=1.0) -> np.ndarray:
    """The affine stiffness tensor (Voigt, engineering shear) of Hookean normal forces by
    central differences: every contact vector mapped by I ± h E_b (E_b the symmetric strain
    of Voigt component b), the volume by det, the contact set kept."""
    r = np.asarray(cont.rij, dtype=float)
    radsum = frame.radii[cont.i] + frame.radii[cont.j]
    keep = np.linalg.norm(r, axis=1) < radsum
    r, radsum = r[keep], radsum[keep]
    V = frame.box.volume
    C = np.zeros((6, 6))
    for b, (p, q) in enumerate(_INDEX):
        E = np.zeros((3, 3))
        E[p, q] = E[q, p] = 1.0 if p == q else 0.5
        s = []
        for sign in (1, -1):
            F = np.eye(3) + sign * h * E
            s.append(_normal_stress(r @ F.T, radsum, V * np.linalg.det(F), kn))
        ds = (s[0] - s[1]) / (2 * h)
        C[:, b] = [ds[i, j] for i, j in _INDEX]
    return C


def _check_routes(rep, frame, cont, mu, tol):
    """Both routes on the same quenched packing, the stiffness route called here."""
    p = _figures(rep)
    m = moduli(frame, cont, kn=1.0, kt=1.0, mu=mu)
    assert m["n_sliding"] == 0
    assert not rep["sliding_contacts"]["any"]
    assert rep["bulk_modulus"]["hessian"] == pytest.approx(m["K"], rel=1e-9)
    dK = (p["K"] - m["K"]) / m["K"]
    dG = (p["G"] - m["G"]) / m["G"]
    assert abs(dK) < tol and abs(dG) < tol, (p["K"], m["K"], p["G"], m["G"])
    dKa = (p["K_affine"] - m["K_affine"]) / m["K_affine"]
    dGa = (p["G_affine"] - m["G_affine"]) / m["G_affine"]
    assert abs(dKa) < tol and abs(dGa) < tol, (p["K_affine"], m["K_affine"], p["G_affine"], m["G_affine"])
    assert np.allclose(_kg(p["C"]), (p["K"], p["G"]), rtol=1e-12)
    assert rep["Z"] == pytest.approx(m["Z"])
    return {"K_probe": p["K"], "K_hessian": m["K"], "G_probe": p["G"], "G_hessian": m["G"], "dK": dK, "dG": dG,
            "dK_affine": dKa, "dG_affine": dGa, "Z": m["Z"], "P": rep["pressure"], "timings": rep["timings"]}


def _check_quality(rep):
    """The residual-stress noise tolerance of the method (the LAMMPS path's), linearity,
    convergence, a fixed cell, and C as the central differences of the probes' stresses."""
    assert rep["probe_backend"] == "reference" and rep["backend"] == "reference"
    assert "reference engine" in rep["quench"]["method"]
    lin = rep["linearity"]
    assert abs(lin["bulk_modulus"]) < 1e-3 and abs(lin["shear_modulus"]) < 1e-3, lin
    q = rep["quench"]
    noise = max(q["stress_noise"]["base"], q["stress_noise"]["probes"])
    K = rep["bulk_modulus"]["strain_probe"]
    assert noise < abs(K) * rep["strain"] / 100, q
    assert not q["unconverged"]
    tols = q["force_tolerances"]
    assert q["base_residual_force"] < tols[1]
    C = np.asarray(rep["stiffness_tensor"]["strain_probe"])
    s0 = np.asarray(q["base_stress"])
    spin = max(np.abs(s0[3:]).max(), np.ptp(s0[:3]) / 2) * 1.0001 + 1e-12
    rows = rep["probes"]
    for b, comp in enumerate(VOIGT):
        plus, minus = rows[f"{comp}+"], rows[f"{comp}-"]
        # the strain read back from the relaxed probe's cell: the cell stayed as strained
        assert plus["strain"] == pytest.approx(rep["strain"], rel=1e-6)
        assert minus["strain"] == pytest.approx(-rep["strain"], rel=1e-6)
        assert plus["residual_force"] < tols[1] and minus["residual_force"] < tols[1]
        col = (np.asarray(plus["stress"]) - np.asarray(minus["stress"])) / (plus["strain"] - minus["strain"])
        assert np.abs(col - C[:, b]).max() <= (spin if b >= 3 else 1e-12 * np.abs(C).max())


# ------------------------------------------------------------------------ the engine's steps
def _pair(mu, dist=0.99):
    """Two unit spheres at a distance ``dist`` along a tilted direction, in a large cell,
    at fixed cell, after a run's set-up."""
    n = np.array([0.6, 0.48, 0.64])
    n /= np.linalg.norm(n)
    x = np.array([[5.0, 5.0, 5.0], 5.0 + dist * n])
    eng = Engine(tag=[1, 2], x=x, v=np.zeros((2, 3)), om=np.zeros((2, 3)), radius=[0.5, 0.5], mass=[1.0, 1.0],
                 box=[0, 0, 0, 10, 10, 10, 0, 0, 0], triclinic=True, mu=mu)
    eng.set_fixed_cell()
    eng.setup()
    return eng


def _xi(eng):
    """The pair's history for r = x_1 − x_2."""
    ti, tj, sh = eng.history()
    assert len(ti) == 1
    return sh[0] * (1.0 if ti[0] == 1 else -1.0)


def test_strain_and_affine_step_of_a_pair():
    """``deform`` maps the cell and the particles by F about the lower corner; the affine
    step loads the history with the contact points' tangential displacement under the
    symmetric part of the strain, a rotation slides the contact points only by the
    overlap's fraction (the pair loop's (R_i + R_j)/r), and the Coulomb cap holds."""
    from jamanalysis.backends.reference.engine import EngineError

    g = 1e-4
    for a, c in ((0, 0), (1, 2), (0, 2), (0, 1)):
        F = np.eye(3)
        F[a, c] += g
        eng = _pair(mu=0.5)
        x0 = eng.x[np.argsort(eng.tag)].copy()
        refprobe.deform(eng, F)
        x1 = eng.x[np.argsort(eng.tag)].copy()
        assert np.allclose(x1, x0 @ F.T, rtol=0, atol=1e-13)  # lo = 0
        H = np.array([[eng.h[0], eng.h[5], eng.h[4]], [0, eng.h[1], eng.h[3]], [0, 0, eng.h[2]]])
        assert np.allclose(H, F @ (10 * np.eye(3)), rtol=0, atol=1e-13)
        assert refprobe.affine_step(eng, F, 1e4) == 0
        xi = _xi(eng)
        # the strained contact vector r; the displacement of the contact points: the
        # symmetric strain E r less its normal part, plus the rotation W r less the spin
        # of the particles, W r (R_i + R_j)/|r|
        r = x1[0] - x1[1]
        d = np.linalg.norm(r)
        E = 0.5 * ((F - np.eye(3)) + (F - np.eye(3)).T)
        W = 0.5 * ((F - np.eye(3)) - (F - np.eye(3)).T)
        u = E @ r
        u -= (u @ r) * r / d**2
        u += (W @ r) * (1 - 1.0 / d)
        assert np.allclose(xi, u, rtol=1e-9, atol=1e-16), (a, c, xi, u)
        assert abs(xi @ r) <= 1e-12 * d * np.linalg.norm(xi)
        # the history is that of the strained packing: its force is the tangential spring's
        eng.setup()
        i, j, vals = eng.contacts()
        assert vals[0, 5] == pytest.approx(np.linalg.norm(xi), rel=1e-9)
    # a pure rotation of a pair that just touches: the contact points do not slide
    eng = _pair(mu=0.5, dist=1 - 1e-9)
    w = 1e-4
    F = np.eye(3) + np.array([[0, -w, 0], [w, 0, 0], [0, 0, 0]])
    refprobe.affine_step(eng, F, 1e4)
    assert np.linalg.norm(_xi(eng)) < 2e-9 * w
    # the Coulomb cap: a large strain at a small μ ends at |F_t| = μ F_n
    F = np.eye(3)
    F[0, 1] -= 0.005  # the pair stays in contact
    eng = _pair(mu=0.01)
    refprobe.deform(eng, F)
    assert refprobe.affine_step(eng, F, 1e8) == 1
    eng.setup()
    i, j, vals = eng.contacts()
    assert vals[0, 5] == pytest.approx(0.01 * vals[0, 1], rel=1e-6)
    with pytest.raises(EngineError, match="upper-triangular"):
        refprobe.deform(eng, np.eye(3) + np.tril(np.ones((3, 3)), -1) * 1e-3)


# ------------------------------------------------------------------------ fast
def test_small_frictional_reference_probes(small):
    d, rep, frame, cont, work = small
    figures = _check_routes(rep, frame, cont, mu=0.2, tol=1e-3)
    _check_quality(rep)
    # an isotropic strain moves no contact tangentially: the affine K is the normal forces'
    K_n, G_n = _kg(_affine_normal_tensor(frame, cont))
    assert _figures(rep)["K_affine"] == pytest.approx(K_n, rel=1e-3)
    assert _figures(rep)["G_affine"] > G_n  # friction stiffens shear
    # the quenched base keeps the run's pressure (fixed cell, the jammed state hardly moves)
    summary = json.loads((d / "summary.json").read_text())
    assert rep["pressure"] == pytest.approx(summary["pressure"], rel=1e-3)
    json.dumps(rep, allow_nan=False)
    # the engine's files: one probe file per process, each probe's dumps
    assert sorted(p.name for p in work.glob("probes-*.json")) == ["probes-1.json", "probes-2.json"]
    assert all((work / f"probe-{c}p" / "affine" / "contacts.dump").is_file() for c in VOIGT)
    print("reference N=100 mu=0.2", figures)


def test_refusals(small, tmp_path):
    """A run directory of a backend without probes (its manifest says LIGGGHTS) is refused
    with a pointer to the stiffness route; the stiffness route still reads it."""
    import shutil

    from jamanalysis.cli import main

    d = small[0]
    other = tmp_path / "liggghts-run"
    shutil.copytree(d, other)
    m = json.loads((other / "manifest.json").read_text())
    m["backend"]["name"] = "liggghts"
    (other / "manifest.json").write_text(json.dumps(m))
    assert locate(other, need_state=False).backend == "liggghts"
    with pytest.raises(ParameterError, match="stiffness route") as e:
        strain_probes(other)
    assert e.value.param == "route" and "liggghts" in e.value.message
    code = main(["moduli", str(other)])
    assert code == 2
    rep = probe_moduli(other, route="hessian")
    assert rep["probe_backend"] is None and rep["backend"] == "liggghts"
    assert rep["bulk_modulus"]["hessian"] > 0


def test_command_line_error_is_one_line(small, tmp_path, capsys):
    import shutil

    from jamanalysis.cli import main

    other = tmp_path / "liggghts-run"
    shutil.copytree(small[0], other)
    m = json.loads((other / "manifest.json").read_text())
    m["backend"]["name"] = "liggghts"
    (other / "manifest.json").write_text(json.dumps(m))
    capsys.readouterr()
    assert main(["moduli", str(other), "--json", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("jamanalyze: error: --route:"), err
    assert "stiffness route" in lines[0] and "hessian" in lines[0] and "liggghts" in lines[0]
    assert not (tmp_path / "m.json").exists()


def test_engine_failure_is_a_backend_error(small, tmp_path):
    """The engine's own error line reaches the caller (exit 3 on the command line)."""
    import shutil

    from jamanalysis.errors import BackendError

    broken = tmp_path / "broken"
    shutil.copytree(small[0], broken)
    for p in broken.glob("stages/*/state.restart"):
        p.write_bytes(b"not a state")
    with pytest.raises(BackendError, match="reference engine failed.*ERROR") as e:
        strain_probes(broken, workdir=tmp_path / "work")
    assert e.value.returncode == 1


# ------------------------------------------------------------------------ N = 300
@pytest.mark.slow
def test_frictionless_n300(frictionless):
    d, rep, frame, cont, work = frictionless
    figures = _check_routes(rep, frame, cont, mu=0.0, tol=0.05)
    assert abs(figures["dK"]) < 1e-4 and abs(figures["dG"]) < 1e-4, figures
    _check_quality(rep)
    # frictionless: the affine tensor of the probes is that of Hookean normal forces
    C_ref = _affine_normal_tensor(frame, cont)
    assert np.abs(_figures(rep)["C_affine"] - C_ref).max() < 1e-6 * np.abs(C_ref).max()
    assert rep["stress_check"]["base"] < 1e-10
    print("reference N=300 mu=0", figures)


@pytest.mark.slow
def test_frictional_n300(frictional):
    d, rep, frame, cont, work = frictional
    figures = _check_routes(rep, frame, cont, mu=0.2, tol=0.05)
    assert abs(figures["dK"]) < 1e-4 and abs(figures["dG"]) < 1e-4, figures
    _check_quality(rep)
    assert rep["sliding_contacts"]["base_at_cap"] == 0
    p = _figures(rep)
    K_n, G_n = _kg(_affine_normal_tensor(frame, cont))
    assert p["G_affine"] > 1.5 * G_n
    assert p["K_affine"] == pytest.approx(K_n, rel=1e-3)
    print("reference N=300 mu=0.2", figures)


@pytest.mark.slow
@pytest.mark.lammps
def test_report_keys_match_the_lammps_report(small, lmp, tmp_path_factory, tmp_path):
    """``jamanalyze moduli RUN --json`` of a reference run and of a LAMMPS run: the same
    keys, at every level, and each names the engine that ran its probes."""
    import shlex

    from jamanalysis.cli import main

    out = tmp_path_factory.mktemp("lmp-small") / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAMMPS_COMMAND", shlex.join(lmp))
        assert run(RunParams(backend="lammps", method="I", pressure=1e-2, stress="iii", n=100, mu=0.2, drag=1.0,
                             seed=7), out)["jammed"]
        assert main(["moduli", str(out), "--json", str(tmp_path / "lammps.json")]) == 0
    assert main(["moduli", str(small[0]), "--json", str(tmp_path / "reference.json")]) == 0
    lam = json.loads((tmp_path / "lammps.json").read_text())
    ref = json.loads((tmp_path / "reference.json").read_text())

    def keys(obj, prefix=""):
        if isinstance(obj, dict):
            out = set()
            for k, v in obj.items():
                out |= {f"{prefix}/{k}"} | keys(v, f"{prefix}/{k}")
            return out
        return set()

    assert keys(lam) == keys(ref)
    assert (lam["probe_backend"], ref["probe_backend"]) == ("lammps", "reference")
    assert (lam["backend"], ref["backend"]) == ("lammps", "reference")
    for rep in (lam, ref):
        assert abs(rep["relative_difference"]["bulk_modulus"]) < 1e-3
        assert abs(rep["relative_difference"]["shear_modulus"]) < 1e-3
    print("N=100 mu=0.2 seed 7: K, G lammps", lam["bulk_modulus"], lam["shear_modulus"], "reference",
          ref["bulk_modulus"], ref["shear_modulus"])
