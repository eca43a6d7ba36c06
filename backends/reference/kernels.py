"""Numba kernels of the reference engine: contact forces, neighbour lists, integration.

Every kernel is ``njit(cache=True)``; the three per-step loops over particles and the
pair loop are ``parallel=True`` and free of data races:

* pair loop (:func:`pair_forces`): a half neighbour list in compressed rows (each pair
  once, in the row of its lower index, ``j > i``), rows split into one contiguous block
  per thread with about equal pair counts. A thread owns the force/torque rows of its
  block: it writes ``ft[i]`` and ``ft[j]`` directly when ``j`` is in its block, and into
  its private buffer ``buf[t, j]`` otherwise (``j`` is then in a later block, since
  ``j > i``). The buffers are added to ``ft`` after the loop. Virial partial sums are per
  thread. Within a block the rows go eight at a time through two flat loops (entries,
  then the touching ones) with no branch on whether a pair touches; see the comment in
  the loop for why that matters.
* particle loops: each iteration writes only its own particle; reductions are scalar
  ``prange`` reductions.

Conventions are LAMMPS's (``units lj``): the cell is ``lo`` (3), ``hi`` (3) and the tilts
``yz, xz, xy``; ``h`` in Voigt order is ``[xprd, yprd, zprd, yz, xz, xy]``; fractional
("lamda") coordinates are ``s = h⁻¹ (x − lo)``. A pair stores the integer image of its
second particle as a code ``k = (n0+1) + 3 (n1+1) + 9 (n2+1)``: the partner is at
``x_j + h n``. The shear (tangential-history) vector of a pair is stored for
``del = x_i − x_j,img`` and flips sign with the pair's orientation.

Particle data live in ``pk`` (N, 12): x (3), R, v (3), m, ω (3), unused — 96 contiguous
bytes, all the pair loop reads of a partner; forces and torques in ``ft`` (N, 6).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# ------------------------------------------------------------------ barostat state layout
# bs: float64 array of BS_SIZE values (set up by Engine.set_barostat)
OD = 0            # omega_dot[6]  (Voigt: x y z yz xz xy), the cell "velocity" p_cell / W
OM = 6            # omega[6]      bookkeeping only (integral of omega_dot)
WM = 12           # omega_mass[6] W = (N+1) k T0 / p_freq²
PT = 18           # p_target[6]
PF = 24           # p_flag[6]     1.0 where the component is barostatted
FP = 30           # fixedpoint[3] centre of the cell when the stage started
H0I = 33          # h0_inv[6]     reference cell (deviatoric strain energy)
SIG = 39          # sigma[6]
PDRAG = 45        # pdrag_factor = 1 - dt f_drag / P_damp
PHYD = 46         # p_hydro
PDIM = 47         # number of barostatted diagonal components
PSTYLE = 48       # 1 aniso (3 dof), 2 triclinic (6 dof)
PCOUPLE = 49      # 0 none, 1 xyz
MTK2 = 50         # mtk_term2 (recomputed at every nh_omega_dot)
VOL0 = 51
T0 = 52
DEVIA = 53        # deviatoric flag
NATOMS = 54
ACTIVE = 55       # 1: barostat on (fix nph/sphere), 0: fixed cell (fix nve/sphere)
BS_SIZE = 56

ANISO = 1.0
TRICLINIC = 2.0

# ------------------------------------------------------------------ status codes
ST_DONE = 0
ST_REBUILD = 1
ST_TILT = 2       # cell tilted too far in one step (LAMMPS's error)
ST_NONFINITE = 3

INERTIA = 0.4     # solid sphere, as fix nve/sphere and fix nh/sphere

BLOCK = 8        # rows per block of the pair loop (see pair_forces)


# ==================================================================== cell helpers
@njit(cache=True)
def box_h(box):
    """Voigt h = [xprd, yprd, zprd, yz, xz, xy] of box = [lo(3), hi(3), yz, xz, xy]."""
    h = np.empty(6)
    h[0] = box[3] - box[0]
    h[1] = box[4] - box[1]
    h[2] = box[5] - box[2]
    h[3] = box[6]
    h[4] = box[7]
    h[5] = box[8]
    return h


@njit(cache=True)
def h_inverse(h):
    """LAMMPS's h_inv (Domain::set_global_box)."""
    hi = np.empty(6)
    hi[0] = 1.0 / h[0]
    hi[1] = 1.0 / h[1]
    hi[2] = 1.0 / h[2]
    hi[3] = -h[3] / (h[1] * h[2])
    hi[4] = (h[3] * h[5] - h[1] * h[4]) / (h[0] * h[1] * h[2])
    hi[5] = -h[5] / (h[0] * h[1])
    return hi


@njit(cache=True)
def image_shifts(h):
    """Cartesian shift h n of the 27 image codes."""
    out = np.empty((27, 3))
    for k in range(27):
        n0 = k % 3 - 1
        n1 = (k // 3) % 3 - 1
        n2 = k // 9 - 1
        out[k, 0] = n0 * h[0] + n1 * h[5] + n2 * h[4]
        out[k, 1] = n1 * h[1] + n2 * h[3]
        out[k, 2] = n2 * h[2]
    return out


@njit(cache=True)
def perpendicular_widths(h):
    """Distances between opposite faces of the cell."""
    vol = h[0] * h[1] * h[2]
    # cell vectors a=(h0,0,0), b=(h5,h1,0), c=(h4,h3,h2)
    ax, bx, by, cx, cy, cz = h[0], h[5], h[1], h[4], h[3], h[2]
    # |b x c|, |c x a|, |a x b|
    bcx = by * cz
    bcy = -(bx * cz)
    bcz = bx * cy - by * cx
    cax = 0.0
    cay = cz * ax
    caz = -(cy * ax)
    abz = ax * by
    w = np.empty(3)
    w[0] = vol / math.sqrt(bcx * bcx + bcy * bcy + bcz * bcz)
    w[1] = vol / math.sqrt(cax * cax + cay * cay + caz * caz)
    w[2] = vol / abs(abz)
    return w


@njit(cache=True)
def wrap_positions(x, box):
    """Map positions x[:, 0:3] into the cell (LAMMPS's pbc() in lamda coordinates);
    returns the fractional coordinates."""
    n = x.shape[0]
    h = box_h(box)
    hinv = h_inverse(h)
    s = np.empty((n, 3))
    for i in range(n):
        d0 = x[i, 0] - box[0]
        d1 = x[i, 1] - box[1]
        d2 = x[i, 2] - box[2]
        l0 = hinv[0] * d0 + hinv[5] * d1 + hinv[4] * d2
        l1 = hinv[1] * d1 + hinv[3] * d2
        l2 = hinv[2] * d2
        changed = False
        if l0 < 0.0 or l0 >= 1.0:
            l0 -= math.floor(l0)
            if l0 >= 1.0:
                l0 = 0.0
            changed = True
        if l1 < 0.0 or l1 >= 1.0:
            l1 -= math.floor(l1)
            if l1 >= 1.0:
                l1 = 0.0
            changed = True
        if l2 < 0.0 or l2 >= 1.0:
            l2 -= math.floor(l2)
            if l2 >= 1.0:
                l2 = 0.0
            changed = True
        s[i, 0] = l0
        s[i, 1] = l1
        s[i, 2] = l2
        if changed:
            x[i, 0] = h[0] * l0 + h[5] * l1 + h[4] * l2 + box[0]
            x[i, 1] = h[1] * l1 + h[3] * l2 + box[1]
            x[i, 2] = h[2] * l2 + box[2]
    return s


# ==================================================================== neighbour lists
@njit(cache=True)
def _fold(c, n):
    """Position of layer ``c`` of ``n`` periodic layers in the order 0, n−1, 1, n−2, 2, …:
    every layer is at most two positions from both of its periodic neighbours (the
    plain order puts layer n−1, a neighbour of layer 0, n−1 positions away)."""
    return 2 * c if c <= (n - 1) // 2 else 2 * (n - 1 - c) + 1


@njit(cache=True)
def cell_rank(nc0, nc1, nc2):
    """Position of each cell (linear index c0 + nc0 (c1 + nc1 c2)) in the particle order:
    lexicographic (x fastest) over the folded layer positions (:func:`_fold`) of the three
    periodic dimensions. A particle's partners then sit within two cells, two cell rows
    or two cell planes of it in memory, in three streams that advance with it — the
    hardware prefetchers follow them. (A Hilbert curve keeps most partners closer but
    sends the ones across the periodic faces, ~7 % at N = 1e5, anywhere in memory:
    11–13 % slower pair loop at N = 1e5, the same at N = 1e3.)"""
    ncell = nc0 * nc1 * nc2
    rank = np.empty(ncell, np.int64)
    for c in range(ncell):
        r0 = _fold(c % nc0, nc0)
        r1 = _fold((c // nc0) % nc1, nc1)
        r2 = _fold(c // (nc0 * nc1), nc2)
        rank[c] = r0 + nc0 * (r1 + nc1 * r2)
    return rank


@njit(cache=True)
def cell_order(s, nc0, nc1, nc2, rank):
    """Counting sort of particles by cell rank: (linear cell of each particle, start of
    each rank in ``order``, ``order``)."""
    n = s.shape[0]
    ncell = nc0 * nc1 * nc2
    cell = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        c0 = min(int(s[i, 0] * nc0), nc0 - 1)
        c1 = min(int(s[i, 1] * nc1), nc1 - 1)
        c2 = min(int(s[i, 2] * nc2), nc2 - 1)
        c = c0 + nc0 * (c1 + nc1 * c2)
        cell[i] = c
        count[rank[c] + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    start = count.copy()
    fill = count[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        r = rank[cell[i]]
        order[fill[r]] = i
        fill[r] += 1
    return cell, start, order


@njit(parallel=True, cache=True)
def build_cells(pk, box, skin, nc0, nc1, nc2, cell, rank, start, neigh, ncode, nneigh):
    """Half list from a cell list (every dimension >= 3 cells, cells in fractional
    coordinates at least one cut-off wide). The particles must be in cell-rank order
    (``rank[cell]`` non-decreasing): a pair is found once, from the particle of the
    lower index, scanning only the neighbour cells of higher rank (and its own cell for
    j > i). The image of the partner follows from the cell wrap. Keeps all j with
    |r_ij| < r_i + r_j + skin; rows longer than neigh.shape[1] are counted but
    truncated (the caller grows the list and calls again)."""
    n = pk.shape[0]
    kmax = neigh.shape[1]
    h = box_h(box)
    sh = image_shifts(h)
    for i in prange(n):
        c = cell[i]
        rci = rank[c]
        ci0 = c % nc0
        ci1 = (c // nc0) % nc1
        ci2 = c // (nc0 * nc1)
        cnt = 0
        ri = pk[i, 3]
        xi0 = pk[i, 0]
        xi1 = pk[i, 1]
        xi2 = pk[i, 2]
        for dz in range(-1, 2):
            u2 = ci2 + dz
            n2 = -1 if u2 < 0 else (1 if u2 >= nc2 else 0)
            c2 = u2 - n2 * nc2
            for dy in range(-1, 2):
                u1 = ci1 + dy
                n1 = -1 if u1 < 0 else (1 if u1 >= nc1 else 0)
                c1 = u1 - n1 * nc1
                for dx in range(-1, 2):
                    u0 = ci0 + dx
                    n0 = -1 if u0 < 0 else (1 if u0 >= nc0 else 0)
                    c0 = u0 - n0 * nc0
                    rcc = rank[c0 + nc0 * (c1 + nc1 * c2)]
                    if rcc < rci:
                        continue
                    code = (n0 + 1) + 3 * (n1 + 1) + 9 * (n2 + 1)
                    s0 = sh[code, 0]
                    s1 = sh[code, 1]
                    s2 = sh[code, 2]
                    q0 = start[rcc]
                    if rcc == rci:
                        q0 = i + 1
                    for j in range(q0, start[rcc + 1]):
                        dxr = xi0 - (pk[j, 0] + s0)
                        dyr = xi1 - (pk[j, 1] + s1)
                        dzr = xi2 - (pk[j, 2] + s2)
                        cut = ri + pk[j, 3] + skin
                        if dxr * dxr + dyr * dyr + dzr * dzr < cut * cut:
                            if cnt < kmax:
                                neigh[i, cnt] = j
                                ncode[i, cnt] = code
                            cnt += 1
        nneigh[i] = cnt


@njit(cache=True)
def permute_rows(a, order):
    out = np.empty_like(a)
    for k in range(order.shape[0]):
        out[k] = a[order[k]]
    return out


@njit(parallel=True, cache=True)
def build_brute(pk, box, skin, neigh, ncode, nneigh):
    """Half list for small cells (fewer than 3 cells in some dimension): all j > i and
    all 27 images of j. The cell must be wider than the largest cut-off."""
    n = pk.shape[0]
    kmax = neigh.shape[1]
    h = box_h(box)
    sh = image_shifts(h)
    for i in prange(n):
        cnt = 0
        for j in range(i + 1, n):
            cut = pk[i, 3] + pk[j, 3] + skin
            for code in range(27):
                dxr = pk[i, 0] - (pk[j, 0] + sh[code, 0])
                dyr = pk[i, 1] - (pk[j, 1] + sh[code, 1])
                dzr = pk[i, 2] - (pk[j, 2] + sh[code, 2])
                if dxr * dxr + dyr * dyr + dzr * dzr < cut * cut:
                    if cnt < kmax:
                        neigh[i, cnt] = j
                        ncode[i, cnt] = code
                    cnt += 1
        nneigh[i] = cnt


@njit(cache=True)
def list_reach(off, nbr):
    """Largest j − i over the half list (rows i, partners j > i); 0 if empty."""
    n = off.shape[0] - 1
    reach = 0
    for i in range(n):
        for k in range(off[i], off[i + 1]):
            reach = max(reach, nbr[k] - i)
    return reach


@njit(cache=True)
def compact(neigh, ncode, nneigh):
    """Padded rows (N, K) → compressed rows: offsets (N+1), partners, image codes, and
    the row of every entry (what lets the pair loop run over a block's entries in one
    loop)."""
    n = nneigh.shape[0]
    off = np.empty(n + 1, np.int64)
    off[0] = 0
    for i in range(n):
        off[i + 1] = off[i] + nneigh[i]
    m = off[n]
    nbr = np.empty(m, np.int32)
    code = np.empty(m, np.int8)
    row = np.empty(m, np.int32)
    for i in range(n):
        o = off[i]
        for k in range(nneigh[i]):
            nbr[o + k] = neigh[i, k]
            code[o + k] = ncode[i, k]
            row[o + k] = i
    return off, nbr, code, row


@njit(parallel=True, cache=True)
def transfer_history(off, nbr, shear, old_off, old_nbr, old_shear, new2old):
    """Carry the shear history from the old list to the new one, keyed by particle pair
    (LAMMPS's fix neigh/history keys by partner tag). The old list is indexed by old
    particle indices, a pair in the row of its lower old index; ``new2old`` maps new
    indices to old ones. A pair stored in the opposite orientation gets the negated
    vector."""
    n = off.shape[0] - 1
    for a in prange(n):
        oa = new2old[a]
        for k in range(off[a], off[a + 1]):
            ob = new2old[nbr[k]]
            if oa < ob:
                row = oa
                other = ob
                sign = 1.0
            else:
                row = ob
                other = oa
                sign = -1.0
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for kk in range(old_off[row], old_off[row + 1]):
                if old_nbr[kk] == other:
                    s0 = sign * old_shear[kk, 0]
                    s1 = sign * old_shear[kk, 1]
                    s2 = sign * old_shear[kk, 2]
                    break
            shear[k, 0] = s0
            shear[k, 1] = s1
            shear[k, 2] = s2


@njit(cache=True)
def thread_bounds(off, nthreads):
    """Contiguous row blocks with about equal numbers of pairs (+ one per row)."""
    n = off.shape[0] - 1
    b = np.empty(nthreads + 1, np.int64)
    total = off[n] + n
    b[0] = 0
    t = 1
    for i in range(n):
        acc = off[i + 1] + i + 1
        while t < nthreads and acc * nthreads >= t * total:
            b[t] = i + 1
            t += 1
    while t < nthreads:
        b[t] = n
        t += 1
    b[nthreads] = n
    return b


# ==================================================================== contact forces
@njit(parallel=True, cache=True)
def pair_forces(pk, off, nbr, ncode, shear, shifts, kn, kt, gamman, gammat, xmu, dt, shearupdate,
                ft, buf, vir_t, bounds, reach, rowid):
    """Hookean spring-dashpot-slider with tangential history, term by term as LAMMPS
    ``pair gran/hooke/history`` (dampflag 1): normal force kn δ − m_eff γn v_n; shear
    history incremented by v_rel,t dt and then projected on the tangent plane (only
    when ``shearupdate``, i.e. not during a run's setup); tangential force
    −(kt ξ + m_eff γt v_rel,t) capped at μ |F_n| with the history rescaled to match.

    Reads the particles from ``pk`` (see :func:`pack`); writes ft = [f(3), torque(3)]
    (overwritten) and the per-thread virial ``vir_t[t]`` (xx yy zz xy xz yz, r_α F_β
    with r = x_i − x_j)."""
    nth = bounds.shape[0] - 1
    n = pk.shape[0]
    for t in prange(nth):
        lo = bounds[t]
        hi = bounds[t + 1]
        zeroed = lo
        if t < nth - 1:
            for i in range(hi, n):
                for c in range(6):
                    buf[t, i, c] = 0.0
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        v3 = 0.0
        v4 = 0.0
        v5 = 0.0
        # Rows are taken BLOCK at a time, in two flat loops with no branch that the
        # processor would mispredict often: about half the entries touch, and a branch
        # on it (or an inner loop per row, whose exit varies) would be mispredicted
        # every other entry; each misprediction throws away the partner loads in
        # flight, which is what a step costs once the data no longer fit in cache
        # (N = 1e5: 30 % of the pair loop).
        # 1. every entry of the block (row from ``rowid``): touching or not; the
        #    touching ones are listed, and a broken contact loses its history (a
        #    multiply by 1 leaves the others unchanged);
        # 2. the listed contacts.
        longest = 0
        for i in range(lo, hi):
            longest = max(longest, off[i + 1] - off[i])
        touching = np.empty(BLOCK * longest, np.int64)
        # the contact's row, copied beside its entry index (re-reading rowid[k] in pass 2
        # measured ~5 % slower at N = 1e5)
        rowof = np.empty(BLOCK * longest, np.int64)
        for b0 in range(lo, hi, BLOCK):
            b1 = min(b0 + BLOCK, hi)
            # the force rows are cleared just ahead of their first use (the block's
            # rows and the partners they reach), not in a pass of their own
            ztop = min(b1 + reach, hi)
            while zeroed < ztop:
                for c in range(6):
                    ft[zeroed, c] = 0.0
                zeroed += 1
            m = 0
            for k in range(off[b0], off[b1]):
                i = rowid[k]
                xtmp = pk[i, 0]
                ytmp = pk[i, 1]
                ztmp = pk[i, 2]
                radi = pk[i, 3]
                j = nbr[k]
                code = ncode[k]
                delx = xtmp - (pk[j, 0] + shifts[code, 0])
                dely = ytmp - (pk[j, 1] + shifts[code, 1])
                delz = ztmp - (pk[j, 2] + shifts[code, 2])
                rsq = delx * delx + dely * dely + delz * delz
                radsum = radi + pk[j, 3]
                inside = rsq < radsum * radsum
                touching[m] = k
                rowof[m] = i
                m += inside
                keep = 1.0 if inside else 0.0
                shear[k, 0] *= keep
                shear[k, 1] *= keep
                shear[k, 2] *= keep
            for q in range(m):
                k = touching[q]
                i = rowof[q]
                xtmp = pk[i, 0]
                ytmp = pk[i, 1]
                ztmp = pk[i, 2]
                radi = pk[i, 3]
                vix = pk[i, 4]
                viy = pk[i, 5]
                viz = pk[i, 6]
                mi = pk[i, 7]
                wix = radi * pk[i, 8]
                wiy = radi * pk[i, 9]
                wiz = radi * pk[i, 10]
                j = nbr[k]
                code = ncode[k]
                delx = xtmp - (pk[j, 0] + shifts[code, 0])
                dely = ytmp - (pk[j, 1] + shifts[code, 1])
                delz = ztmp - (pk[j, 2] + shifts[code, 2])
                rsq = delx * delx + dely * dely + delz * delz
                radj = pk[j, 3]
                radsum = radi + radj
                r = math.sqrt(rsq)
                rinv = 1.0 / r
                rsqinv = 1.0 / rsq
                # relative translational velocity
                vr1 = vix - pk[j, 4]
                vr2 = viy - pk[j, 5]
                vr3 = viz - pk[j, 6]
                # normal component
                vnnr = vr1 * delx + vr2 * dely + vr3 * delz
                vn1 = delx * vnnr * rsqinv
                vn2 = dely * vnnr * rsqinv
                vn3 = delz * vnnr * rsqinv
                # tangential component
                vt1 = vr1 - vn1
                vt2 = vr2 - vn2
                vt3 = vr3 - vn3
                # relative rotational velocity
                wr1 = (wix + radj * pk[j, 8]) * rinv
                wr2 = (wiy + radj * pk[j, 9]) * rinv
                wr3 = (wiz + radj * pk[j, 10]) * rinv
                mj = pk[j, 7]
                meff = mi * mj / (mi + mj)
                # normal force = Hookean contact + normal velocity damping
                damp = meff * gamman * vnnr * rsqinv
                ccel = kn * (radsum - r) * rinv - damp
                # relative tangential velocity at the contact
                vtr1 = vt1 - (delz * wr2 - dely * wr3)
                vtr2 = vt2 - (delx * wr3 - delz * wr1)
                vtr3 = vt3 - (dely * wr1 - delx * wr2)
                # shear history: increment, then rotate onto the tangent plane
                sh0 = shear[k, 0]
                sh1 = shear[k, 1]
                sh2 = shear[k, 2]
                if shearupdate:
                    sh0 += vtr1 * dt
                    sh1 += vtr2 * dt
                    sh2 += vtr3 * dt
                shrmag = math.sqrt(sh0 * sh0 + sh1 * sh1 + sh2 * sh2)
                rsht = sh0 * delx + sh1 * dely + sh2 * delz
                rsht *= rsqinv
                if shearupdate:
                    sh0 -= rsht * delx
                    sh1 -= rsht * dely
                    sh2 -= rsht * delz
                # tangential force = shear spring + tangential velocity damping
                fs1 = -(kt * sh0 + meff * gammat * vtr1)
                fs2 = -(kt * sh1 + meff * gammat * vtr2)
                fs3 = -(kt * sh2 + meff * gammat * vtr3)
                # Coulomb cap, with the history rescaled to match
                fs = math.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
                fn = xmu * abs(ccel * r)
                if fs > fn:
                    if shrmag != 0.0:
                        sh0 = (fn / fs) * (sh0 + meff * gammat * vtr1 / kt) - meff * gammat * vtr1 / kt
                        sh1 = (fn / fs) * (sh1 + meff * gammat * vtr2 / kt) - meff * gammat * vtr2 / kt
                        sh2 = (fn / fs) * (sh2 + meff * gammat * vtr3 / kt) - meff * gammat * vtr3 / kt
                        fs1 *= fn / fs
                        fs2 *= fn / fs
                        fs3 *= fn / fs
                    else:
                        fs1 = 0.0
                        fs2 = 0.0
                        fs3 = 0.0
                shear[k, 0] = sh0
                shear[k, 1] = sh1
                shear[k, 2] = sh2
                # forces and torques
                fx = delx * ccel + fs1
                fy = dely * ccel + fs2
                fz = delz * ccel + fs3
                tor1 = rinv * (dely * fs3 - delz * fs2)
                tor2 = rinv * (delz * fs1 - delx * fs3)
                tor3 = rinv * (delx * fs2 - dely * fs1)
                ft[i, 0] += fx
                ft[i, 1] += fy
                ft[i, 2] += fz
                ft[i, 3] -= radi * tor1
                ft[i, 4] -= radi * tor2
                ft[i, 5] -= radi * tor3
                if j < hi:
                    ft[j, 0] -= fx
                    ft[j, 1] -= fy
                    ft[j, 2] -= fz
                    ft[j, 3] -= radj * tor1
                    ft[j, 4] -= radj * tor2
                    ft[j, 5] -= radj * tor3
                else:
                    buf[t, j, 0] -= fx
                    buf[t, j, 1] -= fy
                    buf[t, j, 2] -= fz
                    buf[t, j, 3] -= radj * tor1
                    buf[t, j, 4] -= radj * tor2
                    buf[t, j, 5] -= radj * tor3
                v0 += delx * fx
                v1 += dely * fy
                v2 += delz * fz
                v3 += delx * fy
                v4 += delx * fz
                v5 += dely * fz
        vir_t[t, 0] = v0
        vir_t[t, 1] = v1
        vir_t[t, 2] = v2
        vir_t[t, 3] = v3
        vir_t[t, 4] = v4
        vir_t[t, 5] = v5
    if nth > 1:
        for i in prange(bounds[1], n):
            for t in range(nth - 1):
                if i < bounds[t + 1]:
                    break
                for c in range(6):
                    ft[i, c] += buf[t, i, c]


@njit(cache=True)
def contact_rows(pk, off, nbr, ncode, shear, shifts, kn, kt, gamman, gammat, xmu):
    """The contacts of the current list as LAMMPS's ``compute pair/local dist force p1
    p2 p3 p4`` reports them (PairGranHookeHistory::single): for each touching pair
    (i, j, dist, r·ccel, fs on i (3), |fs|), the shear vector neither incremented nor
    rotated, the Coulomb-capped force."""
    n = pk.shape[0]
    x = pk[:, 0:3]
    rad = pk[:, 3]
    v = pk[:, 4:7]
    mass = pk[:, 7]
    om = pk[:, 8:11]
    total = off[n]
    ii = np.empty(total, np.int64)
    jj = np.empty(total, np.int64)
    vals = np.empty((total, 6))
    m = 0
    for i in range(n):
        radi = rad[i]
        for k in range(off[i], off[i + 1]):
            j = nbr[k]
            code = ncode[k]
            delx = x[i, 0] - (x[j, 0] + shifts[code, 0])
            dely = x[i, 1] - (x[j, 1] + shifts[code, 1])
            delz = x[i, 2] - (x[j, 2] + shifts[code, 2])
            rsq = delx * delx + dely * dely + delz * delz
            radj = rad[j]
            radsum = radi + radj
            if rsq >= radsum * radsum:
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = 1.0 / rsq
            vr1 = v[i, 0] - v[j, 0]
            vr2 = v[i, 1] - v[j, 1]
            vr3 = v[i, 2] - v[j, 2]
            vnnr = vr1 * delx + vr2 * dely + vr3 * delz
            vn1 = delx * vnnr * rsqinv
            vn2 = dely * vnnr * rsqinv
            vn3 = delz * vnnr * rsqinv
            vt1 = vr1 - vn1
            vt2 = vr2 - vn2
            vt3 = vr3 - vn3
            wr1 = (radi * om[i, 0] + radj * om[j, 0]) * rinv
            wr2 = (radi * om[i, 1] + radj * om[j, 1]) * rinv
            wr3 = (radi * om[i, 2] + radj * om[j, 2]) * rinv
            meff = mass[i] * mass[j] / (mass[i] + mass[j])
            damp = meff * gamman * vnnr * rsqinv
            ccel = kn * (radsum - r) * rinv - damp
            vtr1 = vt1 - (delz * wr2 - dely * wr3)
            vtr2 = vt2 - (delx * wr3 - delz * wr1)
            vtr3 = vt3 - (dely * wr1 - delx * wr2)
            sh0 = shear[k, 0]
            sh1 = shear[k, 1]
            sh2 = shear[k, 2]
            shrmag = math.sqrt(sh0 * sh0 + sh1 * sh1 + sh2 * sh2)
            fs1 = -(kt * sh0 + meff * gammat * vtr1)
            fs2 = -(kt * sh1 + meff * gammat * vtr2)
            fs3 = -(kt * sh2 + meff * gammat * vtr3)
            fs = math.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
            fn = xmu * abs(ccel * r)
            if fs > fn:
                if shrmag != 0.0:
                    fs1 *= fn / fs
                    fs2 *= fn / fs
                    fs3 *= fn / fs
                    fs *= fn / fs
                else:
                    fs1 = 0.0
                    fs2 = 0.0
                    fs3 = 0.0
                    fs = 0.0
            ii[m] = i
            jj[m] = j
            vals[m, 0] = r
            vals[m, 1] = r * ccel
            vals[m, 2] = fs1
            vals[m, 3] = fs2
            vals[m, 4] = fs3
            vals[m, 5] = fs
            m += 1
    return ii[:m], jj[:m], vals[:m]


# ==================================================================== barostat (scalar)
@njit(cache=True)
def couple(bs, ptensor, pcur):
    """LAMMPS FixNH::couple: the barostatted pressure in Voigt order. ``ptensor`` is
    (xx, yy, zz, xy, xz, yz) as compute pressure gives it."""
    if bs[PCOUPLE] == 1.0:
        ave = 1.0 / 3.0 * (ptensor[0] + ptensor[1] + ptensor[2])
        pcur[0] = ave
        pcur[1] = ave
        pcur[2] = ave
    else:
        pcur[0] = ptensor[0]
        pcur[1] = ptensor[1]
        pcur[2] = ptensor[2]
    pcur[3] = ptensor[5]
    pcur[4] = ptensor[4]
    pcur[5] = ptensor[3]


@njit(cache=True)
def compute_deviatoric(bs, h, fdev):
    """fdev = h σ hᵀ (upper triangle, Voigt): the Parrinello–Rahman strain-energy force
    for a non-hydrostatic target; σ = V0 h0⁻¹ (P_a − p_hydro I) h0⁻ᵀ."""
    H = np.zeros((3, 3))
    H[0, 0] = h[0]
    H[1, 1] = h[1]
    H[2, 2] = h[2]
    H[1, 2] = h[3]
    H[0, 2] = h[4]
    H[0, 1] = h[5]
    S = np.empty((3, 3))
    S[0, 0] = bs[SIG + 0]
    S[1, 1] = bs[SIG + 1]
    S[2, 2] = bs[SIG + 2]
    S[1, 2] = S[2, 1] = bs[SIG + 3]
    S[0, 2] = S[2, 0] = bs[SIG + 4]
    S[0, 1] = S[1, 0] = bs[SIG + 5]
    M = H @ S @ H.T
    fdev[0] = M[0, 0]
    fdev[1] = M[1, 1]
    fdev[2] = M[2, 2]
    fdev[3] = M[1, 2]
    fdev[4] = M[0, 2]
    fdev[5] = M[0, 1]


@njit(cache=True)
def nh_omega_dot(bs, h, pcur, mvv_diag_sum, dthalf):
    """Half-step update of the cell velocity (LAMMPS FixNH::nh_omega_dot with mtk yes,
    pchain 0): dω/dt = [(P_int − P_a) V − h Σ hᵀ + (1/N_f)Σ m v² ] / W, times the drag
    factor; then mtk_term2 = Σ_diag ω / (pdim N)."""
    vol = h[0] * h[1] * h[2]
    fdev = np.zeros(6)
    if bs[DEVIA] != 0.0:
        compute_deviatoric(bs, h, fdev)
    natoms = bs[NATOMS]
    pdim = bs[PDIM]
    mtk_term1 = mvv_diag_sum / (pdim * natoms)
    for i in range(3):
        if bs[PF + i] != 0.0:
            f_omega = (pcur[i] - bs[PHYD]) * vol / bs[WM + i] + mtk_term1 / bs[WM + i]
            if bs[DEVIA] != 0.0:
                f_omega -= fdev[i] / bs[WM + i]
            bs[OD + i] += f_omega * dthalf
            bs[OD + i] *= bs[PDRAG]
    mtk2 = 0.0
    for i in range(3):
        if bs[PF + i] != 0.0:
            mtk2 += bs[OD + i]
    if pdim > 0:
        mtk2 /= pdim * natoms
    bs[MTK2] = mtk2
    if bs[PSTYLE] == TRICLINIC:
        for i in range(3, 6):
            if bs[PF + i] != 0.0:
                f_omega = pcur[i] * vol / bs[WM + i]
                if bs[DEVIA] != 0.0:
                    f_omega -= fdev[i] / bs[WM + i]
                bs[OD + i] += f_omega * dthalf
                bs[OD + i] *= bs[PDRAG]


@njit(cache=True)
def remap_box(bs, box, dto):
    """Half-step change of the cell, h' = exp(ω̇ dt/2) h (LAMMPS FixNH::remap: tilts
    in two symmetric halves around the scaling of the diagonal about the fixed point;
    the tilt updates use the diagonal of the cell before this call). Returns False if a
    tilt exceeds 1.5 cell lengths (LAMMPS's error)."""
    od = bs[OD:OD + 6]
    for i in range(6):
        bs[OM + i] += dto * od[i]
    h = box_h(box)
    dto2 = dto / 2.0
    dto4 = dto / 4.0
    dto8 = dto / 8.0
    tri = bs[PSTYLE] == TRICLINIC
    for half in range(2):
        if half == 1:
            # scale the diagonal about the fixed point
            for k in range(3):
                if bs[PF + k] != 0.0:
                    expfac = math.exp(dto * od[k])
                    fp = bs[FP + k]
                    box[k] = (box[k] - fp) * expfac + fp
                    box[3 + k] = (box[3 + k] - fp) * expfac + fp
        if tri:
            if bs[PF + 4] != 0.0:
                expfac = math.exp(dto8 * od[0])
                h[4] *= expfac
                h[4] += dto4 * (od[5] * h[3] + od[4] * h[2])
                h[4] *= expfac
            if bs[PF + 3] != 0.0:
                expfac = math.exp(dto4 * od[1])
                h[3] *= expfac
                h[3] += dto2 * (od[3] * h[2])
                h[3] *= expfac
            if bs[PF + 5] != 0.0:
                expfac = math.exp(dto4 * od[0])
                h[5] *= expfac
                h[5] += dto2 * (od[5] * h[1])
                h[5] *= expfac
            if bs[PF + 4] != 0.0:
                expfac = math.exp(dto8 * od[0])
                h[4] *= expfac
                h[4] += dto4 * (od[5] * h[3] + od[4] * h[2])
                h[4] *= expfac
    box[6] = h[3]
    box[7] = h[4]
    box[8] = h[5]
    xprd = box[3] - box[0]
    yprd = box[4] - box[1]
    if (box[6] < -1.5 * yprd or box[6] > 1.5 * yprd or box[7] < -1.5 * xprd
            or box[7] > 1.5 * xprd or box[8] < -1.5 * xprd or box[8] > 1.5 * xprd):
        return False
    return True


# ==================================================================== integration
@njit(parallel=True, cache=True)
def first_half(pk, ft, xhold, dtf, dtv, fac, od, tri, box0, box1, box2, baro, aff):
    """initial_integrate of fix nph/sphere (``baro``) or nve/sphere, fused per particle:
    nh_v_press, nve_v (v and ω), then positions remapped with the cell by half a step,
    advanced by dt, remapped by the second half. Returns the largest squared
    non-affine displacement: |x − (F x_hold + t)|², ``aff`` = F (3×3, row-major), t (3)
    the affine map of the cell since the last neighbour build (see :func:`affine_map`)."""
    n = pk.shape[0]
    dtfrot = dtf / INERTIA
    dthalf = 0.5 * dtv
    ha = box_h(box0)
    hia = h_inverse(ha)
    hb = box_h(box1)
    hib = h_inverse(hb)
    hc = box_h(box2)
    maxd = 0.0
    for i in prange(n):
        v0 = pk[i, 4]
        v1 = pk[i, 5]
        v2 = pk[i, 6]
        if baro:
            v0 *= fac[0]
            v1 *= fac[1]
            v2 *= fac[2]
            if tri:
                v0 += -dthalf * (v1 * od[5] + v2 * od[4])
                v1 += -dthalf * v2 * od[3]
            v0 *= fac[0]
            v1 *= fac[1]
            v2 *= fac[2]
        ri = pk[i, 3]
        m = pk[i, 7]
        dtfm = dtf / m
        v0 += dtfm * ft[i, 0]
        v1 += dtfm * ft[i, 1]
        v2 += dtfm * ft[i, 2]
        pk[i, 4] = v0
        pk[i, 5] = v1
        pk[i, 6] = v2
        dtirot = dtfrot / (ri * ri * m)
        pk[i, 8] += dtirot * ft[i, 3]
        pk[i, 9] += dtirot * ft[i, 4]
        pk[i, 10] += dtirot * ft[i, 5]
        x0 = pk[i, 0]
        x1 = pk[i, 1]
        x2 = pk[i, 2]
        if baro:
            d0 = x0 - box0[0]
            d1 = x1 - box0[1]
            d2 = x2 - box0[2]
            l0 = hia[0] * d0 + hia[5] * d1 + hia[4] * d2
            l1 = hia[1] * d1 + hia[3] * d2
            l2 = hia[2] * d2
            x0 = hb[0] * l0 + hb[5] * l1 + hb[4] * l2 + box1[0]
            x1 = hb[1] * l1 + hb[3] * l2 + box1[1]
            x2 = hb[2] * l2 + box1[2]
        x0 += dtv * v0
        x1 += dtv * v1
        x2 += dtv * v2
        if baro:
            d0 = x0 - box1[0]
            d1 = x1 - box1[1]
            d2 = x2 - box1[2]
            l0 = hib[0] * d0 + hib[5] * d1 + hib[4] * d2
            l1 = hib[1] * d1 + hib[3] * d2
            l2 = hib[2] * d2
            x0 = hc[0] * l0 + hc[5] * l1 + hc[4] * l2 + box2[0]
            x1 = hc[1] * l1 + hc[3] * l2 + box2[1]
            x2 = hc[2] * l2 + box2[2]
        pk[i, 0] = x0
        pk[i, 1] = x1
        pk[i, 2] = x2
        y0 = xhold[i, 0]
        y1 = xhold[i, 1]
        y2 = xhold[i, 2]
        e0 = x0 - (aff[0] * y0 + aff[1] * y1 + aff[2] * y2 + aff[9])
        e1 = x1 - (aff[3] * y0 + aff[4] * y1 + aff[5] * y2 + aff[10])
        e2 = x2 - (aff[6] * y0 + aff[7] * y1 + aff[8] * y2 + aff[11])
        maxd = max(maxd, e0 * e0 + e1 * e1 + e2 * e2)
    return maxd


@njit(parallel=True, cache=True)
def second_half(pk, ft, dtf, dtv, fac, od, tri, baro, out):
    """final_integrate: nve_v (v and ω), then nh_v_press; returns in ``out`` the kinetic
    tensor of compute temp/sphere (translational + rotational, xx yy zz xy xz yz)."""
    n = pk.shape[0]
    dtfrot = dtf / INERTIA
    dthalf = 0.5 * dtv
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    t3 = 0.0
    t4 = 0.0
    t5 = 0.0
    for i in prange(n):
        ri = pk[i, 3]
        m = pk[i, 7]
        dtfm = dtf / m
        v0 = pk[i, 4] + dtfm * ft[i, 0]
        v1 = pk[i, 5] + dtfm * ft[i, 1]
        v2 = pk[i, 6] + dtfm * ft[i, 2]
        dtirot = dtfrot / (ri * ri * m)
        w0 = pk[i, 8] + dtirot * ft[i, 3]
        w1 = pk[i, 9] + dtirot * ft[i, 4]
        w2 = pk[i, 10] + dtirot * ft[i, 5]
        pk[i, 8] = w0
        pk[i, 9] = w1
        pk[i, 10] = w2
        if baro:
            v0 *= fac[0]
            v1 *= fac[1]
            v2 *= fac[2]
            if tri:
                v0 += -dthalf * (v1 * od[5] + v2 * od[4])
                v1 += -dthalf * v2 * od[3]
            v0 *= fac[0]
            v1 *= fac[1]
            v2 *= fac[2]
        pk[i, 4] = v0
        pk[i, 5] = v1
        pk[i, 6] = v2
        inert = INERTIA * m * ri * ri
        t0 += m * v0 * v0 + inert * w0 * w0
        t1 += m * v1 * v1 + inert * w1 * w1
        t2 += m * v2 * v2 + inert * w2 * w2
        t3 += m * v0 * v1 + inert * w0 * w1
        t4 += m * v0 * v2 + inert * w0 * w2
        t5 += m * v1 * v2 + inert * w1 * w2
    out[0] = t0
    out[1] = t1
    out[2] = t2
    out[3] = t3
    out[4] = t4
    out[5] = t5


@njit(parallel=True, cache=True)
def kinetic_tensors(pk, trans, sphere):
    """Translational kinetic tensor Σ m v_α v_β (compute temp) and the temp/sphere one
    (plus Σ I ω_α ω_β), xx yy zz xy xz yz."""
    n = pk.shape[0]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    a5 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    b3 = 0.0
    b4 = 0.0
    b5 = 0.0
    for i in prange(n):
        m = pk[i, 7]
        ri = pk[i, 3]
        v0 = pk[i, 4]
        v1 = pk[i, 5]
        v2 = pk[i, 6]
        w0 = pk[i, 8]
        w1 = pk[i, 9]
        w2 = pk[i, 10]
        inert = INERTIA * m * ri * ri
        a0 += m * v0 * v0
        a1 += m * v1 * v1
        a2 += m * v2 * v2
        a3 += m * v0 * v1
        a4 += m * v0 * v2
        a5 += m * v1 * v2
        b0 += inert * w0 * w0
        b1 += inert * w1 * w1
        b2 += inert * w2 * w2
        b3 += inert * w0 * w1
        b4 += inert * w0 * w2
        b5 += inert * w1 * w2
    trans[0] = a0
    trans[1] = a1
    trans[2] = a2
    trans[3] = a3
    trans[4] = a4
    trans[5] = a5
    sphere[0] = a0 + b0
    sphere[1] = a1 + b1
    sphere[2] = a2 + b2
    sphere[3] = a3 + b3
    sphere[4] = a4 + b4
    sphere[5] = a5 + b5


@njit(cache=True)
def press_factors(bs, dt4, fac):
    for k in range(3):
        fac[k] = math.exp(-dt4 * (bs[OD + k] + bs[MTK2]))


@njit(cache=True)
def affine_map(box, box_hold, aff):
    """The affine map x -> F x + t that carries the cell ``box_hold`` (at the last
    neighbour build) onto ``box``: F = h h_hold⁻¹, t = lo − F lo_hold; written to ``aff``
    (F row-major, then t). Returns ‖F − I‖ (Frobenius norm)."""
    h = box_h(box)
    g = h_inverse(box_h(box_hold))
    # upper-triangular 3x3 from Voigt [xx yy zz yz xz xy]
    a00, a11, a22, a12, a02, a01 = h[0], h[1], h[2], h[3], h[4], h[5]
    b00, b11, b22, b12, b02, b01 = g[0], g[1], g[2], g[3], g[4], g[5]
    f00 = a00 * b00
    f01 = a00 * b01 + a01 * b11
    f02 = a00 * b02 + a01 * b12 + a02 * b22
    f11 = a11 * b11
    f12 = a11 * b12 + a12 * b22
    f22 = a22 * b22
    aff[0], aff[1], aff[2] = f00, f01, f02
    aff[3], aff[4], aff[5] = 0.0, f11, f12
    aff[6], aff[7], aff[8] = 0.0, 0.0, f22
    aff[9] = box[0] - (f00 * box_hold[0] + f01 * box_hold[1] + f02 * box_hold[2])
    aff[10] = box[1] - (f11 * box_hold[1] + f12 * box_hold[2])
    aff[11] = box[2] - f22 * box_hold[2]
    return math.sqrt((f00 - 1.0) ** 2 + (f11 - 1.0) ** 2 + (f22 - 1.0) ** 2 + f01 * f01 + f02 * f02
                     + f12 * f12)


@njit(cache=True)
def affine_delta(strain, skin, radsum_max):
    """Allowed squared non-affine displacement before the half list may miss a contact.

    A pair left out at the last build had |r⁰| ≥ R + skin (R = r_i + r_j); now
    r = F r⁰ + u_i − u_j, so |r| ≥ σ_min(F) (R + skin) − 2 u_max, and σ_min(F) ≥ 1 − ‖F − I‖.
    The pair cannot touch while 2 u_max ≤ σ skin − max(0, 1 − σ) R_max. Unlike LAMMPS's
    check (the cell corners' moves subtracted from the skin, which grow with the cell
    size), this does not depend on N: the affine part of the motion does not bring
    particles together."""
    sig = 1.0 - strain
    delta = 0.5 * (sig * skin - max(0.0, 1.0 - sig) * radsum_max)
    if delta < 0.0:
        delta = 0.0
    return delta * delta


@njit(cache=True)
def advance(pk, ft, box, bs, off, nbr, ncode, shear, xhold,
            box_hold, bounds, reach, rowid, buf, vir_t, virial, ksph, prm, nsteps, pending,
            step0, every, thermo):
    """Run up to ``nsteps`` velocity-Verlet steps (LAMMPS Verlet with fix nph/sphere or
    fix nve/sphere). Returns (status, steps done, thermo rows written).

    ``pending``: the previous call stopped after the first half of a step because the
    neighbour list had to be rebuilt; finish that step first. A step whose first half
    moves a particle more than allowed stops with ST_REBUILD before its forces.

    prm = [kn, kt, gamman, gammat, xmu, dt, skin, R_max] (R_max: the largest r_i + r_j);
    ``box_hold``: the cell at the last neighbour build (see :func:`affine_delta`). ``virial`` and ``ksph`` (the
    temp/sphere kinetic tensor) hold the values of the last force evaluation / final
    half step on entry and on exit. Thermo rows (step, ke, P (6), vol) are written at
    steps that are multiples of ``every``.
    """
    kn = prm[0]
    kt = prm[1]
    gamman = prm[2]
    gammat = prm[3]
    xmu = prm[4]
    dt = prm[5]
    skin = prm[6]
    radsum_max = prm[7]
    aff = np.zeros(12)
    dtf = 0.5 * dt
    dthalf = 0.5 * dt
    dt4 = 0.25 * dt
    baro = bs[ACTIVE] != 0.0
    tri = bs[PSTYLE] == TRICLINIC
    nth = vir_t.shape[0]
    fac = np.ones(3)
    od = np.zeros(6)
    pten = np.empty(6)
    pcur = np.empty(6)
    trans = np.empty(6)
    sph = np.empty(6)
    nrows = 0
    done = 0
    update = nsteps > 0  # a typed (non-literal) True: the same specialisation as setup's call
    while done < nsteps:
        if not pending:
            box0 = box.copy()
            if baro:
                # pressure from the last forces and the current velocities
                h = box_h(box)
                vol = h[0] * h[1] * h[2]
                for k in range(6):
                    pten[k] = (ksph[k] + virial[k]) / vol
                couple(bs, pten, pcur)
                nh_omega_dot(bs, h, pcur, ksph[0] + ksph[1] + ksph[2], dthalf)
                press_factors(bs, dt4, fac)
                for k in range(6):
                    od[k] = bs[OD + k]
                if not remap_box(bs, box, dthalf):
                    return ST_TILT, done, nrows
            box1 = box.copy()
            if baro:
                if not remap_box(bs, box, dthalf):
                    return ST_TILT, done, nrows
            box2 = box.copy()
            strain = affine_map(box2, box_hold, aff)
            maxd = first_half(pk, ft, xhold, dtf, dt, fac, od, tri, box0, box1, box2, baro, aff)
            if not math.isfinite(maxd):
                return ST_NONFINITE, done, nrows
            if maxd > affine_delta(strain, skin, radsum_max):
                return ST_REBUILD, done, nrows
        pending = False
        h = box_h(box)
        shifts = image_shifts(h)
        pair_forces(pk, off, nbr, ncode, shear, shifts,
                    kn, kt, gamman, gammat, xmu, dt, update, ft, buf, vir_t, bounds, reach, rowid)
        for k in range(6):
            s = 0.0
            for t in range(nth):
                s += vir_t[t, k]
            virial[k] = s
        if baro:
            press_factors(bs, dt4, fac)
            for k in range(6):
                od[k] = bs[OD + k]
        second_half(pk, ft, dtf, dt, fac, od, tri, baro, ksph)
        if baro:
            vol = h[0] * h[1] * h[2]
            for k in range(6):
                pten[k] = (ksph[k] + virial[k]) / vol
            couple(bs, pten, pcur)
            nh_omega_dot(bs, h, pcur, ksph[0] + ksph[1] + ksph[2], dthalf)
        done += 1
        step = step0 + done
        if step % every == 0:
            kinetic_tensors(pk, trans, sph)
            vol = h[0] * h[1] * h[2]
            thermo[nrows, 0] = step
            thermo[nrows, 1] = 0.5 * (trans[0] + trans[1] + trans[2])
            for k in range(6):
                thermo[nrows, 2 + k] = (trans[k] + virial[k]) / vol
            thermo[nrows, 8] = vol
            nrows += 1
    return ST_DONE, done, nrows
