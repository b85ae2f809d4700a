/*
 * _buffer.h -- argument checking shared by the native modules' Python bindings (_buffer.c is
 * compiled into each native module: setup.py).
 */
#ifndef RSR_BUFFER_H
#define RSR_BUFFER_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

/* A C-contiguous float64 (is_int 0) or int32 (1) buffer of ndim dimensions from obj into view
 * (writable when asked): 0, or -1 with TypeError set (view released). */
int get_buffer(PyObject *obj, Py_buffer *view, int ndim, int writable, int is_int,
               const char *name);

/* The n buffers of objs, view k as get_buffer(objs[k], &views[k], ndim[k], writable[k],
 * is_int[k], names[k]) asks: 0 with all n held, or -1 with the error set and none held. */
int get_buffers(PyObject *const *objs, Py_buffer *views, int n, const int *ndim,
                const int *writable, const int *is_int, const char *const *names);

/* Releases views[0 .. n). */
void release_buffers(Py_buffer *views, int n);

#endif
