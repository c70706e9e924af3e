/*
 * The compiled floor of the gear model: a C transcription of the RK4 step of
 * shimmy_ros/core/physics/integrate.py (gear_rk4_step, sample_profile, _status, the loop
 * of _integrate) and of the right-hand side of core/physics/model.py and tire.py, with the
 * same operations in the same order, so that its results are the same bits.
 *
 * It is a measuring stick for bench/bench_floor.py, not part of the package: the model
 * itself is the package's shimmy_ros/core/fmu/c/gear_model.h (the FMU's too); the bench
 * writes layout.h (the state and coefficient indices, taken from model.State and
 * model.Coef, and the flush threshold), compiles this file with gcc -O3 -ffp-contract=off
 * and calls gear_integrate through ctypes.
 */
#include <math.h>
#include <stdint.h>

#include "gear_model.h"

/* n steps from x (updated in place) at distance *s, speeds[k] and the external strut-axis
 * moment moments[k] held over step k; returns the status of _status (0 ok, 1 non-finite,
 * 2 runaway) and the steps done in *done. */
int gear_integrate(double *x, double *s, const double *speeds, const double *moments,
                   int64_t n, double dt,
                   const double *c, const double *ps, const double *pz, int64_t np,
                   const int64_t *limit_index, const double *limit_value, int64_t n_limits,
                   int64_t *done)
{
    double x_new[N_STATES];
    double dist = *s;
    *done = 0;
    for (int64_t k = 0; k < n; k++) {
        double v = speeds[k];
        rk4_step(x, v, moments[k], dist, dt, c, ps, pz, np, x_new);
        for (int i = 0; i < N_STATES; i++)
            if (!isfinite(x_new[i])) { *s = dist; return 1; }
        for (int64_t j = 0; j < n_limits; j++)
            if (fabs(x_new[limit_index[j]]) > limit_value[j]) { *s = dist; return 2; }
        for (int i = 0; i < N_STATES; i++) x[i] = x_new[i];
        dist = dist + v * dt;
        *done = k + 1;
    }
    *s = dist;
    return 0;
}
