#include <math.h>
#include <string.h>

#include "linalg.h"
#include "planner.h"

#if NH_COEFFICIENTS != NH_JOINTS
#error "the polynomial family needs as many coefficients as end conditions (z2..z_{N+1})"
#endif

#define PINV_RCOND 1e-13

/* Coefficients of z_c(t) for given b, and optionally their derivatives with respect to each
 * b_i (dpoly[i][c][p]). z1 = z1i + b1 t; z2 = z2i + int v2; z_{c+1} = z_{c+1,i} + b1 int z_c. */
static void chain_polynomials(const double z_start[NH_CHAIN], const double b[NH_COEFFICIENTS],
                              double poly[NH_CHAIN][NH_POLY_LEN],
                              double dpoly[NH_COEFFICIENTS][NH_CHAIN][NH_POLY_LEN]) {
    memset(poly, 0, sizeof(double) * NH_CHAIN * NH_POLY_LEN);
    if (dpoly) memset(dpoly, 0, sizeof(double) * NH_COEFFICIENTS * NH_CHAIN * NH_POLY_LEN);
    poly[0][0] = z_start[0];
    poly[0][1] = b[0];
    poly[1][0] = z_start[1];
    for (int p = 1; p < NH_COEFFICIENTS; p++) {
        poly[1][p] = b[p] / p;
        if (dpoly) dpoly[p][1][p] = 1.0 / p;
    }
    if (dpoly) dpoly[0][0][1] = 1.0;
    for (int c = 2; c < NH_CHAIN; c++) {
        poly[c][0] = z_start[c];
        for (int p = 0; p + 1 < NH_POLY_LEN; p++) {
            double integral = poly[c - 1][p] / (p + 1);
            poly[c][p + 1] = b[0] * integral;
            if (!dpoly) continue;
            dpoly[0][c][p + 1] = integral + b[0] * dpoly[0][c - 1][p] / (p + 1);
            for (int i = 1; i < NH_COEFFICIENTS; i++) {
                dpoly[i][c][p + 1] = b[0] * dpoly[i][c - 1][p] / (p + 1);
            }
        }
    }
}

static double horner(const double *coefficients, int length, double t) {
    double value = 0.0;
    for (int p = length - 1; p >= 0; p--) value = value * t + coefficients[p];
    return value;
}

void nh_chain_end(const double z_start[NH_CHAIN], const double b[NH_COEFFICIENTS], double T,
                  double z_end[NH_CHAIN], double *jacobian) {
    double poly[NH_CHAIN][NH_POLY_LEN];
    double dpoly[NH_COEFFICIENTS][NH_CHAIN][NH_POLY_LEN];
    chain_polynomials(z_start, b, poly, jacobian ? dpoly : NULL);
    for (int c = 0; c < NH_CHAIN; c++) z_end[c] = horner(poly[c], NH_POLY_LEN, T);
    if (!jacobian) return;
    for (int c = 1; c < NH_CHAIN; c++) {
        for (int i = 0; i < NH_COEFFICIENTS; i++) {
            jacobian[(c - 1) * NH_COEFFICIENTS + i] = horner(dpoly[i][c], NH_POLY_LEN, T);
        }
    }
}

static double end_error(const double z_end[NH_CHAIN], const double z_goal[NH_CHAIN],
                        double F[NH_JOINTS]) {
    double sum = 0.0;
    for (int c = 1; c < NH_CHAIN; c++) {
        F[c - 1] = z_end[c] - z_goal[c];
        sum += F[c - 1] * F[c - 1];
    }
    return sqrt(sum);
}

static void evaluate(const Plan *plan, double t, int first, int last, double z[NH_CHAIN], double *v1,
                     double *v2) {
    double clamped = t < 0.0 ? 0.0 : (t > plan->T ? plan->T : t);
    for (int c = first; c <= last; c++) z[c] = horner(plan->poly[c], NH_POLY_LEN, clamped);
    if (t < 0.0 || t > plan->T) {
        *v1 = 0.0;
        *v2 = 0.0;
        return;
    }
    *v1 = plan->b[0];
    /* v2 = dz2/dt: differentiate z2's polynomial. */
    double slope = 0.0;
    for (int p = NH_COEFFICIENTS - 1; p >= 1; p--) slope = slope * t + p * plan->poly[1][p];
    *v2 = slope;
}

void nh_plan_evaluate(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2) {
    evaluate(plan, t, 0, NH_CHAIN - 1, z, v1, v2);
}

void nh_plan_evaluate_inputs(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2) {
    evaluate(plan, t, 1, NH_CHAIN - 2, z, v1, v2);
}

/* One pass along the sampled path: the worst domain margin and the largest motor speeds.
 * Both are monotone in squares, so the loop tracks squares and takes roots once. */
static void scan_path(Plan *plan, int points) {
    double z[NH_CHAIN] = {0.0}, v1, v2, u2_squared, worst = 0.0, largest_u2_squared = 0.0;
    bool inside_somewhere = false;
    for (int i = 0; i < points; i++) {
        double t = plan->T * (double)i / (double)(points - 1);
        nh_plan_evaluate_inputs(plan, t, z, &v1, &v2);
        double here = nh_chained_scan_point(plan->k, z, v1, v2, &u2_squared);
        if (here > worst) worst = here;
        if (here < 1.0) inside_somewhere = true;
        if (u2_squared > largest_u2_squared) largest_u2_squared = u2_squared;
    }
    plan->margin = nh_margin_from_worst(worst);
    plan->max_abs_u[0] = inside_somewhere ? fabs(plan->b[0]) : 0.0; /* u1 = v1 = b1 throughout */
    plan->max_abs_u[1] = sqrt(largest_u2_squared);
}

void nh_plan_from_coefficients(const PlanRequest *request, Plan *plan) {
    double z_end[NH_CHAIN], F[NH_JOINTS];
    plan->k = request->k;
    plan->T = request->T;
    plan->s = plan->b[0] * request->T;
    chain_polynomials(request->z_start, plan->b, plan->poly, NULL);
    for (int c = 0; c < NH_CHAIN; c++) z_end[c] = horner(plan->poly[c], NH_POLY_LEN, request->T);
    plan->residual = end_error(z_end, request->z_goal, F);
    scan_path(plan, request->domain_points);
    plan->feasible = plan->converged && nh_margin_value(plan->margin) > 0.0;
}

static void plan_newton(const PlanRequest *request, Plan *plan) {
    double b[NH_COEFFICIENTS], z_end[NH_CHAIN], F[NH_JOINTS];
    double J[NH_JOINTS * NH_COEFFICIENTS], step[NH_COEFFICIENTS];
    memcpy(b, request->b_initial, sizeof b);
    plan->converged = false;
    plan->iterations = 0;
    for (int iteration = 0;; iteration++) {
        nh_chain_end(request->z_start, b, request->T, z_end, J);
        double error = end_error(z_end, request->z_goal, F);
        plan->iterations = iteration;
        if (!isfinite(error)) break;
        memcpy(plan->b, b, sizeof b);
        if (error < request->tolerance) {
            plan->converged = true;
            break;
        }
        if (iteration >= request->max_iterations) break;
        /* Eq. 9: b <- b - pinv(F'(b)) F(b) */
        nh_pinv_solve(J, NH_JOINTS, NH_COEFFICIENTS, F, step, PINV_RCOND);
        for (int i = 0; i < NH_COEFFICIENTS; i++) b[i] -= step[i];
    }
}

void nh_closed_form_cubic(const double z_start[NH_CHAIN], const double z_goal[NH_CHAIN],
                          double cubic[4]) {
    cubic[3] = z_start[1] + z_goal[1];
    cubic[2] = 12.0 * (z_start[2] - z_goal[2]);
    cubic[1] = 60.0 * (z_start[3] + z_goal[3]);
    cubic[0] = 120.0 * (z_start[4] - z_goal[4]);
}

/* Given b1, the end state is affine in (b2..b4): solve that part in the least-squares sense. */
static void solve_linear_part(const PlanRequest *request, double b1, double b[NH_COEFFICIENTS]) {
    double z_end[NH_CHAIN], F[NH_JOINTS], J[NH_JOINTS * NH_COEFFICIENTS];
    double M[NH_JOINTS * (NH_COEFFICIENTS - 1)], x[NH_COEFFICIENTS - 1];
    memset(b, 0, sizeof(double) * NH_COEFFICIENTS);
    b[0] = b1;
    nh_chain_end(request->z_start, b, request->T, z_end, J);
    end_error(z_end, request->z_goal, F);
    for (int r = 0; r < NH_JOINTS; r++) {
        for (int i = 1; i < NH_COEFFICIENTS; i++) {
            M[r * (NH_COEFFICIENTS - 1) + i - 1] = J[r * NH_COEFFICIENTS + i];
        }
    }
    nh_pinv_solve(M, NH_JOINTS, NH_COEFFICIENTS - 1, F, x, PINV_RCOND);
    for (int i = 1; i < NH_COEFFICIENTS; i++) b[i] = -x[i - 1];
}

static bool better(const Plan *candidate, const Plan *best, double tolerance) {
    bool candidate_ok = candidate->residual < tolerance, best_ok = best->residual < tolerance;
    if (candidate_ok != best_ok) return candidate_ok;
    if (!candidate_ok) return candidate->residual < best->residual;
    return nh_margin_value(candidate->margin) > nh_margin_value(best->margin);
}

#if NH_JOINTS != 4
#error "the closed form (a cubic in s) is derived for four joints"
#endif

static void plan_exact(const PlanRequest *request, Plan *plan) {
    double cubic[4], roots[3];
    nh_closed_form_cubic(request->z_start, request->z_goal, cubic);
    int count = nh_real_roots_cubic(cubic[3], cubic[2], cubic[1], cubic[0], roots);
    bool have_best = false;
    Plan candidate;
    for (int r = 0; r < count; r++) {
        memset(&candidate, 0, sizeof candidate);
        solve_linear_part(request, roots[r] / request->T, candidate.b);
        candidate.converged = true; /* provisional: decided on the residual below */
        nh_plan_from_coefficients(request, &candidate);
        if (!have_best || better(&candidate, plan, request->tolerance)) {
            *plan = candidate;
            have_best = true;
        }
    }
    if (!have_best) { /* no real root: report the zero input, whose path stays at the start */
        memset(plan, 0, sizeof *plan);
        nh_plan_from_coefficients(request, plan);
        plan->converged = false;
    } else {
        plan->converged = plan->residual < request->tolerance;
    }
    plan->iterations = 0;
    plan->root_count = count;
}

void nh_plan(const PlanRequest *request, Plan *plan) {
    memset(plan, 0, sizeof *plan);
    if (request->method == PLANNER_METHOD_EXACT) {
        plan_exact(request, plan); /* its candidates were scanned to choose among them */
    } else {
        plan_newton(request, plan);
        nh_plan_from_coefficients(request, plan);
    }
    plan->feasible = plan->converged && nh_margin_value(plan->margin) > 0.0;
}
