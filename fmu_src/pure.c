#include <math.h>
#include <string.h>

#include "flow.h"
#include "integrator.h"
#include "pure.h"

#define PEAK_FACTOR 1.875 /* the minimum-jerk profile's largest slope, s'(1/2) = 15/8 */

static int motor_of(const PureRoute *route, int i) { return route->kind[i] == PURE_WHEEL ? 0 : 1; }

/* Motion i's duration at its motor's limit. */
static double time_at_limit(const PureRoute *route, int i, const double u_limit[2]) {
    double limit = u_limit[motor_of(route, i)];
    return PEAK_FACTOR * fabs(route->amount[i]) / (limit > 0.0 ? limit : 1.0);
}

double nh_pure_time(const PureRoute *route, double T, const double u_limit[2], PureTiming *timing) {
    double shortest = 0.0;
    for (int i = 0; i < route->count; i++) shortest += time_at_limit(route, i, u_limit);
    timing->count = route->count;
    timing->T = T;
    double elapsed = 0.0;
    for (int i = 0; i < route->count; i++) {
        /* (clamped: with a last motion of no length, elapsed / shortest can round above 1) */
        timing->offset[i] = fmin(T, shortest > 0.0 ? T * elapsed / shortest : T * i / route->count);
        elapsed += time_at_limit(route, i, u_limit);
    }
    timing->offset[route->count] = T;
    return shortest;
}

int nh_pure_motion_at(const PureTiming *timing, double t) {
    if (timing->count < 1) return -1;
    int low = 0, high = timing->count - 1; /* the last motion whose offset is <= t */
    while (low < high) {
        int middle = (low + high + 1) / 2;
        if (t < timing->offset[middle]) high = middle - 1;
        else low = middle;
    }
    return low;
}

void nh_pure_speeds(const PureRoute *route, const PureTiming *timing, int i, double t, double *u1, double *u2) {
    *u1 = 0.0;
    *u2 = 0.0;
    if (i < 0 || i >= timing->count) return;
    double from = timing->offset[i], duration = timing->offset[i + 1] - from;
    if (!(duration > 0.0) || t < from || t > from + duration) return;
    double r = (t - from) / duration, slope = 30.0 * r * r * (1.0 - r) * (1.0 - r); /* s'(r) */
    double speed = route->amount[i] * slope / duration;
    if (route->kind[i] == PURE_WHEEL) *u1 = speed;
    else *u2 = speed;
}

void nh_pure_peak_speeds(const PureRoute *route, const PureTiming *timing, double u_max[2]) {
    u_max[0] = u_max[1] = 0.0;
    for (int i = 0; i < route->count; i++) {
        double duration = timing->offset[i + 1] - timing->offset[i];
        if (duration > 0.0) {
            int motor = motor_of(route, i);
            u_max[motor] = fmax(u_max[motor], PEAK_FACTOR * fabs(route->amount[i]) / duration);
        }
    }
}

typedef struct {
    Discs discs;
    const PureRoute *route;
    const PureTiming *timing;
    int motion;
    double min_sin;
} Timed;

void nh_pure_plant_derivative(const Discs *discs, const PureRoute *route, const PureTiming *timing, int i, double t,
                              const double q[NH_STATES], double dq[NH_STATES]) {
    double u1, u2;
    nh_pure_speeds(route, timing, i, t, &u1, &u2);
    nh_plant_derivative(discs, q, u1, u2, dq);
}

static void timed_plant(void *context, double t, const double *q, double *dq) {
    const Timed *timed = context;
    nh_pure_plant_derivative(&timed->discs, timed->route, timed->timing, timed->motion, t, q, dq);
}

static void watch(void *context, double t, const double *q) {
    (void)t;
    Timed *timed = context;
    for (int j = 1; j < NH_JOINTS; j++) timed->min_sin = fmin(timed->min_sin, sin(q[j]));
}

double nh_pure_plant_error(const Discs *discs, const PureRoute *route, const PureTiming *timing, const double q_start[NH_STATES],
                           const double q_goal[NH_STATES], double tolerance, double max_step, long max_attempts,
                           double *min_sin, double q_end[NH_STATES], StepLog *log) {
    double q[NH_STATES];
    if (log) log->count = 0, log->overflowed = 0;
    memcpy(q, q_start, sizeof q);
    Timed timed = {*discs, route, timing, 0, 1.0};
    watch(&timed, 0.0, q);
    AdaptiveStepper stepper = {.tolerance = tolerance, .max_step = max_step};
    for (int i = 0; i < timing->count; i++) {
        double from = timing->offset[i], to = timing->offset[i + 1];
        if (!(to > from)) continue;
        timed.motion = i;
        stepper.max_attempts = max_attempts - (stepper.steps + stepper.rejected);
        if (stepper.max_attempts <= 0 || nh_dopri_advance_logged(&stepper, timed_plant, watch, &timed, NH_STATES,
                                                                 from, to - from, q, log) != 0) {
            *min_sin = timed.min_sin;
            return -1.0;
        }
    }
    *min_sin = timed.min_sin;
    memcpy(q_end, q, sizeof q);
    double error = 0.0;
    for (int j = 1; j < NH_STATES; j++) {
        if (!isfinite(q[j])) return -1.0;
        error = fmax(error, fabs(q[j] - q_goal[j]));
    }
    return error;
}

/* ---- the planned configuration ---------------------------------------------------------------- */

/* Motion i's share of its travel at time t (the minimum-jerk position, 0 before, 1 after). */
static double profile_share(const PureTiming *timing, int i, double t) {
    double from = timing->offset[i], duration = timing->offset[i + 1] - from;
    if (!(duration > 0.0) || t >= from + duration) return 1.0;
    if (t <= from) return 0.0;
    double r = (t - from) / duration;
    return r * r * r * (10.0 + r * (-15.0 + 6.0 * r));
}

/* One motor turned by `amount`: joint 1 alone, or the wheel along the plant's exact flow. */
static bool turn(const Discs *discs, unsigned char kind, double amount, double q[NH_STATES]) {
    if (kind == PURE_JOINT1) {
        q[1] += amount;
        return true;
    }
    double distance = fabs(amount);
    if (distance == 0.0) return true;
    long steps = (long)(distance / 0.25) + 16; /* steps of at most 0.5 rad, cut where needed */
    return nh_plant_flow(discs, amount > 0.0 ? 1.0 : -1.0, 0.0, distance, NH_PURE_FLOW_TOLERANCE, 0.5, steps, q) == 0;
}

void nh_pure_cursor_start(PureCursor *cursor, const double q_start[NH_STATES]) {
    cursor->motion = 0;
    memcpy(cursor->start, q_start, sizeof cursor->start);
    memcpy(cursor->q, q_start, sizeof cursor->q);
}

bool nh_pure_configuration(const Discs *discs, const PureRoute *route, const PureTiming *timing, double t, PureCursor *cursor,
                           double q[NH_STATES]) {
    int count = timing->count < route->count ? timing->count : route->count;
    int i = count > 0 ? nh_pure_motion_at(timing, t) : 0;
    if (count > 0 && t >= timing->T) i = count; /* the route's end */
    if (cursor->motion > i || cursor->motion < 0 || cursor->motion > count) {
        nh_pure_cursor_start(cursor, cursor->start);
    }
    bool ok = true;
    while (ok && cursor->motion < i) {
        ok = turn(discs, route->kind[cursor->motion], route->amount[cursor->motion], cursor->q);
        if (ok) cursor->motion++;
    }
    memcpy(q, cursor->q, sizeof cursor->q);
    if (!ok || i >= count) return ok;
    double share = profile_share(timing, i, t);
    return share == 0.0 || turn(discs, route->kind[i], route->amount[i] * share, q);
}

bool nh_pure_consistent(const PureRoute *route, const PureTiming *timing, const PureCursor *cursor) {
    if (route->count < 0 || route->count > NH_PURE_MAX_MOTIONS || timing->count != route->count) return false;
    for (int i = 0; i < route->count; i++) {
        if (route->kind[i] != PURE_JOINT1 && route->kind[i] != PURE_WHEEL) return false;
        if (!(fabs(route->amount[i]) <= NH_HOMING_LONGEST_WHEEL)) return false; /* NaN too */
    }
    if (!(nh_homing_wheel_travel(route) <= NH_HOMING_LONGEST_TRAVEL)) return false;
    if (!(timing->T >= 0.0) || !isfinite(timing->T)) return false;
    if (timing->count > 0 && timing->offset[0] != 0.0) return false;
    for (int i = 1; i <= timing->count; i++) {
        if (!(timing->offset[i] >= timing->offset[i - 1]) || !isfinite(timing->offset[i])) return false;
    }
    if (timing->count > 0 && timing->offset[timing->count] != timing->T) return false;
    if (cursor->motion < 0 || cursor->motion > route->count) return false;
    for (int i = 0; i < NH_STATES; i++) {
        if (!isfinite(cursor->start[i]) || !isfinite(cursor->q[i])) return false;
    }
    return true;
}
