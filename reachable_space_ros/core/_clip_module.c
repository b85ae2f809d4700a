/*
 * _clip_module.c -- the Python module reachable_space_ros.core._clip: the exact clipping of
 * _clip.c (core/clipping.py's native path): clip_cutting, clip_mesh, clip_witnesses.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffer.h"
#include "_clip.h"

/* ---- Python bindings ------------------------------------------------------------------- */

PyDoc_STRVAR(clip_cutting_doc,
"clip_cutting(V, A, b, tol, idx) -> n\n\n"
"Writes into idx (k,) int32 the n indices of the planes A x <= b ((k, 3), (k,)) that some point\n"
"of V (N, 3) violates by more than tol (1 + |b|) (_clip.c).  Releases the GIL.");

static PyObject *py_clip_cutting(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[4];
    double tol;
    if (!PyArg_ParseTuple(args, "OOOdO", &o[0], &o[1], &o[2], &tol, &o[3])) return NULL;
    Py_buffer b[4];
    static const int ndim[4] = {2, 2, 1, 1}, wr[4] = {0, 0, 0, 1}, isint[4] = {0, 0, 0, 1};
    static const char *names[4] = {"V", "A", "b", "idx"};
    PyObject *objs[4] = {o[0], o[1], o[2], o[3]};
    int got = 0;
    for (; got < 4; ++got)
        if (get_buffer(objs[got], &b[got], ndim[got], wr[got], isint[got], names[got])) break;
    PyObject *result = NULL;
    if (got == 4) {
        Py_ssize_t N = b[0].shape[0], k = b[1].shape[0];
        if (b[0].shape[1] != 3 || b[1].shape[1] != 3 || b[2].shape[0] != k ||
            b[3].shape[0] < k) {
            PyErr_SetString(PyExc_ValueError, "clip_cutting: inconsistent shapes");
        } else {
            int n;
            Py_BEGIN_ALLOW_THREADS
            n = clip_cutting(b[0].buf, (int)N, b[1].buf, b[2].buf, (int)k, tol, b[3].buf);
            Py_END_ALLOW_THREADS
            result = PyLong_FromLong(n);
        }
    }
    for (int j = 0; j < got; ++j) PyBuffer_Release(&b[j]);
    return result;
}

PyDoc_STRVAR(clip_mesh_doc,
"clip_mesh(HA, Hb, c, merge_tol, V, T, TF, K) -> (status, nv, nt, nk, volume)\n\n"
"The mesh of {x | HA x <= Hb} ((m, 3) unit rows, (m,)) with c (3,) strictly inside, by the dual\n"
"quickhull (_clip.c).  Fills V (2m, 3) float64, T (6m, 3) int32, TF (6m,) int32 (facet of each\n"
"triangle, an index into K) and K (m,) int32 (the rows that are facets).  status 0 ok, 1 no\n"
"memory, 2 flat, 3 numerical trouble (use qhull).  Releases the GIL.");

static PyObject *py_clip_mesh(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *oA, *ob, *oc, *oV, *oT, *oTF, *oK;
    double merge_tol;
    if (!PyArg_ParseTuple(args, "OOOdOOOO", &oA, &ob, &oc, &merge_tol, &oV, &oT, &oTF, &oK))
        return NULL;
    Py_buffer b[7];
    PyObject *objs[7] = {oA, ob, oc, oV, oT, oTF, oK};
    static const int ndim[7] = {2, 1, 1, 2, 2, 1, 1}, wr[7] = {0, 0, 0, 1, 1, 1, 1},
                     isint[7] = {0, 0, 0, 0, 1, 1, 1};
    static const char *names[7] = {"HA", "Hb", "c", "V", "T", "TF", "K"};
    int got = 0;
    for (; got < 7; ++got)
        if (get_buffer(objs[got], &b[got], ndim[got], wr[got], isint[got], names[got])) break;
    PyObject *result = NULL;
    if (got == 7) {
        Py_ssize_t m = b[0].shape[0];
        if (b[0].shape[1] != 3 || b[1].shape[0] != m || b[2].shape[0] != 3 ||
            b[3].shape[0] < 2 * m || b[3].shape[1] != 3 || b[4].shape[0] < 6 * m ||
            b[4].shape[1] != 3 || b[5].shape[0] < 6 * m || b[6].shape[0] < m || m > 10000000) {
            PyErr_SetString(PyExc_ValueError, "clip_mesh: inconsistent shapes");
        } else {
            int st, nv, nt, nk;
            double vol;
            Py_BEGIN_ALLOW_THREADS
            st = clip_mesh(b[0].buf, b[1].buf, (int)m, b[2].buf, merge_tol, b[3].buf, b[4].buf,
                           b[5].buf, b[6].buf, &nv, &nt, &nk, &vol);
            Py_END_ALLOW_THREADS
            result = Py_BuildValue("iiiid", st, nv, nt, nk, vol);
        }
    }
    for (int k = 0; k < got; ++k) PyBuffer_Release(&b[k]);
    return result;
}

PyDoc_STRVAR(clip_witnesses_doc,
"clip_witnesses(Vh, Wh, Fn, Fo, Th, TFh, X, out) -> None\n\n"
"Fills out (R, w) with the witnesses of the points X (R, 3) of the polytope H (vertices Vh\n"
"(N, 3) with witnesses Wh (N, w), facets Fn (F, 3) / Fo (F,), triangles Th (T, 3) int32 in\n"
"facets TFh (T,) int32) as convex combinations of Wh (_clip.c).  Releases the GIL.");

static PyObject *py_clip_witnesses(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[8];
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7]))
        return NULL;
    Py_buffer b[8];
    static const int ndim[8] = {2, 2, 2, 1, 2, 1, 2, 2}, wr[8] = {0, 0, 0, 0, 0, 0, 0, 1},
                     isint[8] = {0, 0, 0, 0, 1, 1, 0, 0};
    static const char *names[8] = {"Vh", "Wh", "Fn", "Fo", "Th", "TFh", "X", "out"};
    int got = 0;
    for (; got < 8; ++got)
        if (get_buffer(o[got], &b[got], ndim[got], wr[got], isint[got], names[got])) break;
    PyObject *result = NULL;
    if (got == 8) {
        Py_ssize_t N = b[0].shape[0], w = b[1].shape[1], F = b[2].shape[0], T = b[4].shape[0],
                   R = b[6].shape[0];
        if (b[0].shape[1] != 3 || b[1].shape[0] != N || b[2].shape[1] != 3 ||
            b[3].shape[0] != F || b[4].shape[1] != 3 || b[5].shape[0] != T ||
            b[6].shape[1] != 3 || b[7].shape[0] != R || b[7].shape[1] != w || N < 1) {
            PyErr_SetString(PyExc_ValueError, "clip_witnesses: inconsistent shapes");
        } else {
            const int *Th = b[4].buf;
            int bad = 0;
            for (Py_ssize_t i = 0; i < 3 * T; ++i)
                if (Th[i] < 0 || Th[i] >= N) bad = 1;
            if (bad) {
                PyErr_SetString(PyExc_ValueError, "clip_witnesses: triangle index out of range");
            } else {
                Py_BEGIN_ALLOW_THREADS
                clip_witnesses(b[0].buf, b[1].buf, (int)N, (int)w, b[2].buf, b[3].buf, (int)F,
                               Th, b[5].buf, (int)T, b[6].buf, (int)R, b[7].buf);
                Py_END_ALLOW_THREADS
                Py_INCREF(Py_None);
                result = Py_None;
            }
        }
    }
    for (int k = 0; k < got; ++k) PyBuffer_Release(&b[k]);
    return result;
}

static PyMethodDef clip_methods[] = {
    {"clip_cutting", (PyCFunction)py_clip_cutting, METH_VARARGS, clip_cutting_doc},
    {"clip_mesh", (PyCFunction)py_clip_mesh, METH_VARARGS, clip_mesh_doc},
    {"clip_witnesses", (PyCFunction)py_clip_witnesses, METH_VARARGS, clip_witnesses_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef clip_module = {
    PyModuleDef_HEAD_INIT, "_clip",
    "Exact clipping of a convex polytope by half-spaces (_clip.c: dual quickhull, mesh, witnesses).",
    -1, clip_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__clip(void) { return PyModule_Create(&clip_module); }
