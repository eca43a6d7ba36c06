/* Compiled kernels of the analysis core: the contact search of a frame (cell lists in a
 * periodic, possibly triclinic cell) and the iterated removal of under-coordinated particles.
 *
 * Why compiled code and not a library: scipy's k-d tree (cKDTree) handles only orthogonal
 * periodic boxes, so a triclinic cell needs ghost images built in Python, and importing
 * scipy.spatial costs more (0.45 s) than the whole search below; numba would compile or
 * load a cached kernel at every start (0.4 s import + 0.5 s load). A command that analyses
 * one frame pays start-up once, so these kernels are plain C, built with the package and
 * called through the buffer protocol (no numpy headers needed). jamanalysis.contacts keeps
 * the k-d tree path for installs without a compiler and for cells thinner than three
 * search cells; the tests compare the two.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static int
get_buf(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t need, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->len < need) {
        PyErr_Format(PyExc_ValueError, "%s: buffer of %zd bytes, need %zd", name, view->len, need);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The search proper, over the cell slabs cx in [x0, x1), into a growing buffer. */
typedef struct {
    const double *sx;      /* per particle in cell order: pos (3), wrap (3), radius */
    const int64_t *order;  /* row of the q-th particle in cell order */
    const int64_t *start;  /* first particle of each cell, ntot + 1 entries */
    const int64_t *nc;
    const int32_t *per;
    const double *h;
    double band;
    int64_t x0, x1;
    int64_t *oi, *oj;      /* this slab's region of the output */
    double *od;
    Py_ssize_t size, cap;  /* pairs found (all counted), room in the region */
} slab_job;

static void *
search_slabs(void *arg)
{
    slab_job *J = arg;
    const double *sx = J->sx, *h = J->h;
    const int64_t *nc = J->nc, *start = J->start, *order = J->order;
    const int32_t *per = J->per;
    for (int64_t cx = J->x0; cx < J->x1; cx++)
    for (int64_t cy = 0; cy < nc[1]; cy++)
    for (int64_t cz = 0; cz < nc[2]; cz++) {
        int64_t c0 = (cx * nc[1] + cy) * nc[2] + cz;
        /* the 13 forward neighbours and the cell itself: each pair once */
        for (int off = 13; off < 27; off++) {
            int dv[3] = {off / 9 - 1, (off / 3) % 3 - 1, off % 3 - 1};
            int64_t cc[3] = {cx + dv[0], cy + dv[1], cz + dv[2]};
            double img[3] = {0.0, 0.0, 0.0};
            int skip = 0;
            for (int d = 0; d < 3; d++) {
                if (cc[d] < 0 || cc[d] >= nc[d]) {
                    if (!per[d]) { skip = 1; break; }
                    img[d] = cc[d] < 0 ? -1.0 : 1.0;
                    cc[d] = cc[d] < 0 ? cc[d] + nc[d] : cc[d] - nc[d];
                }
            }
            if (skip) continue;
            int64_t c1 = (cc[0] * nc[1] + cc[1]) * nc[2] + cc[2];
            for (int64_t qa = start[c0]; qa < start[c0 + 1]; qa++) {
                const double *A = sx + 7 * qa;
                for (int64_t qb = (off == 13 ? qa + 1 : start[c1]); qb < start[c1 + 1]; qb++) {
                    const double *B = sx + 7 * qb;
                    /* b's image at s_b + img (fractional): pos_a - pos_b - h k is the
                     * separation through it, k = wrap_a - wrap_b + img */
                    double k0 = A[3] - B[3] + img[0], k1 = A[4] - B[4] + img[1], k2 = A[5] - B[5] + img[2];
                    double dx = A[0] - B[0], dy = A[1] - B[1], dz = A[2] - B[2];
                    if (k0 != 0.0 || k1 != 0.0 || k2 != 0.0) {
                        dx -= h[0] * k0 + h[1] * k1 + h[2] * k2;
                        dy -= h[3] * k0 + h[4] * k1 + h[5] * k2;
                        dz -= h[6] * k0 + h[7] * k1 + h[8] * k2;
                    }
                    double r = A[6] + B[6] + J->band;
                    double d2 = dx * dx + dy * dy + dz * dz;
                    if (d2 < r * r) {
                        Py_ssize_t f = J->size++;
                        if (f >= J->cap) continue;  /* counted only: the caller asks again */
                        int64_t ia = order[qa], ib = order[qb];
                        if (ia < ib) {
                            J->oi[f] = ia; J->oj[f] = ib;
                            J->od[3 * f] = dx; J->od[3 * f + 1] = dy; J->od[3 * f + 2] = dz;
                        } else {
                            J->oi[f] = ib; J->oj[f] = ia;
                            J->od[3 * f] = -dx; J->od[3 * f + 1] = -dy; J->od[3 * f + 2] = -dz;
                        }
                    }
                }
            }
        }
    }
    return NULL;
}

#define MAX_THREADS 64

/* pairs(pos, s, wrap, radii, h, per, ncell, lo, span, band, out_i, out_j, out_d, threads) -> count
 *
 * pos   (n, 3) float64  positions as read
 * s     (n, 3) float64  fractional coordinates, wrapped into [0, 1) along periodic dimensions
 * wrap  (n, 3) float64  integer image counts taken off by the wrap: pos = origin + h (s + wrap)
 * radii (n,)   float64
 * h     (3, 3) float64  row-major, columns are the cell edge vectors
 * per   (3,)   int32    1 for a periodic dimension
 * ncell (3,)   int64    cells per dimension (>= 3 along periodic ones)
 * lo, span (3,) float64 the fractional range the cells cover per dimension
 * band  float           pairs with |d| < R_i + R_j + band are listed
 * out_i, out_j (cap,) int64, out_d (cap, 3) float64: the pairs, i < j, d = minimum image of
 *       pos_i - pos_j (the image through which the cells found them)
 * threads  int          threads to search with (slabs of cells, balanced by particles);
 *       the pairs come in the same order whatever the number
 *
 * Each slab writes into its share of the output (cap split in proportion to the slabs'
 * particles), and the shares are closed up at the end. Returns the number of pairs found,
 * or, when a share was too small, a number larger than cap: the room to call again with
 * (the output then holds nothing usable).
 */
static PyObject *
pairs(PyObject *self, PyObject *args)
{
    PyObject *o[12];
    double band;
    int threads = 1;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOdOOO|i", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7], &o[8], &band, &o[9], &o[10], &o[11], &threads))
        return NULL;
    Py_buffer b[12];
    int nb = 0;
    PyObject *result = NULL;
    int64_t *cell = NULL, *start = NULL, *order = NULL, *fill = NULL;
    double *sx = NULL;
    slab_job jobs[MAX_THREADS];
    int njobs = 0;
    memset(jobs, 0, sizeof(jobs));

    if (get_buf(o[0], &b[0], 0, 0, "pos") < 0) goto done;
    nb++;
    Py_ssize_t n = b[0].len / (3 * (Py_ssize_t)sizeof(double));
    const char *names[12] = {"pos", "s", "wrap", "radii", "h", "per", "ncell", "lo", "span",
                             "out_i", "out_j", "out_d"};
    Py_ssize_t need[12] = {0, 24 * n, 24 * n, 8 * n, 72, 12, 24, 24, 24, 0, 0, 0};
    for (int k = 1; k < 12; k++) {
        if (get_buf(o[k], &b[k], k >= 9, need[k], names[k]) < 0) goto done;
        nb++;
    }
    const double *pos = b[0].buf, *s = b[1].buf, *wrap = b[2].buf, *rad = b[3].buf, *h = b[4].buf;
    const int32_t *per = b[5].buf;
    const int64_t *nc = b[6].buf;
    const double *lo = b[7].buf, *span = b[8].buf;
    Py_ssize_t cap = b[9].len / 8;
    if (b[10].len / 8 < cap) cap = b[10].len / 8;
    if (b[11].len / 24 < cap) cap = b[11].len / 24;

    for (int d = 0; d < 3; d++) {
        if (nc[d] < 1 || (per[d] && nc[d] < 3)) {
            PyErr_SetString(PyExc_ValueError, "ncell: at least 1 cell, 3 along periodic dimensions");
            goto done;
        }
    }
    if (threads < 1) threads = 1;
    if (threads > MAX_THREADS) threads = MAX_THREADS;
    if (threads > nc[0]) threads = (int)nc[0];
    int64_t ntot = nc[0] * nc[1] * nc[2];
    Py_ssize_t n1 = n > 0 ? n : 1;
    cell = malloc(sizeof(int64_t) * n1);
    start = calloc(ntot + 1, sizeof(int64_t));
    order = malloc(sizeof(int64_t) * n1);
    fill = malloc(sizeof(int64_t) * (ntot > 0 ? ntot : 1));
    sx = malloc(sizeof(double) * 7 * n1);
    if (!cell || !start || !order || !fill || !sx) {
        PyErr_NoMemory();
        goto done;
    }
    int overflow = 0;
    Py_ssize_t found = 0;
    int64_t *oi = b[9].buf, *oj = b[10].buf;
    double *od = b[11].buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t p = 0; p < n; p++) {
        int64_t c[3];
        for (int d = 0; d < 3; d++) {
            double f = (s[3 * p + d] - lo[d]) / span[d] * (double)nc[d];
            int64_t k = (int64_t)floor(f);
            if (k < 0) k = 0;
            if (k >= nc[d]) k = nc[d] - 1;
            c[d] = k;
        }
        cell[p] = (c[0] * nc[1] + c[1]) * nc[2] + c[2];
        start[cell[p] + 1]++;
    }
    for (int64_t k = 0; k < ntot; k++) start[k + 1] += start[k];
    memcpy(fill, start, sizeof(int64_t) * ntot);
    for (Py_ssize_t p = 0; p < n; p++) order[fill[cell[p]]++] = p;
    /* particles in cell order with their positions, image counts and radii, for locality */
    for (Py_ssize_t q = 0; q < n; q++) {
        Py_ssize_t p = order[q];
        for (int d = 0; d < 3; d++) sx[7 * q + d] = pos[3 * p + d];
        for (int d = 0; d < 3; d++) sx[7 * q + 3 + d] = wrap[3 * p + d];
        sx[7 * q + 6] = rad[p];
    }
    /* slabs of cx with about n / threads particles each */
    int64_t slab = nc[1] * nc[2];
    int64_t x0 = 0;
    for (int t = 0; t < threads; t++) {
        int64_t x1 = x0;
        if (t == threads - 1) {
            x1 = nc[0];
        } else {
            int64_t want = (int64_t)((double)n * (t + 1) / threads);
            while (x1 < nc[0] && start[(x1 + 1) * slab] <= want) x1++;
            if (x1 == x0 && x1 < nc[0]) x1++;
        }
        slab_job *J = &jobs[njobs++];
        J->sx = sx; J->order = order; J->start = start; J->nc = nc; J->per = per; J->h = h;
        J->band = band; J->x0 = x0; J->x1 = x1;
        /* its share of the room, in proportion to its particles */
        Py_ssize_t r0 = n ? (Py_ssize_t)((double)cap * (double)start[x0 * slab] / (double)n) : 0;
        Py_ssize_t r1 = (t == threads - 1 || !n) ? cap
                        : (Py_ssize_t)((double)cap * (double)start[x1 * slab] / (double)n);
        J->oi = oi + r0; J->oj = oj + r0; J->od = od + 3 * r0;
        J->cap = r1 - r0;
        x0 = x1;
    }
    pthread_t tid[MAX_THREADS];
    int started[MAX_THREADS] = {0};
    for (int t = 1; t < njobs; t++)
        started[t] = pthread_create(&tid[t], NULL, search_slabs, &jobs[t]) == 0;
    search_slabs(&jobs[0]);
    for (int t = 1; t < njobs; t++) {
        if (started[t]) pthread_join(tid[t], NULL);
        else search_slabs(&jobs[t]);  /* no thread to be had: here */
    }
    for (int t = 0; t < njobs; t++) {
        overflow |= jobs[t].size > jobs[t].cap;
        found += jobs[t].size;
    }
    if (!overflow) {  /* close up the shares, in slab order (each moves left or stays) */
        Py_ssize_t at = 0;
        for (int t = 0; t < njobs; t++) {
            Py_ssize_t m = jobs[t].size;
            if (m && jobs[t].oi != oi + at) {
                memmove(oi + at, jobs[t].oi, sizeof(int64_t) * m);
                memmove(oj + at, jobs[t].oj, sizeof(int64_t) * m);
                memmove(od + 3 * at, jobs[t].od, sizeof(double) * 3 * m);
            }
            at += m;
        }
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromSsize_t(overflow ? cap + found + 1 : found);
done:
    for (int k = 0; k < nb; k++) PyBuffer_Release(&b[k]);
    free(cell);
    free(start);
    free(order);
    free(fill);
    free(sx);
    return result;
}

/* peel(n, i, j, kmin, max_rounds, keep) -> rounds
 *
 * Iterated removal: a particle with fewer than kmin contacts among the particles kept is
 * removed, and so on until none is left to remove. keep (n,) uint8 is written (1 kept).
 * Returns the number of removal rounds (a round removes every particle under kmin at its
 * start, as the vectorised rule does); max_rounds < 0: no limit.
 */
static PyObject *
peel(PyObject *self, PyObject *args)
{
    Py_ssize_t n;
    long kmin, max_rounds;
    PyObject *oi, *oj, *ok;
    if (!PyArg_ParseTuple(args, "nOOllO", &n, &oi, &oj, &kmin, &max_rounds, &ok))
        return NULL;
    Py_buffer bi, bj, bk;
    if (get_buf(oi, &bi, 0, 0, "i") < 0) return NULL;
    if (get_buf(oj, &bj, 0, bi.len, "j") < 0) { PyBuffer_Release(&bi); return NULL; }
    if (get_buf(ok, &bk, 1, n, "keep") < 0) { PyBuffer_Release(&bi); PyBuffer_Release(&bj); return NULL; }
    const int64_t *ci = bi.buf, *cj = bj.buf;
    uint8_t *keep = bk.buf;
    Py_ssize_t m = bi.len / 8;
    int64_t *deg = calloc(n > 0 ? n : 1, sizeof(int64_t));
    int64_t *adj_start = calloc(n + 1, sizeof(int64_t));
    int64_t *adj = malloc(sizeof(int64_t) * (2 * m > 0 ? 2 * m : 1));
    int64_t *cur = malloc(sizeof(int64_t) * (n > 0 ? n : 1));
    int64_t *next = malloc(sizeof(int64_t) * (n > 0 ? n : 1));
    long rounds = -1;
    if (!deg || !adj_start || !adj || !cur || !next) {
        PyErr_NoMemory();
        goto out;
    }
    for (Py_ssize_t c = 0; c < m; c++) {
        if (ci[c] < 0 || ci[c] >= n || cj[c] < 0 || cj[c] >= n) {
            PyErr_SetString(PyExc_IndexError, "contact index out of range");
            goto out;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t c = 0; c < m; c++) { adj_start[ci[c] + 1]++; adj_start[cj[c] + 1]++; }
    for (Py_ssize_t p = 0; p < n; p++) adj_start[p + 1] += adj_start[p];
    memcpy(deg, adj_start, sizeof(int64_t) * n);  /* fill pointers first */
    for (Py_ssize_t c = 0; c < m; c++) { adj[deg[ci[c]]++] = cj[c]; adj[deg[cj[c]]++] = ci[c]; }
    for (Py_ssize_t p = 0; p < n; p++) deg[p] = adj_start[p + 1] - adj_start[p];
    Py_ssize_t ncur = 0;
    for (Py_ssize_t p = 0; p < n; p++) {
        keep[p] = 1;
        if (deg[p] < kmin) cur[ncur++] = p;
    }
    rounds = 0;
    while (ncur > 0 && (max_rounds < 0 || rounds < max_rounds)) {
        rounds++;
        for (Py_ssize_t q = 0; q < ncur; q++) keep[cur[q]] = 0;
        Py_ssize_t nnext = 0;
        for (Py_ssize_t q = 0; q < ncur; q++) {
            int64_t p = cur[q];
            for (int64_t a = adj_start[p]; a < adj_start[p + 1]; a++) {
                int64_t o = adj[a];
                if (!keep[o]) continue;
                /* a particle crossing under kmin now is removed in the next round */
                if (deg[o]-- == kmin) next[nnext++] = o;
            }
        }
        int64_t *t = cur; cur = next; next = t;
        ncur = nnext;
    }
    Py_END_ALLOW_THREADS
out:
    free(deg); free(adj_start); free(adj); free(cur); free(next);
    PyBuffer_Release(&bi); PyBuffer_Release(&bj); PyBuffer_Release(&bk);
    if (rounds < 0) return NULL;
    return PyLong_FromLong(rounds);
}

/* newlines(buf, pos, end, need) -> (offset, count)
 *
 * Up to need newlines in buf[pos:end]: the offset just past the last one counted and how
 * many were counted (memchr: the frame scan of a trajectory reads every byte once).
 */
static PyObject *
newlines(PyObject *self, PyObject *args)
{
    PyObject *obj;
    Py_ssize_t pos, end, need;
    if (!PyArg_ParseTuple(args, "Onnn", &obj, &pos, &end, &need))
        return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(obj, &view, PyBUF_SIMPLE) < 0)
        return NULL;
    if (end > view.len) end = view.len;
    if (pos < 0) pos = 0;
    Py_ssize_t count = 0;
    const char *base = view.buf;
    Py_BEGIN_ALLOW_THREADS
    while (pos < end && count < need) {
        const char *hit = memchr(base + pos, '\n', (size_t)(end - pos));
        if (!hit) {
            pos = end;
            break;
        }
        pos = hit - base + 1;
        count++;
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&view);
    return Py_BuildValue("nn", pos, count);
}

/* Fabric sums over the contacts, all of them (set 0) and those of keep (set 1), in one
 * pass each with no per-contact arrays (numpy needs six (M,) products and a copy of them
 * for the subset).
 *
 * nn_sums(rij, keep, out) : out (2, 6) = sum of n_a n_b (xx yy zz xy xz yz), n = r/|r|;
 *     keep (M,) uint8 or empty (set 1 = set 0).
 * weighted_sums(rij, fn, ft, keep, alpha, m, out) : out (2, 3, 6) = sums of n n w |r|,
 *     n n w fn, n n w ft with w = 1 / (m_s (1 + alpha_s . nn)) per set s; fn, ft (M,) or
 *     empty (their sums left 0); alpha (2, 6) with the off-diagonal terms doubled.
 * Sums are taken in blocks of 512 contacts, then over the blocks.
 */
static void
unit_products(const double *r3, double *nn, double *len)
{
    double x = r3[0], y = r3[1], z = r3[2];
    double r2 = x * x + y * y + z * z;
    double r = sqrt(r2);
    double inv = 1.0 / r;
    double ix = x * inv, iy = y * inv, iz = z * inv;
    nn[0] = ix * ix; nn[1] = iy * iy; nn[2] = iz * iz;
    nn[3] = ix * iy; nn[4] = ix * iz; nn[5] = iy * iz;
    *len = r;
}

static PyObject *
nn_sums(PyObject *self, PyObject *args)
{
    PyObject *orij, *okeep, *oout;
    if (!PyArg_ParseTuple(args, "OOO", &orij, &okeep, &oout))
        return NULL;
    Py_buffer br, bk, bo;
    if (get_buf(orij, &br, 0, 0, "rij") < 0) return NULL;
    Py_ssize_t m = br.len / 24;
    if (get_buf(okeep, &bk, 0, 0, "keep") < 0) { PyBuffer_Release(&br); return NULL; }
    if (get_buf(oout, &bo, 1, 96, "out") < 0) { PyBuffer_Release(&br); PyBuffer_Release(&bk); return NULL; }
    const double *rij = br.buf;
    const uint8_t *keep = bk.len >= m ? bk.buf : NULL;
    double *out = bo.buf;
    double tot[2][6] = {{0}}, blk[2][6];
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t a = 0; a < m; a += 512) {
        Py_ssize_t b = a + 512 < m ? a + 512 : m;
        memset(blk, 0, sizeof(blk));
        for (Py_ssize_t k = a; k < b; k++) {
            double nn[6], r;
            unit_products(rij + 3 * k, nn, &r);
            int in = keep ? keep[k] != 0 : 1;
            for (int c = 0; c < 6; c++) {
                blk[0][c] += nn[c];
                if (in) blk[1][c] += nn[c];
            }
        }
        for (int s = 0; s < 2; s++)
            for (int c = 0; c < 6; c++) tot[s][c] += blk[s][c];
    }
    Py_END_ALLOW_THREADS
    memcpy(out, tot, sizeof(tot));
    PyBuffer_Release(&br); PyBuffer_Release(&bk); PyBuffer_Release(&bo);
    Py_RETURN_NONE;
}

static PyObject *
weighted_sums(PyObject *self, PyObject *args)
{
    PyObject *o[7];
    if (!PyArg_ParseTuple(args, "OOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6]))
        return NULL;
    Py_buffer b[7];
    int nb = 0;
    PyObject *res = NULL;
    if (get_buf(o[0], &b[0], 0, 0, "rij") < 0) goto out;
    nb++;
    Py_ssize_t m = b[0].len / 24;
    const char *names[7] = {"rij", "fn", "ft", "keep", "alpha", "m", "out"};
    Py_ssize_t need[7] = {0, 0, 0, 0, 96, 16, 288};
    for (int k = 1; k < 7; k++) {
        if (get_buf(o[k], &b[k], k == 6, need[k], names[k]) < 0) goto out;
        nb++;
    }
    const double *rij = b[0].buf;
    const double *fn = b[1].len >= 8 * m && m ? b[1].buf : NULL;
    const double *ft = b[2].len >= 8 * m && m ? b[2].buf : NULL;
    const uint8_t *keep = b[3].len >= m && m ? b[3].buf : NULL;
    const double *alpha = b[4].buf, *mm = b[5].buf;
    double *outp = b[6].buf;
    double tot[2][3][6] = {{{0}}}, blk[2][3][6];
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t a = 0; a < m; a += 512) {
        Py_ssize_t e = a + 512 < m ? a + 512 : m;
        memset(blk, 0, sizeof(blk));
        for (Py_ssize_t k = a; k < e; k++) {
            double nn[6], r;
            unit_products(rij + 3 * k, nn, &r);
            int in = keep ? keep[k] != 0 : 1;
            for (int s = 0; s < 2; s++) {
                if (s == 1 && !in) break;
                double q = 0.0;
                for (int c = 0; c < 6; c++) q += alpha[6 * s + c] * nn[c];
                double w = 1.0 / (mm[s] * (1.0 + q));
                double wr = w * r, wn = fn ? w * fn[k] : 0.0, wt = ft ? w * ft[k] : 0.0;
                for (int c = 0; c < 6; c++) {
                    blk[s][0][c] += nn[c] * wr;
                    blk[s][1][c] += nn[c] * wn;
                    blk[s][2][c] += nn[c] * wt;
                }
            }
        }
        for (int s = 0; s < 2; s++)
            for (int v = 0; v < 3; v++)
                for (int c = 0; c < 6; c++) tot[s][v][c] += blk[s][v][c];
    }
    Py_END_ALLOW_THREADS
    memcpy(outp, tot, sizeof(tot));
    res = Py_None;
    Py_INCREF(res);
out:
    for (int k = 0; k < nb; k++) PyBuffer_Release(&b[k]);
    return res;
}

/* empty_field(buf, pos, end) -> offset or -1
 *
 * The first place in buf[pos:end] where a space-separated line has an empty field: two
 * spaces in a row, or a line that starts with a space. (A parser given only some columns
 * checks the count of fields per row, not that each is non-empty.) Blocks of 4 KiB are
 * tested with a loop the compiler vectorises; a hit is then located byte by byte.
 */
static PyObject *
empty_field(PyObject *self, PyObject *args)
{
    PyObject *obj;
    Py_ssize_t pos, end;
    if (!PyArg_ParseTuple(args, "Onn", &obj, &pos, &end))
        return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(obj, &view, PyBUF_SIMPLE) < 0)
        return NULL;
    if (end > view.len) end = view.len;
    if (pos < 0) pos = 0;
    const unsigned char *p = view.buf;
    Py_ssize_t hit = -1;
    Py_BEGIN_ALLOW_THREADS
    if (pos < end && p[pos] == ' ') hit = pos;
    for (Py_ssize_t a = pos; hit < 0 && a + 1 < end; a += 4096) {
        Py_ssize_t b = a + 4096 < end - 1 ? a + 4096 : end - 1;
        int any = 0;
        for (Py_ssize_t k = a; k < b; k++)
            any |= (p[k + 1] == ' ') & ((p[k] == ' ') | (p[k] == '\n'));
        if (any) {
            for (Py_ssize_t k = a; k < b; k++) {
                if (p[k + 1] == ' ' && (p[k] == ' ' || p[k] == '\n')) {
                    hit = k;
                    break;
                }
            }
        }
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&view);
    return PyLong_FromSsize_t(hit);
}

static PyMethodDef methods[] = {
    {"empty_field", empty_field, METH_VARARGS, "Offset of the first empty field (two spaces, or a leading one)."},
    {"nn_sums", nn_sums, METH_VARARGS, "Sums of n n over all contacts and a subset."},
    {"weighted_sums", weighted_sums, METH_VARARGS, "Weighted fabric sums over all contacts and a subset."},
    {"newlines", newlines, METH_VARARGS, "Offset past the need-th newline of buf[pos:end], and the count."},
    {"pairs", pairs, METH_VARARGS, "Pairs within contact distance (+ band), by cell lists."},
    {"peel", peel, METH_VARARGS, "Iterated removal of particles with fewer than kmin contacts."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC
PyInit__native(void)
{
    return PyModule_Create(&module);
}
