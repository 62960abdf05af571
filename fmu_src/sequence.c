#include <math.h>

#include "sequence.h"
#include "steering.h" /* nh_quintic, nh_profile_reference */

#define PEAK_FACTOR 1.875 /* the profile's largest rate */

static int motor_of(unsigned char kind) { return kind == PURE_WHEEL ? 0 : 1; }

void nh_sequence_start(PureSequence *sequence, const double q[NH_STATES], double time) {
    sequence->started = false;
    sequence->motion = 0;
    sequence->motion_start = time;
    sequence->from[0] = q[0];
    sequence->from[1] = q[1];
}

/* Motion i's duration: the route's timing, stretched where its peak would pass `share` of its
 * motor's limit. */
static double duration_of(const PurePlan *plan, const SequenceControl *control, int i) {
    double planned = fmax(plan->timing.offset[i + 1] - plan->timing.offset[i], control->min_duration);
    double limit = control->u_limit[motor_of(plan->route.kind[i])];
    if (limit > 0.0) planned = fmax(planned, PEAK_FACTOR * fabs(plan->route.amount[i]) / (control->share * limit));
    return planned;
}

bool nh_sequence_update(PureSequence *sequence, const PurePlan *plan, const SequenceControl *control, double time,
                        const double q[NH_STATES], double reference[2], double *error, double *path_time) {
    const PureRoute *route = &plan->route;
    /* Before the first step's length is known the profile cannot be held over it: the clock
     * waits (a reference of its start's rate, zero, would leave the first step's travel out). */
    if (!sequence->started) {
        sequence->started = control->hold > 0.0;
        sequence->motion_start = time;
    }
    /* Motions whose profile and settling are over, with both angles on the route (or patience
     * spent), and motions that turn nothing, give way. */
    while (sequence->motion < route->count) {
        int i = sequence->motion, motor = motor_of(route->kind[i]);
        double duration = duration_of(plan, control, i), elapsed = time - sequence->motion_start;
        if (duration > 0.0 && route->amount[i] != 0.0) {
            double end[2] = {sequence->from[0], sequence->from[1]};
            end[motor] += route->amount[i];
            bool on_route = fabs(end[0] - q[0]) <= control->tolerance && fabs(end[1] - q[1]) <= control->tolerance;
            if (elapsed < duration + control->settle || (!on_route && elapsed < duration + control->settle + control->patience)) {
                break;
            }
        }
        sequence->from[motor] += route->amount[i];
        sequence->motion++;
        sequence->motion_start = time;
    }
    double planned[2] = {sequence->from[0], sequence->from[1]};
    reference[0] = reference[1] = 0.0;
    *path_time = plan->timing.T;
    bool done = sequence->motion >= route->count;
    if (!done) {
        int i = sequence->motion, motor = motor_of(route->kind[i]);
        double amount = route->amount[i], duration = duration_of(plan, control, i);
        double elapsed = time - sequence->motion_start, u = elapsed / duration, position, rate, curvature;
        nh_quintic(u, &position, &rate, &curvature);
        planned[motor] += amount * position;
        reference[motor] = nh_profile_reference(amount, duration, elapsed, control->lag, control->hold);
        double from = plan->timing.offset[i], span = plan->timing.offset[i + 1] - from;
        *path_time = from + fmin(1.0, fmax(0.0, u)) * span;
    }
    *error = 0.0;
    for (int m = 0; m < 2; m++) {
        double miss = planned[m] - q[m];
        *error = fmax(*error, fabs(miss));
        reference[m] += control->gain * miss;
    }
    return done;
}

double nh_sequence_time_bound(const PurePlan *plan, const SequenceControl *control, double hold) {
    SequenceControl held = *control;
    held.hold = hold;
    double total = hold; /* the clock starts at the first update that knows the step */
    for (int i = 0; i < plan->route.count; i++) {
        if (plan->route.amount[i] == 0.0) continue;
        total += duration_of(plan, &held, i) + held.settle + held.patience + hold; /* + the update's step */
    }
    return total;
}

bool nh_sequence_consistent(const PureSequence *sequence, int count) {
    return nh_bool_bytes_valid(&sequence->started) && sequence->motion >= 0 && sequence->motion <= count && isfinite(sequence->motion_start) &&
           isfinite(sequence->from[0]) && isfinite(sequence->from[1]);
}
