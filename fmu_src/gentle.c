#include <math.h>
#include <string.h>

#include "gentle.h"
#include "linalg.h"

/* v2 = c0 + c1 t + c2 t^2 + c3 t^3 on each leg (fewer where a plan holds fewer: two and three
 * joints); eight unknowns meet up to eight end conditions in the least-norm sense */
#define LEG_COEFFICIENTS (NH_MAX_COEFFICIENTS - 1 < 4 ? NH_MAX_COEFFICIENTS - 1 : 4)
#define LEG_COUNT (LEG_COEFFICIENTS + 1) /* with b1 */
#define UNKNOWNS (2 * LEG_COEFFICIENTS)
#if UNKNOWNS > NH_LINALG_MAX || NH_JOINTS > NH_LINALG_MAX
#error "the gentle planner's least-norm solve is NH_JOINTS x UNKNOWNS within NH_LINALG_MAX"
#endif
#define AMPLITUDE_SMALLEST 0.05 /* rad of phi */
#define AMPLITUDE_LARGEST 12.0
#define AMPLITUDE_STEPS 20      /* of each sign, geometric */
#define SEARCH_POINTS 61        /* samples of each leg while searching */
#define REFINE_STEPS 10         /* golden-section steps */
#define PINV_RCOND 1e-13
#define REFINE_PASSES 2

typedef struct {
    double cost; /* INFINITY: misses the goal or the clearance */
    Route route;
} Candidate;

/* A leg's coefficients: b1, then v2's in t (the unknowns x are scaled by the leg's duration so
 * that the least norm weighs every power of t alike). */
static void leg_coefficients(double b1, const double *x, double half, double b[NH_MAX_COEFFICIENTS]) {
    memset(b, 0, sizeof(double) * NH_MAX_COEFFICIENTS);
    b[0] = b1;
    double scale = 1.0;
    for (int p = 0; p < LEG_COEFFICIENTS; p++) {
        b[p + 1] = x[p] / scale;
        scale *= half;
    }
}

/* z2..z_{N+1} at the end of both legs, minus the goal's. */
static void miss(const PlanRequest *request, double amplitude, const double x[UNKNOWNS], double F[NH_JOINTS]) {
    double half = 0.5 * request->T, b1 = amplitude / half, b[NH_MAX_COEFFICIENTS];
    double z_mid[NH_CHAIN], z_end[NH_CHAIN];
    leg_coefficients(b1, x, half, b);
    nh_chain_end(request->z_start, b, LEG_COUNT, half, z_mid, NULL);
    leg_coefficients(-b1, x + LEG_COEFFICIENTS, half, b);
    nh_chain_end(z_mid, b, LEG_COUNT, half, z_end, NULL);
    for (int c = 1; c < NH_CHAIN; c++) F[c - 1] = z_end[c] - request->z_goal[c];
}

static double speed_cost(const PlanRequest *request, const Plan *plan) {
    double l1 = request->u_limit[0] > 0.0 ? request->u_limit[0] : 1.0;
    double l2 = request->u_limit[1] > 0.0 ? request->u_limit[1] : 1.0;
    return fmax(plan->max_abs_u[0] / l1, plan->max_abs_u[1] / l2);
}

/* The least-norm route for an amplitude, its legs scanned at `points` samples. */
static void candidate(const PlanRequest *request, double amplitude, int points, Candidate *out) {
    double F0[NH_JOINTS], F[NH_JOINTS], M[NH_JOINTS * UNKNOWNS], x[UNKNOWNS] = {0.0};
    miss(request, amplitude, x, F0);
    for (int i = 0; i < UNKNOWNS; i++) { /* the map is affine: its columns from unit steps */
        x[i] = 1.0;
        miss(request, amplitude, x, F);
        x[i] = 0.0;
        for (int r = 0; r < NH_JOINTS; r++) M[r * UNKNOWNS + i] = F[r] - F0[r];
    }
    double step[UNKNOWNS];
    nh_pinv_solve(M, NH_JOINTS, UNKNOWNS, F0, step, PINV_RCOND);
    for (int i = 0; i < UNKNOWNS; i++) x[i] = -step[i];
    /* The map is affine, so one solve would do but for rounding, which the long chain of
     * integrals amplifies: refine on the remaining miss. */
    for (int pass = 0; pass < REFINE_PASSES; pass++) {
        miss(request, amplitude, x, F);
        nh_pinv_solve(M, NH_JOINTS, UNKNOWNS, F, step, PINV_RCOND);
        for (int i = 0; i < UNKNOWNS; i++) x[i] -= step[i];
    }

    Route *route = &out->route;
    memset(route, 0, sizeof *route);
    double half = 0.5 * request->T, b1 = amplitude / half;
    PlanRequest leg = *request;
    leg.T = half;
    leg.domain_points = points;
    route->count = 2;
    route->discs = request->discs;
    route->T = request->T;
    route->offset[1] = half;
    double z[NH_CHAIN], v1, v2;
    for (int i = 0; i < 2; i++) {
        Plan *plan = &route->segment[i];
        plan->coefficients = LEG_COUNT;
        leg_coefficients(i == 0 ? b1 : -b1, x + i * LEG_COEFFICIENTS, half, plan->b);
        if (i == 0) {
            nh_chain_end(request->z_start, plan->b, LEG_COUNT, half, leg.z_goal, NULL);
        } else {
            nh_plan_evaluate(&route->segment[0], half, z, &v1, &v2);
            memcpy(leg.z_start, z, sizeof leg.z_start);
            memcpy(leg.z_goal, request->z_goal, sizeof leg.z_goal);
        }
        plan->converged = true; /* decided on the residual below */
        nh_plan_from_coefficients(&leg, plan);
        plan->converged = plan->residual < request->tolerance;
        plan->feasible = plan->feasible && plan->converged;
    }
    nh_route_summarise(route);
    route->outcome.s = fabs(amplitude) * 2.0; /* the friction wheel's travel, out and back */
    out->cost = route->outcome.feasible ? speed_cost(request, &route->outcome) : INFINITY;
}

/* The index of the smallest finite cost (the first of equals), -1 if none is finite. */
static int cheapest(const double *costs, int count) {
    int chosen = -1;
    for (int i = 0; i < count; i++) {
        if (isfinite(costs[i]) && (chosen < 0 || costs[i] < costs[chosen])) chosen = i;
    }
    return chosen;
}

typedef struct {
    const PlanRequest *request;
    double sign;
    Candidate *trial;
} AmplitudeSearch;

static double amplitude_cost(void *context, double magnitude) {
    AmplitudeSearch *search = context;
    candidate(search->request, search->sign * magnitude, SEARCH_POINTS, search->trial);
    return search->trial->cost;
}

bool nh_plan_gentle(const PlanRequest *request, Route *route) {
    double amplitudes[2 * AMPLITUDE_STEPS], costs[2 * AMPLITUDE_STEPS];
    double ratio = pow(AMPLITUDE_LARGEST / AMPLITUDE_SMALLEST, 1.0 / (AMPLITUDE_STEPS - 1));
    Candidate trial, best;
    int count = 0, chosen;
    for (int i = 0; i < AMPLITUDE_STEPS; i++) {
        double a = AMPLITUDE_SMALLEST * pow(ratio, i);
        amplitudes[count++] = a;
        amplitudes[count++] = -a;
    }
    for (int i = 0; i < count; i++) {
        candidate(request, amplitudes[i], SEARCH_POINTS, &trial);
        costs[i] = trial.cost;
    }
    chosen = cheapest(costs, count);
    int tried = count;
    if (chosen < 0) { /* report the smallest amplitude's attempt */
        candidate(request, amplitudes[0], request->domain_points, &best);
        *route = best.route;
        route->outcome.feasible = false;
        route->outcome.iterations = tried;
        return false;
    }
    /* Golden section on |a| between the grid neighbours of the same sign (the grid alternates
     * signs, so they sit two places away). */
    double a0 = amplitudes[chosen], sign = a0 > 0.0 ? 1.0 : -1.0;
    double best_a = a0, best_cost = costs[chosen], refined;
    AmplitudeSearch search = {request, sign, &trial};
    double refined_cost = nh_golden_minimise(amplitude_cost, &search, fabs(a0) / ratio, fabs(a0) * ratio,
                                             REFINE_STEPS, &refined);
    tried += 2 + REFINE_STEPS;
    if (refined_cost < best_cost) best_a = sign * refined;
    /* The fine scan decides; a narrow stretch out of the clearance that the coarse one missed
     * sends the search back to the grid's next cheapest amplitude. */
    candidate(request, best_a, request->domain_points, &best);
    for (int attempt = 0; attempt < 3 && !isfinite(best.cost); attempt++) {
        costs[chosen] = INFINITY;
        chosen = cheapest(costs, count);
        if (chosen < 0) break;
        candidate(request, amplitudes[chosen], request->domain_points, &best);
        tried++;
    }
    *route = best.route;
    route->outcome.iterations = tried;
    return isfinite(best.cost);
}
