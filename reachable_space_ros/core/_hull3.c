/*
 * _hull3.c -- the incremental 3-D convex hull shared by _ichm.c, _clip.c and _outer.c (_hull3.h).
 *
 * A point p is added by the classic beneath-beyond step: the faces visible from p (p beyond
 * their plane by more than eps) are found by a walk from one visible face, their boundary (the
 * horizon) must be one simple cycle, and a fan of new faces (a, b, p) over the horizon edges
 * replaces them.  Near-coplanar neighbours (within eps) are kept: slight non-convexity at
 * rounding level is harmless to both owners (ICHM merges coplanar triangles of its final mesh;
 * the clipping merges the primal vertices of near-coplanar dual triangles).
 */
#include "_hull3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int hull3_grow(void **p, int *cap, int need, size_t size)
{
    if (need <= *cap) return 0;
    int c = *cap ? *cap : 64;
    while (c < need) c *= 2;
    void *q = realloc(*p, (size_t)c * size);
    if (!q) return -1;
    *p = q;
    *cap = c;
    return 0;
}

int hull3_new_face(Hull3 *H, int a, int b, int c)
{
    if (hull3_grow((void **)&H->F, &H->cap_f, H->nf + 1, H->stride)) return -1;
    Hull3Face *f = hull3_face(H, H->nf);
    if (H->proto) memcpy(f, H->proto, H->stride);
    f->v[0] = a; f->v[1] = b; f->v[2] = c;
    f->nb[0] = f->nb[1] = f->nb[2] = -1;
    f->alive = 1;
    f->mark = 0;
    const double *pa = H->V + 3 * (size_t)a, *pb = H->V + 3 * (size_t)b,
                 *pc = H->V + 3 * (size_t)c;
    double u[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    double w[3] = {pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]};
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    double len = sqrt(hull3_dot(n, n));
    if (!(len > H->min_len) || !isfinite(len)) return -2;
    for (int k = 0; k < 3; ++k) f->n[k] = n[k] / len;
    double o0 = hull3_dot(f->n, pa), o1 = hull3_dot(f->n, pb), o2 = hull3_dot(f->n, pc);
    f->off = o0 > o1 ? (o0 > o2 ? o0 : o2) : (o1 > o2 ? o1 : o2);
    return H->nf++;
}

int hull3_tetrahedron(Hull3 *H, const int vid[4])
{
    static const int tet[4][3] = {{0, 1, 2}, {1, 0, 3}, {2, 1, 3}, {0, 2, 3}};
    int f0 = H->nf;
    for (int f = 0; f < 4; ++f) {
        int st = hull3_new_face(H, vid[tet[f][0]], vid[tet[f][1]], vid[tet[f][2]]);
        if (st < 0) return st;
    }
    /* neighbours by matching each directed edge with its reverse */
    for (int f = 0; f < 4; ++f) {
        Hull3Face *F = hull3_face(H, f0 + f);
        for (int k = 0; k < 3; ++k) {
            int a0 = F->v[k], b0 = F->v[(k + 1) % 3];
            for (int g = 0; g < 4; ++g) {
                const Hull3Face *G = hull3_face(H, f0 + g);
                for (int j = 0; j < 3; ++j)
                    if (G->v[j] == b0 && G->v[(j + 1) % 3] == a0) F->nb[k] = f0 + g;
            }
        }
    }
    /* each face has the opposite vertex strictly below it, and all its neighbours */
    for (int f = 0; f < 4; ++f) {
        const Hull3Face *F = hull3_face(H, f0 + f);
        int opp = vid[6 - tet[f][0] - tet[f][1] - tet[f][2]];
        if (!(hull3_dist(F, H->V + 3 * (size_t)opp) < 0.0)) return -2;
        for (int k = 0; k < 3; ++k)
            if (F->nb[k] < 0) return -2;
    }
    return 0;
}

int hull3_add_point(Hull3 *H, int f0, int pi, int *first_new, int *nnew, int *nremoved)
{
    const double *p = H->V + 3 * (size_t)pi;
    unsigned s = ++H->stamp;
    const unsigned VIS = 2 * s, NOT = 2 * s + 1;
    *first_new = H->nf;
    *nnew = *nremoved = 0;
    if (hull3_grow((void **)&H->stack, &H->cap_s, H->nf + 1, sizeof(int))) return -1;
    int top = 0;
    hull3_face(H, f0)->mark = VIS;
    H->stack[top++] = f0;
    /* walk over the visible faces; the stack keeps the list of them */
    for (int r = 0; r < top; ++r) {
        const Hull3Face *f = hull3_face(H, H->stack[r]);
        for (int k = 0; k < 3; ++k) {
            int g = f->nb[k];
            Hull3Face *G = hull3_face(H, g);
            if (G->mark == VIS || G->mark == NOT) continue;
            if (hull3_dist(G, p) > H->eps) {
                G->mark = VIS;
                H->stack[top++] = g;
            } else {
                G->mark = NOT;
            }
        }
    }
    /* horizon edges -> new faces (a, b, p), same orientation as the visible face */
    int first = H->nf, count = 0;
    for (int r = 0; r < top; ++r) {
        int fi = H->stack[r];
        for (int k = 0; k < 3; ++k) {
            int g = hull3_face(H, fi)->nb[k];
            if (hull3_face(H, g)->mark == VIS) continue;
            const Hull3Face *f = hull3_face(H, fi);
            int a = f->v[k], b = f->v[(k + 1) % 3];
            if (H->vstamp[a] == s) return -2; /* a starts two horizon edges: not a simple cycle */
            int nf = hull3_new_face(H, a, b, pi); /* (H->F may move: re-read through indices) */
            if (nf < 0) return nf;
            hull3_face(H, nf)->nb[0] = g;
            Hull3Face *G = hull3_face(H, g);
            for (int j = 0; j < 3; ++j)
                if (G->nb[j] == fi) G->nb[j] = nf;
            H->vstamp[a] = s;
            H->vstart[a] = nf;
            ++count;
        }
    }
    if (count < 3) return -2;
    /* link the fan: face (a, b, p) meets the face starting at b across edge (b, p) */
    for (int i = first; i < first + count; ++i) {
        Hull3Face *F = hull3_face(H, i);
        int b = F->v[1];
        if (H->vstamp[b] != s) return -2;
        int j = H->vstart[b];
        F->nb[1] = j;
        hull3_face(H, j)->nb[2] = i;
    }
    /* one cycle: walking nb[1] from the first new face visits every new face */
    int cur = first, len = 0;
    do {
        cur = hull3_face(H, cur)->nb[1];
        ++len;
    } while (cur != first && len <= count);
    if (len != count) return -2;
    for (int r = 0; r < top; ++r) hull3_face(H, H->stack[r])->alive = 0;
    *first_new = first;
    *nnew = count;
    *nremoved = top;
    return 0;
}

int hull3_seed(const double *P, int np, int i0, int i1, double thick, int vid[4])
{
    const double *a = P + 3 * i0, *b = P + 3 * i1;
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double lu = sqrt(hull3_dot(u, u));
    for (int k = 0; k < 3; ++k) u[k] /= lu;
    int i2 = -1;
    double best = -1.0;
    for (int i = 0; i < np; ++i) {
        const double *x = P + 3 * i;
        double w[3] = {x[0] - a[0], x[1] - a[1], x[2] - a[2]};
        double t = hull3_dot(w, u);
        double r[3] = {w[0] - t * u[0], w[1] - t * u[1], w[2] - t * u[2]};
        double dd = hull3_dot(r, r);
        if (dd > best) { best = dd; i2 = i; }
    }
    if (i2 < 0 || !(sqrt(best) > thick)) return HULL3_FLAT;
    const double *cc = P + 3 * i2;
    double w[3] = {cc[0] - a[0], cc[1] - a[1], cc[2] - a[2]};
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                   u[0] * w[1] - u[1] * w[0]};
    double ln = sqrt(hull3_dot(n, n));
    for (int k = 0; k < 3; ++k) n[k] /= ln;
    int i3 = -1;
    double bs = 0.0;
    best = -1.0;
    for (int i = 0; i < np; ++i) {
        const double *e = P + 3 * i;
        double t = n[0] * (e[0] - a[0]) + n[1] * (e[1] - a[1]) + n[2] * (e[2] - a[2]);
        if (fabs(t) > best) { best = fabs(t); i3 = i; bs = t; }
    }
    if (i3 < 0 || !(best > thick)) return HULL3_FLAT;
    if (bs > 0) { int t = i1; i1 = i2; i2 = t; } /* base (0, 1, 2) faces away from point 3 */
    vid[0] = i0; vid[1] = i1; vid[2] = i2; vid[3] = i3;
    return HULL3_OK;
}

/* ---- Quickhull (_hull3.h) ---------------------------------------------------------------- */

static inline void qh_push(Hull3Qh *Q, int fi, int p, double d)
{
    Hull3QFace *f = hull3_qface(Q, fi);
    Q->next[p] = f->head;
    f->head = p;
    if (d > f->fard) { f->fard = d; f->far = p; }
}

/* Initial tetrahedron from the extreme points, every other point in an outside set. */
static int qh_start(Hull3Qh *Q)
{
    const double *P = Q->c.V;
    const double thick = 1e3 * Q->c.eps;
    int np = Q->np, ext[6];
    for (int k = 0; k < 3; ++k) {
        int lo = 0, hi = 0;
        for (int i = 1; i < np; ++i) {
            if (P[3 * i + k] < P[3 * lo + k]) lo = i;
            if (P[3 * i + k] > P[3 * hi + k]) hi = i;
        }
        ext[2 * k] = lo;
        ext[2 * k + 1] = hi;
    }
    /* the farthest pair of the extremes; hull3_seed adds the rest */
    int i0 = ext[0], i1 = ext[1];
    double best = -1.0;
    for (int a = 0; a < 6; ++a)
        for (int b = a + 1; b < 6; ++b) {
            const double *x = P + 3 * ext[a], *y = P + 3 * ext[b];
            double u[3] = {y[0] - x[0], y[1] - x[1], y[2] - x[2]};
            double t = hull3_dot(u, u);
            if (t > best) { best = t; i0 = ext[a]; i1 = ext[b]; }
        }
    if (!(sqrt(best) > thick)) return HULL3_FLAT;
    int vid[4];
    if (hull3_seed(P, np, i0, i1, thick, vid) != HULL3_OK) return HULL3_FLAT;
    int st = hull3_tetrahedron(&Q->c, vid);
    if (st == -1) return HULL3_NO_MEMORY;
    if (st < 0) return HULL3_NUMERICAL;
    for (int i = 0; i < np; ++i) {
        if (i == vid[0] || i == vid[1] || i == vid[2] || i == vid[3]) continue;
        int bf = -1;
        double bd = Q->eps_add;
        for (int f = 0; f < 4; ++f) {
            double d = hull3_dist(&hull3_qface(Q, f)->h, P + 3 * (size_t)i);
            if (d > bd) { bd = d; bf = f; }
        }
        if (bf >= 0) qh_push(Q, bf, i, bd);
    }
    return HULL3_OK;
}

/* Adds the farthest point of face f0's outside set and moves the removed faces' points to the
 * new faces they lie farthest beyond (or drops them). */
static int qh_step(Hull3Qh *Q, int f0)
{
    int pi = hull3_qface(Q, f0)->far, first_new, nnew, nremoved;
    int st = hull3_add_point(&Q->c, f0, pi, &first_new, &nnew, &nremoved);
    if (st == -1) return HULL3_NO_MEMORY;
    if (st < 0) return HULL3_NUMERICAL;
    for (int r = 0; r < nremoved; ++r) {
        Hull3QFace *f = hull3_qface(Q, Q->c.stack[r]);
        int q = f->head;
        f->head = -1;
        while (q >= 0) {
            int nq = Q->next[q];
            if (q != pi) {
                int bf = -1;
                double bd = Q->eps_add;
                for (int i = first_new; i < first_new + nnew; ++i) {
                    double d = hull3_dist(&hull3_qface(Q, i)->h, Q->c.V + 3 * (size_t)q);
                    if (d > bd) { bd = d; bf = i; }
                }
                if (bf >= 0) qh_push(Q, bf, q, bd);
            }
            q = nq;
        }
    }
    return HULL3_OK;
}

int hull3_quickhull(Hull3Qh *Q, const double *P, int np, double eps, double eps_add,
                    double min_len)
{
    static const Hull3QFace proto = {.head = -1, .far = -1, .fard = -INFINITY};
    memset(Q, 0, sizeof(*Q));
    if (np < 4) return HULL3_FLAT;
    Q->next = malloc((size_t)np * sizeof(int));
    Q->c.vstamp = calloc((size_t)np, sizeof(unsigned));
    Q->c.vstart = malloc((size_t)np * sizeof(int));
    if (!Q->next || !Q->c.vstamp || !Q->c.vstart) return HULL3_NO_MEMORY;
    Q->c.V = P;
    Q->np = np;
    Q->c.stride = sizeof(Hull3QFace);
    Q->c.proto = &proto;
    Q->c.eps = eps;
    Q->c.min_len = min_len;
    Q->eps_add = eps_add;
    /* room for the faces of a typical run (untouched pages cost nothing), so that they are
     * rarely copied by a reallocation */
    if (hull3_grow((void **)&Q->c.F, &Q->c.cap_f, 2 * np + 64, Q->c.stride))
        return HULL3_NO_MEMORY;
    int status = qh_start(Q);
    for (int fi = 0; status == HULL3_OK && fi < Q->c.nf; ++fi) {
        const Hull3QFace *f = hull3_qface(Q, fi);
        if (f->h.alive && f->head >= 0) status = qh_step(Q, fi);
    }
    return status;
}

void hull3_quickhull_free(Hull3Qh *Q)
{
    free(Q->next); free(Q->c.vstamp); free(Q->c.vstart); free(Q->c.F); free(Q->c.stack);
    memset(Q, 0, sizeof(*Q));
}
