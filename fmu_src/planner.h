/* The paper's planner in chained form: v1 = b1, v2 = b2 + b3 t + ... + b_N t^(N-2) (Eq. 6 for
 * N = 4 joints), steered to the goal by Newton's method on Eq. 7-9 or by the closed form (a
 * polynomial of degree N-1 in s = b1 T). */
#ifndef NH_PLANNER_H
#define NH_PLANNER_H

#include <stdbool.h>

#include "chained.h"
#include "integrator.h" /* StepLog */
#include "linalg.h"     /* nh_poly_value, nh_poly_slope */

/* The paper's family has NH_COEFFICIENTS = NH_JOINTS (b1 and v2 of degree N-2); the `family`
 * method adds a term to v2. */
#define NH_MAX_COEFFICIENTS (NH_COEFFICIENTS + 1)

/* z_c(t) is a polynomial in t; z2 has degree (coefficients - 1) and each later coordinate one
 * more (z_{c+1}' = z_c v1), so the last has at most this many coefficients: */
#define NH_POLY_LEN (NH_MAX_COEFFICIENTS + NH_CHAIN - 2)

typedef struct {
    Discs discs; /* friction ratio of each disc */
    double T;
    double z_start[NH_CHAIN];
    double z_goal[NH_CHAIN]; /* z1 of the goal is unused: the planner leaves phi free */
    double b_initial[NH_COEFFICIENTS];
    double tolerance;
    int max_iterations;
    int method;        /* PLANNER_METHOD_NEWTON, _EXACT, _FAMILY, _ROBUST, _SCP or _GENTLE */
    int domain_points; /* samples of the path for the domain check, >= 2 */
    double min_sin;    /* feasible paths keep sin th1..th3 >= this (the joint clearance's sine) */
    /* Verification on the plant (Eq. 2), by the route planner: */
    double q_start[NH_STATES];
    double q_goal[NH_STATES];
    double end_error_limit;      /* a feasible plan brings every joint this close (rad) */
    double integrator_tolerance; /* of the verifying integration */
    double integrator_max_step;
    double u_limit[2]; /* motor speed limits (rad/s; 0: none): the gentle method's yardstick */
    /* Only whether the plan is feasible matters (a via leg): the fine domain scan stops at the
     * first sample past the clearance, and an infeasible plan's margin is left unset. */
    bool feasibility_only;
} PlanRequest;

typedef struct {
    Discs discs;
    double T;
    int coefficients;                 /* how many of b are used: v1 = b1, v2 = b2 + b3 t + ... */
    double b[NH_MAX_COEFFICIENTS];
    double s;        /* b1 T */
    double residual; /* |z(T) - z_goal| over z2..z_{N+1} */
    int iterations;
    int root_count;
    bool converged;
    bool feasible;
    bool verified;    /* the plant was integrated under the plan (only plans inside the domain) */
    double end_error; /* then: its largest joint error at T (rad); negative: integration failed */
    double q_end[NH_STATES]; /* then: the plant at T under the plan */
    DomainMargin margin;
    double max_abs_u[2]; /* largest |u1|, |u2| over the sampled path (inside the domain) */
    double poly[NH_CHAIN][NH_POLY_LEN]; /* z_c(t) = sum_p poly[c][p] t^p */
} Plan;


/* Golden-section search for the smallest cost(context, x) on [low, high] in `steps` steps
 * after the first two evaluations. Returns the smallest cost seen among the last pair and
 * writes its x (on a tie, the upper point of the pair). */
double nh_golden_minimise(double (*cost)(void *context, double x), void *context, double low,
                          double high, int steps, double *x_best);

/* Whether the byte behind a bool restored from outside is 0 or 1. */
bool nh_bool_bytes_valid(const bool *flag);

/* Plan from the request. Never fails: the outcome is in converged, feasible and margin. */
void nh_plan(const PlanRequest *request, Plan *plan);

/* A path of polynomial segments joined at via configurations (continuous joint angles). */
#define NH_MAX_SEGMENTS 64 /* scp: one per interval of its input; two scp legs via a configuration */

typedef struct {
    int count;
    Discs discs;
    double T;                        /* the whole horizon */
    double offset[NH_MAX_SEGMENTS];  /* when each segment starts */
    Plan segment[NH_MAX_SEGMENTS];   /* each in its own time, 0 .. segment[i].T */
    Plan outcome;                    /* for reporting: b of the first segment; s summed; the worst
                                      * residual and margin; converged and feasible of all */
} Route;

/* Plan a route: one segment for newton, exact and family, SCP_INTERVALS for scp; for robust,
 * the family, else the closed form, else scp's likeliest excursions, else two legs (family or
 * scp) through a via configuration (a grid's, then the midpoint pulled toward 90 deg), else
 * scp's other excursions. */
void nh_plan_route(const PlanRequest *request, Route *route);

/* nh_plan_route, every verification of a candidate logging its integrator steps into log (the
 * last one verified stays there: the route returned need not be that one, see verify.h). */
void nh_plan_route_logged(const PlanRequest *request, Route *route, StepLog *log);

/* Whether the plan's, or the route's, largest speeds keep within request->u_limit (where set). */
bool nh_plan_within_limits(const PlanRequest *request, const Plan *plan);
bool nh_route_within_limits(const PlanRequest *request, const Route *route);

/* The shortest horizon within request->u_limit for the plan's path (planned over request->T):
 * T scaled by its fastest motor's share of its limit (every speed scales as 1 / T along a path
 * in z, and along a homing route whose durations scale alike); T itself without limits. */
double nh_plan_shortest_horizon(const PlanRequest *request, const Plan *plan);

/* Whether restored bytes can be a route: bools 0 or 1, counts within their arrays. */
bool nh_route_consistent(const Route *route);

/* Fill route->outcome from the segments: b of the first; s summed; the worst residual and
 * margin; the largest speeds; converged and feasible of all. */
void nh_route_summarise(Route *route);

/* The route at time t (0 .. T) in chained coordinates and its inputs, as nh_plan_evaluate. */
void nh_route_evaluate(const Route *route, double t, double z[NH_CHAIN], double *v1, double *v2);
void nh_route_evaluate_inputs(const Route *route, double t, double z[NH_CHAIN], double *v1, double *v2);

/* Segment i's chained coordinates z2..zN and inputs at route time t, on its own polynomial also
 * at and a rounding past its end (t clamped to the segment), where nh_route_evaluate_inputs
 * already reads the next segment: what an integrator step that lands on the joint must see, or
 * its last stages would carry the next segment's commands (a jump at a via configuration) into
 * this one. Zero for no segment i. */
void nh_route_evaluate_segment_inputs(const Route *route, int i, double t, double z[NH_CHAIN], double *v1,
                                      double *v2);

/* Fill plan->poly, residual, margin and feasible for coefficients already in plan->b. */
void nh_plan_from_coefficients(const PlanRequest *request, Plan *plan);

/* The plan at time t (clamped to [0, T]) in chained coordinates, with its inputs v1, v2
 * (zero outside [0, T]: the plan is over). */
void nh_plan_evaluate(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2);

/* The size of the terms that make z2..z_{N+1} at T: max over c of sum_p |poly[c][p]| T^p. Their
 * rounding, a few ulps of this, is as close as any evaluation of the plan can come to a goal. */
double nh_plan_magnitude(const Plan *plan);

/* Like nh_plan_evaluate, but only z2..zN (the coordinates Eq. 10 and the input transform
 * read; z1 = phi and z_{N+1} = th_N are left untouched): the hot path of planned mode. */
void nh_plan_evaluate_inputs(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2);

/* Eq. 8 (generalised to `count` coefficients): the state reached at T from z_start under b; the
 * Jacobian d z_c(T) / d b_i (c = 2..N+1, row-major NH_JOINTS x count) when jacobian != NULL. */
void nh_chain_end(const double z_start[NH_CHAIN], const double *b, int count, double T,
                  double z_end[NH_CHAIN], double *jacobian);

/* Coefficients (of s^0 .. s^N, N = NH_JOINTS - 1) of the closed form's polynomial in s = b1 T,
 * whose real roots are the paper's plans (docs/planners.md derives it):
 * sum_{m=0..N} (N+m)! / ((N-m)! m!) s^(N-m) (z_{m+2,i} + (-1)^(m+N+1) z_{m+2,f});
 * for four joints s^3 (z2i + z2f) + 12 s^2 (z3i - z3f) + 60 s (z4i + z4f) + 120 (z5i - z5f). */
void nh_closed_form_polynomial(const double z_start[NH_CHAIN], const double z_goal[NH_CHAIN],
                               double polynomial[NH_JOINTS]);

#endif
