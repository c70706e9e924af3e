/*
 * The gear model in C: the right-hand side of shimmy_ros/core/physics/model.py and tire.py
 * and the RK4 step of core/physics/integrate.py (gear_rk4_step, sample_profile), with the
 * same operations in the same order, so that a build with -ffp-contract=off gives the same
 * bits as the compiled Python model.
 *
 * Used by the FMU of the plant (fmu_gear.c, core/fmu/build.py) and by the compiled floor of
 * bench/bench_floor.py. The state and coefficient indices (S_*, C_*), N_STATES and
 * FLUSH_BELOW come from layout.h, written from model.State and model.Coef at build time.
 */
#ifndef SHIMMY_GEAR_MODEL_H
#define SHIMMY_GEAR_MODEL_H

#include <math.h>
#include <stdint.h>

#include "layout.h"

static inline void sample_profile(const double *ps, const double *pz, int64_t n, double s,
                                  double *q, double *slope)
{
    if (s < ps[0]) { *q = pz[0]; *slope = 0.0; return; }
    if (s >= ps[n - 1]) { *q = pz[n - 1]; *slope = 0.0; return; }
    int64_t lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        int64_t mid = (lo + hi) >> 1;
        if (ps[mid] <= s) lo = mid; else hi = mid;
    }
    double sl = (pz[hi] - pz[lo]) / (ps[hi] - ps[lo]);
    *slope = sl;
    *q = pz[lo] + sl * (s - ps[lo]);
}

static inline double lateral_force(const double *x, double q, const double *c)
{
    double alpha = x[S_ALPHA];
    double tau = c[C_TAU];
    double load_term = c[C_A_LAT] * tau * x[S_PSI] + x[S_Z_T] - q;          /* eq (10) */
    if (c[C_TIRE_LAW] == 0.0) {                                              /* paper_cubic */
        return c[C_K1] * alpha + c[C_K2] * load_term * alpha
            + c[C_K3] * (alpha * alpha * alpha);
    }
    double fz = c[C_FZ0] + c[C_K_T] * load_term;                             /* magic_formula */
    if (!(fz > 0.0)) fz = 0.0;
    double peak = c[C_MU] * fz;
    double stiffness = c[C_C1] + c[C_C2] * fz;
    if (peak <= 0.0 || stiffness <= 0.0) return 0.0;
    double b = stiffness / (c[C_SHAPE] * peak);
    return peak * sin(c[C_SHAPE] * atan(b * alpha));
}

static inline double torsional_spring(double psi, const double *c)
{
    if (c[C_FREEPLAY] > 0.0) {
        double f = c[C_FREEPLAY], w = c[C_FREEPLAY_W];
        double lo = psi - f, hi = psi + f;
        return c[C_K_PSI] * (psi + 0.5 * (sqrt(lo * lo + w * w) - sqrt(hi * hi + w * w)));
    }
    return c[C_K_PSI] * psi;
}

static inline void rhs(double *dx, const double *x, double v, double q, double q_dot,
                       double m_a, const double *c)
{
    double psi = x[S_PSI], psi_dot = x[S_PSI_DOT], delta = x[S_DELTA];
    double delta_dot = x[S_DELTA_DOT], z_t = x[S_Z_T], z_t_dot = x[S_Z_T_DOT];
    double z_s_dot = x[S_Z_S_DOT], alpha = x[S_ALPHA];
    double tau = c[C_TAU];
    double a_tau = c[C_A_LAT] * tau;
    double cos_tau = c[C_COS_TAU];
    double theta = psi * cos_tau;
    double f_r = lateral_force(x, q, c);
    double f_s = c[C_C_S] * (x[S_Z_S_DOT] - x[S_Z_T_DOT]) + c[C_K_S] * (x[S_Z_S] - x[S_Z_T]);
    double f_v = c[C_K_T] * (q - c[C_A_LAT] * c[C_TAU] * x[S_PSI] - x[S_Z_T]) + f_s;
    double gyro_tilt = c[C_G_TILT] * v * psi_dot;
    double gyro_swivel = c[C_G_SWIVEL] * v * delta_dot;
    double gyro_vert = c[C_G_VERT] * v * z_t_dot;
    dx[S_PSI] = psi_dot;
    dx[S_DELTA] = delta_dot;
    dx[S_Z_T] = z_t_dot;
    dx[S_Z_S] = z_s_dot;
    double spring = torsional_spring(psi, c);
    if (c[C_FRICTION] > 0.0) spring += c[C_FRICTION] * tanh(psi_dot / c[C_FRICTION_W]);
    dx[S_PSI_DOT] = -(c[C_C_PSI] * psi_dot + spring + gyro_vert + gyro_swivel
                      + f_r * (c[C_R] * tau + c[C_E]) - f_v * a_tau - m_a) / c[C_I_Z];
    dx[S_DELTA_DOT] = -(c[C_C_DELTA] * delta_dot + c[C_K_DELTA] * delta - gyro_vert
                        - gyro_tilt - f_v * c[C_E_EFF] * sin(theta)
                        + c[C_L_G] * f_r * cos(theta) * cos_tau) / c[C_I_X];
    dx[S_Z_T_DOT] = -(-f_s + c[C_C_T] * (z_t_dot - q_dot) + c[C_K_T] * (z_t - q)
                      - (gyro_tilt + gyro_swivel) / c[C_B_VERT]
                      + c[C_K_T] * a_tau * psi) / c[C_M_U];
    dx[S_Z_S_DOT] = -f_s / c[C_M_S];
    dx[S_ALPHA] = (v * (psi - alpha) + c[C_A_PATCH] * psi_dot + c[C_L_G] * delta_dot)
        / c[C_SIGMA];
}

static inline void rk4_step(const double *x, double v, double m_a, double s0, double h,
                            const double *c,
                            const double *ps, const double *pz, int64_t np, double *x_next)
{
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], st[N_STATES];
    double q, slope;
    sample_profile(ps, pz, np, s0, &q, &slope);
    rhs(k1, x, v, q, v * slope, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + 0.5 * h * k1[i];
    sample_profile(ps, pz, np, s0 + v * (0.5 * h), &q, &slope);
    rhs(k2, st, v, q, v * slope, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + 0.5 * h * k2[i];
    rhs(k3, st, v, q, v * slope, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + h * k3[i];
    sample_profile(ps, pz, np, s0 + v * h, &q, &slope);
    rhs(k4, st, v, q, v * slope, m_a, c);
    for (int i = 0; i < N_STATES; i++) {
        double xi = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        x_next[i] = fabs(xi) < FLUSH_BELOW ? 0.0 : xi;
    }
}

/* One RK4 step with the runway elevation q and its rate q_dot held over the step (the
 * FMU's inputs), otherwise rk4_step; the flush of FLUSH_BELOW as there. */
static inline void rk4_step_held(const double *x, double v, double m_a, double q,
                                 double q_dot, double h, const double *c, double *x_next)
{
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], st[N_STATES];
    rhs(k1, x, v, q, q_dot, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + 0.5 * h * k1[i];
    rhs(k2, st, v, q, q_dot, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + 0.5 * h * k2[i];
    rhs(k3, st, v, q, q_dot, m_a, c);
    for (int i = 0; i < N_STATES; i++) st[i] = x[i] + h * k3[i];
    rhs(k4, st, v, q, q_dot, m_a, c);
    for (int i = 0; i < N_STATES; i++) {
        double xi = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        x_next[i] = fabs(xi) < FLUSH_BELOW ? 0.0 : xi;
    }
}

#endif  /* SHIMMY_GEAR_MODEL_H */
