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
 *
 * This file is the algorithm only (interface: _simplex.h); the Python type `Solver` and the C API
 * the other native modules use are in _simplex_module.c.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "_simplex.h"

enum { ROW_UPPER = 0, ROW_LOWER = 1, ROW_DENSE = 2, ROW_VIRTUAL = 3 };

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

/* ------------------------------------------------------------------------------------------ */
/* Small dense helpers                                                                         */
/* ------------------------------------------------------------------------------------------ */

/* out (cols x ld) = transpose of a (rows x cols), both row-major; columns rows..ld-1 of out
 * are left as they are (zero-initialised by the caller). */
void transpose(const double *a, int rows, int cols, int ld, double *out)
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
int state_alloc(State *S, int dim, int nrows, int md)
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

void state_free(State *S)
{
    PyMem_RawFree(S->mem_d);
    PyMem_RawFree(S->mem_i);
    S->mem_d = S->mem_i = NULL;
}

/* Installs an active set (row per slot); the caller then resyncs. */
void state_set_active(const Problem *P, State *S, const int *act)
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
int resync(const Problem *P, State *S)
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
int solve_robust(const Problem *P, State *S, const int *act0, const double *c,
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

double problem_bscale(const Problem *P)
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

long default_max_iter(const Problem *P) { return 20L * (P->md + 2L * P->dim) + 200L; }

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
int phase_one(const Problem *P, int *act_out, double *s_out, long long *pivots,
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
