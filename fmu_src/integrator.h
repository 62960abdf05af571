/* Fixed-step classical Runge-Kutta (RK4) for the plant. */
#ifndef NH_INTEGRATOR_H
#define NH_INTEGRATOR_H

#define NH_MAX_STATES 16

typedef void (*DerivativeFunction)(void *context, double t, const double *x, double *dx);

/* Advance x (n states) from t over `duration` in equal steps no longer than max_step, so the
 * last step lands exactly on t + duration whatever the communication step is. */
void nh_rk4_advance(DerivativeFunction f, void *context, int n, double t, double duration,
                    double max_step, double *x);

#endif
