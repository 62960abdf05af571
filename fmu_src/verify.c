#include <math.h>
#include <string.h>

#include "integrator.h"
#include "verify.h"

#define MAX_STAGE_TIMES 12 /* DOP853's evaluations per step attempt */

typedef struct {
    const Route *route;
    int segment; /* the one being integrated, to its end (nh_route_evaluate_segment_inputs) */
    double min_sin;
    /* The motor speeds at the coming attempt's stage times, solved NH_SCAN_WIDTH at a time: the
     * commands depend on time alone, and one point's solve is a chain of divisions and roots
     * that leaves the processor waiting. next: the stage the integrator evaluates next. */
    int stages, next;
    double times[MAX_STAGE_TIMES], u1[MAX_STAGE_TIMES], u2[MAX_STAGE_TIMES];
} Commanded;

static void solve_stage_inputs(void *context, const double *times, int count) {
    Commanded *commanded = context;
    commanded->stages = 0;
    commanded->next = 0;
    if (count > MAX_STAGE_TIMES) return; /* (then each evaluation solves its own) */
    for (int first = 0; first < count; first += NH_SCAN_WIDTH) {
        double z[NH_SCAN_WIDTH][NH_CHAIN] = {{0.0}}, v1[NH_SCAN_WIDTH], v2[NH_SCAN_WIDTH], worst[NH_SCAN_WIDTH];
        double u1[NH_SCAN_WIDTH], u2[NH_SCAN_WIDTH];
        for (int p = 0; p < NH_SCAN_WIDTH; p++) { /* lanes past count repeat the last time */
            int i = first + p < count ? first + p : count - 1;
            nh_route_evaluate_segment_inputs(commanded->route, commanded->segment, times[i], z[p], &v1[p], &v2[p]);
        }
        nh_chained_motor_inputs_lanes(&commanded->route->discs, z, v1, v2, worst, u1, u2);
        for (int p = 0; p < NH_SCAN_WIDTH && first + p < count; p++) {
            commanded->times[first + p] = times[first + p];
            commanded->u1[first + p] = u1[p];
            commanded->u2[first + p] = u2[p];
        }
    }
    commanded->stages = count;
}

static void watch_clearance(void *context, double t, const double *q) {
    (void)t;
    Commanded *commanded = context;
    for (int j = 1; j < NH_JOINTS; j++) commanded->min_sin = fmin(commanded->min_sin, sin(q[j]));
}

static void commanded_plant(void *context, double t, const double *q, double *dq) {
    Commanded *commanded = context;
    const Route *route = commanded->route;
    double u1, u2;
    if (commanded->next < commanded->stages && commanded->times[commanded->next] == t) {
        u1 = commanded->u1[commanded->next];
        u2 = commanded->u2[commanded->next++];
    } else { /* the first evaluation of a call, the starting step's probe */
        double z[NH_CHAIN] = {0.0}, v1, v2;
        nh_route_evaluate_segment_inputs(route, commanded->segment, t, z, &v1, &v2);
        nh_chained_motor_inputs(&route->discs, z, v1, v2, &u1, &u2);
    }
    nh_plant_derivative(&route->discs, q, u1, u2, dq);
}

double nh_route_plant_error(const Route *route, const double q_start[NH_STATES],
                            const double q_goal[NH_STATES], double tolerance, double max_step,
                            double *min_sin, double q_end[NH_STATES], StepLog *log) {
    double q[NH_STATES];
    if (log) log->count = 0, log->overflowed = 0;
    memcpy(q, q_start, sizeof q);
    Commanded context = {.route = route, .segment = 0, .min_sin = 1.0};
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
        context.stages = 0; /* the solved stages were the last segment's */
        stepper.max_attempts = NH_VERIFY_MAX_ATTEMPTS - (stepper.steps + stepper.rejected);
        if (stepper.max_attempts <= 0 ||
            nh_dopri_advance_staged(&stepper, commanded_plant, solve_stage_inputs, watch_clearance, &context,
                                    NH_STATES, from, to - from, q, log) != 0) {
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
