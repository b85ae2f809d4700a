/*
 * _outer_module.c -- the Python module reachable_space_ros.core._outer: the outer bound's arc
 * cover, convex hull and support values of _outer.c (core/outer.py's native path): outer_cover,
 * outer_hull, outer_support.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffer.h"
#include "_outer.h"

PyDoc_STRVAR(outer_cover_doc,
"outer_cover(S, axis, lo, hi, m, R, t, out) -> n\n\n"
"Writes into out (>= N (m + 2) rows when m > 0, N when m = 0; 3 columns) the n cover points of\n"
"the arcs of S (N, 3) about the unit axis (3,) over [lo, hi] in m pieces, placed by R (3, 3)\n"
"and t (3,) (_outer.c).  Releases the GIL.");

static PyObject *py_outer_cover(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[5];
    double lo, hi;
    int m;
    if (!PyArg_ParseTuple(args, "OOddiOOO", &o[0], &o[1], &lo, &hi, &m, &o[2], &o[3], &o[4]))
        return NULL;
    Py_buffer b[5];
    static const int ndim[5] = {2, 1, 2, 1, 2}, wr[5] = {0, 0, 0, 0, 1},
                     isint[5] = {0, 0, 0, 0, 0};
    static const char *names[5] = {"S", "axis", "R", "t", "out"};
    if (get_buffers(o, b, 5, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t N = b[0].shape[0];
    Py_ssize_t need = m > 0 ? N * ((Py_ssize_t)m + 2) : N;
    if (m < 0 || m > 1000000 || N > 100000000 || b[0].shape[1] != 3 || b[1].shape[0] != 3 ||
        b[2].shape[0] != 3 || b[2].shape[1] != 3 || b[3].shape[0] != 3 ||
        b[4].shape[0] < need || b[4].shape[1] != 3 || need > 0x7fffffff) {
        PyErr_SetString(PyExc_ValueError, "outer_cover: inconsistent shapes");
    } else {
        int n;
        Py_BEGIN_ALLOW_THREADS
        n = outer_cover(b[0].buf, (int)N, b[1].buf, lo, hi, m, b[2].buf, b[3].buf, b[4].buf);
        Py_END_ALLOW_THREADS
        if (n < 0) PyErr_NoMemory();
        else result = PyLong_FromLong(n);
    }
    release_buffers(b, 5);
    return result;
}

PyDoc_STRVAR(outer_hull_doc,
"outer_hull(P, mesh, merge_tol, vidx, T, TF, N, O) -> (status, nv, nt, nk, volume)\n\n"
"The convex hull of P (np, 3) (_outer.c): its vertices as ascending indices into P in vidx\n"
"(>= np,) int32; when mesh, also the outward triangles T (>= 2 np, 3) int32 (indices into\n"
"vidx), their facets TF (>= 2 np,) int32, the facets' unit normals N (>= 2 np, 3) and offsets\n"
"O (>= 2 np,).  status 0 ok, 1 no memory, 2 flat, 3 numerical trouble (use qhull).  Releases\n"
"the GIL.");

static PyObject *py_outer_hull(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[6];
    int mesh;
    double merge_tol;
    if (!PyArg_ParseTuple(args, "OpdOOOOO", &o[0], &mesh, &merge_tol, &o[1], &o[2], &o[3],
                          &o[4], &o[5]))
        return NULL;
    Py_buffer b[6];
    static const int ndim[6] = {2, 1, 2, 1, 2, 1}, wr[6] = {0, 1, 1, 1, 1, 1},
                     isint[6] = {0, 1, 1, 1, 0, 0};
    static const char *names[6] = {"P", "vidx", "T", "TF", "N", "O"};
    if (get_buffers(o, b, 6, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t np = b[0].shape[0], nt = mesh ? 2 * np : 0;
    if (b[0].shape[1] != 3 || np > 100000000 || b[1].shape[0] < np || b[2].shape[0] < nt ||
        b[2].shape[1] != 3 || b[3].shape[0] < nt || b[4].shape[0] < nt || b[4].shape[1] != 3 ||
        b[5].shape[0] < nt) {
        PyErr_SetString(PyExc_ValueError, "outer_hull: inconsistent shapes");
    } else {
        int st, nv, ntri, nk;
        double vol;
        Py_BEGIN_ALLOW_THREADS
        st = outer_hull(b[0].buf, (int)np, mesh, merge_tol, b[1].buf, &nv, b[2].buf, &ntri,
                        b[3].buf, b[4].buf, b[5].buf, &nk, &vol);
        Py_END_ALLOW_THREADS
        result = Py_BuildValue("iiiid", st, nv, ntri, nk, vol);
    }
    release_buffers(b, 6);
    return result;
}

PyDoc_STRVAR(outer_support_doc,
"outer_support(V, D, b) -> None\n\n"
"Writes into b (k,) the support values max_i D_j . V_i of V (n >= 1, 3) in the directions D\n"
"(k, 3) (_outer.c; no BLAS, whose threads cost more than the product on a loaded machine).\n"
"Releases the GIL.");

static PyObject *py_outer_support(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[3];
    if (!PyArg_ParseTuple(args, "OOO", &o[0], &o[1], &o[2])) return NULL;
    Py_buffer b[3];
    static const int ndim[3] = {2, 2, 1}, wr[3] = {0, 0, 1}, isint[3] = {0, 0, 0};
    static const char *names[3] = {"V", "D", "b"};
    if (get_buffers(o, b, 3, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t n = b[0].shape[0], k = b[1].shape[0];
    if (n < 1 || n > 100000000 || k > 100000000 || b[0].shape[1] != 3 ||
        b[1].shape[1] != 3 || b[2].shape[0] != k) {
        PyErr_SetString(PyExc_ValueError, "outer_support: inconsistent shapes");
    } else {
        Py_BEGIN_ALLOW_THREADS
        outer_support(b[0].buf, (int)n, b[1].buf, (int)k, b[2].buf);
        Py_END_ALLOW_THREADS
        Py_INCREF(Py_None);
        result = Py_None;
    }
    release_buffers(b, 3);
    return result;
}

static PyMethodDef outer_methods[] = {
    {"outer_cover", (PyCFunction)py_outer_cover, METH_VARARGS, outer_cover_doc},
    {"outer_hull", (PyCFunction)py_outer_hull, METH_VARARGS, outer_hull_doc},
    {"outer_support", (PyCFunction)py_outer_support, METH_VARARGS, outer_support_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef outer_module = {
    PyModuleDef_HEAD_INIT, "_outer",
    "The outer bound's arc covers and convex hulls (_outer.c, over the quickhull of _hull3.c).",
    -1, outer_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__outer(void) { return PyModule_Create(&outer_module); }
