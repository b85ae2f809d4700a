/*
 * _simplex.c -- dense primal simplex in inequality form: the "native" ICHM support oracle.
 *
 * Problem (one fixed feasible set, many objectives):
 *
 *     maximize  c.z   subject to   lo <= z <= up   (box, bounds may be +-inf)
 *                                  D z <= rhs      (md dense rows, unit norm)
 *
 * Every constraint is a row a_i.z <= b_i.  Row indices, for dim variables and md dense rows:
 *     [0, dim)               upper bounds   e_j.z <= up_j
 *     [dim, 2 dim)           lower bounds  -e_j.z <= -lo_j
 *     [2 dim, 2 dim + md)    dense rows     D_i.z <= rhs_i
 *     [2 dim + md, 3 dim+md) "virtual" rows e_j.z  = vval_j pinning a variable at the start
 *                            point; they only start in the active set and, once freed, never
 *                            come back (this is also how variables without bounds are handled).
 *
 * A vertex is given by an active set of dim linearly independent rows (matrix B, right-hand
 * sides b_B): z = B^-1 b_B.  We keep W = B^-T explicitly (row k of W = column k of B^-1), so
 *   - the multipliers of the objective are lambda = W c  (c = B^T lambda),
 *   - freeing slot k moves along the edge d = -W[k] (a_k.d = -1, a_j.d = 0 for the others),
 *     which improves c.z by -lambda_k per unit step: z is optimal iff lambda >= 0
 *     (and lambda_k = 0 for virtual rows).
 * One pivot = pricing (steepest edge: largest lambda_k^2 / |W[k]|^2 among lambda_k < 0), a
 * Harris ratio test along d, and a rank-one update of W (O(dim^2)), whose accuracy is probed
 * after every pivot (B W^T 1 = 1) and restored by a fresh LU factorisation when it drifts.  The
 * ratio test is the only O(md dim) step: one column-major product D d, vectorisable.
 *
 * Phase 1 (once per feasible set) solves  min s  over (z, s) with D z - s <= rhs, s >= 0, from
 * z = 0 clamped into the box (all variables pinned by virtual rows); its optimum with s = 0
 * pinned is the first point of the real problem (a vertex, or pins that the walk frees).
 * Phase 2 (each objective) starts from the previous optimal vertex.  A batch of objectives is
 * visited in nearest-neighbour order (ICHM asks for many nearby facet normals at once), so 0-3
 * pivots per LP are typical and an LP with no pivot costs one dim x dim product.
 *
 * Safety: an LP that needed pivots is reported only after its vertex has been recomputed from
 * the active set (z = B^-1 b_B with iterative refinement) and every row has been checked against
 * FEAS_REL; multipliers are checked against DUAL_REL.  A walk that fails (iteration cap, singular
 * active set, failed check) is retried cold from the phase-1 vertex, first rebuilding and
 * verifying after every pivot, then also with Bland's rule; if all fail, the LP is reported with
 * a non-optimal status (the Python layer then re-solves it with HiGHS and checks that answer).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "_clip.h"
#include "_ichm.h"

/* Status codes: keep equal to reachable_space_ros.core.lp_backends.LpStatus. */
enum {
    ST_OPTIMAL = 0, ST_INFEASIBLE = 1, ST_UNBOUNDED = 2, ST_ITERLIMIT = 3, ST_NUMERICAL = 4,
    ST_ERROR = 5 /* bad input (non-finite objective) */
};
enum { ROW_UPPER = 0, ROW_LOWER = 1, ROW_DENSE = 2, ROW_VIRTUAL = 3 };

/* Row a.z <= b counts as satisfied when a.z - b <= FEAS_REL * max(1, |b|) (rows are unit norm). */
#define FEAS_REL 1e-9
/* Harris ratio-test slack, relative to the problem's right-hand-side scale. */
#define HARRIS_REL 1e-12
/* A row blocks the edge d only if a.d > PIVOT_REL |d|: smaller slopes cannot be violated by more
 * than PIVOT_REL * step, far below FEAS_REL, and would make the update ill-conditioned. */
#define PIVOT_REL 1e-11
/* lambda_k < -DUAL_REL |c| makes slot k a candidate (raw multiplier: bounds the optimality gap
 * by dim * DUAL_REL |c| * max slack, independently of the conditioning of B). */
#define DUAL_REL 1e-11
/* An LU pivot below this (entries of B are <= 1) means B is numerically singular. */
#define SINGULAR_TOL 1e-12
/* Consecutive degenerate pivots before switching to Bland's rule (anti-cycling). */
#define DEGEN_LIMIT 25
/* Rebuild W from scratch this often to stop drift of the rank-one updates... */
#define REFACTOR_EVERY 32
/* ...and as soon as the updated inverse fails |B W^T 1 - 1| <= INV_TOL (1 + |W^T 1|_1): an
 * ill-conditioned intermediate active set would otherwise bend every later edge direction, and
 * the vertex walked to would drift off its active rows. */
#define INV_TOL 1e-12

typedef struct {
    int dim;            /* number of variables */
    int md;             /* number of dense rows */
    int mdp;            /* md rounded up to a multiple of 4 (padded, zero rows) */
    int nrows;          /* 3 dim + md */
    const double *lo;   /* dim */
    const double *up;   /* dim */
    const double *D;    /* md x dim, row-major (single rows: B, exchanges) */
    const double *DT;   /* dim x mdp: the same rows column-major, for the all-rows products */
    const double *rhs;  /* md */
    const double *vval; /* dim: value pinned by each virtual row */
    double bscale;      /* max(1, |finite bounds|, |rhs|): absolute tolerance scale */
} Problem;

typedef struct {
    int *act;       /* dim: row active in each slot */
    int *slot;      /* nrows: slot of each row, -1 when inactive */
    double *W;      /* dim x dim: W[k][j] = (B^-1)[j][k] */
    double *wn2;    /* dim: |W[k]|^2 (steepest-edge weights) */
    double *z;      /* dim: current vertex */
    double *res;    /* md: rhs - D z (updated by each step, recomputed by each check) */
    double *alpha;  /* md: D d of the current ratio test (0 for active rows) */
    int *cand;      /* md: dense rows that may block the current edge */
    double *d;      /* dim: current edge */
    double *w;      /* dim: a_r . W[j] during an exchange */
    double *row;    /* dim: scratch row */
    double *B;      /* dim x dim: rows of the active set (refreshed by refactor) */
    double *lu;     /* dim x dim: LU factors of B with row permutation perm (PB = LU) */
    int *perm;      /* dim */
    int dirty;      /* pivots since the vertex was last checked */
    int since_refactor;
    void *mem_d, *mem_i;
} State;

/* ------------------------------------------------------------------------------------------ */
/* Small dense helpers                                                                         */
/* ------------------------------------------------------------------------------------------ */
static inline double dot(const double *a, const double *b, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

static inline double norm2(const double *a, int n) { return sqrt(dot(a, a, n)); }

/* Dense-row loops run over a multiple of 4 rows, unrolled by 4: at -O2 gcc vectorises such
 * blocks (SLP) where it would leave a plain loop of unknown length scalar. */
#define PAD4(m) (((m) + 3) & ~3)

/* out (cols x ld) = transpose of a (rows x cols), both row-major; columns rows..ld-1 of out
 * are left as they are (zero-initialised by the caller). */
static void transpose(const double *a, int rows, int cols, int ld, double *out)
{
    for (int i = 0; i < rows; ++i)
        for (int j = 0; j < cols; ++j) out[(size_t)j * ld + i] = a[(size_t)i * cols + j];
}

static inline double fmax1(double x) { x = fabs(x); return x > 1.0 ? x : 1.0; }

/* ------------------------------------------------------------------------------------------ */
/* Rows                                                                                        */
/* ------------------------------------------------------------------------------------------ */
static inline int row_kind(const Problem *P, int i, int *j)
{
    if (i < P->dim) { *j = i; return ROW_UPPER; }
    if (i < 2 * P->dim) { *j = i - P->dim; return ROW_LOWER; }
    if (i < 2 * P->dim + P->md) { *j = i - 2 * P->dim; return ROW_DENSE; }
    *j = i - 2 * P->dim - P->md;
    return ROW_VIRTUAL;
}

static double row_rhs(const Problem *P, int i)
{
    int j;
    switch (row_kind(P, i, &j)) {
    case ROW_UPPER: return P->up[j];
    case ROW_LOWER: return -P->lo[j];
    case ROW_DENSE: return P->rhs[j];
    default: return P->vval[j];
    }
}

/* Writes row i as a dense vector (used to build B and in exchanges). */
static void row_fill(const Problem *P, int i, double *out)
{
    int j;
    int kind = row_kind(P, i, &j);
    if (kind == ROW_DENSE) {
        memcpy(out, P->D + (size_t)j * P->dim, sizeof(double) * P->dim);
        return;
    }
    memset(out, 0, sizeof(double) * P->dim);
    out[j] = kind == ROW_LOWER ? -1.0 : 1.0;
}

/* ------------------------------------------------------------------------------------------ */
/* State storage                                                                               */
/* ------------------------------------------------------------------------------------------ */
static int state_alloc(State *S, int dim, int nrows, int md)
{
    const size_t mdp = PAD4((size_t)md);
    size_t nd = 3 * (size_t)dim * dim + 5 * (size_t)dim + 2 * mdp;
    size_t ni = 2 * (size_t)dim + (size_t)nrows + mdp;
    memset(S, 0, sizeof(*S));
    S->mem_d = PyMem_RawCalloc(nd + 1, sizeof(double));
    S->mem_i = PyMem_RawCalloc(ni + 1, sizeof(int));
    if (!S->mem_d || !S->mem_i) {
        PyMem_RawFree(S->mem_d);
        PyMem_RawFree(S->mem_i);
        S->mem_d = S->mem_i = NULL;
        return -1;
    }
    double *p = (double *)S->mem_d;
    S->W = p; p += (size_t)dim * dim;
    S->wn2 = p; p += dim;
    S->z = p; p += dim;
    S->d = p; p += dim;
    S->w = p; p += dim;
    S->row = p; p += dim;
    S->res = p; p += mdp;
    S->alpha = p; p += mdp;
    S->B = p; p += (size_t)dim * dim;
    S->lu = p;
    S->act = (int *)S->mem_i;
    S->perm = S->act + dim;
    S->slot = S->perm + dim;
    S->cand = S->slot + nrows;
    return 0;
}

static void state_free(State *S)
{
    PyMem_RawFree(S->mem_d);
    PyMem_RawFree(S->mem_i);
    S->mem_d = S->mem_i = NULL;
}

/* Installs an active set (row per slot); the caller then resyncs. */
static void state_set_active(const Problem *P, State *S, const int *act)
{
    for (int i = 0; i < P->nrows; ++i) S->slot[i] = -1;
    for (int k = 0; k < P->dim; ++k) {
        S->act[k] = act[k];
        S->slot[act[k]] = k;
    }
    S->dirty = 1;
}

/* ------------------------------------------------------------------------------------------ */
/* Factorisation and verification                                                              */
/* ------------------------------------------------------------------------------------------ */

/* Solves B x = b with the LU factors (x and b may alias). */
static void lu_solve(const State *S, int n, const double *b, double *x)
{
    double *t = S->row;
    for (int i = 0; i < n; ++i) t[i] = b[S->perm[i]];
    for (int i = 0; i < n; ++i) {           /* L y = P b (unit diagonal) */
        const double *li = S->lu + (size_t)i * n;
        double v = t[i];
        for (int j = 0; j < i; ++j) v -= li[j] * t[j];
        t[i] = v;
    }
    for (int i = n - 1; i >= 0; --i) {      /* U x = y */
        const double *ui = S->lu + (size_t)i * n;
        double v = t[i];
        for (int j = i + 1; j < n; ++j) v -= ui[j] * t[j];
        t[i] = v / ui[i];
    }
    memcpy(x, t, sizeof(double) * n);
}

/* From the active set alone: B, its LU factors (partial pivoting) and W = B^-T.
 * Returns -1 when B is numerically singular. */
static int refactor(const Problem *P, State *S)
{
    const int n = P->dim;
    double *A = S->lu;
    for (int k = 0; k < n; ++k) row_fill(P, S->act[k], S->B + (size_t)k * n);
    memcpy(A, S->B, sizeof(double) * n * n);
    for (int i = 0; i < n; ++i) S->perm[i] = i;
    for (int c = 0; c < n; ++c) {
        int p = c;
        double best = fabs(A[(size_t)c * n + c]);
        for (int r = c + 1; r < n; ++r) {
            double v = fabs(A[(size_t)r * n + c]);
            if (v > best) { best = v; p = r; }
        }
        if (!(best >= SINGULAR_TOL)) return -1;
        if (p != c) {
            for (int j = 0; j < n; ++j) {
                double t = A[(size_t)p * n + j];
                A[(size_t)p * n + j] = A[(size_t)c * n + j];
                A[(size_t)c * n + j] = t;
            }
            int t = S->perm[p]; S->perm[p] = S->perm[c]; S->perm[c] = t;
        }
        const double *pr = A + (size_t)c * n;
        for (int r = c + 1; r < n; ++r) {
            double *rr = A + (size_t)r * n;
            double f = rr[c] / pr[c];
            rr[c] = f;
            if (f != 0.0)
                for (int j = c + 1; j < n; ++j) rr[j] -= f * pr[j];
        }
    }
    /* Row k of W is column k of B^-1: the solution of B x = e_k. */
    for (int k = 0; k < n; ++k) {
        double *wk = S->W + (size_t)k * n;
        memset(wk, 0, sizeof(double) * n);
        wk[k] = 1.0;
        lu_solve(S, n, wk, wk);
        S->wn2[k] = dot(wk, wk, n);
    }
    return 0;
}

/* z = B^-1 b_B by an LU solve plus one step of iterative refinement.  (z = W^T b_B would be
 * cheaper but the explicit inverse is not backward stable: on ill-conditioned active sets it
 * leaves the active rows violated by cond(B) * eps.) */
static void vertex_from_active(const Problem *P, State *S)
{
    const int n = P->dim;
    double *b = S->w, *dz = S->d;
    for (int k = 0; k < n; ++k) b[k] = row_rhs(P, S->act[k]);
    lu_solve(S, n, b, S->z);
    for (int k = 0; k < n; ++k) dz[k] = b[k] - dot(S->B + (size_t)k * n, S->z, n);
    lu_solve(S, n, dz, dz);
    for (int j = 0; j < n; ++j) S->z[j] += dz[j];
}

/* out = D v for all dense rows, column by column: unit-stride loops the compiler vectorises
 * (this product is the only O(md dim) work of a pivot). */
static void dense_products(const Problem *P, const double *v, double *restrict out)
{
    const int mdp = P->mdp;
    if (mdp == 0) return;
    const double *restrict col = P->DT;
    const double v0 = v[0];
    for (int i = 0; i < mdp; i += 4) {
        out[i] = v0 * col[i];
        out[i + 1] = v0 * col[i + 1];
        out[i + 2] = v0 * col[i + 2];
        out[i + 3] = v0 * col[i + 3];
    }
    for (int j = 1; j < P->dim; ++j) {
        col += mdp;
        const double vj = v[j];
        if (vj == 0.0) continue;
        for (int i = 0; i < mdp; i += 4) {
            out[i] += vj * col[i];
            out[i + 1] += vj * col[i + 1];
            out[i + 2] += vj * col[i + 2];
            out[i + 3] += vj * col[i + 3];
        }
    }
}

/* Fresh dense residuals; returns the worst violation, relative to max(1, |b|), over all rows. */
static double residuals(const Problem *P, State *S)
{
    const int n = P->dim;
    double worst = 0.0;
    for (int j = 0; j < n; ++j) {
        if (isfinite(P->up[j])) {
            double v = (S->z[j] - P->up[j]) / fmax1(P->up[j]);
            if (v > worst) worst = v;
        }
        if (isfinite(P->lo[j])) {
            double v = (P->lo[j] - S->z[j]) / fmax1(P->lo[j]);
            if (v > worst) worst = v;
        }
    }
    dense_products(P, S->z, S->res);
    for (int i = 0; i < P->md; ++i) {
        double r = P->rhs[i] - S->res[i];
        S->res[i] = r;
        double v = -r / fmax1(P->rhs[i]);
        if (v > worst) worst = v;
    }
    if (!isfinite(worst)) return INFINITY; /* NaN anywhere is a failure, never a result */
    return worst;
}

/* z = W^T b_B refined twice with the residual of the active rows (z += W^T (b_B - B z)): as
 * accurate as an LU solve while W is (inverse_drifted watches it), at a quarter of the cost. */
static void vertex_from_inverse(const Problem *P, State *S)
{
    const int n = P->dim;
    double *b = S->w, *r = S->row;
    for (int k = 0; k < n; ++k) b[k] = row_rhs(P, S->act[k]);
    memset(S->z, 0, sizeof(double) * n);
    for (int pass = 0; pass < 3; ++pass) {
        const double *src = b;
        if (pass > 0) {
            for (int k = 0; k < n; ++k) r[k] = b[k] - dot(S->B + (size_t)k * n, S->z, n);
            src = r;
        }
        for (int k = 0; k < n; ++k) {
            const double *wk = S->W + (size_t)k * n;
            const double f = src[k];
            for (int j = 0; j < n; ++j) S->z[j] += wk[j] * f;
        }
    }
}

/* Rebuild the vertex from its active set and check it. ST_OPTIMAL means "state is sound". */
static int resync(const Problem *P, State *S)
{
    if (refactor(P, S) != 0) return ST_NUMERICAL;
    vertex_from_active(P, S);
    if (!(residuals(P, S) <= FEAS_REL)) return ST_NUMERICAL;
    S->dirty = 0;
    S->since_refactor = 0;
    return ST_OPTIMAL;
}

/* Verification after pivots: the vertex from the maintained inverse, every row checked; a
 * failure is retried once from a fresh factorisation before it counts. */
static int refresh(const Problem *P, State *S)
{
    vertex_from_inverse(P, S);
    if (residuals(P, S) <= FEAS_REL) {
        S->dirty = 0;
        return ST_OPTIMAL;
    }
    return resync(P, S);
}

/* ------------------------------------------------------------------------------------------ */
/* One simplex iteration: pricing, ratio test, exchange                                        */
/* ------------------------------------------------------------------------------------------ */

/* Chooses the slot to free, or -1 at an optimum. *sgn is the edge sign: d = sgn * W[k].
 * Virtual rows go first (they are not constraints, any nonzero multiplier frees them). */
static int price(const Problem *P, const State *S, const double *c, double dtol, int bland,
                 double *sgn)
{
    const int n = P->dim;
    int best = -1, best_row = INT_MAX;
    double best_score = 0.0;
    *sgn = -1.0;
    for (int k = 0; k < n; ++k) {
        double lam = dot(S->W + (size_t)k * n, c, n);
        int j, i = S->act[k];
        if (row_kind(P, i, &j) == ROW_VIRTUAL) {
            if (fabs(lam) > dtol) {
                *sgn = lam < 0.0 ? -1.0 : 1.0;
                return k;
            }
            continue;
        }
        if (!(lam < -dtol)) continue;
        if (bland) {
            if (i < best_row) { best_row = i; best = k; }
        } else {
            /* steepest edge: (rate of improvement per unit length along d = -W[k])^2 */
            double score = lam * lam / S->wn2[k];
            if (score > best_score) { best_score = score; best = k; }
        }
    }
    return best;
}

/* Harris two-pass ratio test along S->d.  Pass 1: the largest step that violates no row by more
 * than the Harris slack.  Pass 2: among rows blocking within that step, the steepest one (stable
 * update) or, under Bland's rule, the lowest index.  Returns the entering row or -1 (unbounded).
 * Fills S->alpha = D d (0 for active rows) for the residual update of take_step. */
static int ratio_test(const Problem *P, State *S, int bland, double *t_out)
{
    const int n = P->dim, md = P->md, dense0 = 2 * P->dim;
    const double *d = S->d, *z = S->z;
    const double ptol = PIVOT_REL * norm2(d, n);
    const double htol = HARRIS_REL * P->bscale;
    double *restrict alpha = S->alpha;
    const double *restrict res = S->res;
    int *restrict cand = S->cand;
    double tmax = INFINITY;

    /* Slopes of all dense rows; active rows cannot block (their slope is 0 in exact
     * arithmetic, and the freed row's is -1). */
    dense_products(P, d, alpha);
    for (int k = 0; k < n; ++k) {
        int i = S->act[k] - dense0;
        if (i >= 0 && i < md) alpha[i] = 0.0;
    }
    /* Keep the rows the edge runs into, without branching on the (random) slope signs. */
    int nc = 0;
    for (int i = 0; i < md; ++i) {
        cand[nc] = i;
        nc += alpha[i] > ptol;
    }

    /* Pass 1.  The test "(r + htol) / a < tmax" is done as a product: after the first few rows
     * it is almost never true, so the division is rare and the branch well predicted. */
    for (int j = 0; j < n; ++j) {
        if (d[j] > ptol && isfinite(P->up[j]) && S->slot[j] < 0) {
            double r = P->up[j] - z[j];
            double t = ((r > 0.0 ? r : 0.0) + htol) / d[j];
            if (t < tmax) tmax = t;
        } else if (-d[j] > ptol && isfinite(P->lo[j]) && S->slot[n + j] < 0) {
            double r = z[j] - P->lo[j];
            double t = ((r > 0.0 ? r : 0.0) + htol) / -d[j];
            if (t < tmax) tmax = t;
        }
    }
    for (int q = 0; q < nc; ++q) {
        const int i = cand[q];
        const double a = alpha[i];
        const double r = (res[i] > 0.0 ? res[i] : 0.0) + htol;
        if (r < tmax * a) tmax = r / a;
    }
    if (tmax == INFINITY) return -1;

    /* Pass 2 */
    int best = -1;
    double best_a = 0.0, best_r = 0.0;
    for (int j = 0; j < n; ++j) {
        int i = -1;
        double a = 0.0, r = 0.0;
        if (d[j] > ptol && isfinite(P->up[j]) && S->slot[j] < 0) {
            i = j; a = d[j]; r = P->up[j] - z[j];
        } else if (-d[j] > ptol && isfinite(P->lo[j]) && S->slot[n + j] < 0) {
            i = n + j; a = -d[j]; r = z[j] - P->lo[j];
        }
        if (i < 0 || (r > 0.0 ? r : 0.0) > tmax * a) continue;
        if (bland ? (best < 0 || i < best) : a > best_a) { best = i; best_a = a; best_r = r; }
    }
    for (int q = 0; q < nc; ++q) {
        const int i = cand[q];
        const double a = alpha[i];
        const double r = res[i];
        if ((r > 0.0 ? r : 0.0) > tmax * a) continue;
        if (bland ? (best < 0 || dense0 + i < best) : a > best_a) {
            best = dense0 + i; best_a = a; best_r = r;
        }
    }
    if (best < 0) return -1; /* cannot happen: the row that set tmax qualifies */
    *t_out = (best_r > 0.0 ? best_r : 0.0) / best_a;
    return best;
}

/* Move z by t along d, freeing slot k; dense residuals follow (r_i -= t a_i.d; the freed row,
 * whose slope is -1, gains t; the entering row r is tight). */
static void take_step(const Problem *P, State *S, double t, int k, int r)
{
    const int md = P->md, dense0 = 2 * P->dim;
    for (int j = 0; j < P->dim; ++j) S->z[j] += t * S->d[j];
    double *restrict res = S->res;
    const double *restrict alpha = S->alpha;
    for (int i = 0; i < P->mdp; i += 4) {
        res[i] -= t * alpha[i];
        res[i + 1] -= t * alpha[i + 1];
        res[i + 2] -= t * alpha[i + 2];
        res[i + 3] -= t * alpha[i + 3];
    }
    int out = S->act[k] - dense0;
    if (out >= 0 && out < md) res[out] = t;
    if (r >= dense0 && r < dense0 + md) res[r - dense0] = 0.0;
}

/* Row r replaces the row of slot k: rank-one (product form) update of W = B^-T. */
static int exchange(const Problem *P, State *S, int k, int r)
{
    const int n = P->dim;
    double *W = S->W;
    row_fill(P, r, S->row);
    for (int j = 0; j < n; ++j) S->w[j] = dot(S->row, W + (size_t)j * n, n);
    const double piv = S->w[k];
    if (!(fabs(piv) > 0.0) || !isfinite(piv)) return -1;
    double *wk = W + (size_t)k * n;
    for (int j = 0; j < n; ++j) wk[j] /= piv;
    for (int q = 0; q < n; ++q) {
        if (q == k || S->w[q] == 0.0) continue;
        double f = S->w[q];
        double *wq = W + (size_t)q * n;
        for (int j = 0; j < n; ++j) wq[j] -= f * wk[j];
    }
    for (int q = 0; q < n; ++q) S->wn2[q] = dot(W + (size_t)q * n, W + (size_t)q * n, n);
    memcpy(S->B + (size_t)k * n, S->row, sizeof(double) * n);
    S->slot[S->act[k]] = -1;
    S->act[k] = r;
    S->slot[r] = k;
    return 0;
}

/* Cheap accuracy probe of the updated inverse: x = W^T 1 should solve B x = 1. */
static int inverse_drifted(const Problem *P, State *S)
{
    const int n = P->dim;
    double *x = S->w, size = 1.0, worst = 0.0;
    memset(x, 0, sizeof(double) * n);
    for (int k = 0; k < n; ++k) {
        const double *wk = S->W + (size_t)k * n;
        for (int j = 0; j < n; ++j) x[j] += wk[j];
    }
    for (int j = 0; j < n; ++j) size += fabs(x[j]);
    for (int k = 0; k < n; ++k) {
        double e = fabs(dot(S->B + (size_t)k * n, x, n) - 1.0);
        if (e > worst) worst = e;
    }
    return !(worst <= INV_TOL * size);
}

/* ------------------------------------------------------------------------------------------ */
/* The walk                                                                                    */
/* ------------------------------------------------------------------------------------------ */

/* Walk modes: Bland's rule from the start; "careful" = rebuild and verify after every pivot. */
enum { MODE_FAST = 0, MODE_BLAND = 1, MODE_CAREFUL = 2 };

/* Maximises c.z from the current vertex.  On ST_OPTIMAL the vertex has been verified (vertex
 * recomputed from its active set, every row satisfied, lambda >= -tol).  On ST_UNBOUNDED the
 * state is still the last (valid) vertex.  On ST_ITERLIMIT / ST_NUMERICAL the caller must restart cold. */
static int solve_lp(const Problem *P, State *S, const double *c, int mode, long max_iter,
                    long long *pivots)
{
    const int n = P->dim;
    const double dtol = DUAL_REL * norm2(c, n);
    const double degen_len = HARRIS_REL * P->bscale;
    const int careful = (mode & MODE_CAREFUL) != 0;
    int bland = (mode & MODE_BLAND) != 0;
    long it = 0;
    int degen = 0;
    for (;;) {
        double sgn;
        int k = price(P, S, c, dtol, bland, &sgn);
        if (k < 0) {
            if (!S->dirty) return ST_OPTIMAL;
            int st = refresh(P, S); /* verify before reporting; re-price */
            if (st != ST_OPTIMAL) return st;
            continue;
        }
        if (it >= max_iter) return ST_ITERLIMIT;
        const double *wk = S->W + (size_t)k * n;
        for (int j = 0; j < n; ++j) S->d[j] = sgn * wk[j];
        double t = 0.0;
        int r = ratio_test(P, S, bland, &t);
        if (r < 0) return ST_UNBOUNDED;
        const double len = t * sqrt(S->wn2[k]);
        take_step(P, S, t, k, r);
        if (exchange(P, S, k, r) != 0) return ST_NUMERICAL;
        S->dirty = 1;
        ++it;
        ++*pivots;
        /* A run of zero-length steps on a degenerate vertex may cycle: Bland's rule cannot. */
        degen = len <= degen_len ? degen + 1 : 0;
        if (degen > DEGEN_LIMIT) bland = 1;
        if (careful || ++S->since_refactor >= REFACTOR_EVERY || inverse_drifted(P, S)) {
            int st = resync(P, S); /* fresh W, z and residuals; pricing goes on with them */
            if (st != ST_OPTIMAL) return st;
        }
    }
}

/* Back to the phase-1 vertex (known good). */
static int cold_start(const Problem *P, State *S, const int *act0)
{
    state_set_active(P, S, act0);
    return resync(P, S);
}

/* The fallback ladder: warm fast walk; cold careful walk; cold careful walk with Bland's rule.
 * A failed walk never leaves a half-updated state behind: the next objective starts cold. */
static int solve_robust(const Problem *P, State *S, const int *act0, const double *c,
                        long max_iter, long long *pivots, long long *restarts)
{
    static const int ladder[] = {MODE_CAREFUL, MODE_CAREFUL | MODE_BLAND};
    int st = solve_lp(P, S, c, MODE_FAST, max_iter, pivots);
    for (int a = 0; a < 2 && st != ST_OPTIMAL && st != ST_UNBOUNDED; ++a) {
        ++*restarts;
        if (cold_start(P, S, act0) != ST_OPTIMAL) return ST_NUMERICAL;
        st = solve_lp(P, S, c, ladder[a], 2 * max_iter, pivots);
    }
    if (st != ST_OPTIMAL && st != ST_UNBOUNDED) cold_start(P, S, act0);
    return st;
}

static double problem_bscale(const Problem *P)
{
    double s = 1.0;
    for (int j = 0; j < P->dim; ++j) {
        if (isfinite(P->lo[j]) && fabs(P->lo[j]) > s) s = fabs(P->lo[j]);
        if (isfinite(P->up[j]) && fabs(P->up[j]) > s) s = fabs(P->up[j]);
    }
    for (int i = 0; i < P->md; ++i)
        if (fabs(P->rhs[i]) > s) s = fabs(P->rhs[i]);
    return s;
}

static long default_max_iter(const Problem *P) { return 20L * (P->md + 2L * P->dim) + 200L; }

/* ------------------------------------------------------------------------------------------ */
/* Phase 1                                                                                     */
/* ------------------------------------------------------------------------------------------ */

/* Row of the phase-1 problem (dim+1 variables) that corresponds to row i of P (dim variables). */
static int p1_row(const Problem *P, int i)
{
    int j;
    switch (row_kind(P, i, &j)) {
    case ROW_UPPER: return j;
    case ROW_LOWER: return (P->dim + 1) + j;
    case ROW_DENSE: return 2 * (P->dim + 1) + j;
    default: return 2 * (P->dim + 1) + P->md + j;
    }
}

/* Inverse of p1_row (never called on the two rows of s). */
static int p2_row(const Problem *P, int i1)
{
    const int n1 = P->dim + 1;
    if (i1 < n1) return i1;
    if (i1 < 2 * n1) return P->dim + (i1 - n1);
    if (i1 < 2 * n1 + P->md) return 2 * P->dim + (i1 - 2 * n1);
    return 2 * P->dim + P->md + (i1 - 2 * n1 - P->md);
}

/* Finds a vertex of P.  Writes its active set into act_out and the phase-1 optimum
 * s* = min max_i (D_i z - rhs_i)^+ into *s_out.  Returns ST_OPTIMAL (non-empty set),
 * ST_INFEASIBLE (s* > FEAS_REL), another status on failure, or -1 when out of memory. */
static int phase_one(const Problem *P, int *act_out, double *s_out, long long *pivots,
                     long long *restarts)
{
    const int n = P->dim, md = P->md;
    /* Start at vval (0 clamped into the box), every variable pinned by its virtual row: in our
     * formulation y = 0 is tau = tau_d, usually feasible, so phase 1 is then free, and the first
     * objective frees the pins along its own improving edges (no detour through a far corner). */
    double *y0 = (double *)PyMem_RawMalloc(sizeof(double) * (n + 1));
    if (!y0) return -1;
    for (int j = 0; j < n; ++j) {
        act_out[j] = 2 * n + md + j;
        y0[j] = P->vval[j];
    }
    int worst = -1, all_ok = 1;
    double s0 = 0.0;
    for (int i = 0; i < md; ++i) {
        double v = dot(P->D + (size_t)i * n, y0, n) - P->rhs[i];
        if (v > FEAS_REL * fmax1(P->rhs[i])) all_ok = 0;
        if (v > s0) { s0 = v; worst = i; }
    }
    *s_out = s0;
    if (all_ok) { PyMem_RawFree(y0); return ST_OPTIMAL; }

    /* Phase-1 problem in (z, s): rows [D_i, -1] z' <= rhs_i, 0 <= s < inf; maximise -s. */
    const int n1 = n + 1;
    Problem P1;
    const size_t mdp = PAD4((size_t)md);
    double *buf = (double *)PyMem_RawCalloc((size_t)md * n1 + mdp * n1 + 3 * (size_t)n1 + 1,
                                            sizeof(double));
    int *act1 = (int *)PyMem_RawMalloc(sizeof(int) * n1);
    State S1;
    int st;
    if (!buf || !act1 || state_alloc(&S1, n1, 3 * n1 + md, md) != 0) {
        PyMem_RawFree(buf); PyMem_RawFree(act1); PyMem_RawFree(y0);
        return -1;
    }
    double *D1 = buf, *DT1 = buf + (size_t)md * n1, *lo1 = DT1 + mdp * n1;
    double *up1 = lo1 + n1, *c1 = up1 + n1;
    for (int i = 0; i < md; ++i) {
        memcpy(D1 + (size_t)i * n1, P->D + (size_t)i * n, sizeof(double) * n);
        D1[(size_t)i * n1 + n] = -1.0;
    }
    transpose(D1, md, n1, (int)mdp, DT1);
    memcpy(lo1, P->lo, sizeof(double) * n);
    memcpy(up1, P->up, sizeof(double) * n);
    lo1[n] = 0.0;
    up1[n] = INFINITY;
    c1[n] = -1.0; /* c1[0..n-1] are zero (calloc) */
    double vval1[64];
    double *vv = n1 <= 64 ? vval1 : (double *)PyMem_RawMalloc(sizeof(double) * n1);
    if (!vv) { st = -1; goto done; }
    memcpy(vv, P->vval, sizeof(double) * n);
    vv[n] = 0.0;
    P1.dim = n1; P1.md = md; P1.mdp = (int)mdp; P1.nrows = 3 * n1 + md;
    P1.lo = lo1; P1.up = up1; P1.D = D1; P1.DT = DT1; P1.rhs = P->rhs; P1.vval = vv;
    P1.bscale = P->bscale;

    /* Start: the pins of y0 plus the most violated row (which fixes s = s0). */
    for (int j = 0; j < n; ++j) act1[j] = p1_row(P, act_out[j]);
    act1[n] = 2 * n1 + worst;
    state_set_active(&P1, &S1, act1);
    if (resync(&P1, &S1) != ST_OPTIMAL) { st = ST_NUMERICAL; goto done; }
    st = solve_robust(&P1, &S1, act1, c1, default_max_iter(&P1), pivots, restarts);
    if (st != ST_OPTIMAL) goto done; /* min s >= 0 is never unbounded */
    *s_out = S1.z[n];
    if (S1.z[n] > FEAS_REL) { st = ST_INFEASIBLE; goto done; }

    /* Pin s = 0: put its lower-bound row in the active set if the walk ended without it
     * (a degenerate exchange; the slot with the largest |(B^-1)[s][k]| keeps B regular). */
    const int s_low = n1 + n;
    if (S1.slot[s_low] < 0) {
        int kbest = -1;
        double best = 0.0;
        for (int k = 0; k < n1; ++k) {
            double v = fabs(S1.W[(size_t)k * n1 + n]);
            if (v > best) { best = v; kbest = k; }
        }
        if (kbest < 0 || exchange(&P1, &S1, kbest, s_low) != 0) { st = ST_NUMERICAL; goto done; }
    }
    {
        int q = 0;
        for (int k = 0; k < n1; ++k)
            if (S1.act[k] != s_low) act_out[q++] = p2_row(P, S1.act[k]);
    }
    st = ST_OPTIMAL;
done:
    if (vv && vv != vval1) PyMem_RawFree(vv);
    state_free(&S1);
    PyMem_RawFree(buf);
    PyMem_RawFree(act1);
    PyMem_RawFree(y0);
    return st;
}

/* ------------------------------------------------------------------------------------------ */
/* Python object                                                                               */
/* ------------------------------------------------------------------------------------------ */
typedef struct {
    PyObject_HEAD
    Problem P;
    State S;
    double *pdata;   /* storage behind P's arrays */
    int *act0;       /* phase-1 vertex: the cold-start point */
    int n, m;
    int rows;        /* dense rows kept (m minus the box-redundant ones) */
    int feasible;
    int status;      /* outcome of phase 1 */
    double phase1;   /* phase-1 optimum s* (max row violation at the best point, >= 0) */
    long max_iter;
    long long pivots, restarts;
    int busy;        /* guards against concurrent use while the GIL is released */
    /* batch ordering scratch, grown (never per LP) when a larger batch arrives */
    Py_ssize_t cap;
    int *order;
    double *inv_norm;
    unsigned char *used;
    double *last_c;  /* n: previous objective (the current vertex is its optimum) */
    int has_last;
} SolverObject;

/* Objectives per greedy-ordering chunk: O(chunk^2 n) work, small next to chunk LPs. */
#define ORDER_CHUNK 128

/* Visits the objectives in a nearest-neighbour order (largest cosine to the previous one,
 * starting from the objective solved last): the optimal vertex of the previous objective is
 * then usually one or two pivots from the next one (measured: ~30% fewer pivots on ICHM
 * batches than their natural order).  Optimal values do not depend on the order. */
static void order_objectives(const double *C, Py_ssize_t K, int n, const double *last,
                             int has_last, int *order, double *inv, unsigned char *used)
{
    for (Py_ssize_t i = 0; i < K; ++i) {
        double nn = norm2(C + (size_t)i * n, n);
        inv[i] = nn > 0.0 ? 1.0 / nn : 0.0;
        used[i] = 0;
    }
    const double *prev = has_last ? last : NULL;
    double prev_inv = 1.0;
    for (Py_ssize_t start = 0; start < K; start += ORDER_CHUNK) {
        Py_ssize_t end = start + ORDER_CHUNK < K ? start + ORDER_CHUNK : K;
        for (Py_ssize_t q = start; q < end; ++q) {
            Py_ssize_t best = -1;
            double best_cos = -INFINITY;
            for (Py_ssize_t i = start; i < end; ++i) {
                if (used[i]) continue;
                double cs = prev ? dot(prev, C + (size_t)i * n, n) * prev_inv * inv[i] : 0.0;
                if (cs > best_cos) { best_cos = cs; best = i; }
            }
            used[best] = 1;
            order[q] = (int)best;
            prev = C + (size_t)best * n;
            prev_inv = inv[best];
        }
    }
}

static int ensure_capacity(SolverObject *self, Py_ssize_t K)
{
    if (K <= self->cap) return 0;
    int *o = (int *)PyMem_RawRealloc(self->order, sizeof(int) * K);
    if (o) self->order = o;
    double *v = (double *)PyMem_RawRealloc(self->inv_norm, sizeof(double) * K);
    if (v) self->inv_norm = v;
    unsigned char *u = (unsigned char *)PyMem_RawRealloc(self->used, K);
    if (u) self->used = u;
    if (!o || !v || !u) return -1;
    self->cap = K;
    return 0;
}

int get_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable, int is_int,
               const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) return -1;
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') ++f;
    int ok = is_int ? (strcmp(f, "i") == 0 && view->itemsize == 4)
                    : (strcmp(f, "d") == 0 && view->itemsize == 8);
    if (!ok || view->ndim != ndim) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous %d-D %s array", name, ndim,
                     is_int ? "int32" : "float64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static void Solver_dealloc(SolverObject *self)
{
    state_free(&self->S);
    PyMem_RawFree(self->pdata);
    PyMem_RawFree(self->act0);
    PyMem_RawFree(self->order);
    PyMem_RawFree(self->inv_norm);
    PyMem_RawFree(self->used);
    PyMem_RawFree(self->last_c);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* Row a.z <= b holds on the whole box (max over the box of a.z <= b): it can never be active,
 * so dropping it changes nothing.  At t_h = 0.15 most torque rows of the Panda are such rows. */
static int box_redundant(int n, const double *lo, const double *up, const double *a, double b)
{
    double mx = 0.0;
    for (int j = 0; j < n; ++j) {
        if (a[j] > 0.0) mx += a[j] * up[j];
        else if (a[j] < 0.0) mx += a[j] * lo[j];
    }
    return mx <= b; /* false for +inf / NaN sums */
}

/* Input check on the caller's arrays: no NaN bound, lower < +inf, upper > -inf, G h finite. */
static int check_input(int n, int m, const double *lo, const double *up, const double *G,
                       const double *h)
{
    for (int j = 0; j < n; ++j)
        if (isnan(lo[j]) || isnan(up[j]) || lo[j] == INFINITY || up[j] == -INFINITY) return 0;
    for (size_t i = 0; i < (size_t)m * n; ++i)
        if (!isfinite(G[i])) return 0;
    for (int i = 0; i < m; ++i)
        if (!isfinite(h[i])) return 0;
    return 1;
}

/* Copies the problem into owned storage, without the box-redundant rows (rows of G are expected
 * unit norm).  Sets self->rows to the number of rows kept. */
static int solver_copy_problem(SolverObject *self, const double *lo, const double *up,
                               const double *G, const double *h)
{
    const int n = self->n, m_in = self->m;
    int m = 0;
    for (int i = 0; i < m_in; ++i) m += !box_redundant(n, lo, up, G + (size_t)i * n, h[i]);
    const size_t mp = PAD4((size_t)m);
    self->rows = m;
    self->pdata = (double *)PyMem_RawCalloc((size_t)m * n + mp * n + m + 3 * (size_t)n + 1,
                                            sizeof(double));
    self->act0 = (int *)PyMem_RawMalloc(sizeof(int) * n);
    self->last_c = (double *)PyMem_RawCalloc(n, sizeof(double));
    if (!self->pdata || !self->act0 || !self->last_c) return -1;
    double *p = self->pdata;
    memcpy(p, lo, sizeof(double) * n); self->P.lo = p; p += n;
    memcpy(p, up, sizeof(double) * n); self->P.up = p; p += n;
    for (int j = 0; j < n; ++j) /* the phase-1 start: 0 clamped into the box */
        p[j] = lo[j] > 0.0 ? lo[j] : (up[j] < 0.0 ? up[j] : 0.0);
    self->P.vval = p; p += n;
    double *D = p, *rhs = p + (size_t)m * n + mp * n;
    for (int i = 0, q = 0; i < m_in; ++i) {
        if (box_redundant(n, lo, up, G + (size_t)i * n, h[i])) continue;
        memcpy(D + (size_t)q * n, G + (size_t)i * n, sizeof(double) * n);
        rhs[q++] = h[i];
    }
    self->P.D = D; p += (size_t)m * n;
    transpose(D, m, n, (int)mp, p);
    self->P.DT = p;
    self->P.rhs = rhs;
    self->P.dim = n;
    self->P.md = m;
    self->P.mdp = (int)mp;
    self->P.nrows = 3 * n + m;
    self->P.bscale = problem_bscale(&self->P);
    return 0;
}

static PyObject *Solver_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"lower", "upper", "G", "h", "max_iter", NULL};
    PyObject *olo, *oup, *oG, *oh;
    long max_iter = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOO|l", kwlist, &olo, &oup, &oG, &oh, &max_iter))
        return NULL;
    Py_buffer blo, bup, bG, bh;
    if (get_buffer(olo, &blo, 1, 0, 0, "lower")) return NULL;
    if (get_buffer(oup, &bup, 1, 0, 0, "upper")) { PyBuffer_Release(&blo); return NULL; }
    if (get_buffer(oG, &bG, 2, 0, 0, "G")) { PyBuffer_Release(&blo); PyBuffer_Release(&bup); return NULL; }
    if (get_buffer(oh, &bh, 1, 0, 0, "h")) {
        PyBuffer_Release(&blo); PyBuffer_Release(&bup); PyBuffer_Release(&bG);
        return NULL;
    }
    SolverObject *self = NULL;
    Py_ssize_t n = blo.shape[0], m = bG.shape[0];
    if (n < 1 || n > 10000 || bup.shape[0] != n || bG.shape[1] != n || bh.shape[0] != m ||
        m > INT_MAX / 4 - 4 * n) {
        PyErr_SetString(PyExc_ValueError, "shapes must be lower (n,), upper (n,), G (m, n), h (m,)");
        goto out;
    }
    self = (SolverObject *)type->tp_alloc(type, 0);
    if (!self) goto out;
    self->n = (int)n;
    self->m = (int)m;
    if (!check_input(self->n, self->m, blo.buf, bup.buf, bG.buf, bh.buf)) {
        PyErr_SetString(PyExc_ValueError,
                        "bounds must not be NaN (lower < +inf, upper > -inf); G and h must be finite");
        Py_CLEAR(self);
        goto out;
    }
    if (solver_copy_problem(self, blo.buf, bup.buf, bG.buf, bh.buf) != 0 ||
        state_alloc(&self->S, self->n, self->P.nrows, self->P.md) != 0) {
        PyErr_NoMemory();
        Py_CLEAR(self);
        goto out;
    }
    self->max_iter = max_iter > 0 ? max_iter : default_max_iter(&self->P);
    for (int j = 0; j < self->n; ++j) {
        if (self->P.lo[j] > self->P.up[j]) { /* empty box: nothing to solve */
            self->status = ST_INFEASIBLE;
            self->feasible = 0;
            goto out;
        }
    }
    int st;
    Py_BEGIN_ALLOW_THREADS
    st = phase_one(&self->P, self->act0, &self->phase1, &self->pivots, &self->restarts);
    if (st == ST_OPTIMAL) {
        state_set_active(&self->P, &self->S, self->act0);
        st = resync(&self->P, &self->S);
    }
    Py_END_ALLOW_THREADS
    if (st < 0) {
        PyErr_NoMemory();
        Py_CLEAR(self);
        goto out;
    }
    self->status = st;
    self->feasible = st == ST_OPTIMAL;
out:
    PyBuffer_Release(&blo);
    PyBuffer_Release(&bup);
    PyBuffer_Release(&bG);
    PyBuffer_Release(&bh);
    return (PyObject *)self;
}

PyDoc_STRVAR(maximize_into_doc,
"maximize_into(C, Y, values, status, reorder=True) -> int\n\n"
"Solves max C[i].z over the feasible set for every row of C (K, n), each LP warm-started from\n"
"the previous optimal vertex (visiting the rows in nearest-neighbour order when reorder is\n"
"true).  Writes the argmax into Y (K, n), C[i].Y[i] into values (K,) and the status code into\n"
"status (K,) int32 (0 optimal, 2 unbounded, 3 iteration limit, 4 numerical trouble,\n"
"5 non-finite objective; Y and values are NaN then).  Returns the number of non-optimal LPs.\n"
"Releases the GIL.");

/* One objective: the robust walk, then the answer or NaNs. */
static int solve_into(SolverObject *self, const double *c, double *y, double *val)
{
    const int n = self->n;
    int st = ST_ERROR;
    for (int j = 0; j < n; ++j)
        if (!isfinite(c[j])) goto fail;
    st = solve_robust(&self->P, &self->S, self->act0, c, self->max_iter, &self->pivots,
                      &self->restarts);
    if (st != ST_OPTIMAL) goto fail;
    memcpy(y, self->S.z, sizeof(double) * n);
    *val = dot(c, self->S.z, n);
    memcpy(self->last_c, c, sizeof(double) * n);
    self->has_last = 1;
    return st;
fail:
    for (int j = 0; j < n; ++j) y[j] = NAN;
    *val = st == ST_UNBOUNDED ? INFINITY : NAN;
    return st;
}

static PyObject *Solver_maximize_into(SolverObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"C", "Y", "values", "status", "reorder", NULL};
    PyObject *oC, *oY, *ov, *os;
    int reorder = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOO|p", kwlist, &oC, &oY, &ov, &os, &reorder))
        return NULL;
    if (!self->feasible) {
        PyErr_SetString(PyExc_RuntimeError, "the feasible set is empty");
        return NULL;
    }
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError, "Solver is already in use by another thread");
        return NULL;
    }
    Py_buffer bC, bY, bv, bs;
    if (get_buffer(oC, &bC, 2, 0, 0, "C")) return NULL;
    if (get_buffer(oY, &bY, 2, 1, 0, "Y")) { PyBuffer_Release(&bC); return NULL; }
    if (get_buffer(ov, &bv, 1, 1, 0, "values")) { PyBuffer_Release(&bC); PyBuffer_Release(&bY); return NULL; }
    if (get_buffer(os, &bs, 1, 1, 1, "status")) {
        PyBuffer_Release(&bC); PyBuffer_Release(&bY); PyBuffer_Release(&bv);
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t K = bC.shape[0];
    const int n = self->n;
    if (bC.shape[1] != n || bY.shape[0] != K || bY.shape[1] != n || bv.shape[0] != K ||
        bs.shape[0] != K) {
        PyErr_SetString(PyExc_ValueError, "shapes must be C (K, n), Y (K, n), values (K,), status (K,)");
        goto out;
    }
    if (K > INT_MAX) {
        PyErr_SetString(PyExc_ValueError, "too many objectives in one call");
        goto out;
    }
    reorder = reorder && K > 1;
    if (reorder && ensure_capacity(self, K) != 0) {
        PyErr_NoMemory();
        goto out;
    }
    long failures = 0;
    self->busy = 1;
    Py_BEGIN_ALLOW_THREADS
    const double *C = (const double *)bC.buf;
    double *Y = (double *)bY.buf, *vals = (double *)bv.buf;
    int *stat = (int *)bs.buf;
    if (reorder)
        order_objectives(C, K, n, self->last_c, self->has_last, self->order, self->inv_norm,
                         self->used);
    for (Py_ssize_t q = 0; q < K; ++q) {
        const size_t i = reorder ? (size_t)self->order[q] : (size_t)q;
        stat[i] = solve_into(self, C + i * n, Y + i * n, vals + i);
        failures += stat[i] != ST_OPTIMAL;
    }
    Py_END_ALLOW_THREADS
    self->busy = 0;
    result = PyLong_FromLong(failures);
out:
    PyBuffer_Release(&bC);
    PyBuffer_Release(&bY);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bs);
    return result;
}

static PyObject *Solver_reset(SolverObject *self, PyObject *Py_UNUSED(ignored))
{
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError, "Solver is already in use by another thread");
        return NULL;
    }
    self->has_last = 0;
    if (self->feasible) {
        state_set_active(&self->P, &self->S, self->act0);
        if (resync(&self->P, &self->S) != ST_OPTIMAL) {
            PyErr_SetString(PyExc_RuntimeError, "phase-1 vertex failed re-verification");
            return NULL;
        }
    }
    Py_RETURN_NONE;
}

static PyObject *Solver_active(SolverObject *self, PyObject *Py_UNUSED(ignored))
{
    PyObject *t = PyTuple_New(self->n);
    if (!t) return NULL;
    for (int k = 0; k < self->n; ++k) {
        PyObject *v = PyLong_FromLong(self->S.act[k]);
        if (!v) { Py_DECREF(t); return NULL; }
        PyTuple_SET_ITEM(t, k, v);
    }
    return t;
}

static PyMethodDef Solver_methods[] = {
    {"maximize_into", (PyCFunction)(void (*)(void))Solver_maximize_into,
     METH_VARARGS | METH_KEYWORDS, maximize_into_doc},
    {"reset", (PyCFunction)Solver_reset, METH_NOARGS,
     "reset()\n\nReturn to the phase-1 vertex (the next solve starts cold)."},
    {"active_rows", (PyCFunction)Solver_active, METH_NOARGS,
     "active_rows() -> tuple\n\nRow indices of the current vertex (upper j, n+lower j, 2n+kept "
     "dense row i, 2n+rows+j virtual)."},
    {NULL, NULL, 0, NULL},
};

static PyObject *get_feasible(SolverObject *s, void *c) { (void)c; return PyBool_FromLong(s->feasible); }
static PyObject *get_status(SolverObject *s, void *c) { (void)c; return PyLong_FromLong(s->status); }
static PyObject *get_n(SolverObject *s, void *c) { (void)c; return PyLong_FromLong(s->n); }
static PyObject *get_m(SolverObject *s, void *c) { (void)c; return PyLong_FromLong(s->m); }
static PyObject *get_rows(SolverObject *s, void *c) { (void)c; return PyLong_FromLong(s->rows); }
static PyObject *get_phase1(SolverObject *s, void *c) { (void)c; return PyFloat_FromDouble(s->phase1); }
static PyObject *get_pivots(SolverObject *s, void *c) { (void)c; return PyLong_FromLongLong(s->pivots); }
static PyObject *get_restarts(SolverObject *s, void *c) { (void)c; return PyLong_FromLongLong(s->restarts); }
static PyObject *get_max_iter(SolverObject *s, void *c) { (void)c; return PyLong_FromLong(s->max_iter); }

static PyGetSetDef Solver_getset[] = {
    {"feasible", (getter)get_feasible, NULL, "True when phase 1 found a point of the set", NULL},
    {"status", (getter)get_status, NULL, "phase-1 status code (0 optimal = feasible, 1 infeasible)", NULL},
    {"n", (getter)get_n, NULL, "number of variables", NULL},
    {"m", (getter)get_m, NULL, "number of dense rows given", NULL},
    {"rows", (getter)get_rows, NULL, "dense rows kept (the others hold on the whole box)", NULL},
    {"phase1_value", (getter)get_phase1, NULL, "phase-1 optimum: smallest achievable max row violation", NULL},
    {"pivots", (getter)get_pivots, NULL, "simplex pivots so far (phase 1 included)", NULL},
    {"restarts", (getter)get_restarts, NULL, "cold Bland restarts so far (fallbacks)", NULL},
    {"max_iter", (getter)get_max_iter, NULL, "pivot cap of one warm solve", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyDoc_STRVAR(Solver_doc,
"Solver(lower, upper, G, h, max_iter=0)\n\n"
"Dense primal simplex for max c.z s.t. lower <= z <= upper, G z <= h (rows of G unit norm,\n"
"float64 C-contiguous buffers; bounds may be +-inf).  Phase 1 runs here; `feasible` says\n"
"whether the set is non-empty.  See maximize_into.");

static PyTypeObject SolverType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "reachable_space_ros.core._simplex.Solver",
    .tp_basicsize = sizeof(SolverObject),
    .tp_dealloc = (destructor)Solver_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = Solver_doc,
    .tp_methods = Solver_methods,
    .tp_getset = Solver_getset,
    .tp_new = Solver_new,
};

/* ------------------------------------------------------------------------------------------ */
/* ICHM on the union of support sources (the loop and the hull are in _ichm.c)                */
/* ------------------------------------------------------------------------------------------ */
/* Source i: x = P_i y + o_i over Solver i's set; h(d) = max_i max_y d.(P_i y + o_i) (eq. 11-13:
 * the support of CH(∪ P_i)).  With a bound (the box and the torque zonotope containing every
 * source's set: YConstraints.support_bound), sources are visited by decreasing upper bound and
 * the walk stops as soon as no remaining source can beat the best one (exact answer) or all of
 * them are provably <= thr (certificate without a point). */
typedef struct {
    int S, n;
    SolverObject **sol;
    const double *P;   /* S x 3 x n */
    const double *o;   /* S x 3 */
    int has_bound;
    const double *mid, *rad, *zc, *zg; /* n, n, n, n x n (generators as columns) */
    double *C;         /* S x n objectives of the current direction */
    double *base, *ub; /* S */
    int *ord;          /* S */
    double *y0, *y1;   /* n */
    double *pre;       /* S x (3 + 3 + 3 n): P_i mid, P_i zc, P_i G (row-major 3 x n) */
    int has_cuts;      /* source i's set also has the planes a.x <= b, rows cstart[i].. */
    const int *cstart; /* S + 1 */
    const double *cA, *cb; /* K x 3, K: the planes in x (unit a) */
    unsigned char *refined; /* S: the bound of the current direction includes the planes */
    double *cbuf;      /* n */
} SourceSet;

/* Upper bound of max_y c.y, c = P_i^T d, over the shared set (box and torque zonotope):
 * min(c.mid + |c|.rad, c.zc + sum_k |c.g_k|), with P_i mid, P_i zc and P_i G precomputed so
 * that the zonotope part costs 3 n instead of n^2. */
static double source_bound(const SourceSet *U, int i, const double *d, const double *c)
{
    const int n = U->n;
    const double *pm = U->pre + (size_t)i * (6 + 3 * (size_t)n), *pz = pm + 3, *pg = pm + 6;
    double box = d[0] * pm[0] + d[1] * pm[1] + d[2] * pm[2];
    for (int j = 0; j < n; ++j)
        if (c[j] != 0.0) box += fabs(c[j]) * U->rad[j];
    double zono = d[0] * pz[0] + d[1] * pz[1] + d[2] * pz[2];
    for (int k = 0; k < n; ++k) zono += fabs(d[0] * pg[k] + d[1] * pg[n + k] + d[2] * pg[2 * n + k]);
    if (isnan(box)) box = INFINITY;
    return box < zono ? box : zono;
}

/* The bound of source i along d with its planes (a_j, b_j): by weak duality, for any s >= 0,
 * max d.x over P_i ∩ {a.x <= b} <= max (d - s a).x over P_i + s b; with s = d.a (d' = d - s a
 * normal to a) and the box/zonotope bound of P_i along d'.  The minimum over the planes and ub. */
static double cut_bound(const SourceSet *U, int i, const double *d, double ub)
{
    const int n = U->n;
    const double *Pi = U->P + (size_t)i * 3 * n, *oi = U->o + 3 * (size_t)i;
    double best = ub, *c = U->cbuf;
    for (int j = U->cstart[i]; j < U->cstart[i + 1]; ++j) {
        const double *a = U->cA + 3 * (size_t)j;
        double s = d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
        if (!(s > 0.0)) continue;
        double e[3] = {d[0] - s * a[0], d[1] - s * a[1], d[2] - s * a[2]};
        for (int k = 0; k < n; ++k) c[k] = e[0] * Pi[k] + e[1] * Pi[n + k] + e[2] * Pi[2 * n + k];
        double t = e[0] * oi[0] + e[1] * oi[1] + e[2] * oi[2] + source_bound(U, i, e, c) +
                   s * U->cb[j];
        if (t < best) best = t;
    }
    return best;
}

static int source_support(void *ctx, const double d[3], double known, double thr, double x[3],
                          double *wit, double *value, int *exact)
{
    (void)known;
    SourceSet *U = (SourceSet *)ctx;
    const int n = U->n, S = U->S;
    const int use_bound = U->has_bound && S > 1;
    for (int i = 0; i < S; ++i) {
        const double *Pi = U->P + (size_t)i * 3 * n, *oi = U->o + 3 * (size_t)i;
        double *c = U->C + (size_t)i * n;
        for (int j = 0; j < n; ++j) c[j] = d[0] * Pi[j] + d[1] * Pi[n + j] + d[2] * Pi[2 * n + j];
        U->base[i] = d[0] * oi[0] + d[1] * oi[1] + d[2] * oi[2];
        U->ub[i] = use_bound ? U->base[i] + source_bound(U, i, d, c) : INFINITY;
        U->ord[i] = 0; /* not yet solved */
    }
    double best = -INFINITY, *yb = U->y0, *yt = U->y1;
    int bi = -1;
    const int use_cuts = use_bound && U->has_cuts;
    if (use_cuts) memset(U->refined, 0, (size_t)S);
    for (;;) {
        /* the unsolved source with the largest bound (few are solved: selection, not a sort) */
        int i = -1;
        double top = -INFINITY;
        for (int k = 0; k < S; ++k)
            if (!U->ord[k] && (i < 0 || U->ub[k] > top)) { top = U->ub[k]; i = k; }
        if (i < 0) break;
        if (U->ub[i] <= best) break;
        if (use_cuts && !U->refined[i]) {
            /* the candidate's bound with its planes, only now (most sources never get here):
             * tighter, it may fall below another's */
            U->refined[i] = 1;
            double t = cut_bound(U, i, d, U->ub[i]);
            if (t < U->ub[i]) { U->ub[i] = t; continue; }
        }
        U->ord[i] = 1;
        if (U->ub[i] <= thr && best <= thr) {
            *exact = 0;
            *value = best > U->ub[i] ? best : U->ub[i];
            return 0;
        }
        double v;
        int st = solve_into(U->sol[i], U->C + (size_t)i * n, yt, &v);
        if (st != ST_OPTIMAL) return st ? st : ST_ERROR;
        v += U->base[i];
        if (v > best) { best = v; bi = i; double *t = yb; yb = yt; yt = t; }
    }
    if (bi < 0) return ST_ERROR;
    const double *Pb = U->P + (size_t)bi * 3 * n, *ob = U->o + 3 * (size_t)bi;
    for (int k = 0; k < 3; ++k) x[k] = ob[k] + dot(Pb + (size_t)k * n, yb, n);
    *value = d[0] * x[0] + d[1] * x[1] + d[2] * x[2];
    memcpy(wit, yb, sizeof(double) * n);
    wit[n] = (double)bi;
    *exact = 1;
    return 0;
}

static PyObject *bytes_of(const void *p, size_t size)
{
    return PyByteArray_FromStringAndSize(p ? (const char *)p : "", p ? (Py_ssize_t)size : 0);
}

/* The result of ichm(): a named tuple type (_simplex.IchmResult), read by field name in
 * core/ichm.py; arrays as bytearrays. */
static PyStructSequence_Field ichm_result_fields[] = {
    {"status", "outcome: one of the ICHM_* constants"},
    {"rounds", "ICHM rounds run"},
    {"lp_count", "support queries (LPs) answered"},
    {"max_gap", "largest h(n) - d over the facets, the certified accuracy [m]"},
    {"nv", "vertices"}, {"nf", "triangles"}, {"nq", "directions queried"},
    {"nk", "merged facets"},
    {"volume", "volume of the hull [m^3]"},
    {"V", "(nv, 3) float64 vertices"},
    {"W", "(nv, n + 1) float64 witness of each vertex: [y, source]"},
    {"T", "(nf, 3) int32 outward triangles"},
    {"N", "(nf, 3) int32 triangle opposite each vertex"},
    {"E", "(nf, 4) float64 [normal, offset] of each triangle"},
    {"gap", "(nf,) float64 gap of each triangle"},
    {"Q", "(nq, 3) float64 directions queried"},
    {"Qv", "(nq,) float64 their support values"},
    {"Fn", "(nk, 3) float64 merged facet normals"},
    {"Fo", "(nk,) float64 merged facet offsets"},
    {"TF", "(nf,) int32 merged facet of each triangle"},
    {NULL, NULL},
};
#define ICHM_RESULT_FIELDS 20

static PyStructSequence_Desc ichm_result_desc = {
    "_simplex.IchmResult", "The result of _simplex.ichm (fields by name).", ichm_result_fields,
    ICHM_RESULT_FIELDS,
};

static PyTypeObject *IchmResultType = NULL;

/* A struct sequence of `type` from n new references (stolen, also on failure). */
static PyObject *struct_sequence(PyTypeObject *type, PyObject **items, int n)
{
    PyObject *r = PyStructSequence_New(type);
    int ok = r != NULL;
    for (int k = 0; k < n; ++k) ok = ok && items[k] != NULL;
    if (!ok) {
        for (int k = 0; k < n; ++k) Py_XDECREF(items[k]);
        Py_XDECREF(r);
        return NULL;
    }
    for (int k = 0; k < n; ++k) PyStructSequence_SetItem(r, k, items[k]);
    return r;
}

/* res as an IchmResult (n: the dimension of y, for the witnesses). */
static PyObject *ichm_result(const IchmOutput *res, int n)
{
    const size_t wd = (size_t)n + 1;
    PyObject *items[ICHM_RESULT_FIELDS] = {
        PyLong_FromLong(res->status), PyLong_FromLong(res->rounds), PyLong_FromLong(res->lp_count),
        PyFloat_FromDouble(res->max_gap), PyLong_FromLong(res->nv), PyLong_FromLong(res->nf),
        PyLong_FromLong(res->nq), PyLong_FromLong(res->nk), PyFloat_FromDouble(res->volume),
        bytes_of(res->V, sizeof(double) * 3 * res->nv), bytes_of(res->W, sizeof(double) * wd * res->nv),
        bytes_of(res->T, sizeof(int) * 3 * res->nf), bytes_of(res->N, sizeof(int) * 3 * res->nf),
        bytes_of(res->E, sizeof(double) * 4 * res->nf), bytes_of(res->gap, sizeof(double) * res->nf),
        bytes_of(res->Q, sizeof(double) * 3 * res->nq), bytes_of(res->Qv, sizeof(double) * res->nq),
        bytes_of(res->Fn, sizeof(double) * 3 * res->nk), bytes_of(res->Fo, sizeof(double) * res->nk),
        bytes_of(res->TF, sizeof(int) * res->nf),
    };
    return struct_sequence(IchmResultType, items, ICHM_RESULT_FIELDS);
}

PyDoc_STRVAR(ichm_doc,
"ichm(solvers, P, o, D0, tolerance, flat_tolerance, merge_tolerance, max_rounds, max_lps,\n"
"     time_limit, bound=None, check_mesh=True) -> IchmResult\n\n"
"ICHM (Skuric et al. 2022) on the support of CH(∪_i {P[i] y + o[i] | y in solvers[i]'s set}):\n"
"P (S, 3, n), o (S, 3) float64, D0 (K, 3) unit initial directions (the first 6: +x +y +z -x\n"
"-y -z), time_limit <= 0: none, bound: None or (mid, rad, zc, zg) with max c.y <=\n"
"min(c.mid + |c|.rad, c.zc + |c zg|_1) over every source's set, check_mesh: a final mesh that\n"
"does not bound a convex body once is status ICHM_HULL_FAILURE.  Returns an IchmResult (status,\n"
"rounds, lp_count, max_gap, nv, nf, nq, nk, volume and the arrays V, W, T, N, E, gap, Q, Qv, Fn,\n"
"Fo, TF as bytearrays: see IchmResult's fields).  Releases the GIL.");

/* ichm()'s bound = (mid, rad, zc, zg) into bb[0..3] ((n,), (n,), (n,), (n, n) float64); *nbuf
 * counts the buffers taken (the caller releases them). 0, or -1 with an exception set. */
static int parse_bound(PyObject *obound, int n, Py_buffer bb[4], int *nbuf)
{
    PyObject *bs = PySequence_Fast(obound, "bound must be (mid, rad, zc, zg)");
    if (!bs) return -1;
    int rc = 0;
    if (PySequence_Fast_GET_SIZE(bs) != 4) {
        PyErr_SetString(PyExc_ValueError, "bound must be (mid, rad, zc, zg)");
        rc = -1;
    }
    static const char *names[4] = {"mid", "rad", "zc", "zg"};
    for (int k = 0; k < 4 && rc == 0; ++k) {
        if (get_buffer(PySequence_Fast_GET_ITEM(bs, k), &bb[k], k == 3 ? 2 : 1, 0, 0, names[k])) {
            rc = -1;
            break;
        }
        ++*nbuf;
        if (bb[k].shape[0] != n || (k == 3 && bb[k].shape[1] != n)) {
            PyErr_SetString(PyExc_ValueError, "bound arrays must be (n,), (n,), (n,), (n, n)");
            rc = -1;
        }
    }
    Py_DECREF(bs);
    return rc;
}

static PyObject *py_ichm(PyObject *mod, PyObject *args, PyObject *kwds)
{
    (void)mod;
    static char *kwlist[] = {"solvers", "P", "o", "D0", "tolerance", "flat_tolerance",
                             "merge_tolerance", "max_rounds", "max_lps", "time_limit", "bound",
                             "check_mesh", "cuts", NULL};
    PyObject *osol, *oP, *oo, *oD, *obound = Py_None, *ocuts = Py_None;
    double tol, flat_tol, merge_tol, tlim;
    int max_rounds, check_mesh = 1;
    long max_lps;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOdddild|OpO", kwlist, &osol, &oP, &oo, &oD,
                                     &tol, &flat_tol, &merge_tol, &max_rounds, &max_lps, &tlim,
                                     &obound, &check_mesh, &ocuts))
        return NULL;
    if (!(tol > 0.0) || !isfinite(tol)) {
        PyErr_SetString(PyExc_ValueError, "tolerance must be finite and > 0");
        return NULL;
    }
    PyObject *seq = PySequence_Fast(osol, "solvers must be a sequence of Solver");
    if (!seq) return NULL;
    Py_buffer bP = {0}, bo = {0}, bD = {0}, bb[4] = {{0}}, bc[3] = {{0}};
    int nbuf = 0, have_P = 0, have_o = 0, have_D = 0, ncut = 0;
    PyObject *result = NULL;
    SourceSet U;
    memset(&U, 0, sizeof(U));
    int busy_set = 0;
    const Py_ssize_t S = PySequence_Fast_GET_SIZE(seq);
    if (S < 1 || S > 100000) { PyErr_SetString(PyExc_ValueError, "need 1..100000 solvers"); goto out; }
    if (get_buffer(oP, &bP, 3, 0, 0, "P")) goto out;
    have_P = 1;
    if (get_buffer(oo, &bo, 2, 0, 0, "o")) goto out;
    have_o = 1;
    if (get_buffer(oD, &bD, 2, 0, 0, "D0")) goto out;
    have_D = 1;
    U.sol = (SolverObject **)PyMem_RawMalloc(sizeof(SolverObject *) * S);
    if (!U.sol) { PyErr_NoMemory(); goto out; }
    for (Py_ssize_t i = 0; i < S; ++i) {
        PyObject *s = PySequence_Fast_GET_ITEM(seq, i);
        if (!PyObject_TypeCheck(s, &SolverType)) {
            PyErr_SetString(PyExc_TypeError, "solvers must be Solver objects");
            goto out;
        }
        U.sol[i] = (SolverObject *)s;
        if (!U.sol[i]->feasible) { PyErr_SetString(PyExc_RuntimeError, "the feasible set is empty"); goto out; }
        if (U.sol[i]->busy) {
            PyErr_SetString(PyExc_RuntimeError, "Solver is already in use by another thread");
            goto out;
        }
    }
    const int n = U.sol[0]->n;
    for (Py_ssize_t i = 0; i < S; ++i)
        if (U.sol[i]->n != n) { PyErr_SetString(PyExc_ValueError, "solvers differ in n"); goto out; }
    if (bP.shape[0] != S || bP.shape[1] != 3 || bP.shape[2] != n || bo.shape[0] != S ||
        bo.shape[1] != 3 || bD.shape[1] != 3 || bD.shape[0] < 6 || bD.shape[0] > INT_MAX / 4) {
        PyErr_SetString(PyExc_ValueError, "shapes must be P (S, 3, n), o (S, 3), D0 (K >= 6, 3)");
        goto out;
    }
    if (obound != Py_None) {
        if (parse_bound(obound, n, bb, &nbuf)) goto out;
        U.has_bound = 1;
        U.mid = bb[0].buf; U.rad = bb[1].buf; U.zc = bb[2].buf; U.zg = bb[3].buf;
    }
    if (U.has_bound) {
        U.pre = (double *)PyMem_RawMalloc(sizeof(double) * (size_t)S * (6 + 3 * (size_t)n));
        if (!U.pre) { PyErr_NoMemory(); goto out; }
        const double *Pall = bP.buf;
        for (Py_ssize_t i = 0; i < S; ++i) {
            const double *Pi = Pall + (size_t)i * 3 * n;
            double *pm = U.pre + (size_t)i * (6 + 3 * (size_t)n), *pz = pm + 3, *pg = pm + 6;
            for (int r = 0; r < 3; ++r) {
                pm[r] = dot(Pi + (size_t)r * n, U.mid, n);
                pz[r] = dot(Pi + (size_t)r * n, U.zc, n);
                for (int k = 0; k < n; ++k) {
                    double t = 0.0;
                    for (int j = 0; j < n; ++j) t += Pi[(size_t)r * n + j] * U.zg[(size_t)j * n + k];
                    pg[(size_t)r * n + k] = t;
                }
            }
        }
    }
    if (ocuts != Py_None && U.has_bound) {
        /* cuts = (start (S + 1,) int32, A (K, 3), b (K,)): source i's planes start[i]..start[i+1] */
        PyObject *cs = PySequence_Fast(ocuts, "cuts must be (start, A, b)");
        if (!cs) goto out;
        int ok = PySequence_Fast_GET_SIZE(cs) == 3;
        static const int cnd[3] = {1, 2, 1}, cint[3] = {1, 0, 0};
        static const char *cnames[3] = {"cuts start", "cuts A", "cuts b"};
        for (; ok && ncut < 3; ++ncut)
            if (get_buffer(PySequence_Fast_GET_ITEM(cs, ncut), &bc[ncut], cnd[ncut], 0, cint[ncut],
                           cnames[ncut])) { ok = 0; break; }
        Py_DECREF(cs);
        if (!ok) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "cuts must be (start, A, b)");
            goto out;
        }
        const int *st = bc[0].buf;
        const Py_ssize_t Kc = bc[1].shape[0];
        int good = bc[0].shape[0] == S + 1 && bc[1].shape[1] == 3 && bc[2].shape[0] == Kc &&
                   st[0] == 0 && st[S] == Kc;
        for (Py_ssize_t i = 0; good && i < S; ++i) good = st[i] <= st[i + 1];
        if (!good) {
            PyErr_SetString(PyExc_ValueError, "cuts: start (S + 1,) ascending from 0 to K, A (K, 3), b (K,)");
            goto out;
        }
        U.refined = (unsigned char *)PyMem_RawMalloc((size_t)S);
        U.cbuf = (double *)PyMem_RawMalloc(sizeof(double) * (size_t)n);
        if (!U.refined || !U.cbuf) { PyErr_NoMemory(); goto out; }
        U.has_cuts = 1;
        U.cstart = st;
        U.cA = bc[1].buf;
        U.cb = bc[2].buf;
    }
    U.S = (int)S;
    U.n = n;
    U.P = bP.buf;
    U.o = bo.buf;
    U.C = (double *)PyMem_RawMalloc(sizeof(double) * ((size_t)S * n + 2 * (size_t)S + 2 * (size_t)n));
    U.ord = (int *)PyMem_RawMalloc(sizeof(int) * S);
    if (!U.C || !U.ord) { PyErr_NoMemory(); goto out; }
    U.base = U.C + (size_t)S * n;
    U.ub = U.base + S;
    U.y0 = U.ub + S;
    U.y1 = U.y0 + n;
    for (Py_ssize_t i = 0; i < S; ++i) U.sol[i]->busy = 1;
    busy_set = 1;
    IchmParams prm = {tol, flat_tol, merge_tol, max_rounds, max_lps, tlim, n + 1, check_mesh,
                      source_support, &U};
    IchmOutput res;
    const double *D0 = bD.buf;
    const int K = (int)bD.shape[0];
    Py_BEGIN_ALLOW_THREADS
    ichm_run(&prm, D0, K, &res);
    Py_END_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < S; ++i) U.sol[i]->busy = 0;
    busy_set = 0;
    if (res.status == ICHM_NO_MEMORY) {
        ichm_output_free(&res);
        PyErr_NoMemory();
        goto out;
    }
    result = ichm_result(&res, n);
    ichm_output_free(&res);
out:
    if (busy_set)
        for (Py_ssize_t i = 0; i < S; ++i) U.sol[i]->busy = 0;
    PyMem_RawFree(U.sol);
    PyMem_RawFree(U.C);
    PyMem_RawFree(U.ord);
    PyMem_RawFree(U.pre);
    PyMem_RawFree(U.refined);
    PyMem_RawFree(U.cbuf);
    for (int k = 0; k < ncut; ++k) PyBuffer_Release(&bc[k]);
    for (int k = 0; k < nbuf; ++k) PyBuffer_Release(&bb[k]);
    if (have_P) PyBuffer_Release(&bP);
    if (have_o) PyBuffer_Release(&bo);
    if (have_D) PyBuffer_Release(&bD);
    Py_DECREF(seq);
    return result;
}

PyDoc_STRVAR(hull_mesh_doc,
"hull_mesh(points, flat_tolerance, merge_tolerance) -> HullMeshResult\n\n"
"The closed outward mesh of CH(points) ((K, 3) float64) by ICHM's incremental hull, export and\n"
"safety net (_ichm.c ichm_hull_mesh: the one mesh clean-up).  Returns a HullMeshResult (status,\n"
"nv, nf, nk, volume and the arrays V, src, T, N, Fn, Fo, TF as bytearrays: see its fields).\n"
"Releases the GIL.");

/* The result of hull_mesh(): a named tuple type (_simplex.HullMeshResult), read by field name
 * in core/hull.py; arrays as bytearrays. */
static PyStructSequence_Field hull_mesh_result_fields[] = {
    {"status", "ICHM_CONVERGED (a mesh), ICHM_DEGENERATE (flat) or ICHM_HULL_FAILURE"},
    {"nv", "vertices"}, {"nf", "triangles"}, {"nk", "merged facets"},
    {"volume", "volume of the hull [m^3]"},
    {"V", "(nv, 3) float64 vertices"},
    {"src", "(nv,) float64 index of each vertex in points"},
    {"T", "(nf, 3) int32 outward triangles"},
    {"N", "(nf, 3) int32 triangle opposite each vertex"},
    {"Fn", "(nk, 3) float64 merged facet normals"},
    {"Fo", "(nk,) float64 merged facet offsets"},
    {"TF", "(nf,) int32 merged facet of each triangle"},
    {NULL, NULL},
};
#define HULL_MESH_RESULT_FIELDS 12

static PyStructSequence_Desc hull_mesh_result_desc = {
    "_simplex.HullMeshResult", "The result of _simplex.hull_mesh (fields by name).",
    hull_mesh_result_fields, HULL_MESH_RESULT_FIELDS,
};

static PyTypeObject *HullMeshResultType = NULL;

static PyObject *py_hull_mesh(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *oX;
    double flat_tol, merge_tol;
    if (!PyArg_ParseTuple(args, "Odd", &oX, &flat_tol, &merge_tol)) return NULL;
    Py_buffer bX;
    if (get_buffer(oX, &bX, 2, 0, 0, "points")) return NULL;
    if (bX.shape[1] != 3 || bX.shape[0] > 10000000) {
        PyBuffer_Release(&bX);
        PyErr_SetString(PyExc_ValueError, "points must be (K, 3)");
        return NULL;
    }
    IchmOutput res;
    const int K = (int)bX.shape[0];
    Py_BEGIN_ALLOW_THREADS
    ichm_hull_mesh((const double *)bX.buf, K, flat_tol, merge_tol, &res);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bX);
    if (res.status == ICHM_NO_MEMORY) {
        ichm_output_free(&res);
        return PyErr_NoMemory();
    }
    PyObject *items[HULL_MESH_RESULT_FIELDS] = {
        PyLong_FromLong(res.status), PyLong_FromLong(res.nv), PyLong_FromLong(res.nf),
        PyLong_FromLong(res.nk), PyFloat_FromDouble(res.volume),
        bytes_of(res.V, sizeof(double) * 3 * res.nv), bytes_of(res.W, sizeof(double) * res.nv),
        bytes_of(res.T, sizeof(int) * 3 * res.nf), bytes_of(res.N, sizeof(int) * 3 * res.nf),
        bytes_of(res.Fn, sizeof(double) * 3 * res.nk), bytes_of(res.Fo, sizeof(double) * res.nk),
        bytes_of(res.TF, sizeof(int) * res.nf),
    };
    PyObject *result = struct_sequence(HullMeshResultType, items, HULL_MESH_RESULT_FIELDS);
    ichm_output_free(&res);
    return result;
}

static PyMethodDef module_methods[] = {
    {"ichm", (PyCFunction)(void (*)(void))py_ichm, METH_VARARGS | METH_KEYWORDS, ichm_doc},
    {"hull_mesh", (PyCFunction)py_hull_mesh, METH_VARARGS, hull_mesh_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef simplex_module = {
    PyModuleDef_HEAD_INIT, "_simplex",
    "Dense primal simplex (inequality form, warm-started) for the ICHM support oracle, and ICHM\n"
    "itself on an incremental convex hull (_ichm.c).", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__simplex(void)
{
    if (PyType_Ready(&SolverType) < 0) return NULL;
    PyObject *m = PyModule_Create(&simplex_module);
    if (!m) return NULL;
    Py_INCREF(&SolverType);
    if (PyModule_AddObject(m, "Solver", (PyObject *)&SolverType) < 0) {
        Py_DECREF(&SolverType);
        Py_DECREF(m);
        return NULL;
    }
    PyModule_AddIntConstant(m, "OPTIMAL", ST_OPTIMAL);
    PyModule_AddIntConstant(m, "INFEASIBLE", ST_INFEASIBLE);
    PyModule_AddIntConstant(m, "UNBOUNDED", ST_UNBOUNDED);
    PyModule_AddIntConstant(m, "ITERATION_LIMIT", ST_ITERLIMIT);
    PyModule_AddIntConstant(m, "NUMERICAL", ST_NUMERICAL);
    PyModule_AddIntConstant(m, "ERROR", ST_ERROR);
    /* the ICHM outcome codes (core/ichm.py NativeStatus is checked equal by a test) */
    PyModule_AddIntConstant(m, "ICHM_CONVERGED", ICHM_CONVERGED);
    PyModule_AddIntConstant(m, "ICHM_ROUND_CAP", ICHM_ROUND_CAP);
    PyModule_AddIntConstant(m, "ICHM_LP_CAP", ICHM_LP_CAP);
    PyModule_AddIntConstant(m, "ICHM_TIME_CAP", ICHM_TIME_CAP);
    PyModule_AddIntConstant(m, "ICHM_DEGENERATE", ICHM_DEGENERATE);
    PyModule_AddIntConstant(m, "ICHM_LP_FAILURE", ICHM_LP_FAILURE);
    PyModule_AddIntConstant(m, "ICHM_HULL_FAILURE", ICHM_HULL_FAILURE);
    PyModule_AddIntConstant(m, "ICHM_NO_MEMORY", ICHM_NO_MEMORY);
    PyModule_AddIntConstant(m, "ICHM_UNCERTIFIED", ICHM_UNCERTIFIED);
    IchmResultType = PyStructSequence_NewType(&ichm_result_desc);
    if (!IchmResultType || PyModule_AddObject(m, "IchmResult", (PyObject *)IchmResultType) < 0) {
        Py_XDECREF(IchmResultType);
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(IchmResultType); /* the module's reference was stolen: keep ours for ichm_result */
    HullMeshResultType = PyStructSequence_NewType(&hull_mesh_result_desc);
    if (!HullMeshResultType ||
        PyModule_AddObject(m, "HullMeshResult", (PyObject *)HullMeshResultType) < 0) {
        Py_XDECREF(HullMeshResultType);
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(HullMeshResultType); /* as IchmResultType: ours for py_hull_mesh */
    PyModule_AddObject(m, "FEASIBILITY_TOLERANCE", PyFloat_FromDouble(FEAS_REL));
    if (PyModule_AddFunctions(m, clip_methods) < 0) { /* _clip.c: the exact clipping */
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
