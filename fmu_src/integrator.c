#include <math.h>

#include "integrator.h"

/* t_end is passed rather than computed as t + h so that consecutive steps share the exact
 * same time value, which lets the model reuse inputs it evaluated at that time. */
static void rk4_step(DerivativeFunction f, void *context, int n, double t, double t_end,
                     double *x) {
    double h = t_end - t, t_mid = t + 0.5 * h;
    double k1[NH_MAX_STATES], k2[NH_MAX_STATES], k3[NH_MAX_STATES], k4[NH_MAX_STATES];
    double stage[NH_MAX_STATES];
    f(context, t, x, k1);
    for (int i = 0; i < n; i++) stage[i] = x[i] + 0.5 * h * k1[i];
    f(context, t_mid, stage, k2);
    for (int i = 0; i < n; i++) stage[i] = x[i] + 0.5 * h * k2[i];
    f(context, t_mid, stage, k3);
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * k3[i];
    f(context, t_end, stage, k4);
    for (int i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

void nh_rk4_advance(DerivativeFunction f, void *context, int n, double t, double duration,
                    double max_step, double *x) {
    if (duration <= 0.0) return;
    /* Equal steps: no sliver of a step at the end, which would waste a full evaluation. */
    double count = ceil(duration / max_step - 1e-9);
    /* The model bounds duration / max_step; the cap only keeps the cast defined. */
    int steps = count < 1.0 ? 1 : (count > 1e9 ? 1000000000 : (int)count);
    double h = duration / steps;
    for (int i = 0; i < steps; i++) {
        double t_end = (i + 1 == steps) ? t + duration : t + (i + 1) * h;
        rk4_step(f, context, n, t + i * h, t_end, x);
    }
}
