/* The CDR writer of ros/cdr.py in C: plain little-endian CDR (XCDR1), appended to one growing
 * buffer, every primitive aligned to its size relative to the end of the 4-byte encapsulation
 * header (ros/cdr.py's module docstring has the rules). Arrays are read through the buffer
 * protocol (a C-contiguous float64 / int array is used as it is, anything else is converted by
 * numpy.ascontiguousarray first), so writing a polytope's vertices is one memcpy.
 *
 * Also here, because they are the rest of a tick's per-state serialisation cost:
 * - facet_edges_raw(tri, n): the facet-boundary edges of a triangle mesh from the sorted,
 *   paired triangle edges (ros/markers.py ``facet_edges`` does the numpy part around it);
 * - text_pose(points, size): the volume text marker's pose and scale (ros/markers.py);
 * - quaternions(R): Markley's rotation-matrix -> quaternion as scipy computes it (ros/robot_tf.py);
 * - tf_poses(oMi, parent, child, Fp, Fc): the parent_T_child poses of ros/robot_tf.py (products of
 *   4x4 placements and the quaternion, one pass; sums in index order, not numpy's BLAS matmul, so
 *   the last bits may differ from the numpy expression: test/test_ros_robot_tf.py bounds it);
 * - fill(template, stamp offsets, pose offsets, sec, nanosec, poses): a TFMessage template's
 *   stamps and poses written in place (ros/robot_tf.py ``_TfTemplate``).
 * Compiled with -ffp-contract=off: the same floating-point operations as the Python/numpy code
 * they replace, so the same bits.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static PyObject *ascontiguousarray = NULL; /* numpy.ascontiguousarray, imported lazily */

/* ------------------------------------------------------------------------------- buffer */
typedef struct {
    PyObject_HEAD
    char *buf;
    Py_ssize_t len, cap;
} Writer;

static int reserve(Writer *w, Py_ssize_t extra) {
    if (w->len + extra <= w->cap) return 0;
    Py_ssize_t cap = w->cap ? w->cap : 256;
    while (cap < w->len + extra) cap *= 2;
    char *grown = PyMem_Realloc(w->buf, (size_t)cap);
    if (!grown) { PyErr_NoMemory(); return -1; }
    w->buf = grown;
    w->cap = cap;
    return 0;
}

static int align(Writer *w, Py_ssize_t size) {
    Py_ssize_t pad = (size - (w->len - 4) % size) % size;
    if (!pad) return 0;
    if (reserve(w, pad) < 0) return -1;
    memset(w->buf + w->len, 0, (size_t)pad);
    w->len += pad;
    return 0;
}

static int put(Writer *w, const void *data, Py_ssize_t n) {
    if (reserve(w, n) < 0) return -1;
    if (n) memcpy(w->buf + w->len, data, (size_t)n);
    w->len += n;
    return 0;
}

static int put_u32(Writer *w, uint32_t v) {
    if (align(w, 4) < 0) return -1;
    return put(w, &v, 4); /* x86-64 / aarch64: little-endian hosts (checked at import) */
}

static int Writer_init(Writer *w, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "", kwlist)) return -1;
    w->len = 0;
    static const char header[4] = {0, 1, 0, 0}; /* CDR_LE */
    return put(w, header, 4);
}

static void Writer_dealloc(Writer *w) {
    PyMem_Free(w->buf);
    Py_TYPE(w)->tp_free((PyObject *)w);
}

/* ------------------------------------------------------------------------------- arrays */
/* A C-contiguous view of `obj` with one of the formats in `accept` (struct codes); else
 * numpy.ascontiguousarray(obj, dtype=fallback) viewed. `*hold` keeps the converted object. */
static int get_array(PyObject *obj, const char *accept, const char *fallback, Py_buffer *view,
                     PyObject **hold) {
    *hold = NULL;
    if (PyObject_CheckBuffer(obj) &&
        PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) == 0) {
        const char *f = view->format ? view->format : "B";
        if (*f == '<' || *f == '=' || *f == '@') f++;
        if (f[0] && !f[1] && strchr(accept, f[0])) return 0;
        PyBuffer_Release(view);
    }
    PyErr_Clear();
    if (!ascontiguousarray) {
        PyObject *np = PyImport_ImportModule("numpy");
        if (!np) return -1;
        ascontiguousarray = PyObject_GetAttrString(np, "ascontiguousarray");
        Py_DECREF(np);
        if (!ascontiguousarray) return -1;
    }
    PyObject *kw = Py_BuildValue("{s:s}", "dtype", fallback);
    if (!kw) return -1;
    PyObject *a = PyTuple_Pack(1, obj);
    PyObject *arr = a ? PyObject_Call(ascontiguousarray, a, kw) : NULL;
    Py_XDECREF(a);
    Py_DECREF(kw);
    if (!arr) return -1;
    if (PyObject_GetBuffer(arr, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        Py_DECREF(arr);
        return -1;
    }
    *hold = arr;
    return 0;
}

static void release(Py_buffer *view, PyObject *hold) {
    PyBuffer_Release(view);
    Py_XDECREF(hold);
}

static char fmt(Py_buffer *view) {
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') f++;
    return *f;
}

/* float64 elements of `obj` (raw, `n` doubles) appended after 8-alignment when `n` > 0 or
 * `always` */
static int put_f64s(Writer *w, PyObject *obj, Py_ssize_t *count, int always, Py_ssize_t group,
                    int with_count) {
    Py_buffer view;
    PyObject *hold;
    if (get_array(obj, "d", "<f8", &view, &hold) < 0) return -1;
    Py_ssize_t n = view.len / 8;
    int rc = 0;
    if (group > 1 && n % group) {
        PyErr_Format(PyExc_ValueError, "expected a multiple of %zd values, got %zd", group, n);
        rc = -1;
    } else {
        if (count) *count = n;
        if (with_count) rc = put_u32(w, (uint32_t)(n / group));
        if (rc == 0 && (n || always)) {
            rc = align(w, 8);
            if (rc == 0) rc = put(w, view.buf, view.len);
        }
    }
    release(&view, hold);
    return rc;
}

/* ------------------------------------------------------------------------------- methods */
static int as_u32(PyObject *o, uint32_t *out) {
    unsigned long long v = PyLong_AsUnsignedLongLong(o);
    if (v == (unsigned long long)-1 && PyErr_Occurred()) return -1;
    if (v > 0xFFFFFFFFull) {
        PyErr_SetString(PyExc_OverflowError, "value out of range for uint32");
        return -1;
    }
    *out = (uint32_t)v;
    return 0;
}

static PyObject *index_of(PyObject *o) {
    return PyNumber_Index(o);
}

static PyObject *W_u8(Writer *w, PyObject *o) {
    PyObject *i = index_of(o);
    if (!i) return NULL;
    long v = PyLong_AsLong(i);
    Py_DECREF(i);
    if (v == -1 && PyErr_Occurred()) return NULL;
    if (v < 0 || v > 255) {
        PyErr_SetString(PyExc_ValueError, "byte must be in range(0, 256)");
        return NULL;
    }
    uint8_t b = (uint8_t)v;
    if (put(w, &b, 1) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_u32(Writer *w, PyObject *o) {
    PyObject *i = index_of(o);
    if (!i) return NULL;
    uint32_t v;
    int rc = as_u32(i, &v);
    Py_DECREF(i);
    if (rc < 0 || put_u32(w, v) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_i32(Writer *w, PyObject *o) {
    PyObject *i = index_of(o);
    if (!i) return NULL;
    long long v = PyLong_AsLongLong(i);
    Py_DECREF(i);
    if (v == -1 && PyErr_Occurred()) return NULL;
    if (v < INT32_MIN || v > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "value out of range for int32");
        return NULL;
    }
    int32_t x = (int32_t)v;
    if (align(w, 4) < 0 || put(w, &x, 4) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_f64(Writer *w, PyObject *o) {
    double v = PyFloat_AsDouble(o);
    if (v == -1.0 && PyErr_Occurred()) return NULL;
    if (align(w, 8) < 0 || put(w, &v, 8) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_f32s(Writer *w, PyObject *o) {
    Py_buffer view;
    PyObject *hold;
    if (get_array(o, "f", "<f4", &view, &hold) < 0) return NULL;
    int rc = align(w, 4);
    if (rc == 0) rc = put(w, view.buf, view.len);
    release(&view, hold);
    if (rc < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_f64s(Writer *w, PyObject *o) {
    if (put_f64s(w, o, NULL, 1, 1, 0) < 0) return NULL;
    Py_RETURN_NONE;
}

static int put_string(Writer *w, PyObject *o) {
    Py_ssize_t n;
    const char *s = PyUnicode_AsUTF8AndSize(o, &n);
    if (!s) return -1;
    if ((unsigned long long)n + 1 > 0xFFFFFFFFull) {
        PyErr_SetString(PyExc_OverflowError, "string too long for CDR");
        return -1;
    }
    if (put_u32(w, (uint32_t)(n + 1)) < 0 || reserve(w, n + 1) < 0) return -1;
    memcpy(w->buf + w->len, s, (size_t)n);
    w->buf[w->len + n] = 0;
    w->len += n + 1;
    return 0;
}

static PyObject *W_string(Writer *w, PyObject *o) {
    if (put_string(w, o) < 0) return NULL;
    Py_RETURN_NONE;
}

/* builtin_interfaces/Time of ns (clamped at 0): int32 sec, uint32 nanosec */
static int put_time(Writer *w, PyObject *o) {
    PyObject *i = index_of(o);
    if (!i) return -1;
    int overflow = 0;
    long long ns = PyLong_AsLongLongAndOverflow(i, &overflow);
    Py_DECREF(i);
    if (ns == -1 && PyErr_Occurred()) return -1;
    if (overflow < 0) ns = 0;
    if (overflow > 0) {
        PyErr_SetString(PyExc_OverflowError, "stamp out of range for builtin_interfaces/Time");
        return -1;
    }
    if (ns < 0) ns = 0;
    long long sec = ns / 1000000000LL;
    if (sec > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "stamp out of range for builtin_interfaces/Time");
        return -1;
    }
    int32_t fields[2] = {(int32_t)sec, 0};
    uint32_t nanosec = (uint32_t)(ns % 1000000000LL);
    memcpy(&fields[1], &nanosec, 4);
    if (align(w, 4) < 0) return -1;
    return put(w, fields, 8);
}

static PyObject *W_time(Writer *w, PyObject *o) {
    if (put_time(w, o) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_header(Writer *w, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "header(stamp_ns, frame_id)");
        return NULL;
    }
    if (put_time(w, args[0]) < 0 || put_string(w, args[1]) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_u32_seq(Writer *w, PyObject *o) {
    Py_buffer view;
    PyObject *hold;
    if (get_array(o, "IiLlQq", "<u4", &view, &hold) < 0) return NULL;
    Py_ssize_t size = view.itemsize ? view.len / view.itemsize : 0;
    char f = fmt(&view);
    int rc = put_u32(w, (uint32_t)size);
    if (rc == 0 && (f == 'I' || f == 'i')) {
        rc = put(w, view.buf, view.len);
    } else if (rc == 0) { /* 64-bit integers: as numpy's astype("<u4") (low 32 bits) */
        rc = reserve(w, 4 * size);
        if (rc == 0) {
            const uint64_t *src = view.buf;
            uint32_t *dst = (uint32_t *)(w->buf + w->len);
            for (Py_ssize_t k = 0; k < size; k++) {
                uint32_t v = (uint32_t)src[k];
                memcpy(dst + k, &v, 4);
            }
            w->len += 4 * size;
        }
    }
    release(&view, hold);
    if (rc < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_f64_seq(Writer *w, PyObject *o) {
    if (put_f64s(w, o, NULL, 0, 1, 1) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *W_xyz_seq(Writer *w, PyObject *o) {
    if (put_f64s(w, o, NULL, 0, 3, 1) < 0) return NULL;
    Py_RETURN_NONE;
}

/* A pre-encoded block (bytes-like) appended after `alignment` */
static int put_block(Writer *w, PyObject *o, Py_ssize_t alignment) {
    Py_buffer view;
    if (PyObject_GetBuffer(o, &view, PyBUF_SIMPLE) < 0) return -1;
    int rc = align(w, alignment);
    if (rc == 0) rc = put(w, view.buf, view.len);
    PyBuffer_Release(&view);
    return rc;
}

static PyObject *W_block(Writer *w, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 1 || nargs > 2) {
        PyErr_SetString(PyExc_TypeError, "block(data, alignment=4)");
        return NULL;
    }
    Py_ssize_t alignment = 4;
    if (nargs == 2) {
        alignment = PyLong_AsSsize_t(args[1]);
        if (alignment == -1 && PyErr_Occurred()) return NULL;
        if (alignment < 1) {
            PyErr_SetString(PyExc_ValueError, "alignment >= 1");
            return NULL;
        }
    }
    if (put_block(w, args[0], alignment) < 0) return NULL;
    Py_RETURN_NONE;
}

/* sequence<Point> of the rows index[k] of the (N, 3) float64 `points` (numpy's
 * points[index].reshape(-1, 3), copied row by row); IndexError for an index outside [0, N) */
static int put_xyz_rows(Writer *w, PyObject *points, PyObject *index) {
    Py_buffer pv, iv;
    PyObject *phold, *ihold;
    if (get_array(points, "d", "<f8", &pv, &phold) < 0) return -1;
    if (get_array(index, "ql", "<i8", &iv, &ihold) < 0) {
        release(&pv, phold);
        return -1;
    }
    if (iv.itemsize != 8) { /* int64 only ('l' is 4 bytes on a non-LP64 host) */
        release(&iv, ihold);
        release(&pv, phold);
        PyErr_SetString(PyExc_TypeError, "index: expected int64");
        return -1;
    }
    Py_ssize_t rows = pv.len / 24, count = iv.len / 8;
    const int64_t *idx = iv.buf;
    const double *src = pv.buf;
    int rc = 0;
    if (pv.len % 24) {
        PyErr_SetString(PyExc_ValueError, "points: expected (N, 3) float64");
        rc = -1;
    }
    for (Py_ssize_t k = 0; rc == 0 && k < count; k++) {
        if (idx[k] < 0 || idx[k] >= rows) {
            PyErr_Format(PyExc_IndexError, "index %lld out of range for %zd points",
                         (long long)idx[k], rows);
            rc = -1;
        }
    }
    if (rc == 0) rc = put_u32(w, (uint32_t)count);
    if (rc == 0 && count) rc = align(w, 8);
    if (rc == 0) rc = reserve(w, 24 * count);
    if (rc == 0) {
        char *dst = w->buf + w->len;
        for (Py_ssize_t k = 0; k < count; k++) memcpy(dst + 24 * k, src + 3 * idx[k], 24);
        w->len += 24 * count;
    }
    release(&iv, ihold);
    release(&pv, phold);
    return rc;
}

/* marker(stamp_ns, names, pose_scale, color, points, text, index=None): one
 * visualization_msgs/Marker (ros/markers.py ``_write_marker``): the stamp, the pre-encoded
 * frame_id..action block, the 10 float64 of pose and scale (bytes or an array, 8-aligned), the
 * pre-encoded colour..frame_locked block, the points (all of `points`, or its rows `index`),
 * the pre-encoded block from colors to the end */
static PyObject *W_marker(Writer *w, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 6 || nargs > 7) {
        PyErr_SetString(PyExc_TypeError,
                        "marker(stamp_ns, names, pose_scale, color, points, text, index=None)");
        return NULL;
    }
    if (put_time(w, args[0]) < 0 || put_block(w, args[1], 4) < 0) return NULL;
    if (PyBytes_Check(args[2])) {
        if (PyBytes_GET_SIZE(args[2]) != 80) {
            PyErr_SetString(PyExc_ValueError, "pose_scale: expected 80 bytes (10 float64)");
            return NULL;
        }
        if (put_block(w, args[2], 8) < 0) return NULL;
    } else {
        Py_ssize_t n;
        if (put_f64s(w, args[2], &n, 1, 1, 0) < 0) return NULL;
        if (n != 10) {
            PyErr_SetString(PyExc_ValueError, "pose_scale: expected 10 float64");
            return NULL;
        }
    }
    if (put_block(w, args[3], 4) < 0) return NULL;
    int rc = (nargs == 7 && args[6] != Py_None) ? put_xyz_rows(w, args[4], args[6])
                                                : put_f64s(w, args[4], NULL, 0, 3, 1);
    if (rc < 0 || put_block(w, args[5], 4) < 0) return NULL;
    Py_RETURN_NONE;
}

/* polytope(stamp_ns, frame_id, members): one reachable_space_msgs/ReachablePolytope (ros/
 * messages.py ``write_polytope``), its header then the 16 ``members`` (a tuple, in the order
 * of ReachablePolytope.msg): frame (string), kind (uint8), horizon, tolerance (float64),
 * current_position, free_position (3 float64 each), vertices (Point[]), triangles (uint32[]),
 * normals (Vector3[]), offsets (float64[]), volume, max_gap (float64), lp_count (uint32),
 * compute_time (float64), status (uint8), status_message (string): each written as the method
 * of its type writes it, aligned where it lands, so one tuple of members serves the polytope
 * alone and inside a ReachablePolytopeArray (another 8-byte alignment there) */
#define MEMBER(fn, o) do { PyObject *r_ = fn(w, o); if (!r_) return NULL; Py_DECREF(r_); } while (0)
static PyObject *W_polytope(Writer *w, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3 || !PyTuple_Check(args[2]) || PyTuple_GET_SIZE(args[2]) != 16) {
        PyErr_SetString(PyExc_TypeError,
                        "polytope(stamp_ns, frame_id, members): members a 16-tuple");
        return NULL;
    }
    PyObject **m = &PyTuple_GET_ITEM(args[2], 0);
    if (put_time(w, args[0]) < 0 || put_string(w, args[1]) < 0 || put_string(w, m[0]) < 0)
        return NULL;
    MEMBER(W_u8, m[1]);
    MEMBER(W_f64, m[2]);
    MEMBER(W_f64, m[3]);
    MEMBER(W_f64s, m[4]);
    MEMBER(W_f64s, m[5]);
    MEMBER(W_xyz_seq, m[6]);
    MEMBER(W_u32_seq, m[7]);
    MEMBER(W_xyz_seq, m[8]);
    MEMBER(W_f64_seq, m[9]);
    MEMBER(W_f64, m[10]);
    MEMBER(W_f64, m[11]);
    MEMBER(W_u32, m[12]);
    MEMBER(W_f64, m[13]);
    MEMBER(W_u8, m[14]);
    if (put_string(w, m[15]) < 0) return NULL;
    Py_RETURN_NONE;
}
#undef MEMBER

static PyObject *W_tell(Writer *w, PyObject *unused) {
    return PyLong_FromSsize_t(w->len);
}

static PyObject *W_data(Writer *w, PyObject *unused) {
    return PyBytes_FromStringAndSize(w->buf, w->len);
}

static PyMethodDef Writer_methods[] = {
    {"u8", (PyCFunction)W_u8, METH_O, "uint8 / bool / char."},
    {"u32", (PyCFunction)W_u32, METH_O, "uint32."},
    {"i32", (PyCFunction)W_i32, METH_O, "int32."},
    {"f64", (PyCFunction)W_f64, METH_O, "float64."},
    {"f32s", (PyCFunction)W_f32s, METH_O,
     "Consecutive float32 members (e.g. the r, g, b, a of one ColorRGBA)."},
    {"f64s", (PyCFunction)W_f64s, METH_O,
     "Consecutive float64 members (e.g. the x, y, z of one Point)."},
    {"string", (PyCFunction)W_string, METH_O, "string (UTF-8, length with its NUL)."},
    {"time", (PyCFunction)W_time, METH_O,
     "builtin_interfaces/Time (int32 sec, uint32 nanosec) of ns >= 0 (clamped at 0)."},
    {"header", (PyCFunction)(void (*)(void))W_header, METH_FASTCALL,
     "std_msgs/Header(stamp_ns, frame_id)."},
    {"u32_seq", (PyCFunction)W_u32_seq, METH_O, "uint32[] from an integer array."},
    {"f64_seq", (PyCFunction)W_f64_seq, METH_O,
     "float64[] (no alignment for an empty sequence, as Fast CDR)."},
    {"xyz_seq", (PyCFunction)W_xyz_seq, METH_O,
     "A sequence of geometry_msgs/Point or Vector3 from an (N, 3) array."},
    {"block", (PyCFunction)(void (*)(void))W_block, METH_FASTCALL,
     "block(data, alignment=4): pre-encoded members, aligned then appended."},
    {"marker", (PyCFunction)(void (*)(void))W_marker, METH_FASTCALL,
     "marker(stamp_ns, names, pose_scale, color, points, text, index=None): one "
     "visualization_msgs/Marker from its pre-encoded blocks and its points (ros/markers.py)."},
    {"polytope", (PyCFunction)(void (*)(void))W_polytope, METH_FASTCALL,
     "polytope(stamp_ns, frame_id, members): one reachable_space_msgs/ReachablePolytope from "
     "its header and the tuple of its 16 other members (ros/messages.py)."},
    {"tell", (PyCFunction)W_tell, METH_NOARGS,
     "Bytes written so far, the encapsulation header included."},
    {"data", (PyCFunction)W_data, METH_NOARGS, "The message's bytes."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject WriterType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "reachable_space_ros.ros._cdr.CdrWriter",
    .tp_basicsize = sizeof(Writer),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Appends CDR-encoded values to one buffer (ros/cdr.py).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Writer_init,
    .tp_dealloc = (destructor)Writer_dealloc,
    .tp_methods = Writer_methods,
};

/* ------------------------------------------------------------------------------- edges */
typedef struct {
    int64_t key;
    int64_t pos; /* position in the (3F, 2) pair list: stable order among equal keys */
} Edge;

/* e[0..m) (every edge k, its (low, high) = lo[2k], lo[2k+1], low < nverts) ordered by
 * (low, high, k): a counting sort by low (one pass, stable) and, in each low's bucket (its
 * vertex's ~6 edge ends), an insertion sort by high that keeps k's order among equal ones
 * (qsort with the same comparator for a bucket longer than 32: a fan's anchor vertex).  The
 * order of a comparison sort by (key, pos), in O(m) (the 3-pass radix sort of a 10,000-plane
 * clipped polytope's 41,000 edge ends cost ~0.4 ms, this ~0.15 ms). */
static int edge_cmp(const void *a, const void *b) {
    const Edge *x = a, *y = b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    return x->pos < y->pos ? -1 : x->pos > y->pos;
}

static int sort_edges(Edge *e, Py_ssize_t m, const int64_t *lo, Py_ssize_t nverts) {
    Py_ssize_t *start = PyMem_Calloc((size_t)nverts + 1, sizeof(Py_ssize_t));
    if (!start) return -1;
    for (Py_ssize_t k = 0; k < m; k++) start[lo[2 * k] + 1]++;
    for (Py_ssize_t v = 0; v < nverts; v++) start[v + 1] += start[v];
    for (Py_ssize_t k = 0; k < m; k++) {
        Py_ssize_t at = start[lo[2 * k]]++;
        e[at].key = lo[2 * k + 1]; /* high: the order inside a bucket */
        e[at].pos = k;
    }
    Py_ssize_t b0 = 0;
    for (Py_ssize_t v = 0; v < nverts; v++) {
        Py_ssize_t b1 = start[v]; /* the bucket of v: [b0, b1) after the placing pass */
        if (b1 - b0 > 32) {
            qsort(e + b0, (size_t)(b1 - b0), sizeof(Edge), edge_cmp);
        } else {
            for (Py_ssize_t i = b0 + 1; i < b1; i++) {
                Edge cur = e[i];
                Py_ssize_t j = i;
                for (; j > b0 && e[j - 1].key > cur.key; j--) e[j] = e[j - 1];
                e[j] = cur;
            }
        }
        b0 = b1;
    }
    PyMem_Free(start);
    return 0;
}

/* facet_edges_raw(vertices float64 (V,3), triangles int64 (F,3)) -> bytes of int64 (E,2):
 * each triangle's unit normal (d1 x d2 / max(|d1 x d2|, 1e-300), d1 = v1 - v0, d2 = v2 - v0,
 * |n| = sqrt((x^2 + y^2) + z^2) as numpy's norm sums), every undirected triangle edge sorted by
 * (low, high) index (stably), then the edges shared by two triangles whose unit normals' dot
 * product is < 1 - 1e-6 (creases) in that order, then the unshared edges in that order:
 * ros/markers.py facet_edges. */
static PyObject *facet_edges_raw(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "facet_edges_raw(vertices, triangles)");
        return NULL;
    }
    Py_buffer tv, nv;
    PyObject *th, *nh;
    if (get_array(args[1], "lq", "<i8", &tv, &th) < 0) return NULL;
    if (get_array(args[0], "d", "<f8", &nv, &nh) < 0) {
        release(&tv, th);
        return NULL;
    }
    Py_ssize_t nt = tv.len / 24, nverts = nv.len / 24;
    PyObject *out = NULL;
    const int64_t *t = tv.buf;
    const double *vx = nv.buf;
    for (Py_ssize_t k = 0; k < 3 * nt; k++) {
        if (t[k] < 0 || t[k] >= nverts) {
            PyErr_SetString(PyExc_IndexError, "triangle index outside the vertices");
            goto done;
        }
    }
    Py_ssize_t m = 3 * nt;
    double *n = PyMem_Malloc((size_t)(nt ? nt : 1) * 3 * sizeof(double));
    if (!n) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t f = 0; f < nt; f++) {
        const double *a = vx + 3 * t[3 * f], *b = vx + 3 * t[3 * f + 1], *c = vx + 3 * t[3 * f + 2];
        double d1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double d2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double *o = n + 3 * f;
        o[0] = d1[1] * d2[2] - d1[2] * d2[1];
        o[1] = d1[2] * d2[0] - d1[0] * d2[2];
        o[2] = d1[0] * d2[1] - d1[1] * d2[0];
        double norm = sqrt((o[0] * o[0] + o[1] * o[1]) + o[2] * o[2]);
        double den = (norm > 1e-300 || isnan(norm)) ? norm : 1e-300;
        o[0] /= den;
        o[1] /= den;
        o[2] /= den;
    }
    Edge *e = PyMem_Malloc((size_t)(m ? m : 1) * sizeof(Edge));
    int64_t *lo = PyMem_Malloc((size_t)(m ? m : 1) * 2 * sizeof(int64_t));
    unsigned char *paired = PyMem_Calloc((size_t)(m ? m : 1), 1);
    int64_t *res = PyMem_Malloc((size_t)(m ? m : 1) * 2 * sizeof(int64_t));
    if (!e || !lo || !paired || !res) {
        PyErr_NoMemory();
        goto freed;
    }
    static const int corner[6] = {0, 1, 1, 2, 2, 0};
    for (Py_ssize_t k = 0; k < m; k++) {
        int64_t a = t[3 * (k / 3) + corner[2 * (k % 3)]];
        int64_t b = t[3 * (k / 3) + corner[2 * (k % 3) + 1]];
        lo[2 * k] = a < b ? a : b;
        lo[2 * k + 1] = a < b ? b : a;
    }
    if (sort_edges(e, m, lo, nverts) < 0) {
        PyErr_NoMemory();
        goto freed;
    }
    Py_ssize_t count = 0;
    for (Py_ssize_t k = 0; k + 1 < m; k++) {
        if (lo[2 * e[k].pos] != lo[2 * e[k + 1].pos] ||
            lo[2 * e[k].pos + 1] != lo[2 * e[k + 1].pos + 1])
            continue;
        paired[k] = paired[k + 1] = 1;
        const double *p = n + 3 * (e[k].pos / 3), *q = n + 3 * (e[k + 1].pos / 3);
        double dot = p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
        if (dot < 1.0 - 1e-6) {
            res[2 * count] = lo[2 * e[k].pos];
            res[2 * count + 1] = lo[2 * e[k].pos + 1];
            count++;
        }
    }
    for (Py_ssize_t k = 0; k < m; k++) {
        if (paired[k]) continue;
        res[2 * count] = lo[2 * e[k].pos];
        res[2 * count + 1] = lo[2 * e[k].pos + 1];
        count++;
    }
    out = PyBytes_FromStringAndSize((const char *)res, (Py_ssize_t)(count * 2 * sizeof(int64_t)));
freed:
    PyMem_Free(n);
    PyMem_Free(e);
    PyMem_Free(lo);
    PyMem_Free(paired);
    PyMem_Free(res);
done:
    release(&tv, th);
    release(&nv, nh);
    return out;
}

/* ------------------------------------------------------------------------------- text pose */
/* text_pose(points (N, 3) float64, N >= 1, size) -> the 80 bytes of a text marker's pose and
 * scale (ros/markers.py): position (mean x, mean y, max z + 1.5 size), orientation 0 0 0 1,
 * scale size size size. The means as numpy's mean over axis 0 computes them (the first row,
 * then each next row added in order, over N); max z the largest z. */
static PyObject *text_pose(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "text_pose(points, size)");
        return NULL;
    }
    double size = PyFloat_AsDouble(args[1]);
    if (size == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer v;
    PyObject *h;
    if (get_array(args[0], "d", "<f8", &v, &h) < 0) return NULL;
    Py_ssize_t rows = v.len / 24;
    if (v.len % 24 || rows < 1) {
        release(&v, h);
        PyErr_SetString(PyExc_ValueError, "points: expected (N, 3) float64, N >= 1");
        return NULL;
    }
    const double *src = v.buf;
    double sx = src[0], sy = src[1], zmax = src[2];
    for (Py_ssize_t k = 1; k < rows; k++) {
        sx += src[3 * k];
        sy += src[3 * k + 1];
        if (src[3 * k + 2] > zmax) zmax = src[3 * k + 2];
    }
    release(&v, h);
    double out[10] = {sx / (double)rows, sy / (double)rows, zmax + 1.5 * size,
                      0.0, 0.0, 0.0, 1.0, size, size, size};
    return PyBytes_FromStringAndSize((const char *)out, 80);
}

/* ------------------------------------------------------------------------------- quaternions */
/* Markley's method on one row-major 3x3 rotation R -> o = x y z w (scipy's operations) */
static void quaternion_of(const double *R, double *o) {
#define M(i, j) R[3 * (i) + (j)]
    double trace = M(0, 0) + M(1, 1) + M(2, 2);
    int choice = 0;
    double best = M(0, 0), q[4];
    if (M(1, 1) > best) { choice = 1; best = M(1, 1); }
    if (M(2, 2) > best) { choice = 2; best = M(2, 2); }
    if (trace > best) { choice = 3; best = trace; }
    if (choice == 3) {
        q[0] = M(2, 1) - M(1, 2);
        q[1] = M(0, 2) - M(2, 0);
        q[2] = M(1, 0) - M(0, 1);
        q[3] = 1 + trace;
    } else {
        int i = choice, j = (i + 1) % 3, kk = (j + 1) % 3;
        q[3] = M(kk, j) - M(j, kk);
        q[i] = 1 - trace + 2 * M(i, i);
        q[j] = M(j, i) + M(i, j);
        q[kk] = M(kk, i) + M(i, kk);
    }
#undef M
    double norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int c = 0; c < 4; c++) o[c] = q[c] / norm;
}

/* quaternions(R float64 (N,3,3)) -> bytes of float64 (N,4) x y z w: ros/robot_tf.py */
static PyObject *quaternions(PyObject *self, PyObject *arg) {
    Py_buffer v;
    PyObject *h;
    if (get_array(arg, "d", "<f8", &v, &h) < 0) return NULL;
    Py_ssize_t count = v.len / 72;
    PyObject *out = PyBytes_FromStringAndSize(NULL, count * 32);
    if (out) {
        const double *R = v.buf;
        double *o = (double *)PyBytes_AS_STRING(out);
        for (Py_ssize_t k = 0; k < count; k++, R += 9, o += 4) quaternion_of(R, o);
    }
    release(&v, h);
    return out;
}

/* ------------------------------------------------------------------------------- TF poses */
/* T = A B of two row-major 4x4 rigid transforms, rows 0-2 only (the last row is 0 0 0 1) */
static void rigid_product(const double *A, const double *B, double *T) {
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 4; j++) {
            double v = A[4 * i] * B[j] + A[4 * i + 1] * B[4 + j] + A[4 * i + 2] * B[8 + j];
            T[4 * i + j] = j == 3 ? v + A[4 * i + 3] : v;
        }
    }
}

/* tf_poses(oMi float64 (K,4,4), parent int64 (N,), child int64 (N,), Fp float64 (N,4,4),
 *          Fc float64 (N,4,4)) -> bytes of float64 (N,7): for each pair k,
 * Tp = oMi[parent[k]] Fp[k], Tc = oMi[child[k]] Fc[k], and p_T_c = Tp^-1 Tc as translation
 * Rp^T (tc - tp) and the quaternion of Rp^T Rc (ros/robot_tf.py ``RobotTf.poses``) */
static PyObject *tf_poses(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "tf_poses(oMi, parent, child, Fp, Fc)");
        return NULL;
    }
    Py_buffer v[5];
    PyObject *h[5] = {NULL};
    const char *fmt[5] = {"d", "lq", "lq", "d", "d"};
    const char *dtype[5] = {"<f8", "<i8", "<i8", "<f8", "<f8"};
    int got = 0;
    PyObject *out = NULL;
    for (; got < 5; got++) {
        if (get_array(args[got], fmt[got], dtype[got], &v[got], &h[got]) < 0) goto end;
    }
    Py_ssize_t K = v[0].len / 128, n = v[1].len / 8;
    if (v[2].len / 8 != n || v[3].len / 128 != n || v[4].len / 128 != n) {
        PyErr_SetString(PyExc_ValueError, "one parent, child and two placements per pair");
        goto end;
    }
    const double *oMi = v[0].buf, *Fp = v[3].buf, *Fc = v[4].buf;
    const int64_t *parent = v[1].buf, *child = v[2].buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        if (parent[k] < 0 || parent[k] >= K || child[k] < 0 || child[k] >= K) {
            PyErr_SetString(PyExc_ValueError, "joint index outside oMi");
            goto end;
        }
    }
    out = PyBytes_FromStringAndSize(NULL, n * 56);
    if (!out) goto end;
    double *o = (double *)PyBytes_AS_STRING(out);
    for (Py_ssize_t k = 0; k < n; k++, o += 7) {
        double Tp[12], Tc[12], R[9], d[3];
        rigid_product(oMi + 16 * parent[k], Fp + 16 * k, Tp);
        rigid_product(oMi + 16 * child[k], Fc + 16 * k, Tc);
        for (int i = 0; i < 3; i++) d[i] = Tc[4 * i + 3] - Tp[4 * i + 3];
        for (int i = 0; i < 3; i++) {
            /* row i of Rp^T is column i of Rp */
            o[i] = Tp[i] * d[0] + Tp[4 + i] * d[1] + Tp[8 + i] * d[2];
            for (int j = 0; j < 3; j++)
                R[3 * i + j] = Tp[i] * Tc[j] + Tp[4 + i] * Tc[4 + j] + Tp[8 + i] * Tc[8 + j];
        }
        quaternion_of(R, o + 3);
    }
end:
    for (int i = 0; i < got; i++) release(&v[i], h[i]);
    return out;
}

/* ------------------------------------------------------------------------------- TF fill */
/* fill(template bytes, stamp offsets int64 (N,), pose offsets int64 (N,), stamp_ns,
 *      poses float64 (N,7)) -> bytes: the template with each transform's stamp and pose */
static PyObject *fill(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "fill(template, stamps, poses_at, stamp_ns, poses)");
        return NULL;
    }
    Py_buffer tv, sv, pv, qv;
    PyObject *sh = NULL, *ph = NULL, *qh = NULL;
    if (PyObject_GetBuffer(args[0], &tv, PyBUF_SIMPLE) < 0) return NULL;
    PyObject *out = NULL;
    int got = 0;
    if (get_array(args[1], "lq", "<i8", &sv, &sh) < 0) goto end;
    got = 1;
    if (get_array(args[2], "lq", "<i8", &pv, &ph) < 0) goto end;
    got = 2;
    if (get_array(args[4], "d", "<f8", &qv, &qh) < 0) goto end;
    got = 3;
    Py_ssize_t n = sv.len / 8;
    if (pv.len / 8 != n || qv.len / 56 != n) {
        PyErr_SetString(PyExc_ValueError, "one stamp and one pose per transform");
        goto end;
    }
    Writer tmp = {.buf = NULL, .len = 4, .cap = 0};
    if (reserve(&tmp, 8) < 0) goto end;
    tmp.len = 4;
    if (put_time(&tmp, args[3]) < 0) { PyMem_Free(tmp.buf); goto end; }
    char stamp[8];
    memcpy(stamp, tmp.buf + 4, 8);
    PyMem_Free(tmp.buf);
    out = PyBytes_FromStringAndSize(tv.buf, tv.len);
    if (!out) goto end;
    char *b = PyBytes_AS_STRING(out);
    const int64_t *so = sv.buf, *po = pv.buf;
    const char *poses = qv.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        if (so[k] < 0 || so[k] + 8 > tv.len || po[k] < 0 || po[k] + 56 > tv.len) {
            Py_CLEAR(out);
            PyErr_SetString(PyExc_ValueError, "offset outside the template");
            goto end;
        }
        memcpy(b + so[k], stamp, 8);
        memcpy(b + po[k], poses + 56 * k, 56);
    }
end:
    if (got >= 3) release(&qv, qh);
    if (got >= 2) release(&pv, ph);
    if (got >= 1) release(&sv, sh);
    PyBuffer_Release(&tv);
    return out;
}

static PyMethodDef module_methods[] = {
    {"facet_edges_raw", (PyCFunction)(void (*)(void))facet_edges_raw, METH_FASTCALL,
     "facet_edges_raw(vertices, triangles) -> int64 (E, 2) bytes (ros/markers.py)."},
    {"text_pose", (PyCFunction)(void (*)(void))text_pose, METH_FASTCALL,
     "text_pose(points (N, 3), size) -> the 80 bytes of a text marker's pose and scale "
     "(ros/markers.py)."},
    {"quaternions", (PyCFunction)quaternions, METH_O,
     "quaternions(R (N,3,3)) -> float64 (N, 4) bytes, x y z w (ros/robot_tf.py)."},
    {"tf_poses", (PyCFunction)(void (*)(void))tf_poses, METH_FASTCALL,
     "tf_poses(oMi, parent, child, Fp, Fc) -> float64 (N, 7) bytes (ros/robot_tf.py)."},
    {"fill", (PyCFunction)(void (*)(void))fill, METH_FASTCALL,
     "fill(template, stamp_offsets, pose_offsets, stamp_ns, poses) -> bytes (ros/robot_tf.py)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cdr",
    "CDR writing of the node's and the replay's messages (ros/cdr.py, ros/markers.py, "
    "ros/robot_tf.py).", -1, module_methods,
};

PyMODINIT_FUNC PyInit__cdr(void) {
    const uint16_t probe = 1;
    if (*(const uint8_t *)&probe != 1) {
        PyErr_SetString(PyExc_ImportError, "ros/_cdr.c writes little-endian CDR natively: a "
                                           "little-endian host is required");
        return NULL;
    }
    if (PyType_Ready(&WriterType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m) return NULL;
    Py_INCREF(&WriterType);
    if (PyModule_AddObject(m, "CdrWriter", (PyObject *)&WriterType) < 0) {
        Py_DECREF(&WriterType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
