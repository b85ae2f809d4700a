/*
 * _simplex_api.h -- the C API of the module _simplex for the other native modules: a capsule
 * (_simplex._C_API) with the functions that let core/_ichm_module.c check, lock and solve on a
 * `Solver` made by _simplex (one copy of the simplex; the status codes are _simplex.h's ST_*).
 */
#ifndef RSR_SIMPLEX_API_H
#define RSR_SIMPLEX_API_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_simplex.h"

#define SIMPLEX_MODULE "reachable_space_ros.core._simplex"
#define SIMPLEX_CAPI_NAME SIMPLEX_MODULE "._C_API"

typedef struct {
    /* 0 and *n = its number of variables when s is a Solver with a non-empty set that no other
     * thread uses; else -1 with TypeError / RuntimeError set.  Needs the GIL. */
    int (*check)(PyObject *s, int *n);
    /* Marks s in use (1) or free (0) (Solver methods refuse to run on a busy solver). */
    void (*set_busy)(PyObject *s, int busy);
    /* max c.y over s's set, warm-started: y (n) the argmax and *val = c.y, or NaNs; returns the
     * ST_* status.  Touches no Python object: call it with the GIL released, s marked busy. */
    int (*solve)(PyObject *s, const double *c, double *y, double *val);
} SimplexCApi;

/* The C API, imported from reachable_space_ros.core._simplex (NULL with an exception set).  The
 * module is imported first: PyCapsule_Import (3.11) only imports the top-level package and then
 * reads attributes, and a submodule is an attribute of its package once imported. */
static inline const SimplexCApi *simplex_capi_import(void)
{
    PyObject *mod = PyImport_ImportModule(SIMPLEX_MODULE);
    if (!mod) return NULL;
    Py_DECREF(mod);
    return (const SimplexCApi *)PyCapsule_Import(SIMPLEX_CAPI_NAME, 0);
}

#endif
