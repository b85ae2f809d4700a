/*
 * _terms_module.c -- the Python module reachable_space_ros.core._terms: the linear model's
 * per-state arithmetic of _terms.c (point, constraints), the native path of
 * core/state_terms.py and core/formulation.py.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffer.h"
#include "_terms.h"

PyDoc_STRVAR(point_doc,
"point(H, Jl, v, a, p, dq, horizon, out) -> None\n\n"
"The terms of one point p (3,) in joint coordinates (_terms.c terms_point): H (4, 4) the\n"
"joint's placement (oMi.homogeneous), Jl (6, n) its LOCAL_WORLD_ALIGNED Jacobian, v and a (6,)\n"
"its spatial velocity and acceleration (data.v / data.a vectors), dq (n,).  Writes out\n"
"(9 + 3 n,): x (3), J (3 n, row-major 3 x n), dJdq (3), x_free (3).");

static PyObject *py_point(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[7];
    double horizon;
    if (!PyArg_ParseTuple(args, "OOOOOOdO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &horizon, &o[6]))
        return NULL;
    Py_buffer b[7];
    static const int ndim[7] = {2, 2, 1, 1, 1, 1, 1}, wr[7] = {0, 0, 0, 0, 0, 0, 1},
                     isint[7] = {0, 0, 0, 0, 0, 0, 0};
    static const char *names[7] = {"H", "Jl", "v", "a", "p", "dq", "out"};
    if (get_buffers(o, b, 7, ndim, wr, isint, names) < 0) return NULL;
    Py_ssize_t n = b[5].shape[0];
    if (b[0].shape[0] != 4 || b[0].shape[1] != 4 || b[1].shape[0] != 6 || b[1].shape[1] != n ||
        b[2].shape[0] != 6 || b[3].shape[0] != 6 || b[4].shape[0] != 3 || n < 1 ||
        n > 10000 || b[6].shape[0] != 9 + 3 * n) {
        PyErr_SetString(PyExc_ValueError, "point: inconsistent shapes");
        release_buffers(b, 7);
        return NULL;
    }
    const double *H = b[0].buf;
    const double R[9] = {H[0], H[1], H[2], H[4], H[5], H[6], H[8], H[9], H[10]};
    const double t[3] = {H[3], H[7], H[11]};
    double *out = b[6].buf;
    terms_point((int)n, R, t, b[1].buf, b[2].buf, b[3].buf, b[4].buf, b[5].buf, horizon, out,
                out + 3, out + 3 + 3 * n, out + 6 + 3 * n);
    release_buffers(b, 7);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(constraints_doc,
"constraints(M, tau_d, q, dq, lim, horizon, out) -> flags\n\n"
"The constraints of eq. 7 in y (_terms.c terms_constraints): M (n, n) symmetric, tau_d, q, dq\n"
"(n,), lim (6, n) q_min, q_max, dq_min, dq_max, tau_min, tau_max.  Writes out (2 n + 2 n n +\n"
"2 n,): lower (n), upper (n), G (2 n x n row-major), h (2 n).  flags: 1 box conflict, 2 y = 0\n"
"feasible, 4 h finite.");

static PyObject *py_constraints(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[6];
    double horizon;
    if (!PyArg_ParseTuple(args, "OOOOOdO", &o[0], &o[1], &o[2], &o[3], &o[4], &horizon,
                          &o[5]))
        return NULL;
    Py_buffer b[6];
    static const int ndim[6] = {2, 1, 1, 1, 2, 1}, wr[6] = {0, 0, 0, 0, 0, 1},
                     isint[6] = {0, 0, 0, 0, 0, 0};
    static const char *names[6] = {"M", "tau_d", "q", "dq", "lim", "out"};
    if (get_buffers(o, b, 6, ndim, wr, isint, names) < 0) return NULL;
    Py_ssize_t n = b[1].shape[0];
    if (n < 1 || n > 10000 || b[0].shape[0] != n || b[0].shape[1] != n ||
        b[2].shape[0] != n || b[3].shape[0] != n || b[4].shape[0] != 6 ||
        b[4].shape[1] != n || b[5].shape[0] != 4 * n + 2 * n * n) {
        PyErr_SetString(PyExc_ValueError, "constraints: inconsistent shapes");
        release_buffers(b, 6);
        return NULL;
    }
    double *out = b[5].buf;
    int flags = terms_constraints((int)n, b[0].buf, b[1].buf, b[2].buf, b[3].buf, b[4].buf,
                                  horizon, out, out + n, out + 2 * n, out + 2 * n + 2 * n * n);
    release_buffers(b, 6);
    return PyLong_FromLong(flags);
}

static PyMethodDef methods[] = {
    {"point", py_point, METH_VARARGS, point_doc},
    {"constraints", py_constraints, METH_VARARGS, constraints_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_terms",
    "The linear model's per-state arithmetic in C (core/_terms.c): point terms, constraints.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__terms(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    if (PyModule_AddIntConstant(m, "BOX_CONFLICT", TERMS_BOX_CONFLICT) < 0 ||
        PyModule_AddIntConstant(m, "ZERO_FEASIBLE", TERMS_ZERO_FEASIBLE) < 0 ||
        PyModule_AddIntConstant(m, "H_FINITE", TERMS_H_FINITE) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
