"""Strain probes on LAMMPS (:mod:`jamanalysis.runs.probes`) against two independent
references: the stiffness-matrix route (:func:`jamanalysis.moduli.moduli`, a linear solve
of the contact network, no engine) and, for frictionless packings, the affine stiffness
tensor of Hookean central forces written out here.

The packings are real LAMMPS runs (method I, P = 1e-2, case iii), one per fixture and
module. The fast test uses N = 100 frictionless; the N = 300 frictionless and μ = 0.2
packings are ``-m slow``.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from jamanalysis.errors import InputError, ParameterError
from jamanalysis.moduli import VOIGT, moduli
from jamanalysis.pipeline import iter_frames
from jamanalysis.runs.probes import dumps_moduli, locate, probe_moduli, strain_probes
from probe_cases import INDEX as _INDEX
from probe_cases import kg as _kg
from probe_cases import make_lammps_run as _make
from probe_cases import probe_figures as _probe_figures

pytestmark = pytest.mark.lammps



def _probe(lmp, tmp_path_factory, rundir, name, **kw):
    """The report of both routes, its LAMMPS files kept, and the quenched base it probed."""
    work = tmp_path_factory.mktemp(name)
    rep = probe_moduli(rundir, route="both", workdir=work, lmp=lmp, **kw)
    frame, cont = next(iter_frames(work / "base" / "atoms.dump", work / "base" / "contacts.dump"))
    return rep, frame, cont, work


@pytest.fixture(scope="module")
def small(lmp, tmp_path_factory):
    """N = 100 frictionless, and its probes."""
    d = _make(lmp, tmp_path_factory, "small", n=100, mu=0.0, drag=1.0, seed=7)
    return (d, *_probe(lmp, tmp_path_factory, d, "small-probes"))


@pytest.fixture(scope="module")
def frictionless(lmp, tmp_path_factory):
    d = _make(lmp, tmp_path_factory, "mu0", n=300, mu=0.0, seed=1)
    return (d, *_probe(lmp, tmp_path_factory, d, "mu0-probes"))


@pytest.fixture(scope="module")
def frictional(lmp, tmp_path_factory):
    d = _make(lmp, tmp_path_factory, "mu02", n=300, mu=0.2, seed=1)
    return (d, *_probe(lmp, tmp_path_factory, d, "mu02-probes"))


# ------------------------------------------------------------------------ references
def _affine_central(frame, cont, kn=1.0) -> np.ndarray:
    """The affine stiffness tensor (Voigt, engineering shear) of Hookean normal forces:
    σ = −(1/V) Σ (F_n/d) r ⊗ r, each r → (1 + ε) r, F_n = k_n (R_i + R_j − d), the
    volume change included."""
    r = np.asarray(cont.rij, dtype=float)
    d = np.linalg.norm(r, axis=1)
    fn = kn * (frame.radii[cont.i] + frame.radii[cont.j] - d)
    keep = fn > 0
    r, d, fn = r[keep], d[keep], fn[keep]
    n = r / d[:, None]
    V = frame.box.volume
    sigma = -np.einsum("m,ma,mb->ab", fn / d, r, r) / V
    C = np.zeros((6, 6))
    for b, (p, q) in enumerate(_INDEX):
        eps = np.zeros((3, 3))
        eps[p, q] += 0.5 if p != q else 1.0
        eps[q, p] += 0.5 if p != q else 0.0
        nen = np.einsum("ma,ab,mb->m", n, eps, n)
        dfd = -(kn + fn / d) * nen                      # d(F_n / d)
        er = r @ eps.T
        ds = -(np.einsum("m,ma,mb->ab", dfd, r, r)
               + np.einsum("m,ma,mb->ab", fn / d, er, r) + np.einsum("m,ma,mb->ab", fn / d, r, er)) / V
        ds -= sigma * np.trace(eps)
        C[:, b] = [ds[i, j] for i, j in _INDEX]
    return C


def _check_routes(rep, frame, cont, mu, tol=0.05):
    """Both routes on the same quenched packing, the stiffness route called here; returns
    the figures."""
    p = _probe_figures(rep)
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
    assert rep["relative_difference"]["bulk_modulus"] == pytest.approx(dK, rel=1e-6, abs=1e-12)
    # K and G are what the tensor says (the isotropic average written here)
    assert np.allclose(_kg(p["C"]), (p["K"], p["G"]), rtol=1e-12)
    assert rep["Z"] == pytest.approx(m["Z"])
    return {"K_probe": p["K"], "K_hessian": m["K"], "G_probe": p["G"], "G_hessian": m["G"],
            "dK": dK, "dG": dG, "dK_affine": dKa, "dG_affine": dGa, "Z": m["Z"], "P": rep["pressure"],
            "timings": rep["timings"]}


def _check_quality(rep):
    lin = rep["linearity"]
    assert abs(lin["bulk_modulus"]) < 1e-3 and abs(lin["shear_modulus"]) < 1e-3, lin
    q = rep["quench"]
    noise = max(q["stress_noise"]["base"], q["stress_noise"]["probes"])
    K = rep["bulk_modulus"]["strain_probe"]
    assert noise < abs(K) * rep["strain"] / 100, q          # the quench criterion of the method
    assert not q["unconverged"]
    # the central difference is what the probes' stresses say (recomputed here); a tilt
    # adds the pre-stress's rotation W σ₀ − σ₀ W, at most the deviatoric part of σ₀
    C = np.asarray(rep["stiffness_tensor"]["strain_probe"])
    s0 = np.asarray(rep["quench"]["base_stress"])
    spin = max(np.abs(s0[3:]).max(), np.ptp(s0[:3]) / 2) * 1.0001 + 1e-12
    rows = rep["probes"]
    for b, comp in enumerate(VOIGT):
        plus, minus = rows[f"{comp}+"], rows[f"{comp}-"]
        assert plus["strain"] == pytest.approx(rep["strain"], rel=1e-6)
        assert minus["strain"] == pytest.approx(-rep["strain"], rel=1e-6)
        col = (np.asarray(plus["stress"]) - np.asarray(minus["stress"])) / (plus["strain"] - minus["strain"])
        assert np.abs(col - C[:, b]).max() <= (spin if b >= 3 else 1e-12 * np.abs(C).max())


# ------------------------------------------------------------------------ fast
def test_small_frictionless_probes(small):
    d, rep, frame, cont, work = small
    figures = _check_routes(rep, frame, cont, mu=0.0)
    _check_quality(rep)
    # frictionless: the affine tensor of the probes is that of Hookean central forces
    C_ref = _affine_central(frame, cont)
    C_aff = _probe_figures(rep)["C_affine"]
    assert np.abs(C_aff - C_ref).max() < 1e-6 * np.abs(C_ref).max()
    # the quenched base keeps the run's pressure (fixed cell, the jammed state hardly moves)
    summary = json.loads((d / "summary.json").read_text())
    assert rep["pressure"] == pytest.approx(summary["pressure"], rel=1e-3)
    # the stress of compute pressure is the stress of the dumped contacts
    assert rep["stress_check"]["base"] < 1e-10
    json.dumps(rep, allow_nan=False)
    print("N=100 mu=0", figures)


def test_input_errors(small, tmp_path):
    d = small[0]
    with pytest.raises(InputError, match="not a run directory"):
        locate(tmp_path)
    broken = tmp_path / "nofinal"
    shutil.copytree(d, broken)
    (broken / "final" / "contacts.dump").unlink()
    with pytest.raises(InputError, match="no final state"):
        strain_probes(broken)
    nostate = tmp_path / "nostate"
    shutil.copytree(d, nostate)
    for p in nostate.glob("stages/*/state.restart"):
        p.unlink()
    with pytest.raises(InputError, match="restart"):
        strain_probes(nostate)
    with pytest.raises(ParameterError):
        strain_probes(d, strain=0.5)
    with pytest.raises(ParameterError):
        strain_probes(d, strain=-1e-6)
    # a contact dump without forces
    text = (d / "final" / "contacts.dump").read_text().splitlines()
    out = []
    for line in text:
        if line.startswith("ITEM: ENTRIES"):
            out.append("ITEM: ENTRIES c_jam_plocal[1] c_jam_plocal[2]")
        elif len(line.split()) == 8:
            out.append(" ".join(line.split()[:2]))
        else:
            out.append(line)
    (tmp_path / "bare.dump").write_text("\n".join(out) + "\n")
    with pytest.raises(InputError, match="no forces"):
        dumps_moduli(d / "final" / "atoms.dump", tmp_path / "bare.dump", mu=0.0)


# ------------------------------------------------------------------------ N = 300
@pytest.mark.slow
def test_frictionless_n300(frictionless):
    d, rep, frame, cont, work = frictionless
    figures = _check_routes(rep, frame, cont, mu=0.0)
    _check_quality(rep)
    C_ref = _affine_central(frame, cont)
    assert np.abs(_probe_figures(rep)["C_affine"] - C_ref).max() < 1e-6 * np.abs(C_ref).max()
    assert rep["timings"]["total_seconds"] < 300
    print("N=300 mu=0", figures)


@pytest.mark.slow
def test_frictional_n300(frictional):
    d, rep, frame, cont, work = frictional
    figures = _check_routes(rep, frame, cont, mu=0.2)
    _check_quality(rep)
    assert rep["sliding_contacts"]["base_at_cap"] == 0
    # friction stiffens shear: the affine shear modulus is above the normal-force one
    p = _probe_figures(rep)
    K_n, G_n = _kg(_affine_central(frame, cont))
    assert p["G_affine"] > 1.5 * G_n
    # an isotropic strain moves no contact tangentially: the affine K is the normal forces' one
    assert p["K_affine"] == pytest.approx(K_n, rel=1e-3)
    assert rep["timings"]["total_seconds"] < 300
    print("N=300 mu=0.2", figures)


def _ratios(work, directory):
    """|F_t| / (μ F_n) by contact id pair, read from a probe's dumps."""
    frame, cont = next(iter_frames(work / directory / "atoms.dump", work / directory / "contacts.dump"))
    ids = frame.ids
    fn = np.asarray(cont.fn)
    ft = np.linalg.norm(np.asarray(cont.ft), axis=1)
    return {(min(ids[a], ids[b]), max(ids[a], ids[b])): ft[k] / (0.2 * fn[k])
            for k, (a, b) in enumerate(zip(cont.i, cont.j)) if fn[k] > 0}


@pytest.mark.slow
def test_sliding_contacts_reported(frictional, lmp, tmp_path):
    """At ε = 1e-3 contacts of the μ = 0.2 packing reach the Coulomb cap; the report
    counts them as a recount from the dumps does."""
    d = frictional[0]
    res = strain_probes(d, strain=1e-3, workdir=tmp_path, lmp=lmp)
    assert res["sliding"]["any"]
    base = _ratios(tmp_path, "base")
    for label, directory in (("xx+", "probe-xxp"), ("yz-", "probe-yzm")):
        after = _ratios(tmp_path, directory)
        reached = sum(1 for k, v in after.items() if v >= 0.99 and base.get(k, 0.0) < 0.99)
        assert res["sliding"]["probes"][label]["reached_cap"] == reached
        assert res["sliding"]["probes"][label]["made"] == len(set(after) - set(base))
    assert res["sliding"]["reached_cap"] > 0
