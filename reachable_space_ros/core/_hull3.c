/*
 * _hull3.c -- the incremental 3-D convex hull shared by _ichm.c and _clip.c (_hull3.h).
 *
 * A point p is added by the classic beneath-beyond step: the faces visible from p (p beyond
 * their plane by more than eps) are found by a walk from one visible face, their boundary (the
 * horizon) must be one simple cycle, and a fan of new faces (a, b, p) over the horizon edges
 * replaces them.  Near-coplanar neighbours (within eps) are kept: slight non-convexity at
 * rounding level is harmless to both owners (ICHM merges coplanar triangles of its final mesh;
 * the clipping merges the primal vertices of near-coplanar dual triangles).
 */
#include "_hull3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int hull3_grow(void **p, int *cap, int need, size_t size)
{
    if (need <= *cap) return 0;
    int c = *cap ? *cap : 64;
    while (c < need) c *= 2;
    void *q = realloc(*p, (size_t)c * size);
    if (!q) return -1;
    *p = q;
    *cap = c;
    return 0;
}

int hull3_new_face(Hull3 *H, int a, int b, int c)
{
    if (hull3_grow((void **)&H->F, &H->cap_f, H->nf + 1, H->stride)) return -1;
    Hull3Face *f = hull3_face(H, H->nf);
    if (H->proto) memcpy(f, H->proto, H->stride);
    f->v[0] = a; f->v[1] = b; f->v[2] = c;
    f->nb[0] = f->nb[1] = f->nb[2] = -1;
    f->alive = 1;
    f->mark = 0;
    const double *pa = H->V + 3 * (size_t)a, *pb = H->V + 3 * (size_t)b,
                 *pc = H->V + 3 * (size_t)c;
    double u[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    double w[3] = {pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]};
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    double len = sqrt(hull3_dot(n, n));
    if (!(len > H->min_len) || !isfinite(len)) return -2;
    for (int k = 0; k < 3; ++k) f->n[k] = n[k] / len;
    double o0 = hull3_dot(f->n, pa), o1 = hull3_dot(f->n, pb), o2 = hull3_dot(f->n, pc);
    f->off = o0 > o1 ? (o0 > o2 ? o0 : o2) : (o1 > o2 ? o1 : o2);
    return H->nf++;
}

int hull3_tetrahedron(Hull3 *H, const int vid[4])
{
    static const int tet[4][3] = {{0, 1, 2}, {1, 0, 3}, {2, 1, 3}, {0, 2, 3}};
    int f0 = H->nf;
    for (int f = 0; f < 4; ++f) {
        int st = hull3_new_face(H, vid[tet[f][0]], vid[tet[f][1]], vid[tet[f][2]]);
        if (st < 0) return st;
    }
    /* neighbours by matching each directed edge with its reverse */
    for (int f = 0; f < 4; ++f) {
        Hull3Face *F = hull3_face(H, f0 + f);
        for (int k = 0; k < 3; ++k) {
            int a0 = F->v[k], b0 = F->v[(k + 1) % 3];
            for (int g = 0; g < 4; ++g) {
                const Hull3Face *G = hull3_face(H, f0 + g);
                for (int j = 0; j < 3; ++j)
                    if (G->v[j] == b0 && G->v[(j + 1) % 3] == a0) F->nb[k] = f0 + g;
            }
        }
    }
    /* each face has the opposite vertex strictly below it, and all its neighbours */
    for (int f = 0; f < 4; ++f) {
        const Hull3Face *F = hull3_face(H, f0 + f);
        int opp = vid[6 - tet[f][0] - tet[f][1] - tet[f][2]];
        if (!(hull3_dist(F, H->V + 3 * (size_t)opp) < 0.0)) return -2;
        for (int k = 0; k < 3; ++k)
            if (F->nb[k] < 0) return -2;
    }
    return 0;
}

int hull3_add_point(Hull3 *H, int f0, int pi, int *first_new, int *nnew, int *nremoved)
{
    const double *p = H->V + 3 * (size_t)pi;
    unsigned s = ++H->stamp;
    const unsigned VIS = 2 * s, NOT = 2 * s + 1;
    *first_new = H->nf;
    *nnew = *nremoved = 0;
    if (hull3_grow((void **)&H->stack, &H->cap_s, H->nf + 1, sizeof(int))) return -1;
    int top = 0;
    hull3_face(H, f0)->mark = VIS;
    H->stack[top++] = f0;
    /* walk over the visible faces; the stack keeps the list of them */
    for (int r = 0; r < top; ++r) {
        const Hull3Face *f = hull3_face(H, H->stack[r]);
        for (int k = 0; k < 3; ++k) {
            int g = f->nb[k];
            Hull3Face *G = hull3_face(H, g);
            if (G->mark == VIS || G->mark == NOT) continue;
            if (hull3_dist(G, p) > H->eps) {
                G->mark = VIS;
                H->stack[top++] = g;
            } else {
                G->mark = NOT;
            }
        }
    }
    /* horizon edges -> new faces (a, b, p), same orientation as the visible face */
    int first = H->nf, count = 0;
    for (int r = 0; r < top; ++r) {
        int fi = H->stack[r];
        for (int k = 0; k < 3; ++k) {
            int g = hull3_face(H, fi)->nb[k];
            if (hull3_face(H, g)->mark == VIS) continue;
            const Hull3Face *f = hull3_face(H, fi);
            int a = f->v[k], b = f->v[(k + 1) % 3];
            if (H->vstamp[a] == s) return -2; /* a starts two horizon edges: not a simple cycle */
            int nf = hull3_new_face(H, a, b, pi); /* (H->F may move: re-read through indices) */
            if (nf < 0) return nf;
            hull3_face(H, nf)->nb[0] = g;
            Hull3Face *G = hull3_face(H, g);
            for (int j = 0; j < 3; ++j)
                if (G->nb[j] == fi) G->nb[j] = nf;
            H->vstamp[a] = s;
            H->vstart[a] = nf;
            ++count;
        }
    }
    if (count < 3) return -2;
    /* link the fan: face (a, b, p) meets the face starting at b across edge (b, p) */
    for (int i = first; i < first + count; ++i) {
        Hull3Face *F = hull3_face(H, i);
        int b = F->v[1];
        if (H->vstamp[b] != s) return -2;
        int j = H->vstart[b];
        F->nb[1] = j;
        hull3_face(H, j)->nb[2] = i;
    }
    /* one cycle: walking nb[1] from the first new face visits every new face */
    int cur = first, len = 0;
    do {
        cur = hull3_face(H, cur)->nb[1];
        ++len;
    } while (cur != first && len <= count);
    if (len != count) return -2;
    for (int r = 0; r < top; ++r) hull3_face(H, H->stack[r])->alive = 0;
    *first_new = first;
    *nnew = count;
    *nremoved = top;
    return 0;
}
