#include <math.h>
#include <string.h>

#include "integrator.h"
#include "verify.h"

typedef struct {
    const Route *route;
    int segment; /* the one being integrated, to its end (nh_route_evaluate_segment_inputs) */
    double min_sin;
} Commanded;

static void watch_clearance(void *context, double t, const double *q) {
    (void)t;
    Commanded *commanded = context;
    for (int j = 1; j < NH_JOINTS; j++) commanded->min_sin = fmin(commanded->min_sin, sin(q[j]));
}

static void commanded_plant(void *context, double t, const double *q, double *dq) {
    const Commanded *commanded = context;
    const Route *route = commanded->route;
    double z[NH_CHAIN] = {0.0}, v1, v2, u1, u2;
    nh_route_evaluate_segment_inputs(route, commanded->segment, t, z, &v1, &v2);
    nh_chained_motor_inputs(&route->discs, z, v1, v2, &u1, &u2);
    nh_plant_derivative(&route->discs, q, u1, u2, dq);
}

double nh_route_plant_error(const Route *route, const double q_start[NH_STATES],
                            const double q_goal[NH_STATES], double tolerance, double max_step,
                            double *min_sin, double q_end[NH_STATES], StepLog *log) {
    double q[NH_STATES];
    if (log) log->count = 0, log->overflowed = 0;
    memcpy(q, q_start, sizeof q);
    Commanded context = {route, 0, 1.0};
    watch_clearance(&context, 0.0, q);
    *min_sin = context.min_sin;
    AdaptiveStepper stepper = {.tolerance = tolerance, .max_step = max_step};
    for (int i = 0; i < route->count; i++) {
        double from = route->offset[i];
        double to = i + 1 < route->count ? route->offset[i + 1] : route->T;
        if (!(to > from)) continue;
        /* A step ends on each joint of two segments, and its stages read this segment's
         * commands up to the joint: an input kink or jump never sits inside a step. */
        context.segment = i;
        stepper.max_attempts = NH_VERIFY_MAX_ATTEMPTS - (stepper.steps + stepper.rejected);
        if (stepper.max_attempts <= 0 ||
            nh_dopri_advance_logged(&stepper, commanded_plant, watch_clearance, &context, NH_STATES, from,
                                    to - from, q, log) != 0) {
            *min_sin = context.min_sin;
            return -1.0;
        }
    }
    *min_sin = context.min_sin;
    memcpy(q_end, q, sizeof q);
    double error = 0.0;
    for (int j = 1; j < NH_STATES; j++) {
        if (!isfinite(q[j])) return -1.0;
        error = fmax(error, fabs(q[j] - q_goal[j]));
    }
    return error;
}
