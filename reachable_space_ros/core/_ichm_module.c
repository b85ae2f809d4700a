/*
 * _ichm_module.c -- the Python module reachable_space_ros.core._ichm: the C ICHM of _ichm.c
 * (`ichm`, on the union of support sources whose LPs run on _simplex's Solvers through its C API,
 * _simplex_api.h), the hull mesh check (`hull_mesh`), their named result types and the ICHM_*
 * outcome codes of _ichm.h.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "_buffer.h"
#include "_ichm.h"
#include "_simplex_api.h"

/* _simplex's C API, imported by PyInit__ichm. */
static const SimplexCApi *capi = NULL;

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
    PyObject **sol;    /* S Solvers of _simplex (solved through its C API) */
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
        int st = capi->solve(U->sol[i], U->C + (size_t)i * n, yt, &v);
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

/* The result of ichm(): a named tuple type (_ichm.IchmResult), read by field name in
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
    "reachable_space_ros.core._ichm.IchmResult", "The result of _ichm.ichm (fields by name).",
    ichm_result_fields,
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
    int *ns = NULL;
    int busy_set = 0;
    const Py_ssize_t S = PySequence_Fast_GET_SIZE(seq);
    if (S < 1 || S > 100000) { PyErr_SetString(PyExc_ValueError, "need 1..100000 solvers"); goto out; }
    if (get_buffer(oP, &bP, 3, 0, 0, "P")) goto out;
    have_P = 1;
    if (get_buffer(oo, &bo, 2, 0, 0, "o")) goto out;
    have_o = 1;
    if (get_buffer(oD, &bD, 2, 0, 0, "D0")) goto out;
    have_D = 1;
    U.sol = (PyObject **)PyMem_RawMalloc(sizeof(PyObject *) * S);
    ns = (int *)PyMem_RawMalloc(sizeof(int) * S);
    if (!U.sol || !ns) { PyErr_NoMemory(); goto out; }
    for (Py_ssize_t i = 0; i < S; ++i) {
        U.sol[i] = PySequence_Fast_GET_ITEM(seq, i);
        if (capi->check(U.sol[i], &ns[i])) goto out;
    }
    const int n = ns[0];
    for (Py_ssize_t i = 0; i < S; ++i)
        if (ns[i] != n) { PyErr_SetString(PyExc_ValueError, "solvers differ in n"); goto out; }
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
    for (Py_ssize_t i = 0; i < S; ++i) capi->set_busy(U.sol[i], 1);
    busy_set = 1;
    IchmParams prm = {tol, flat_tol, merge_tol, max_rounds, max_lps, tlim, n + 1, check_mesh,
                      source_support, &U};
    IchmOutput res;
    const double *D0 = bD.buf;
    const int K = (int)bD.shape[0];
    Py_BEGIN_ALLOW_THREADS
    ichm_run(&prm, D0, K, &res);
    Py_END_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < S; ++i) capi->set_busy(U.sol[i], 0);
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
        for (Py_ssize_t i = 0; i < S; ++i) capi->set_busy(U.sol[i], 0);
    PyMem_RawFree(U.sol);
    PyMem_RawFree(ns);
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

/* The result of hull_mesh(): a named tuple type (_ichm.HullMeshResult), read by field name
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
    "reachable_space_ros.core._ichm.HullMeshResult", "The result of _ichm.hull_mesh (fields by name).",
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

static struct PyModuleDef ichm_module = {
    PyModuleDef_HEAD_INIT, "_ichm",
    "ICHM on an incremental convex hull (_ichm.c) over _simplex's Solvers, and the hull mesh.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ichm(void)
{
    capi = simplex_capi_import();
    if (!capi) return NULL;
    PyObject *m = PyModule_Create(&ichm_module);
    if (!m) return NULL;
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
    return m;
}
