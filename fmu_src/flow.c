#include <math.h>
#include <stdbool.h>

#include "flow.h"

/* The terms left out (the last two kept, as a proxy: the coefficients of an entire solution
 * fall faster than geometrically once past the step's scale) stay below this share of the
 * tolerance. */
#define TAIL_SHARE 0.01
/* Fewer terms than this are never trusted to have converged (a coefficient can vanish by
 * chance, two in a row hardly). */
#define MIN_ORDER 4

typedef struct {
    int order; /* coefficients 0..order of theta2..thetaN are set */
    /* theta_j(t0 + t) = sum a[j][m] t^m for j = 2..N (phi and theta1 are lines); c, s: the
     * series of cos theta_j and sin theta_j for j = 1..N-1. Indexed by joint, 0 unused. */
    double a[NH_STATES][NH_FLOW_MAX_ORDER + 1];
    double c[NH_STATES][NH_FLOW_MAX_ORDER + 1];
    double s[NH_STATES][NH_FLOW_MAX_ORDER + 1];
} Series;

/* 1 / m: the recurrences divide by the order at every level, and a division costs a dozen
 * multiply-adds. */
static const double INVERSE[NH_FLOW_MAX_ORDER + 2] = {
    0.0,        1.0,        1.0 / 2.0,  1.0 / 3.0,  1.0 / 4.0,  1.0 / 5.0,  1.0 / 6.0,  1.0 / 7.0,  1.0 / 8.0,
    1.0 / 9.0,  1.0 / 10.0, 1.0 / 11.0, 1.0 / 12.0, 1.0 / 13.0, 1.0 / 14.0, 1.0 / 15.0, 1.0 / 16.0, 1.0 / 17.0,
    1.0 / 18.0, 1.0 / 19.0, 1.0 / 20.0, 1.0 / 21.0, 1.0 / 22.0, 1.0 / 23.0, 1.0 / 24.0, 1.0 / 25.0};

/* Level m of every series: cos and sin of theta_j to order m, theta_{j+1} to order m + 1.
 * theta1 = theta1(t0) + u2 t has one term in its sums. */
static void next_level(Series *series, const double *k_u1, double u2, int m) {
    double *c = series->c[1], *s = series->s[1];
    c[m] = -u2 * s[m - 1] * INVERSE[m];
    s[m] = u2 * c[m - 1] * INVERSE[m];
    series->a[2][m + 1] = k_u1[0] * c[m] * INVERSE[m + 1];
    for (int j = 2; j < NH_JOINTS; j++) {
        const double *a = series->a[j];
        c = series->c[j];
        s = series->s[j];
        double dc = 0.0, ds = 0.0;
        for (int i = 1; i <= m; i++) {
            double weighted = i * a[i];
            dc += weighted * s[m - i];
            ds += weighted * c[m - i];
        }
        c[m] = -dc * INVERSE[m];
        s[m] = ds * INVERSE[m];
        series->a[j + 1][m + 1] = k_u1[j - 1] * c[m] * INVERSE[m + 1];
    }
    series->order = m + 1;
}

/* k_u1[i]: disc i+1's rate k_{i+1} u1. */
static void first_levels(Series *series, const double *k_u1, const double q[NH_STATES]) {
    for (int j = 1; j < NH_JOINTS; j++) {
        series->c[j][0] = cos(q[j]);
        series->s[j][0] = sin(q[j]);
        series->a[j + 1][0] = q[j + 1];
        series->a[j + 1][1] = k_u1[j - 1] * series->c[j][0];
    }
    series->order = 1;
}

/* Whether the last two terms at the step whose powers are h_power are below the tail's share of
 * every joint's bound (theta2..thetaN: the others are exact). */
static bool converged(const Series *series, const double *h_power, double tolerance) {
    int m = series->order;
    double last = h_power[m], before = h_power[m - 1];
    for (int j = 2; j < NH_STATES; j++) {
        double bound = TAIL_SHARE * tolerance * (1.0 + fabs(series->a[j][0]));
        double tail = fabs(series->a[j][m]) * last + fabs(series->a[j][m - 1]) * before;
        if (!(tail <= bound)) return false; /* NaN too: an overflowing power is no convergence */
    }
    return true;
}

/* The longest step whose last two terms meet the bound with the terms there are. */
static double shortened_step(const Series *series, double h, double tolerance) {
    int m = series->order;
    for (int j = 2; j < NH_STATES; j++) {
        double bound = 0.5 * TAIL_SHARE * tolerance * (1.0 + fabs(series->a[j][0]));
        for (int p = m - 1; p <= m; p++) {
            double size = fabs(series->a[j][p]);
            if (size > 0.0) h = fmin(h, pow(bound / size, 1.0 / p));
        }
    }
    return h;
}

static double evaluate(const double *a, int order, double h) {
    double value = a[order];
    for (int m = order - 1; m >= 0; m--) value = value * h + a[m];
    return value;
}

int nh_plant_flow(const Discs *discs, double u1, double u2, double duration, double tolerance, double max_step,
                  long max_steps, double q[NH_STATES]) {
    Series series;
    double k_u1[NH_JOINTS - 1];
    for (int i = 0; i + 1 < NH_JOINTS; i++) k_u1[i] = discs->k[i] * u1;
    double left = duration;
    for (long step = 0; left > 0.0; step++) {
        if (step >= max_steps) return -2;
        double h = fmin(left, max_step), h_power[NH_FLOW_MAX_ORDER + 1];
        double next[NH_STATES];
        if (u1 != 0.0) {
            h_power[0] = 1.0;
            for (int m = 1; m <= NH_FLOW_MAX_ORDER; m++) h_power[m] = h_power[m - 1] * h;
            first_levels(&series, k_u1, q);
            while (series.order < NH_FLOW_MAX_ORDER &&
                   (series.order < MIN_ORDER || !converged(&series, h_power, tolerance))) {
                next_level(&series, k_u1, u2, series.order);
            }
            if (!converged(&series, h_power, tolerance)) h = shortened_step(&series, h, tolerance);
            if (!(h > 0.0)) return -1;
            for (int j = 2; j < NH_STATES; j++) next[j] = evaluate(series.a[j], series.order, h);
        } else { /* motor 1 at rest: only theta1 moves */
            for (int j = 2; j < NH_STATES; j++) next[j] = q[j];
        }
        next[0] = q[0] + u1 * h;
        next[1] = q[1] + u2 * h;
        for (int i = 0; i < NH_STATES; i++) {
            if (!isfinite(next[i])) return -1;
        }
        for (int i = 0; i < NH_STATES; i++) q[i] = next[i];
        left = h < left ? left - h : 0.0;
    }
    return 0;
}
