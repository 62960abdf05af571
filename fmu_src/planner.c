#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "linalg.h"
#include "planner.h"
#include "gentle.h"
#include "scp.h"
#include "verify.h"

#if NH_COEFFICIENTS != NH_JOINTS
#error "the polynomial family needs as many coefficients as end conditions (z2..z_{N+1})"
#endif

#define PINV_RCOND 1e-13

/* Coefficients of z_c(t) for given b (count of them), and optionally their derivatives with
 * respect to each b_i (dpoly[i][c][p]). z1 = z1i + b1 t; z2 = z2i + int v2 with
 * v2 = b2 + b3 t + ...; z_{c+1} = z_{c+1,i} + b1 int z_c. */
static void chain_polynomials(const double z_start[NH_CHAIN], const double *b, int count,
                              double poly[NH_CHAIN][NH_POLY_LEN],
                              double dpoly[NH_MAX_COEFFICIENTS][NH_CHAIN][NH_POLY_LEN]) {
    memset(poly, 0, sizeof(double) * NH_CHAIN * NH_POLY_LEN);
    if (dpoly) memset(dpoly, 0, sizeof(double) * NH_MAX_COEFFICIENTS * NH_CHAIN * NH_POLY_LEN);
    poly[0][0] = z_start[0];
    poly[0][1] = b[0];
    poly[1][0] = z_start[1];
    for (int p = 1; p < count; p++) {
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
            for (int i = 1; i < count; i++) {
                dpoly[i][c][p + 1] = b[0] * dpoly[i][c - 1][p] / (p + 1);
            }
        }
    }
}

/* How many coefficients z_c's polynomial can have: z1 is linear, z2 has the degree of v2 plus
 * one, and each later coordinate one more (the rest of poly[c] is zero). */
static int poly_length(int coefficients, int c) {
    int length = c == 0 ? 2 : coefficients + c - 1;
    return length < NH_POLY_LEN ? length : NH_POLY_LEN;
}

double nh_golden_minimise(double (*cost)(void *context, double x), void *context, double low,
                          double high, int steps, double *x_best) {
    const double golden = 0.6180339887498949;
    double a = high - golden * (high - low), b = low + golden * (high - low);
    double cost_a = cost(context, a), cost_b = cost(context, b);
    for (int i = 0; i < steps; i++) {
        if (cost_a < cost_b) {
            high = b, b = a, cost_b = cost_a;
            a = high - golden * (high - low);
            cost_a = cost(context, a);
        } else {
            low = a, a = b, cost_a = cost_b;
            b = low + golden * (high - low);
            cost_b = cost(context, b);
        }
    }
    *x_best = cost_a < cost_b ? a : b;
    return fmin(cost_a, cost_b);
}

bool nh_bool_bytes_valid(const bool *flag) {
    unsigned char byte; /* read as bytes: loading a bool that is neither 0 nor 1 is undefined */
    memcpy(&byte, flag, 1);
    return byte <= 1;
}

static bool plan_flags_valid(const Plan *plan) {
    return nh_bool_bytes_valid(&plan->converged) && nh_bool_bytes_valid(&plan->feasible) &&
           nh_bool_bytes_valid(&plan->verified);
}

bool nh_route_consistent(const Route *route) {
    if (!plan_flags_valid(&route->outcome)) return false;
    for (int i = 0; i < NH_MAX_SEGMENTS; i++) {
        if (!plan_flags_valid(&route->segment[i])) return false;
    }
    if (route->count < 0 || route->count > NH_MAX_SEGMENTS) return false;
    for (int i = 0; i < route->count; i++) {
        int coefficients = route->segment[i].coefficients;
        if (coefficients < 0 || coefficients > NH_MAX_COEFFICIENTS) return false;
    }
    return true;
}

void nh_chain_end(const double z_start[NH_CHAIN], const double *b, int count, double T,
                  double z_end[NH_CHAIN], double *jacobian) {
    double poly[NH_CHAIN][NH_POLY_LEN];
    double dpoly[NH_MAX_COEFFICIENTS][NH_CHAIN][NH_POLY_LEN];
    chain_polynomials(z_start, b, count, poly, jacobian ? dpoly : NULL);
    for (int c = 0; c < NH_CHAIN; c++) z_end[c] = nh_poly_value(poly[c], NH_POLY_LEN, T);
    if (!jacobian) return;
    for (int c = 1; c < NH_CHAIN; c++) {
        for (int i = 0; i < count; i++) {
            jacobian[(c - 1) * count + i] = nh_poly_value(dpoly[i][c], NH_POLY_LEN, T);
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

/* z_first..z_last at t, for plans of `coefficients` coefficients. Inline with a constant count,
 * every length is a constant and the Horner loops unroll: the scans and the verifying
 * integration evaluate the inputs z2..z_N at every sample. */
static inline void chain_values(const Plan *plan, int coefficients, double t, int first, int last,
                                double z[NH_CHAIN]) {
    for (int c = first; c <= last; c++) z[c] = nh_poly_value(plan->poly[c], poly_length(coefficients, c), t);
}

static void evaluate(const Plan *plan, double t, int first, int last, double z[NH_CHAIN], double *v1,
                     double *v2) {
    double clamped = t < 0.0 ? 0.0 : (t > plan->T ? plan->T : t);
    bool inputs = first == 1 && last == NH_CHAIN - 2;
    if (inputs && plan->coefficients == NH_COEFFICIENTS) {
        chain_values(plan, NH_COEFFICIENTS, clamped, 1, NH_CHAIN - 2, z); /* newton, exact */
    } else if (inputs && plan->coefficients == NH_MAX_COEFFICIENTS) {
        chain_values(plan, NH_MAX_COEFFICIENTS, clamped, 1, NH_CHAIN - 2, z); /* family */
    } else {
        chain_values(plan, plan->coefficients, clamped, first, last, z);
    }
    if (t < 0.0 || t > plan->T) {
        *v1 = 0.0;
        *v2 = 0.0;
        return;
    }
    *v1 = plan->b[0];
    /* v2 = dz2/dt: differentiate z2's polynomial. */
    *v2 = nh_poly_slope(plan->poly[1], plan->coefficients, t);
}

double nh_plan_magnitude(const Plan *plan) {
    double largest = 0.0;
    for (int c = 1; c < NH_CHAIN; c++) {
        double sum = 0.0, power = 1.0;
        for (int p = 0; p < poly_length(plan->coefficients, c); p++, power *= plan->T) {
            sum += fabs(plan->poly[c][p]) * power;
        }
        largest = fmax(largest, sum);
    }
    return largest;
}

void nh_plan_evaluate(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2) {
    evaluate(plan, t, 0, NH_CHAIN - 1, z, v1, v2);
}

void nh_plan_evaluate_inputs(const Plan *plan, double t, double z[NH_CHAIN], double *v1, double *v2) {
    evaluate(plan, t, 1, NH_CHAIN - 2, z, v1, v2);
}

/* Sample `position` of a scan's order: every SCAN_STRIDE-th sample first, since a bad stretch
 * shows in a few samples, then the rest in order. */
#define SCAN_STRIDE 8

static int scan_sample(int position, int points) {
    int coarse = (points - 1) / SCAN_STRIDE + 1;
    if (position < coarse) return position * SCAN_STRIDE;
    int rest = position - coarse;
    return rest / (SCAN_STRIDE - 1) * SCAN_STRIDE + rest % (SCAN_STRIDE - 1) + 1;
}

/* z2..z_{N-1} and v2 at NH_SCAN_WIDTH times in [0, T]: nh_plan_evaluate_inputs at each time, to
 * the bit (the same Horner steps per lane), with the lanes' chains of multiply-adds interleaved. */
static void evaluate_inputs_lanes(const Plan *plan, const double t[NH_SCAN_WIDTH], double z[NH_SCAN_WIDTH][NH_CHAIN],
                                  double v2[NH_SCAN_WIDTH]) {
    double value[NH_SCAN_WIDTH];
    for (int c = 1; c <= NH_CHAIN - 2; c++) {
        const double *poly = plan->poly[c];
        for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) value[lane] = 0.0;
        for (int p = poly_length(plan->coefficients, c) - 1; p >= 0; p--) {
            for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) value[lane] = value[lane] * t[lane] + poly[p];
        }
        for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) z[lane][c] = value[lane];
    }
    for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) value[lane] = 0.0; /* v2 = dz2/dt */
    for (int p = plan->coefficients - 1; p >= 1; p--) {
        for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) value[lane] = value[lane] * t[lane] + p * plan->poly[1][p];
    }
    for (int lane = 0; lane < NH_SCAN_WIDTH; lane++) v2[lane] = value[lane];
}

/* Sample i of `points` over [0, T]; the last is T itself. (T (points - 1) / (points - 1) can
 * round an ulp past T, where the commands are zero: the scans then missed the end's speed, and
 * a plan fastest at its end reported too low a largest u2 and too short a horizon_min.) */
static double sample_time(const Plan *plan, int i, int points) {
    return i == points - 1 ? plan->T : plan->T * (double)i / (double)(points - 1);
}

/* The samples of a plan's path in the scan's order, NH_SCAN_WIDTH at a time: the worst squared
 * cosine and the largest squared u2 (and whether any sample is inside the domain). Both are
 * monotone in squares, so no root is taken. With a finite give_up the scan stops at the first
 * sample whose squared cosine reaches it (a candidate that can no longer win) and returns that;
 * a scan that finishes gives the same result in any order. */
static double scan_samples(const Plan *plan, int points, double give_up, double *largest_u2_squared,
                           bool *inside_somewhere) {
    double z[NH_SCAN_WIDTH][NH_CHAIN] = {{0.0}}, t[NH_SCAN_WIDTH], v1[NH_SCAN_WIDTH], v2[NH_SCAN_WIDTH];
    double here[NH_SCAN_WIDTH], u1[NH_SCAN_WIDTH], u2[NH_SCAN_WIDTH], worst = 0.0;
    for (int p = 0; p < NH_SCAN_WIDTH; p++) v1[p] = plan->b[0]; /* u1 = v1 = b1 over [0, T] */
    *largest_u2_squared = 0.0;
    *inside_somewhere = false;
    for (int position = 0; position < points; position += NH_SCAN_WIDTH) {
        int lanes = points - position < NH_SCAN_WIDTH ? points - position : NH_SCAN_WIDTH;
        for (int p = 0; p < NH_SCAN_WIDTH; p++) { /* the last lanes repeat the last sample */
            int i = scan_sample(position + (p < lanes ? p : lanes - 1), points);
            t[p] = sample_time(plan, i, points);
        }
        evaluate_inputs_lanes(plan, t, z, v2);
        nh_chained_motor_inputs_lanes(&plan->discs, z, v1, v2, here, u1, u2);
        for (int p = 0; p < lanes; p++) {
            if (here[p] > worst) {
                worst = here[p];
                /* (an unbounded give_up never stops: a sample off the scale, worst = inf,
                 * must still leave the margin it makes) */
                if (give_up < INFINITY && worst >= give_up) return worst;
            }
            if (here[p] < 1.0) *inside_somewhere = true;
            if (u2[p] * u2[p] > *largest_u2_squared) *largest_u2_squared = u2[p] * u2[p];
        }
    }
    return worst;
}

/* One pass along the sampled path: the worst domain margin and the largest motor speeds, set in
 * the plan unless the scan gives up (see scan_samples). Returns the worst squared cosine. */
static double scan_path(Plan *plan, int points, double give_up) {
    if (points < 2) points = 2;
    double largest_u2_squared;
    bool inside_somewhere;
    double worst = scan_samples(plan, points, give_up, &largest_u2_squared, &inside_somewhere);
    if (give_up < INFINITY && worst >= give_up) return worst;
    plan->margin = nh_margin_from_worst(worst);
    plan->max_abs_u[0] = inside_somewhere ? fabs(plan->b[0]) : 0.0; /* u1 = v1 = b1 throughout */
    plan->max_abs_u[1] = sqrt(largest_u2_squared);
    return worst;
}

/* Converged, inside Eq. 10's domain at every sample, and clear of the singular joint angles by
 * the requested clearance. */
static bool within_domain(const PlanRequest *request, const Plan *plan) {
    return plan->converged && nh_margin_value(plan->margin) > 0.0 &&
           plan->margin.min_sin >= request->min_sin;
}

/* Polynomials and residual for coefficients in plan->b (no scan of the path). */
static void fill_path(const PlanRequest *request, Plan *plan) {
    double z_end[NH_CHAIN], F[NH_JOINTS];
    plan->discs = request->discs;
    plan->T = request->T;
    plan->s = plan->b[0] * request->T;
    chain_polynomials(request->z_start, plan->b, plan->coefficients, plan->poly, NULL);
    for (int c = 0; c < NH_CHAIN; c++) z_end[c] = nh_poly_value(plan->poly[c], NH_POLY_LEN, request->T);
    plan->residual = end_error(z_end, request->z_goal, F);
}

/* Polynomials, residual and the margin over `points` samples, for coefficients in plan->b.
 * With request->feasibility_only the scan stops at the first sample whose squared cosine shows
 * the clearance broken (on the slowest tracked pairs, whose via legs mostly fail, the legs'
 * full fine scans were a sixth of the planning); such a plan is infeasible, its margin unset. */
static void evaluate_plan(const PlanRequest *request, Plan *plan, int points) {
    fill_path(request, plan);
    if (request->feasibility_only && plan->converged) {
        double broken = fmin(1.0, 1.0 - request->min_sin * request->min_sin);
        double worst = scan_path(plan, points, broken);
        /* The whole scan's worst is at least this one, so its margin fails too, as
         * within_domain would judge it (an early stop within rounding of `broken` scans on). */
        if (worst >= broken && !(worst < 1.0 && sqrt(1.0 - worst) >= request->min_sin)) {
            plan->feasible = false;
            return;
        }
        if (worst >= broken) scan_path(plan, points, INFINITY);
    } else {
        scan_path(plan, points, INFINITY);
    }
    plan->feasible = within_domain(request, plan);
}

void nh_plan_from_coefficients(const PlanRequest *request, Plan *plan) {
    evaluate_plan(request, plan, request->domain_points);
}

static void plan_newton(const PlanRequest *request, Plan *plan) {
    double b[NH_COEFFICIENTS], z_end[NH_CHAIN], F[NH_JOINTS];
    double J[NH_JOINTS * NH_COEFFICIENTS], step[NH_COEFFICIENTS];
    memcpy(b, request->b_initial, sizeof b);
    plan->coefficients = NH_COEFFICIENTS;
    plan->converged = false;
    plan->iterations = 0;
    for (int iteration = 0;; iteration++) {
        nh_chain_end(request->z_start, b, NH_COEFFICIENTS, request->T, z_end, J);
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
        nh_pinv_solve_scaled(J, NH_JOINTS, NH_COEFFICIENTS, F, step, PINV_RCOND);
        for (int i = 0; i < NH_COEFFICIENTS; i++) b[i] -= step[i];
    }
}

void nh_closed_form_polynomial(const double z_start[NH_CHAIN], const double z_goal[NH_CHAIN],
                               double polynomial[NH_JOINTS]) {
    const int degree = NH_JOINTS - 1; /* N */
    for (int m = 0; m <= degree; m++) {
        /* (N+m)! / ((N-m)! m!), as a product to stay exact in double */
        double weight = 1.0;
        for (int f = degree - m + 1; f <= degree + m; f++) weight *= f;
        for (int f = 2; f <= m; f++) weight /= f;
        double sign = (m + degree + 1) % 2 == 0 ? 1.0 : -1.0;
        polynomial[degree - m] = weight * (z_start[m + 1] + sign * z_goal[m + 1]);
    }
}

/* The square solve counts only when M x reproduces F to rounding (a nearly singular M makes
 * elimination return huge x that the SVD would have cut). */
static bool well_solved(const double M[NH_JOINTS * NH_JOINTS], const double x[NH_JOINTS],
                        const double F[NH_JOINTS]) {
    for (int r = 0; r < NH_JOINTS; r++) {
        double sum = 0.0, size = fabs(F[r]);
        for (int i = 0; i < NH_JOINTS; i++) {
            sum += M[r * NH_JOINTS + i] * x[i];
            size += fabs(M[r * NH_JOINTS + i] * x[i]);
        }
        if (!isfinite(sum) || fabs(sum - F[r]) > 1e-10 * size) return false;
    }
    return true;
}

/* Given b1, the end state is affine in the v2 coefficients b2..b_count: solve that part in the
 * least-squares sense (exactly, when there are as many as end conditions). */
static void solve_linear_part(const PlanRequest *request, double b1, int count, double *b) {
    double z_end[NH_CHAIN], F[NH_JOINTS], J[NH_JOINTS * NH_MAX_COEFFICIENTS];
    double M[NH_JOINTS * (NH_MAX_COEFFICIENTS - 1)], x[NH_MAX_COEFFICIENTS - 1];
    memset(b, 0, sizeof(double) * count);
    b[0] = b1;
    nh_chain_end(request->z_start, b, count, request->T, z_end, J);
    end_error(z_end, request->z_goal, F);
    for (int r = 0; r < NH_JOINTS; r++) {
        for (int i = 1; i < count; i++) M[r * (count - 1) + i - 1] = J[r * count + i];
    }
    /* Equilibrated first (nh_pinv_solve_scaled says why). Square (the family): elimination, far
     * cheaper than the SVD; the SVD still takes the singular and the overdetermined (closed
     * form) cases in the least-squares sense. */
    double column[NH_MAX_COEFFICIENTS - 1], LU[NH_JOINTS * NH_JOINTS];
    nh_equilibrate(M, NH_JOINTS, count - 1, F, NULL, column);
    bool solved = false;
    if (count - 1 == NH_JOINTS) {
        memcpy(LU, M, sizeof LU);
        memcpy(x, F, sizeof(double) * NH_JOINTS);
        solved = nh_solve_dense(LU, x, NH_JOINTS) == 0 && well_solved(M, x, F);
    }
    if (!solved) nh_pinv_solve(M, NH_JOINTS, count - 1, F, x, PINV_RCOND);
    for (int i = 1; i < count; i++) b[i] = -x[i - 1] * column[i - 1];
}

static bool better(const Plan *candidate, const Plan *best, double tolerance) {
    bool candidate_ok = candidate->residual < tolerance, best_ok = best->residual < tolerance;
    if (candidate_ok != best_ok) return candidate_ok;
    if (!candidate_ok) return candidate->residual < best->residual;
    return nh_margin_value(candidate->margin) > nh_margin_value(best->margin);
}

#define EXACT_POLISH_STEPS 4

/* Every real root's plan is a candidate; the best (better() above) is the plan. A candidate's
 * scan stops once it cannot beat the best so far (the margin falls as the worst squared cosine
 * grows), so only the winners are scanned to the end: the choice is the one full scans of every
 * candidate would make. */
static void plan_exact(const PlanRequest *request, Plan *plan) {
    double polynomial[NH_JOINTS], roots[NH_JOINTS - 1];
    nh_closed_form_polynomial(request->z_start, request->z_goal, polynomial);
    int count = nh_real_roots_polynomial(polynomial, NH_JOINTS - 1, roots);
    bool have_best = false;
    double best_worst = INFINITY; /* of the best so far, when it reaches the goal */
    Plan candidate;
    for (int r = 0; r < count; r++) {
        memset(&candidate, 0, sizeof candidate);
        candidate.coefficients = NH_COEFFICIENTS;
        solve_linear_part(request, roots[r] / request->T, NH_COEFFICIENTS, candidate.b);
        candidate.converged = true; /* provisional: decided on the residual below */
        fill_path(request, &candidate);
        if (candidate.residual >= request->tolerance) {
            /* The root carries the polynomial's rounding, amplified for long excursions: a few
             * Newton steps from the root's coefficients polish it below a tight tolerance. */
            PlanRequest polish = *request;
            Plan polished;
            memcpy(polish.b_initial, candidate.b, sizeof polish.b_initial);
            polish.max_iterations = EXACT_POLISH_STEPS;
            plan_newton(&polish, &polished);
            if (polished.converged) {
                memcpy(candidate.b, polished.b, sizeof polished.b);
                fill_path(request, &candidate);
            }
        }
        bool reaches = candidate.residual < request->tolerance;
        bool contest = have_best && reaches && plan->residual < request->tolerance;
        double worst = scan_path(&candidate, request->domain_points, contest ? best_worst : INFINITY);
        if (contest && worst >= best_worst) continue; /* no larger margin than the best's */
        candidate.feasible = within_domain(request, &candidate);
        if (!have_best || better(&candidate, plan, request->tolerance)) {
            *plan = candidate;
            have_best = true;
            best_worst = reaches ? worst : INFINITY;
        }
    }
    if (!have_best) { /* no real root: report the zero input, whose path stays at the start */
        memset(plan, 0, sizeof *plan);
        plan->coefficients = NH_COEFFICIENTS;
        nh_plan_from_coefficients(request, plan);
        plan->converged = false;
    } else {
        plan->converged = plan->residual < request->tolerance;
    }
    plan->iterations = 0;
    plan->root_count = count;
}

/* The `family` method: v1 = b1, v2 of one degree more than the paper's. For each b1 the
 * NH_JOINTS v2 coefficients follow from a linear solve, so the family is one-dimensional in
 * s = b1 T. It is searched on a grid that is geometric in |s| (short and long friction-wheel
 * excursions alike) plus the closed form's roots (where the family's member is the paper's own
 * plan, its last coefficient zero, so it never does worse than the closed form); the best is refined by golden section between its neighbours, all on a coarse
 * margin scan, and the winner is scanned finely. */
#define FAMILY_SMALLEST 0.02 /* smallest |s| on the grid, rad */
#define FAMILY_SPAN 40.0     /* largest |s|: hard pairs need long friction-wheel excursions */
#define FAMILY_STEPS 24      /* grid values of each sign */
#define FAMILY_COARSE 61     /* samples of the path while searching */
#define FAMILY_REFINE 12     /* golden-section steps */
#define FAMILY_SEEDS (2 * FAMILY_STEPS + NH_JOINTS - 1) /* the grid and the closed form's roots */
#define FAMILY_RUNNERS_UP 2  /* best seeds kept for the fine check */

/* The largest squared cosine of th1..th3 over `points` samples of the plan (lower is better:
 * the margin falls as it grows). A coarse pass comes first, since a bad stretch shows in a few
 * samples, and the scan stops with a value above give_up once the plan is known to be worse. */
static double path_worst(const Plan *plan, int points, double give_up) {
    double largest_u2_squared;
    bool inside_somewhere;
    /* scan_samples stops at worst >= its give_up: the next double above give_up stops it
     * exactly where worst > give_up does */
    return scan_samples(plan, points, nextafter(give_up, INFINITY), &largest_u2_squared, &inside_somewhere);
}

/* For a given b1 the family's end conditions are affine in b2..b(N+1) (chain_polynomials):
 * with x = b1 T and c, p = 1..N (z_c the chain's coordinate c, b_p the v2 coefficient of t^(p-1)),
 *   z_c(T) = sum_{j=1..c} z_j(0) x^(c-j) / (c-j)!  +  b1^(c-1) sum_p C[c][p] b_p,
 *   C[c][p] = T^(p+c-1) (p-1)! / (p+c-1)!.
 * The Jacobian is diag(b1^(c-1)) C, and C depends on T alone: it is equilibrated and factored
 * once per search, and each member costs one pair of triangular solves. (Built and factored per
 * member, as solve_linear_part does, it was an eighth of robust's instructions.) */
typedef struct {
    bool factored; /* else the members take solve_linear_part */
    double lu[NH_JOINTS * NH_JOINTS];
    int pivot[NH_JOINTS];
    double row[NH_JOINTS], column[NH_JOINTS]; /* the equilibration's scales */
} FamilyBasis;

static void family_basis(const PlanRequest *request, FamilyBasis *basis) {
    double *C = basis->lu;
    for (int c = 1; c <= NH_JOINTS; c++) {
        for (int p = 1; p <= NH_JOINTS; p++) {
            double entry = 1.0; /* T^(p+c-1) (p-1)! / (p+c-1)! = T^(p-1) prod_{f=p..p+c-1} T / f */
            for (int f = 1; f < p; f++) entry *= request->T;
            for (int f = p; f <= p + c - 1; f++) entry *= request->T / f;
            C[(c - 1) * NH_JOINTS + p - 1] = entry;
        }
    }
    nh_equilibrate(C, NH_JOINTS, NH_JOINTS, NULL, basis->row, basis->column);
    basis->factored = nh_lu_factor(C, NH_JOINTS, basis->pivot) == 0;
}

/* b for b1 from the factored C: C b' = -diag(b1^(1-c)) F0, F0 the end conditions' misses at b' = 0. */
static void family_solve(const PlanRequest *request, const FamilyBasis *basis, double b1, double *b) {
    double x = b1 * request->T, power[NH_JOINTS], rhs[NH_JOINTS];
    power[0] = 1.0; /* x^k / k! */
    for (int q = 1; q < NH_JOINTS; q++) power[q] = power[q - 1] * x / q;
    double inverse = 1.0; /* b1^(1-c) */
    for (int c = 1; c <= NH_JOINTS; c++) {
        double miss = -request->z_goal[c];
        for (int q = 0; q < c; q++) miss += request->z_start[c - q] * power[q];
        rhs[c - 1] = -miss * inverse * basis->row[c - 1];
        inverse /= b1;
    }
    nh_lu_solve(basis->lu, NH_JOINTS, basis->pivot, rhs);
    b[0] = b1;
    for (int q = 1; q <= NH_JOINTS; q++) b[q] = rhs[q - 1] * basis->column[q - 1];
}

/* The family's member for s: coefficients, polynomials and residual (no full scan). Its score
 * is minus the worst squared cosine on the coarse scan; members that miss the goal rank below
 * every member that reaches it. give_up: a squared cosine past which the exact score does not
 * matter (the search already has a better member). */
static double family_member(const PlanRequest *request, const FamilyBasis *basis, double s, Plan *member,
                            double give_up) {
    memset(member, 0, sizeof *member);
    member->coefficients = NH_MAX_COEFFICIENTS;
    double b1 = s / request->T;
    if (basis->factored && b1 != 0.0) {
        family_solve(request, basis, b1, member->b);
    } else {
        solve_linear_part(request, b1, NH_MAX_COEFFICIENTS, member->b);
    }
    fill_path(request, member);
    member->converged = member->residual < request->tolerance;
    if (!member->converged) return -1e300;
    return -path_worst(member, FAMILY_COARSE, give_up);
}

typedef struct {
    const PlanRequest *request;
    const FamilyBasis *basis;
    Plan *member;
} FamilySearch;

/* The golden section minimises: the family's cost is minus its score. */
static double family_cost(void *context, double s) {
    FamilySearch *search = context;
    return -family_member(search->request, search->basis, s, search->member, INFINITY);
}

/* The largest squared cosine and the largest u2 over `points` samples of a member. */
static double member_speed(const Plan *plan, int points, double *max_u2) {
    double largest;
    bool inside;
    double worst = scan_samples(plan, points, INFINITY, &largest, &inside);
    *max_u2 = sqrt(largest);
    return worst;
}

/* The family's chosen member turns motor 2 faster than its limit: the member of the largest
 * margin among those that keep the limit on the coarse scan, if one is feasible on the fine
 * scan, replaces it. Returns the members tried. */
static int within_speed_limit(const PlanRequest *request, const FamilyBasis *basis, const double *seeds, int count,
                              Plan *plan) {
    Plan member;
    double best_worst = INFINITY, best_s = 0.0, max_u2;
    for (int i = 0; i < count; i++) {
        family_member(request, basis, seeds[i], &member, INFINITY);
        if (!member.converged) continue;
        double worst = member_speed(&member, FAMILY_COARSE, &max_u2);
        if (worst < best_worst && max_u2 <= request->u_limit[1]) best_worst = worst, best_s = seeds[i];
    }
    if (!(best_worst < 1.0)) return count;
    family_member(request, basis, best_s, &member, INFINITY);
    evaluate_plan(request, &member, request->domain_points);
    if (member.feasible && member.max_abs_u[1] <= request->u_limit[1]) *plan = member;
    return count + 1;
}

static int ascending(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void plan_family(const PlanRequest *request, Plan *plan);

static void plan_family(const PlanRequest *request, Plan *plan) {
    Plan member;
    double seeds[FAMILY_SEEDS], polynomial[NH_JOINTS], roots[NH_JOINTS - 1];
    int count = 0;
    double ratio = pow(FAMILY_SPAN / FAMILY_SMALLEST, 1.0 / (FAMILY_STEPS - 1));
    for (int i = 0; i < FAMILY_STEPS; i++) {
        double s = FAMILY_SMALLEST * pow(ratio, i);
        seeds[count++] = s;
        seeds[count++] = -s;
    }
    nh_closed_form_polynomial(request->z_start, request->z_goal, polynomial);
    int real = nh_real_roots_polynomial(polynomial, NH_JOINTS - 1, roots);
    for (int r = 0; r < real; r++) {
        if (fabs(roots[r]) > 1e-9 && isfinite(roots[r])) seeds[count++] = roots[r];
    }
    qsort(seeds, (size_t)count, sizeof seeds[0], ascending);
    FamilyBasis basis;
    family_basis(request, &basis);
    /* The FAMILY_RUNNERS_UP best seeds, best first: the coarse scan can miss a narrow excursion
     * out of the domain, and then the next ones are checked finely. A member need only be
     * scored exactly while it can still enter this list. */
    double top_score[FAMILY_RUNNERS_UP];
    int top[FAMILY_RUNNERS_UP];
    for (int r = 0; r < FAMILY_RUNNERS_UP; r++) top_score[r] = -INFINITY, top[r] = -1;
    for (int i = 0; i < count; i++) {
        double score = family_member(request, &basis, seeds[i], &member, -top_score[FAMILY_RUNNERS_UP - 1]);
        int r = FAMILY_RUNNERS_UP;
        while (r > 0 && score > top_score[r - 1]) r--;
        if (r == FAMILY_RUNNERS_UP) continue;
        for (int q = FAMILY_RUNNERS_UP - 1; q > r; q--) top_score[q] = top_score[q - 1], top[q] = top[q - 1];
        top_score[r] = score, top[r] = i;
    }
    int best = top[0] >= 0 ? top[0] : 0;
    double best_score = top_score[0];
    int tried = count;
    double low = best > 0 ? seeds[best - 1] : seeds[best] * (seeds[best] < 0 ? 1.5 : 0.5);
    double high = best + 1 < count ? seeds[best + 1] : seeds[best] * (seeds[best] < 0 ? 0.5 : 1.5);
    if (low < 0.0 && high > 0.0) { /* never straddle b1 = 0 */
        if (seeds[best] > 0.0) low = 0.5 * seeds[best];
        else high = 0.5 * seeds[best];
    }
    FamilySearch search = {request, &basis, &member};
    double refined;
    double refined_cost = nh_golden_minimise(family_cost, &search, low, high, FAMILY_REFINE, &refined);
    tried += 2 + FAMILY_REFINE;
    double chosen = seeds[best];
    if (-refined_cost > best_score) chosen = refined;
    family_member(request, &basis, chosen, plan, INFINITY);
    evaluate_plan(request, plan, request->domain_points);
    for (int r = 1; r < FAMILY_RUNNERS_UP && !plan->feasible && top[r] >= 0; r++) {
        Plan runner_up;
        if (family_member(request, &basis, seeds[top[r]], &runner_up, INFINITY) < -1.0) break; /* misses */
        evaluate_plan(request, &runner_up, request->domain_points);
        if (runner_up.feasible) *plan = runner_up;
        tried++;
    }
    if (plan->feasible && request->u_limit[1] > 0.0 && plan->max_abs_u[1] > request->u_limit[1]) {
        tried += within_speed_limit(request, &basis, seeds, count, plan);
    }
    plan->iterations = tried; /* members of the family tried */
    plan->root_count = real;
}

void nh_plan(const PlanRequest *request, Plan *plan) {
    memset(plan, 0, sizeof *plan);
    if (request->method == PLANNER_METHOD_FAMILY || request->method == PLANNER_METHOD_ROBUST) {
        plan_family(request, plan);
    } else if (request->method == PLANNER_METHOD_EXACT) {
        plan_exact(request, plan); /* its candidates were scanned to choose among them */
    } else {
        plan_newton(request, plan);
        nh_plan_from_coefficients(request, plan);
    }
    plan->feasible = within_domain(request, plan);
}

/* ---- routes: segments through via configurations ------------------------------------------ */

static void single(const Plan *plan, Route *route) {
    memset(route, 0, sizeof *route);
    route->count = 1;
    route->discs = plan->discs;
    route->T = plan->T;
    route->segment[0] = *plan;
    route->outcome = *plan;
}

/* Via configurations tried by robust: th1..th_{N-1} each from a small set of well-conditioned
 * angles (sines of at least sin 50 deg), th_N halfway; of that grid's 3^(N-1) points the
 * VIA_TRIES nearest the midpoint of start and goal, nearest first (ties by grid index). The
 * tries do not grow with N: only the distances to the grid's points do. */
static const double VIA_ANGLES[3] = {50.0, 90.0, 130.0};
#define VIA_TRIES 27
#define NH_DEG 0.017453292519943295

static double via_angle(long index, int joint) { /* joint 0 .. N-2: base-3 digit `joint` */
    for (int j = 0; j < joint; j++) index /= 3;
    return VIA_ANGLES[index % 3] * NH_DEG;
}

/* The grid indices of the tries, nearest first; returns how many (fewer when the grid is). */
static int via_order(const double q_start[NH_STATES], const double q_goal[NH_STATES], long order[VIA_TRIES]) {
    long grid = 1;
    for (int j = 0; j + 1 < NH_JOINTS; j++) grid *= 3;
    double distance[VIA_TRIES];
    int count = 0;
    for (long i = 0; i < grid; i++) {
        double d = 0.0;
        for (int j = 0; j + 1 < NH_JOINTS; j++) {
            double gap = via_angle(i, j) - 0.5 * (q_start[j + 1] + q_goal[j + 1]);
            d += gap * gap;
        }
        if (count == VIA_TRIES && !(d < distance[count - 1])) continue;
        int at = count < VIA_TRIES ? count++ : count - 1; /* insertion, the farthest drops out */
        while (at > 0 && d < distance[at - 1]) {
            distance[at] = distance[at - 1];
            order[at] = order[at - 1];
            at--;
        }
        distance[at] = d;
        order[at] = i;
    }
    return count;
}

/* Via configurations tried after the grid's: the midpoint of start and goal pulled toward
 * 90 deg (joints 1..N-1 at 90 + pull (midpoint - 90)), the last joint halfway, at the start's or
 * at the goal's. From five joints on the grid's sines of 50 deg are not always enough: on 40
 * seeded five-joint pairs these served 5 of the 18 that no grid via did. */
static const double VIA_PULLS[3] = {0.3, 0.0, 0.6};
static const double VIA_LAST_SHARES[3] = {0.5, 0.0, 1.0}; /* of the way from start to goal */
#define PULLED_VIAS 9
/* Vias robust tries with the family's legs alone before scp's first excursions. */
#define EARLY_VIAS 10

static void pulled_via(const double q_start[NH_STATES], const double q_goal[NH_STATES], int index,
                       double q_via[NH_STATES]) {
    const double right = 90.0 * NH_DEG, pull = VIA_PULLS[index / 3], share = VIA_LAST_SHARES[index % 3];
    q_via[0] = 0.0;
    for (int j = 1; j < NH_JOINTS; j++) q_via[j] = right + pull * (0.5 * (q_start[j] + q_goal[j]) - right);
    q_via[NH_JOINTS] = q_start[NH_JOINTS] + share * (q_goal[NH_JOINTS] - q_start[NH_JOINTS]);
}

/* How a via try ended: a route written, none, or none from the family alone where scp was not
 * allowed to try a leg (robust's nearest vias get the family's legs alone, and scp later). */
typedef enum { VIA_ROUTE, VIA_NONE, VIA_NEEDS_SCP } ViaTry;

/* One leg of a via route: the family, else scp (if `scp`). `family_fails`: the family is known
 * to fail on this very leg (robust tried it with the family's legs alone), so scp comes at once. */
static ViaTry plan_leg(const PlanRequest *request, bool scp, bool family_fails, Route *leg) {
    if (!family_fails) {
        Plan plan;
        PlanRequest family = *request;
        family.method = PLANNER_METHOD_FAMILY;
        family.feasibility_only = true;
        plan_family(&family, &plan);
        if (plan.feasible) {
            single(&plan, leg);
            return VIA_ROUTE;
        }
    }
    if (!scp) return VIA_NEEDS_SCP;
    return nh_plan_scp(request, SCP_LEG_EXCURSIONS, leg) ? VIA_ROUTE : VIA_NONE;
}

/* Two legs of half the horizon each, start -> via -> goal, written into route. With
 * `within_limits`, a first leg beyond the motors' limits ends the try: the route could not
 * keep within them. *scp_leg: which leg (1 or 2) needed scp where scp was not allowed, else 0;
 * passed back in as `family_fails_leg`, the family is not tried again on that leg (the legs
 * before it are planned as they were, so it is the same request). */
static ViaTry plan_through_via(const PlanRequest *request, const double q_via[NH_STATES], bool within_limits,
                               bool scp, int family_fails_leg, int *scp_leg, Route *route) {
    PlanRequest first = *request, second = *request;
    Route rest;
    *scp_leg = 0;
    first.T = second.T = 0.5 * request->T;
    nh_to_chained(&request->discs, q_via, first.z_goal);
    ViaTry leg = plan_leg(&first, scp, family_fails_leg == 1, route);
    if (leg == VIA_NEEDS_SCP) *scp_leg = 1;
    if (leg != VIA_ROUTE) return leg;
    if (within_limits && !nh_route_within_limits(request, route)) return VIA_NONE;
    double z_end[NH_CHAIN], v1, v2;
    nh_route_evaluate(route, route->T, z_end, &v1, &v2);
    memcpy(second.z_start, first.z_goal, sizeof second.z_start);
    second.z_start[0] = z_end[0]; /* phi runs on continuously */
    leg = plan_leg(&second, scp, family_fails_leg == 2, &rest);
    if (leg == VIA_NEEDS_SCP) *scp_leg = 2;
    if (leg != VIA_ROUTE) return leg;
    if (route->count + rest.count > NH_MAX_SEGMENTS) return VIA_NONE;
    int iterations = route->outcome.iterations + rest.outcome.iterations;
    for (int i = 0; i < rest.count; i++) {
        route->segment[route->count + i] = rest.segment[i];
        route->offset[route->count + i] = first.T + rest.offset[i];
    }
    route->count += rest.count;
    route->T = request->T;
    nh_route_summarise(route);
    route->outcome.iterations = iterations;
    return VIA_ROUTE;
}

void nh_route_summarise(Route *route) {
    Plan *o = &route->outcome;
    *o = route->segment[0];
    o->T = route->T;
    o->iterations = 0;
    for (int i = 1; i < route->count; i++) {
        const Plan *p = &route->segment[i];
        o->s += p->s;
        o->residual = fmax(o->residual, p->residual);
        o->iterations += p->iterations;
        o->margin.min_sin = fmin(o->margin.min_sin, p->margin.min_sin);
        o->margin.min_slack = fmin(o->margin.min_slack, p->margin.min_slack);
        o->max_abs_u[0] = fmax(o->max_abs_u[0], p->max_abs_u[0]);
        o->max_abs_u[1] = fmax(o->max_abs_u[1], p->max_abs_u[1]);
        o->converged = o->converged && p->converged;
        o->feasible = o->feasible && p->feasible;
    }
}

/* Integrate the plant under a route that stays in the domain: it stays feasible only if every
 * joint ends within end_error_limit of the goal. */
static bool verify(const PlanRequest *request, Route *route, StepLog *log) {
    Plan *o = &route->outcome;
    o->verified = false;
    o->end_error = 0.0;
    if (!o->feasible) return false;
    o->verified = true;
    double plant_min_sin;
    o->end_error = nh_route_plant_error(route, request->q_start, request->q_goal,
                                        request->integrator_tolerance, request->integrator_max_step,
                                        &plant_min_sin, o->q_end, log);
    /* The plant's own clearance, between the samples of the domain check too. */
    o->margin.min_sin = fmin(o->margin.min_sin, plant_min_sin);
    o->feasible = o->end_error >= 0.0 && o->end_error <= request->end_error_limit &&
                  o->margin.min_sin >= request->min_sin;
    return o->feasible;
}

bool nh_plan_within_limits(const PlanRequest *request, const Plan *plan) {
    return (request->u_limit[0] <= 0.0 || plan->max_abs_u[0] <= request->u_limit[0]) &&
           (request->u_limit[1] <= 0.0 || plan->max_abs_u[1] <= request->u_limit[1]);
}

bool nh_route_within_limits(const PlanRequest *request, const Route *route) {
    return nh_plan_within_limits(request, &route->outcome);
}

double nh_plan_shortest_horizon(const PlanRequest *request, const Plan *plan) {
    double scale = 0.0;
    for (int motor = 0; motor < 2; motor++) {
        if (request->u_limit[motor] > 0.0) scale = fmax(scale, plan->max_abs_u[motor] / request->u_limit[motor]);
    }
    return scale > 0.0 ? request->T * scale : request->T;
}

/* Robust's stages keep going past a verified route that exceeds the motors' speed limits: the
 * first one within them is taken; failing that, the first verified one (time scaling, or the
 * tracking controller, can still make it within the limits at a longer horizon). */
typedef struct {
    Route route;
    bool held;
} Fallback;

static bool accept(const PlanRequest *request, Route *route, Fallback *fallback) {
    if (nh_route_within_limits(request, route)) return true;
    if (!fallback->held) {
        fallback->route = *route;
        fallback->held = true;
    }
    return false;
}

/* Whether a candidate serves robust: verified on the plant and within the motors' limits. A
 * candidate beyond the limits is verified only while no spare is held, since it could only
 * become the spare, and the first one verified already is: on pairs that need the limits,
 * verifying the candidates they then reject was a third of robust's time. */
static bool serves(const PlanRequest *request, Route *route, Fallback *fallback, StepLog *log) {
    if (fallback->held && !nh_route_within_limits(request, route)) return false;
    return verify(request, route, log) && accept(request, route, fallback);
}

/* Via n of robust's list: the grid's nearest first (order, vias of them in all with the pulled
 * ones), then the pulled ones. Whether its route serves; *scp_leg as plan_through_via's. */
static bool try_via(const PlanRequest *request, const long order[VIA_TRIES], int vias, int n, bool scp,
                    int family_fails_leg, int *scp_leg, Fallback *spare, StepLog *log, Route *route) {
    double q_via[NH_STATES] = {0.0};
    int grid = vias - PULLED_VIAS;
    if (n < grid) {
        for (int j = 0; j + 1 < NH_JOINTS; j++) q_via[j + 1] = via_angle(order[n], j);
        q_via[NH_JOINTS] = 0.5 * (request->q_start[NH_JOINTS] + request->q_goal[NH_JOINTS]);
    } else {
        pulled_via(request->q_start, request->q_goal, n - grid, q_via);
    }
    ViaTry result = plan_through_via(request, q_via, spare->held, scp, family_fails_leg, scp_leg, route);
    return result == VIA_ROUTE && serves(request, route, spare, log);
}

void nh_plan_route(const PlanRequest *request, Route *route) {
    nh_plan_route_logged(request, route, NULL);
}

void nh_plan_route_logged(const PlanRequest *request, Route *route, StepLog *log) {
    if (request->method == PLANNER_METHOD_GENTLE) {
        nh_plan_gentle(request, route);
        verify(request, route, log);
        return;
    }
    if (request->method == PLANNER_METHOD_SCP) {
        nh_plan_scp(request, SCP_ALL_EXCURSIONS, route);
        verify(request, route, log);
        return;
    }
    Plan plan;
    PlanRequest direct = *request;
    if (request->method == PLANNER_METHOD_ROBUST) direct.method = PLANNER_METHOD_FAMILY;
    nh_plan(&direct, &plan);
    single(&plan, route);
    bool done = verify(request, route, log);
    if (request->method != PLANNER_METHOD_ROBUST) return;
    if (done && nh_route_within_limits(request, route)) return;
    Fallback spare = {.held = false};
    if (done) accept(request, route, &spare);
    Plan first = route->outcome; /* reported if nothing else serves */
    int tried = plan.iterations;
    /* The family ranks members on a coarse scan; the closed form's best root, scanned finely,
     * can still serve where it missed: robust is never worse than the paper's methods. */
    Plan closed;
    direct.method = PLANNER_METHOD_EXACT;
    nh_plan(&direct, &closed);
    single(&closed, route);
    if (serves(request, route, &spare, log)) {
        route->outcome.iterations = tried;
        return;
    }
    long order[VIA_TRIES];
    int vias = via_order(request->q_start, request->q_goal, order) + PULLED_VIAS;
    /* The nearest vias whose legs the family plans come before scp's first excursions: on 1,000
     * seeded pairs they serve 287 of the 380 that the family and the closed form leave, at a
     * fraction of a millisecond a via, where scp's excursions take one to two milliseconds and
     * fail on half of them (robust's instructions a pair: 10.5M -> 7.4M without speed limits,
     * 13.4M -> 13.0M within the default motors' limits). */
    int scp_leg[VIA_TRIES + PULLED_VIAS] = {0}; /* the leg a via's family pass needed scp on, or 0 */
    int early = vias < EARLY_VIAS ? vias : EARLY_VIAS;
    for (int n = 0; n < early; n++, tried++) {
        if (try_via(request, order, vias, n, false, 0, &scp_leg[n], &spare, log, route)) {
            route->outcome.iterations += tried;
            return;
        }
    }
    if (nh_plan_scp_ranks(request, 0, SCP_FIRST_EXCURSIONS, route) && serves(request, route, &spare, log)) {
        route->outcome.iterations += tried;
        return;
    }
    tried += route->outcome.iterations;
    /* Then every via with scp legs where the family's fail, in via order: an early via again only
     * if a leg needed scp (its family legs were tried; that leg goes straight to scp). */
    for (int n = 0; n < vias; n++) {
        if (n < early && !scp_leg[n]) continue;
        int ignored;
        if (try_via(request, order, vias, n, true, n < early ? scp_leg[n] : 0, &ignored, &spare, log, route)) {
            route->outcome.iterations += tried;
            return;
        }
        tried += 1;
    }
    /* scp's less likely excursions last: robust plans every pair it planned with all of them
     * at once, and sooner. */
    if (nh_plan_scp_ranks(request, SCP_FIRST_EXCURSIONS, SCP_ALL_EXCURSIONS - SCP_FIRST_EXCURSIONS, route) &&
        serves(request, route, &spare, log)) {
        route->outcome.iterations += tried;
        return;
    }
    tried += route->outcome.iterations;
    if (spare.held) {
        *route = spare.route;
        route->outcome.iterations = tried;
        return;
    }
    single(&first, route); /* none served: report the direct attempt */
    route->outcome.iterations = tried;
}

/* The segment in force at t; -1 for a route not planned yet (an instance that failed before
 * initialization can still be asked for its outputs). */
static int segment_at(const Route *route, double t) {
    if (route->count < 1) return -1;
    int low = 0, high = route->count - 1; /* the last segment whose offset is <= t */
    while (low < high) {
        int middle = (low + high + 1) / 2;
        if (t < route->offset[middle]) high = middle - 1;
        else low = middle;
    }
    return low;
}

static bool unplanned(int segment, double z[NH_CHAIN], double *v1, double *v2) {
    if (segment >= 0) return false;
    memset(z, 0, sizeof(double) * NH_CHAIN);
    *v1 = *v2 = 0.0;
    return true;
}

void nh_route_evaluate(const Route *route, double t, double z[NH_CHAIN], double *v1, double *v2) {
    int i = segment_at(route, t);
    if (unplanned(i, z, v1, v2)) return;
    nh_plan_evaluate(&route->segment[i], t - route->offset[i], z, v1, v2);
    if (t > route->T) *v1 = *v2 = 0.0;
}

void nh_route_evaluate_segment_inputs(const Route *route, int i, double t, double z[NH_CHAIN], double *v1,
                                      double *v2) {
    if (unplanned(i >= 0 && i < route->count ? i : -1, z, v1, v2)) return;
    const Plan *segment = &route->segment[i];
    nh_plan_evaluate_inputs(segment, fmin(fmax(t - route->offset[i], 0.0), segment->T), z, v1, v2);
}

void nh_route_evaluate_inputs(const Route *route, double t, double z[NH_CHAIN], double *v1, double *v2) {
    int i = segment_at(route, t);
    if (unplanned(i, z, v1, v2)) return;
    nh_plan_evaluate_inputs(&route->segment[i], t - route->offset[i], z, v1, v2);
    if (t > route->T) *v1 = *v2 = 0.0;
}
