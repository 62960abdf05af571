#include <math.h>
#include <string.h>

#include "pure_plan.h"

/* The clearance of the closest joint, `room` (rad) inside the bounds at asin(min_sin), as the
 * polynomial planners measure it: its sine, and the slack 1 - |cos| of Eq. 10's arguments. */
static DomainMargin margin_of(double min_sin, double room) {
    double closest = fmin(asin(fmin(fmax(min_sin, 0.0), 1.0)) + room, 0.5 * 3.14159265358979323846);
    return (DomainMargin){.min_sin = sin(closest), .min_slack = 1.0 - cos(closest)};
}

void nh_plan_pure(const PlanRequest *request, HomingWork *work, PurePlan *pure, Plan *outcome) {
    memset(outcome, 0, sizeof *outcome);
    outcome->discs = request->discs;
    outcome->T = request->T;
    double room = nh_plan_homing(&request->discs, request->q_start, request->q_goal, request->min_sin,
                                 NH_PURE_FLOW_TOLERANCE, work, &pure->route);
    double limits[2];
    for (int motor = 0; motor < 2; motor++) limits[motor] = request->u_limit[motor] > 0.0 ? request->u_limit[motor] : 1.0;
    nh_pure_time(&pure->route, request->T, limits, &pure->timing);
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
    PureCursor plant;
    nh_pure_cursor_start(&plant, request->q_start);
    outcome->verified = true;
    outcome->end_error = -1.0;
    if (nh_pure_configuration(&request->discs, &pure->route, &pure->timing, request->T, &plant, outcome->q_end)) {
        outcome->end_error = 0.0;
        for (int j = 1; j < NH_STATES; j++) {
            outcome->end_error = fmax(outcome->end_error, fabs(outcome->q_end[j] - request->q_goal[j]));
        }
    }
    outcome->feasible = outcome->end_error >= 0.0 && outcome->end_error <= request->end_error_limit &&
                        outcome->margin.min_sin >= request->min_sin;
}

static bool usable(const Plan *plan) { return plan->converged && plan->feasible; }

/* The pure plan as the route's outcome, with no polynomial segment. */
static void take_pure(const Plan *outcome, Route *route) {
    memset(route, 0, sizeof *route);
    route->discs = outcome->discs;
    route->T = outcome->T;
    route->outcome = *outcome;
}

static bool robust_with_homing(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure,
                               StepLog *log) {
    if (NH_JOINTS <= NH_FAMILY_FIRST_JOINTS) {
        PlanRequest family = *request;
        family.method = PLANNER_METHOD_FAMILY;
        nh_plan_route_logged(&family, route, log);
        if (usable(&route->outcome) && nh_plan_within_limits(request, &route->outcome)) return false;
    }
    Plan outcome;
    nh_plan_pure(request, work, pure, &outcome);
    if (usable(&outcome) && nh_plan_within_limits(request, &outcome)) { /* always so without limits */
        if (log) log->count = 0, log->overflowed = 0;
        take_pure(&outcome, route);
        return true;
    }
    /* Over the limits, or no homing route: robust's polynomial stages (the family among them)
     * look for a route within the limits, and else the one that needs the shorter horizon wins
     * (a homing route's hundreds of motions often need more: 25.6 against 10.6 s for a seeded
     * five-joint pair at 9 and 7 rad/s). */
    nh_plan_route_logged(request, route, log);
    bool polynomial = usable(&route->outcome);
    if (!usable(&outcome) ||
        (polynomial && nh_plan_shortest_horizon(request, &route->outcome) <= nh_plan_shortest_horizon(request, &outcome))) {
        pure->route.count = pure->timing.count = 0;
        return false;
    }
    if (log) log->count = 0, log->overflowed = 0;
    take_pure(&outcome, route);
    return true;
}

bool nh_plan_any(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure, StepLog *log) {
    pure->route.count = 0;
    pure->timing.count = 0;
    if (request->method == PLANNER_METHOD_HOMING) {
        Plan outcome;
        if (log) log->count = 0, log->overflowed = 0;
        if (work) {
            nh_plan_pure(request, work, pure, &outcome);
        } else {
            memset(&outcome, 0, sizeof outcome);
            outcome.discs = request->discs;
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
