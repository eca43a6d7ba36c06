"""Fabric tensors of a contact network, as LAMMPS's ``compute fabric`` defines them.

With n = r_ij / |r_ij| the unit branch direction of a contact (r_ij = r_i − r_j; the sign
of n does not matter), N_c the number of contacts and dev(X) = X − tr(X)/3 I:

* **second moment** φ = ⟨n ⊗ n⟩ = (1/N_c) Σ n ⊗ n (trace 1);
* **contact** tensor a_c = (15/2) dev(φ);
* with the weight w = 1 / (N_c (1 + a_c : n ⊗ n)) of each contact (the inverse of the
  direction density that a_c describes):

  - **branch** tensor a_b = (15/2) dev(D) / tr(D), D = Σ w |r_ij| n ⊗ n;
  - **normal force** tensor a_n = (15/2) dev(N) / tr(N), N = Σ w F_n n ⊗ n;
  - **tangential force** tensor a_t = 5 dev(T) / tr(N), T = Σ w |F_t| n ⊗ n

  (F_n the signed normal force, repulsive positive, damping included; |F_t| the magnitude
  of the tangential force). a_t is normalised by tr(N), not tr(T), as LAMMPS does. (The
  LAMMPS documentation's "tr" is the mean of the diagonal, tr/3, and its φ a mean over the
  contacts.)

These are the tensors of ``compute ID group fabric radius contact branch force/normal
force/tangential`` over the contacts |r_ij| < R_i + R_j among the group's particles (equal
to them to 1e-10 of the largest component on LAMMPS packings of 200 and 25,600 particles;
the branch tensor, the deviatoric part of a nearly isotropic D, is the least precise).

The scalar **anisotropy** of a tensor is sqrt(3/2 a : a) of its deviatoric part a: for an
axisymmetric a = α diag(−1/3, −1/3, 2/3) it is |α|.

Components are given as 6-lists in LAMMPS order xx, yy, zz, xy, xz, yz.
"""

from __future__ import annotations

import copy

import numpy as np

from ._cores import native_kernels
from .contacts import Contacts

__all__ = ["FABRIC_KEYS", "second_moment", "fabric_tensors", "anisotropy", "fabric_record", "fabric_records"]

#: The tensors of :func:`fabric_tensors` (and of the record's ``fabric``), in the order of
#: LAMMPS's ``compute fabric ... contact branch force/normal force/tangential``.
FABRIC_KEYS = ("contact", "branch", "force_normal", "force_tangential")
_ROWS = np.array([0, 1, 2, 0, 0, 1])
_COLS = np.array([0, 1, 2, 1, 2, 2])
_TWICE = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])


def _dev(t: np.ndarray) -> np.ndarray:
    return t - (np.trace(t) / 3.0) * np.eye(3)


def _six(t: np.ndarray | None) -> list[float] | None:
    return None if t is None else [float(v) for v in t[_ROWS, _COLS]]


def second_moment(rij: np.ndarray) -> np.ndarray | None:
    """(3, 3) ⟨n ⊗ n⟩ of the directions of ``rij`` ((M, 3) separations); None for M = 0."""
    rij = np.asarray(rij, dtype=np.float64)
    if rij.shape[0] == 0:
        return None
    n = rij / np.sqrt(np.einsum("ka,ka->k", rij, rij))[:, None]
    return np.einsum("ka,kb->ab", n, n) / n.shape[0]


def fabric_tensors(rij: np.ndarray, fn: np.ndarray | None = None,
                   ft_mag: np.ndarray | None = None) -> dict[str, np.ndarray | None]:
    """The fabric tensors of a set of contacts (module docstring for the definitions).

    Parameters
    ----------
    rij
        (M, 3) branch vectors r_i − r_j.
    fn
        (M,) signed normal forces, or None (then ``force_normal`` and
        ``force_tangential`` are None).
    ft_mag
        (M,) tangential force magnitudes, or None (then ``force_tangential`` is None).

    Returns
    -------
    dict
        ``second_moment`` and the :data:`FABRIC_KEYS` tensors, each (3, 3) symmetric, or
        None where undefined: no contacts, no forces, or a zero trace in the normalisation
        (where LAMMPS would divide by zero; with no contacts LAMMPS gives zeros).
    """
    rij = np.asarray(rij, dtype=np.float64)
    if rij.shape[0] == 0:
        return _tensors(np.zeros((6, 0)), np.zeros(0), None, None)
    r, nn = _products(rij)
    return _tensors(nn, r, fn, ft_mag)


def _products(rij: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|r_ij| (M,) and the six independent products n_a n_b per contact (6, M)."""
    r = np.sqrt(np.einsum("ka,ka->k", rij, rij))
    # row by row into C-ordered arrays: products of the strided columns of rij / r took
    # 5x longer (measured)
    n = np.empty((3, r.shape[0]))
    for a in range(3):
        np.divide(rij[:, a], r, out=n[a])
    nn = np.empty((6, r.shape[0]))
    for k in range(6):
        np.multiply(n[_ROWS[k]], n[_COLS[k]], out=nn[k])
    return r, nn


def _tensors(nn: np.ndarray, r: np.ndarray, fn, ft_mag) -> dict[str, np.ndarray | None]:
    out: dict[str, np.ndarray | None] = {"second_moment": None, **{k: None for k in FABRIC_KEYS}}
    m = r.shape[0]
    if m == 0:
        return out
    # weighted sums over the contacts by einsum, not BLAS (whose threads, spinning on a
    # loaded machine, made them 10x slower: measured)
    phi = _full(nn.sum(axis=1) / m)
    a_c = 7.5 * _dev(phi)
    out["second_moment"] = phi
    out["contact"] = a_c
    # a_c : n n, the off-diagonal components counted twice
    w = 1.0 / (m * (1.0 + np.einsum("c,ck->k", a_c[_ROWS, _COLS] * _TWICE, nn)))
    d = _full(np.einsum("ck,k->c", nn, w * r))
    out["branch"] = _normalised(d, np.trace(d), 7.5)
    if fn is not None:
        big_n = _full(np.einsum("ck,k->c", nn, w * np.asarray(fn, dtype=np.float64)))
        tr_n = np.trace(big_n)
        out["force_normal"] = _normalised(big_n, tr_n, 7.5)
        if ft_mag is not None:
            big_t = _full(np.einsum("ck,k->c", nn, w * np.asarray(ft_mag, dtype=np.float64)))
            out["force_tangential"] = _normalised(big_t, tr_n, 5.0)
    return out


def _full(six: np.ndarray) -> np.ndarray:
    """The symmetric (3, 3) tensor of six components xx, yy, zz, xy, xz, yz."""
    t = np.empty((3, 3))
    t[_ROWS, _COLS] = six
    t[_COLS, _ROWS] = six
    return t


def _normalised(t: np.ndarray, trace: float, factor: float) -> np.ndarray | None:
    if not np.isfinite(trace) or trace == 0.0:
        return None
    return factor * _dev(t) / trace


def anisotropy(t: np.ndarray | None) -> float | None:
    """sqrt(3/2 a : a) of the deviatoric part a of ``t`` (None for None)."""
    if t is None:
        return None
    a = _dev(np.asarray(t, dtype=np.float64))
    return float(np.sqrt(1.5 * np.einsum("ab,ab->", a, a)))


def _record(t: dict, m: int) -> dict:
    rec = {k: _six(t[k]) for k in FABRIC_KEYS}
    rec["second_moment"] = _six(t["second_moment"])
    rec["anisotropy"] = {k: anisotropy(t[k]) for k in FABRIC_KEYS}
    rec["n_contacts"] = int(m)
    return rec


def fabric_records(contacts: Contacts, keep: np.ndarray) -> tuple[dict, dict]:
    """The record's ``fabric`` (all contacts) and ``fabric_backbone`` (the contacts of the
    mask ``keep``), each as :func:`fabric_record` gives it; the per-contact products are
    computed once for both."""
    fn = ft = None
    if contacts.has_forces:
        fn, ft = contacts.fn, contacts.ft_magnitude
    if contacts.n == 0:
        empty = _record(fabric_tensors(contacts.rij), 0)
        return empty, copy.deepcopy(empty)
    mod = native_kernels()
    if mod is not None:
        return _records_native(mod, contacts.rij, fn, ft, np.asarray(keep, dtype=bool))
    r, nn = _products(np.asarray(contacts.rij, dtype=np.float64))
    everything = _record(_tensors(nn, r, fn, ft), contacts.n)
    keep = np.asarray(keep, dtype=bool)
    if keep.all():
        return everything, copy.deepcopy(everything)
    # np.compress: 3x faster than boolean indexing of the (6, M) products (measured)
    kept = _record(_tensors(np.compress(keep, nn, axis=1), np.compress(keep, r),
                            None if fn is None else np.compress(keep, fn),
                            None if ft is None else np.compress(keep, ft)), int(np.count_nonzero(keep)))
    return everything, kept


def _records_native(mod, rij, fn, ft, keep: np.ndarray) -> tuple[dict, dict]:
    """:func:`fabric_records` by the compiled sums (jamanalysis._native): the same tensors
    in two passes over the contacts, without the (6, M) products and their subset's copy
    (0.1 s of the 1.2 M contacts of a 409,600-particle frame). Sums in blocks of 512."""
    rij = np.ascontiguousarray(rij, dtype=np.float64)
    k8 = np.ascontiguousarray(keep).view(np.uint8)
    m = np.array([rij.shape[0], int(np.count_nonzero(keep))], dtype=np.float64)
    s1 = np.zeros((2, 6))
    mod.nn_sums(rij, k8, s1)
    alpha = np.zeros((2, 6))
    phis = []
    for s in range(2):
        phi = _full(s1[s] / m[s]) if m[s] else None
        phis.append(phi)
        if phi is not None:
            alpha[s] = 7.5 * _dev(phi)[_ROWS, _COLS] * _TWICE
    sums = np.zeros((2, 3, 6))
    empty = np.zeros(0)
    mod.weighted_sums(rij, empty if fn is None else np.ascontiguousarray(fn, dtype=np.float64),
                      empty if ft is None else np.ascontiguousarray(ft, dtype=np.float64), k8, alpha,
                      np.maximum(m, 1.0), sums)
    recs = []
    for s in range(2):
        out: dict[str, np.ndarray | None] = {"second_moment": None, **{k: None for k in FABRIC_KEYS}}
        if phis[s] is not None:
            out["second_moment"] = phis[s]
            out["contact"] = 7.5 * _dev(phis[s])
            d = _full(sums[s, 0])
            out["branch"] = _normalised(d, np.trace(d), 7.5)
            if fn is not None:
                big_n = _full(sums[s, 1])
                tr_n = np.trace(big_n)
                out["force_normal"] = _normalised(big_n, tr_n, 7.5)
                if ft is not None:
                    out["force_tangential"] = _normalised(_full(sums[s, 2]), tr_n, 5.0)
        recs.append(_record(out, int(m[s])))
    return recs[0], recs[1]


def fabric_record(contacts: Contacts, keep: np.ndarray | None = None) -> dict:
    """The fabric of ``contacts`` (``keep``: of the contacts of that mask only).

    Returns
    -------
    dict
        ``contact``, ``branch``, ``force_normal``, ``force_tangential`` and
        ``second_moment`` as 6-lists (xx, yy, zz, xy, xz, yz) or None (no forces, no
        contacts), ``anisotropy`` {the four tensors' sqrt(3/2 a : a)} and ``n_contacts``.
    """
    mod = native_kernels()
    if mod is not None and contacts.n:  # the same sums as fabric_records, to the last bit
        mask = np.ones(contacts.n, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
        fn = ft = None
        if contacts.has_forces:
            fn, ft = contacts.fn, contacts.ft_magnitude
        return _records_native(mod, contacts.rij, fn, ft, mask)[1]
    rij = contacts.rij if keep is None else contacts.rij[keep]
    fn = ft = None
    if contacts.has_forces:
        fn = contacts.fn if keep is None else contacts.fn[keep]
        ft = contacts.ft_magnitude if keep is None else contacts.ft_magnitude[keep]
    return _record(fabric_tensors(rij, fn, ft), rij.shape[0])
