/*
 * _terms.h -- the linear model's per-state arithmetic in C (the native path of
 * core/state_terms.py StateEvaluator.points for one point and of core/formulation.py
 * build_constraints): the point terms of eq. 5-6 from Pinocchio's joint quantities, and the
 * constraints of eq. 7 in the displacement variable y.  The same formulas as the numpy code,
 * written out once per entry (sums in index order, no fused multiply-add: -std=c99 implies
 * -ffp-contract=off), so the two paths agree to rounding (numpy's small products run on
 * OpenBLAS's CPU-dispatched kernels).  Plain C; the Python module _terms is _terms_module.c.
 */
#ifndef RSR_TERMS_H
#define RSR_TERMS_H

/* Flags returned by terms_constraints. */
enum { TERMS_BOX_CONFLICT = 1,  /* lower > upper for some joint (an empty P_x) */
       TERMS_ZERO_FEASIBLE = 2, /* lower <= 0 <= upper and h >= 0: y = 0 is feasible */
       TERMS_H_FINITE = 4 };    /* every h is finite */

/* One point p_loc (3, joint coordinates) of a joint placed at (R row-major 3 x 3, t) in the
 * base frame, with the joint's LOCAL_WORLD_ALIGNED Jacobian Jl (6 x n row-major: linear rows
 * then angular), its spatial velocity v and acceleration a with ddq = 0 (6 each, local axes:
 * linear then angular, Pinocchio's data.v / data.a): r = R p_loc, x = t + r,
 * J = Jv - [r]x Jw (3 x n), dJdq = a_o + alpha x r + omega x (omega x r) with omega = R w,
 * alpha = R a_ang and a_o = R (a_lin + w x v_lin) (the classical acceleration of the joint's
 * origin), and x_free = x + (J dq) t_h + dJdq t_h^2/2 (eq. 6 without its torque term). */
void terms_point(int n, const double R[9], const double t[3], const double *Jl,
                 const double v[6], const double a[6], const double p_loc[3], const double *dq,
                 double horizon, double x[3], double *J, double dJdq[3], double x_free[3]);

/* The constraints of eq. 7 in y at one state (core/formulation.py build_constraints): with
 * s = t^2/2, lower = max(q_min - q - dq t, (t/2)(dq_min - dq)), upper = min(q_max - q - dq t,
 * (t/2)(dq_max - dq)); G (2n x n) = [M / |M_i|; -M / |M_i|] and h (2n) =
 * [s (tau_max - tau_d) / |M_i|; -s (tau_min - tau_d) / |M_i|].  lim (6 x n): q_min, q_max,
 * dq_min, dq_max, tau_min, tau_max.  Returns TERMS_* flags. */
int terms_constraints(int n, const double *M, const double *tau_d, const double *q,
                      const double *dq, const double *lim, double horizon, double *lower,
                      double *upper, double *G, double *h);

#endif
