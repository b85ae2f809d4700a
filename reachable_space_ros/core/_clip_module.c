/*
 * _clip_module.c -- the Python module reachable_space_ros.core._clip: the exact clipping of
 * _clip.c (core/clipping.py's native path): clip_cutting, clip_mesh, clip_dual_hull,
 * clip_mesh_cached, clip_recentre,
 * clip_witnesses.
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
    if (get_buffers(o, b, 4, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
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
    release_buffers(b, 4);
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
    if (get_buffers(objs, b, 7, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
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
    release_buffers(b, 7);
    return result;
}

PyDoc_STRVAR(clip_dual_hull_doc,
"clip_dual_hull(A, b, c, P, Fv, Fnb, Fn, Fo) -> (status, nf, scale)\n\n"
"The dual hull of the planes A x <= b ((k, 3) unit rows, (k,)) about c (3,), kept for\n"
"clip_mesh_cached (_clip.c): fills P (k, 3) float64, Fv, Fnb (2k, 3) int32, Fn (2k, 3) float64,\n"
"Fo (2k,) float64; status 0 ok, 1 no memory, 2 c not inside (unbounded) or k < 4, 3 numerical\n"
"trouble.  Releases the GIL.");

static PyObject *py_clip_dual_hull(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[8];
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7]))
        return NULL;
    Py_buffer b[8];
    static const int ndim[8] = {2, 1, 1, 2, 2, 2, 2, 1}, wr[8] = {0, 0, 0, 1, 1, 1, 1, 1},
                     isint[8] = {0, 0, 0, 0, 1, 1, 0, 0};
    static const char *names[8] = {"A", "b", "c", "P", "Fv", "Fnb", "Fn", "Fo"};
    if (get_buffers(o, b, 8, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t k = b[0].shape[0];
    if (b[0].shape[1] != 3 || b[1].shape[0] != k || b[2].shape[0] != 3 ||
        b[3].shape[0] < k || b[3].shape[1] != 3 || b[4].shape[0] < 2 * k ||
        b[4].shape[1] != 3 || b[5].shape[0] < 2 * k || b[5].shape[1] != 3 ||
        b[6].shape[0] < 2 * k || b[6].shape[1] != 3 || b[7].shape[0] < 2 * k ||
        k > 10000000) {
        PyErr_SetString(PyExc_ValueError, "clip_dual_hull: inconsistent shapes");
    } else {
        int st, nf;
        double scale;
        Py_BEGIN_ALLOW_THREADS
        st = clip_dual_hull(b[0].buf, b[1].buf, (int)k, b[2].buf, b[3].buf, b[4].buf,
                            b[5].buf, b[6].buf, b[7].buf, &nf, &scale);
        Py_END_ALLOW_THREADS
        result = Py_BuildValue("iid", st, nf, scale);
    }
    release_buffers(b, 8);
    return result;
}

PyDoc_STRVAR(clip_mesh_cached_doc,
"clip_mesh_cached(P, Fv, Fnb, Fn, Fo, nf, scale, HA, Hb, c, merge_tol, V, T, TF, K)\n"
"    -> (status, nv, nt, nk, volume)\n\n"
"clip_mesh of the rows HA ((k + nh, 3), Hb): the k planes of a clip_dual_hull (P (k, 3) and its\n"
"nf faces, about the same c), then nh rows inserted into a copy of that hull (_clip.c).  V, T,\n"
"TF, K as clip_mesh for m = k + nh rows.  Releases the GIL.");

static PyObject *py_clip_mesh_cached(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[13];
    int nf;
    double scale, merge_tol;
    if (!PyArg_ParseTuple(args, "OOOOOidOOOdOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &nf,
                          &scale, &o[5], &o[6], &o[7], &merge_tol, &o[8], &o[9], &o[10], &o[11]))
        return NULL;
    Py_buffer b[12];
    static const int ndim[12] = {2, 2, 2, 2, 1, 2, 1, 1, 2, 2, 1, 1},
                     wr[12] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1},
                     isint[12] = {0, 1, 1, 0, 0, 0, 0, 0, 0, 1, 1, 1};
    static const char *names[12] = {"P", "Fv", "Fnb", "Fn", "Fo", "HA", "Hb", "c", "V", "T",
                                    "TF", "K"};
    if (get_buffers(o, b, 12, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t k = b[0].shape[0], m = b[5].shape[0];
    int bad = b[0].shape[1] != 3 || nf < 0 || b[1].shape[0] < nf || b[1].shape[1] != 3 ||
              b[2].shape[0] < nf || b[2].shape[1] != 3 || b[3].shape[0] < nf ||
              b[3].shape[1] != 3 || b[4].shape[0] < nf || m < k || b[5].shape[1] != 3 ||
              b[6].shape[0] != m || b[7].shape[0] != 3 || b[8].shape[0] < 2 * m ||
              b[8].shape[1] != 3 || b[9].shape[0] < 6 * m || b[9].shape[1] != 3 ||
              b[10].shape[0] < 6 * m || b[11].shape[0] < m || m > 10000000;
    if (!bad) { /* the faces must index the kept points and faces */
        const int *Fv = b[1].buf, *Fnb = b[2].buf;
        for (Py_ssize_t i = 0; i < 3 * (Py_ssize_t)nf && !bad; ++i)
            bad = Fv[i] < 0 || Fv[i] >= k || Fnb[i] < 0 || Fnb[i] >= nf;
    }
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "clip_mesh_cached: inconsistent shapes");
    } else {
        int st, nv, nt, nk;
        double vol;
        Py_BEGIN_ALLOW_THREADS
        st = clip_mesh_cached(b[0].buf, (int)k, b[1].buf, b[2].buf, b[3].buf, b[4].buf, nf,
                              scale, b[5].buf, b[6].buf, (int)(m - k), b[7].buf, merge_tol,
                              b[8].buf, b[9].buf, b[10].buf, b[11].buf, &nv, &nt, &nk, &vol);
        Py_END_ALLOW_THREADS
        result = Py_BuildValue("iiiid", st, nv, nt, nk, vol);
    }
    release_buffers(b, 12);
    return result;
}

PyDoc_STRVAR(clip_recentre_doc,
"clip_recentre(A, b, c, Fv, P, Fn, Fo) -> (status, scale)\n\n"
"The kept dual hull of the planes A x <= b ((k, 3), (k,)) with faces Fv (nf, 3) int32 about\n"
"another centre c (3,) (_clip.c): fills P (k, 3), Fn (nf, 3), Fo (nf,) float64; status 0 ok,\n"
"2 c not strictly inside, 3 a face without area.  Releases the GIL.");

static PyObject *py_clip_recentre(PyObject *mod, PyObject *args)
{
    (void)mod;
    PyObject *o[7];
    if (!PyArg_ParseTuple(args, "OOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6]))
        return NULL;
    Py_buffer b[7];
    static const int ndim[7] = {2, 1, 1, 2, 2, 2, 1}, wr[7] = {0, 0, 0, 0, 1, 1, 1},
                     isint[7] = {0, 0, 0, 1, 0, 0, 0};
    static const char *names[7] = {"A", "b", "c", "Fv", "P", "Fn", "Fo"};
    if (get_buffers(o, b, 7, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
    Py_ssize_t k = b[0].shape[0], nf = b[3].shape[0];
    int bad = b[0].shape[1] != 3 || b[1].shape[0] != k || b[2].shape[0] != 3 ||
              b[3].shape[1] != 3 || b[4].shape[0] != k || b[4].shape[1] != 3 ||
              b[5].shape[0] != nf || b[5].shape[1] != 3 || b[6].shape[0] != nf ||
              k > 10000000 || nf > 20000000;
    if (!bad) { /* the faces must index the points */
        const int *Fv = b[3].buf;
        for (Py_ssize_t i = 0; i < 3 * nf && !bad; ++i) bad = Fv[i] < 0 || Fv[i] >= k;
    }
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "clip_recentre: inconsistent shapes");
    } else {
        int st;
        double scale;
        Py_BEGIN_ALLOW_THREADS
        st = clip_recentre(b[0].buf, b[1].buf, (int)k, b[2].buf, b[3].buf, (int)nf, b[4].buf,
                           b[5].buf, b[6].buf, &scale);
        Py_END_ALLOW_THREADS
        result = Py_BuildValue("id", st, scale);
    }
    release_buffers(b, 7);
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
    if (get_buffers(o, b, 8, ndim, wr, isint, names) < 0) return NULL;
    PyObject *result = NULL;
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
    release_buffers(b, 8);
    return result;
}

static PyMethodDef clip_methods[] = {
    {"clip_cutting", (PyCFunction)py_clip_cutting, METH_VARARGS, clip_cutting_doc},
    {"clip_mesh", (PyCFunction)py_clip_mesh, METH_VARARGS, clip_mesh_doc},
    {"clip_dual_hull", (PyCFunction)py_clip_dual_hull, METH_VARARGS, clip_dual_hull_doc},
    {"clip_mesh_cached", (PyCFunction)py_clip_mesh_cached, METH_VARARGS, clip_mesh_cached_doc},
    {"clip_recentre", (PyCFunction)py_clip_recentre, METH_VARARGS, clip_recentre_doc},
    {"clip_witnesses", (PyCFunction)py_clip_witnesses, METH_VARARGS, clip_witnesses_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef clip_module = {
    PyModuleDef_HEAD_INIT, "_clip",
    "Exact clipping of a convex polytope by half-spaces (_clip.c: dual quickhull, mesh, witnesses).",
    -1, clip_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__clip(void) { return PyModule_Create(&clip_module); }
