/* _terms.c -- see _terms.h. */
#include "_terms.h"

#include <math.h>

static void mat3_vec(const double R[9], const double v[3], double out[3])
{
    for (int i = 0; i < 3; ++i)
        out[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
}

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

void terms_point(int n, const double R[9], const double t[3], const double *Jl,
                 const double v[6], const double a[6], const double p_loc[3], const double *dq,
                 double horizon, double x[3], double *J, double dJdq[3], double x_free[3])
{
    double w[3], al[3], wv[3], acc[3], a0[3], r[3];
    mat3_vec(R, v + 3, w);            /* omega in base axes */
    mat3_vec(R, a + 3, al);           /* alpha in base axes */
    cross(v + 3, v, wv);              /* w x v_lin (local) */
    for (int i = 0; i < 3; ++i) acc[i] = a[i] + wv[i];
    mat3_vec(R, acc, a0);             /* the joint origin's classical acceleration */
    mat3_vec(R, p_loc, r);
    for (int i = 0; i < 3; ++i) x[i] = t[i] + r[i];
    const double *Jv = Jl, *Jw = Jl + 3 * n;
    for (int k = 0; k < n; ++k) {     /* J = Jv - [r]x Jw, column by column: Jv_k - r x Jw_k */
        const double wk[3] = {Jw[k], Jw[n + k], Jw[2 * n + k]};
        double c[3];
        cross(r, wk, c);
        for (int i = 0; i < 3; ++i) J[i * n + k] = Jv[i * n + k] - c[i];
    }
    double axr[3], wxr[3], wwr[3];
    cross(al, r, axr);
    cross(w, r, wxr);
    cross(w, wxr, wwr);
    for (int i = 0; i < 3; ++i) dJdq[i] = a0[i] + axr[i] + wwr[i];
    const double half = 0.5 * horizon * horizon;
    for (int i = 0; i < 3; ++i) {
        double jd = 0.0;
        for (int k = 0; k < n; ++k) jd += J[i * n + k] * dq[k];
        x_free[i] = x[i] + jd * horizon + dJdq[i] * half;
    }
}

int terms_constraints(int n, const double *M, const double *tau_d, const double *q,
                      const double *dq, const double *lim, double horizon, double *lower,
                      double *upper, double *G, double *h)
{
    const double t = horizon, s = 0.5 * t * t, ht = 0.5 * t;
    const double *q_min = lim, *q_max = lim + n, *dq_min = lim + 2 * n, *dq_max = lim + 3 * n,
                 *tau_min = lim + 4 * n, *tau_max = lim + 5 * n;
    int conflict = 0, zero = 1, finite = 1;
    for (int i = 0; i < n; ++i) {
        const double dq_t = dq[i] * t;
        const double lo_p = q_min[i] - q[i] - dq_t, hi_p = q_max[i] - q[i] - dq_t;
        const double lo_v = ht * (dq_min[i] - dq[i]), hi_v = ht * (dq_max[i] - dq[i]);
        lower[i] = lo_p > lo_v ? lo_p : lo_v;   /* finite inputs: np.maximum / np.minimum */
        upper[i] = hi_p < hi_v ? hi_p : hi_v;
        if (lower[i] > upper[i]) conflict = 1;
        if (!(lower[i] <= 0.0 && upper[i] >= 0.0)) zero = 0;
        double ss = 0.0;
        for (int j = 0; j < n; ++j) ss += M[i * n + j] * M[i * n + j];
        const double norm = sqrt(ss);
        for (int j = 0; j < n; ++j) {
            const double g = M[i * n + j] / norm;
            G[i * n + j] = g;
            G[(n + i) * n + j] = -g;
        }
        h[i] = s * (tau_max[i] - tau_d[i]) / norm;
        h[n + i] = -s * (tau_min[i] - tau_d[i]) / norm;
    }
    for (int i = 0; i < 2 * n; ++i) {
        if (!(h[i] >= 0.0)) zero = 0;
        if (!isfinite(h[i])) finite = 0;
    }
    return (conflict ? TERMS_BOX_CONFLICT : 0) | (zero ? TERMS_ZERO_FEASIBLE : 0) |
           (finite ? TERMS_H_FINITE : 0);
}
