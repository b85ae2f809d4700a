/*
 * _outer.h -- the outer bound's geometry in C (core/outer.py, `model: outer`): the arc cover of
 * a point set about a joint axis, the convex hull of a point set (its vertices, or the mesh
 * and merged facets the published polytope needs) by the quickhull of _hull3.c, and support
 * values (the cap of a large hull).  Plain C;
 * the Python module _outer is _outer_module.c.
 */
#ifndef RSR_OUTER_H
#define RSR_OUTER_H

enum { OUTER_OK = 0, OUTER_NO_MEMORY = 1, OUTER_FLAT = 2, OUTER_NUMERICAL = 3 };

/* The cover points of the arcs of the n points S (n, 3) about the unit `axis` over [lo, hi]
 * (core/outer.py _arc_cover): with m >= 1 pieces, per point off the axis its images under
 * Rot(axis, lo), Rot(axis, hi) and, per piece, the mid-angle rotation scaled by 1 / cos(half
 * piece) across the axis; with m = 0 (hi <= lo) its image under Rot(axis, lo) alone.  A point
 * on the axis (|perp|^2 <= 1e-24 (1 + |s|^2)) is mapped once.  Each image is then placed:
 * x = R y + t (R row-major 3 x 3).  Writes out (<= n (m + 2), 3): the points on the axis first
 * (when some move), then each moving point's images in that map order; returns the count. */
int outer_cover(const double *S, int n, const double axis[3], double lo, double hi, int m,
                const double R[9], const double t[3], double *out);

/* The convex hull of the np points P (np, 3), exact up to 1e-11 of the points' half extent
 * (a point that close to the hull is not made a vertex).  Writes the vertices as indices into
 * P, ascending, vidx (<= np); when `mesh`, also the triangles T (<= 2 np, 3; indices into
 * vidx, wound outward), the facet of each triangle TF (<= 2 np; adjacent triangles whose unit
 * normals agree within merge_tol and offsets within merge_tol times the half extent are one
 * facet, numbered by first triangle), the facets' unit outward normals N (<= 2 np, 3: the
 * plane of the facet's largest triangle) and offsets O (<= 2 np: N x <= O holds at the
 * facet's vertices, and at every vertex and point within 1e-11 half extents), and the volume.  Returns OUTER_*: anything but
 * OUTER_OK leaves the caller to qhull (flat: no tetrahedron; numerical trouble). */
int outer_hull(const double *P, int np, int mesh, double merge_tol, int *vidx, int *nv, int *T,
               int *nt, int *TF, double *N, double *O, int *nk, double *volume);

/* The support values b_j = max_i D_j . V_i of the n points V (n, 3) in the k directions D
 * (k, 3) (n >= 1). */
void outer_support(const double *V, int n, const double *D, int k, double *b);

#endif
