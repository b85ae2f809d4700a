/*
 * _hull3.h -- the incremental 3-D convex hull shared by ICHM (_ichm.c: the inner hull of the
 * support points), the exact clipping (_clip.c: the dual hull of the cutting planes) and the
 * outer bound (_outer.c: the hull of the swept points, by hull3_quickhull): a
 * closed triangle mesh with neighbour links, its initial tetrahedron and the beneath-beyond
 * step that adds one point.  Plain C, no Python.
 *
 * Each owner keeps its faces in one array of its own `stride`-byte items whose first member is
 * a Hull3Face (the owner's data follows it: ICHM's gaps, the clipping's outside sets).
 */
#ifndef RSR_HULL3_H
#define RSR_HULL3_H

#include <stddef.h>

typedef struct {
    int v[3];
    int nb[3];     /* nb[k]: the face across edge v[k] -> v[k+1] */
    double n[3];   /* unit outward normal */
    double off;    /* offset: the max of n.v over the three vertices (each satisfies n.x <= off) */
    int alive;
    unsigned mark; /* 2 s: visible from the point being added at stamp s, 2 s + 1: not */
} Hull3Face;

typedef struct {
    const double *V;   /* the points, 3 doubles each (the owner may move them between calls) */
    char *F;           /* the faces: nf items of `stride` bytes, each starting with a Hull3Face */
    size_t stride;
    const void *proto; /* stride bytes copied into every new face before its Hull3Face is set
                          (the owner's initial data), or NULL */
    int nf, cap_f;
    unsigned *vstamp;  /* per point (the owner sizes it and zeroes new entries): horizon stamp */
    int *vstart;       /* per point: the new face whose horizon edge starts there */
    int *stack, cap_s; /* after hull3_add_point: the faces it removed, stack[0 .. *nremoved) */
    unsigned stamp;
    double eps;        /* a face is visible from p when p lies more than eps beyond its plane */
    double min_len;    /* a new face needs |(b - a) x (c - a)| > min_len (else: no area) */
} Hull3;

static inline Hull3Face *hull3_face(const Hull3 *H, int i)
{
    return (Hull3Face *)(void *)(H->F + (size_t)i * H->stride);
}

static inline double hull3_dot(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* Signed distance of point p beyond face f's plane. */
static inline double hull3_dist(const Hull3Face *f, const double *p)
{
    return hull3_dot(f->n, p) - f->off;
}

/* Amortised growth of the array *p (capacity *cap items of `size` bytes) to hold at least
 * `need` items: 0, -1 no memory (*p unchanged).  ICHM's arrays use it too. */
int hull3_grow(void **p, int *cap, int need, size_t size);

/* New face (a, b, c) (outward when (b - a) x (c - a) points out): its index, -1 no memory,
 * -2 no area (|cross| <= min_len or not finite). */
int hull3_new_face(Hull3 *H, int a, int b, int c);

/* The tetrahedron of the points vid[0..3], with (vid[0], vid[1], vid[2]) facing away from
 * vid[3]: four linked faces.  0, -1 no memory, -2 numerical trouble (a face without area, or a
 * vertex not strictly below the face opposite it). */
int hull3_tetrahedron(Hull3 *H, const int vid[4]);

/* The rest of an initial tetrahedron from the pair (i0, i1) of the np points P: the point
 * farthest from their line, then the one farthest from the plane of the three, ordered so that
 * (vid[0], vid[1], vid[2]) faces away from vid[3] (as hull3_tetrahedron takes them).
 * HULL3_OK, or HULL3_FLAT when either distance is not more than thick. */
int hull3_seed(const double *P, int np, int i0, int i1, double thick, int vid[4]);

/* Beneath-beyond: adds point pi seen from the live face f0.  The faces visible from it (more
 * than eps beyond), found by a walk from f0, are removed (alive 0, listed in stack[0 ..
 * *nremoved)) and replaced by a fan (a, b, pi) over their horizon, the new faces being
 * [*first_new, *first_new + *nnew).  0 ok, -1 no memory, -2 numerical trouble (the horizon is
 * not one simple cycle or a new face has no area). */
int hull3_add_point(Hull3 *H, int f0, int pi, int *first_new, int *nnew, int *nremoved);

/* ---- Quickhull of a point set (Barber et al. 1996), over the step above ------------------
 * Every point waits in the outside set of one face it lies more than eps_add beyond; the
 * farthest point of a face's set is added (hull3_add_point) and the points of the removed
 * faces move to the new faces they lie farthest beyond, or are dropped (inside, or within
 * eps_add of the hull: every input point ends within eps_add of it).  core/_outer.c (the outer
 * bound's hulls) and _clip.c (the dual hull of the planes) use it. */
typedef struct {
    Hull3Face h;   /* the mesh part */
    int head;      /* first point of the outside set (-1: none) */
    int far;       /* its farthest point */
    double fard;
} Hull3QFace;

typedef struct {
    Hull3 c;          /* the hull over the points, its faces Hull3QFace items */
    int np;
    int *next;        /* per point: the next one in its outside set */
    double eps_add;   /* a point joins an outside set only this far beyond (>> c.eps) */
} Hull3Qh;

enum { HULL3_OK = 0, HULL3_NO_MEMORY = -1, HULL3_NUMERICAL = -2, HULL3_FLAT = -3 };

static inline Hull3QFace *hull3_qface(const Hull3Qh *Q, int i)
{
    return (Hull3QFace *)(void *)hull3_face(&Q->c, i);
}

/* The hull of the np points P (3 doubles each, kept by the caller) into Q, with the
 * visibility threshold eps, the outside-set threshold eps_add and the least |cross| of a new
 * face min_len (all absolute; _clip.c's dual hull takes 1e-13, 1e-11 and 1e-20 times the
 * largest |coordinate|, squared for min_len): HULL3_OK,
 * HULL3_FLAT (no tetrahedron more than 1e3 eps thick), HULL3_NUMERICAL (a horizon that is not
 * one simple cycle, a face without area) or HULL3_NO_MEMORY.  The live faces (alive 1) are the
 * hull, outward, linked.  Free Q with hull3_quickhull_free, whatever the status. */
int hull3_quickhull(Hull3Qh *Q, const double *P, int np, double eps, double eps_add,
                    double min_len);

void hull3_quickhull_free(Hull3Qh *Q);

#endif
