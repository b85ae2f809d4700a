/* _buffer.c -- see _buffer.h. */
#include "_buffer.h"

#include <string.h>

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

int get_buffers(PyObject *const *objs, Py_buffer *views, int n, const int *ndim,
                const int *writable, const int *is_int, const char *const *names)
{
    for (int k = 0; k < n; ++k) {
        if (get_buffer(objs[k], &views[k], ndim[k], writable[k], is_int[k], names[k])) {
            release_buffers(views, k);
            return -1;
        }
    }
    return 0;
}

void release_buffers(Py_buffer *views, int n)
{
    for (int k = 0; k < n; ++k) PyBuffer_Release(&views[k]);
}
