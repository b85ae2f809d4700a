/*
 * _outer.c -- the outer bound's geometry (_outer.h): arc covers and convex hulls.
 *
 * The hull is the quickhull of _hull3.c on the points moved to their bounding box's centre (so
 * the thresholds scale with the set, not with its distance from the base): a face sees a point
 * 1e-13 half extents beyond it, a point joins an outside set 1e-11 beyond (nearer ones are
 * inside or within 1e-11 of the hull: dropped, never fanned into slivers).  Facets: adjacent
 * triangles of one plane (unit normals within merge_tol, offsets within merge_tol half extents:
 * the rows core/outer.py's qhull path merged by rounding them to 9 decimals) are one facet,
 * with the plane of its largest triangle (a face of the hull, so every vertex lies below it
 * within the 1e-13 visibility threshold) moved out to the facet's outermost vertex.
 */
#include "_outer.h"
#include "_hull3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int outer_cover(const double *S, int n, const double axis[3], double lo, double hi, int m,
                const double R[9], const double t[3], double *out)
{
    /* the maps L_a = R (a a^T + c_a (I - a a^T) + s_a [a]x), c_a, s_a: cos, sin of the angle
     * times the piece's scale */
    int A = m > 0 ? m + 2 : 1;
    double *maps = malloc((size_t)A * 9 * sizeof(double));
    if (!maps) return -1;
    const double a0 = axis[0], a1 = axis[1], a2 = axis[2];
    const double aa[9] = {a0 * a0, a0 * a1, a0 * a2, a1 * a0, a1 * a1, a1 * a2,
                          a2 * a0, a2 * a1, a2 * a2};
    const double K[9] = {0.0, -a2, a1, a2, 0.0, -a0, -a1, a0, 0.0};
    double half = m > 0 ? 0.5 * (hi - lo) / m : 0.0, sc = m > 0 ? 1.0 / cos(half) : 1.0;
    for (int k = 0; k < A; ++k) {
        double ang, s;
        if (k == 0) { ang = lo; s = 1.0; }
        else if (k == 1) { ang = hi; s = 1.0; }
        else { ang = lo + half * (2.0 * (k - 2) + 1.0); s = sc; }
        double c = cos(ang) * s, si = sin(ang) * s, M[9];
        for (int e = 0; e < 9; ++e)
            M[e] = aa[e] + c * ((e % 4 == 0 ? 1.0 : 0.0) - aa[e]) + si * K[e];
        double *Lk = maps + 9 * k;
        for (int r = 0; r < 3; ++r)
            for (int col = 0; col < 3; ++col)
                Lk[3 * r + col] = R[3 * r] * M[col] + R[3 * r + 1] * M[3 + col] +
                                  R[3 * r + 2] * M[6 + col];
    }
    int count = 0;
    for (int pass = 0; pass < 2; ++pass) {   /* the fixed points first, then the moving ones */
        for (int i = 0; i < n; ++i) {
            const double *s = S + 3 * (size_t)i;
            double ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
            double along = s[0] * a0 + s[1] * a1 + s[2] * a2;
            double p0 = s[0] - along * a0, p1 = s[1] - along * a1, p2 = s[2] - along * a2;
            int moves = A > 1 && p0 * p0 + p1 * p1 + p2 * p2 > 1e-24 * (1.0 + ss);
            if (moves != pass) continue;
            int nm = moves ? A : 1;
            for (int k = 0; k < nm; ++k) {
                const double *Lk = maps + 9 * k;
                double *o = out + 3 * (size_t)count++;
                for (int r = 0; r < 3; ++r)
                    o[r] = Lk[3 * r] * s[0] + Lk[3 * r + 1] * s[1] + Lk[3 * r + 2] * s[2] + t[r];
            }
        }
    }
    free(maps);
    return count;
}

static int uf_root(int *up, int i)
{
    while (up[i] != i) {
        up[i] = up[up[i]];
        i = up[i];
    }
    return i;
}

int outer_hull(const double *P, int np, int mesh, double merge_tol, int *vidx, int *nv, int *T,
               int *nt, int *TF, double *N, double *O, int *nk, double *volume)
{
    *nv = *nt = *nk = 0;
    *volume = 0.0;
    if (np < 4) return OUTER_FLAT;
    double lo[3], hi[3], ctr[3], half = 0.0;
    for (int k = 0; k < 3; ++k) lo[k] = hi[k] = P[k];
    for (int i = 0; i < np; ++i)   /* from 0: a non-finite first point is numerical too */
        for (int k = 0; k < 3; ++k) {
            double x = P[3 * (size_t)i + k];
            if (!isfinite(x)) return OUTER_NUMERICAL;
            if (x < lo[k]) lo[k] = x;
            if (x > hi[k]) hi[k] = x;
        }
    for (int k = 0; k < 3; ++k) {
        ctr[k] = 0.5 * (lo[k] + hi[k]);
        if (0.5 * (hi[k] - lo[k]) > half) half = 0.5 * (hi[k] - lo[k]);
    }
    if (!(half > 0.0) || !isfinite(half)) return OUTER_FLAT;
    int status = OUTER_NO_MEMORY;
    Hull3Qh Q;
    memset(&Q, 0, sizeof(Q));
    int *map = NULL, *up = NULL, *vmap = NULL, *best = NULL;
    double *W = NULL;
    double *X = malloc((size_t)np * 3 * sizeof(double));
    if (!X) goto done;
    for (int i = 0; i < np; ++i)
        for (int k = 0; k < 3; ++k) X[3 * (size_t)i + k] = P[3 * (size_t)i + k] - ctr[k];
    int st = hull3_quickhull(&Q, X, np, 1e-13 * half, 1e-11 * half, 1e-20 * half * half);
    if (st == HULL3_NO_MEMORY) goto done;
    status = st == HULL3_FLAT ? OUTER_FLAT : OUTER_NUMERICAL;
    if (st != HULL3_OK) goto done;
    status = OUTER_NO_MEMORY;
    vmap = malloc((size_t)np * sizeof(int));
    map = malloc((size_t)Q.c.nf * sizeof(int));
    if (!vmap || !map) goto done;
    /* the vertices, ascending */
    for (int i = 0; i < np; ++i) vmap[i] = -1;
    int ntri = 0;
    for (int f = 0; f < Q.c.nf; ++f) {
        const Hull3Face *F = hull3_face(&Q.c, f);
        map[f] = -1;
        if (!F->alive) continue;
        map[f] = ntri++;
        for (int k = 0; k < 3; ++k) vmap[F->v[k]] = 0;
    }
    int nvert = 0;
    for (int i = 0; i < np; ++i)
        if (vmap[i] == 0) { vidx[nvert] = i; vmap[i] = nvert++; }
    *nv = nvert;
    status = OUTER_NUMERICAL;
    if (ntri != 2 * nvert - 4) goto done;   /* not a closed triangulated sphere */
    if (!mesh) { status = OUTER_OK; goto done; }
    status = OUTER_NO_MEMORY;
    up = malloc((size_t)ntri * sizeof(int));
    best = malloc((size_t)ntri * sizeof(int));
    W = malloc((size_t)ntri * 2 * sizeof(double));
    if (!up || !best || !W) goto done;
    double *area = W + ntri;   /* per facet: its largest triangle's squared double area */
    /* triangles, volume (about the centre), and the merge of adjacent coplanar ones */
    double vol = 0.0;
    for (int f = 0; f < Q.c.nf; ++f) {
        if (map[f] < 0) continue;
        const Hull3Face *F = hull3_face(&Q.c, f);
        int i = map[f];
        up[i] = i;
        for (int k = 0; k < 3; ++k) T[3 * i + k] = vmap[F->v[k]];
        const double *a = X + 3 * (size_t)F->v[0], *b = X + 3 * (size_t)F->v[1],
                     *c = X + 3 * (size_t)F->v[2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                        u[0] * w[1] - u[1] * w[0]};
        vol += hull3_dot(a, cr);
        W[i] = hull3_dot(cr, cr);
    }
    *volume = vol / 6.0;
    const double otol = merge_tol * half;
    for (int f = 0; f < Q.c.nf; ++f) {
        if (map[f] < 0) continue;
        const Hull3Face *F = hull3_face(&Q.c, f);
        for (int k = 0; k < 3; ++k) {
            int g = F->nb[k];
            if (g < f) continue;
            const Hull3Face *G = hull3_face(&Q.c, g);
            if (fabs(F->n[0] - G->n[0]) <= merge_tol && fabs(F->n[1] - G->n[1]) <= merge_tol &&
                fabs(F->n[2] - G->n[2]) <= merge_tol && fabs(F->off - G->off) <= otol) {
                int ra = uf_root(up, map[f]), rb = uf_root(up, map[g]);
                if (ra != rb) { if (ra < rb) up[rb] = ra; else up[ra] = rb; }
            }
        }
    }
    /* facets numbered by first triangle (a facet's root is its smallest triangle), each with
     * the plane of its largest triangle (a face of the hull: every vertex lies below it) and,
     * as offset, the largest n.v over the facet's vertices */
    int nfac = 0;
    for (int i = 0; i < ntri; ++i) {
        int r = uf_root(up, i);
        TF[i] = r == i ? nfac++ : TF[r];
    }
    for (int k = 0; k < nfac; ++k) { best[k] = -1; area[k] = -1.0; }
    for (int f = 0; f < Q.c.nf; ++f) {
        if (map[f] < 0) continue;
        int i = map[f], k = TF[i];
        if (W[i] > area[k]) { area[k] = W[i]; best[k] = f; }
    }
    for (int k = 0; k < nfac; ++k) {
        const Hull3Face *F = hull3_face(&Q.c, best[k]);
        for (int j = 0; j < 3; ++j) N[3 * k + j] = F->n[j];
        O[k] = -INFINITY;
    }
    for (int f = 0; f < Q.c.nf; ++f) {
        if (map[f] < 0) continue;
        const Hull3Face *F = hull3_face(&Q.c, f);
        int k = TF[map[f]];
        const double *n = N + 3 * k;
        for (int j = 0; j < 3; ++j) {
            double d = hull3_dot(n, X + 3 * (size_t)F->v[j]);
            if (d > O[k]) O[k] = d;
        }
    }
    for (int k = 0; k < nfac; ++k) O[k] += hull3_dot(N + 3 * k, ctr);
    *nt = ntri;
    *nk = nfac;
    status = OUTER_OK;
done:
    free(X); free(map); free(up); free(vmap); free(best); free(W);
    hull3_quickhull_free(&Q);
    return status;
}

void outer_support(const double *V, int n, const double *D, int k, double *b)
{
    for (int j = 0; j < k; ++j) {
        const double d0 = D[3 * j], d1 = D[3 * j + 1], d2 = D[3 * j + 2];
        double best = -INFINITY;
        for (int i = 0; i < n; ++i) {
            const double *v = V + 3 * (size_t)i;
            double t = d0 * v[0] + d1 * v[1] + d2 * v[2];
            if (t > best) best = t;
        }
        b[j] = best;
    }
}
