/*
 * _clip.h -- exact clipping of a convex polytope by half-spaces (core/clipping.py) in C: the
 * dual convex hull (quickhull) whose triangles are the clipped polytope's vertices, its mesh,
 * and the vertex witnesses as convex combinations of the unclipped polytope's (plain C; the
 * Python module _clip is _clip_module.c).
 */
#ifndef RSR_CLIP_H
#define RSR_CLIP_H

enum { CLIP_OK = 0, CLIP_NO_MEMORY = 1, CLIP_FLAT = 2, CLIP_NUMERICAL = 3 };

/* The polytope {x | HA x <= Hb} (m unit rows) with c strictly inside it (slack_i = Hb_i -
 * HA_i.c > 0): by polar duality about c its vertices are the triangles of the convex hull of
 * the points HA_i / slack_i.  Writes the vertices V (<= 2m, 3), triangles T (<= 6m, 3, outward),
 * the row of each triangle's facet TF (<= 6m) as an index into K, and the rows in use K (<= m,
 * ascending).  merge_tol: vertices closer than this are one.  Returns CLIP_* (the caller falls
 * back to the qhull path on anything but CLIP_OK). */
int clip_mesh(const double *HA, const double *Hb, int m, const double c[3], double merge_tol,
              double *V, int *T, int *TF, int *K, int *nv, int *nt, int *nk, double *volume);

/* The dual hull of the k planes A x <= b (unit rows) about c (strictly inside every one), kept
 * for clip_mesh_cached: the dual points P (k, 3) and the live faces (<= 2k): vertex indices
 * Fv (nf, 3) into P, neighbours Fnb (nf, 3) (Fnb[3f + j]: across edge v[j] -> v[j+1]), unit
 * normals Fn (nf, 3) and offsets Fo (nf,); *scale the largest |coordinate| of P.  CLIP_FLAT
 * when c is not strictly inside the dual hull (the planes leave the region around c
 * unbounded: nothing to keep) or k < 4. */
int clip_dual_hull(const double *A, const double *b, int k, const double c[3], double *P,
                   int *Fv, int *Fnb, double *Fn, double *Fo, int *nf, double *scale);

/* clip_mesh of the rows HA (k + nh, 3) / Hb: the k planes of a clip_dual_hull (P, Fv, Fnb, Fn,
 * Fo, nf, scale, about the same c), then nh rows more (the polytope H), whose dual points are
 * inserted into a copy of the kept hull, each at the face a walk finds it most beyond (no
 * outside sets: the planes' points are already in).  Same outputs and statuses as clip_mesh,
 * rows numbered as in HA. */
int clip_mesh_cached(const double *P, int k, const int *Fv, const int *Fnb, const double *Fn,
                     const double *Fo, int nf, double scale, const double *HA,
                     const double *Hb, int nh, const double c[3], double merge_tol, double *V,
                     int *T, int *TF, int *K, int *nv, int *nt, int *nk, double *volume);

/* The kept dual hull of clip_dual_hull moved to another centre c (strictly inside every plane),
 * its faces Fv (nf, 3) unchanged (core/clipping.py recentred): the dual points P (k, 3) about c,
 * the faces' unit normals Fn (nf, 3) and offsets Fo (nf,) (the max of n.p over the face's
 * three points), *scale.  CLIP_FLAT when c is not strictly inside a plane or an offset is not
 * > 1e-11 scale (c not strictly inside the dual hull), CLIP_NUMERICAL when a face has |cross|
 * <= 1e-20 scale^2 (no area) or a number is not finite. */
int clip_recentre(const double *A, const double *b, int k, const double c[3], const int *Fv,
                  int nf, double *P, double *Fn, double *Fo, double *scale);

/* Witnesses (R, w) of the points X (R, 3) of the convex polytope H with vertices Vh (N, 3),
 * vertex witnesses Wh (N, w), facets Fn (F, 3) / Fo (F,) and triangles Th (T, 3) lying in the
 * facets TFh (T,): each X[i] as the same convex combination of Vh as its witness is of Wh
 * (core/clipping.py _witnesses). */
void clip_witnesses(const double *Vh, const double *Wh, int N, int w, const double *Fn,
                    const double *Fo, int F, const int *Th, const int *TFh, int T,
                    const double *X, int R, double *out);

/* Writes into idx the n (returned) indices of the planes A x <= b (k unit rows) that some point
 * of V (N, 3) violates by more than tol (1 + |b_i|): the planes that cut CH(V). */
int clip_cutting(const double *V, int N, const double *A, const double *b, int k, double tol,
                 int *idx);

#endif
