/* Compiled kernels for the midpoint planner (nav/_native).
 *
 * Pure C over flat row-major buffers (Python buffer protocol, no NumPy headers),
 * so it builds from the project's own files with any C compiler. Every function
 * has a pure NumPy/Python twin (nav/potential.py, nav/threshold.py,
 * nav/midpoint.py, nav/lines.py, nav/astar.py); tests compare the two.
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
 *   chamfer(occ u8, H, W, out f32) -> any obstacle
 *       Chamfer 5-7-11 distance / 5 (Borgefors), two raster passes; within
 *       -1.6 % / +2.0 % of the Euclidean distance.
 *   block_reduce(blocked u8, H, W, s, any u8, all u8)   coarse grids, one pass.
 *   path_clearance(occ u8, chamfer f32, H, W, pts i32[2K], K) -> float
 *       exact min obstacle distance along a polyline's supercover cells.
 *   smooth(blocked u8, H, W, pts i32[2K], K, spacing, passes) -> [(x, y)]
 *       the planner's waypoint dropping / string pulling.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>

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
 * Lazy capped chamfer distance, by tiles of TILE x TILE cells:
 *     D(x) = min(cap, chamfer 5-7-11 distance / 5)      (see py_chamfer below)
 * computed for a tile the first time a kernel reads one of its cells. The chamfer
 * path to an obstacle stays inside the bounding box of the two cells, and an
 * obstacle more than m >= cap cells away (Chebyshev) is at chamfer distance > cap,
 * so the two-pass chamfer over the tile grown by m cells on each side gives the
 * capped value exactly: the same numbers as the whole-map pass, capped. */
#define TILE_SHIFT 6
#define TILE (1 << TILE_SHIFT)
#define CBIG 0x3fffffff
static void cham_rows(int *restrict d, const int *restrict n1, const int *restrict n2,
                      const unsigned char *restrict orow, int W);

static void cham_tile(const unsigned char *O, float *D, int H, int W, int m, float cap,
                      int tr, int tc, int *buf)
{
    int r0 = tr * TILE, c0 = tc * TILE;
    int r1 = r0 + TILE < H ? r0 + TILE : H, c1 = c0 + TILE < W ? c0 + TILE : W;
    int wr0 = r0 - m > 0 ? r0 - m : 0, wc0 = c0 - m > 0 ? c0 - m : 0;
    int wr1 = r1 + m < H ? r1 + m : H, wc1 = c1 + m < W ? c1 + m : W;
    int h = wr1 - wr0, w = wc1 - wc0, P = w + 4;
    for (int k = 0; k < (h + 4) * P; k++) buf[k] = CBIG;
    for (int r = 0; r < h; r++) {
        int *restrict d = buf + (size_t)(r + 2) * P + 2;
        cham_rows(d, d - P, d - 2 * P, O + (size_t)(wr0 + r) * W + wc0, w);
        int prev = CBIG;
        for (int c = 0; c < w; c++) {
            int t = prev + 5, v = d[c];
            prev = t < v ? t : v;
            d[c] = prev;
        }
    }
    for (int r = h - 1; r >= 0; r--) {
        int *restrict d = buf + (size_t)(r + 2) * P + 2;
        cham_rows(d, d + P, d + 2 * P, NULL, w);
        int prev = CBIG;
        for (int c = w - 1; c >= 0; c--) {
            int t = prev + 5, v = d[c];
            prev = t < v ? t : v;
            d[c] = prev;
        }
    }
    for (int r = r0; r < r1; r++) {
        const int *d = buf + (size_t)(r - wr0 + 2) * P + 2 + (c0 - wc0);
        float *orow = D + (size_t)r * W;
        for (int c = c0; c < c1; c++) {
            int v = d[c - c0];
            float f = v >= CBIG / 2 ? cap : 0.2f * (float)v;
            orow[c] = f < cap ? f : cap;
        }
    }
}

static int *tile_scratch(int m)
{
    size_t n = (size_t)(TILE + 2 * m + 4) * (TILE + 2 * m + 4);
    return (int *)malloc(sizeof(int) * n);
}

#define ENSURE_TILE(x, y)                                                                 \
    do {                                                                                  \
        if (TS) {                                                                         \
            int _t = ((y) >> TILE_SHIFT) * TCOLS + ((x) >> TILE_SHIFT);                    \
            if (!TS[_t]) {                                                                \
                cham_tile(OC, (float *)D, H, W, MARG, CAP, (y) >> TILE_SHIFT,              \
                          (x) >> TILE_SHIFT, SCR);                                        \
                TS[_t] = 1;                                                               \
            }                                                                             \
        }                                                                                 \
    } while (0)

/* lazy_fill(occ u8, D f32, tiles u8, H, W, margin, cap): compute every missing tile. */
static PyObject *py_lazy_fill(PyObject *self, PyObject *args)
{
    Py_buffer occ, dbuf, tiles;
    int H, W, m;
    double cap;
    if (!PyArg_ParseTuple(args, "y*w*w*iiid", &occ, &dbuf, &tiles, &H, &W, &m, &cap)) return NULL;
    int *scr = tile_scratch(m);
    if (!scr) {
        PyBuffer_Release(&occ); PyBuffer_Release(&dbuf); PyBuffer_Release(&tiles);
        return PyErr_NoMemory();
    }
    unsigned char *TS = (unsigned char *)tiles.buf;
    int TR = (H + TILE - 1) / TILE, TC = (W + TILE - 1) / TILE;
    Py_BEGIN_ALLOW_THREADS
    for (int tr = 0; tr < TR; tr++)
        for (int tc = 0; tc < TC; tc++)
            if (!TS[tr * TC + tc]) {
                cham_tile((const unsigned char *)occ.buf, (float *)dbuf.buf, H, W, m,
                          (float)cap, tr, tc, scr);
                TS[tr * TC + tc] = 1;
            }
    Py_END_ALLOW_THREADS
    free(scr);
    PyBuffer_Release(&occ); PyBuffer_Release(&dbuf); PyBuffer_Release(&tiles);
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

/* ---------------------------------------------------------------------------
 * Supercover line (Dedu, "Bresenham-based supercover line algorithm"): every
 * cell whose closed square meets the segment between the two cell centres, both
 * side cells where it crosses a corner exactly. The one walk of the module:
 * sc_walk calls visit(ctx, x, y) for each cell in order and stops (returning 0)
 * as soon as a visit returns 0; 1 when the walk completed. The visitors below
 * are static, so the compiler inlines them into their callers' copies. */
typedef int (*sc_visit)(void *ctx, int x, int y);

static inline int sc_walk(int x0, int y0, int x1, int y1, sc_visit visit, void *ctx)
{
#define SCV(cx, cy) do { if (!visit(ctx, (cx), (cy))) return 0; } while (0)
    int x = x0, y = y0;
    int dx = x1 - x0, dy = y1 - y0;
    int xs = dx < 0 ? -1 : 1, ys = dy < 0 ? -1 : 1;
    dx = abs(dx); dy = abs(dy);
    long ddx = 2L * dx, ddy = 2L * dy;
    SCV(x, y);
    if (ddx >= ddy) {
        long err = dx, errprev = dx;
        for (int i = 0; i < dx; i++) {
            x += xs; err += ddy;
            if (err > ddx) {
                y += ys; err -= ddx;
                if (err + errprev < ddx) SCV(x, y - ys);
                else if (err + errprev > ddx) SCV(x - xs, y);
                else { SCV(x, y - ys); SCV(x - xs, y); }
            }
            SCV(x, y);
            errprev = err;
        }
    } else {
        long err = dy, errprev = dy;
        for (int i = 0; i < dy; i++) {
            y += ys; err += ddx;
            if (err > ddy) {
                x += xs; err -= ddy;
                if (err + errprev < ddy) SCV(x - xs, y);
                else if (err + errprev > ddy) SCV(x, y - ys);
                else { SCV(x - xs, y); SCV(x, y - ys); }
            }
            SCV(x, y);
            errprev = err;
        }
    }
#undef SCV
    return 1;
}

/* visitor: stop at a blocked cell or one outside the grid; optionally track the
 * minimum of a float field over the cells */
typedef struct { const unsigned char *B; const float *V; int H, W; double m; } ScFree;

static int sc_visit_free(void *ctx, int x, int y)
{
    ScFree *c = (ScFree *)ctx;
    if (x < 0 || y < 0 || x >= c->W || y >= c->H || c->B[(size_t)y * c->W + x]) return 0;
    if (c->V && c->V[(size_t)y * c->W + x] < c->m) c->m = c->V[(size_t)y * c->W + x];
    return 1;
}

/* 1 when the supercover line from (x0, y0) to (x1, y1) meets no blocked cell */
static int sc_free(const unsigned char *B, int H, int W, int x0, int y0, int x1, int y1)
{
    ScFree c = {B, NULL, H, W, 0.0};
    return sc_walk(x0, y0, x1, y1, sc_visit_free, &c);
}

/* visitor: append the cell to a buffer of (x, y) pairs */
typedef struct { int *buf; int n; } ScCells;

static int sc_visit_collect(void *ctx, int x, int y)
{
    ScCells *c = (ScCells *)ctx;
    c->buf[2 * c->n] = x;
    c->buf[2 * c->n + 1] = y;
    c->n++;
    return 1;
}

/* Supercover cells of a segment into buf (capacity 2 (|dx| + |dy|) + 2); count. */
static int sc_cells(int x0, int y0, int x1, int y1, int *buf)
{
    ScCells c = {buf, 0};
    sc_walk(x0, y0, x1, y1, sc_visit_collect, &c);
    return c.n;
}

/* line_min(blocked u8, vals f32 or None, H, W, x0, y0, x1, y1): -1.0 if the line
 * meets a blocked cell, else the minimum of vals over its cells (0.0 without vals). */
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
    ScFree c = {(const unsigned char *)blk.buf, V, H, W, INFINITY};
    int ok = sc_walk(x0, y0, x1, y1, sc_visit_free, &c);
    if (V) PyBuffer_Release(&vb);
    PyBuffer_Release(&blk);
    if (!ok) return PyFloat_FromDouble(-1.0);
    return PyFloat_FromDouble(V ? c.m : 0.0);
}


/* Per-cell search record, packed so one cache line serves four cells. */
typedef struct {
    int s;   /* state relative to base = 4*sid (see above) */
    float b; /* min of U on the tree path from the seed (bottleneck) */
    int sad; /* the cell where that minimum is attained */
    int nx;  /* next cell in the same bucket */
    int par; /* flood-tree parent (-1 at the seeds): the widest path is read off it */
} Rec;

typedef struct { int *a; int n, cap; } IVec;

static int ivec_push(IVec *v, int x)
{
    if (v->n == v->cap) {
        int nc = v->cap ? 2 * v->cap : 256;
        int *na = (int *)realloc(v->a, sizeof(int) * (size_t)nc);
        if (!na) return -1;
        v->a = na; v->cap = nc;
    }
    v->a[v->n++] = x;
    return 0;
}

/* Shortest route inside a cluster: A* with integer steps 5 (axial) and 7
 * (diagonal, no corner cutting) over the cells whose owner is sid (the cells the
 * search popped), from s to t, and the consistent heuristic 5 max + 2 min of |dx|,
 * |dy|; Dial's bucket queue (16 circular LIFO buckets, as py_astar57). It reuses
 * the popped cells' search records, whose fields the flood no longer needs: nx
 * holds the cost g, b (its bits) the route parent, sad the stamp -(sid + 2) that
 * marks g as valid for this search (no O(N) initialisation, no extra memory).
 * Writes the cells s..t into buf and returns their count; -1 if t is not reached
 * (not expected: both are in the cluster), -2 out of memory. */
static inline int rt_par(const Rec *r) { int v; memcpy(&v, &r->b, sizeof v); return v; }
static inline void rt_set_par(Rec *r, int v) { memcpy(&r->b, &v, sizeof v); }

static int cluster_route(const unsigned char *B, int H, int W, const int *A, int sid, Rec *R,
                         int s, int t, int *buf, IVec *bk)
{
    const int tx = t % W, ty = t / W, stamp = -(sid + 2);
#define HR(x, y) (abs(tx - (x)) > abs(ty - (y)) ? 5 * abs(tx - (x)) + 2 * abs(ty - (y)) \
                                               : 5 * abs(ty - (y)) + 2 * abs(tx - (x)))
    for (int k = 0; k < 16; k++) bk[k].n = 0;
    R[s].nx = 0; rt_set_par(&R[s], -1); R[s].sad = stamp;
    long f = HR(s % W, s / W);
    int open = 1, reached = 0;
    if (ivec_push(&bk[f & 15], s)) return -2;
    while (open > 0) {
        IVec *b = &bk[f & 15];
        if (b->n == 0) { f++; continue; }
        int i = b->a[--b->n];
        open--;
        int x = i % W, y = i / W;
        if ((long)R[i].nx + HR(x, y) != f) continue; /* stale entry */
        if (i == t) { reached = 1; break; }
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            int j = ny * W + nx;
            if (A[j] != sid || B[j]) continue;
            if (k >= 4 && (B[y * W + nx] || B[ny * W + x])) continue;
            int ng = R[i].nx + (k >= 4 ? 7 : 5);
            if (R[j].sad != stamp || ng < R[j].nx) {
                R[j].nx = ng; rt_set_par(&R[j], i); R[j].sad = stamp;
                if (ivec_push(&bk[(ng + HR(nx, ny)) & 15], j)) return -2;
                open++;
            }
        }
    }
#undef HR
    if (!reached) return -1;
    int n = 0;
    for (int c = t; c >= 0; c = rt_par(&R[c])) buf[n++] = c;
    for (int l = 0, r = n - 1; l < r; l++, r--) { int v = buf[l]; buf[l] = buf[r]; buf[r] = v; }
    return n;
}

/* Everything one flood reads and writes (see py_flood for the buffers). */
typedef struct {
    const unsigned char *B;  /* blocked, H*W */
    float *D;                /* potential distance (lazy tiles), H*W */
    int H, W;
    int *A;                  /* owner ids, H*W */
    Rec *R;                  /* records, H*W */
    int *head, *usedb;       /* NB bucket heads (all -1), used-bucket list */
    int *out;                /* visited cells, H*W */
    int *CH;                 /* optional: the widest path read off the trees, H*W */
    const unsigned char *OC; /* occupied (for the lazy tiles) */
    unsigned char *TS;       /* tile flags, NULL = D complete */
    int MARG;
    float CAP;
    int *SCR;                /* tile scratch */
    int shortest;            /* chain = the shortest route inside the cluster (cluster_route) */
    double relax;            /* with shortest: route cells down to t* - relax |t*| (0: t*) */
    unsigned long long *BM;  /* optional: bitmap of the non-empty buckets (BM_WORDS words,
                              * then BM_SUM summary words), all 0 between searches */
} Flood;

/* The bucket queue's scan for the next non-empty bucket walks down over empty buckets;
 * between far-apart potentials (a search that exhausts its clusters, or U changing
 * sign near obstacles) that is up to 2^19 buckets per step. With the bitmap of the
 * non-empty buckets (bit q set exactly when head[q] >= 0; a summary bit per word) the
 * next one is found by two count-leading-zeros: the same bucket, so the same order.
 * The bitmap lives after the NB heads in the heads buffer when that is large enough
 * (SearchWorkspace allocates it; zero there, and zero again after every search). */
#define BM_WORDS (NB / 64)
#define BM_SUM (BM_WORDS / 64)
#define HEADS_LEN_BM ((size_t)NB * 4 + (size_t)(BM_WORDS + BM_SUM) * 8)

static inline void bm_set(unsigned long long *BM, int q)
{
    BM[q >> 6] |= 1ULL << (q & 63);
    BM[BM_WORDS + (q >> 12)] |= 1ULL << ((q >> 6) & 63);
}

static inline void bm_clear(unsigned long long *BM, int q)
{
    int w = q >> 6;
    BM[w] &= ~(1ULL << (q & 63));
    if (!BM[w]) BM[BM_WORDS + (w >> 6)] &= ~(1ULL << (w & 63));
}

/* the highest non-empty bucket <= cur, or -1 */
static inline int bm_prev(const unsigned long long *BM, int cur)
{
    if (cur < 0) return -1;
    int w = cur >> 6;
    unsigned long long m = BM[w] & ((2ULL << (cur & 63)) - 1ULL);
    if ((cur & 63) == 63) m = BM[w];
    if (m) return (w << 6) | (63 - __builtin_clzll(m));
    const unsigned long long *SUM = BM + BM_WORDS;
    int sw = w >> 6;
    unsigned long long ms = (w & 63) ? SUM[sw] & ((1ULL << (w & 63)) - 1ULL) : 0ULL;
    for (;;) {
        if (ms) {
            int w2 = (sw << 6) | (63 - __builtin_clzll(ms));
            return (w2 << 6) | (63 - __builtin_clzll(BM[w2]));
        }
        if (--sw < 0) return -1;
        ms = SUM[sw];
    }
}

/* The relaxed route (relax > 0): the shortest 5-7 path s -> t over the cells of the
 * relaxed cluster, without flooding it first. The relaxed cluster -- what the
 * descending flood pops when it goes on after the contact down to bucket stopq --
 * is the connected component of a and b in {free cells with ukey(U) >= stopq}: a
 * cell is popped exactly when its flood key, the bucket of the minimum of U on its
 * tree path (key = min(ukey(U), parent's key), the queue being monotone), is at
 * least stopq, and every cell popped before the contact has a key >= the contact
 * bucket = ukey(t*) >= stopq. So an A* whose moves are restricted to that level set
 * explores the same cells in the same order as cluster_route over the flooded
 * cluster would (same membership, same moves, same tie-breaking): the same route,
 * while it evaluates U only on the cells it reaches (goal-directed) instead of
 * flooding the whole relaxed annulus. Membership: the cells this search popped
 * (state base + 2 / base + 3, which include a and b) are members; any other cell is
 * a member when the bucket of its U (the flood's expression, bit for bit) is >=
 * stopq. The records are reused as in cluster_route (nx = cost g, b = route parent,
 * sad = stamp), plus the stamp nstamp on cells found outside the level set. */
static int level_route(Flood *F, int sid, int s, int t, int ax, int ay, int bx, int by,
                       float fg, float fgam, float fdmin, int stopq, int *buf, IVec *bk)
{
    const unsigned char *B = F->B, *OC = F->OC;
    float *D = F->D;
    const int H = F->H, W = F->W, MARG = F->MARG, TCOLS = (W + TILE - 1) / TILE;
    const float CAP = F->CAP;
    unsigned char *TS = F->TS;
    int *SCR = F->SCR;
    Rec *R = F->R;
    const int tx = t % W, ty = t / W, stamp = -(sid + 2), nstamp = -(sid + 2) - (1 << 29);
    const int base = 4 * sid;
#define HR(x, y) (abs(tx - (x)) > abs(ty - (y)) ? 5 * abs(tx - (x)) + 2 * abs(ty - (y)) \
                                               : 5 * abs(ty - (y)) + 2 * abs(tx - (x)))
    for (int k = 0; k < 16; k++) bk[k].n = 0;
    R[s].nx = 0; rt_set_par(&R[s], -1); R[s].sad = stamp;
    long f = HR(s % W, s / W);
    int open = 1, reached = 0;
    if (ivec_push(&bk[f & 15], s)) return -2;
    while (open > 0) {
        IVec *b = &bk[f & 15];
        if (b->n == 0) { f++; continue; }
        int i = b->a[--b->n];
        open--;
        int x = i % W, y = i / W;
        if ((long)R[i].nx + HR(x, y) != f) continue; /* stale entry */
        if (i == t) { reached = 1; break; }
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            int j = ny * W + nx;
            if (B[j]) continue;
            if (k >= 4 && (B[y * W + nx] || B[ny * W + x])) continue;
            int sadj = R[j].sad;
            if (sadj == nstamp) continue;
            if (sadj != stamp && R[j].s != base + 2 && R[j].s != base + 3) {
                float dxa = (float)(nx - ax), dya = (float)(ny - ay);
                float dxb = (float)(nx - bx), dyb = (float)(ny - by);
                ENSURE_TILE(nx, ny);
                float Dv = D[j] > fdmin ? D[j] : fdmin;
                float u = fg / sqrtf(dxa * dxa + dya * dya) + fg / sqrtf(dxb * dxb + dyb * dyb) -
                          fgam / Dv;
                if (ukey(u) < stopq) { R[j].sad = nstamp; continue; }
            }
            int ng = R[i].nx + (k >= 4 ? 7 : 5);
            if (sadj != stamp || ng < R[j].nx) {
                R[j].nx = ng; rt_set_par(&R[j], i); R[j].sad = stamp;
                if (ivec_push(&bk[(ng + HR(nx, ny)) & 15], j)) return -2;
                open++;
            }
        }
    }
#undef HR
    if (!reached) return -1;
    int n = 0;
    for (int c = t; c >= 0; c = rt_par(&R[c])) buf[n++] = c;
    for (int l = 0, r = n - 1; l < r; l++, r--) { int v = buf[l]; buf[l] = buf[r]; buf[r] = v; }
    return n;
}

/* first: index of the midpoint in the chain (-1: none) */
typedef struct { int found, mid, nvis, nchain, first; double tstar; } FloodOut;

/* One bidirectional descending flood from a = (ax, ay) and b = (bx, by) with
 * search id sid, restricted to owner >= within when within >= 0. heads must be
 * all -1 on entry; they are all -1 again on return. */
static FloodOut flood_core(Flood *F, int within, int sid, int ax, int ay, int bx, int by,
                           double g, double gamma, double dmin)
{
    const unsigned char *B = F->B, *OC = F->OC;
    float *D = F->D;
    const int H = F->H, W = F->W, MARG = F->MARG, TCOLS = (W + TILE - 1) / TILE;
    const float CAP = F->CAP;
    unsigned char *TS = F->TS;
    int *SCR = F->SCR, *A = F->A, *head = F->head, *usedb = F->usedb, *out = F->out;
    int *CH = F->CH;
    Rec *R = F->R;
    unsigned long long *BM = F->BM;
    int nused = 0, nchain = 0;
    const int base = 4 * sid;
    int nvis = 0, found = 0, mid = -1;
    double tstar = INFINITY;
    int cur = NB - 1;
    int hi = -1; /* highest bucket ever filled: the scan for the next cell starts there */
    const float fg = (float)g, fgam = (float)gamma, fdmin = (float)dmin;
    const int offs[8] = {1, -1, W, -W, W + 1, -W + 1, W - 1, -W - 1};
    int ia = ay * W + ax, ib = by * W + bx;
    R[ia].s = base + 2;
    R[ib].s = base + 3;
    R[ia].b = R[ib].b = INFINITY;
    R[ia].sad = R[ib].sad = -1;
    R[ia].par = R[ib].par = -1;
    A[ia] = A[ib] = sid;
    out[nvis++] = ia;
    out[nvis++] = ib;
    int seeds[2] = {ia, ib};
    int i = -1, side = 0, ca = -1, cb = -1; /* ca, cb: the contact cells of a's, b's side */
    int stopq = 0, relaxed = 0; /* relax > 0: the lowest bucket of the route's cells */
    int nfront[2] = {0, 0}; /* frontier cells of a's and b's side */
    int touch = 0; /* a popped cell has a neighbour in the other side's frontier */
    for (int step = 0;; step++) {
        if (step < 2) {
            i = seeds[step];
            side = step;
        } else {
            if (cur > hi) cur = hi;
            if (BM) cur = bm_prev(BM, cur);
            else while (cur >= 0 && head[cur] < 0) cur--;
            if (cur < 0) break; /* both clusters exhausted: not connected */
            i = head[cur];
            head[cur] = R[i].nx;
            if (BM && head[cur] < 0) bm_clear(BM, cur);
            side = R[i].s - base; /* 0 or 1: frontier side */
            nfront[side]--;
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
                else if (sj == other - 2) touch = 1; /* the other side's frontier */
                continue;
            }
            if (within >= 0 && A[j] < within) continue;
            float dxa = (float)(nx - ax), dya = (float)(ny - ay);
            float dxb = (float)(nx - bx), dyb = (float)(ny - by);
            ENSURE_TILE(nx, ny);
            float Dv = D[j] > fdmin ? D[j] : fdmin;
            float u = fg / sqrtf(dxa * dxa + dya * dya) + fg / sqrtf(dxb * dxb + dyb * dyb) -
                      fgam / Dv;
            if (u < bi) { R[j].b = u; R[j].sad = j; }
            else { R[j].b = bi; R[j].sad = sadi; }
            int q = ukey(u);
            if (q > cur) q = cur;
            if (q > hi) hi = q;
            if (head[q] < 0) {
                usedb[nused++] = q;
                if (BM) bm_set(BM, q);
            }
            R[j].s = base + side;
            nfront[side]++;
            R[j].par = i;
            R[j].nx = head[q];
            head[q] = j;
        }
        if (hit >= 0 && !found) {
            found = 1;
            if (step < 2) { mid = -1; tstar = INFINITY; }
            else if (bi <= R[hit].b) { tstar = bi; mid = sadi; }
            else { tstar = R[hit].b; mid = R[hit].sad; }
            ca = side == 0 ? i : hit;
            cb = side == 0 ? hit : i;
            if (F->relax > 0 && CH && F->shortest && mid >= 0) {
                /* the route may use the cells down to t* - relax |t*|: level_route
                 * finds it without flooding them */
                stopq = ukey((float)(tstar - F->relax * fabs(tstar)));
                relaxed = 1;
            }
            break;
        }
        /* one side's cluster complete, no contact and none pending (no popped cell
         * ever had a neighbour in the other side's frontier): not connected, without
         * flooding the other side to its end. Every neighbour of a complete cluster
         * was, when its cell was popped, popped by the other side (a contact),
         * in the other side's frontier (touch), or pushed into this cluster. */
        if (step >= 1 && !touch && (nfront[0] == 0 || nfront[1] == 0)) break;
    }
    for (int k = 0; k < nused; k++) head[usedb[k]] = -1;
    if (BM)
        for (int k = 0; k < nused; k++) {
            BM[usedb[k] >> 6] = 0;
            BM[BM_WORDS + (usedb[k] >> 12)] = 0;
        }
    int first = -1;
    if (found && CH && F->shortest && mid >= 0) {
        /* the route: the shortest 5-7 path a -> b inside the cluster (the cells this
         * search popped, all with U >= t* up to the bucket resolution): a widest path
         * too, so its own minimum of U is the threshold t* and its argmin a saddle --
         * chain_refine_core takes that as the first midpoint (first = -1) */
        IVec bk[16];
        memset(bk, 0, sizeof(bk));
        int n1 = relaxed ? level_route(F, sid, ay * W + ax, by * W + bx, ax, ay, bx, by, fg,
                                       fgam, fdmin, stopq, CH, bk)
                         : cluster_route(B, H, W, A, sid, R, ay * W + ax, by * W + bx, CH, bk);
        for (int k = 0; k < 16; k++) free(bk[k].a);
        if (n1 > 0) { nchain = n1; first = 0; }
    }
    if (found && CH && first < 0) {
        /* the tree route: a's tree from its contact cell back to a (reversed), then
         * b's tree from its contact cell to b: every step is a flood move, so the
         * chain is an 8-connected path without corner cutting */
        nchain = 0;
        for (int c = ca; c >= 0; c = R[c].par) CH[nchain++] = c;
        for (int l = 0, r = nchain - 1; l < r; l++, r--) {
            int t = CH[l]; CH[l] = CH[r]; CH[r] = t;
        }
        for (int c = cb; c >= 0; c = R[c].par) CH[nchain++] = c;
        for (int k = 0; k < nchain && mid >= 0; k++) if (CH[k] == mid) { first = k; break; }
    }
    if (first == 0) first = -1; /* shortest route: chain_refine_core finds its saddle */
    FloodOut o = {found, mid, nvis, nchain, first, tstar};
    return o;
}

/* heads must be NB ints, all -1 on entry; they are all -1 again on return.
 * owner[i] = id of the last search whose cluster took cell i; with within >= 0 a
 * search may only use cells whose owner id is >= within (the parent's cluster:
 * every search since the parent ran inside the parent's subtree). */
static PyObject *py_flood(PyObject *self, PyObject *args)
{
    Py_buffer blk, dbuf, allow, recs, heads, vis, used, occb, tilb;
    PyObject *chainobj, *routeobj = Py_None;
    int H, W, within, sid, ax, ay, bx, by, MARG;
    double g, gamma, dmin, capd, relax = 0.0;
    if (!PyArg_ParseTuple(args, "y*w*iiw*iw*iw*w*w*iiiidddy*w*idO|Od", &blk, &dbuf, &H, &W,
                          &allow, &within, &recs, &sid, &heads, &used, &vis, &ax, &ay, &bx, &by,
                          &g, &gamma, &dmin, &occb, &tilb, &MARG, &capd, &chainobj, &routeobj,
                          &relax))
        return NULL;
    /* optional output: a route a..b through the cluster (see flood_core) */
    Py_buffer chb;
    int *CH = NULL;
    if (chainobj != Py_None) {
        if (PyObject_GetBuffer(chainobj, &chb, PyBUF_WRITABLE) < 0) {
            PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&allow);
            PyBuffer_Release(&recs); PyBuffer_Release(&heads); PyBuffer_Release(&vis);
            PyBuffer_Release(&used); PyBuffer_Release(&occb); PyBuffer_Release(&tilb);
            return NULL;
        }
        CH = (int *)chb.buf;
    }
    /* optional flag (truthy): the chain is then the shortest route inside the
     * cluster (cluster_route), else the tree paths */
    int shortest = routeobj != Py_None && CH && PyObject_IsTrue(routeobj) == 1;
    int *SCR = tile_scratch(MARG);
    if (!SCR) {
        PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&allow);
        PyBuffer_Release(&recs); PyBuffer_Release(&heads); PyBuffer_Release(&vis);
        PyBuffer_Release(&used); PyBuffer_Release(&occb); PyBuffer_Release(&tilb);
        if (CH) PyBuffer_Release(&chb);
        return PyErr_NoMemory();
    }
    Flood F = {(const unsigned char *)blk.buf, (float *)dbuf.buf, H, W, (int *)allow.buf,
               (Rec *)recs.buf, (int *)heads.buf, (int *)used.buf, (int *)vis.buf, CH,
               (const unsigned char *)occb.buf, (unsigned char *)tilb.buf, MARG,
               (float)capd, SCR, shortest, relax,
               (size_t)heads.len >= HEADS_LEN_BM
                   ? (unsigned long long *)((int *)heads.buf + NB) : NULL};
    FloodOut o;
    Py_BEGIN_ALLOW_THREADS
    o = flood_core(&F, within, sid, ax, ay, bx, by, g, gamma, dmin);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&allow);
    PyBuffer_Release(&recs); PyBuffer_Release(&heads); PyBuffer_Release(&vis);
    PyBuffer_Release(&used); PyBuffer_Release(&occb); PyBuffer_Release(&tilb);
    free(SCR);
    if (CH) PyBuffer_Release(&chb);
    return Py_BuildValue("iidiii", o.found, o.mid, o.tstar, o.nvis, o.nchain, o.first);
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

/* The working memory of one best-first grid search (py_astar, py_theta_star):
 * cost-to-come, parent, closed flag per cell and the growable open heap. */
typedef struct {
    double *gc;
    int *par;
    unsigned char *closed;
    HNode *hp;
    size_t cap;
    int n;
} GridSearch;

static void search_free(GridSearch *s)
{
    free(s->gc); free(s->par); free(s->closed); free(s->hp);
}

/* 1 on success; 0 (everything freed) when out of memory. gc is left to the caller
 * to fill (with the GIL released). */
static int search_alloc(GridSearch *s, size_t N)
{
    s->gc = (double *)malloc(sizeof(double) * N);
    s->par = (int *)malloc(sizeof(int) * N);
    s->closed = (unsigned char *)calloc(N, 1);
    s->cap = 1024;
    s->hp = (HNode *)malloc(sizeof(HNode) * s->cap);
    s->n = 0;
    if (!s->gc || !s->par || !s->closed || !s->hp) {
        search_free(s);
        return 0;
    }
    return 1;
}

/* Push onto the open heap, doubling it when full; 0 when out of memory. */
static int search_push(GridSearch *s, HNode e)
{
    if ((size_t)s->n + 1 > s->cap) {
        HNode *nh = (HNode *)realloc(s->hp, sizeof(HNode) * s->cap * 2);
        if (!nh) return 0;
        s->hp = nh;
        s->cap *= 2;
    }
    heap_push(s->hp, &s->n, e);
    return 1;
}

#define SQ2 1.4142135623730951

/* The heuristic of grid_search for the offset (dx, dy) to the goal (cells): octile
 * max - min + sqrt 2 min (A*) or Euclidean (Theta*). */
static inline double search_h(int any_angle, int dx, int dy)
{
    if (any_angle) return hypot((double)dx, (double)dy);
    int adx = abs(dx), ady = abs(dy);
    return (adx > ady ? adx - ady : ady - adx) + SQ2 * (adx < ady ? adx : ady);
}

/* Best-first search over the 8-connected grid of the blocked mask B (no corner
 * cutting) from (sx, sy) to (gx, gy), with the working memory s:
 *   any_angle 0: A*, octile heuristic, step costs 1 and sqrt 2;
 *   any_angle 1: Theta*, Euclidean heuristic; the relaxation of a neighbour first
 *   tries the straight line from the expanded cell's parent (supercover line of
 *   sight), else the grid step.
 * Writes the path's vertices (x, y), start first, to out and their number to
 * *npath; returns the path's cost (cells), -1.0 when unreachable, -2.0 when out of
 * memory. par[start] = start marks the root. Runs without the GIL. */
static double grid_search(const unsigned char *B, int H, int W, int sx, int sy, int gx,
                          int gy, int any_angle, GridSearch *s, int *out, int *npath)
{
    double *gc = s->gc;
    int *par = s->par;
    unsigned char *closed = s->closed;
    size_t N = (size_t)H * W;
    double cost = -1.0;
    *npath = 0;
    for (size_t k = 0; k < N; k++) gc[k] = INFINITY;
    int is = sy * W + sx, ig = gy * W + gx;
    gc[is] = 0.0;
    par[is] = is;
    {
        double h = search_h(any_angle, gx - sx, gy - sy);
        HNode e = {h, h, is};
        search_push(s, e);  /* cannot fail: the heap starts with room */
    }
    while (s->n > 0) {
        HNode e = heap_pop(s->hp, &s->n);
        int i = e.i;
        if (closed[i]) continue;
        closed[i] = 1;
        if (i == ig) { cost = gc[i]; break; }
        int x = i % W, y = i / W, pp = par[i];
        int ppx = any_angle ? pp % W : 0, ppy = any_angle ? pp / W : 0;
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            int j = ny * W + nx;
            if (B[j] || closed[j]) continue;
            if (k >= 4 && (B[y * W + nx] || B[ny * W + x])) continue;
            double ng;
            int pj;
            if (any_angle && pp != i && sc_free(B, H, W, ppx, ppy, nx, ny)) {
                ng = gc[pp] + hypot((double)(nx - ppx), (double)(ny - ppy));
                pj = pp;
            } else {
                ng = gc[i] + (k >= 4 ? SQ2 : 1.0);
                pj = i;
            }
            if (ng < gc[j]) {
                gc[j] = ng;
                par[j] = pj;
                double h = search_h(any_angle, gx - nx, gy - ny);
                HNode ne = {ng + h, h, j};
                if (!search_push(s, ne)) { cost = -2.0; s->n = 0; break; }
            }
        }
    }
    if (cost >= 0.0) {
        int m = 1;
        for (int i = ig; i != is; i = par[i]) m++;
        *npath = m;
        int k = m - 1;
        for (int i = ig;; i = par[i], k--) {
            out[2 * k] = i % W;
            out[2 * k + 1] = i / W;
            if (i == is) break;
        }
    }
    return cost;
}

/* (blocked u8, H, W, sx, sy, gx, gy, out i32[2N]) -> (cost, n): grid_search from
 * Python, the GIL released while it runs; MemoryError when out of memory. */
static PyObject *search_entry(PyObject *args, int any_angle)
{
    Py_buffer blk, outp;
    int H, W, sx, sy, gx, gy;
    if (!PyArg_ParseTuple(args, "y*iiiiiiw*", &blk, &H, &W, &sx, &sy, &gx, &gy, &outp))
        return NULL;
    GridSearch s;
    if (!search_alloc(&s, (size_t)H * W)) {
        PyBuffer_Release(&blk); PyBuffer_Release(&outp);
        return PyErr_NoMemory();
    }
    double cost;
    int npath;
    Py_BEGIN_ALLOW_THREADS
    cost = grid_search((const unsigned char *)blk.buf, H, W, sx, sy, gx, gy, any_angle, &s,
                       (int *)outp.buf, &npath);
    Py_END_ALLOW_THREADS
    search_free(&s);
    PyBuffer_Release(&blk);
    PyBuffer_Release(&outp);
    if (cost == -2.0) return PyErr_NoMemory();
    return Py_BuildValue("di", cost, npath);
}

/* astar(blocked u8, H, W, sx, sy, gx, gy, out i32[2N]) -> (cost, n): 8-connected A*,
 * octile heuristic, no corner cutting (grid_search with any_angle 0). */
static PyObject *py_astar(PyObject *self, PyObject *args)
{
    return search_entry(args, 0);
}


/* ---------------------------------------------------------------------------
 * theta_star(blocked u8, H, W, sx, sy, gx, gy, out i32[2N]) -> (length, n)
 * Theta* (Nash, Daniel, Koenig & Felner 2007, "Theta*: any-angle path planning
 * on grids"), the any-angle length reference of benchmarks/planner.py: A* over
 * the 8-connected grid (no corner cutting) whose relaxation also tries the
 * straight line from the parent of the expanded cell (line of sight = the
 * supercover line, as in the planners), Euclidean heuristic, binary heap.
 * Returns the polyline length (cells) and its vertices, or (-1, 0). */
static PyObject *py_theta_star(PyObject *self, PyObject *args)
{
    return search_entry(args, 1);
}


/* ---------------------------------------------------------------------------
 * Chamfer 5-7-11 distance (Borgefors 1986, "Distance transformations in digital
 * images"): two raster passes over a 5x5 mask with integer weights 5 (axial),
 * 7 (diagonal), 11 (knight). The result is exact for the chamfer norm
 *     |(dx, dy)|_c = 5 max + min        if min <= max / 2
 *                  = 4 max + 3 min      otherwise
 * which lies within [0.9839, 1.0198] x 5 x the Euclidean norm. Per row, the
 * terms from the rows above are a vectorisable min; the left (forward) / right
 * (backward) neighbour is a sequential scan. out = chamfer / 5 (cells), inf when
 * the map has no obstacle. */
/* d[c] = min(d[c] or seed, n1[c] + 5, n1[c +- 1] + 7, n1[c +- 2] + 11, n2[c +- 1] + 11):
 * the terms of the 5x5 mask from the previous one or two rows (vectorisable). */
static void cham_rows(int *restrict d, const int *restrict n1, const int *restrict n2,
                      const unsigned char *restrict orow, int W)
{
    for (int c = 0; c < W; c++) {
        int v = orow ? (orow[c] ? 0 : CBIG) : d[c];
        int t;
        t = n1[c] + 5; v = t < v ? t : v;
        t = n1[c - 1] + 7; v = t < v ? t : v;
        t = n1[c + 1] + 7; v = t < v ? t : v;
        t = n1[c - 2] + 11; v = t < v ? t : v;
        t = n1[c + 2] + 11; v = t < v ? t : v;
        t = n2[c - 1] + 11; v = t < v ? t : v;
        t = n2[c + 1] + 11; v = t < v ? t : v;
        d[c] = v;
    }
}
static PyObject *py_chamfer(PyObject *self, PyObject *args)
{
    Py_buffer occ, out;
    int H, W;
    if (!PyArg_ParseTuple(args, "y*iiw*", &occ, &H, &W, &out)) return NULL;
    const unsigned char *o = (const unsigned char *)occ.buf;
    float *res = (float *)out.buf;
    const int P = W + 4; /* two padding columns each side */
    int *buf = (int *)malloc(sizeof(int) * (size_t)(H + 4) * P);
    if (!buf) {
        PyBuffer_Release(&occ); PyBuffer_Release(&out);
        return PyErr_NoMemory();
    }
    int any = 0;
    Py_BEGIN_ALLOW_THREADS
    for (size_t k = 0; k < (size_t)(H + 4) * P; k++) buf[k] = CBIG;
    /* forward: rows top to bottom, neighbours above and to the left */
    for (int r = 0; r < H; r++) {
        int *restrict d = buf + (size_t)(r + 2) * P + 2;
        cham_rows(d, d - P, d - 2 * P, o + (size_t)r * W, W);
        int prev = CBIG; /* left neighbour, branch-free running min */
        for (int c = 0; c < W; c++) {
            int t = prev + 5, v = d[c];
            prev = t < v ? t : v;
            d[c] = prev;
        }
    }
    /* backward: rows bottom to top, neighbours below and to the right */
    for (int r = H - 1; r >= 0; r--) {
        int *restrict d = buf + (size_t)(r + 2) * P + 2;
        cham_rows(d, d + P, d + 2 * P, NULL, W);
        int prev = CBIG;
        for (int c = W - 1; c >= 0; c--) {
            int t = prev + 5, v = d[c];
            prev = t < v ? t : v;
            d[c] = prev;
        }
        float *orow = res + (size_t)r * W;
        int z = 0;
        for (int c = 0; c < W; c++) {
            orow[c] = d[c] >= CBIG / 2 ? (float)INFINITY : 0.2f * (float)d[c];
            z |= d[c] == 0;
        }
        any |= z;
    }
    Py_END_ALLOW_THREADS
    free(buf);
    PyBuffer_Release(&occ);
    PyBuffer_Release(&out);
    return PyBool_FromLong(any);
}

/* ---------------------------------------------------------------------------
 * Block reduction for the coarse grids: for blocks of s x s cells (cells outside
 * the map count as blocked), any_out = some cell blocked, all_out = every cell
 * blocked. One pass over the input. */
static PyObject *py_block_reduce(PyObject *self, PyObject *args)
{
    Py_buffer blk, oany, oall;
    int H, W, s;
    if (!PyArg_ParseTuple(args, "y*iiiw*w*", &blk, &H, &W, &s, &oany, &oall)) return NULL;
    const unsigned char *B = (const unsigned char *)blk.buf;
    unsigned char *NA = (unsigned char *)oany.buf, *NL = (unsigned char *)oall.buf;
    const int R = (H + s - 1) / s, C = (W + s - 1) / s;
    Py_BEGIN_ALLOW_THREADS
    for (int k = 0; k < R * C; k++) { NA[k] = 0; NL[k] = 1; }
    for (int r = 0; r < H; r++) {
        const unsigned char *row = B + (size_t)r * W;
        unsigned char *ra = NA + (size_t)(r / s) * C, *rl = NL + (size_t)(r / s) * C;
        int bc0 = 0;
        if (s == 8) { /* a block row is one 64-bit word: any = word != 0, all = no zero byte */
            const uint64_t ONES = 0x0101010101010101ull, HIGH = 0x8080808080808080ull;
            for (; bc0 < W / 8; bc0++) {
                uint64_t w;
                memcpy(&w, row + 8 * (size_t)bc0, 8);
                ra[bc0] |= w != 0;
                rl[bc0] &= ((w - ONES) & ~w & HIGH) == 0;
            }
        } else if (s == 2) {
            for (; bc0 < W / 2; bc0++) {
                unsigned char x = row[2 * bc0], y = row[2 * bc0 + 1];
                ra[bc0] |= (x | y) != 0;
                rl[bc0] &= x != 0 && y != 0;
            }
        } else if (s == 4) {
            const uint32_t ONES = 0x01010101u, HIGH = 0x80808080u;
            for (; bc0 < W / 4; bc0++) {
                uint32_t w;
                memcpy(&w, row + 4 * (size_t)bc0, 4);
                ra[bc0] |= w != 0;
                rl[bc0] &= ((w - ONES) & ~w & HIGH) == 0;
            }
        }
        for (int bc = bc0; bc < C; bc++) {
            int c0 = bc * s, c1 = c0 + s < W ? c0 + s : W;
            unsigned char a = 0, l = 1;
            for (int c = c0; c < c1; c++) { a |= row[c] != 0; l &= row[c] != 0; }
            ra[bc] |= a;
            rl[bc] &= l;
        }
    }
    /* blocks reaching outside the map hold (virtual) blocked cells */
    if (W % s) for (int br = 0; br < R; br++) NA[(size_t)br * C + C - 1] = 1;
    if (H % s) for (int bc = 0; bc < C; bc++) NA[(size_t)(R - 1) * C + bc] = 1;
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&blk); PyBuffer_Release(&oany); PyBuffer_Release(&oall);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------------------
 * Exact minimum clearance of a polyline without a full EDT:
 * path_clearance(occ u8, approx f32, H, W, pts i32[2K], K) -> float
 * = min over the supercover cells of every segment of the Euclidean distance
 * (centre to centre) to the nearest occupied cell; inf when there is none.
 * approx is the chamfer 5-7-11 distance / 5, so the exact distance is
 * >= approx / 1.0198 (see py_chamfer): cells whose bound cannot beat the best
 * so far are skipped, the others get an exact ring search (Chebyshev ring k only
 * holds cells at distance >= k) stopped as soon as k^2 >= the best squared
 * distance. */
/* The kernel of path_clearance (no Python objects; SCR: tile_scratch(MARG)).
 * Returns the distance (inf: no obstacle), or -1.0 when out of memory. */
static double clearance_core(const unsigned char *O, float *A, int H, int W, const int *Pt,
                             int K, unsigned char *TS, int MARG, float CAP, int *SCR)
{
    const unsigned char *OC = O;
    float *D = A;
    const int TCOLS = (W + TILE - 1) / TILE;
    long best = -1; /* squared distance; -1 = none yet (inf) */
    const double LB = 0.98; /* < 1 / 1.0198, the chamfer's largest over-estimate */
    int maxk = H > W ? H : W;
    int cap = 0;
    int *cells = NULL;
    int err = 0;
    /* phase 0: only cells whose distance tile exists (a good bound early, as
     * paths run close to obstacles); phase 1: the rest -- with a bound of at most
     * 10 cells a ring search is cheaper than computing the cell's tile. */
    int done = 0;
    for (int phase = 0; phase < 2 && !done && !err; phase++)
    for (int s = 0; (s + 1 < K || (K == 1 && s == 0)) && !done; s++) {
        int x0 = Pt[2 * s], y0 = Pt[2 * s + 1];
        int x1 = K == 1 ? x0 : Pt[2 * s + 2], y1 = K == 1 ? y0 : Pt[2 * s + 3];
        int need = 2 * (abs(x1 - x0) + abs(y1 - y0)) + 2;
        if (need > cap) {
            int *nc = (int *)realloc(cells, sizeof(int) * 2 * (size_t)need);
            if (!nc) { err = 1; break; }
            cells = nc; cap = need;
        }
        int n = sc_cells(x0, y0, x1, y1, cells);
        for (int k = 0; k < n; k++) {
            int x = cells[2 * k], y = cells[2 * k + 1];
            if (x < 0 || y < 0 || x >= W || y >= H) continue;
            int have = !TS || TS[(y >> TILE_SHIFT) * TCOLS + (x >> TILE_SHIFT)];
            if (phase == 0 && !have) continue;
            if (have || best < 0 || best > 100) {
                ENSURE_TILE(x, y);
                float a = A[(size_t)y * W + x];
                if (isinf(a)) continue; /* no obstacle in the map */
                double lb = LB * (double)a;
                if (best >= 0 && lb * lb >= (double)best) continue;
            }
            if (O[(size_t)y * W + x]) { best = 0; continue; }
            long cur = best;
            for (int r = 1; r <= maxk; r++) {
                if (cur >= 0 && (long)r * r >= cur) break;
                int ya = y - r, yb = y + r, xa = x - r, xb = x + r;
                for (int xx = xa; xx <= xb; xx++) {
                    if (xx < 0 || xx >= W) continue;
                    long ddx = (long)(xx - x) * (xx - x);
                    if (ya >= 0 && O[(size_t)ya * W + xx] && (cur < 0 || ddx + (long)r * r < cur))
                        cur = ddx + (long)r * r;
                    if (yb < H && O[(size_t)yb * W + xx] && (cur < 0 || ddx + (long)r * r < cur))
                        cur = ddx + (long)r * r;
                }
                for (int yy = ya + 1; yy < yb; yy++) {
                    if (yy < 0 || yy >= H) continue;
                    long ddy = (long)(yy - y) * (yy - y);
                    if (xa >= 0 && O[(size_t)yy * W + xa] && (cur < 0 || ddy + (long)r * r < cur))
                        cur = ddy + (long)r * r;
                    if (xb < W && O[(size_t)yy * W + xb] && (cur < 0 || ddy + (long)r * r < cur))
                        cur = ddy + (long)r * r;
                }
            }
            if (cur >= 0 && (best < 0 || cur < best)) best = cur;
            if (cur < 0) { done = 1; break; } /* a full search found no obstacle at all */
        }
    }
    free(cells);
    if (err) return -1.0;
    return best < 0 ? INFINITY : sqrt((double)best);
}

static PyObject *py_path_clearance(PyObject *self, PyObject *args)
{
    Py_buffer occ, apx, pts, tilb;
    int H, W, K, MARG;
    double capd;
    if (!PyArg_ParseTuple(args, "y*w*iiy*iw*id", &occ, &apx, &H, &W, &pts, &K, &tilb, &MARG,
                          &capd))
        return NULL;
    int *SCR = tile_scratch(MARG);
    double v = -1.0;
    if (SCR) {
        Py_BEGIN_ALLOW_THREADS
        v = clearance_core((const unsigned char *)occ.buf, (float *)apx.buf, H, W,
                           (const int *)pts.buf, K, (unsigned char *)tilb.buf, MARG,
                           (float)capd, SCR);
        Py_END_ALLOW_THREADS
    }
    free(SCR);
    PyBuffer_Release(&occ); PyBuffer_Release(&apx); PyBuffer_Release(&pts);
    PyBuffer_Release(&tilb);
    if (v < 0) return PyErr_NoMemory();
    return PyFloat_FromDouble(v);
}

/* ---------------------------------------------------------------------------
 * Waypoint smoothing, the compiled twin of nav.midpoint.drop_redundant and
 * densify (same operations in the same order, same floating point: identical
 * output). smooth(blocked u8, H, W, pts i32[2K], K, spacing, passes) -> list of
 * (x, y): drop_redundant, then passes x (densify, drop_redundant). */
static int drop_red(const unsigned char *B, int H, int W, const int *in, int n, int *out)
{
    if (n <= 2) { memcpy(out, in, sizeof(int) * 2 * (size_t)n); return n; }
    int m = 0, i = 0;
    out[2 * m] = in[0]; out[2 * m + 1] = in[1]; m++;
    while (i < n - 1) {
        int j = i + 1;
        while (j + 1 < n && sc_free(B, H, W, in[2 * i], in[2 * i + 1], in[2 * j + 2], in[2 * j + 3]))
            j++;
        out[2 * m] = in[2 * j]; out[2 * m + 1] = in[2 * j + 1]; m++;
        i = j;
    }
    return m;
}

static double py_floordiv(double vx, double wx)
{
    /* CPython's float floor division (Objects/floatobject.c, float_divmod) */
    double mod = fmod(vx, wx);
    double div = (vx - mod) / wx;
    if (mod) {
        if ((wx < 0) != (mod < 0)) div -= 1.0;
    }
    double fd;
    if (div) {
        fd = floor(div);
        if (div - fd > 0.5) fd += 1.0;
    } else {
        fd = copysign(0.0, vx / wx);
    }
    return fd;
}

static int densify_c(const unsigned char *B, int H, int W, const int *in, int n, double spacing,
                     int *out, size_t cap)
{
    int m = 0;
    out[0] = in[0]; out[1] = in[1]; m = 1;
    for (int s = 0; s + 1 < n; s++) {
        int px = in[2 * s], py = in[2 * s + 1], qx = in[2 * s + 2], qy = in[2 * s + 3];
        int k_n = (int)py_floordiv(hypot((double)(qx - px), (double)(qy - py)), spacing);
        for (int k = 1; k < k_n; k++) {
            double t = (double)k / (double)k_n;
            int cx = (int)nearbyint((double)px + t * (double)(qx - px));
            int cy = (int)nearbyint((double)py + t * (double)(qy - py));
            int lx = out[2 * m - 2], ly = out[2 * m - 1];
            if ((size_t)m + 2 >= cap) return -1;
            if ((cx != lx || cy != ly) && (cx != qx || cy != qy) &&
                sc_free(B, H, W, lx, ly, cx, cy) && sc_free(B, H, W, cx, cy, qx, qy)) {
                out[2 * m] = cx; out[2 * m + 1] = cy; m++;
            }
        }
        if ((size_t)m + 2 >= cap) return -1;
        if (qx != out[2 * m - 2] || qy != out[2 * m - 1]) {
            out[2 * m] = qx; out[2 * m + 1] = qy; m++;
        }
    }
    return m;
}

/* drop_redundant, then passes x (densify, drop_redundant) of the K points P into
 * a newly allocated buffer *res (caller frees); returns the count, -1 when out of
 * memory, -2 on a buffer overflow. */
static int smooth_core(const unsigned char *B, int H, int W, const int *P, int K, double spacing,
                       int passes, int **res)
{
    /* capacity: densify emits at most floor(len / spacing) + 1 points per segment;
     * densified points are rounded to cells, so later passes may be a little
     * longer: generous capacity, and densify_c checks it (-1 = overflow). */
    double total = 0.0;
    for (int s = 0; s + 1 < K; s++)
        total += hypot((double)(P[2 * s + 2] - P[2 * s]), (double)(P[2 * s + 3] - P[2 * s + 1]));
    size_t cap = 2 * (size_t)(total / spacing) + 4 * (size_t)K + 64;
    int *a = (int *)malloc(sizeof(int) * 2 * cap), *b = (int *)malloc(sizeof(int) * 2 * cap);
    *res = NULL;
    if (!a || !b) { free(a); free(b); return -1; }
    int n = drop_red(B, H, W, P, K, a);
    for (int p = 0; p < passes; p++) {
        int m = densify_c(B, H, W, a, n, spacing, b, cap);
        if (m < 0) { free(a); free(b); return -2; }
        n = drop_red(B, H, W, b, m, a);
    }
    free(b);
    *res = a;
    return n;
}

static PyObject *pairs_list(const int *a, int n)
{
    PyObject *lst = PyList_New(n);
    for (int k = 0; lst && k < n; k++) {
        PyObject *t = Py_BuildValue("(ii)", a[2 * k], a[2 * k + 1]);
        if (!t) { Py_DECREF(lst); return NULL; }
        PyList_SET_ITEM(lst, k, t);
    }
    return lst;
}

static PyObject *py_smooth(PyObject *self, PyObject *args)
{
    Py_buffer blk, pts;
    int H, W, K, passes;
    double spacing;
    if (!PyArg_ParseTuple(args, "y*iiy*idi", &blk, &H, &W, &pts, &K, &spacing, &passes))
        return NULL;
    if (!(spacing >= 0.5) || K < 1) {
        PyBuffer_Release(&blk); PyBuffer_Release(&pts);
        PyErr_SetString(PyExc_ValueError, K < 1 ? "smooth needs >= 1 point"
                                                : "smooth: spacing must be >= 0.5 cells");
        return NULL;
    }
    int *a = NULL, n;
    Py_BEGIN_ALLOW_THREADS
    n = smooth_core((const unsigned char *)blk.buf, H, W, (const int *)pts.buf, K, spacing,
                    passes, &a);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&blk); PyBuffer_Release(&pts);
    if (n == -1) return PyErr_NoMemory();
    if (n == -2) {
        PyErr_SetString(PyExc_RuntimeError, "smooth: point buffer overflow");
        return NULL;
    }
    PyObject *lst = pairs_list(a, n);
    free(a);
    return lst;
}

/* ---------------------------------------------------------------------------
 * plan_tree: the whole fine stage of the midpoint planner's "tree" refinement in
 * one call (nav/midpoint.py, MidpointPlanner._refine_tree: same operations).
 * plan_tree(blocked u8, D f32, H, W, owner i32, records, heads, used, visited,
 *           chain i32[H*W], pts i32[2K], K, sid0, g_scale, g_fixed, gamma, dmin,
 *           occ u8, tiles u8, margin, cap, spacing, passes, shortest, relax)
 *   -> (status, points bytes (int32 x, y pairs), midpoints [(x, y)], n_searches, n_ids,
 *       length)
 * For each consecutive pair of pts without line of sight: one flood (search id
 * sid0, sid0 + 1, ...) that returns a route through its midpoint (shortest: the
 * shortest route inside its cluster, cluster_route; else the flood-tree paths),
 * then the recursion along it
 * (chain_refine_core); the pair is replaced by the waypoints found. Then, with
 * passes >= 0, smooth_core. status 0 = done, 1 = a pair is not connected; length =
 * the polyline length of the points (cells, summed in order). */
static void chain_refine_core(const unsigned char *B, float *D, int H, int W, const int *C, int L,
                              double gscale, double gfixed, double gamma, double dmin,
                              const unsigned char *OC, unsigned char *TS, int MARG, float CAP,
                              int *SCR, int *OP, int *OM, int *stk, int first, int *np_out,
                              int *nm_out);
typedef struct { int *a; int n, cap; } PVec; /* (x, y) pairs */

static int pvec_push(PVec *v, int x, int y)
{
    if (v->n == v->cap) {
        int nc = v->cap ? 2 * v->cap : 64;
        int *na = (int *)realloc(v->a, sizeof(int) * 2 * (size_t)nc);
        if (!na) return -1;
        v->a = na; v->cap = nc;
    }
    v->a[2 * v->n] = x; v->a[2 * v->n + 1] = y; v->n++;
    return 0;
}

/* The kernel of plan_tree (no Python objects, no GIL needed): the refined points go
 * to out, the midpoints to mids; with passes >= 0 the smoothed points to *sm (*nsm of
 * them; *sm stays NULL otherwise). Returns 0 (done), 1 (a pair is not connected) or
 * -1 (out of memory). */
static int plan_tree_core(Flood *F, const int *P, int K, int sid0, double gscale,
                          double gfixed, double gamma, double dmin, double spacing, int passes,
                          PVec *out, PVec *mids, int **sm, int *nsm, int *nsearch, int *nids)
{
    const int H = F->H, W = F->W;
    const int *C = F->CH;
    int *OP = NULL, *OM = NULL, *stk = NULL, ccap = 0;
    int status = 0, oom = 0;
    *nsearch = *nids = 0;
    *sm = NULL;
    *nsm = 0;
    for (int k = 0; k < K && !oom && !status; k++) {
        int px = P[2 * k], py = P[2 * k + 1];
        if (pvec_push(out, px, py)) { oom = 1; break; }
        if (k + 1 == K) break;
        int qx = P[2 * k + 2], qy = P[2 * k + 3];
        if (sc_free(F->B, H, W, px, py, qx, qy)) continue;
        double g = gfixed > 0 ? gfixed : gscale * hypot((double)(qx - px), (double)(qy - py));
        FloodOut o = flood_core(F, -1, sid0 + *nids, px, py, qx, qy, g, gamma, dmin);
        (*nids)++;
        (*nsearch)++;
        if (!o.found) { status = 1; break; }
        if (o.nchain > ccap) {
            ccap = 2 * o.nchain;
            free(OP); free(OM); free(stk);
            OP = (int *)malloc(sizeof(int) * (size_t)ccap);
            OM = (int *)malloc(sizeof(int) * (size_t)ccap);
            stk = (int *)malloc(sizeof(int) * 2 * (size_t)(ccap + 2));
            if (!OP || !OM || !stk) { oom = 1; break; }
        }
        int np, nm;
        chain_refine_core(F->B, F->D, H, W, C, o.nchain, gscale, gfixed, gamma, dmin, F->OC,
                          F->TS, F->MARG, F->CAP, F->SCR, OP, OM, stk, o.first, &np, &nm);
        for (int t = 1; t + 1 < np && !oom; t++)
            oom = pvec_push(out, C[OP[t]] % W, C[OP[t]] / W) != 0;
        for (int t = 0; t < nm && !oom; t++)
            oom = pvec_push(mids, C[OM[t]] % W, C[OM[t]] / W) != 0;
    }
    free(OP); free(OM); free(stk);
    /* a start that sees its goal is the straight segment, not smoothed (as
     * MidpointPlanner._iter: densify + drop could bend it) */
    if (!oom && !status && passes >= 0 && !(K == 2 && *nids == 0)) {
        *nsm = smooth_core(F->B, H, W, out->a, out->n, spacing, passes, sm);
        if (*nsm < 0) oom = 1;
    }
    return oom ? -1 : status;
}

static double polyline_len(const int *fa, int fn)
{
    double length = 0.0;
    for (int k = 0; k + 1 < fn; k++)
        length += hypot((double)(fa[2 * k + 2] - fa[2 * k]), (double)(fa[2 * k + 3] - fa[2 * k + 1]));
    return length;
}

static PyObject *py_plan_tree(PyObject *self, PyObject *args)
{
    Py_buffer blk, dbuf, allow, recs, heads, used, vis, chn, pts, occb, tilb;
    int H, W, K, sid0, MARG, passes, shortest;
    double gscale, gfixed, gamma, dmin, capd, spacing, relax;
    if (!PyArg_ParseTuple(args, "y*w*iiw*w*w*w*w*w*y*iiddddy*w*iddipd", &blk, &dbuf, &H, &W,
                          &allow, &recs, &heads, &used, &vis, &chn, &pts, &K, &sid0, &gscale,
                          &gfixed, &gamma, &dmin, &occb, &tilb, &MARG, &capd, &spacing,
                          &passes, &shortest, &relax))
        return NULL;
    int *SCR = tile_scratch(MARG);
    PVec out = {NULL, 0, 0}, mids = {NULL, 0, 0};
    int status = 0, nsearch = 0, nids = 0, oom = 0, nsm = 0;
    int *sm = NULL;
    if (!SCR || K < 1 || !(spacing >= 0.5)) {
        oom = 1;
    } else {
        Flood F = {(const unsigned char *)blk.buf, (float *)dbuf.buf, H, W, (int *)allow.buf,
                   (Rec *)recs.buf, (int *)heads.buf, (int *)used.buf, (int *)vis.buf,
                   (int *)chn.buf, (const unsigned char *)occb.buf, (unsigned char *)tilb.buf,
                   MARG, (float)capd, SCR, shortest, relax,
                   (size_t)heads.len >= HEADS_LEN_BM
                       ? (unsigned long long *)((int *)heads.buf + NB) : NULL};
        Py_BEGIN_ALLOW_THREADS
        status = plan_tree_core(&F, (const int *)pts.buf, K, sid0, gscale, gfixed, gamma, dmin,
                                spacing, passes, &out, &mids, &sm, &nsm, &nsearch, &nids);
        Py_END_ALLOW_THREADS
        if (status < 0) { oom = 1; status = 0; }
    }
    free(SCR);
    PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&allow);
    PyBuffer_Release(&recs); PyBuffer_Release(&heads); PyBuffer_Release(&used);
    PyBuffer_Release(&vis); PyBuffer_Release(&chn); PyBuffer_Release(&pts);
    PyBuffer_Release(&occb); PyBuffer_Release(&tilb);
    if (oom) {
        free(out.a); free(mids.a); free(sm);
        if (K < 1 || !(spacing >= 0.5)) {
            PyErr_SetString(PyExc_ValueError, "plan_tree: needs >= 1 point, spacing >= 0.5");
            return NULL;
        }
        return PyErr_NoMemory();
    }
    const int *fa = sm ? sm : out.a;
    int fn = sm ? nsm : out.n;
    double length = polyline_len(fa, fn);
    PyObject *lp = PyBytes_FromStringAndSize((const char *)fa, (Py_ssize_t)sizeof(int) * 2 * fn);
    PyObject *lm = pairs_list(mids.a, mids.n);
    free(out.a); free(mids.a); free(sm);
    if (!lp || !lm) { Py_XDECREF(lp); Py_XDECREF(lm); return NULL; }
    return Py_BuildValue("iNNiid", status, lp, lm, nsearch, nids, length);
}

/* ---------------------------------------------------------------------------
 * One whole fine query with buffers bound once (MidpointPlanner._plan_fast: the
 * fixed cost per query of small maps is mostly argument parsing and the result's
 * assembly in Python otherwise).
 * plan_ctx(blocked u8, D f32, H, W, owner, records, heads, used, visited, chain,
 *          occ u8, tiles u8, margin, cap, c_occ u8, c_dist f32, c_tiles u8, c_margin,
 *          c_cap, g_scale, g_fixed, gamma, dmin, spacing, passes, shortest, relax)
 *   -> capsule holding the buffers (released with it). The first 14 as plan_tree's;
 *      c_*: the clearance's (as path_clearance: the occupied cells and a lower bound
 *      of their distance, lazily tiled or complete).
 * plan_query(ctx, ax, ay, bx, by, sid0, res_m, cx_m, cy_m)
 *   -> (status, waypoints (K x 2 float64 cells, bytearray), waypoints_m (same, world),
 *       midpoints [(x, y)], n_searches, n_ids, length, clearance)
 * status: 0 found, 1 not connected, 2 / 3 start occupied / blocked, 4 / 5 goal
 * occupied / blocked (endpoint_problem's order). A start equal to its goal is the
 * one-point path. World coordinates: (x res_m + cx_m, -y res_m + cy_m), i.e.
 * GridMap.cell_to_world with cx_m = ox + res / 2, cy_m = oy + (rows - 1/2) res. */
#define CTX_NB 13
typedef struct {
    Py_buffer b[CTX_NB];
    int nb, H, W, MARG, CMARG, passes, shortest;
    float CAP, CCAP;
    double gscale, gfixed, gamma, dmin, spacing, relax;
} PlanCtx;

static void ctx_free(PyObject *cap)
{
    PlanCtx *c = (PlanCtx *)PyCapsule_GetPointer(cap, "apfnav.plan_ctx");
    if (!c) return;
    for (int k = 0; k < c->nb; k++) PyBuffer_Release(&c->b[k]);
    free(c);
}

static PyObject *py_plan_ctx(PyObject *self, PyObject *args)
{
    PyObject *o[CTX_NB];
    int H, W, MARG, CMARG, passes, shortest;
    double cap, ccap, gscale, gfixed, gamma, dmin, spacing, relax;
    /* order of o: blocked, D, owner, records, heads, used, visited, chain, occ, tiles,
     * c_occ, c_dist, c_tiles */
    if (!PyArg_ParseTuple(args, "OOiiOOOOOOOOidOOOiddddddipd", &o[0], &o[1], &H, &W, &o[2],
                          &o[3], &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &MARG, &cap, &o[10],
                          &o[11], &o[12], &CMARG, &ccap, &gscale, &gfixed, &gamma, &dmin,
                          &spacing, &passes, &shortest, &relax))
        return NULL;
    if (!(spacing >= 0.5) || H < 1 || W < 1) {
        PyErr_SetString(PyExc_ValueError, "plan_ctx: needs a non-empty map, spacing >= 0.5");
        return NULL;
    }
    PlanCtx *c = (PlanCtx *)calloc(1, sizeof(PlanCtx));
    if (!c) return PyErr_NoMemory();
    /* read-only: blocked, occ, c_occ; the rest are written (lazy tiles, search state) */
    static const int ro[CTX_NB] = {1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 1, 0, 0};
    for (int k = 0; k < CTX_NB; k++) {
        if (PyObject_GetBuffer(o[k], &c->b[k], ro[k] ? PyBUF_SIMPLE : PyBUF_WRITABLE) < 0) {
            for (int j = 0; j < c->nb; j++) PyBuffer_Release(&c->b[j]);
            free(c);
            return NULL;
        }
        c->nb++;
    }
    size_t N = (size_t)H * W;
    /* sizes: the kernels index these by cell without checks */
    size_t need[CTX_NB] = {N, 4 * N, 4 * N, 20 * N, 4 * (size_t)NB, 4 * N, 4 * N, 4 * N, N, 0,
                           N, 4 * N, 0};
    for (int k = 0; k < CTX_NB; k++) {
        if ((size_t)c->b[k].len < need[k]) {
            for (int j = 0; j < c->nb; j++) PyBuffer_Release(&c->b[j]);
            free(c);
            PyErr_Format(PyExc_ValueError, "plan_ctx: buffer %d too small", k);
            return NULL;
        }
    }
    c->H = H; c->W = W; c->MARG = MARG; c->CMARG = CMARG; c->passes = passes;
    c->shortest = shortest; c->CAP = (float)cap; c->CCAP = (float)ccap;
    c->gscale = gscale; c->gfixed = gfixed; c->gamma = gamma; c->dmin = dmin;
    c->spacing = spacing; c->relax = relax;
    PyObject *capsule = PyCapsule_New(c, "apfnav.plan_ctx", ctx_free);
    if (!capsule) {
        for (int j = 0; j < c->nb; j++) PyBuffer_Release(&c->b[j]);
        free(c);
    }
    return capsule;
}

static PyObject *xy_bytes(const int *a, int n, double sx, double cx, double sy, double cy)
{
    PyObject *ba = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)sizeof(double) * 2 * n);
    if (!ba) return NULL;
    double *d = (double *)PyByteArray_AS_STRING(ba);
    for (int k = 0; k < n; k++) {
        d[2 * k] = (double)a[2 * k] * sx + cx;
        d[2 * k + 1] = (double)a[2 * k + 1] * sy + cy;
    }
    return ba;
}

static PyObject *py_plan_query(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "plan_query takes 9 arguments");
        return NULL;
    }
    PlanCtx *c = (PlanCtx *)PyCapsule_GetPointer(args[0], "apfnav.plan_ctx");
    if (!c) return NULL;
    int v[5];
    for (int k = 0; k < 5; k++) {
        long x = PyLong_AsLong(args[1 + k]);
        if (x == -1 && PyErr_Occurred()) return NULL;
        v[k] = (int)x;
    }
    double res = PyFloat_AsDouble(args[6]), cx = PyFloat_AsDouble(args[7]),
           cy = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred()) return NULL;
    const int ax = v[0], ay = v[1], bx = v[2], by = v[3], sid0 = v[4];
    const int H = c->H, W = c->W;
    if (ax < 0 || ay < 0 || bx < 0 || by < 0 || ax >= W || bx >= W || ay >= H || by >= H) {
        PyErr_SetString(PyExc_ValueError, "plan_query: cell outside the map");
        return NULL;
    }
    const unsigned char *B = (const unsigned char *)c->b[0].buf;
    const unsigned char *CO = (const unsigned char *)c->b[10].buf;
    int ends[2] = {ay * W + ax, by * W + bx};
    for (int e = 0; e < 2; e++) {
        int st = CO[ends[e]] ? 2 + 2 * e : B[ends[e]] ? 3 + 2 * e : 0;
        if (st) return Py_BuildValue("iOONiidd", st, Py_None, Py_None, PyList_New(0), 0, 0,
                                     INFINITY, NAN);
    }
    int *SCR = tile_scratch(c->MARG > c->CMARG ? c->MARG : c->CMARG);
    if (!SCR) return PyErr_NoMemory();
    PVec out = {NULL, 0, 0}, mids = {NULL, 0, 0};
    int status = 0, nsearch = 0, nids = 0, nsm = 0;
    int *sm = NULL;
    double clear = NAN;
    Flood F = {B, (float *)c->b[1].buf, H, W, (int *)c->b[2].buf, (Rec *)c->b[3].buf,
               (int *)c->b[4].buf, (int *)c->b[5].buf, (int *)c->b[6].buf, (int *)c->b[7].buf,
               (const unsigned char *)c->b[8].buf, (unsigned char *)c->b[9].buf, c->MARG,
               c->CAP, SCR, c->shortest, c->relax,
               (size_t)c->b[4].len >= HEADS_LEN_BM
                   ? (unsigned long long *)((int *)c->b[4].buf + NB) : NULL};
    int pts[4] = {ax, ay, bx, by};
    Py_BEGIN_ALLOW_THREADS
    status = plan_tree_core(&F, pts, ends[0] == ends[1] ? 1 : 2, sid0, c->gscale, c->gfixed,
                            c->gamma, c->dmin, c->spacing,
                            ends[0] == ends[1] ? -1 : c->passes, &out, &mids, &sm, &nsm,
                            &nsearch, &nids);
    if (status == 0) {
        const int *fa = sm ? sm : out.a;
        int fn = sm ? nsm : out.n;
        clear = clearance_core(CO, (float *)c->b[11].buf, H, W, fa, fn,
                               (unsigned char *)c->b[12].buf, c->CMARG, c->CCAP, SCR);
        if (clear < 0) status = -1;
    }
    Py_END_ALLOW_THREADS
    free(SCR);
    if (status < 0) {
        free(out.a); free(mids.a); free(sm);
        return PyErr_NoMemory();
    }
    PyObject *lm = pairs_list(mids.a, mids.n);
    PyObject *r = NULL;
    if (lm && status == 0) {
        const int *fa = sm ? sm : out.a;
        int fn = sm ? nsm : out.n;
        PyObject *wp = xy_bytes(fa, fn, 1.0, 0.0, 1.0, 0.0);
        PyObject *wm = xy_bytes(fa, fn, res, cx, -res, cy);
        if (wp && wm)
            r = Py_BuildValue("iNNNiidd", 0, wp, wm, lm, nsearch, nids, polyline_len(fa, fn),
                              clear);
        else { Py_XDECREF(wp); Py_XDECREF(wm); Py_DECREF(lm); }
    } else if (lm) {
        r = Py_BuildValue("iOONiidd", status, Py_None, Py_None, lm, nsearch, nids, INFINITY,
                          NAN);
    }
    free(out.a); free(mids.a); free(sm);
    return r;
}

/* ---------------------------------------------------------------------------
 * Midpoint recursion along a widest path (the "tree" refinement of
 * nav/midpoint.py). chain_refine(blocked u8, D f32, H, W, chain i32[L], L,
 * g_scale, g_fixed, gamma, dmin, occ u8, tiles u8, margin, cap, out_path i32[L],
 * out_mid i32[L]) -> (n_path, n_mid).
 * chain: the cells (flat indices) of an 8-connected path a..b read off the flood
 * trees of a threshold search. The region of every child search is that path: on
 * a 1-D region the widest path between chain[i] and chain[j] is the chain itself,
 * so the threshold search reduces to t* = min of U_ij over the interior cells and
 * the midpoint to its argmin (first one on ties), with
 *     U_ij(x) = g/|x - c_i| + g/|x - c_j| - gamma / max(D(x), dmin),
 *     g = g_fixed if g_fixed > 0 else g_scale |c_i - c_j|   (as in the flood).
 * Pairs are refined leftmost first until every consecutive pair sees each other
 * (two consecutive chain cells always do: a flood move has no corner cutting).
 * out_path: chain indices of the waypoints in path order (0 first, L-1 last);
 * out_mid: chain indices of the midpoints in the order they were found.
 * O(L) per recursion level. */
/* The recursion along one chain (see above); stk holds 2 (L + 2) ints. The chain
 * cells' coordinates and obstacle terms gamma / max(D, dmin) are computed once (the
 * same float operations as in the loop, so the same values), not once per level. */
static void chain_refine_core(const unsigned char *B, float *D, int H, int W, const int *C, int L,
                              double gscale, double gfixed, double gamma, double dmin,
                              const unsigned char *OC, unsigned char *TS, int MARG, float CAP,
                              int *SCR, int *OP, int *OM, int *stk, int first, int *np_out,
                              int *nm_out)
{
    const int TCOLS = (W + TILE - 1) / TILE;
    int np = 0, nm = 0, ns = 0;
    const float fgam = (float)gamma, fdmin = (float)dmin;
    int *XY = (int *)malloc(sizeof(int) * 2 * (size_t)(L > 0 ? L : 1));
    float *OBT = (float *)malloc(sizeof(float) * (size_t)(L > 0 ? L : 1));
    if (XY && OBT) {
        for (int k = 0; k < L; k++) {
            int c = C[k], y = c / W, x = c - y * W;
            XY[2 * k] = x; XY[2 * k + 1] = y;
            ENSURE_TILE(x, y);
            float Dv = D[c] > fdmin ? D[c] : fdmin;
            OBT[k] = fgam / Dv;
        }
    }
    OP[np++] = 0;
    if (L > 1) { stk[ns++] = 0; stk[ns++] = L - 1; }
    while (ns > 0) {
        int j = stk[--ns], i = stk[--ns];
        int pi = C[i], pj = C[j];
        int px = pi % W, py = pi / W, qx = pj % W, qy = pj / W;
        if (j == i + 1 || sc_free(B, H, W, px, py, qx, qy)) { OP[np++] = j; continue; }
        float fg = gfixed > 0 ? (float)gfixed
                              : (float)(gscale * hypot((double)(qx - px), (double)(qy - py)));
        int best = -1;
        float bu = INFINITY;
        if (i == 0 && j == L - 1 && first > 0 && first < L - 1) {
            best = first; /* the root search's own midpoint */
            goto split;
        }
        if (XY && OBT) {
            for (int k = i + 1; k < j; k++) {
                float dxa = (float)(XY[2 * k] - px), dya = (float)(XY[2 * k + 1] - py);
                float dxb = (float)(XY[2 * k] - qx), dyb = (float)(XY[2 * k + 1] - qy);
                float u = fg / sqrtf(dxa * dxa + dya * dya) + fg / sqrtf(dxb * dxb + dyb * dyb) -
                          OBT[k];
                if (best < 0 || u < bu) { bu = u; best = k; }
            }
        } else {
            for (int k = i + 1; k < j; k++) {
                int c = C[k], y = c / W, x = c - y * W;
                float dxa = (float)(x - px), dya = (float)(y - py);
                float dxb = (float)(x - qx), dyb = (float)(y - qy);
                ENSURE_TILE(x, y);
                float Dv = D[c] > fdmin ? D[c] : fdmin;
                float u = fg / sqrtf(dxa * dxa + dya * dya) + fg / sqrtf(dxb * dxb + dyb * dyb) -
                          fgam / Dv;
                if (best < 0 || u < bu) { bu = u; best = k; }
            }
        }
    split:
        OM[nm++] = best;
        /* leftmost first: (i, best) is popped before (best, j) */
        stk[ns++] = best; stk[ns++] = j;
        stk[ns++] = i; stk[ns++] = best;
    }
    free(XY); free(OBT);
    *np_out = np;
    *nm_out = nm;
}

static PyObject *py_chain_refine(PyObject *self, PyObject *args)
{
    Py_buffer blk, dbuf, chn, occb, tilb, opath, omid;
    int H, W, L, MARG;
    double gscale, gfixed, gamma, dmin, capd;
    int first;
    if (!PyArg_ParseTuple(args, "y*w*iiy*iddddy*w*idw*w*i", &blk, &dbuf, &H, &W, &chn, &L,
                          &gscale, &gfixed, &gamma, &dmin, &occb, &tilb, &MARG, &capd,
                          &opath, &omid, &first))
        return NULL;
    int *SCR = tile_scratch(MARG);
    int *stk = (int *)malloc(sizeof(int) * 2 * (size_t)(L + 2));
    if (!SCR || !stk || L < 1) {
        free(SCR); free(stk);
        PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&chn);
        PyBuffer_Release(&occb); PyBuffer_Release(&tilb); PyBuffer_Release(&opath);
        PyBuffer_Release(&omid);
        if (L < 1) { PyErr_SetString(PyExc_ValueError, "chain_refine: empty chain"); return NULL; }
        return PyErr_NoMemory();
    }
    int np = 0, nm = 0;
    Py_BEGIN_ALLOW_THREADS
    chain_refine_core((const unsigned char *)blk.buf, (float *)dbuf.buf, H, W,
                      (const int *)chn.buf, L, gscale, gfixed, gamma, dmin,
                      (const unsigned char *)occb.buf, (unsigned char *)tilb.buf, MARG,
                      (float)capd, SCR, (int *)opath.buf, (int *)omid.buf, stk, first, &np,
                      &nm);
    Py_END_ALLOW_THREADS
    free(SCR); free(stk);
    PyBuffer_Release(&blk); PyBuffer_Release(&dbuf); PyBuffer_Release(&chn);
    PyBuffer_Release(&occb); PyBuffer_Release(&tilb); PyBuffer_Release(&opath);
    PyBuffer_Release(&omid);
    return Py_BuildValue("ii", np, nm);
}

/* ---------------------------------------------------------------------------
 * astar57(blocked u8, H, W, sx, sy, gx, gy) -> cost / 5, or -1 if unreachable.
 * A* with integer step costs 5 (axial) and 7 (diagonal, no corner cutting) and
 * the consistent heuristic 5 max + 2 min of |dx|, |dy|; since 7 / 5 < sqrt 2 the
 * result is a lower bound of the octile optimum, within 1.0 % of it. Integer
 * keys allow Dial's bucket queue: f never decreases and a relaxation raises it by
 * at most 14, so 16 circular LIFO buckets hold the open set (O(1) per push/pop). */
static PyObject *py_astar57(PyObject *self, PyObject *args)
{
    Py_buffer blk;
    int H, W, sx, sy, gx, gy;
    if (!PyArg_ParseTuple(args, "y*iiiiii", &blk, &H, &W, &sx, &sy, &gx, &gy)) return NULL;
    const unsigned char *B = (const unsigned char *)blk.buf;
    size_t N = (size_t)H * W;
    int *gc = (int *)malloc(sizeof(int) * N);
    unsigned char *closed = (unsigned char *)calloc(N, 1);
    IVec bk[16];
    memset(bk, 0, sizeof(bk));
    if (!gc || !closed) {
        free(gc); free(closed);
        PyBuffer_Release(&blk);
        return PyErr_NoMemory();
    }
    long cost = -1;
    int oom = 0;
    Py_BEGIN_ALLOW_THREADS
    for (size_t k = 0; k < N; k++) gc[k] = 0x7fffffff;
    int is = sy * W + sx, ig = gy * W + gx;
    gc[is] = 0;
#define H57(x, y) (abs(gx - (x)) > abs(gy - (y)) ? 5 * abs(gx - (x)) + 2 * abs(gy - (y)) \
                                                 : 5 * abs(gy - (y)) + 2 * abs(gx - (x)))
    long f = H57(sx, sy);
    int open = 1;
    if (ivec_push(&bk[f & 15], is)) oom = 1;
    while (open > 0 && !oom) {
        IVec *b = &bk[f & 15];
        if (b->n == 0) { f++; continue; }
        int i = b->a[--b->n];
        open--;
        int x = i % W, y = i / W;
        if (closed[i] || (long)gc[i] + H57(x, y) != f) continue; /* stale entry */
        closed[i] = 1;
        if (i == ig) { cost = gc[i]; break; }
        for (int k = 0; k < 8; k++) {
            int nx = x + DX[k], ny = y + DY[k];
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            int j = ny * W + nx;
            if (B[j] || closed[j]) continue;
            if (k >= 4 && (B[y * W + nx] || B[ny * W + x])) continue;
            int ng = gc[i] + (k >= 4 ? 7 : 5);
            if (ng < gc[j]) {
                gc[j] = ng;
                long fj = (long)ng + H57(nx, ny);
                if (ivec_push(&bk[fj & 15], j)) { oom = 1; break; }
                open++;
            }
        }
    }
#undef H57
    Py_END_ALLOW_THREADS
    for (int k = 0; k < 16; k++) free(bk[k].a);
    free(gc); free(closed);
    PyBuffer_Release(&blk);
    if (oom) return PyErr_NoMemory();
    return PyFloat_FromDouble(cost < 0 ? -1.0 : (double)cost / 5.0);
}

static PyMethodDef methods[] = {
    {"chamfer", py_chamfer, METH_VARARGS, "Chamfer 5-7-11 distance / 5 (cells)."},
    {"lazy_fill", py_lazy_fill, METH_VARARGS, "Compute every missing tile of a lazy capped chamfer."},
    {"block_reduce", py_block_reduce, METH_VARARGS, "Any/all of s x s blocks (outside = blocked)."},
    {"path_clearance", py_path_clearance, METH_VARARGS, "Exact min obstacle distance along a polyline."},
    {"smooth", py_smooth, METH_VARARGS, "drop_redundant + passes x (densify, drop_redundant)."},
    {"edt", py_edt, METH_VARARGS, "Exact Euclidean distance transform (Felzenszwalb-Huttenlocher)."},
    {"flood", py_flood, METH_VARARGS, "Bidirectional descending flood (widest-path midpoint)."},
    {"line_min", py_line_min, METH_VARARGS, "Supercover line: -1 if blocked else min of vals."},
    {"astar57", py_astar57, METH_VARARGS, "A* cost with 5/7 integer steps (octile lower bound)."},
    {"astar", py_astar, METH_VARARGS, "8-connected A*, octile heuristic, no corner cutting."},
    {"plan_tree", py_plan_tree, METH_VARARGS, "Tree refinement of a point list, then smoothing."},
    {"plan_ctx", py_plan_ctx, METH_VARARGS, "Bind the buffers of plan_query (a capsule)."},
    {"plan_query", (PyCFunction)(void (*)(void))py_plan_query, METH_FASTCALL,
     "One whole fine query: refinement, smoothing, clearance, world coordinates."},
    {"chain_refine", py_chain_refine, METH_VARARGS, "Midpoint recursion along a widest path."},
    {"theta_star", py_theta_star, METH_VARARGS, "Theta* any-angle path (length reference)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&moddef); }
