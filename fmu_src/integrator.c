#include <math.h>
#include <string.h>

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

/* Hairer's coefficients of the dense output of RK5(4)7M (a continuous extension of order 4). */
static const double D1 = -12715105075.0 / 11282082432.0, D3 = 87487479700.0 / 32700410799.0,
                    D4 = -10690763975.0 / 1880347072.0, D5 = 701980252875.0 / 199316789632.0,
                    D6 = -1453857185.0 / 822651844.0, D7 = 69997945.0 / 29380423.0;

/* The stages of one attempted step: k[0] = f(t, x) (given), k[1..5], k[6] = f(t + h, x_new). */
typedef double Stages[7][NH_MAX_STATES];

/* One attempted step from (t, x) with derivative k[0] there; writes the candidate state and the
 * stages, and returns the scaled error norm (<= 1: accept). */
static double attempt(DerivativeFunction f, void *context, int n, double t, double h,
                      const double *x, Stages k, double tolerance, double *x_new) {
    double stage[NH_MAX_STATES] = {0.0}; /* entries past n are never read; zeroed for the compiler */
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * A21 * k[0][i];
    f(context, t + C2 * h, stage, k[1]);
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
    f(context, t + C3 * h, stage, k[2]);
    for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
    f(context, t + C4 * h, stage, k[3]);
    for (int i = 0; i < n; i++)
        stage[i] = x[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
    f(context, t + C5 * h, stage, k[4]);
    for (int i = 0; i < n; i++)
        stage[i] = x[i] + h * (A61 * k[0][i] + A62 * k[1][i] + A63 * k[2][i] + A64 * k[3][i] + A65 * k[4][i]);
    f(context, t + h, stage, k[5]);
    for (int i = 0; i < n; i++)
        x_new[i] = x[i] + h * (B1 * k[0][i] + B3 * k[2][i] + B4 * k[3][i] + B5 * k[4][i] + B6 * k[5][i]);
    f(context, t + h, x_new, k[6]);
    double sum = 0.0;
    for (int i = 0; i < n; i++) {
        double error = h * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i] + E6 * k[5][i] +
                            E7 * k[6][i]);
        double scale = tolerance * (1.0 + fmax(fabs(x[i]), fabs(x_new[i])));
        sum += (error / scale) * (error / scale);
    }
    return sqrt(sum / n);
}

/* Standard controller: safety 0.9, growth limited to [0.2, 5]. */
static double step_factor(double error) {
    return error == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 * pow(error, -0.2)));
}

/* Whether a step of h from t reaches `end` (or ends so close before it that a sliver would be left). */
static int reaches(double t, double h, double end) {
    return (t + h >= end) || (end - (t + h) < 1e-12 * fmax(1.0, fabs(end)));
}

/* Attempts from (t, x) until one is accepted (its stages in k, its state in x_new): step is the
 * step taken, last whether it lands on end, h the controller's next proposal. Returns 0, or -1
 * when the step size collapses or *attempts reaches limit. */
static int accepted_step(AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t,
                         double end, const double *x, Stages k, double *x_new, double *h, double *step,
                         int *last, long *attempts, long limit) {
    for (;;) {
        if (++*attempts > limit) return -1;
        *h = fmin(*h, stepper->max_step);
        *last = reaches(t, *h, end);
        *step = *last ? end - t : *h;
        double error = attempt(f, context, n, t, *step, x, k, stepper->tolerance, x_new);
        double factor = step_factor(error);
        if (error <= 1.0) {
            stepper->steps++;
            /* A shortened last step says nothing about the step the solution allows. */
            if (!*last || *step >= *h) *h = *step * factor;
            return 0;
        }
        stepper->rejected++;
        *h = *step * fmin(factor, 0.9);
        if (*h < 1e-14 * fmax(1.0, fabs(t))) return -1;
    }
}

static long attempt_limit(const AdaptiveStepper *stepper) {
    long limit = NH_MAX_STEP_ATTEMPTS;
    if (stepper->max_attempts > 0 && stepper->max_attempts < limit) limit = stepper->max_attempts;
    return limit;
}

int nh_dopri_advance(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                     void *context, int n, double t, double duration, double *x) {
    stepper->reached = t;
    if (duration <= 0.0) return 0;
    Stages k;
    double x_new[NH_MAX_STATES];
    double end = t + duration;
    double h = stepper->next_step > 0.0 ? stepper->next_step : fmin(stepper->max_step, 1e-3);
    /* k1 is evaluated afresh at every call: inputs may have changed since the last one. */
    f(context, t, x, k[0]);
    long attempts = 0, limit = attempt_limit(stepper);
    while (t < end) {
        double step;
        int last;
        if (accepted_step(stepper, f, context, n, t, end, x, k, x_new, &h, &step, &last, &attempts, limit) != 0) {
            return -1;
        }
        t = last ? end : t + step;
        stepper->reached = t;
        for (int i = 0; i < n; i++) {
            x[i] = x_new[i];
            k[0][i] = k[6][i];
        }
        if (observer) observer(context, t, x);
    }
    stepper->next_step = h;
    return 0;
}

int nh_dopri_step(AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t, double end,
                  int fresh, double *x, DenseStep *dense) {
    Stages k;
    double x_new[NH_MAX_STATES];
    double h = stepper->next_step > 0.0 ? stepper->next_step : fmin(stepper->max_step, 1e-3);
    /* As nh_dopri_advance: the derivative afresh where a call of it would start (a segment's
     * start), else the last step's end derivative (first same as last), so that both take the
     * same steps to the bit. */
    if (fresh || !dense->has_end_derivative) f(context, t, x, k[0]);
    else memcpy(k[0], dense->end_derivative, sizeof(double) * (size_t)n);
    double step;
    int last;
    long attempts = 0;
    if (accepted_step(stepper, f, context, n, t, end, x, k, x_new, &h, &step, &last, &attempts,
                      attempt_limit(stepper)) != 0) {
        return -1;
    }
    dense->t0 = t;
    dense->h = step;
    dense->t1 = last ? end : t + step;
    dense->n = n;
    for (int i = 0; i < n; i++) {
        double difference = x_new[i] - x[i];
        double slope_gap = step * k[0][i] - difference;
        dense->coefficients[0][i] = x[i];
        dense->coefficients[1][i] = difference;
        dense->coefficients[2][i] = slope_gap;
        dense->coefficients[3][i] = difference - step * k[6][i] - slope_gap;
        dense->coefficients[4][i] = step * (D1 * k[0][i] + D3 * k[2][i] + D4 * k[3][i] + D5 * k[4][i] +
                                            D6 * k[5][i] + D7 * k[6][i]);
        dense->end_derivative[i] = k[6][i];
        x[i] = x_new[i];
    }
    dense->has_end_derivative = !last; /* past a segment's end the next call starts fresh */
    stepper->reached = dense->t1;
    stepper->next_step = h;
    return 0;
}

void nh_dense_evaluate(const DenseStep *dense, double t, double *x) {
    double theta = (t - dense->t0) / dense->h, rest = 1.0 - theta;
    for (int i = 0; i < dense->n; i++) {
        const double c0 = dense->coefficients[0][i], c1 = dense->coefficients[1][i], c2 = dense->coefficients[2][i],
                     c3 = dense->coefficients[3][i], c4 = dense->coefficients[4][i];
        x[i] = c0 + theta * (c1 + rest * (c2 + theta * (c3 + rest * c4)));
    }
}
