"""Elastic moduli and vibrational modes of a packing from the stiffness matrix (Hessian)
of its contact network, in the contact law of LAMMPS's ``pair gran/hooke/history``
(docs/moduli.md has the derivations and the checks).

The law, for a contact between particles i and j, r = x_i − x_j (minimum image), d = |r|,
n = r / d, δ = R_i + R_j − d > 0:

* normal force on i, F_n n with F_n = k_n δ (the elastic part: at rest there is no damping);
* tangential force on i, F_t = −k_t ξ, ξ the tangential history. A quasi-static step
  (displacements u, rotations θ) updates it as LAMMPS does: ξ' = P'(ξ + P'(u_i − u_j)
  − (R_i θ_i + R_j θ_j) × n'), P' = I − n'n'ᵀ the projection on the new tangent plane;
  capped at |F_t| ≤ μ F_n with the history rescaled (Coulomb);
* torques −R_i n × F_t on i and −R_j n × F_t on j.

Linearising that step about the given state gives the stiffness matrix H (dG = −H dq for
the generalised forces G and displacements q: translations, and rotations when the
particles rotate), pre-stress (geometric) terms included: −(F_n/d)(I − nnᵀ) of the normal
force, −n F_tᵀ/d of the tangential force (the history projected on the turning tangent
plane) and, in the torques, R F_t × (I − nnᵀ)/d (the turning lever arm). The last two,
like the sliding contacts, make H non-symmetric: LAMMPS's tangential law is not derived
from an energy. No term is neglected.

Contacts at the Coulomb cap (|F_t| ≥ (1 − ``slide_tol``) μ F_n) slide. In LAMMPS a sliding
contact keeps F_t = −μ F_n ξ̂ along its trial history ξ̂: the magnitude follows F_n (μ k_n)
and the direction turns with the tangential displacement perpendicular to ξ̂, a stiffness
k_t across the slip (``sliding="slip"``, the default: the linearisation of LAMMPS's law for
a contact that goes on sliding). ``"free"``: no tangential stiffness at all, a force μ F_n
along a slip direction that only follows the tangent plane (the textbook sliding contact);
``"stick"``: the contacts at the cap stick (the branch of a contact whose load reverses).

Rattlers (particles with no stiffness) are removed by iterating z < 4 = d + 1 for
frictionless packings and z < 2 for frictional ones; their contacts go with them. The
zero modes that remain are counted from the spectrum of H.

The relaxed (non-affine) response to a strain ε solves H q = Ξ ε, Ξ = ∂G/∂ε, and adds the
stress of q: C = C_aff + (∂σ/∂q) H⁻¹ Ξ (for an energy, C_aff − Ξᵀ H⁺ Ξ / V). It is solved
with scipy: the three global translations are H's exact right and left null vectors, so
one particle's translations are held fixed (its three rows and columns deleted) and the
rest is factorised by sparse LU (SuperLU, which does not need H symmetric, in its
symmetric mode: H is structurally symmetric), then the mean translation is removed; when
H has further zero modes, or the factorisation fails or leaves a backward error above
1e-9, the minimum-norm least-squares solution (a dense pseudo-inverse with the zero modes
left out, or LSMR for large systems).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .analysis import remove_rattlers
from .contacts import Contacts
from .errors import InputError, ParameterError
from .frame import Frame

__all__ = ["Stiffness", "stiffness_matrix", "moduli", "vibrational_dos", "VOIGT", "SLIDING_MODELS",
           "FRICTIONLESS_MIN_CONTACTS", "FRICTIONAL_MIN_CONTACTS", "ZERO_TOL", "DENSE_DOF_LIMIT",
           "mechanical_rattlers"]

#: Order of the Voigt components of stresses and strains (shear strains engineering, 2 ε_ab).
VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")
#: Treatments of the contacts at the Coulomb cap (module docstring).
SLIDING_MODELS = ("slip", "free", "stick")
#: Rattler rule of frictionless packings: z < d + 1.
FRICTIONLESS_MIN_CONTACTS = 4
#: Rattler rule of frictional packings: z < 2.
FRICTIONAL_MIN_CONTACTS = 2
#: A mode is a zero mode when its singular value (eigenvalue, for a symmetric H) is below
#: this fraction of the largest one.
ZERO_TOL = 1e-10
#: Largest number of degrees of freedom for which the zero modes are counted by default and
#: the dense pseudo-inverse is used (a dense SVD of 4000 × 4000 takes some tens of seconds).
DENSE_DOF_LIMIT = 4000

_VOIGT_INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
_DEVIATORIC = (  # five orthonormal deviatoric strains, as engineering Voigt vectors
    np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0]) / math.sqrt(2.0),
    np.array([1.0, 1.0, -2.0, 0.0, 0.0, 0.0]) / math.sqrt(6.0),
    np.array([0.0, 0.0, 0.0, math.sqrt(2.0), 0.0, 0.0]),
    np.array([0.0, 0.0, 0.0, 0.0, math.sqrt(2.0), 0.0]),
    np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.sqrt(2.0)]),
)


# ----------------------------------------------------------------------------- small pieces
def _cross(v: np.ndarray) -> np.ndarray:
    """(M, 3, 3) matrices [v]× with [v]× w = v × w."""
    m = np.zeros(v.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -v[..., 2], v[..., 1]
    m[..., 1, 0], m[..., 1, 2] = v[..., 2], -v[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -v[..., 1], v[..., 0]
    return m


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, :, None] * b[:, None, :]


def _voigt_to_tensor() -> np.ndarray:
    """(9, 6): the flattened strain tensor ε_ab (index 3a + b) of an engineering Voigt vector."""
    p = np.zeros((9, 6))
    for k, (a, b) in enumerate(_VOIGT_INDEX):
        w = 1.0 if a == b else 0.5
        p[3 * a + b, k] = w
        p[3 * b + a, k] = w
    return p


def _tensor_to_voigt() -> np.ndarray:
    """(6, 9): the Voigt components of the symmetric part of a flattened tensor."""
    p = np.zeros((6, 9))
    for k, (a, b) in enumerate(_VOIGT_INDEX):
        p[k, 3 * a + b] += 0.5
        p[k, 3 * b + a] += 0.5
    return p


def mechanical_rattlers(n: int, i: np.ndarray, j: np.ndarray, frictional: bool) -> np.ndarray:
    """(n,) bool: the mechanical rattlers, removed iteratively (the k-core of the contact
    network): z < :data:`FRICTIONAL_MIN_CONTACTS` (2) if ``frictional``, else
    z < :data:`FRICTIONLESS_MIN_CONTACTS` (4 = d + 1)."""
    k = FRICTIONAL_MIN_CONTACTS if frictional else FRICTIONLESS_MIN_CONTACTS
    return remove_rattlers(n, i, j, k)[0]


def _check(kn, kt, mu, slide_tol, sliding, rotations):
    for name, v, positive in (("kn", kn, True), ("kt", kt, False), ("mu", mu, False)):
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ParameterError(name, f"must be a number, not {v!r}") from None
        if not math.isfinite(v) or v < 0 or (positive and v == 0):
            raise ParameterError(name, f"must be a finite {'positive' if positive else 'non-negative'} "
                                       f"number, not {v!r}")
    if not (isinstance(slide_tol, (int, float)) and 0.0 <= slide_tol < 1.0):
        raise ParameterError("slide_tol", f"must be in [0, 1), not {slide_tol!r}")
    if sliding not in SLIDING_MODELS:
        raise ParameterError("sliding", f"unknown model {sliding!r} (choose from {', '.join(SLIDING_MODELS)})")
    if rotations not in (None, True, False):
        raise ParameterError("rotations", f"must be True, False or None, not {rotations!r}")


# ----------------------------------------------------------------------------- the network
@dataclass
class Stiffness:
    """The stiffness matrix of a contact network and what it was built from.

    Attributes
    ----------
    matrix
        ``scipy.sparse.csr_matrix`` (f N, f N): H, with dG = −H dq. Degrees of freedom are
        particle-major, f per particle in the frame's row order: u_x, u_y, u_z and, with
        rotations, θ_x, θ_y, θ_z (so dof f p + k). Rows and columns of rattlers are zero
        (their contacts are removed). Units: force / length (translations), force (mixed),
        force × length (rotations).
    dof
        f: 3 (translations) or 6 (translations and rotations).
    rattler
        (N,) bool: the particles removed.
    active
        (M,) bool over the given contacts: those in H (both particles non-rattlers, δ > 0).
    sliding
        (M,) bool over the given contacts: the active contacts at the Coulomb cap.
    symmetric
        Whether H is symmetric: no tangential force pre-stresses a contact and none slides
        (``sliding="stick"`` aside); it is then made exactly symmetric.
    kn, kt, mu, sliding_model, slide_tol
        The contact law used.
    """

    matrix: object
    dof: int
    rattler: np.ndarray
    active: np.ndarray
    sliding: np.ndarray
    symmetric: bool
    kn: float
    kt: float
    mu: float
    sliding_model: str
    slide_tol: float
    _net: object = field(default=None, repr=False)

    @property
    def n_rattlers(self) -> int:
        return int(np.count_nonzero(self.rattler))


@dataclass
class _Net:
    """Geometry and per-contact blocks of the active contacts."""

    n: int
    f: int
    i: np.ndarray          # (M,) particle rows
    j: np.ndarray
    r: np.ndarray          # (M, 3) r_i − r_j
    fc: np.ndarray         # (M, 3) force on i
    fc_t: np.ndarray       # (M, 3) its tangential part
    K: np.ndarray          # (M, 9, 9) or (M, 3, 3): −∂(f, τ_i, τ_j)/∂(x, θ_i, θ_j)
    KE: np.ndarray         # (M, 9, 3) or (M, 3, 3): −∂(f, τ_i, τ_j)/∂x for the affine part of x
    rattler: np.ndarray
    volume: float


def _build(frame: Frame, contacts: Contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding,
           affine_history=True, slide_mask=None):
    _check(kn, kt, mu, slide_tol, sliding, rotations)
    kn, kt, mu = float(kn), float(kt), float(mu)
    n = frame.n
    if contacts.extra_images:
        raise InputError(frame.source, f"the cell is thinner than twice the contact distance: "
                         f"{contacts.extra_images} contacts through further periodic images are not listed")
    i = np.asarray(contacts.i, dtype=np.int64)
    j = np.asarray(contacts.j, dtype=np.int64)
    m_all = i.shape[0]
    if m_all and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
        raise InputError(frame.source, "the contacts name particle rows outside the frame")
    frictional = mu > 0.0 and kt > 0.0
    f = 6 if (frictional if rotations is None else rotations) else 3
    r_all = np.asarray(contacts.rij, dtype=np.float64).reshape(-1, 3)
    d_all = np.sqrt(np.einsum("ij,ij->i", r_all, r_all))
    rad = frame.radii
    delta_all = rad[i] + rad[j] - d_all
    touching = delta_all > 0
    if contacts.fn is not None and np.count_nonzero(touching) >= 8:
        # the user's k_n must be the one that made the forces (damping aside)
        ratio = np.median(np.asarray(contacts.fn)[touching] / (kn * delta_all[touching]))
        if not 0.95 < ratio < 1.05:
            raise ParameterError("kn", f"k_n = {kn:g} does not match the contact forces "
                                       f"(median F_n / (k_n δ) = {ratio:.4g})")
    if rattler is None:
        rattler = mechanical_rattlers(n, i[touching], j[touching], frictional)
    else:
        rattler = np.asarray(rattler, dtype=bool)
        if rattler.shape != (n,):
            raise ParameterError("rattler", f"must be a boolean mask of the {n} particles")
    active = touching & ~rattler[i] & ~rattler[j]
    sel = np.flatnonzero(active)
    ii, jj, r, d = i[sel], j[sel], r_all[sel], d_all[sel]
    nvec = r / d[:, None]
    fn = kn * delta_all[sel]
    if frictional and contacts.ft is not None:
        ft = np.asarray(contacts.ft, dtype=np.float64).reshape(-1, 3)[sel]
        ft = ft - nvec * np.einsum("ij,ij->i", ft, nvec)[:, None]  # onto the tangent plane
    else:
        ft = np.zeros_like(r)
    ftm = np.sqrt(np.einsum("ij,ij->i", ft, ft))
    if frictional and contacts.fn is not None and sel.size:
        # LAMMPS caps |F_t| at μ |F_n| (F_n with its damping, as the dump has it): a μ
        # below the one that made the forces shows as contacts beyond the cap
        over = ftm > 1.001 * mu * np.abs(np.asarray(contacts.fn)[sel]) + 1e-300
        if np.count_nonzero(over) > 0.01 * sel.size:
            raise ParameterError("mu", f"μ = {mu:g} is below the friction of the contact forces: "
                                       f"{np.count_nonzero(over)} of {sel.size} contacts have |F_t| > μ |F_n|")
    slide = np.zeros(m_all, dtype=bool)
    if frictional:
        cap = mu * fn
        sl = (ftm >= (1.0 - slide_tol) * cap) & (ftm > 0)
        slide[sel] = sl
    else:
        sl = np.zeros(sel.shape[0], dtype=bool)
    if slide_mask is not None:
        mask = np.asarray(slide_mask)
        if mask.shape != (m_all,) or mask.dtype != bool:
            raise ParameterError("slide_mask", f"must be a boolean mask of the {m_all} contacts")
        off = np.count_nonzero(mask & active & ~slide)
        if off:
            raise ParameterError("slide_mask", f"{off} of the contacts marked sliding are not at the Coulomb cap "
                                               f"(|F_t| < (1 - slide_tol) mu F_n, slide_tol = {slide_tol:g})")
        slide = mask & active
        sl = slide[sel]

    eye = np.eye(3)
    nn = _outer(nvec, nvec)
    P = eye - nn
    inv_d = (1.0 / d)[:, None, None]
    Kn = kn * nn - fn[:, None, None] * inv_d * P
    m = sel.shape[0]
    Ax = np.zeros((m, 3, 3))      # δF_t = Ax x + As s, s = R_i θ_i + R_j θ_j
    As = np.zeros((m, 3, 3))
    Ax_aff = Ax                   # the same for the affine part of x, unless it skips the history
    if frictional:
        nx = _cross(nvec)
        geo = -_outer(nvec, ft) * inv_d
        stick = ~sl if sliding != "stick" else np.ones(m, dtype=bool)
        Ax[stick] = -kt * P[stick] + geo[stick]
        As[stick] = -kt * nx[stick]
        s_ = ~stick
        slip_mag = np.zeros((m, 3, 3))
        if np.any(s_):
            t = ft[s_] / ftm[s_, None]
            slip_mag[s_] = -mu * kn * _outer(t, nvec[s_])
            if sliding == "slip":
                Q = P[s_] - _outer(t, t)
                Ax[s_] = -kt * Q + geo[s_] + slip_mag[s_]
                As[s_] = -kt * np.einsum("mab,mbc->mac", Q, nx[s_])
            else:  # free
                Ax[s_] = geo[s_] + slip_mag[s_]
        if not affine_history:
            # the affine displacement moves the contact (δ, n) but adds nothing to ξ
            Ax_aff = geo + slip_mag
    fc = fn[:, None] * nvec + ft
    if f == 3:
        K = Kn - Ax
        KE = Kn - Ax_aff
    else:
        Ri, Rj = rad[ii][:, None, None], rad[jj][:, None, None]
        nx = _cross(nvec)
        Ftx = _cross(ft)
        nxAs = np.einsum("mab,mbc->mac", nx, As)
        lever = np.einsum("mab,mbc->mac", Ftx, P) * inv_d

        def xcols(A):
            out = np.empty((m, 9, 3))
            nxA = np.einsum("mab,mbc->mac", nx, A)
            out[:, 0:3] = Kn - A
            out[:, 3:6] = Ri * (nxA - lever)
            out[:, 6:9] = Rj * (nxA - lever)
            return out

        K = np.zeros((m, 9, 9))
        K[:, :, 0:3] = xcols(Ax)
        K[:, 0:3, 3:6] = -As * Ri
        K[:, 0:3, 6:9] = -As * Rj
        for rows, R in ((slice(3, 6), Ri), (slice(6, 9), Rj)):
            K[:, rows, 3:6] = R * Ri * nxAs
            K[:, rows, 6:9] = R * Rj * nxAs
        KE = K[:, :, 0:3] if Ax_aff is Ax else xcols(Ax_aff)
    net = _Net(n=n, f=f, i=ii, j=jj, r=r, fc=fc, fc_t=ft, K=K, KE=KE, rattler=rattler, volume=float(frame.box.volume))
    return net, active, slide, frictional


def _selector(f: int) -> np.ndarray:
    """S (9 × 12) or (3 × 6): the contact's kinematics (x = u_i − u_j, θ_i, θ_j) from the
    dofs of i and j; Sᵀ assembles (f, τ_i, τ_j) into the generalised forces of i and j."""
    if f == 3:
        return np.hstack([np.eye(3), -np.eye(3)])
    s = np.zeros((9, 12))
    s[0:3, 0:3] = np.eye(3)
    s[0:3, 6:9] = -np.eye(3)
    s[3:6, 3:6] = np.eye(3)
    s[6:9, 9:12] = np.eye(3)
    return s


def _dofs(net: _Net) -> np.ndarray:
    """(M, 2f): the global dof indices of each contact's two particles."""
    f = net.f
    k = np.arange(f)
    return np.hstack([net.i[:, None] * f + k, net.j[:, None] * f + k])


def _assemble(net: _Net):
    from scipy import sparse

    f = net.f
    S = _selector(f)
    Hc = np.einsum("ab,mbc,cd->mad", S.T, net.K, S)
    dofs = _dofs(net)
    rows = np.repeat(dofs, 2 * f, axis=1).ravel()
    cols = np.tile(dofs, (1, 2 * f)).ravel()
    size = f * net.n
    H = sparse.coo_matrix((Hc.ravel(), (rows, cols)), shape=(size, size)).tocsr()
    H.sum_duplicates()
    return H


def stiffness_matrix(frame: Frame, contacts: Contacts, *, kn: float, kt: float, mu: float = 0.0,
                     rattler: np.ndarray | None = None, slide_tol: float = 0.01,
                     rotations: bool | None = None, sliding: str = "slip",
                     slide_mask: np.ndarray | None = None) -> Stiffness:
    """The stiffness matrix H of a packing's contact network (module docstring).

    Parameters
    ----------
    frame, contacts
        The packing: positions and radii, and its contacts. Contacts with forces (a contact
        dump) give the tangential forces F_t = −k_t ξ (the history); without them ξ = 0.
        The normal force is k_n δ from the positions (``contacts.fn``, when present, is used
        only to check ``kn``).
    kn, kt
        Normal and tangential spring constants (LAMMPS ``pair gran/hooke/history`` k_n,
        k_t; the project's default is 1 and 1).
    mu
        Friction coefficient μ_s; 0 is frictionless (no tangential force or stiffness).
    rattler
        (N,) bool mask of particles to remove; ``None``: the mechanical rule
        (:func:`mechanical_rattlers`: z < 4 frictionless, z < 2 frictional, iterated).
    slide_tol
        A contact slides when |F_t| ≥ (1 − ``slide_tol``) μ F_n.
    rotations
        Whether the particles rotate (6 dof each); ``None``: when μ > 0 and k_t > 0.
    sliding
        The sliding contacts' linearisation: ``"slip"`` (LAMMPS's law, default), ``"free"``
        or ``"stick"`` (module docstring).
    slide_mask
        (M,) bool over the given contacts: the contacts that slide, the others sticking
        (e.g. those that a strain probe saw slide: the loading branch it took); ``None``:
        every contact at the cap. Each must be at the cap within ``slide_tol``
        (``ParameterError`` otherwise); rattlers' contacts are ignored.

    Returns
    -------
    Stiffness

    Raises
    ------
    ParameterError
        A bad parameter, or a ``kn`` that does not match the contact forces.
    InputError
        Contacts that do not belong to the frame, or a cell too thin for one image per pair.
    """
    return _stiffness(frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding, True, slide_mask)


def _stiffness(frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding, affine_history,
               slide_mask=None) -> Stiffness:
    net, active, slide, _ = _build(frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding,
                                   affine_history, slide_mask)
    H = _assemble(net)
    # symmetric exactly when no tangential force pre-stresses the contacts and none slides
    # (with "stick" a capped contact is an ordinary spring); the sums of the assembly then
    # differ only by their order of rounding, which is removed
    sym = not np.any(net.fc_t) and not (sliding != "stick" and np.any(slide))
    if sym:
        H = ((H + H.T) * 0.5).tocsr()
    return Stiffness(matrix=H, dof=net.f, rattler=net.rattler, active=active, sliding=slide, symmetric=sym,
                     kn=float(kn), kt=float(kt), mu=float(mu), sliding_model=sliding, slide_tol=float(slide_tol),
                     _net=net)


# ----------------------------------------------------------------------------- modes and solves
def _live(H, rattler: np.ndarray, f: int):
    """The dofs that carry stiffness: non-rattler dofs whose row or column is not zero.
    Returns (live indices, number of non-rattler dofs left out as structurally zero)."""
    base = np.flatnonzero(np.repeat(~rattler, f))
    Hc = H.tocsc()
    row_nz = np.diff(H.indptr) > 0
    col_nz = np.diff(Hc.indptr) > 0
    live = base[row_nz[base] | col_nz[base]]
    return live, int(base.size - live.size)


def _spectrum(Hd: np.ndarray, symmetric: bool):
    """Singular values (eigenvalues for a symmetric matrix) and a dense pseudo-inverse solver."""
    import scipy.linalg as sla

    if symmetric:
        w, v = sla.eigh(Hd)
        return np.abs(w), ("eigh", w, v)
    u, s, vt = sla.svd(Hd, lapack_driver="gesdd")
    return s, ("svd", u, s, vt)


def _count_zero(values: np.ndarray, zero_tol: float) -> int:
    if values.size == 0:
        return 0
    top = float(np.max(values))
    return int(np.count_nonzero(values <= zero_tol * top)) if top > 0 else int(values.size)


def _pinv_solve(dec, rhs: np.ndarray, zero_tol: float) -> np.ndarray:
    if dec[0] == "eigh":
        _, w, v = dec
        keep = np.abs(w) > zero_tol * np.max(np.abs(w))
        return v[:, keep] @ ((v[:, keep].T @ rhs) / w[keep, None])
    _, u, s, vt = dec
    keep = s > zero_tol * s[0]
    return vt[keep].T @ ((u[:, keep].T @ rhs) / s[keep, None])


def _translations(live: np.ndarray, f: int) -> np.ndarray:
    c = np.zeros((live.size, 3))
    comp = live % f
    for a in range(3):
        c[comp == a, a] = 1.0
    norm = np.sqrt(np.maximum(c.sum(axis=0), 1.0))
    return c / norm


#: Relaxed-response solvers by sparse LU (``moduli(..., _lu=...)``; the second is the
#: earlier method, kept for comparison).
_LU_METHODS = ("pinned", "bordered")
#: SuperLU's threshold of partial pivoting for the pinned solve, tried in turn until the
#: backward error is met: the diagonal is taken when it is at least this fraction of the
#: largest entry of its column (1: ordinary partial pivoting).
_PIVOT_THRESHOLDS = (0.1, 1.0)
#: Largest backward error (:func:`_residual`) accepted from an LU solve.
_LU_RESIDUAL = 1e-9


def _pinned_solve(H, C: np.ndarray, rhs: np.ndarray, pin: np.ndarray, thresh: float):
    """Solve H q = rhs for a singular H whose right and left null vectors are the columns
    of C (the global translations), with Cᵀ rhs = 0: the three translation dofs ``pin`` of
    one particle are held fixed (their rows and columns deleted, which removes the
    translations from the null space and drops three equations that the others imply),
    the rest factorised by SuperLU, and the mean translation removed (Cᵀ q = 0, the
    solution of the bordered system). H is structurally symmetric (a contact couples
    both its particles both ways), so SuperLU runs in its symmetric mode: a minimum-degree
    ordering of Hᵀ + H for rows and columns alike and the diagonal pivot preferred down to
    ``thresh`` of the column's largest entry. Returns q, or None if the factorisation
    fails."""
    from scipy.sparse.linalg import splu

    keep = np.ones(H.shape[0], dtype=bool)
    keep[pin] = False
    A = H[keep][:, keep].tocsc()
    try:
        lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=thresh, options={"SymmetricMode": True})
    except RuntimeError:
        return None
    x = lu.solve(rhs[keep])
    if not np.all(np.isfinite(x)):
        return None
    q = np.zeros_like(rhs)
    q[keep] = x
    return q - C @ (C.T @ q)


def _pin_dofs(net: _Net, live: np.ndarray) -> np.ndarray | None:
    """The three translation dofs, in ``live``'s numbering, of the best-connected particle
    whose translations are all live (a particle with many contacts is the least likely to
    take part in a zero mode other than the translations)."""
    f = net.f
    z = np.bincount(np.concatenate([net.i, net.j]), minlength=net.n)
    part, comp = live // f, live % f
    tr = comp < 3
    full = np.bincount(part[tr], minlength=net.n) == 3
    if not np.any(full):
        return None
    p = int(np.argmax(np.where(full, z, -1)))
    return np.flatnonzero((part == p) & tr)


def _bordered_solve(H, C: np.ndarray, rhs: np.ndarray):
    """Solve H q = rhs with the translations pinned (Cᵀ q = 0) by sparse LU of
    [[H, C], [Cᵀ, 0]] (SuperLU, its default COLAMD ordering and partial pivoting).
    Returns q or None if the factorisation fails. Slower than :func:`_pinned_solve` (the
    dense border rows fill the factors): kept as ``moduli(..., _lu="bordered")``."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    keep = np.flatnonzero(C.any(axis=0))
    C = C[:, keep]
    A = sparse.bmat([[H, sparse.csr_matrix(C)], [sparse.csr_matrix(C.T), None]], format="csc")
    try:
        lu = splu(A)
    except RuntimeError:
        return None
    b = np.vstack([rhs, np.zeros((C.shape[1], rhs.shape[1]))])
    x = lu.solve(b)
    if not np.all(np.isfinite(x)):
        return None
    return x[: H.shape[0]]


def _lsmr_solve(H, rhs: np.ndarray) -> np.ndarray:
    from scipy.sparse.linalg import lsmr

    out = np.zeros_like(rhs)
    for k in range(rhs.shape[1]):
        if np.any(rhs[:, k]):
            out[:, k] = lsmr(H, rhs[:, k], atol=1e-14, btol=1e-14, maxiter=50 * H.shape[0])[0]
    return out


def _affine_parts(net: _Net):
    """Per-contact pieces of the strain response: the affine kinematics E (9 strain
    components of the displacement gradient) and the stress map W.

    Returns
    -------
    B9 : (f N, 9) dense
        ∂G/∂ε: the generalised forces of a unit displacement gradient at fixed q.
    Wq : (9, f N) dense
        V ∂S/∂q (S the contact pressure tensor (1/V) Σ r ⊗ f, flattened 3a + b).
    Waff : (9, 9)
        V ∂S/∂ε at fixed q, the volume change included.
    VS : (9,)
        V S.
    bscale : float
        The root-mean-square over the nine strain components of the norm of the contacts'
        affine forces, before they are summed on the particles.
    """
    f, m = net.f, net.i.shape[0]
    nw = net.K.shape[1]
    r = net.r
    # E_c: x_a = ε_ab r_b (flattened 3a + b)
    E = np.zeros((m, 3, 9))
    for a in range(3):
        E[:, a, 3 * a:3 * a + 3] = r
    KE = np.einsum("mab,mbc->mac", net.KE, E)                # (m, nw, 9)
    S = _selector(f)
    Bc = -np.einsum("ab,mbc->mac", S.T, KE)                  # (m, 2f, 9)
    dofs = _dofs(net)
    size = f * net.n
    B9 = np.zeros((size, 9))
    np.add.at(B9, dofs.ravel(), Bc.reshape(-1, 9))
    # V dS_ab = x_a f_b + r_a δf_b, δf = −K w (rows 0:3) for the particles' motion and
    # −KE x for the affine part
    W = np.zeros((m, 9, nw))
    for a in range(3):
        for b in range(3):
            W[:, 3 * a + b, a] += net.fc[:, b]
            W[:, 3 * a + b, :] -= r[:, a, None] * net.K[:, b, :]
    WS = np.einsum("mab,bc->mac", W, S)                      # (m, 9, 2f)
    Wq = np.zeros((9, size))
    np.add.at(Wq.T, dofs.ravel(), WS.transpose(0, 2, 1).reshape(-1, 9))
    VS = np.einsum("ma,mb->ab", r, net.fc).ravel()           # V S (flattened)
    tr = np.zeros(9)
    tr[[0, 4, 8]] = 1.0
    Waff = -np.outer(VS, tr)
    for a in range(3):
        for b in range(3):
            Waff[3 * a + b] += np.einsum("m,mc->c", net.fc[:, b], E[:, a, :])
            Waff[3 * a + b] -= np.einsum("m,mc->c", r[:, a], KE[:, b, :])
    bscale = float(np.linalg.norm(Bc) / 3.0)
    return B9, Wq, Waff, VS, bscale


def _isotropic(C: np.ndarray) -> tuple[float, float, np.ndarray]:
    K = float(np.sum(C[:3, :3]) / 9.0)
    g = np.array([0.5 * v @ C @ v for v in _DEVIATORIC])
    return K, float(np.mean(g)), g


def moduli(frame: Frame, contacts: Contacts, *, kn: float, kt: float, mu: float = 0.0,
           rattler: np.ndarray | None = None, slide_tol: float = 0.01, rotations: bool | None = None,
           sliding: str = "slip", affine_history: bool = True, count_modes: bool | None = None,
           zero_tol: float = ZERO_TOL, slide_mask: np.ndarray | None = None, _lu: str = "pinned") -> dict:
    """Bulk and shear moduli, affine and relaxed, and the 6 × 6 stiffness tensor of a
    packing in a periodic cell, from its stiffness matrix (:func:`stiffness_matrix`).

    The strain ε is symmetric (no rotation of the cell), applied affinely to the cell and
    the particles (which do not spin affinely); the stress is the contact part of the
    Cauchy stress, σ = −(1/V) Σ_c sym(r_c ⊗ f_c) (tension positive; the pressure tensor of
    LAMMPS with the sign changed), its change including that of the volume. C_ab =
    ∂σ_a/∂ε_b in Voigt notation (:data:`VOIGT`, engineering shear strains: C_44 = G for an
    isotropic solid). Affine: the particles follow the strain; relaxed: they then move
    and rotate to restore force and torque balance, to first order.

    K = (1/9) Σ_{a,b ≤ zz} C_ab (= −V dP/dV); G = mean over five orthonormal deviatoric
    strains e_k of ½ e_k : C : e_k (xx−yy, xx+yy−2zz, yz, xz, xy), the isotropic average.

    Parameters
    ----------
    frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding, slide_mask
        As :func:`stiffness_matrix`. The cell must be periodic in all three dimensions.
    affine_history
        Whether the affine displacement of the contact points adds to the tangential
        history (the physical choice, default). ``False`` is what a LAMMPS strain of the
        cell with ``change_box ... remap`` (or ``fix deform`` with ``remap x``) does: the
        particles jump to their new places without a velocity, so ξ (updated from
        velocities) only turns with the contact; only the relaxation that follows
        stretches the tangential springs.
    count_modes
        Count the zero modes from a dense spectrum of H; ``None``: when the non-rattler
        dofs are at most :data:`DENSE_DOF_LIMIT`.
    zero_tol
        Zero modes: singular values below ``zero_tol`` times the largest.
    _lu
        Not for general use: the sparse LU of the relaxed solve, ``"pinned"`` (default:
        one particle's translations held, SuperLU in symmetric mode) or ``"bordered"``
        (the matrix bordered by the translations; slower, kept for comparison).

    Returns
    -------
    dict
        ``K``, ``G``, ``K_affine``, ``G_affine`` (floats, units of k_n / length);
        ``G_deviatoric``, ``G_deviatoric_affine`` (the five ½ e_k : C : e_k);
        ``C``, ``C_affine`` (6 × 6 arrays, :data:`VOIGT` order); ``voigt`` (that order);
        ``C_gradient``, ``C_gradient_affine`` (9 × 9: −∂S_ab/∂(∂u_c/∂x_d) at row 3a + b,
        column 3c + d, for S the unsymmetrised contact pressure tensor (1/V) Σ r_a f_b,
        LAMMPS's ``pxy`` = S_xy, and a general displacement gradient of the cell, its
        rotation included: a cell tilt ``xy`` by γ is ∂u_x/∂y = γ, which, with friction,
        is not the symmetric strain of ``C`` until the particles have spun);
        ``pressure`` and ``stress`` (the contact pressure P = tr S / 3 and the 6 Voigt
        components of S = (1/V) Σ sym(r ⊗ f), LAMMPS's sign, of the contacts kept);
        ``Z`` (2 × contacts / particles, non-rattlers), ``n_particles`` (non-rattlers),
        ``n_contacts`` (kept), ``rattler`` (N bool), ``n_rattlers``, ``sliding`` (bool over
        the given contacts), ``n_sliding``, ``dof`` (3 or 6 per particle);
        ``zero_modes`` (of all f N dofs: the rattlers' f each, the structurally free dofs,
        and the zero singular values of the rest; ``None`` if not counted),
        ``zero_modes_trivial`` (3 translations + f × rattlers + structurally free dofs),
        ``floppy_modes`` (the others; ``None`` if not counted), ``smallest_nonzero``
        (relative to the largest singular value), ``symmetric`` (whether H is),
        ``solver`` (``"splu"``, ``"pinv"`` or ``"lsmr"``) and ``residual`` (the largest
        backward error ‖H q − b‖ / (‖H‖ ‖q‖ + ‖b‖ + b₀) of the nine solves, one per
        component of the displacement gradient).
    """
    if not np.all(frame.box.periodic):
        raise InputError(frame.source, "elastic moduli need a cell periodic in x, y and z")
    if affine_history not in (True, False):
        raise ParameterError("affine_history", f"must be True or False, not {affine_history!r}")
    if _lu not in _LU_METHODS:
        raise ParameterError("_lu", f"unknown LU method {_lu!r} (choose from {', '.join(_LU_METHODS)})")
    stiff = _stiffness(frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding, affine_history,
                       slide_mask)
    net = stiff._net
    f = net.f
    H = stiff.matrix
    V = net.volume
    B9, Wq, Waff, VS, bscale = _affine_parts(net)
    P96 = _voigt_to_tensor()
    P69 = _tensor_to_voigt()
    live, structural = _live(H, net.rattler, f)
    Hl = H[live][:, live].tocsr()
    rhs = B9[live]                # the nine components of a displacement gradient
    n_r = int(np.count_nonzero(net.rattler))
    trivial = 3 + f * n_r + structural if live.size else f * net.n
    if count_modes is None:
        count_modes = live.size <= DENSE_DOF_LIMIT
    zero = floppy = smallest = None
    dec = None
    if count_modes and live.size:
        vals, dec = _spectrum(Hl.toarray(), stiff.symmetric)
        nz = _count_zero(vals, zero_tol)
        zero = nz + f * n_r + structural
        floppy = zero - trivial
        top = float(np.max(vals))
        pos = np.sort(vals[vals > zero_tol * top])
        smallest = float(pos[0] / top) if pos.size else None
    q = None
    solver = "splu"
    if live.size and (floppy is None or floppy <= 0):
        C3 = _translations(live, f)
        if _lu == "bordered":
            attempts = [lambda: _bordered_solve(Hl, C3, rhs)]
        else:
            pin = _pin_dofs(net, live)
            attempts = [] if pin is None else [
                (lambda t=t: _pinned_solve(Hl, C3, rhs, pin, t)) for t in _PIVOT_THRESHOLDS]
        for attempt in attempts:
            q = attempt()
            if q is not None and _residual(Hl, q, rhs, bscale) <= _LU_RESIDUAL:
                break
            q = None
    if live.size and q is None:
        if dec is None and live.size <= DENSE_DOF_LIMIT:
            _, dec = _spectrum(Hl.toarray(), stiff.symmetric)
        if dec is not None:
            q, solver = _pinv_solve(dec, rhs, zero_tol), "pinv"
        else:
            q, solver = _lsmr_solve(Hl, rhs), "lsmr"
    full_aff = -Waff / V
    if live.size:
        res = _residual(Hl, q, rhs, bscale)
        full = full_aff - (Wq[:, live] @ q) / V
    else:
        res, full = 0.0, full_aff.copy()
    C_aff = P69 @ full_aff @ P96
    C = P69 @ full @ P96
    K, G, g = _isotropic(C)
    Ka, Ga, ga = _isotropic(C_aff)
    Ssym = (VS.reshape(3, 3) + VS.reshape(3, 3).T) / (2.0 * V)
    n_p = net.n - n_r
    return {
        "K": K, "G": G, "K_affine": Ka, "G_affine": Ga,
        "G_deviatoric": g, "G_deviatoric_affine": ga,
        "C": C, "C_affine": C_aff, "voigt": VOIGT, "C_gradient": full, "C_gradient_affine": full_aff,
        "pressure": float(np.trace(Ssym) / 3.0),
        "stress": np.array([Ssym[a, b] for a, b in _VOIGT_INDEX]),
        "Z": float(2.0 * net.i.shape[0] / n_p) if n_p else float("nan"),
        "n_particles": n_p, "n_contacts": int(net.i.shape[0]),
        "rattler": net.rattler, "n_rattlers": n_r,
        "sliding": stiff.sliding, "n_sliding": int(np.count_nonzero(stiff.sliding)),
        "dof": f, "zero_modes": zero, "zero_modes_trivial": trivial, "floppy_modes": floppy,
        "smallest_nonzero": smallest, "symmetric": stiff.symmetric, "solver": solver, "residual": res,
    }


def _residual(H, q: np.ndarray, rhs: np.ndarray, bscale: float) -> float:
    """Largest backward error ‖H q − b‖ / (‖H‖ ‖q‖ + ‖b‖ + b₀) of the columns (‖H‖: the
    largest absolute row sum; b₀ the size of the contacts' affine forces before they cancel
    on the particles, so that a right-hand side that is round-off, as in a lattice whose
    affine forces vanish by symmetry, is not held to its own size)."""
    norm_h = float(abs(H).sum(axis=1).max()) if H.nnz else 0.0
    out = 0.0
    for k in range(rhs.shape[1]):
        scale = norm_h * np.linalg.norm(q[:, k]) + np.linalg.norm(rhs[:, k]) + bscale
        if scale > 0:
            out = max(out, float(np.linalg.norm(H @ q[:, k] - rhs[:, k]) / scale))
    return out


# ----------------------------------------------------------------------------- vibrations
def vibrational_dos(frame: Frame, contacts: Contacts, *, kn: float, kt: float, mu: float = 0.0,
                    rattler: np.ndarray | None = None, slide_tol: float = 0.01, rotations: bool | None = None,
                    sliding: str = "slip", bins: int = 50, zero_tol: float = ZERO_TOL,
                    max_dof: int = 6000) -> dict:
    """Normal modes of the packing: eigenvalues ω² of the dynamical matrix
    D = M^(−1/2) H M^(−1/2) (masses m for translations, moments of inertia I = (2/5) m R²
    of solid spheres for rotations; m from the frame, or d³ when it has none), and their
    density of states.

    The non-rattler dofs are diagonalised densely (``scipy.linalg.eigh`` when H is
    symmetric, ``eig`` otherwise: with tangential pre-stress or sliding contacts D is not
    symmetric and its eigenvalues may be complex). The rattlers' dofs (f each) and the
    structurally free ones are zero modes without being diagonalised.

    Parameters
    ----------
    frame, contacts, kn, kt, mu, rattler, slide_tol, rotations, sliding
        As :func:`stiffness_matrix`.
    bins
        Number of equal frequency bins of the density of states, from 0 to the largest ω.
    zero_tol
        Zero modes: |ω²| below ``zero_tol`` times the largest |ω²|.
    max_dof
        Refuse more non-rattler dofs than this (dense diagonalisation: 6000 is N = 1000
        with rotations, 2000 without).

    Returns
    -------
    dict
        ``eigenvalues`` (ω² of the diagonalised dofs, ascending by real part; complex only
        when D is not symmetric and some are), ``frequencies`` (ω = sign(Re ω²)
        √|Re ω²|: negative for unstable modes), ``zero_modes`` (all f N dofs counted:
        diagonalised zero modes + f × rattlers + structurally free dofs),
        ``zero_modes_trivial`` (3 + f × rattlers + structurally free), ``negative_modes``
        (Re ω² below −``zero_tol`` × max), ``max_imag`` (largest |Im ω²| / max |ω²|),
        ``dos`` and ``bin_edges`` (the density of states of the non-zero ω, normalised to
        1 over the bins), ``dof``, ``n_rattlers``, ``symmetric``.
    """
    import scipy.linalg as sla

    stiff = stiffness_matrix(frame, contacts, kn=kn, kt=kt, mu=mu, rattler=rattler, slide_tol=slide_tol,
                             rotations=rotations, sliding=sliding)
    if int(bins) != bins or bins < 1:
        raise ParameterError("bins", f"must be a positive integer, not {bins!r}")
    net = stiff._net
    f = net.f
    live, structural = _live(stiff.matrix, net.rattler, f)
    if live.size > max_dof:
        raise ParameterError("max_dof", f"{live.size} degrees of freedom to diagonalise, more than "
                                        f"max_dof = {max_dof}")
    mass = frame.masses_or_default()
    inertia = 0.4 * mass * frame.radii ** 2
    per = np.column_stack([mass] * 3 + ([inertia] * 3 if f == 6 else []))
    w = 1.0 / np.sqrt(per.ravel()[live])
    D = stiff.matrix[live][:, live].toarray() * w[:, None] * w[None, :]
    # eigenvalues only (no eigenvectors), D overwritten (it is a temporary)
    if stiff.symmetric:
        ev = sla.eigh(D, eigvals_only=True, overwrite_a=True, check_finite=False)
    else:
        ev = sla.eig(D, right=False, overwrite_a=True, check_finite=False)
        if np.all(ev.imag == 0):
            ev = ev.real
    ev = ev[np.argsort(ev.real, kind="stable")]
    re = np.real(ev)
    top = float(np.max(np.abs(ev))) if ev.size else 0.0
    zero_d = np.abs(ev) <= zero_tol * top if top > 0 else np.ones(ev.shape, dtype=bool)
    n_r = int(np.count_nonzero(net.rattler))
    freq = np.sign(re) * np.sqrt(np.abs(re))
    nonzero = freq[~zero_d]
    hi = float(np.max(np.abs(nonzero))) if nonzero.size else 1.0
    dos, edges = np.histogram(nonzero[nonzero > 0], bins=int(bins), range=(0.0, hi), density=True)
    return {
        "eigenvalues": ev, "frequencies": freq,
        "zero_modes": int(np.count_nonzero(zero_d)) + f * n_r + structural,
        "zero_modes_trivial": 3 + f * n_r + structural,
        "negative_modes": int(np.count_nonzero(re < -zero_tol * top)),
        "max_imag": float(np.max(np.abs(np.imag(ev))) / top) if np.iscomplexobj(ev) and top > 0 else 0.0,
        "dos": dos, "bin_edges": edges, "dof": f, "n_rattlers": n_r, "symmetric": stiff.symmetric,
    }
