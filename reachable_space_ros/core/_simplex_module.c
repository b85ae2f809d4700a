/*
 * _simplex_module.c -- the Python module reachable_space_ros.core._simplex: the type `Solver`
 * (one feasible set, many objectives) over the dense bounded simplex of _simplex.c, its status
 * codes, and its C API for the other native modules (_simplex_api.h: core/_ichm_module.c solves
 * the support LPs of the C ICHM on these solvers without the GIL).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "_buffer.h"
#include "_simplex.h"
#include "_simplex_api.h"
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
/* C API for the other native modules (_simplex_api.h)                                         */
/* ------------------------------------------------------------------------------------------ */
static int api_check(PyObject *s, int *n)
{
    if (!PyObject_TypeCheck(s, &SolverType)) {
        PyErr_SetString(PyExc_TypeError, "solvers must be Solver objects");
        return -1;
    }
    SolverObject *so = (SolverObject *)s;
    if (!so->feasible) { PyErr_SetString(PyExc_RuntimeError, "the feasible set is empty"); return -1; }
    if (so->busy) {
        PyErr_SetString(PyExc_RuntimeError, "Solver is already in use by another thread");
        return -1;
    }
    *n = so->n;
    return 0;
}

static void api_set_busy(PyObject *s, int busy) { ((SolverObject *)s)->busy = busy; }

static int api_solve(PyObject *s, const double *c, double *y, double *val)
{
    return solve_into((SolverObject *)s, c, y, val);
}

static const SimplexCApi simplex_capi = {api_check, api_set_busy, api_solve};

static struct PyModuleDef simplex_module = {
    PyModuleDef_HEAD_INIT, "_simplex",
    "Dense primal simplex (inequality form, warm-started): the ICHM support oracle (Solver).", -1,
    NULL, NULL, NULL, NULL, NULL,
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
    PyModule_AddObject(m, "FEASIBILITY_TOLERANCE", PyFloat_FromDouble(FEAS_REL));
    PyObject *capi = PyCapsule_New((void *)&simplex_capi, SIMPLEX_CAPI_NAME, NULL);
    if (!capi || PyModule_AddObject(m, "_C_API", capi) < 0) {
        Py_XDECREF(capi);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
