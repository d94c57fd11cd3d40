/* Compiled kernels for the midpoint planner (nav/_native).
 *
 * Pure C over flat row-major buffers (Python buffer protocol, no NumPy headers),
 * so it builds from the project's own files with any C compiler. Every function
 * has a pure NumPy/Python twin in nav/_fallback.py that gives the same answers;
 * tests compare the two.
 *
 *   edt(occ u8[H*W], H, W, border, out f32[H*W])
 *       Exact Euclidean distance transform (Felzenszwalb & Huttenlocher 2012,
 *       "Distance transforms of sampled functions"): distance from each cell
 *       centre to the nearest occupied cell centre; with border=1 the ring of
 *       cells just outside the grid counts as occupied. O(N), two passes.
 *   flood(...)  bidirectional descending flood = widest-path threshold search
 *       (see nav/threshold.py for the algorithm and its proof).
 *   line_min(blocked u8, vals f32 or None, H, W, x0, y0, x1, y1)
 *       Walk the supercover line; return -1.0 if it meets a blocked cell, else
 *       the minimum of vals over its cells (0.0 when vals is None).
 *   astar(blocked u8, H, W, sx, sy, gx, gy, out_path i32[2*N]) -> (cost, n)
 *       8-connected A*, octile heuristic, no corner cutting.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define BIG 1e20

/* 1-D squared distance transform of f (length n) into d, using v (int, n)
 * and z (double, n+1) as scratch. Felzenszwalb & Huttenlocher, Algorithm 1. */
static void dt1d(const double *f, double *d, int n, int *v, double *z, double *h)
{
    /* h[q] = f[q] + q^2, so the intersection of parabolas q and p is
     * (h[q] - h[p]) / (2 (q - p)). Cells with f = BIG (no obstacle in the column)
     * never enter the envelope unless nothing else does. */
    int k = -1;
    for (int q = 0; q < n; q++) {
        if (f[q] >= BIG) continue;
        h[q] = f[q] + (double)q * q;
        if (k < 0) {
            k = 0;
            v[0] = q;
            z[0] = -INFINITY;
            z[1] = INFINITY;
            continue;
        }
        double s;
        for (;;) {
            int p = v[k];
            s = (h[q] - h[p]) / (2.0 * (q - p));
            if (s <= z[k]) { k--; if (k < 0) break; continue; }
            break;
        }
        if (k < 0) {
            k = 0;
            v[0] = q;
            z[0] = -INFINITY;
            z[1] = INFINITY;
            continue;
        }
        k++;
        v[k] = q;
        z[k] = s;
        z[k + 1] = INFINITY;
    }
    if (k < 0) {
        for (int q = 0; q < n; q++) d[q] = BIG;
        return;
    }
    k = 0;
    for (int q = 0; q < n; q++) {
        while (z[k + 1] < q) k++;
        double dq = (double)(q - v[k]);
        d[q] = dq * dq + f[v[k]];
    }
}

static PyObject *py_edt(PyObject *self, PyObject *args)
{
    Py_buffer occ, out;
    int H, W, border;
    if (!PyArg_ParseTuple(args, "y*iipw*", &occ, &H, &W, &border, &out)) return NULL;
    const unsigned char *o = (const unsigned char *)occ.buf;
    float *res = (float *)out.buf;
    int n = (H > W ? H : W) + 2;
    double *colsq = (double *)malloc(sizeof(double) * (size_t)H * W);
    double *f = (double *)malloc(sizeof(double) * n);
    double *d = (double *)malloc(sizeof(double) * n);
    double *z = (double *)malloc(sizeof(double) * (n + 1));
    int *v = (int *)malloc(sizeof(int) * n);
    double *hh = (double *)malloc(sizeof(double) * n);
    if (!colsq || !f || !d || !z || !v || !hh) {
        free(colsq); free(f); free(d); free(z); free(v); free(hh);
        PyBuffer_Release(&occ); PyBuffer_Release(&out);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    /* pass 1, columns: distance to the nearest occupied cell in the same column
     * (two linear sweeps, no envelope needed for a 0/inf function). */
    {
        double *up = (double *)malloc(sizeof(double) * W);
        for (int c = 0; c < W; c++) up[c] = border ? -1.0 : -BIG;
        for (int r = 0; r < H; r++) {
            const unsigned char *orow = o + (size_t)r * W;
            double *crow = colsq + (size_t)r * W;
            for (int c = 0; c < W; c++) {
                if (orow[c]) up[c] = r;
                crow[c] = (double)r - up[c]; /* distance above */
            }
        }
        for (int c = 0; c < W; c++) up[c] = border ? (double)H : BIG;
        for (int r = H - 1; r >= 0; r--) {
            const unsigned char *orow = o + (size_t)r * W;
            double *crow = colsq + (size_t)r * W;
            for (int c = 0; c < W; c++) {
                if (orow[c]) up[c] = r;
                double dn = up[c] - (double)r;
                double dd = crow[c] < dn ? crow[c] : dn;
                crow[c] = dd >= 1e19 ? BIG : dd * dd;
            }
        }
        free(up);
    }
    /* pass 2, rows: lower envelope of parabolas; with border, virtual columns
     * -1 and W are occupied (f = 0). */
    for (int r = 0; r < H; r++) {
        const double *crow = colsq + (size_t)r * W;
        float *orow = res + (size_t)r * W;
        int m;
        if (border) {
            f[0] = 0.0;
            for (int c = 0; c < W; c++) f[c + 1] = crow[c];
            f[W + 1] = 0.0;
            m = W + 2;
        } else {
            for (int c = 0; c < W; c++) f[c] = crow[c];
            m = W;
        }
        dt1d(f, d, m, v, z, hh);
        const double *dd = border ? d + 1 : d;
        for (int c = 0; c < W; c++)
            orow[c] = dd[c] >= 1e19 ? (float)INFINITY : (float)sqrt(dd[c]);
    }
    Py_END_ALLOW_THREADS
    free(colsq); free(f); free(d); free(z); free(v); free(hh);
    PyBuffer_Release(&occ);
    PyBuffer_Release(&out);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------------------
 * Bidirectional descending flood (widest-path threshold search).
 *
 * state[i] relative to base = 4*sid: <base unseen, base+0 frontier of a,
 * base+1 frontier of b, base+2 popped (cluster) a, base+3 popped b.
 * Bucket queue over the potential quantised to K levels between umin and umax;
 * a cell is pushed once with key min(q(U), current level) so the queue is
 * monotone (the current bucket only moves down).
 */
#define KB 19
#define NB (1 << KB)

/* Monotone map of a float to a bucket: the order-preserving integer image of
 * its IEEE-754 bits, top KB bits (relative precision 2^-(KB-9) = 0.1 %). */
static inline int ukey(float u)
{
    union { float f; unsigned int i; } c;
    c.f = u;
    unsigned int k = (c.i & 0x80000000u) ? ~c.i : (c.i | 0x80000000u);
    return (int)(k >> (32 - KB));
}

static const int DX[8] = {1, -1, 0, 0, 1, 1, -1, -1};
static const int DY[8] = {0, 0, 1, -1, 1, -1, 1, -1};

/* Per-cell search record, packed so one cache line serves four cells. */
typedef struct {
    int s;   /* state relative to base = 4*sid (see above) */
    float b; /* min of U on the tree path from the seed (bottleneck) */
    int sad; /* the cell where that minimum is attained */
    int nx;  /* next cell in the same bucket */
} Rec;

/* heads must be NB ints, all -1 on entry; they are all -1 again on return. */
static PyObject *py_flood(PyObject *self, PyObject *args)
{
    Py_buffer blk, dbuf, allow, recs, heads, vis, used;
    int H, W, within, sid, ax, ay, bx, by;
    double g, gamma, dmin;
    if (!PyArg_ParseTuple(args, "y*y*iiw*iw*iw*w*w*iiiiddd", &blk, &dbuf, &H, &W, &allow,
                          &within, &recs, &sid, &heads, &used, &vis, &ax, &ay, &bx, &by, &g,
                          &gamma, &dmin))
        return NULL;
    int *usedb = (int *)used.buf; /* buckets that were made non-empty (NB ints) */
    int nused = 0;
    const unsigned char *B = (const unsigned char *)blk.buf;
    const float *D = (const float *)dbuf.buf;
    /* owner[i] = id of the last search whose cluster took cell i; with within >= 0
     * a search may only use cells whose owner id is >= within (the parent's cluster:
     * every search since the parent ran inside the parent's subtree). */
    int *A = (int *)allow.buf;
    Rec *R = (Rec *)recs.buf;
    int *head = (int *)heads.buf;
    int *out = (int *)vis.buf;
    const int base = 4 * sid;
    int nvis = 0, found = 0, mid = -1;
    double tstar = INFINITY;
    int cur = NB - 1;
    const float fg = (float)g, fgam = (float)gamma, fdmin = (float)dmin;
    const int offs[8] = {1, -1, W, -W, W + 1, -W + 1, W - 1, -W - 1};

    Py_BEGIN_ALLOW_THREADS
    int ia = ay * W + ax, ib = by * W + bx;
    R[ia].s = base + 2;
    R[ib].s = base + 3;
    R[ia].b = R[ib].b = INFINITY;
    R[ia].sad = R[ib].sad = -1;
    A[ia] = A[ib] = sid;
    out[nvis++] = ia;
    out[nvis++] = ib;
    int seeds[2] = {ia, ib};
    int i = -1, side = 0;
    for (int step = 0;; step++) {
        if (step < 2) {
            i = seeds[step];
            side = step;
        } else {
            while (cur >= 0 && head[cur] < 0) cur--;
            if (cur < 0) break; /* both clusters exhausted: not connected */
            i = head[cur];
            head[cur] = R[i].nx;
            side = R[i].s - base; /* 0 or 1: frontier side */
            R[i].s = base + 2 + side;
            A[i] = sid;
            out[nvis++] = i;
        }
        const int y = i / W, x = i - y * W;
        const int other = base + 3 - side;
        const float bi = R[i].b;
        const int sadi = R[i].sad;
        int hit = -1;
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if ((unsigned)nx >= (unsigned)W || (unsigned)ny >= (unsigned)H) continue;
            int j = i + offs[k];
            if (B[j]) continue;
            if (k >= 4 && (B[i + DX[k]] || B[i + DY[k] * W])) continue;
            int sj = R[j].s;
            if (sj >= base) {
                if (sj == other && (hit < 0 || R[j].b > R[hit].b)) hit = j;
                continue;
            }
            if (within >= 0 && A[j] < within) continue;
            float dxa = (float)(nx - ax), dya = (float)(ny - ay);
            float dxb = (float)(nx - bx), dyb = (float)(ny - by);
            float Dv = D[j] > fdmin ? D[j] : fdmin;
            float u = fg / sqrtf(dxa * dxa + dya * dya) + fg / sqrtf(dxb * dxb + dyb * dyb) -
                      fgam / Dv;
            if (u < bi) { R[j].b = u; R[j].sad = j; }
            else { R[j].b = bi; R[j].sad = sadi; }
            int q = ukey(u);
            if (q > cur) q = cur;
            if (head[q] < 0) usedb[nused++] = q;
            R[j].s = base + side;
            R[j].nx = head[q];
            head[q] = j;
        }
        if (hit >= 0) {
            found = 1;
            if (step < 2) { mid = -1; tstar = INFINITY; }
            else if (bi <= R[hit].b) { tstar = bi; mid = sadi; }
            else { tstar = R[hit].b; mid = R[hit].sad; }
            break;
        }
    }
    for (int k = 0; k < nused; k++) head[usedb[k]] = -1;
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&allow);
    PyBuffer_Release(&recs); PyBuffer_Release(&heads); PyBuffer_Release(&vis);
    PyBuffer_Release(&used);
    return Py_BuildValue("iidi", found, mid, tstar, nvis);
}

/* ---------------------------------------------------------------------------
 * Supercover line (Dedu): every cell whose closed square meets the segment
 * between the two cell centres, both side cells where it crosses a corner. */
static PyObject *py_line_min(PyObject *self, PyObject *args)
{
    Py_buffer blk;
    PyObject *valsobj;
    int H, W, x0, y0, x1, y1;
    if (!PyArg_ParseTuple(args, "y*Oiiiiii", &blk, &valsobj, &H, &W, &x0, &y0, &x1, &y1))
        return NULL;
    Py_buffer vb;
    const float *V = NULL;
    if (valsobj != Py_None) {
        if (PyObject_GetBuffer(valsobj, &vb, PyBUF_SIMPLE) < 0) {
            PyBuffer_Release(&blk);
            return NULL;
        }
        V = (const float *)vb.buf;
    }
    const unsigned char *B = (const unsigned char *)blk.buf;
    double m = INFINITY;
    int bad = 0;
#define VISIT(cx, cy)                                                                      \
    do {                                                                                   \
        int _x = (cx), _y = (cy);                                                          \
        if (_x < 0 || _y < 0 || _x >= W || _y >= H || B[_y * W + _x]) { bad = 1; goto done; } \
        if (V && V[_y * W + _x] < m) m = V[_y * W + _x];                                   \
    } while (0)
    {
        int x = x0, y = y0;
        int dx = x1 - x0, dy = y1 - y0;
        int xs = dx < 0 ? -1 : 1, ys = dy < 0 ? -1 : 1;
        dx = abs(dx); dy = abs(dy);
        long ddx = 2L * dx, ddy = 2L * dy;
        VISIT(x, y);
        if (ddx >= ddy) {
            long err = dx, errprev = dx;
            for (int i = 0; i < dx; i++) {
                x += xs;
                err += ddy;
                if (err > ddx) {
                    y += ys;
                    err -= ddx;
                    if (err + errprev < ddx) VISIT(x, y - ys);
                    else if (err + errprev > ddx) VISIT(x - xs, y);
                    else { VISIT(x, y - ys); VISIT(x - xs, y); }
                }
                VISIT(x, y);
                errprev = err;
            }
        } else {
            long err = dy, errprev = dy;
            for (int i = 0; i < dy; i++) {
                y += ys;
                err += ddx;
                if (err > ddy) {
                    x += xs;
                    err -= ddy;
                    if (err + errprev < ddy) VISIT(x - xs, y);
                    else if (err + errprev > ddy) VISIT(x, y - ys);
                    else { VISIT(x - xs, y); VISIT(x, y - ys); }
                }
                VISIT(x, y);
                errprev = err;
            }
        }
    }
done:
#undef VISIT
    if (V) PyBuffer_Release(&vb);
    PyBuffer_Release(&blk);
    if (bad) return PyFloat_FromDouble(-1.0);
    return PyFloat_FromDouble(V ? m : 0.0);
}

/* ---------------------------------------------------------------------------
 * A*: binary heap of (f, h, index). */
typedef struct { double f, h; int i; } HNode;

static void heap_push(HNode *hp, int *n, HNode e)
{
    int k = (*n)++;
    while (k > 0) {
        int p = (k - 1) / 2;
        if (hp[p].f < e.f || (hp[p].f == e.f && hp[p].h <= e.h)) break;
        hp[k] = hp[p];
        k = p;
    }
    hp[k] = e;
}

static HNode heap_pop(HNode *hp, int *n)
{
    HNode top = hp[0];
    HNode e = hp[--(*n)];
    int k = 0;
    for (;;) {
        int c = 2 * k + 1;
        if (c >= *n) break;
        if (c + 1 < *n && (hp[c + 1].f < hp[c].f || (hp[c + 1].f == hp[c].f && hp[c + 1].h < hp[c].h)))
            c++;
        if (e.f < hp[c].f || (e.f == hp[c].f && e.h <= hp[c].h)) break;
        hp[k] = hp[c];
        k = c;
    }
    hp[k] = e;
    return top;
}

static PyObject *py_astar(PyObject *self, PyObject *args)
{
    Py_buffer blk, outp;
    int H, W, sx, sy, gx, gy;
    if (!PyArg_ParseTuple(args, "y*iiiiiiw*", &blk, &H, &W, &sx, &sy, &gx, &gy, &outp))
        return NULL;
    const unsigned char *B = (const unsigned char *)blk.buf;
    int *out = (int *)outp.buf;
    size_t N = (size_t)H * W;
    double *gc = (double *)malloc(sizeof(double) * N);
    int *par = (int *)malloc(sizeof(int) * N);
    unsigned char *closed = (unsigned char *)calloc(N, 1);
    size_t cap = 1024;
    HNode *hp = (HNode *)malloc(sizeof(HNode) * cap);
    if (!gc || !par || !closed || !hp) {
        free(gc); free(par); free(closed); free(hp);
        PyBuffer_Release(&blk); PyBuffer_Release(&outp);
        return PyErr_NoMemory();
    }
    double cost = -1.0;
    int npath = 0;
    const double SQ2 = 1.4142135623730951;
    Py_BEGIN_ALLOW_THREADS
    for (size_t k = 0; k < N; k++) gc[k] = INFINITY;
    int n = 0, is = sy * W + sx, ig = gy * W + gx;
    gc[is] = 0.0;
    par[is] = -1;
    {
        int adx = abs(gx - sx), ady = abs(gy - sy);
        double h = (adx > ady ? adx - ady : ady - adx) + SQ2 * (adx < ady ? adx : ady);
        HNode e = {h, h, is};
        heap_push(hp, &n, e);
    }
    while (n > 0) {
        HNode e = heap_pop(hp, &n);
        int i = e.i;
        if (closed[i]) continue;
        closed[i] = 1;
        if (i == ig) { cost = gc[i]; break; }
        int x = i % W, y = i / W;
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            int j = ny * W + nx;
            if (B[j] || closed[j]) continue;
            if (k >= 4 && (B[y * W + nx] || B[ny * W + x])) continue;
            double ng = gc[i] + (k >= 4 ? SQ2 : 1.0);
            if (ng < gc[j]) {
                gc[j] = ng;
                par[j] = i;
                int adx = abs(gx - nx), ady = abs(gy - ny);
                double h = (adx > ady ? adx - ady : ady - adx) + SQ2 * (adx < ady ? adx : ady);
                if ((size_t)n + 1 > cap) {
                    cap *= 2;
                    HNode *nh = (HNode *)realloc(hp, sizeof(HNode) * cap);
                    if (!nh) { cost = -2.0; n = 0; break; }
                    hp = nh;
                }
                HNode ne = {ng + h, h, j};
                heap_push(hp, &n, ne);
            }
        }
    }
    if (cost >= 0.0) {
        int m = 0;
        for (int i = ig; i >= 0; i = par[i]) m++;
        npath = m;
        for (int i = ig, k = m - 1; i >= 0; i = par[i], k--) {
            out[2 * k] = i % W;
            out[2 * k + 1] = i / W;
        }
    }
    Py_END_ALLOW_THREADS
    free(gc); free(par); free(closed); free(hp);
    PyBuffer_Release(&blk);
    PyBuffer_Release(&outp);
    if (cost == -2.0) return PyErr_NoMemory();
    return Py_BuildValue("di", cost, npath);
}

static PyMethodDef methods[] = {
    {"edt", py_edt, METH_VARARGS, "Exact Euclidean distance transform (Felzenszwalb-Huttenlocher)."},
    {"flood", py_flood, METH_VARARGS, "Bidirectional descending flood (widest-path midpoint)."},
    {"line_min", py_line_min, METH_VARARGS, "Supercover line: -1 if blocked else min of vals."},
    {"astar", py_astar, METH_VARARGS, "8-connected A*, octile heuristic, no corner cutting."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&moddef); }
