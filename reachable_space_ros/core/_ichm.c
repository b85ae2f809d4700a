/*
 * _ichm.c -- ICHM (Skuric et al. 2022 §2.4) end to end on an incremental 3-D convex hull.
 *
 * Inner hull H = CH(support points found so far), kept as a closed triangle mesh with
 * neighbour links (nb[i] = triangle across edge v[i] -> v[i+1]): the hull of _hull3.c, shared
 * with the clipping's dual hull (_clip.c).  Points are added by the classic beneath-beyond step: the triangles visible from p (p beyond their plane by > eps) are
 * found by a BFS from a visible start triangle, their boundary (the horizon) must be one simple
 * cycle, and a fan of new triangles (a, b, p) replaces them.  The ICHM point added for a facet
 * lies >= delta beyond it by construction, so eps only decides near-coplanar neighbours: those
 * are kept (slight, <= eps, non-convexity is harmless: the Python layer merges coplanar
 * triangles of the final mesh).
 *
 * Loop: one round queries the oracle along the outward normal n of every live, uncertified
 * triangle; a support value h(n) <= offset + delta certifies it (gap = h(n) - offset), a larger
 * one adds its support point (>= delta beyond the triangle).  Certified triangles stay certified
 * until a point sees them.  Dropping a point (inside H within eps_add) is always safe:
 * certificates are measured against the actual hull.  Converged when every live triangle is certified:
 * H ⊆ P ⊆ {x | n.x <= offset + gap for every triangle}.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "_ichm.h"
#include "_hull3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    Hull3Face h;   /* the mesh part (_hull3.h): vertices, neighbours, plane, alive, mark */
    double gap;
    int cert;
    int gex;       /* gap measured by an exact LP along n (not a bound from other directions) */
    int hseen;     /* history entries already compared with this face (certify_known) */
    int hbest;     /* the nearest queried direction among them (-1: none) */
    double cbest;  /* its cosine with n */
} Face;

typedef struct {
    Hull3 c;        /* the incremental hull (_hull3.h) over V, its faces Face items; c.eps: the
                       visibility of a face from a point being added */
    int nv, cap_v, wdim;
    double *V, *W;
    int *newf, cap_n;
    double eps_add; /* a point is added only this far beyond some face (>> eps, << delta) */
} Hull;

/* Face i of hull H. */
#define HF(H, i) ((Face *)(void *)(H)->c.F + (i))

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int hull_add_vertex(Hull *H, const double x[3], const double *w)
{
    if (hull3_grow((void **)&H->V, &H->cap_v, H->nv + 1, 3 * sizeof(double))) return -1;
    /* W, vstamp and vstart follow V's capacity */
    double *W = realloc(H->W, (size_t)H->cap_v * (H->wdim ? H->wdim : 1) * sizeof(double));
    unsigned *vs = realloc(H->c.vstamp, (size_t)H->cap_v * sizeof(unsigned));
    int *vst = vs ? realloc(H->c.vstart, (size_t)H->cap_v * sizeof(int)) : NULL;
    H->c.V = H->V;
    if (W) H->W = W;
    if (vs) H->c.vstamp = vs;
    if (vst) H->c.vstart = vst;
    if (!W || !vs || !vst) return -1;
    memcpy(H->V + 3 * (size_t)H->nv, x, 3 * sizeof(double));
    if (H->wdim) memcpy(H->W + (size_t)H->wdim * H->nv, w, (size_t)H->wdim * sizeof(double));
    H->c.vstamp[H->nv] = 0;
    return H->nv++;
}

static inline double dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline double face_dist(const Hull *H, const Face *f, const double *p)
{
    (void)H;
    return hull3_dist(&f->h, p);
}

/* Adds vertex p (index pi) seen from the live face f0 (the shared beneath-beyond step,
 * _hull3.c).  0 ok, -1 memory, -2 numerical trouble (the visible region is not a disc or a
 * new face is degenerate). */
static int hull_add_point(Hull *H, int f0, int pi)
{
    int first_new, nnew, nremoved;
    return hull3_add_point(&H->c, f0, pi, &first_new, &nnew, &nremoved);
}

/* The live face p is farthest beyond (distance in *d), -1 if none is alive. */
static int hull_farthest_face(const Hull *H, const double *p, double *d)
{
    int best = -1;
    double bd = -INFINITY;
    for (int i = 0; i < H->c.nf; ++i) {
        if (!HF(H, i)->h.alive) continue;
        double t = face_dist(H, HF(H, i), p);
        if (t > bd) { bd = t; best = i; }
    }
    *d = bd;
    return best;
}

/* Adds p (with witness w) when it lies > eps_add beyond the hull, starting from face f (-1: the
 * farthest face).  1 added, 0 dropped (inside within eps_add), < 0 error.
 *
 * Why eps_add >> eps: keeping near-coplanar neighbours leaves rounding-level (a few eps)
 * non-convexity, so a vertex may sit a hair beyond some far, near-coplanar face.  A repeat of
 * such a vertex (warm starts query many near-identical directions) would then be "beyond" that
 * face although it lies in the surface, and its fan from that face folds over the surface: a
 * closed, oriented, locally convex mesh that covers the hull twice.  A point genuinely outside
 * by more than the non-convexity sees a proper disc; one closer is within eps_add of H and
 * dropping it is safe (ICHM's points lie >= delta beyond their face). */
static int hull_insert(Hull *H, const double *p, const double *w, int f)
{
    double d;
    if (f < 0 || !HF(H, f)->h.alive || face_dist(H, HF(H, f), p) <= H->eps_add) {
        f = hull_farthest_face(H, p, &d);
        if (f < 0 || !(d > H->eps_add)) return 0;
    }
    int pi = hull_add_vertex(H, p, w);
    if (pi < 0) return -1;
    int st = hull_add_point(H, f, pi);
    if (st < 0) return st;
    return 1;
}

/* Initial tetrahedron from the points X (K x 3): the two farthest apart, the farthest from
 * their line, the farthest from their plane.  -1 memory, -2 numerical, -3 flat cloud. */
static int hull_init(Hull *H, const double *X, const double *Wt, int K, double flat_tol)
{
    int i0 = 0, i1 = 0;
    double best = -1.0;
    for (int i = 0; i < K; ++i)
        for (int j = i + 1; j < K; ++j) {
            const double *a = X + 3 * i, *b = X + 3 * j;
            double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            double t = dot3(u, u);
            if (t > best) { best = t; i0 = i; i1 = j; }
        }
    if (!(sqrt(best) > flat_tol)) return -3;
    int ids[4];
    if (hull3_seed(X, K, i0, i1, flat_tol, ids) != HULL3_OK) return -3;
    int vid[4];
    for (int k = 0; k < 4; ++k) {
        vid[k] = hull_add_vertex(H, X + 3 * ids[k], Wt + (size_t)H->wdim * ids[k]);
        if (vid[k] < 0) return -1;
    }
    int st = hull3_tetrahedron(&H->c, vid);
    if (st < 0) return st;
    /* the other initial points */
    for (int i = 0; i < K; ++i) {
        if (i == ids[0] || i == ids[1] || i == ids[2] || i == ids[3]) continue;
        st = hull_insert(H, X + 3 * i, Wt + (size_t)H->wdim * i, -1);
        if (st < 0) return st;
    }
    return 0;
}

/* An empty hull (zeroed by the caller) of faces Face with witnesses of wdim doubles. */
static void hull_setup(Hull *H, int wdim)
{
    static const Face proto = {.gap = INFINITY, .hbest = -1, .cbest = -2.0};
    H->wdim = wdim;
    H->c.stride = sizeof(Face);
    H->c.proto = &proto;
    H->c.min_len = 1e-300;
}

static void hull_free(Hull *H)
{
    free(H->V); free(H->W); free(H->c.F); free(H->c.vstamp); free(H->c.vstart);
    free(H->c.stack); free(H->newf);
}

void ichm_output_free(IchmOutput *out)
{
    free(out->V); free(out->W); free(out->T); free(out->N); free(out->E); free(out->gap);
    free(out->Q); free(out->Qv); free(out->Fn); free(out->Fo); free(out->TF);
    memset(out, 0, sizeof(*out));
}

typedef struct {
    double *Q, *Qv;
    int nq, cap;
} History;

static int history_add(History *h, const double *d, double v)
{
    if (hull3_grow((void **)&h->Q, &h->cap, h->nq + 1, 3 * sizeof(double))) return -1;
    double *qv = realloc(h->Qv, (size_t)h->cap * sizeof(double));
    if (!qv) return -1;
    h->Qv = qv;
    memcpy(h->Q + 3 * (size_t)h->nq, d, 3 * sizeof(double));
    h->Qv[h->nq++] = v;
    return 0;
}

static int uf_find(int *up, int i)
{
    while (up[i] != i) { up[i] = up[up[i]]; i = up[i]; }
    return i;
}

/* Largest |n.v - off| over the vertices of triangle t (plane e = [n, off]). */
static double plane_dev(const IchmOutput *o, const double *e, int t)
{
    double m = 0.0;
    for (int k = 0; k < 3; ++k) {
        const double *v = o->V + 3 * (size_t)o->T[3 * t + k];
        double d = fabs(dot3(e, v) - e[3]);
        if (d > m) m = d;
    }
    return m;
}

/* Coplanar merge of the exported mesh (same rule as core/hull.py _coplanar_representatives:
 * neighbours i, j are one facet when each one's vertices are within `tol` of the other's plane
 * and their normals agree in sign); a facet's normal is that of its lowest-index triangle, its
 * offset the max of n.v over every vertex; the volume by the divergence theorem. */
static int merge_facets(IchmOutput *o, double tol)
{
    const int nf = o->nf, nv = o->nv;
    int *up = malloc(sizeof(int) * (size_t)(nf ? nf : 1));
    int *fid = malloc(sizeof(int) * (size_t)(nf ? nf : 1));
    o->TF = malloc(sizeof(int) * (size_t)(nf ? nf : 1));
    o->Fn = malloc(sizeof(double) * 3 * (size_t)(nf ? nf : 1));
    o->Fo = malloc(sizeof(double) * (size_t)(nf ? nf : 1));
    if (!up || !fid || !o->TF || !o->Fn || !o->Fo) { free(up); free(fid); return -1; }
    for (int i = 0; i < nf; ++i) up[i] = i;
    for (int i = 0; i < nf; ++i) {
        const double *ei = o->E + 4 * (size_t)i;
        for (int k = 0; k < 3; ++k) {
            int j = o->N[3 * i + k];
            if (j <= i) continue;
            const double *ej = o->E + 4 * (size_t)j;
            if (!(dot3(ei, ej) > 0.0)) continue;
            if (plane_dev(o, ei, j) > tol || plane_dev(o, ej, i) > tol) continue;
            int a = uf_find(up, i), b = uf_find(up, j);
            if (a < b) up[b] = a; else if (b < a) up[a] = b;
        }
    }
    int nk = 0;
    for (int i = 0; i < nf; ++i) {
        int r = uf_find(up, i);
        if (r == i) {
            fid[i] = nk;
            memcpy(o->Fn + 3 * (size_t)nk, o->E + 4 * (size_t)i, 3 * sizeof(double));
            ++nk;
        }
        o->TF[i] = fid[r]; /* r <= i: already numbered */
    }
    double width = INFINITY;
    for (int f = 0; f < nk; ++f) {
        const double *n = o->Fn + 3 * (size_t)f;
        double m = -INFINITY, lo = INFINITY;
        for (int v = 0; v < nv; ++v) {
            double d = dot3(n, o->V + 3 * (size_t)v);
            if (d > m) m = d;
            if (d < lo) lo = d;
        }
        o->Fo[f] = m;
        if (m - lo < width) width = m - lo;
    }
    o->min_width = width;
    /* about the vertex centroid g: sum (a - g).((b - g) x (c - g)) / 6; about the base-frame
     * origin the terms (~|x|^3) cancel to rounding for a small polytope far from it */
    double g[3] = {0.0, 0.0, 0.0};
    for (int v = 0; v < nv; ++v)
        for (int k = 0; k < 3; ++k) g[k] += o->V[3 * (size_t)v + k];
    for (int k = 0; k < 3; ++k) g[k] /= (nv ? nv : 1);
    double vol = 0.0;
    for (int i = 0; i < nf; ++i) {
        double a[3], b[3], c[3];
        for (int k = 0; k < 3; ++k) {
            a[k] = o->V[3 * (size_t)o->T[3 * i] + k] - g[k];
            b[k] = o->V[3 * (size_t)o->T[3 * i + 1] + k] - g[k];
            c[k] = o->V[3 * (size_t)o->T[3 * i + 2] + k] - g[k];
        }
        vol += a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
               a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    o->volume = vol / 6.0;
    o->nk = nk;
    free(up);
    free(fid);
    return 0;
}

/* Compacts the live faces into `out`. */
static int export_hull(Hull *H, IchmOutput *out, double merge_tol)
{
    int *remap = malloc(sizeof(int) * (size_t)(H->nv ? H->nv : 1));
    int *fmap = malloc(sizeof(int) * (size_t)(H->c.nf ? H->c.nf : 1));
    if (!remap || !fmap) { free(remap); free(fmap); return -1; }
    for (int i = 0; i < H->nv; ++i) remap[i] = -1;
    int nf = 0, nv = 0;
    for (int i = 0; i < H->c.nf; ++i) {
        fmap[i] = -1;
        if (!HF(H, i)->h.alive) continue;
        fmap[i] = nf++;
        for (int k = 0; k < 3; ++k)
            if (remap[HF(H, i)->h.v[k]] < 0) remap[HF(H, i)->h.v[k]] = nv++;
    }
    const int wd = H->wdim;
    out->V = malloc(sizeof(double) * 3 * (size_t)(nv ? nv : 1));
    out->W = malloc(sizeof(double) * (size_t)(wd ? wd : 1) * (nv ? nv : 1));
    out->T = malloc(sizeof(int) * 3 * (size_t)(nf ? nf : 1));
    out->N = malloc(sizeof(int) * 3 * (size_t)(nf ? nf : 1));
    out->E = malloc(sizeof(double) * 4 * (size_t)(nf ? nf : 1));
    out->gap = malloc(sizeof(double) * (size_t)(nf ? nf : 1));
    if (!out->V || !out->W || !out->T || !out->N || !out->E || !out->gap) {
        free(remap); free(fmap);
        return -1;
    }
    for (int i = 0; i < H->nv; ++i) {
        if (remap[i] < 0) continue;
        memcpy(out->V + 3 * (size_t)remap[i], H->V + 3 * (size_t)i, 3 * sizeof(double));
        if (wd) memcpy(out->W + (size_t)wd * remap[i], H->W + (size_t)wd * i, wd * sizeof(double));
    }
    double mg = 0.0;
    for (int i = 0; i < H->c.nf; ++i) {
        if (fmap[i] < 0) continue;
        const Face *f = HF(H, i);
        int o = fmap[i];
        for (int k = 0; k < 3; ++k) {
            out->T[3 * o + k] = remap[f->h.v[k]];
            out->N[3 * o + k] = fmap[f->h.nb[(k + 1) % 3]]; /* opposite v[k]: edge v[k+1] v[k+2] */
            out->E[4 * o + k] = f->h.n[k];
        }
        out->E[4 * o + 3] = f->h.off;
        double g = f->gap; /* certified, or the bound set by the caller */
        out->gap[o] = g;
        if (g > mg) mg = g;
    }
    out->nv = nv;
    out->nf = nf;
    out->max_gap = mg;
    free(remap);
    free(fmap);
    return merge_facets(out, merge_tol);
}

/* The safety net on the final mesh: it must bound a convex body exactly once.
 * (1) no vertex lies beyond a triangle's plane by more than `slack` (no fold; near-coplanar
 * neighbours differ by rounding only); (2) the triangles' solid angles seen from the vertex
 * centroid (an interior point) add up to 4 pi (Van Oosterom-Strackee): winding number 1, so no
 * multiply-covered sheet (a warm start once gave a locally convex double cover). */
static int mesh_bounds_convex_body(const IchmOutput *o, double slack)
{
    if (o->nv < 4 || o->nf < 4) return 0;
    double c[3] = {0.0, 0.0, 0.0};
    for (int v = 0; v < o->nv; ++v)
        for (int k = 0; k < 3; ++k) c[k] += o->V[3 * (size_t)v + k];
    for (int k = 0; k < 3; ++k) c[k] /= o->nv;
    double omega = 0.0;
    for (int t = 0; t < o->nf; ++t) {
        const double *e = o->E + 4 * (size_t)t;
        for (int v = 0; v < o->nv; ++v)
            if (!(dot3(e, o->V + 3 * (size_t)v) - e[3] <= slack)) return 0;
        double r[3][3], len[3];
        for (int k = 0; k < 3; ++k) {
            const double *p = o->V + 3 * (size_t)o->T[3 * t + k];
            for (int j = 0; j < 3; ++j) r[k][j] = p[j] - c[j];
            len[k] = sqrt(dot3(r[k], r[k]));
        }
        const double *a = r[0], *b = r[1], *d = r[2];
        double num = a[0] * (b[1] * d[2] - b[2] * d[1]) + a[1] * (b[2] * d[0] - b[0] * d[2]) +
                     a[2] * (b[0] * d[1] - b[1] * d[0]);
        double den = len[0] * len[1] * len[2] + dot3(a, b) * len[2] + dot3(a, d) * len[1] +
                     dot3(b, d) * len[0];
        omega += 2.0 * atan2(num, den);
    }
    return fabs(omega / (4.0 * 3.14159265358979323846) - 1.0) < 1e-6;
}

typedef struct {
    int face;
    int exact;
    double value;
    double x[3];
} Query;

/* Certifies face f without a query when a queried direction d is close to its normal n: for a
 * ball B(c, R) ⊇ P, h(n) <= h(d) + (n - d).c + |n - d| R (h_{P-c}(n) - h_{P-c}(d) <=
 * h_{P-c}(n - d) <= |n - d| R), |n - d| = sqrt(2 - 2 n.d); identical directions give the exact
 * gap.  (As ichm.py's _certify_known; the values may be upper bounds of h(d): still valid.) */
static double known_gap_bound(Face *f, const History *h, const double c[3], double R)
{
    for (int j = f->hseen; j < h->nq; ++j) {
        double cs = dot3(f->h.n, h->Q + 3 * (size_t)j);
        if (cs > f->cbest) { f->cbest = cs; f->hbest = j; }
    }
    f->hseen = h->nq;
    double ball = dot3(f->h.n, c) + R - f->h.off; /* h(n) <= n.c + R */
    if (f->hbest < 0) return ball;
    const double *d = h->Q + 3 * (size_t)f->hbest;
    double g = h->Qv[f->hbest] - f->h.off;
    if (!(f->cbest > 1.0 - 1e-14)) {
        double t = 2.0 - 2.0 * f->cbest;
        g += dot3(f->h.n, c) - dot3(d, c) + sqrt(t > 0.0 ? t : 0.0) * R;
    }
    return g < ball ? g : ball;
}

static void certify_known(Face *f, const History *h, const double c[3], double R, double tol)
{
    double g = known_gap_bound(f, h, c, R);
    if (g <= tol) { f->cert = 1; f->gap = g > 0.0 ? g : 0.0; }
}

/* Greedy nearest-neighbour order of the query directions, from `last`: the LP oracle warm-starts
 * every solve from the previous optimal vertex, so neighbouring directions need few pivots. */
static void order_queries(Query *qs, int nq, const Hull *H, double last[3])
{
    for (int r = 0; r < nq; ++r) {
        int bi = r;
        double bd = -INFINITY;
        for (int q = r; q < nq; ++q) {
            double c = dot3(HF(H, qs[q].face)->h.n, last);
            if (c > bd) { bd = c; bi = q; }
        }
        Query t = qs[r]; qs[r] = qs[bi]; qs[bi] = t;
        memcpy(last, HF(H, qs[r].face)->h.n, 3 * sizeof(double));
    }
}

/* The same for the initial directions (a permutation `ord` of 0..K-1). */
static void order_directions(const double *D, int K, int *ord)
{
    for (int i = 0; i < K; ++i) ord[i] = i;
    for (int r = 1; r < K; ++r) {
        const double *last = D + 3 * ord[r - 1];
        int bi = r;
        double bd = -INFINITY;
        for (int q = r; q < K; ++q) {
            double c = dot3(D + 3 * ord[q], last);
            if (c > bd) { bd = c; bi = q; }
        }
        int t = ord[r]; ord[r] = ord[bi]; ord[bi] = t;
    }
}

/* ---------------------------------------------------------------------------------------- */
/* The Hausdorff certificate (vertex cones).                                                 */
/*                                                                                           */
/* d_H(H, P) = max over unit u of h_P(u) - h_H(u) (H ⊆ P convex).  Every u lies in the normal */
/* cone N_v of some vertex v of H (h_H(u) = u.v), which the normals n_i of the triangles at v */
/* span.  Each certified triangle i gives h_P(n_i) <= off_i + gap_i, so with the slack        */
/* s_i = off_i + gap_i - n_i.v >= 0 and u = sum l_i n_i (l >= 0):                            */
/*     h_P(u) - u.v <= sum l_i s_i                                                           */
/* (h_P is sublinear).  N_v is covered by the fan of cones (n_f, n_L, n_R) from one triangle */
/* f at v over the edges (v, a) with triangles L, R; on a cone of three independent normals  */
/* l is unique and sum l_i s_i = w.u with N^T w = s, so its max over the unit vectors of the */
/* cone is |w| if w lies in the cone, else the max over the cone's three arcs (the same rule  */
/* in 2-D) and its three rays (s_i).  The max over every cone of every vertex bounds          */
/* d_H(H, P): this is `max_gap`.  It equals the facet gap on a smooth, finely meshed set and  */
/* grows where facets meet at sharp angles with non-zero gaps (a thin set: sliver triangles   */
/* whose normals are nearly opposite), exactly where the facet gaps alone say nothing.       */
/* ---------------------------------------------------------------------------------------- */

/* max over unit u in cone(a, b) of the linear w.u with w.a = sa, w.b = sb (interior of the
 * arc only; the rays are counted by the caller); 0 when none (or degenerate). */
static double arc_bound(const double *a, double sa, const double *b, double sb, double u[3])
{
    double c = dot3(a, b), det = 1.0 - c * c;
    if (!(det > 1e-12)) return 0.0;
    double ma = (sa - c * sb) / det, mb = (sb - c * sa) / det;
    if (ma < 0.0 || mb < 0.0) return 0.0;
    double r2 = ma * sa + mb * sb;
    if (!(r2 > 0.0)) return 0.0;
    double r = sqrt(r2);
    for (int k = 0; k < 3; ++k) u[k] = (ma * a[k] + mb * b[k]) / r;
    return r;
}

/* max over unit u in cone(n0, n1, n2) of min_{l >= 0, N l = u} l.s (see above); u its argmax. */
static double cone_bound(const double *n0, double s0, const double *n1, double s1,
                         const double *n2, double s2, double u[3])
{
    const double *n[3] = {n0, n1, n2};
    const double s[3] = {s0, s1, s2};
    double best = 0.0, t[3];
    for (int i = 0; i < 3; ++i)
        if (s[i] > best) { best = s[i]; memcpy(u, n[i], sizeof(t)); }
    if (!(best > 0.0)) return 0.0;
    for (int i = 0; i < 3; ++i) {
        double r = arc_bound(n[i], s[i], n[(i + 1) % 3], s[(i + 1) % 3], t);
        if (r > best) { best = r; memcpy(u, t, sizeof(t)); }
    }
    /* interior: l = G^-1 s (G the Gram matrix), valid when l >= 0; |w|^2 = l.s */
    double g01 = dot3(n0, n1), g02 = dot3(n0, n2), g12 = dot3(n1, n2);
    double c00 = 1.0 - g12 * g12, c01 = g02 * g12 - g01, c02 = g01 * g12 - g02;
    double c11 = 1.0 - g02 * g02, c12 = g01 * g02 - g12, c22 = 1.0 - g01 * g01;
    double det = c00 + g01 * c01 + g02 * c02;
    if (det > 1e-12) {
        double l0 = (c00 * s0 + c01 * s1 + c02 * s2) / det;
        double l1 = (c01 * s0 + c11 * s1 + c12 * s2) / det;
        double l2 = (c02 * s0 + c12 * s1 + c22 * s2) / det;
        double r2 = l0 * s0 + l1 * s1 + l2 * s2;
        if (l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0 && r2 > best * best) {
            double r = sqrt(r2);
            best = r;
            for (int k = 0; k < 3; ++k) u[k] = (l0 * n0[k] + l1 * n1[k] + l2 * n2[k]) / r;
        }
    }
    return best;
}

static inline double face_slack(const Hull *H, const Face *f, int v)
{
    double s = f->h.off + f->gap - dot3(f->h.n, H->V + 3 * (size_t)v);
    return s > 0.0 ? s : 0.0;
}

/* The vertex-cone bound of every vertex of the live hull into rho[v] (0 for dead vertices) and
 * its worst direction into dir[3 v]; returns the max.  first: scratch of H->nv ints.  A cone
 * whose cheap upper bound (below) is <= tol keeps that bound (still an upper bound: the
 * certificate stays rigorous, a hair looser); the exact cone maximum is computed only for the
 * cones that may exceed tol, which then get refined. */
static double vertex_bounds(const Hull *H, double *rho, double *dir, int *first, double tol)
{
    for (int v = 0; v < H->nv; ++v) { first[v] = -1; rho[v] = 0.0; }
    for (int i = 0; i < H->c.nf; ++i) {
        const Face *f = HF(H, i);
        if (!f->h.alive) continue;
        for (int k = 0; k < 3; ++k)
            if (first[f->h.v[k]] < 0) first[f->h.v[k]] = i;
    }
    double top = 0.0, u[3];
    for (int i = 0; i < H->c.nf; ++i) {
        const Face *f = HF(H, i);
        if (!f->h.alive) continue;
        for (int k = 0; k < 3; ++k) {
            int g = f->h.nb[k];
            if (g < i) continue; /* each edge once (from its lower face) */
            const Face *G = HF(H, g);
            int ends[2] = {f->h.v[k], f->h.v[(k + 1) % 3]};
            for (int e = 0; e < 2; ++e) {
                int v = ends[e], r = first[v];
                if (r == i || r == g) continue;
                const Face *R = HF(H, r);
                double sr = face_slack(H, R, v), sf = face_slack(H, f, v), sg = face_slack(H, G, v);
                double smax = fmax(sr, fmax(sf, sg));
                if (!(smax > 0.0)) continue;
                /* cheap screen: every candidate is <= smax / |N l| and |N l| >= min_i e.n_i for
                 * the unit mean e of the three normals */
                double m3[3];
                for (int j = 0; j < 3; ++j) m3[j] = R->h.n[j] + f->h.n[j] + G->h.n[j];
                double lm = sqrt(dot3(m3, m3));
                double r0 = INFINITY;
                if (lm > 0.0) {
                    double m = fmin(dot3(m3, R->h.n), fmin(dot3(m3, f->h.n), dot3(m3, G->h.n))) / lm;
                    if (m > 0.0) r0 = smax / m;
                }
                if (r0 <= rho[v]) continue;
                if (r0 <= tol) { /* certified by the screen (its direction: the unit mean) */
                    rho[v] = r0;
                    for (int j = 0; j < 3; ++j) dir[3 * (size_t)v + j] = m3[j] / lm;
                    continue;
                }
                r0 = fmin(r0, cone_bound(R->h.n, sr, f->h.n, sf, G->h.n, sg, u));
                if (r0 > rho[v]) {
                    rho[v] = r0;
                    memcpy(dir + 3 * (size_t)v, u, sizeof(u));
                }
            }
        }
    }
    for (int v = 0; v < H->nv; ++v)
        if (rho[v] > top) top = rho[v];
    return top;
}

/* ---------------------------------------------------------------------------------------- */
/* ichm_run in named steps, sharing one Run (the working state of one call):                 */
/*   run_directions -> run_initial_supports -> run_initial_hull -> run_rounds -> run_finish    */
/* A round is run_open_facets, then run_facet_round (query every open facet) or, once every   */
/* facet is certified, run_vertex_round (the Hausdorff certificate; refine_vertex for each    */
/* vertex above the tolerance).  Each step returns STEP_GO, STEP_STOP (the loop ends with     */
/* R->status: the mesh is still exported) or STEP_ABORT (R->status is an error: no mesh).     */
/* ---------------------------------------------------------------------------------------- */

enum { STEP_GO = 0, STEP_STOP = 1, STEP_ABORT = 2 };

typedef struct {
    const IchmParams *prm;
    IchmOutput *out;
    double t0;            /* start (for prm->time_limit) */
    int status;
    int K;                /* initial directions kept */
    const double *D;      /* the K unit initial directions (= Dn) */
    Hull H;
    History hist;         /* every queried direction and its support value */
    double *X, *Wt;       /* initial support points and their witnesses */
    double *Dn, *vals0;
    int *ord;             /* the order the initial directions are solved in */
    Query *qs;            /* the open facets of one round */
    int cap_q;
    double *qw;           /* witnesses of one round, cap_qw x wdim */
    int cap_qw;
    double *vrho, *vdir;  /* vertex-cone bounds (the Hausdorff certificate) and directions */
    int *vfirst, cap_vr, cap_vd, cap_vf;
    int vb_valid;         /* vb_max is the bound of the final hull */
    double vb_max;
    double bc[3], br;     /* a ball B(bc, br) containing P (from the ± axes) */
    double last[3];       /* the last direction queried (the query order starts there) */
} Run;

static int step_stop(Run *R, int status) { R->status = status; return STEP_STOP; }
static int step_abort(Run *R, int status) { R->status = status; return STEP_ABORT; }

static inline int face_has_vertex(const Face *f, int v)
{
    return f->h.v[0] == v || f->h.v[1] == v || f->h.v[2] == v;
}

/* The exact support h(n) (the oracle may not stop early): its point x, witness w and value. */
static int exact_support(Run *R, const double n[3], double x[3], double *w, double *val)
{
    int ex;
    if (R->prm->support(R->prm->ctx, n, -INFINITY, -INFINITY, x, w, val, &ex) != 0 || !ex ||
        !isfinite(*val)) return step_abort(R, ICHM_LP_FAILURE);
    R->out->lp_count++;
    return STEP_GO;
}

/* Adds the point x (witness w) to H from face f (-1: found by search); *added: 1 if it was
 * beyond H, 0 if dropped (inside H within eps_add). */
static int insert_point(Run *R, const double *x, const double *w, int f, int *added)
{
    int st = hull_insert(&R->H, x, w, f);
    if (st == -1) return step_abort(R, ICHM_NO_MEMORY);
    if (st < 0) return step_abort(R, ICHM_HULL_FAILURE);
    *added = st;
    return STEP_GO;
}

/* Stops the loop when one more round (of n LPs) would pass a budget; else counts the round. */
static int run_budget(Run *R, long n)
{
    const IchmParams *prm = R->prm;
    IchmOutput *out = R->out;
    if (out->rounds + 1 > prm->max_rounds) return step_stop(R, ICHM_ROUND_CAP);
    if (out->lp_count + n > prm->max_lps) return step_stop(R, ICHM_LP_CAP);
    if (prm->time_limit > 0 && now_s() - R->t0 > prm->time_limit)
        return step_stop(R, ICHM_TIME_CAP);
    out->rounds++;
    return STEP_GO;
}

/* The vertex-cone bound of the live hull into *top (vrho, vdir per vertex). */
static int run_vertex_bounds(Run *R, double *top)
{
    const int nv = R->H.nv;
    if (hull3_grow((void **)&R->vrho, &R->cap_vr, nv, sizeof(double)) ||
        hull3_grow((void **)&R->vdir, &R->cap_vd, nv, 3 * sizeof(double)) ||
        hull3_grow((void **)&R->vfirst, &R->cap_vf, nv, sizeof(int))) return step_abort(R, ICHM_NO_MEMORY);
    *top = vertex_bounds(&R->H, R->vrho, R->vdir, R->vfirst, R->prm->tolerance);
    return STEP_GO;
}

/* Step 1: the unit initial directions; zero or non-finite rows are dropped (warm starts pass
 * raw normals).  Fewer than 6 left: ICHM_DEGENERATE. */
static int run_directions(Run *R, const double *D0, int K)
{
    const int wd = R->prm->wdim;
    R->X = malloc(sizeof(double) * 3 * (size_t)K);
    R->Wt = malloc(sizeof(double) * (size_t)(wd ? wd : 1) * K);
    if (!R->X || !R->Wt || K < 6) return step_abort(R, K < 6 ? ICHM_DEGENERATE : ICHM_NO_MEMORY);
    R->Dn = malloc(sizeof(double) * 3 * (size_t)K);
    if (!R->Dn) return step_abort(R, ICHM_NO_MEMORY);
    int k = 0;
    for (int i = 0; i < K; ++i) {
        const double *d = D0 + 3 * (size_t)i;
        double len = sqrt(dot3(d, d));
        if (!(len > 1e-12) || !isfinite(len)) continue;
        for (int j = 0; j < 3; ++j) R->Dn[3 * k + j] = d[j] / len;
        ++k;
    }
    if (k < 6) return step_abort(R, ICHM_DEGENERATE);
    R->K = k;
    R->D = R->Dn;
    return STEP_GO;
}

/* Step 2: the exact supports of the initial directions, solved in nearest-neighbour order
 * (warm starts), kept in input order (the ± axes first: the bounding box of run_initial_hull). */
static int run_initial_supports(Run *R)
{
    const int K = R->K, wd = R->prm->wdim;
    const double *D = R->D;
    R->ord = malloc(sizeof(int) * (size_t)K);
    R->vals0 = malloc(sizeof(double) * (size_t)K);
    if (!R->ord || !R->vals0) return step_abort(R, ICHM_NO_MEMORY);
    order_directions(D, K, R->ord);
    for (int r = 0; r < K; ++r) {
        const int i = R->ord[r];
        int ex;
        if (R->prm->support(R->prm->ctx, D + 3 * i, -INFINITY, -INFINITY, R->X + 3 * i,
                            R->Wt + (size_t)wd * i, R->vals0 + i, &ex) != 0 || !ex ||
            !isfinite(R->vals0[i])) return step_abort(R, ICHM_LP_FAILURE);
    }
    for (int i = 0; i < K; ++i)
        if (history_add(&R->hist, D + 3 * i, R->vals0[i])) return step_abort(R, ICHM_NO_MEMORY);
    memcpy(R->last, D + 3 * R->ord[K - 1], sizeof(R->last));
    R->out->lp_count = K;
    return STEP_GO;
}

/* Step 3: P's bounding ball from the ± axes (it bounds uncertified gaps), the hull's
 * tolerances at that scale, and the initial hull of the support points. */
static int run_initial_hull(Run *R)
{
    const History *h = &R->hist;
    double hi[3] = {h->Qv[0], h->Qv[1], h->Qv[2]};
    double lo[3] = {-h->Qv[3], -h->Qv[4], -h->Qv[5]};
    double br = 0.0, scale = 0.0;
    for (int k = 0; k < 3; ++k) {
        R->bc[k] = 0.5 * (hi[k] + lo[k]);
        br += 0.25 * (hi[k] - lo[k]) * (hi[k] - lo[k]);
        scale += R->bc[k] * R->bc[k];
    }
    R->br = br = sqrt(br);
    /* visibility threshold: well above rounding of n.p - off at these coordinates */
    R->H.c.eps = 1e-12 * (sqrt(scale) + br) + 1e-15;
    /* (~1e-9 of the scale; kept below delta so a point delta beyond its face is never dropped) */
    R->H.eps_add = fmax(R->H.c.eps, fmin(1e3 * R->H.c.eps, 0.5 * R->prm->tolerance));
    int st = hull_init(&R->H, R->X, R->Wt, R->K, R->prm->flat_tolerance);
    if (st == -3) return step_abort(R, ICHM_DEGENERATE);
    if (st == -1) return step_abort(R, ICHM_NO_MEMORY);
    if (st < 0) return step_abort(R, ICHM_HULL_FAILURE);
    return STEP_GO;
}

/* The live facets not yet certified (certify_known first certifies those a queried direction
 * already bounds) into R->qs[0 .. *nq). */
static int run_open_facets(Run *R, int *nq)
{
    Hull *H = &R->H;
    *nq = 0;
    for (int i = 0; i < H->c.nf; ++i) {
        if (!HF(H, i)->h.alive || HF(H, i)->cert) continue;
        certify_known(HF(H, i), &R->hist, R->bc, R->br, R->prm->tolerance);
        if (HF(H, i)->cert) continue;
        if (hull3_grow((void **)&R->qs, &R->cap_q, *nq + 1, sizeof(Query)))
            return step_abort(R, ICHM_NO_MEMORY);
        R->qs[(*nq)++].face = i;
    }
    return STEP_GO;
}

/* One facet round (§2.4): the support along the normal of each open facet; h(n) <= off + delta
 * (or an early-stopped bound) certifies it, a farther point is added to H. */
static int run_facet_round(Run *R, int nq)
{
    const int wd = R->prm->wdim;
    const double tol = R->prm->tolerance;
    Hull *H = &R->H;
    int s = run_budget(R, nq);
    if (s != STEP_GO) return s;
    order_queries(R->qs, nq, H, R->last);
    if (R->cap_qw < R->cap_q) { /* witnesses follow the query buffer's (amortised) capacity */
        double *nw = realloc(R->qw, sizeof(double) * (size_t)(wd ? wd : 1) * R->cap_q);
        if (!nw) return step_abort(R, ICHM_NO_MEMORY);
        R->qw = nw;
        R->cap_qw = R->cap_q;
    }
    for (int q = 0; q < nq; ++q) {
        Query *Qy = R->qs + q;
        const Face *f = HF(H, Qy->face);
        if (R->prm->support(R->prm->ctx, f->h.n, f->h.off, f->h.off + tol, Qy->x, R->qw + (size_t)wd * q,
                            &Qy->value, &Qy->exact) != 0 || !isfinite(Qy->value))
            return step_abort(R, ICHM_LP_FAILURE);
        if (history_add(&R->hist, f->h.n, Qy->value)) return step_abort(R, ICHM_NO_MEMORY);
    }
    R->out->lp_count += nq;
    for (int q = 0; q < nq; ++q) {
        const Query *Qy = R->qs + q;
        Face *f = HF(H, Qy->face);
        double g = Qy->value - f->h.off;
        if (g <= tol || !Qy->exact) {
            if (f->h.alive) { f->cert = 1; f->gap = g > 0.0 ? g : 0.0; f->gex = Qy->exact; }
            continue;
        }
        int added;
        s = insert_point(R, Qy->x, R->qw + (size_t)wd * q, f->h.alive ? Qy->face : -1, &added);
        if (s != STEP_GO) return s;
    }
    return STEP_GO;
}

/* refine_vertex, 1: the gaps at v that are bounds (certify_known, early-stopped unions): an
 * exact LP either finds a point beyond the face or tightens the gap.  *progress: either. */
static int tighten_vertex_gaps(Run *R, int v, int *progress)
{
    Hull *H = &R->H;
    double x[3], val, n[3];
    for (int i = 0; i < H->c.nf; ++i) {
        Face *f = HF(H, i);
        if (!f->h.alive || f->gex || !(f->gap > H->eps_add) || !face_has_vertex(f, v)) continue;
        memcpy(n, f->h.n, sizeof(n));
        int s = exact_support(R, n, x, R->qw, &val), added;
        if (s != STEP_GO) return s;
        if (history_add(&R->hist, n, val)) return step_abort(R, ICHM_NO_MEMORY);
        if ((s = insert_point(R, x, R->qw, i, &added)) != STEP_GO) return s;
        *progress = 1;
        if (added) return STEP_GO;
        f = HF(H, i);
        double g = val - f->h.off;
        f->gap = g > 0.0 ? (g < f->gap ? g : f->gap) : 0.0;
        f->gex = 1;
    }
    return STEP_GO;
}

/* refine_vertex, 3: the hull reaches P along v's worst direction: add the support points of
 * the faces at v whose (exact) gaps are not zero (the slack the bound multiplies). */
static int add_vertex_face_supports(Run *R, int v, int *added)
{
    Hull *H = &R->H;
    double x[3], val, n[3];
    for (int i = 0; i < H->c.nf; ++i) {
        const Face *f = HF(H, i);
        if (!f->h.alive || !(f->gap > H->eps_add) || !face_has_vertex(f, v)) continue;
        memcpy(n, f->h.n, sizeof(n));
        int s = exact_support(R, n, x, R->qw, &val), st;
        if (s != STEP_GO) return s;
        if ((s = insert_point(R, x, R->qw, i, &st)) != STEP_GO) return s;
        *added += st;
        if (st == 1) break; /* the faces at v changed */
    }
    return STEP_GO;
}

/* Refines vertex v, whose cone bound exceeds the tolerance: tighten its bounded gaps, else
 * probe its worst direction (2: a point found beyond H refines the mesh), else add its faces'
 * support points.  *added counts the vertices that changed something. */
static int refine_vertex(Run *R, int v, int *added)
{
    int progress = 0, st, s = tighten_vertex_gaps(R, v, &progress);
    if (s != STEP_GO) return s;
    if (progress) { ++*added; return STEP_GO; }
    double x[3], val;
    const double *u = R->vdir + 3 * (size_t)v;
    if ((s = exact_support(R, u, x, R->qw, &val)) != STEP_GO) return s;
    if (history_add(&R->hist, u, val)) return step_abort(R, ICHM_NO_MEMORY);
    if ((s = insert_point(R, x, R->qw, -1, &st)) != STEP_GO) return s;
    if (st == 1) { ++*added; return STEP_GO; }
    return add_vertex_face_supports(R, v, added);
}

/* Every facet certified: the vertex cones (the Hausdorff certificate, above).  Converged when
 * every bound is within the tolerance; else one round refines each vertex above it, and a
 * round that changes nothing ends as ICHM_UNCERTIFIED. */
static int run_vertex_round(Run *R)
{
    const double tol = R->prm->tolerance;
    const int wd = R->prm->wdim;
    int s = run_vertex_bounds(R, &R->vb_max);
    if (s != STEP_GO) return s;
    if (R->vb_max <= tol) { R->vb_valid = 1; return step_stop(R, ICHM_CONVERGED); }
    int nfail = 0;
    for (int v = 0; v < R->H.nv; ++v) nfail += R->vrho[v] > tol;
    if ((s = run_budget(R, nfail)) != STEP_GO) return s;
    if (hull3_grow((void **)&R->qw, &R->cap_qw, 1, sizeof(double) * (size_t)(wd ? wd : 1)))
        return step_abort(R, ICHM_NO_MEMORY);
    int added = 0;
    const int nv0 = R->H.nv;
    for (int v = 0; v < nv0; ++v) {
        if (!(R->vrho[v] > tol)) continue;
        if ((s = refine_vertex(R, v, &added)) != STEP_GO) return s;
    }
    return added ? STEP_GO : step_stop(R, ICHM_UNCERTIFIED);
}

/* Step 4: the rounds, until converged or a budget or error stops them. */
static int run_rounds(Run *R)
{
    for (;;) {
        int nq, s = run_open_facets(R, &nq);
        if (s == STEP_GO) s = nq ? run_facet_round(R, nq) : run_vertex_round(R);
        if (s != STEP_GO) return s;
    }
}

/* Step 5: the tightest known bound of each uncertified gap (a budget ran out), max_gap with
 * the vertex-cone bound of d_H(H, P), the exported mesh, its safety net and the flat test. */
static int run_finish(Run *R)
{
    Hull *H = &R->H;
    IchmOutput *out = R->out;
    for (int i = 0; i < H->c.nf; ++i)
        if (HF(H, i)->h.alive && !HF(H, i)->cert) HF(H, i)->gap = known_gap_bound(HF(H, i), &R->hist, R->bc, R->br);
    double hausdorff = R->vb_max;
    if (!R->vb_valid) {
        int s = run_vertex_bounds(R, &hausdorff);
        if (s != STEP_GO) return s;
    }
    if (export_hull(H, out, R->prm->merge_tolerance)) return step_abort(R, ICHM_NO_MEMORY);
    if (hausdorff > out->max_gap) out->max_gap = hausdorff; /* bounds d_H(H, P) */
    if (R->prm->check_mesh && !mesh_bounds_convex_body(out, H->eps_add + 1e-6 * R->prm->tolerance))
        return step_abort(R, ICHM_HULL_FAILURE); /* a safety net, not a code path: Python runs */
    /* as core/hull.py: a hull this thin along a facet normal may be flat; the Python path
     * decides from the principal extents (so both paths give the same status) */
    if (out->min_width <= R->prm->flat_tolerance) R->status = ICHM_DEGENERATE;
    return STEP_GO;
}

/* Hands the query history to `out`, frees the rest, returns the status. */
static int run_close(Run *R)
{
    IchmOutput *out = R->out;
    out->status = R->status;
    out->nq = R->hist.nq;
    out->Q = R->hist.Q;
    out->Qv = R->hist.Qv;
    hull_free(&R->H);
    free(R->X); free(R->Wt); free(R->qs); free(R->qw); free(R->ord); free(R->vals0); free(R->Dn);
    free(R->vrho); free(R->vdir); free(R->vfirst);
    return R->status;
}

int ichm_run(const IchmParams *prm, const double *D0, int K, IchmOutput *out)
{
    memset(out, 0, sizeof(*out));
    Run R;
    memset(&R, 0, sizeof(R));
    R.prm = prm;
    R.out = out;
    R.t0 = now_s();
    R.status = ICHM_CONVERGED;
    R.vb_max = INFINITY;
    hull_setup(&R.H, prm->wdim);
    if (run_directions(&R, D0, K) == STEP_GO && run_initial_supports(&R) == STEP_GO &&
        run_initial_hull(&R) == STEP_GO && run_rounds(&R) != STEP_ABORT)
        run_finish(&R);
    return run_close(&R);
}

int ichm_hull_mesh(const double *X, int K, double flat_tol, double merge_tol, IchmOutput *out)
{
    memset(out, 0, sizeof(*out));
    Hull H;
    memset(&H, 0, sizeof(H));
    hull_setup(&H, 1);
    int status = ICHM_CONVERGED;
    double *Wt = malloc(sizeof(double) * (size_t)(K ? K : 1));
    if (!Wt) { status = ICHM_NO_MEMORY; goto done; }
    if (K < 4) { status = ICHM_DEGENERATE; goto done; }
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int i = 0; i < K; ++i) {
        Wt[i] = (double)i;
        for (int k = 0; k < 3; ++k) {
            double x = X[3 * (size_t)i + k];
            if (!isfinite(x)) { status = ICHM_HULL_FAILURE; goto done; }
            if (x < lo[k]) lo[k] = x;
            if (x > hi[k]) hi[k] = x;
        }
    }
    double scale = 0.0, br = 0.0;
    for (int k = 0; k < 3; ++k) {
        double c = 0.5 * (hi[k] + lo[k]);
        scale += c * c;
        br += 0.25 * (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    /* as ichm_run: visibility at rounding level; points within eps_add (~1e-9 of the scale) of
     * the hull, e.g. a repeat of a vertex, are merged into it (dropped) */
    H.c.eps = 1e-12 * (sqrt(scale) + sqrt(br)) + 1e-15;
    H.eps_add = 1e3 * H.c.eps;
    int st = hull_init(&H, X, Wt, K, flat_tol);
    if (st == -3) { status = ICHM_DEGENERATE; goto done; }
    if (st == -1) { status = ICHM_NO_MEMORY; goto done; }
    if (st < 0) { status = ICHM_HULL_FAILURE; goto done; }
    for (int i = 0; i < H.c.nf; ++i) HF(&H, i)->gap = 0.0;
    if (export_hull(&H, out, merge_tol)) { status = ICHM_NO_MEMORY; goto done; }
    if (!mesh_bounds_convex_body(out, H.eps_add)) { status = ICHM_HULL_FAILURE; goto done; }
    if (out->min_width <= flat_tol) status = ICHM_DEGENERATE;
done:
    out->status = status;
    hull_free(&H);
    free(Wt);
    return status;
}
