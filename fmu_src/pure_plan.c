#include <math.h>
#include <string.h>

#include "pure_plan.h"

double nh_pure_integrator_tolerance(double integrator_tolerance) {
    return NH_PURE_TOLERANCE_FACTOR * integrator_tolerance;
}

/* The clearance of the closest joint, `room` (rad) inside the bounds at asin(min_sin), as the
 * polynomial planners measure it: its sine, and the slack 1 - |cos| of Eq. 10's arguments. */
static DomainMargin margin_of(double min_sin, double room) {
    double closest = fmin(asin(fmin(fmax(min_sin, 0.0), 1.0)) + room, 0.5 * 3.14159265358979323846);
    return (DomainMargin){.min_sin = sin(closest), .min_slack = 1.0 - cos(closest)};
}

/* Step attempts for verifying a route of `motions` motions: robust's bound for one plan, and as
 * much again for each motion (a motion takes about ten). */
static long verify_attempts(int motions) { return 20000L + 50L * motions; }

void nh_plan_pure(const PlanRequest *request, HomingWork *work, PurePlan *pure, Plan *outcome, StepLog *log) {
    memset(outcome, 0, sizeof *outcome);
    outcome->k = request->k;
    outcome->T = request->T;
    double room = nh_plan_homing(request->k, request->q_start, request->q_goal, request->min_sin,
                                 NH_PURE_FLOW_TOLERANCE, work, &pure->route);
    double limits[2];
    for (int motor = 0; motor < 2; motor++) limits[motor] = request->u_limit[motor] > 0.0 ? request->u_limit[motor] : 1.0;
    nh_pure_time(&pure->route, request->T, limits, &pure->timing);
    if (log) log->count = 0, log->overflowed = 0;
    if (!(room > -INFINITY)) { /* no route: the plant would stay at the start */
        for (int j = 1; j < NH_STATES; j++) {
            outcome->residual = fmax(outcome->residual, fabs(request->q_goal[j] - request->q_start[j]));
        }
        outcome->margin = (DomainMargin){.min_sin = -1.0, .min_slack = -1.0};
        return;
    }
    for (int i = 0; i < pure->route.count; i++) {
        if (pure->route.kind[i] == PURE_WHEEL) outcome->s += pure->route.amount[i];
    }
    outcome->residual = work->end_miss;
    outcome->converged = true;
    outcome->margin = margin_of(request->min_sin, room);
    nh_pure_peak_speeds(&pure->route, &pure->timing, outcome->max_abs_u);
    double plant_min_sin;
    outcome->verified = true;
    outcome->end_error = nh_pure_plant_error(request->k, &pure->route, &pure->timing, request->q_start,
                                             request->q_goal, nh_pure_integrator_tolerance(request->integrator_tolerance),
                                             request->integrator_max_step, verify_attempts(pure->route.count),
                                             &plant_min_sin, outcome->q_end, log);
    outcome->margin.min_sin = fmin(outcome->margin.min_sin, plant_min_sin);
    outcome->feasible = outcome->end_error >= 0.0 && outcome->end_error <= request->end_error_limit &&
                        outcome->margin.min_sin >= request->min_sin;
}

static bool usable(const Plan *plan) { return plan->converged && plan->feasible; }

/* The pure plan as the route's outcome, with no polynomial segment. */
static void take_pure(const Plan *outcome, Route *route) {
    memset(route, 0, sizeof *route);
    route->k = outcome->k;
    route->T = outcome->T;
    route->outcome = *outcome;
}

static bool within_limits(const PlanRequest *request, const Plan *plan) {
    return (request->u_limit[0] <= 0.0 || plan->max_abs_u[0] <= request->u_limit[0]) &&
           (request->u_limit[1] <= 0.0 || plan->max_abs_u[1] <= request->u_limit[1]);
}

static bool robust_with_homing(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure,
                               StepLog *log) {
    PlanRequest stage = *request;
    const int quick[2] = {PLANNER_METHOD_FAMILY, PLANNER_METHOD_EXACT};
    int held = -1; /* the first quick stage verified above the limits */
    for (int i = 0; i < 2; i++) {
        stage.method = quick[i];
        nh_plan_route_logged(&stage, route, log);
        if (!usable(&route->outcome)) continue;
        if (within_limits(request, &route->outcome)) return false;
        if (held < 0) held = i;
    }
    Plan outcome;
    nh_plan_pure(request, work, pure, &outcome, log);
    if (usable(&outcome) && (held < 0 || within_limits(request, &outcome))) {
        take_pure(&outcome, route);
        return true;
    }
    if (held >= 0) { /* planned again rather than kept: a route is tens of kilobytes */
        stage.method = quick[held];
        nh_plan_route_logged(&stage, route, log);
        return false;
    }
    nh_plan_route_logged(request, route, log);
    return false;
}

bool nh_plan_any(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure, StepLog *log) {
    pure->route.count = 0;
    pure->timing.count = 0;
    if (request->method == PLANNER_METHOD_HOMING) {
        Plan outcome;
        if (work) {
            nh_plan_pure(request, work, pure, &outcome, log);
        } else {
            memset(&outcome, 0, sizeof outcome);
            outcome.k = request->k;
            outcome.T = request->T;
        }
        take_pure(&outcome, route);
        return true;
    }
    if (request->method == PLANNER_METHOD_ROBUST && NH_JOINTS >= NH_HOMING_ROBUST_JOINTS && work) {
        return robust_with_homing(request, work, route, pure, log);
    }
    nh_plan_route_logged(request, route, log);
    return false;
}
