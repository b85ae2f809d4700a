/*
 * _ichm.h -- the iterative convex hull method (ICHM, Skuric et al. 2022 §2.4) on an incremental
 * 3-D convex hull, in plain C (no Python): the interface between _ichm.c (hull + loop) and
 * _ichm_module.c (the support oracle on _simplex's Solvers, and the Python binding).
 */
#ifndef RSR_ICHM_H
#define RSR_ICHM_H

/* Outcome codes, exported as _ichm.ICHM_*: core/ichm.py NativeStatus is checked equal to
 * them by test/test_core_ichm_native.py. */
enum {
    ICHM_CONVERGED = 0, ICHM_ROUND_CAP = 1, ICHM_LP_CAP = 2, ICHM_TIME_CAP = 3,
    ICHM_DEGENERATE = 4, /* fewer than 4 affinely independent support points, or a hull no
                            wider than flat_tolerance along some facet normal (flat/lower dim) */
    ICHM_LP_FAILURE = 5, ICHM_HULL_FAILURE = 6 /* numerical trouble in the hull */,
    ICHM_NO_MEMORY = 7,
    ICHM_UNCERTIFIED = 8 /* facets certified, but the vertex-cone (Hausdorff) bound stays above
                            the tolerance and refining found no new point: use the Python path */
};

/*
 * Support oracle h(d) = max_{x in P} d.x.  Given the unit direction d, a known lower bound
 * `known` of h(d) and a threshold `thr`, it either
 *   - returns the exact support: *exact = 1, *value = d.x, x (3) a maximiser, witness (wdim) the
 *     data that generated it (e.g. the LP's y and the source index), or
 *   - proves h(d) <= thr without solving everything: *exact = 0, *value an upper bound <= thr.
 * Returns 0, or a non-zero LP status on failure.
 */
typedef int (*ichm_support_fn)(void *ctx, const double d[3], double known, double thr,
                               double x[3], double *witness, double *value, int *exact);

typedef struct {
    double tolerance;      /* delta: a facet is certified when h(n) - offset <= delta */
    double flat_tolerance; /* initial cloud thinner than this: ICHM_DEGENERATE */
    double merge_tolerance; /* adjacent triangles whose vertices lie within this of each other's
                               plane (same side) form one facet (as core/hull.py) */
    int max_rounds;
    long max_lps;
    double time_limit;     /* seconds, <= 0: none */
    int wdim;              /* doubles of witness per support point */
    int check_mesh;        /* 1: a final mesh that does not bound a convex body exactly once is
                              ICHM_HULL_FAILURE (mesh_bounds_convex_body); 0: tests only */
    ichm_support_fn support;
    void *ctx;
} IchmParams;

typedef struct {
    int status;
    int rounds;
    long lp_count;
    double max_gap;   /* bounds the Hausdorff distance d_H(H, P) (vertex cones, _ichm.c) */
    int nv;           /* hull vertices */
    double *V;        /* nv x 3 */
    double *W;        /* nv x wdim witnesses */
    int nf;           /* triangles */
    int *T;           /* nf x 3 vertex indices, outward winding ((v1-v0)x(v2-v0) outward) */
    int *N;           /* nf x 3: triangle opposite vertex k (qhull's `neighbors` convention) */
    double *E;        /* nf x 4: unit outward normal and offset (n.x <= offset) */
    double *gap;      /* nf: certified gap h(n) - offset (upper bound when not certified) */
    int nk;           /* facets after merging coplanar neighbouring triangles */
    double *Fn;       /* nk x 3 unit outward facet normals (of the facet's first triangle) */
    double *Fo;       /* nk: offsets, max over every vertex of n.v (all satisfy the H-rep) */
    int *TF;          /* nf: facet of each triangle */
    double volume;    /* of the mesh (divergence theorem) */
    double min_width; /* min over facets of the hull's width along the facet normal */
    int nq;           /* queried directions */
    double *Q;        /* nq x 3 */
    double *Qv;       /* nq: support value (an upper bound when the oracle stopped early) */
} IchmOutput;

/* Runs ICHM from the K initial directions D0 (K x 3, normalised here, zero/non-finite rows
 * dropped; the first 6 must be +-x, +-y, +-z: they bound P exactly).  Fills `out` (free it with ichm_output_free), returns out->status.
 * Does not touch Python: call it with the GIL released. */
int ichm_run(const IchmParams *prm, const double *D0, int K, IchmOutput *out);
void ichm_output_free(IchmOutput *out);

/* The closed, outward mesh of CH(X) (K x 3) by the same incremental hull, export (coplanar
 * merge) and safety net as ichm_run: the one mesh clean-up of every path (points within ~1e-9
 * of the scale of the hull are merged into it; each facet has its triangles).  W holds each
 * vertex's index in X.  Returns ICHM_CONVERGED, ICHM_DEGENERATE (flat), ICHM_HULL_FAILURE or
 * ICHM_NO_MEMORY. */
int ichm_hull_mesh(const double *X, int K, double flat_tol, double merge_tol, IchmOutput *out);

#endif
