"""jamanalysis.moduli against independent references:

* the stiffness matrix against finite differences of the forces and torques of a
  quasi-static step of LAMMPS's ``pair gran/hooke/history`` law, written here contact by
  contact (history incremented by the relative tangential displacement at the contact
  point, projected on the new tangent plane, Coulomb cap with the history rescaled), and
  of the reference engine's kernel of the same law;
* the affine stiffness tensor against finite differences of the stress of an affinely
  strained packing, and the relaxed one against a dense route built only from those
  finite differences (Jacobians of forces and stress, a least-squares solve);
* lattices with closed-form moduli (fcc frictionless and frictional, simple cubic
  frictional), derived in the docstrings below;
* energy-minimised frictionless jammed packings: G/K falls as Z approaches 6 (O'Hern et
  al. 2003), relaxed moduli below the affine ones, zero modes 3 + 3 × rattlers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from dumpgen import fcc
from jamanalysis import moduli as jm
from jamanalysis.box import Box
from jamanalysis.contacts import Contacts, contacts_from_positions
from jamanalysis.errors import InputError, ParameterError
from jamanalysis.frame import Frame

try:  # dense LAPACK on a loaded machine: threads that spin cost far more than they give
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    if threadpool_limits is None:
        yield
        return
    with threadpool_limits(1):
        yield


VOIGT_TENSORS = []
for a, b in ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)):
    e = np.zeros((3, 3))
    e[a, b] = e[b, a] = 1.0 if a == b else 0.5  # engineering shear strain 1
    VOIGT_TENSORS.append(e)


# ----------------------------------------------------------------------------- the law
class Law:
    """One quasi-static step of LAMMPS's gran/hooke/history law (dampflag 1, at rest) for a
    fixed list of contacts, written out as PairGranHookeHistory::compute does it.

    The state: reference separations r0 (minimum images, r_i − r_j), radii, the history
    ξ0 (tangent to r0). A step: displacements du, rotations dth (the velocities times
    dt) and an optional displacement gradient ``grad`` of the cell (positions and images
    follow it). ``affine_history``: the affine displacement reaches the history (the
    particles move with velocities) or not (a ``change_box remap`` jump).
    """

    def __init__(self, n, i, j, r0, rad, xi0, volume, kn=1.0, kt=1.0, mu=0.0):
        self.n, self.i, self.j, self.r0, self.rad = n, i, j, r0, rad
        self.xi0, self.volume, self.kn, self.kt, self.mu = xi0, volume, kn, kt, mu

    def step(self, du=None, dth=None, grad=None, affine_history=True, model="lammps"):
        n, i, j = self.n, self.i, self.j
        du = np.zeros((n, 3)) if du is None else du
        dth = np.zeros((n, 3)) if dth is None else dth
        g = np.zeros((3, 3)) if grad is None else grad
        aff = self.r0 @ g.T
        rel = du[i] - du[j]
        r = self.r0 + aff + rel
        if affine_history:
            rel = rel + aff
        d = np.linalg.norm(r, axis=1)
        nv = r / d[:, None]
        ri, rj = self.rad[i], self.rad[j]
        fn = self.kn * (ri + rj - d)
        # relative tangential velocity (times dt) at the contact point
        vt = rel - nv * np.sum(rel * nv, axis=1)[:, None]
        wr = ri[:, None] * dth[i] + rj[:, None] * dth[j]
        vtr = vt - np.cross(wr, nv)
        if model == "fixed-direction":   # the textbook sliding contact: μ F_n along a fixed slip
            t0 = -self.xi0 / np.linalg.norm(self.xi0, axis=1)[:, None]
            t = t0 - nv * np.sum(t0 * nv, axis=1)[:, None]
            fs = self.mu * fn[:, None] * t / np.linalg.norm(t, axis=1)[:, None]
            capped = np.ones(len(i), dtype=bool)
        else:
            sh = self.xi0 + vtr
            sh = sh - nv * (np.sum(sh * nv, axis=1) / 1.0)[:, None]  # rsht = sh·del / rsq
            fs = -self.kt * sh
            fsm = np.linalg.norm(fs, axis=1)
            cap = self.mu * fn
            capped = fsm > cap
            fs[capped] *= (cap[capped] / fsm[capped])[:, None]
        f = fn[:, None] * nv + fs
        tor = np.cross(nv, fs)
        G = np.zeros((n, 6))
        np.add.at(G[:, :3], i, f)
        np.add.at(G[:, :3], j, -f)
        np.add.at(G[:, 3:], i, -ri[:, None] * tor)
        np.add.at(G[:, 3:], j, -rj[:, None] * tor)
        vol = self.volume * np.linalg.det(np.eye(3) + g)
        S = np.einsum("ma,mb->ab", r, f) / vol
        return G, S, capped


def frame_and_contacts(x, rad, L, ft=None, kn=1.0):
    """A Frame in a cubic periodic cell and its contacts, with forces k_n δ and ``ft``."""
    fr = Frame(0, Box(np.diag([L, L, L])), np.arange(len(x)) + 1, np.asarray(x, float), np.asarray(rad, float))
    c = contacts_from_positions(fr)
    d = c.distance
    fn = kn * (rad[c.i] + rad[c.j] - d)
    return fr, Contacts(c.i, c.j, c.rij, fn, np.zeros((c.n, 3)) if ft is None else ft(c, fn), extra_images=0)


def law_of(fr, c, kn=1.0, kt=1.0, mu=0.0):
    xi0 = -c.ft / kt if kt > 0 else np.zeros((c.n, 3))
    return Law(fr.n, c.i, c.j, c.rij, fr.radii, xi0, fr.box.volume, kn, kt, mu)


def random_tangential(seed, mu, lo=0.0, hi=0.8):
    """F_t tangent to each contact with |F_t| uniform in [lo, hi] μ F_n."""
    def make(c, fn):
        rng = np.random.default_rng(seed)
        nv = c.rij / c.distance[:, None]
        t = rng.normal(size=(c.n, 3))
        t -= nv * np.sum(t * nv, axis=1)[:, None]
        t /= np.linalg.norm(t, axis=1)[:, None]
        return t * (rng.uniform(lo, hi, c.n) * mu * fn)[:, None]
    return make


# ----------------------------------------------------------------------------- packings
def _energy(xflat, rad, L, kn=1.0):
    x = xflat.reshape(-1, 3) % L
    p = cKDTree(x, boxsize=L).query_pairs(2 * rad.max(), output_type="ndarray")
    r = x[p[:, 0]] - x[p[:, 1]]
    r -= L * np.round(r / L)
    d = np.sqrt(np.sum(r * r, axis=1))
    delta = rad[p[:, 0]] + rad[p[:, 1]] - d
    m = delta > 0
    p, r, d, delta = p[m], r[m], d[m], delta[m]
    f = (kn * delta / d)[:, None] * r
    g = np.zeros_like(x)
    np.add.at(g, p[:, 0], -f)
    np.add.at(g, p[:, 1], f)
    return 0.5 * kn * np.sum(delta ** 2), g.ravel()


def jammed(n, phis, seed):
    """Frictionless harmonic packings (bidisperse, radii 0.5 and 0.7, 1:1) at the volume
    fractions ``phis``, in that order, each energy-minimised (L-BFGS) from the previous
    one scaled to the new cell: [(x, rad, L), ...]."""
    rng = np.random.default_rng(seed)
    rad = np.where(np.arange(n) < n // 2, 0.5, 0.7)
    vol = np.sum(4.0 / 3.0 * np.pi * rad ** 3)
    s = rng.uniform(0, 1, (n, 3))
    out = []
    for phi in phis:
        L = (vol / phi) ** (1.0 / 3.0)
        res = minimize(_energy, (s * L).ravel(), args=(rad, L), jac=True, method="L-BFGS-B",
                       options=dict(maxiter=20000, maxcor=30, ftol=1e-300, gtol=1e-13))
        x = res.x.reshape(-1, 3) % L
        s = x / L
        out.append((x, rad, L))
    return out


@pytest.fixture(scope="module")
def dense_packing():
    """N = 60 at φ = 0.72 (well above jamming): small enough for dense finite differences."""
    return jammed(60, [0.72], seed=3)[0]


# ----------------------------------------------------------------------------- finite differences
def dofs_vector(q, f):
    """(N, 6) displacements/rotations from a flat vector of f dofs per particle."""
    q = q.reshape(-1, f)
    out = np.zeros((q.shape[0], 6))
    out[:, :f] = q
    return out


def fd_direction(law, dq, h, f, **kw):
    """Central difference of the generalised forces along dq: (G(h dq) − G(−h dq)) / 2h."""
    a = dofs_vector(dq, f)
    gp = law.step(h * a[:, :3], h * a[:, 3:], **kw)[0][:, :f].ravel()
    gm = law.step(-h * a[:, :3], -h * a[:, 3:], **kw)[0][:, :f].ravel()
    return (gp - gm) / (2 * h)


def rel_err(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ----------------------------------------------------------------------------- Hessian vs FD
@pytest.mark.parametrize("mu, kt", [(0.0, 0.0), (0.5, 0.8)])
def test_hessian_matches_finite_differences(dense_packing, mu, kt):
    x, rad, L = dense_packing
    fr, c = frame_and_contacts(x, rad, L, random_tangential(1, mu) if mu else None)
    st = jm.stiffness_matrix(fr, c, kn=1.0, kt=kt, mu=mu, rattler=np.zeros(fr.n, bool))
    f = st.dof
    assert f == (6 if mu else 3)
    assert st.symmetric == (mu == 0)
    assert not st.sliding.any()
    law = law_of(fr, c, kt=kt, mu=mu)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(3):
        dq = rng.normal(size=f * fr.n)
        fd = fd_direction(law, dq, 1e-6, f)
        worst = max(worst, rel_err(-(st.matrix @ dq), fd))
    assert worst < 1e-8
    if mu == 0:  # frictionless: the Hessian of k_n δ² / 2, symmetric
        assert abs(st.matrix - st.matrix.T).max() == 0


def test_hessian_matches_the_reference_engine(dense_packing):
    """The same check against the reference engine's Numba kernel of the law (the one
    checked against LAMMPS): positions displaced by du, velocities du/dt and angular
    velocities dθ/dt, forces and torques recomputed with the history update. The engine
    finds new contacts by itself, so the step stays below the smallest gap."""
    pytest.importorskip("numba")
    from jamanalysis.backends.reference.engine import Engine

    x, rad, L = dense_packing
    mu, kt, dt = 0.5, 0.8, 0.02
    fr, c = frame_and_contacts(x, rad, L, random_tangential(1, mu))
    st = jm.stiffness_matrix(fr, c, kn=1.0, kt=kt, mu=mu, rattler=np.zeros(fr.n, bool))
    pairs = cKDTree(fr.positions % L, boxsize=L).query_pairs(2 * rad.max(), output_type="ndarray")
    r = fr.positions[pairs[:, 0]] - fr.positions[pairs[:, 1]]
    r -= L * np.round(r / L)
    gap = np.linalg.norm(r, axis=1) - rad[pairs[:, 0]] - rad[pairs[:, 1]]
    h = 3e-8
    assert np.min(gap[gap > 0]) > 20 * h

    def forces(du, dth):
        e = Engine(tag=fr.ids, x=fr.positions, v=np.zeros((fr.n, 3)), om=np.zeros((fr.n, 3)), radius=fr.radii,
                   mass=fr.masses_or_default(), box=np.array([0, 0, 0, L, L, L, 0, 0, 0.0]), triclinic=False,
                   mu=mu, kn=1.0, kt=kt, gamman=0.0, gammat=0.0, dt=dt,
                   history=(fr.ids[c.i], fr.ids[c.j], -c.ft / kt), threads=1)
        e.setup()
        assert np.array_equal(e.tag, fr.ids)   # no spatial sort in a cell this small
        e.pk[:, 0:3] += du
        e.pk[:, 4:7] = du / dt
        e.pk[:, 8:11] = dth / dt
        e.compute_forces(True)
        return e.ft.copy()

    rng = np.random.default_rng(7)
    for _ in range(2):
        dq = rng.normal(size=6 * fr.n)
        a = dq.reshape(-1, 6)
        fd = (forces(h * a[:, :3], h * a[:, 3:]) - forces(-h * a[:, :3], -h * a[:, 3:])).ravel() / (2 * h)
        assert rel_err(-(st.matrix @ dq), fd) < 1e-7


def test_pre_stress_terms_are_needed(dense_packing):
    """The finite differences see the tangential pre-stress terms (the history projected on
    the turning tangent plane, the turning lever arm of the torques): a matrix built from
    the same contacts with F_t = 0, which leaves exactly those out, misses by their size
    (2e-3 of H dq here, against 1e-11 with them)."""
    x, rad, L = dense_packing
    fr, c = frame_and_contacts(x, rad, L, random_tangential(1, 0.5))
    st = jm.stiffness_matrix(fr, c, kn=1.0, kt=0.8, mu=0.5, rattler=np.zeros(fr.n, bool))
    law = law_of(fr, c, kt=0.8, mu=0.5)
    dq = np.random.default_rng(2).normal(size=6 * fr.n)
    fd = fd_direction(law, dq, 1e-6, 6)
    # a second matrix with the tangential pre-stress dropped: F_t = 0 in the contacts
    c0 = Contacts(c.i, c.j, c.rij, c.fn, np.zeros_like(c.ft), extra_images=0)
    st0 = jm.stiffness_matrix(fr, c0, kn=1.0, kt=0.8, mu=0.5, rattler=np.zeros(fr.n, bool))
    full, without = rel_err(-(st.matrix @ dq), fd), rel_err(-(st0.matrix @ dq), fd)
    assert full < 1e-8 and without > 1e-3


def two_spheres(seed, mobilization):
    """Two spheres (radii 0.45, 0.6) overlapping by 0.03 along a random direction, with a
    tangential force of |F_t| = mobilization × μ F_n in a random tangent direction."""
    rng = np.random.default_rng(seed)
    rad = np.array([0.45, 0.6])
    nv = rng.normal(size=3)
    nv /= np.linalg.norm(nv)
    d = rad.sum() - 0.03
    x = np.array([[5.0, 5.0, 5.0], [5.0, 5.0, 5.0]])
    x[0] += 0.5 * d * nv
    x[1] -= 0.5 * d * nv
    L = 10.0
    return frame_and_contacts(x, rad, L, random_tangential(seed + 1, 0.4, mobilization, mobilization))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sliding_contact_both_branches(seed):
    """A contact at the Coulomb cap: along a displacement that loads it further, LAMMPS's
    capped force follows the ``slip`` linearisation; along the opposite one the contact
    sticks and follows ``stick``. One-sided differences, second order."""
    fr, c = two_spheres(seed, 1.0)
    law = law_of(fr, c, kt=0.9, mu=0.4)
    slip = jm.stiffness_matrix(fr, c, kn=1.0, kt=0.9, mu=0.4, rattler=np.zeros(2, bool))
    stick = jm.stiffness_matrix(fr, c, kn=1.0, kt=0.9, mu=0.4, rattler=np.zeros(2, bool), sliding="stick")
    assert slip.sliding.all() and stick.sliding.all()
    rng = np.random.default_rng(seed + 10)
    h = 1e-6
    g0 = law.step()[0].ravel()
    for _ in range(3):
        dq0 = rng.normal(size=12)
        seen = set()
        for dq in (dq0, -dq0):   # the loading indicator is linear in dq: one of the two loads
            a = dofs_vector(dq, 6)
            g1, _, cap1 = law.step(h / 2 * a[:, :3], h / 2 * a[:, 3:])
            g2, _, cap2 = law.step(h * a[:, :3], h * a[:, 3:])
            assert cap1[0] == cap2[0]
            fd = (-3 * g0 + 4 * g1.ravel() - g2.ravel()) / h
            model, other = (slip, stick) if cap2[0] else (stick, slip)
            seen.add(bool(cap2[0]))
            assert rel_err(-(model.matrix @ dq), fd) < 1e-7
            assert rel_err(-(other.matrix @ dq), fd) > 1e-3
        assert seen == {True, False}


def test_free_sliding_model():
    """``free``: a force μ F_n along a slip direction that only turns with the tangent
    plane (no tangential stiffness), against the law written that way."""
    fr, c = two_spheres(4, 1.0)
    law = law_of(fr, c, kt=0.9, mu=0.4)
    free = jm.stiffness_matrix(fr, c, kn=1.0, kt=0.9, mu=0.4, rattler=np.zeros(2, bool), sliding="free")
    rng = np.random.default_rng(5)
    for _ in range(3):
        dq = rng.normal(size=12)
        fd = fd_direction(law, dq, 1e-6, 6, model="fixed-direction")
        assert rel_err(-(free.matrix @ dq), fd) < 1e-7


# ----------------------------------------------------------------------------- strains vs FD
def fd_strain_stress(law, h=1e-6, **kw):
    """C_aff = −∂S_sym/∂ε (6 × 6 Voigt) and B = ∂G/∂ε of the affine step, central
    differences."""
    C = np.zeros((6, 6))
    B = np.zeros((law.n * 6, 6))
    for k, e in enumerate(VOIGT_TENSORS):
        gp, sp, _ = law.step(grad=h * e, **kw)
        gm, sm, _ = law.step(grad=-h * e, **kw)
        ds = (sp - sm) / (2 * h)
        ds = 0.5 * (ds + ds.T)
        C[:, k] = -np.array([ds[0, 0], ds[1, 1], ds[2, 2], ds[1, 2], ds[0, 2], ds[0, 1]])
        B[:, k] = ((gp - gm) / (2 * h)).ravel()
    return C, B


def dense_relaxed(law, f, h=1e-6, **kw):
    """The relaxed tensor from finite differences only: H = −∂G/∂q, B = ∂G/∂ε and
    ∂S/∂q by central differences of the law, q = H⁺ B (least squares), C = C_aff −
    sym(∂S/∂q q)."""
    n = law.n
    C_aff, B = fd_strain_stress(law, h, **kw)
    B = B.reshape(n, 6, 6)[:, :f].reshape(n * f, 6)
    H = np.zeros((n * f, n * f))
    dS = np.zeros((6, n * f))
    for k in range(n * f):
        e = np.zeros(n * f)
        e[k] = 1.0
        a = dofs_vector(e, f)
        gp, sp, _ = law.step(h * a[:, :3], h * a[:, 3:], **kw)
        gm, sm, _ = law.step(-h * a[:, :3], -h * a[:, 3:], **kw)
        H[:, k] = -((gp - gm)[:, :f].ravel()) / (2 * h)
        ds = (sp - sm) / (2 * h)
        ds = 0.5 * (ds + ds.T)
        dS[:, k] = [ds[0, 0], ds[1, 1], ds[2, 2], ds[1, 2], ds[0, 2], ds[0, 1]]
    q = np.linalg.lstsq(H, B, rcond=1e-7)[0]
    return C_aff, C_aff - dS @ q


@pytest.mark.parametrize("mu, kt, affine_history", [(0.0, 0.0, True), (0.5, 0.8, True), (0.5, 0.8, False)])
def test_affine_and_relaxed_tensors_match_finite_differences(dense_packing, mu, kt, affine_history):
    x, rad, L = dense_packing
    fr, c = frame_and_contacts(x, rad, L, random_tangential(1, mu) if mu else None)
    res = jm.moduli(fr, c, kn=1.0, kt=kt, mu=mu, rattler=np.zeros(fr.n, bool), affine_history=affine_history)
    law = law_of(fr, c, kt=kt, mu=mu)
    C_aff, C_rel = dense_relaxed(law, res["dof"], affine_history=affine_history)
    scale = np.abs(C_aff).max()
    assert np.abs(res["C_affine"] - C_aff).max() < 1e-9 * scale
    assert np.abs(res["C"] - C_rel).max() < 1e-8 * scale
    assert res["solver"] == "splu" and res["residual"] < 1e-12
    # the non-affine relaxation matters here (so this compares something)
    assert res["G"] < 0.95 * res["G_affine"]


# ----------------------------------------------------------------------------- lattices
def lattice_frame(kind, ncell, overlap):
    """fcc (nearest-neighbour distance 1) or simple cubic (edge 1) in a periodic cube,
    spheres of diameter 1 + overlap."""
    if kind == "fcc":
        a = math.sqrt(2.0)
        x = fcc(ncell, a)
    else:
        a = 1.0
        g = np.arange(ncell)
        x = np.array(np.meshgrid(g, g, g, indexing="ij"), float).reshape(3, -1).T
    L = ncell * a
    rad = np.full(len(x), 0.5 * (1.0 + overlap))
    return frame_and_contacts(x + 0.13, rad, L) + (a,)


@pytest.mark.parametrize("kt, mu", [(0.0, 0.0), (0.7, 0.5)])
def test_fcc_closed_form(kt, mu):
    """fcc, nearest neighbours at d = a/√2, F = k_n δ, F_t = 0, number density ρ = 4/a³.

    Per particle six contacts; over the twelve directions n: Σ n_a n_b = 4 δ_ab,
    Σ n_x⁴ = 2, Σ n_x² n_y² = 1. A contact under a strain ε changes its force by
    δf = −[k_n nnᵀ + (k_t − F/d)(I − nnᵀ)] ε r (no spin: every site is a centre of
    symmetry and mirror planes cancel the torques, so the affine forces and torques
    vanish and relaxed = affine), and V δS = −V S tr ε + Σ (ε r ⊗ f + r ⊗ δf). Summing:

        K = (2ρ/3)(k_n d² + 2 F d)            (= −V dP/dV with P = 2 ρ F d)
        C44 = ρ[(k_n + k_t) d² − 3 F d] / 2
        (C11 − C12)/2 = ρ[(k_n + 3 k_t) d² − 7 F d] / 4
        G = (2 (C11 − C12)/2 + 3 C44)/5 = ρ(2 k_n d² + 3 k_t d² − 8 F d)/5,

    which at F = 0 is the isotropic (Voigt) average N_c d² (2 k_n + 3 k_t) / (30 V).
    """
    kn = 1.0
    overlap = 0.01
    fr, c, a = lattice_frame("fcc", 3, overlap)
    res = jm.moduli(fr, c, kn=kn, kt=kt, mu=mu)
    d, F, rho = 1.0, kn * overlap, 4.0 / a ** 3
    K = 2 * rho / 3 * (kn * d ** 2 + 2 * F * d)
    c44 = rho * ((kn + kt) * d ** 2 - 3 * F * d) / 2
    ctet = rho * ((kn + 3 * kt) * d ** 2 - 7 * F * d) / 4
    G = rho * (2 * kn * d ** 2 + 3 * kt * d ** 2 - 8 * F * d) / 5
    assert_allclose([res["K"], res["K_affine"], res["G"], res["G_affine"]], [K, K, G, G], rtol=1e-12)
    assert_allclose(res["G_deviatoric"], [ctet, ctet, c44, c44, c44], rtol=1e-12)
    assert_allclose(res["C"][3:, 3:], c44 * np.eye(3), atol=1e-12)
    assert res["pressure"] == pytest.approx(2 * rho * F * d, rel=1e-12)
    # K against the thermodynamic derivative of the closed-form P(V): P = 2ρFd = 4√2 k_n (D − d)/a²
    D = 1.0 + overlap

    def P(scale):
        aa = a * scale
        return 4 * math.sqrt(2.0) * kn * (D - aa / math.sqrt(2.0)) / aa ** 2

    h = 1e-6
    assert res["K"] == pytest.approx(-(P(1 + h) - P(1 - h)) / (2 * h) / 3, rel=1e-8)
    assert res["zero_modes"] == 3 and res["floppy_modes"] == 0 and res["n_rattlers"] == 0
    assert res["Z"] == 12.0


def test_simple_cubic_frictional_closed_form():
    """Simple cubic (edge d = a = 1, ρ = 1/a³, three contacts per particle along the axes)
    with friction: stable only through the tangential springs. As for fcc,

        K = (ρ/3)(k_n d² + 2 F d),  C44 = ρ(k_t d² − 2 F d)/2,  (C11 − C12)/2 = ρ(k_n d² − F d)/2,
        G = ρ(k_n d² + 1.5 k_t d² − 4 F d)/5,

    relaxed = affine. The lattice has zero modes beyond the translations (the particles of
    a plane counter-rotating like gears about its normal): the solve goes through the
    pseudo-inverse."""
    kn, kt, overlap = 1.0, 0.6, 0.02
    fr, c, a = lattice_frame("sc", 4, overlap)
    res = jm.moduli(fr, c, kn=kn, kt=kt, mu=0.3)
    d, F, rho = 1.0, kn * overlap, 1.0
    K = rho / 3 * (kn * d ** 2 + 2 * F * d)
    c44 = rho * (kt * d ** 2 - 2 * F * d) / 2
    ctet = rho * (kn * d ** 2 - F * d) / 2
    G = rho * (kn * d ** 2 + 1.5 * kt * d ** 2 - 4 * F * d) / 5
    assert_allclose([res["K"], res["K_affine"], res["G"], res["G_affine"]], [K, K, G, G], rtol=1e-10)
    assert_allclose(res["G_deviatoric"], [ctet, ctet, c44, c44, c44], rtol=1e-10)
    assert res["floppy_modes"] > 0 and res["solver"] == "pinv"


# ----------------------------------------------------------------------------- jammed packings
@pytest.fixture(scope="module")
def decompressed():
    """One N = 150 packing at decreasing φ toward jamming (φ_J ≈ 0.648 here)."""
    return jammed(150, [0.72, 0.67, 0.654], seed=11)


def test_jammed_frictionless_trend(decompressed):
    rows = []
    for x, rad, L in decompressed:
        fr, c = frame_and_contacts(x, rad, L)
        res = jm.moduli(fr, c, kn=1.0, kt=1.0, mu=0.0)
        assert res["dof"] == 3 and res["symmetric"]
        # relaxed below affine, both positive
        assert 0 < res["K"] < res["K_affine"] and 0 < res["G"] < res["G_affine"]
        # zero modes: the translations and three per rattler, nothing else
        assert res["zero_modes"] == 3 + 3 * res["n_rattlers"] == res["zero_modes_trivial"]
        assert res["floppy_modes"] == 0 and res["solver"] == "splu"
        rows.append((res["Z"], res["pressure"], res["G"] / res["K"], res["G_affine"] / res["K_affine"]))
    z, p, gk, gk_aff = np.array(rows).T
    assert np.all(np.diff(z) < 0) and np.all(np.diff(p) < 0)
    assert z[-1] < 6.5 < 8.0 < z[0]
    # O'Hern et al. 2003: G/K falls toward 0 as Z → 6 (about as Z − 6); the affine ratio
    # does not (it stays near the 3/5 of an affine isotropic solid): the fall is the
    # non-affine relaxation's
    assert np.all(np.diff(gk) < 0) and gk[-1] < 0.6 * gk[0]
    assert np.all(gk_aff > 0.5) and np.all(gk_aff < 0.62)
    assert np.all(gk / (z - 6.0) < 0.25)


def test_vibrational_dos_frictionless(decompressed):
    x, rad, L = decompressed[2]
    fr, c = frame_and_contacts(x, rad, L)
    res = jm.moduli(fr, c, kn=1.0, kt=0.0)
    v = jm.vibrational_dos(fr, c, kn=1.0, kt=0.0)
    assert v["symmetric"] and v["negative_modes"] == 0
    assert v["zero_modes"] == res["zero_modes"] == 3 + 3 * v["n_rattlers"]
    n_live = 3 * (fr.n - v["n_rattlers"])
    assert v["eigenvalues"].shape == (n_live,)
    # trace of D = Σ_c k_n (1/m_i + 1/m_j) (nnᵀ trace 1) − pre-stress Σ (F/d)(2)(1/m_i + 1/m_j)
    m = fr.masses_or_default()
    keep = ~res["rattler"][c.i] & ~res["rattler"][c.j]
    inv = 1 / m[c.i][keep] + 1 / m[c.j][keep]
    Fd = (c.fn / c.distance)[keep]
    assert np.sum(v["eigenvalues"]) == pytest.approx(np.sum(inv * (1.0 - 2.0 * Fd)), rel=1e-10)
    assert v["dos"].sum() * np.diff(v["bin_edges"])[0] == pytest.approx(1.0)


def test_vibrational_dos_frictional_rotations():
    """Rotations weighted by the moment of inertia (2/5) m R² of a solid sphere: the sum of
    the eigenvalues of the dynamical matrix of a simple cubic frictional lattice is its
    trace, Σ over contacts of the diagonal blocks divided by mass or inertia."""
    kn, kt, overlap = 1.0, 0.6, 0.02
    fr, c, _ = lattice_frame("sc", 3, overlap)
    v = jm.vibrational_dos(fr, c, kn=kn, kt=kt, mu=0.5)
    assert v["dof"] == 6
    m = fr.masses_or_default()[0]
    R = fr.radii[0]
    inertia = 0.4 * m * R ** 2
    d, F = 1.0, kn * overlap
    # per contact: translational trace k_n + 2 k_t − 2F/d, twice (1/m_i + 1/m_j);
    # rotational blocks k_t R² (I − nnᵀ): trace 2 k_t R² for each of the two particles
    per_contact = 2 * (kn + 2 * kt - 2 * F / d) / m + 2 * (2 * kt * R ** 2) / inertia
    assert np.sum(np.real(v["eigenvalues"])) == pytest.approx(c.n * per_contact, rel=1e-10)


# ----------------------------------------------------------------------------- rattlers, input
def test_rattler_rules(dense_packing):
    """Frictionless z < 4, frictional z < 2, iterated; the rattlers' contacts go with them."""
    # a tetrahedron (z = 3 each) and a pendant on it: all rattlers frictionless, only the
    # pendant with friction; a chain 5-6-7 frictional: the ends go, then the middle
    i = np.array([0, 0, 0, 1, 1, 2, 3, 5, 6])
    j = np.array([1, 2, 3, 2, 3, 3, 4, 6, 7])
    assert jm.mechanical_rattlers(8, i, j, frictional=False).all()
    assert np.flatnonzero(jm.mechanical_rattlers(8, i, j, frictional=True)).tolist() == [4, 5, 6, 7]
    # given rattlers: their rows and columns are empty, their contacts not in H, their f
    # dofs each zero modes
    x, rad, L = dense_packing
    fr, c = frame_and_contacts(x, rad, L, random_tangential(1, 0.5))
    mask = np.zeros(fr.n, bool)
    mask[[0, 7]] = True
    st = jm.stiffness_matrix(fr, c, kn=1.0, kt=1.0, mu=0.5, rattler=mask)
    assert np.array_equal(st.active, ~(mask[c.i] | mask[c.j]))
    H = st.matrix.toarray()
    rows = np.concatenate([np.arange(6) + 6 * k for k in (0, 7)])
    assert not H[rows].any() and not H[:, rows].any()
    res = jm.moduli(fr, c, kn=1.0, kt=1.0, mu=0.5, rattler=mask)
    alone = ~mask & (np.bincount(c.i[st.active], minlength=fr.n) + np.bincount(c.j[st.active], minlength=fr.n) == 0)
    assert res["n_rattlers"] == 2 and res["zero_modes_trivial"] == 3 + 12 + 6 * np.count_nonzero(alone)
    assert res["zero_modes"] >= res["zero_modes_trivial"]


def test_bad_parameters(dense_packing):
    x, rad, L = dense_packing
    fr, c = frame_and_contacts(x, rad, L)
    with pytest.raises(ParameterError) as e:
        jm.moduli(fr, c, kn=0.0, kt=1.0)
    assert e.value.param == "kn"
    with pytest.raises(ParameterError) as e:
        jm.moduli(fr, c, kn=2.0, kt=1.0)   # the forces were made with k_n = 1
    assert e.value.param == "kn"
    with pytest.raises(ParameterError) as e:
        jm.stiffness_matrix(fr, c, kn=1.0, kt=1.0, sliding="x")
    assert e.value.param == "sliding"
    with pytest.raises(ParameterError) as e:
        jm.stiffness_matrix(fr, c, kn=1.0, kt=1.0, slide_tol=1.0)
    assert e.value.param == "slide_tol"
    fr_t, c_t = frame_and_contacts(x, rad, L, random_tangential(1, 0.5, 0.5, 1.0))
    with pytest.raises(ParameterError) as e:   # the forces were capped with μ = 0.5
        jm.moduli(fr_t, c_t, kn=1.0, kt=1.0, mu=0.3)
    assert e.value.param == "mu"
    slab = Frame(0, Box(np.diag([L, L, L]), boundary=("pp", "pp", "fm")), fr.ids, fr.positions, fr.radii)
    with pytest.raises(InputError):
        jm.moduli(slab, c, kn=1.0, kt=1.0)


# ----------------------------------------------------------------------------- branches, solver
def at_cap_packing(dense_packing, mu=0.5):
    """The dense packing with random tangential forces, a third of them at the cap."""
    x, rad, L = dense_packing

    def ft(c, fn):
        f = random_tangential(7, mu, 0.2, 0.8)(c, fn)
        cap = np.arange(c.n) % 3 == 0
        f[cap] *= (mu * fn[cap] / np.linalg.norm(f[cap], axis=1))[:, None]
        return f

    return frame_and_contacts(x, rad, L, ft)


def test_slide_mask_selects_contacts(dense_packing):
    """``slide_mask`` linearises the contacts it names as sliding and the others at the
    cap as sticking: by default all at the cap slide, an empty mask is ``stick``, and each
    contact adds its own block (H(A) + H(B) = H(A ∪ B) + H(∅) for disjoint A, B)."""
    fr, c = at_cap_packing(dense_packing)
    kw = dict(kn=1.0, kt=0.8, mu=0.5, rattler=np.zeros(fr.n, bool))
    default = jm.stiffness_matrix(fr, c, **kw)
    cap = default.sliding
    assert 10 < cap.sum() < c.n
    H = lambda mask: jm.stiffness_matrix(fr, c, slide_mask=mask, **kw).matrix.toarray()  # noqa: E731
    assert np.array_equal(H(cap), default.matrix.toarray())
    none = H(np.zeros(c.n, bool))
    assert np.array_equal(none, jm.stiffness_matrix(fr, c, sliding="stick", **kw).matrix.toarray())
    idx = np.flatnonzero(cap)
    a, b = np.zeros(c.n, bool), np.zeros(c.n, bool)
    a[idx[::2]], b[idx[1::2]] = True, True
    lhs, rhs = H(a) + H(b), H(a | b) + none
    assert np.abs(lhs - rhs).max() < 1e-12 * np.abs(none).max()
    assert np.abs(H(a) - none).max() > 1e-3 * np.abs(none).max()
    st = jm.stiffness_matrix(fr, c, slide_mask=a, **kw)
    assert np.array_equal(st.sliding, a) and not st.symmetric
    m = jm.moduli(fr, c, slide_mask=a, **kw)
    assert m["n_sliding"] == a.sum()
    # a contact off the cap cannot be given as sliding; the mask must be one per contact
    off = np.zeros(c.n, bool)
    off[np.flatnonzero(~cap)[0]] = True
    for bad in (off, a[:-1], a.astype(int)):
        with pytest.raises(ParameterError) as e:
            jm.stiffness_matrix(fr, c, slide_mask=bad, **kw)
        assert e.value.param == "slide_mask"


@pytest.mark.parametrize("mu, kt", [(0.0, 0.0), (0.5, 0.8)])
def test_pinned_and_bordered_lu_agree(dense_packing, mu, kt):
    """The relaxed solve with one particle's translations held (the default) gives the
    tensor of the solve bordered by the translations: the stress does not depend on the
    gauge."""
    fr, c = at_cap_packing(dense_packing) if mu else frame_and_contacts(*dense_packing)
    kw = dict(kn=1.0, kt=kt, mu=mu, rattler=np.zeros(fr.n, bool), count_modes=False)
    pinned = jm.moduli(fr, c, **kw)
    bordered = jm.moduli(fr, c, _lu="bordered", **kw)
    for r in (pinned, bordered):
        assert r["solver"] == "splu" and r["residual"] < 1e-12
    scale = np.abs(bordered["C_gradient"]).max()
    assert np.abs(pinned["C_gradient"] - bordered["C_gradient"]).max() < 1e-10 * scale
    assert pinned["G"] < 0.95 * pinned["G_affine"]
    with pytest.raises(ParameterError) as e:
        jm.moduli(fr, c, _lu="dense", **kw)
    assert e.value.param == "_lu"
