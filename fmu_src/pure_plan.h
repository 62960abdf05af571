/* The homing planner (homing.h) among the FMU's planners: a route of pure motions from the
 * request's start to its goal, timed over its horizon (pure.h) and verified on the plant, its
 * outcome summarised in a Plan as the polynomial planners' is. And the choice between the two
 * kinds of route: the `homing` method, and robust for five joints and more, where the
 * polynomial routes rarely keep the joints inside the clearance.
 *
 * Verification: under a pure motion's command u(t) = a s'(r) / D the plant's equations are
 * solved exactly by q(t) = flow(a s(r)) (the chain rule: the flow of the moving motor's field,
 * reparametrised), so the plant is integrated by the exact flows (flow.c, Taylor series to
 * 1e-13 a step) from the start to T, the very integration planned-mode stepping samples
 * (nh_pure_configuration). A DOP853 integration in time of the same equations took four times
 * the planning itself (2.2 against 0.44 ms for five joints) and ended up to 3e-8 rad off
 * through its own error on the hundreds of short motions. FMI-free. */
#ifndef NH_PURE_PLAN_H
#define NH_PURE_PLAN_H

#include <stdbool.h>

#include "planner.h"
#include "pure.h"

/* Robust tries a homing route from this many joints on (for four, its polynomial routes plan
 * every pair: they stay as they are)... */
#define NH_HOMING_ROBUST_JOINTS 5
/* ... after the family's route up to this many: one smooth segment runs within T where a homing
 * route takes twice as long through the motors, and the family plans 13.5% of five-joint pairs
 * (at a median 0.54 ms) but none of 200 six-joint ones. */
#define NH_FAMILY_FIRST_JOINTS 5

typedef struct {
    PureRoute route;
    PureTiming timing;
} PurePlan;

/* A homing route for the request, timed over request->T within request->u_limit (both motors at
 * 1 rad/s where unset: the durations then follow the amounts), verified on the plant. outcome:
 * coefficients 0; s the net wheel travel; residual the planner's own replay's miss at the goal;
 * margin the smallest clearance along its sampled paths; max_abs_u the peak speeds; end_error
 * and q_end the plant at T; converged when a route was found, feasible when it also ends within
 * end_error_limit and keeps the clearance. */
void nh_plan_pure(const PlanRequest *request, HomingWork *work, PurePlan *pure, Plan *outcome);

/* Plan with the request's method: a polynomial route into route, or (returns true) a homing
 * route into pure, with route->count 0 and route->outcome its summary. For robust with
 * NH_HOMING_ROBUST_JOINTS joints or more: the family's route (up to NH_FAMILY_FIRST_JOINTS) if it
 * keeps the speed limits, else a homing route that does (every one without limits), else robust's
 * polynomial stages; with none within the limits, the route that needs the shorter horizon.
 * work NULL: no homing (the homing method then plans nothing). log: the polynomial verifications' steps, as nh_plan_route_logged's (emptied for a
 * homing route). */
bool nh_plan_any(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure, StepLog *log);

#endif
