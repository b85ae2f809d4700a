/*
 * _simplex.h -- the dense bounded simplex of _simplex.c (plain C, no Python objects): the
 * problem and solver state, the entry points the Python type of _simplex_module.c uses, and
 * the status codes (exported by the module; the other native modules reach a Solver through
 * its C API, _simplex_api.h).
 */
#ifndef RSR_SIMPLEX_H
#define RSR_SIMPLEX_H

#include <math.h>
#include <stddef.h>

/* Status codes: keep equal to reachable_space_ros.core.lp_backends.LpStatus. */
enum {
    ST_OPTIMAL = 0, ST_INFEASIBLE = 1, ST_UNBOUNDED = 2, ST_ITERLIMIT = 3, ST_NUMERICAL = 4,
    ST_ERROR = 5 /* bad input (non-finite objective) */
};

/* Row a.z <= b counts as satisfied when a.z - b <= FEAS_REL * max(1, |b|) (rows are unit norm). */
#define FEAS_REL 1e-9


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

/* Small dense helpers                                                                         */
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
void transpose(const double *a, int rows, int cols, int ld, double *out);

/* State storage for dim variables, nrows rows (3 dim + md), md dense rows: 0, or -1 when out
 * of memory.  state_free releases it. */
int state_alloc(State *S, int dim, int nrows, int md);
void state_free(State *S);
/* Installs an active set (row per slot); the caller then resyncs. */
void state_set_active(const Problem *P, State *S, const int *act);
/* Rebuild the vertex from its active set and check it. ST_OPTIMAL means "state is sound". */
int resync(const Problem *P, State *S);

/* max(1, |finite bounds|, |rhs|): the absolute tolerance scale (Problem.bscale). */
double problem_bscale(const Problem *P);
/* The pivot cap of one warm solve when the caller gives none. */
long default_max_iter(const Problem *P);

/* Finds a vertex of P: its active set into act_out, the phase-1 optimum s* into *s_out.
 * ST_OPTIMAL (non-empty set), ST_INFEASIBLE, another status on failure, -1 out of memory. */
int phase_one(const Problem *P, int *act_out, double *s_out, long long *pivots,
              long long *restarts);

/* Maximises c.z from the current vertex of S (warm), falling back to cold walks from the
 * phase-1 vertex act0; on ST_OPTIMAL S->z is the verified optimum. */
int solve_robust(const Problem *P, State *S, const int *act0, const double *c,
                 long max_iter, long long *pivots, long long *restarts);

#endif
