/* The homing planner (homing.h) among the FMU's planners: a route of pure motions from the
 * request's start to its goal, timed over its horizon (pure.h) and verified on the plant like
 * every plan, its outcome summarised in a Plan as the polynomial planners' is. And the choice
 * between the two kinds of route: the `homing` method, and robust's fallback for five joints
 * and more, where the polynomial routes rarely keep the joints inside the clearance. FMI-free. */
#ifndef NH_PURE_PLAN_H
#define NH_PURE_PLAN_H

#include <stdbool.h>

#include "planner.h"
#include "pure.h"

/* Robust tries a homing route from this many joints on (for four, its polynomial routes plan
 * every pair: they stay as they are). */
#define NH_HOMING_ROBUST_JOINTS 5

/* Homing routes are verified and stepped at this fraction of integrator_tolerance: their hundreds
 * of short motions add the local errors up (at 1e-12 itself, 2 of 300 six-joint routes ended
 * 1e-8 to 3e-8 rad from the goal). */
#define NH_PURE_TOLERANCE_FACTOR 0.1

typedef struct {
    PureRoute route;
    PureTiming timing;
} PurePlan;

/* The integrator tolerance that homing routes are verified and stepped at. */
double nh_pure_integrator_tolerance(double integrator_tolerance);

/* A homing route for the request, timed over request->T within request->u_limit (both motors at
 * 1 rad/s where unset: the durations then follow the amounts), verified on the plant. outcome:
 * coefficients 0; s the net wheel travel; residual the planned route's own miss at the goal;
 * margin the smallest clearance along its sampled paths and at the verification's steps;
 * max_abs_u the peak speeds; converged when a route was found, feasible when it also ends
 * within end_error_limit and keeps the clearance on the plant. log as nh_pure_plant_error's. */
void nh_plan_pure(const PlanRequest *request, HomingWork *work, PurePlan *pure, Plan *outcome, StepLog *log);

/* Plan with the request's method: a polynomial route into route, or (returns true) a homing
 * route into pure, with route->count 0 and route->outcome its summary. For robust with
 * NH_HOMING_ROBUST_JOINTS joints or more: the family, the closed form, a homing route, then the
 * rest of robust's stages; the first verified route within the speed limits is taken, else the
 * first verified one. work NULL: no homing (the homing method then plans nothing). */
bool nh_plan_any(const PlanRequest *request, HomingWork *work, Route *route, PurePlan *pure, StepLog *log);

#endif
