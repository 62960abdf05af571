#include <math.h>

#include "integrator.h"

/* Dormand & Prince (1980), RK5(4)7M: nodes, stages, 5th-order weights and the error weights
 * (5th minus embedded 4th order). The 7th stage is at t + h with the new state (FSAL). */
static const double C2 = 1.0 / 5.0, C3 = 3.0 / 10.0, C4 = 4.0 / 5.0, C5 = 8.0 / 9.0;
static const double A21 = 1.0 / 5.0;
static const double A31 = 3.0 / 40.0, A32 = 9.0 / 40.0;
static const double A41 = 44.0 / 45.0, A42 = -56.0 / 15.0, A43 = 32.0 / 9.0;
static const double A51 = 19372.0 / 6561.0, A52 = -25360.0 / 2187.0, A53 = 64448.0 / 6561.0,
                    A54 = -212.0 / 729.0;
static const double A61 = 9017.0 / 3168.0, A62 = -355.0 / 33.0, A63 = 46732.0 / 5247.0,
                    A64 = 49.0 / 176.0, A65 = -5103.0 / 18656.0;
static const double B1 = 35.0 / 384.0, B3 = 500.0 / 1113.0, B4 = 125.0 / 192.0,
                    B5 = -2187.0 / 6784.0, B6 = 11.0 / 84.0;
static const double E1 = 71.0 / 57600.0, E3 = -71.0 / 16695.0, E4 = 71.0 / 1920.0,
                    E5 = -17253.0 / 339200.0, E6 = 22.0 / 525.0, E7 = -1.0 / 40.0;

/* One attempted step from (t, x) with derivative k1 there; writes the candidate state and its
 * derivative, and returns the scaled error norm (<= 1: accept). */
static double attempt(DerivativeFunction f, void *context, int n, double t, double h,
                      const double *x, const double *k1, double tolerance, double *x_new,
                      double *k7) {
    double k2[NH_MAX_STATES], k3[NH_MAX_STATES], k4[NH_MAX_STATES], k5[NH_MAX_STATES],
        k6[NH_MAX_STATES], stage[NH_MAX_STATES];
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * A21 * k1[i];
    f(context, t + C2 * h, stage, k2);
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A31 * k1[i] + A32 * k2[i]);
    f(context, t + C3 * h, stage, k3);
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    f(context, t + C4 * h, stage, k4);
    for (int i = 0; i < n; i++)
        stage[i] = x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    f(context, t + C5 * h, stage, k5);
    for (int i = 0; i < n; i++)
        stage[i] = x[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    f(context, t + h, stage, k6);
    for (int i = 0; i < n; i++)
        x_new[i] = x[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    f(context, t + h, x_new, k7);
    double sum = 0.0;
    for (int i = 0; i < n; i++) {
        double error = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] +
                            E7 * k7[i]);
        double scale = tolerance * (1.0 + fmax(fabs(x[i]), fabs(x_new[i])));
        sum += (error / scale) * (error / scale);
    }
    return sqrt(sum / n);
}

int nh_dopri_advance(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                     void *context, int n, double t, double duration, double *x) {
    stepper->reached = t;
    if (duration <= 0.0) return 0;
    double k1[NH_MAX_STATES], k7[NH_MAX_STATES], x_new[NH_MAX_STATES];
    double end = t + duration;
    double h = stepper->next_step > 0.0 ? stepper->next_step : fmin(stepper->max_step, 1e-3);
    /* k1 is evaluated afresh at every call: inputs may have changed since the last one. */
    f(context, t, x, k1);
    long attempts = 0, limit = NH_MAX_STEP_ATTEMPTS;
    if (stepper->max_attempts > 0 && stepper->max_attempts < limit) limit = stepper->max_attempts;
    while (t < end) {
        if (++attempts > limit) return -1;
        h = fmin(h, stepper->max_step);
        int last = (t + h >= end) || (end - (t + h) < 1e-12 * fmax(1.0, fabs(end)));
        double step = last ? end - t : h;
        double error = attempt(f, context, n, t, step, x, k1, stepper->tolerance, x_new, k7);
        /* Standard controller: safety 0.9, growth limited to [0.2, 5]. */
        double factor = error == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 * pow(error, -0.2)));
        if (!(error <= 1.0)) {
            stepper->rejected++;
            h = step * fmin(factor, 0.9);
            if (h < 1e-14 * fmax(1.0, fabs(t))) return -1;
            continue;
        }
        stepper->steps++;
        t = last ? end : t + step;
        stepper->reached = t;
        for (int i = 0; i < n; i++) {
            x[i] = x_new[i];
            k1[i] = k7[i];
        }
        if (observer) observer(context, t, x);
        /* A shortened last step says nothing about the step the solution allows. */
        if (!last || step >= h) h = step * factor;
    }
    stepper->next_step = h;
    return 0;
}
