"""Strain probes in the reference engine's Numba kernels: the affine step of the tangential
histories and the quench at fixed cell, as the LAMMPS strain probes run them
(``jamanalysis.runs.probes``; ``docs/moduli.md``, "Strain probes").

* :func:`affine_history` is the probes' *affine step*: one step of length T of the affine
  velocity field v = G x (G = (F − I)/T, the cell's velocity gradient), the particles
  spinning with its rotation part ω (W = ½(G − Gᵀ), W r = ω × r), with nothing moving:
  each touching pair's history advances by its relative tangential velocity times T and is
  projected on the tangent plane, then capped at μ |F_n|, term by term as
  :func:`.forces.pair_forces` with ``shearupdate`` (LAMMPS's ``run 1`` with ``fix deform
  ... remap v`` and no integrator). The relative velocity of a pair is G r, r = x_i − x_j
  of the pair's image: the velocity the periodic images get from the cell's velocity.
  A pair in the list that does not touch loses its history, as in the pair loop.
* :func:`quench` is ``fix nve/sphere`` + ``fix viscous γ`` + ``fix viscous/sphere γ`` at
  fixed cell, stopped as ``fix halt N v_res < tol``: the integration of
  :func:`.integrate.advance` without barostat, the drag −γ v on every force and −γ ω on
  every torque after the pair loop (LAMMPS's ``post_force``, before the second half
  step), the largest |F_i| and |T_i| / R_i (with the drag, what LAMMPS's ``fx`` and
  ``tqx`` hold then) tested at every step that is a multiple of N.

Every kernel is ``njit(cache=True)``. :func:`quench` calls the kernels of
:mod:`.integrate`, :mod:`.forces`, :mod:`.geometry` and :mod:`.neighbors`; its cache holds
their code, so this module is one of those whose sources stamp the kernel caches
(:func:`jamanalysis.backends.reference._drop_stale_kernel_caches`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .forces import pair_forces
from .geometry import affine_map, box_h, image_shifts
from .integrate import ST_DONE, ST_NONFINITE, ST_REBUILD, first_half, second_half
from .neighbors import affine_delta

__all__ = ["ST_DONE", "ST_REBUILD", "ST_NONFINITE", "ST_HALT", "apply_drag", "residual", "quench",
           "affine_history"]

#: :func:`quench` stopped by the force criterion.
ST_HALT = 4


@njit(cache=True)
def apply_drag(pk, ft, damping):
    """``fix viscous γ`` and ``fix viscous/sphere γ``: F_i −= γ v_i, T_i −= γ ω_i."""
    n = pk.shape[0]
    for i in range(n):
        ft[i, 0] -= damping * pk[i, 4]
        ft[i, 1] -= damping * pk[i, 5]
        ft[i, 2] -= damping * pk[i, 6]
        ft[i, 3] -= damping * pk[i, 8]
        ft[i, 4] -= damping * pk[i, 9]
        ft[i, 5] -= damping * pk[i, 10]


@njit(cache=True)
def residual(pk, ft):
    """max_i max(|F_i|, |T_i| / R_i)."""
    n = pk.shape[0]
    fmax = 0.0
    tmax = 0.0
    for i in range(n):
        f = math.sqrt(ft[i, 0] * ft[i, 0] + ft[i, 1] * ft[i, 1] + ft[i, 2] * ft[i, 2])
        t = math.sqrt(ft[i, 3] * ft[i, 3] + ft[i, 4] * ft[i, 4] + ft[i, 5] * ft[i, 5]) / pk[i, 3]
        fmax = max(fmax, f)
        tmax = max(tmax, t)
    return max(fmax, tmax)


@njit(cache=True)
def quench(pk, ft, box, off, nbr, ncode, shear, xhold, box_hold, bounds, reach, rowid, buf, vir_t, virial,
           ksph, prm, damping, tol, nsteps, pending, step0, every):
    """Up to ``nsteps`` damped steps at fixed cell (module notes). Returns (status, steps
    done, residual): ``ST_HALT`` once the residual at a step that is a multiple of
    ``every`` is below ``tol``; ``ST_DONE`` after ``nsteps`` steps (the residual of the last
    one); ``ST_REBUILD`` after the first half of a step that needs a new neighbour list
    (call again with ``pending`` once it is built); ``ST_NONFINITE``.

    ``ft`` holds the forces and torques of the last force evaluation with the drag on
    entry (a run's set-up: forces, then :func:`apply_drag`) and on exit; ``virial`` the
    virial of the last pair loop; the arguments are those of :func:`.integrate.advance`."""
    kn = prm[0]
    kt = prm[1]
    gamman = prm[2]
    gammat = prm[3]
    xmu = prm[4]
    dt = prm[5]
    skin = prm[6]
    radsum_max = prm[7]
    aff = np.zeros(12)
    strain = affine_map(box, box_hold, aff)
    limit = affine_delta(strain, skin, radsum_max)
    shifts = image_shifts(box_h(box))
    dtf = 0.5 * dt
    fac = np.ones(3)
    od = np.zeros(6)
    nth = vir_t.shape[0]
    baro = False  # no barostat
    done = 0
    update = nsteps > 0
    while done < nsteps:
        if not pending:
            maxd = first_half(pk, ft, xhold, dtf, dt, fac, od, baro, box, box, box, baro, aff)
            if not math.isfinite(maxd):
                return ST_NONFINITE, done, -1.0
            if maxd > limit:
                return ST_REBUILD, done, -1.0
        pending = False
        pair_forces(pk, off, nbr, ncode, shear, shifts,
                    kn, kt, gamman, gammat, xmu, dt, update, ft, buf, vir_t, bounds, reach, rowid)
        for k in range(6):
            s = 0.0
            for t in range(nth):
                s += vir_t[t, k]
            virial[k] = s
        apply_drag(pk, ft, damping)
        second_half(pk, ft, dtf, dt, fac, od, baro, baro, ksph)
        done += 1
        if (step0 + done) % every == 0:
            res = residual(pk, ft)
            if res < tol:
                return ST_HALT, done, res
    return ST_DONE, done, residual(pk, ft)


@njit(cache=True)
def affine_history(pk, off, nbr, ncode, shear, shifts, grad, spin, step, kn, kt, gamman, gammat, xmu):
    """The affine step (module notes): every touching pair of the list, its history
    advanced by its relative tangential velocity in the field v = ``grad`` x (3 × 3), the
    particles spinning at ``spin`` (3), for a time ``step``, then projected and capped as
    :func:`.forces.pair_forces` does; a pair that does not touch loses its history.
    Returns the number of touching pairs capped."""
    n = pk.shape[0]
    capped = 0
    for i in range(n):
        xtmp = pk[i, 0]
        ytmp = pk[i, 1]
        ztmp = pk[i, 2]
        radi = pk[i, 3]
        mi = pk[i, 7]
        for k in range(off[i], off[i + 1]):
            j = nbr[k]
            code = ncode[k]
            delx = xtmp - (pk[j, 0] + shifts[code, 0])
            dely = ytmp - (pk[j, 1] + shifts[code, 1])
            delz = ztmp - (pk[j, 2] + shifts[code, 2])
            rsq = delx * delx + dely * dely + delz * delz
            radj = pk[j, 3]
            radsum = radi + radj
            if rsq >= radsum * radsum:
                shear[k, 0] = 0.0
                shear[k, 1] = 0.0
                shear[k, 2] = 0.0
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = 1.0 / rsq
            # relative velocity of the pair's image in the affine field
            vr1 = grad[0, 0] * delx + grad[0, 1] * dely + grad[0, 2] * delz
            vr2 = grad[1, 0] * delx + grad[1, 1] * dely + grad[1, 2] * delz
            vr3 = grad[2, 0] * delx + grad[2, 1] * dely + grad[2, 2] * delz
            vnnr = vr1 * delx + vr2 * dely + vr3 * delz
            vn1 = delx * vnnr * rsqinv
            vn2 = dely * vnnr * rsqinv
            vn3 = delz * vnnr * rsqinv
            vt1 = vr1 - vn1
            vt2 = vr2 - vn2
            vt3 = vr3 - vn3
            wr1 = (radi * spin[0] + radj * spin[0]) * rinv
            wr2 = (radi * spin[1] + radj * spin[1]) * rinv
            wr3 = (radi * spin[2] + radj * spin[2]) * rinv
            mj = pk[j, 7]
            meff = mi * mj / (mi + mj)
            damp = meff * gamman * vnnr * rsqinv
            ccel = kn * (radsum - r) * rinv - damp
            vtr1 = vt1 - (delz * wr2 - dely * wr3)
            vtr2 = vt2 - (delx * wr3 - delz * wr1)
            vtr3 = vt3 - (dely * wr1 - delx * wr2)
            sh0 = shear[k, 0] + vtr1 * step
            sh1 = shear[k, 1] + vtr2 * step
            sh2 = shear[k, 2] + vtr3 * step
            shrmag = math.sqrt(sh0 * sh0 + sh1 * sh1 + sh2 * sh2)
            rsht = (sh0 * delx + sh1 * dely + sh2 * delz) * rsqinv
            sh0 -= rsht * delx
            sh1 -= rsht * dely
            sh2 -= rsht * delz
            fs1 = -(kt * sh0 + meff * gammat * vtr1)
            fs2 = -(kt * sh1 + meff * gammat * vtr2)
            fs3 = -(kt * sh2 + meff * gammat * vtr3)
            fs = math.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
            fn = xmu * abs(ccel * r)
            if fs > fn:
                capped += 1
                if shrmag != 0.0:
                    sh0 = (fn / fs) * (sh0 + meff * gammat * vtr1 / kt) - meff * gammat * vtr1 / kt
                    sh1 = (fn / fs) * (sh1 + meff * gammat * vtr2 / kt) - meff * gammat * vtr2 / kt
                    sh2 = (fn / fs) * (sh2 + meff * gammat * vtr3 / kt) - meff * gammat * vtr3 / kt
            shear[k, 0] = sh0
            shear[k, 1] = sh1
            shear[k, 2] = sh2
    return capped
