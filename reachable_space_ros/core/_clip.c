/*
 * _clip.c -- exact clipping of a convex polytope H by half-spaces in C (core/clipping.py).
 *
 * H ∩ Π = {x | HA x <= Hb} with c strictly inside.  By polar duality about c, the half-space
 * a.x <= b is the point p = a / (b - a.c); the convex hull of these points has one vertex per
 * facet of H ∩ Π and one triangle per vertex: the dual triangle plane n.p = e (e > 0) is the
 * primal vertex x = c + n / e (p_i.(x - c) = 1 on the three planes, < 1 on the others).
 *
 * The dual hull is the quickhull of _hull3.c (Barber et al. 1996; shared with the outer
 * bound's hulls, _outer.c): every point waits in the outside set of one triangle it lies
 * beyond; the farthest point of a triangle's set is added (beneath-beyond: the visible
 * triangles, found by a walk from that triangle, are replaced by a fan from their horizon: the
 * step shared with ICHM's hull in _ichm.c) and the points of the removed triangles move to the
 * new ones they lie beyond.  Most
 * points are decided by a few distance tests, so the cost is about O(m log m), against qhull's
 * general machinery (options, merging, facet lists) and the numpy around it.  A horizon that is
 * not one simple cycle or a triangle of (relative) area < 1e-20 is reported CLIP_NUMERICAL: the
 * caller then uses qhull.  A point joins an outside set only when it lies 1e-11 (relative)
 * beyond a triangle, far above the 1e-13 visibility threshold, so a near-duplicate of a hull
 * vertex is dropped rather than fanned into slivers.
 *
 * Mesh: the dual triangles around one dual vertex (one primal facet) are its vertices in cyclic
 * order; it is fanned from one of them.  Dual triangles in one plane (several planes through
 * one primal vertex) give the same primal vertex up to rounding: merged within merge_tol.
 */
#include "_clip.h"
#include "_hull3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static inline double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void cross3(const double *u, const double *w, double *n)
{
    n[0] = u[1] * w[2] - u[2] * w[1];
    n[1] = u[2] * w[0] - u[0] * w[2];
    n[2] = u[0] * w[1] - u[1] * w[0];
}

/* CLIP_* of a HULL3_* status. */
static int clip_status(int st)
{
    return st == HULL3_OK ? CLIP_OK : st == HULL3_NO_MEMORY ? CLIP_NO_MEMORY
           : st == HULL3_FLAT ? CLIP_FLAT : CLIP_NUMERICAL;
}

static int uf_root(int *up, int i)
{
    while (up[i] != i) {
        up[i] = up[up[i]];
        i = up[i];
    }
    return i;
}

/* The primal mesh of the dual hull H (points: the rows HA (m, 3) about c, as in clip_mesh):
 * one vertex per live dual face (merged within merge_tol), each primal facet fanned from one of
 * its vertices; writes V, T, TF, K, the counts and the volume (clip_mesh's contract). */
static int clip_extract(const Hull3 *H, const double *HA, int m, const double c[3],
                        double merge_tol, double *V, int *T, int *TF, int *K, int *nv, int *nt,
                        int *nk, double *volume)
{
    int status = CLIP_NO_MEMORY;
    int *up = NULL, *pid = NULL, *anchor = NULL, *vmap = NULL, *kmap = NULL, *live = NULL,
        *rank = NULL;
    double *X = NULL;
    /* the live faces, in index order (the hull keeps its removed ones: most of H->nf), and
     * each one's rank among them: every array below is per live face */
    live = malloc((size_t)(H->nf ? H->nf : 1) * sizeof(int));
    rank = malloc((size_t)(H->nf ? H->nf : 1) * sizeof(int));
    if (!live || !rank) goto done;
    int nl = 0;
    for (int f = 0; f < H->nf; ++f)
        if (hull3_face(H, f)->alive) { rank[f] = nl; live[nl++] = f; }
    /* primal vertices: one per live dual triangle, merged across near-identical neighbours */
    up = malloc((size_t)(nl ? nl : 1) * sizeof(int));
    pid = malloc((size_t)(nl ? nl : 1) * sizeof(int));
    X = malloc((size_t)(nl ? nl : 1) * 3 * sizeof(double));
    anchor = malloc((size_t)m * sizeof(int));
    kmap = malloc((size_t)m * sizeof(int));
    if (!up || !pid || !X || !anchor || !kmap) goto done;
    status = CLIP_NUMERICAL;
    for (int r = 0; r < nl; ++r) {
        const Hull3Face *F = hull3_face(H, live[r]);
        up[r] = r;
        double e = F->off;
        if (!(e > H->eps)) goto done; /* c not strictly inside */
        for (int k = 0; k < 3; ++k) X[3 * r + k] = c[k] + F->n[k] / e;
    }
    const double mt2 = merge_tol * merge_tol;
    for (int r = 0; r < nl; ++r) {
        const Hull3Face *F = hull3_face(H, live[r]);
        for (int k = 0; k < 3; ++k) {
            int g = rank[F->nb[k]];
            if (g < r) continue;
            const double *x = X + 3 * r, *y = X + 3 * g;
            double d[3] = {x[0] - y[0], x[1] - y[1], x[2] - y[2]};
            if (dot3(d, d) <= mt2) {
                int rf = uf_root(up, r), rg = uf_root(up, g);
                if (rf != rg) up[rg < rf ? rf : rg] = rg < rf ? rg : rf;
            }
        }
    }
    int nvert = 0;
    for (int r = 0; r < nl; ++r)
        if (uf_root(up, r) == r) {
            pid[r] = nvert;
            memcpy(V + 3 * (size_t)nvert, X + 3 * r, 3 * sizeof(double));
            ++nvert;
        }
    for (int r = 0; r < nl; ++r) pid[r] = pid[uf_root(up, r)];
    /* facets: fan each dual vertex's ring of triangles from its anchor */
    for (int i = 0; i < m; ++i) anchor[i] = -1;
    for (int r = 0; r < nl; ++r) {
        const Hull3Face *F = hull3_face(H, live[r]);
        for (int k = 0; k < 3; ++k)
            if (anchor[F->v[k]] < 0) anchor[F->v[k]] = pid[r];
    }
    double size = 0.0;
    for (int k = 0; k < 3; ++k) {
        double lo = INFINITY, hi = -INFINITY;
        for (int i = 0; i < nvert; ++i) {
            double t = V[3 * i + k];
            if (t < lo) lo = t;
            if (t > hi) hi = t;
        }
        if (hi - lo > size) size = hi - lo;
    }
    const double min_area2 = 1e-15 * size * size;
    int ntri = 0;
    double vol = 0.0;
    for (int r = 0; r < nl; ++r) {
        const Hull3Face *F = hull3_face(H, live[r]);
        for (int k = 0; k < 3; ++k) {
            int facet = F->v[k];
            int a = pid[r], b = pid[rank[F->nb[k]]], o = anchor[facet];
            if (a == b || a == o || b == o) continue;
            const double *po = V + 3 * o, *pa = V + 3 * a, *pb = V + 3 * b;
            double u[3] = {pa[0] - po[0], pa[1] - po[1], pa[2] - po[2]};
            double w[3] = {pb[0] - po[0], pb[1] - po[1], pb[2] - po[2]};
            double n[3];
            cross3(u, w, n);
            if (dot3(n, n) <= min_area2 * min_area2) continue;
            if (dot3(n, HA + 3 * facet) < 0) {
                int t = a; a = b; b = t;
                n[0] = -n[0]; n[1] = -n[1]; n[2] = -n[2];
            }
            T[3 * ntri] = o; T[3 * ntri + 1] = a; T[3 * ntri + 2] = b;
            TF[ntri] = facet;
            vol += dot3(po, n);
            ++ntri;
        }
    }
    vol /= 6.0;
    if (!(vol > 0.0) || ntri < 4) goto done;
    /* the rows in use, ascending; triangles point into them */
    for (int i = 0; i < m; ++i) kmap[i] = -1;
    for (int t = 0; t < ntri; ++t) kmap[TF[t]] = 1;
    int nfac = 0;
    for (int i = 0; i < m; ++i)
        if (kmap[i] > 0) { kmap[i] = nfac; K[nfac++] = i; }
    for (int t = 0; t < ntri; ++t) TF[t] = kmap[TF[t]];
    /* vertices only on dropped (degenerate) triangles are rounding duplicates: out */
    vmap = malloc((size_t)(nvert ? nvert : 1) * sizeof(int));
    if (!vmap) { status = CLIP_NO_MEMORY; goto done; }
    for (int i = 0; i < nvert; ++i) vmap[i] = -1;
    for (int t = 0; t < 3 * ntri; ++t) vmap[T[t]] = 1;
    int nused = 0;
    for (int i = 0; i < nvert; ++i)
        if (vmap[i] > 0) {
            if (nused != i) memcpy(V + 3 * (size_t)nused, V + 3 * (size_t)i, 3 * sizeof(double));
            vmap[i] = nused++;
        }
    for (int t = 0; t < 3 * ntri; ++t) T[t] = vmap[T[t]];
    *nv = nused;
    *nt = ntri;
    *nk = nfac;
    *volume = vol;
    status = CLIP_OK;
done:
    free(up); free(pid); free(anchor); free(vmap); free(kmap); free(live); free(rank); free(X);
    return status;
}

/* The dual quickhull (_hull3.c) of the rows (HA, Hb) (m) about c into Q (points P, m x 3, the
 * owner's; *scale their largest |coordinate|): CLIP_OK, or why not.  Q is the caller's to free
 * (hull3_quickhull_free). */
static int dual_quickhull(Hull3Qh *Q, const double *HA, const double *Hb, int m,
                          const double c[3], double *P, double *scale)
{
    memset(Q, 0, sizeof(*Q));
    double sc = 0.0;
    for (int i = 0; i < m; ++i) {
        const double *a = HA + 3 * i;
        double slack = Hb[i] - dot3(a, c);
        if (!(slack > 0.0) || !isfinite(slack)) return CLIP_NUMERICAL;
        for (int k = 0; k < 3; ++k) {
            P[3 * i + k] = a[k] / slack;
            double t = fabs(P[3 * i + k]);
            if (t > sc) sc = t;
        }
    }
    *scale = sc;
    /* a point within eps_add of the hull is dropped: the dual hull moves by at most eps_add,
     * the primal polytope by ~1e-11 of its size (near-duplicate planes end here) */
    return clip_status(hull3_quickhull(Q, P, m, 1e-13 * sc, 1e-11 * sc, 1e-20 * sc * sc));
}

int clip_mesh(const double *HA, const double *Hb, int m, const double c[3], double merge_tol,
              double *V, int *T, int *TF, int *K, int *nv, int *nt, int *nk, double *volume)
{
    *nv = *nt = *nk = 0;
    *volume = 0.0;
    if (m < 4) return CLIP_FLAT;
    Hull3Qh Q;
    memset(&Q, 0, sizeof(Q));
    int status = CLIP_NO_MEMORY;
    double scale;
    double *P = malloc((size_t)m * 3 * sizeof(double));
    if (P && (status = dual_quickhull(&Q, HA, Hb, m, c, P, &scale)) == CLIP_OK)
        status = clip_extract(&Q.c, HA, m, c, merge_tol, V, T, TF, K, nv, nt, nk, volume);
    free(P);
    hull3_quickhull_free(&Q);
    return status;
}

int clip_dual_hull(const double *A, const double *b, int k, const double c[3], double *P,
                   int *Fv, int *Fnb, double *Fn, double *Fo, int *nf, double *scale)
{
    *nf = 0;
    *scale = 0.0;
    if (k < 4) return CLIP_FLAT;
    Hull3Qh Q;
    double sc;
    int status = dual_quickhull(&Q, A, b, k, c, P, &sc);
    int *map = NULL;
    if (status != CLIP_OK) goto done;
    status = CLIP_NO_MEMORY;
    map = malloc((size_t)Q.c.nf * sizeof(int));
    if (!map) goto done;
    /* c strictly inside the dual hull (the planes bound a region around c), else no cache */
    status = CLIP_FLAT;
    int n = 0;
    for (int f = 0; f < Q.c.nf; ++f) {
        const Hull3Face *F = hull3_face(&Q.c, f);
        map[f] = -1;
        if (!F->alive) continue;
        if (!(F->off > Q.eps_add)) goto done;
        map[f] = n++;
    }
    if (n > 2 * k) { status = CLIP_NUMERICAL; goto done; }
    for (int f = 0; f < Q.c.nf; ++f) {
        if (map[f] < 0) continue;
        const Hull3Face *F = hull3_face(&Q.c, f);
        int i = map[f];
        for (int j = 0; j < 3; ++j) {
            Fv[3 * i + j] = F->v[j];
            Fnb[3 * i + j] = map[F->nb[j]];
            Fn[3 * i + j] = F->n[j];
        }
        Fo[i] = F->off;
    }
    *nf = n;
    *scale = sc;
    status = CLIP_OK;
done:
    free(map);
    hull3_quickhull_free(&Q);
    return status;
}

/* The live face of H that maximises g(f) = n_f.p / off_f (off_f > 0: c inside), from f: the
 * linear function p.(x_f - c) over the primal vertices x_f = c + n_f / off_f, so a walk that
 * climbs to a face no neighbour improves on (crossing plateaus of equal g: several planes
 * through one primal vertex) ends at the maximum over the whole polytope.  `seen` (per face,
 * H->nf entries) stamps the plateau search with `stamp`; `queue` holds H->nf ints. */
static int climb(const Hull3 *H, const double *p, int f, unsigned *seen, unsigned stamp,
                 int *queue)
{
    const Hull3Face *F = hull3_face(H, f);
    double g = dot3(F->n, p) / F->off;
    for (;;) {
        int best = -1;
        double bg = g;
        F = hull3_face(H, f);
        for (int k = 0; k < 3; ++k) {
            const Hull3Face *G = hull3_face(H, F->nb[k]);
            double t = dot3(G->n, p) / G->off;
            if (t > bg) { bg = t; best = F->nb[k]; }
        }
        if (best < 0) { /* a plateau of equal g around f: search it for a way up */
            double tol = 1e-12 * (fabs(g) + 1.0);
            int top = 0;
            seen[f] = stamp;
            queue[top++] = f;
            for (int r = 0; r < top && best < 0; ++r) {
                const Hull3Face *Q = hull3_face(H, queue[r]);
                for (int k = 0; k < 3; ++k) {
                    int h = Q->nb[k];
                    if (seen[h] == stamp) continue;
                    const Hull3Face *G = hull3_face(H, h);
                    double t = dot3(G->n, p) / G->off;
                    if (t > g + tol) { best = h; bg = t; break; }
                    if (t >= g - tol) { seen[h] = stamp; queue[top++] = h; }
                }
            }
            if (best < 0) return f;
        }
        f = best;
        g = bg;
    }
}

int clip_mesh_cached(const double *P0, int k, const int *Fv, const int *Fnb, const double *Fn,
                     const double *Fo, int nf0, double scale0, const double *HA,
                     const double *Hb, int nh, const double c[3], double merge_tol, double *V,
                     int *T, int *TF, int *K, int *nv, int *nt, int *nk, double *volume)
{
    *nv = *nt = *nk = 0;
    *volume = 0.0;
    int m = k + nh, status = CLIP_NO_MEMORY;
    if (nf0 < 4) return CLIP_FLAT;
    Hull3 H;
    memset(&H, 0, sizeof(H));
    unsigned *seen = NULL;
    int *queue = NULL, cap_seen = 0, cap_queue = 0, n_seen = 0;
    double *P = malloc((size_t)m * 3 * sizeof(double));
    H.vstamp = calloc((size_t)m, sizeof(unsigned));
    H.vstart = malloc((size_t)m * sizeof(int));
    H.stride = sizeof(Hull3Face);
    if (!P || !H.vstamp || !H.vstart) goto done;
    if (hull3_grow((void **)&H.F, &H.cap_f, nf0 + 8 * nh + 8, H.stride)) goto done;
    memcpy(P, P0, (size_t)k * 3 * sizeof(double));
    double scale = scale0;
    for (int j = 0; j < nh; ++j) {
        const double *a = HA + 3 * (size_t)(k + j);
        double slack = Hb[k + j] - dot3(a, c);
        if (!(slack > 0.0) || !isfinite(slack)) { status = CLIP_NUMERICAL; goto done; }
        for (int d = 0; d < 3; ++d) {
            double t = P[3 * (size_t)(k + j) + d] = a[d] / slack;
            if (fabs(t) > scale) scale = fabs(t);
        }
    }
    for (int f = 0; f < nf0; ++f) {
        Hull3Face *F = hull3_face(&H, f);
        for (int j = 0; j < 3; ++j) {
            F->v[j] = Fv[3 * f + j];
            F->nb[j] = Fnb[3 * f + j];
            F->n[j] = Fn[3 * f + j];
        }
        F->off = Fo[f];
        F->alive = 1;
        F->mark = 0;
    }
    H.nf = nf0;
    H.V = P;
    H.eps = 1e-13 * scale;
    H.min_len = 1e-20 * scale * scale;
    const double eps_add = 1e-11 * scale;
    int start = 0;
    for (int j = 0; j < nh; ++j) {
        const double *p = P + 3 * (size_t)(k + j);
        if (hull3_grow((void **)&seen, &cap_seen, H.nf, sizeof(unsigned)) ||
            hull3_grow((void **)&queue, &cap_queue, H.nf, sizeof(int))) goto done;
        if (H.nf > n_seen) { /* the faces added since: not seen */
            memset(seen + n_seen, 0, (size_t)(H.nf - n_seen) * sizeof(unsigned));
            n_seen = H.nf;
        }
        int f = climb(&H, p, start, seen, (unsigned)j + 1u, queue);
        if (!(hull3_dist(hull3_face(&H, f), p) > eps_add)) { start = f; continue; }
        int first_new, nnew, nremoved;
        int st = hull3_add_point(&H, f, k + j, &first_new, &nnew, &nremoved);
        if (st == -1) goto done;
        if (st < 0) { status = CLIP_NUMERICAL; goto done; }
        start = first_new;
    }
    status = clip_extract(&H, HA, m, c, merge_tol, V, T, TF, K, nv, nt, nk, volume);
done:
    free(P); free(H.vstamp); free(H.vstart); free(H.F); free(H.stack); free(seen); free(queue);
    return status;
}

int clip_recentre(const double *A, const double *b, int k, const double c[3], const int *Fv,
                  int nf, double *P, double *Fn, double *Fo, double *scale)
{
    double sc = 0.0;
    *scale = 0.0;
    for (int i = 0; i < k; ++i) {
        const double *a = A + 3 * (size_t)i;
        double slack = b[i] - dot3(a, c);
        if (!(slack > 0.0)) return CLIP_FLAT;
        if (!isfinite(slack)) return CLIP_NUMERICAL;
        for (int d = 0; d < 3; ++d) {
            double t = P[3 * (size_t)i + d] = a[d] / slack;
            if (fabs(t) > sc) sc = fabs(t);
        }
    }
    const double min_len = 1e-20 * sc * sc, min_off = 1e-11 * sc;
    for (int f = 0; f < nf; ++f) {
        const double *p0 = P + 3 * (size_t)Fv[3 * f], *p1 = P + 3 * (size_t)Fv[3 * f + 1],
                     *p2 = P + 3 * (size_t)Fv[3 * f + 2];
        double u[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
        double w[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
        double *n = Fn + 3 * (size_t)f;
        cross3(u, w, n);
        double len = sqrt(dot3(n, n));
        if (!(len > min_len) || !isfinite(len)) return CLIP_NUMERICAL;
        for (int d = 0; d < 3; ++d) n[d] /= len;
        double o = dot3(n, p0), o1 = dot3(n, p1), o2 = dot3(n, p2);
        if (o1 > o) o = o1;
        if (o2 > o) o = o2;
        if (!(o > min_off)) return CLIP_FLAT;
        Fo[f] = o;
    }
    *scale = sc;
    return CLIP_OK;
}

/* Barycentric coordinates of z in triangle (a, b, c) (z in its plane); their minimum. */
static double bary(const double *a, const double *b, const double *c, const double *z,
                   double beta[3])
{
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double r[3] = {z[0] - a[0], z[1] - a[1], z[2] - a[2]};
    double d11 = dot3(e1, e1), d12 = dot3(e1, e2), d22 = dot3(e2, e2);
    double r1 = dot3(r, e1), r2 = dot3(r, e2);
    double den = d11 * d22 - d12 * d12;
    if (!(fabs(den) > 1e-300)) den = 1e-300;
    double u = (d22 * r1 - d12 * r2) / den, v = (d11 * r2 - d12 * r1) / den;
    beta[0] = 1.0 - u - v;
    beta[1] = u;
    beta[2] = v;
    double lo = beta[0] < beta[1] ? beta[0] : beta[1];
    return lo < beta[2] ? lo : beta[2];
}

void clip_witnesses(const double *Vh, const double *Wh, int N, int w, const double *Fn,
                    const double *Fo, int F, const int *Th, const int *TFh, int T,
                    const double *X, int R, double *out)
{
    double g[3] = {0.0, 0.0, 0.0};
    double *wg = calloc((size_t)(w ? w : 1), sizeof(double));
    double *gd = malloc((size_t)(F ? F : 1) * sizeof(double));
    int *start = calloc((size_t)F + 1, sizeof(int)), *tri = malloc((size_t)(T ? T : 1) * sizeof(int));
    if (!wg || !gd || !start || !tri) { /* no memory: the centroid's witness for every point */
        for (int i = 0; i < R * w; ++i) out[i] = 0.0;
        free(wg); free(gd); free(start); free(tri);
        return;
    }
    for (int j = 0; j < N; ++j) {
        for (int k = 0; k < 3; ++k) g[k] += Vh[3 * j + k];
        for (int k = 0; k < w; ++k) wg[k] += Wh[(size_t)w * j + k];
    }
    for (int k = 0; k < 3; ++k) g[k] /= N;
    for (int k = 0; k < w; ++k) wg[k] /= N;
    for (int f = 0; f < F; ++f) gd[f] = Fo[f] - dot3(Fn + 3 * f, g);
    /* the triangles of each facet (CSR) */
    for (int t = 0; t < T; ++t)
        if (TFh[t] >= 0 && TFh[t] < F) ++start[TFh[t] + 1];
    for (int f = 0; f < F; ++f) start[f + 1] += start[f];
    int *fill = malloc((size_t)(F ? F : 1) * sizeof(int));
    if (fill) {
        memcpy(fill, start, (size_t)F * sizeof(int));
        for (int t = 0; t < T; ++t)
            if (TFh[t] >= 0 && TFh[t] < F) tri[fill[TFh[t]]++] = t;
        free(fill);
    }
    int guess = -1; /* the previous point's exit facet: neighbouring points share it */
    for (int i = 0; i < R; ++i) {
        const double *x = X + 3 * i;
        double u[3] = {x[0] - g[0], x[1] - g[1], x[2] - g[2]};
        double *o = out + (size_t)w * i;
        int kx = -1, bt = -1;
        double tx = INFINITY, z[3], beta[3], bb[3] = {1.0 / 3, 1.0 / 3, 1.0 / 3};
        double lowest = -INFINITY;
        if (guess >= 0) { /* the ray leaves H through the guessed facet if z lies on it */
            double nu = dot3(Fn + 3 * guess, u);
            double t = nu > 1e-300 ? gd[guess] / nu : -1.0;
            if (t > 0.0 && isfinite(t)) {
                for (int k = 0; k < 3; ++k) z[k] = g[k] + t * u[k];
                for (int r = start[guess]; r < start[guess + 1]; ++r) {
                    const int *tv = Th + 3 * tri[r];
                    double lb = bary(Vh + 3 * tv[0], Vh + 3 * tv[1], Vh + 3 * tv[2], z, beta);
                    if (lb > lowest) { lowest = lb; bt = tri[r]; memcpy(bb, beta, sizeof(bb)); }
                }
                if (lowest >= -1e-12) { kx = guess; tx = t; }
            }
            if (kx < 0) { lowest = -INFINITY; bt = -1; }
        }
        if (kx < 0) { /* the exit facet among all: the first one the ray reaches */
            for (int f = 0; f < F; ++f) {
                double nu = dot3(Fn + 3 * f, u);
                if (nu > 1e-300) {
                    double t = gd[f] / nu;
                    if (t < tx) { tx = t; kx = f; }
                }
            }
            if (kx < 0 || !(tx > 0.0) || !isfinite(tx)) {
                memcpy(o, wg, (size_t)w * sizeof(double));
                continue;
            }
            for (int k = 0; k < 3; ++k) z[k] = g[k] + tx * u[k];
        }
        guess = kx;
        for (int pass = 0; pass < 2 && !(lowest >= -1e-7); ++pass) {
            /* the exit facet's triangles; then (a plane split by rounding) every triangle */
            int lo = pass ? 0 : start[kx], hi = pass ? T : start[kx + 1];
            for (int r = lo; r < hi; ++r) {
                int t = pass ? r : tri[r];
                const int *tv = Th + 3 * t;
                double lb = bary(Vh + 3 * tv[0], Vh + 3 * tv[1], Vh + 3 * tv[2], z, beta);
                if (pass) { /* only triangles whose plane holds z */
                    const double *a = Vh + 3 * tv[0], *b = Vh + 3 * tv[1], *c = Vh + 3 * tv[2];
                    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
                    double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
                    double n[3];
                    cross3(e1, e2, n);
                    double ln = sqrt(dot3(n, n));
                    if (!(ln > 1e-300)) continue;
                    double zr[3] = {z[0] - a[0], z[1] - a[1], z[2] - a[2]};
                    if (fabs(dot3(n, zr)) / ln > 1e-7 * (1.0 + sqrt(dot3(u, u)) * tx)) continue;
                }
                if (lb > lowest) {
                    lowest = lb;
                    bt = t;
                    memcpy(bb, beta, sizeof(bb));
                }
            }
        }
        double s = 1.0 / (tx > 1.0 ? tx : 1.0);
        for (int k = 0; k < w; ++k) o[k] = (1.0 - s) * wg[k];
        if (bt < 0) { /* no triangle: the centroid's witness (cannot happen on a closed mesh) */
            for (int k = 0; k < w; ++k) o[k] = wg[k];
            continue;
        }
        double sum = 0.0;
        for (int j = 0; j < 3; ++j) {
            if (bb[j] < 0.0) bb[j] = 0.0;
            sum += bb[j];
        }
        for (int j = 0; j < 3; ++j) {
            double c = s * bb[j] / sum;
            const double *wj = Wh + (size_t)w * Th[3 * bt + j];
            for (int k = 0; k < w; ++k) o[k] += c * wj[k];
        }
    }
    free(wg); free(gd); free(start); free(tri);
}

int clip_cutting(const double *V, int N, const double *A, const double *b, int k, double tol,
                 int *idx)
{
    /* a ball B(g, r) around the points decides most planes in one dot product: a.v <= a.g + r
     * for every point v (r padded by rounding), so a plane with a.g + r <= its threshold
     * is violated by no point */
    double g[3] = {0.0, 0.0, 0.0}, r2 = 0.0;
    for (int j = 0; j < N; ++j)
        for (int d = 0; d < 3; ++d) g[d] += V[3 * j + d];
    for (int d = 0; d < 3; ++d) g[d] /= (N ? N : 1);
    for (int j = 0; j < N; ++j) {
        const double *v = V + 3 * j;
        double e[3] = {v[0] - g[0], v[1] - g[1], v[2] - g[2]};
        double t = dot3(e, e);
        if (t > r2) r2 = t;
    }
    double r = sqrt(r2) * (1.0 + 1e-12) + 1e-12 * sqrt(dot3(g, g));
    int n = 0;
    for (int i = 0; i < k; ++i) {
        const double *a = A + 3 * i;
        double thr = b[i] + tol * (1.0 + fabs(b[i]));
        if (dot3(a, g) + r <= thr) continue;
        for (int j = 0; j < N; ++j)
            if (dot3(a, V + 3 * j) > thr) {
                idx[n++] = i;
                break;
            }
    }
    return n;
}
