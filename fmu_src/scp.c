#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "linalg.h"
#include "scp.h"

#define ENDS NH_JOINTS                 /* z2..z_{N+1}: the end conditions */
#define CONSTRAINED (NH_JOINTS - 1)     /* z2..z_N: the coordinates the domain depends on */
#define UNKNOWNS (SCP_INTERVALS + 1)    /* w at the nodes, scaled: omega = S w = dz2/dsigma */
#define COLUMNS (UNKNOWNS + 1)          /* column 0: the part fixed by the start */
#define SYSTEM (UNKNOWNS + ENDS)        /* Gauss-Newton step and end-condition multipliers */
#define SUBSAMPLES 3                    /* constraint samples per interval, its end included */
#define OVER_LIMIT_MERIT 1e6 /* added to the merit of excursions beyond motor 1's limit */
#define MAX_ITERATIONS 8 /* Gauss-Newton steps per excursion: it converges in a few or not at all */
#define EXTRA_CLEARANCE 0.017453292519943295 /* aim 1 deg inside the required clearance */
#define PUSH 0.01      /* the hinge sits this far past the aim, in cosine */
#define DAMPING 1e-3   /* Levenberg term: steps stay where the linearisation holds */
#define SMOOTHING 1e-6 /* small pull toward small w: picks one path among the feasible */
#define ROUNDING_FACTOR 256.0 /* rounding of a sum of terms: a few ulps of their size per operation */

/* Excursions S = total phi travel, both signs; hard pairs need long ones (|S| ~ 16 rad). */
static const double EXCURSIONS[] = {4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 20.0, 24.0, 32.0, 40.0};
#define EXCURSION_COUNT ((int)(sizeof EXCURSIONS / sizeof EXCURSIONS[0]))
#define CANDIDATES (2 * EXCURSION_COUNT)
/* SCP_ALL_EXCURSIONS must count both signs of every excursion (a compile-time check in C99). */
typedef char all_excursions_counted[CANDIDATES == SCP_ALL_EXCURSIONS ? 1 : -1];

/* The chain for one excursion, in sigma = s / S in [0, 1] with intervals of length h. Over one
 * interval, with omega linear from a to b, z(tau) = F(tau) z(0) + alpha(tau) a + beta(tau) b. */
typedef struct {
    double S;
    double h;
    double F[SUBSAMPLES][ENDS][ENDS];
    double alpha[SUBSAMPLES][ENDS];
    double beta[SUBSAMPLES][ENDS];
    /* node[i][r][c]: coordinate z_{r+2} at node i as affine map of (1, omega_0..omega_N) */
    double node[UNKNOWNS][ENDS][COLUMNS];
    double rhs[ENDS]; /* what omega must add at the end: z_goal - node[N][.][0] */
} Chain;

static void transition(double S, double h, double tau, double F[ENDS][ENDS], double alpha[ENDS],
                       double beta[ENDS]) {
    /* powers[p] = tau^(p+1) / (p+1)!; F[r][q] = (S tau)^(r-q) / (r-q)! (the chain of
     * integrators dz_{r+2}/dsigma = S z_{r+1}) */
    double powers[ENDS + 1], scaled[ENDS]; /* scaled[d] = (S tau)^d / d! */
    powers[0] = tau;
    for (int p = 1; p <= ENDS; p++) powers[p] = powers[p - 1] * tau / (p + 1);
    scaled[0] = 1.0;
    for (int d = 1; d < ENDS; d++) scaled[d] = scaled[d - 1] * S * tau / d;
    memset(F, 0, sizeof(double) * ENDS * ENDS);
    for (int r = 0; r < ENDS; r++) {
        for (int q = 0; q <= r; q++) F[r][q] = scaled[r - q];
    }
    /* omega = a (1 - tau / h) + b tau / h. z_{r+2} takes its (r+1)-fold integral times S^r:
     * tau^(r+1) / (r+1)! from the constant part, tau^(r+2) / (r+2)! / h from the ramp. */
    double scale = 1.0;
    for (int r = 0; r < ENDS; r++) {
        double linear = powers[r + 1] / h;
        alpha[r] = scale * (powers[r] - linear);
        beta[r] = scale * linear;
        scale *= S;
    }
}

static void build_chain(const PlanRequest *request, double S, Chain *chain) {
    chain->S = S;
    chain->h = 1.0 / SCP_INTERVALS;
    for (int m = 0; m < SUBSAMPLES; m++) {
        transition(S, chain->h, chain->h * (m + 1) / SUBSAMPLES, chain->F[m], chain->alpha[m],
                   chain->beta[m]);
    }
    const int end = SUBSAMPLES - 1; /* tau = h */
    /* Node i depends on omega_0..omega_i alone (columns 0..i+1): the rest stay zero. */
    memset(chain->node, 0, sizeof chain->node);
    for (int r = 0; r < ENDS; r++) chain->node[0][r][0] = request->z_start[r + 1];
    for (int i = 0; i < SCP_INTERVALS; i++) {
        for (int r = 0; r < ENDS; r++) {
            for (int c = 0; c <= i + 1; c++) {
                double sum = 0.0;
                for (int q = 0; q <= r; q++) sum += chain->F[end][r][q] * chain->node[i][q][c];
                chain->node[i + 1][r][c] = sum;
            }
            chain->node[i + 1][r][1 + i] += chain->alpha[end][r];
            chain->node[i + 1][r][2 + i] += chain->beta[end][r];
        }
    }
    for (int r = 0; r < ENDS; r++) {
        chain->rhs[r] = request->z_goal[r + 1] - chain->node[SCP_INTERVALS][r][0];
    }
}

static void node_state(const Chain *chain, int i, const double omega[UNKNOWNS], double x[ENDS]) {
    for (int r = 0; r < ENDS; r++) {
        double sum = chain->node[i][r][0];
        for (int j = 0; j <= i; j++) sum += chain->node[i][r][1 + j] * omega[j]; /* later ones: 0 */
        x[r] = sum;
    }
}

/* The cosines of th1..th_{N-1} at z (z2..z_N in z[1..N-1]) and, with `gradient`, their
 * derivatives in z2..z_N by central differences (the hinge's Gauss-Newton step only needs a
 * direction: differences of step 1e-6 are good to about 1e-10). */
#define GRADIENT_STEP 1e-6

static void cosine_gradient(const Discs *discs, const double z[NH_CHAIN], double gradient[CONSTRAINED][CONSTRAINED]) {
    double shifted[NH_CHAIN], up[NH_JOINTS - 1], down[NH_JOINTS - 1];
    memcpy(shifted, z, sizeof shifted);
    for (int v = 0; v < CONSTRAINED; v++) {
        double h = GRADIENT_STEP * fmax(1.0, fabs(z[v + 1]));
        shifted[v + 1] = z[v + 1] + h;
        nh_chained_cosines(discs, shifted, up);
        shifted[v + 1] = z[v + 1] - h;
        nh_chained_cosines(discs, shifted, down);
        shifted[v + 1] = z[v + 1];
        for (int j = 0; j < CONSTRAINED; j++) gradient[j][v] = (up[j] - down[j]) / (2.0 * h);
    }
}

typedef struct {
    double merit;   /* sum of squared hinge residuals: violation of the aim plus PUSH, where > 0 */
    double worst;   /* largest violation of the aim (<= 0: the aim holds at every sample) */
} Violations;

/* Walk the samples; with H and g given, accumulate the Gauss-Newton normal equations. */
static Violations scan(const Chain *chain, const Discs *discs, double aim_cos, const double omega[UNKNOWNS],
                       double *H, double *g) {
    Violations total = {0.0, -INFINITY};
    double x[ENDS];
    for (int i = 0; i < SCP_INTERVALS; i++) {
        node_state(chain, i, omega, x);
        for (int m = 0; m < SUBSAMPLES; m++) {
            if (i == SCP_INTERVALS - 1 && m == SUBSAMPLES - 1) continue; /* the goal itself */
            double z[NH_CHAIN] = {0.0};
            for (int r = 0; r < CONSTRAINED; r++) {
                double sum = chain->alpha[m][r] * omega[i] + chain->beta[m][r] * omega[i + 1];
                for (int q = 0; q <= r; q++) sum += chain->F[m][r][q] * x[q];
                z[r + 1] = sum;
            }
            double cosine[NH_JOINTS - 1], gradient[CONSTRAINED][CONSTRAINED];
            bool have_gradient = false;
            nh_chained_cosines(discs, z, cosine);
            /* From the last joint to the first: a joint at or past |cos| = 1 leaves the earlier
             * cosines undefined, so they are not constrained at this sample. */
            for (int j = CONSTRAINED - 1; j >= 0; j--) {
                /* In |cos|, not its square: the steps then match the prototype's scaling. */
                double magnitude = fabs(cosine[j]);
                bool last_defined = magnitude >= 1.0;
                double violation = magnitude - aim_cos;
                if (violation > total.worst) total.worst = violation;
                /* A hinge at PUSH past the aim: samples just inside still count, so a step that
                 * fixes one sample does not simply push its neighbours out. */
                if (violation + PUSH <= 0.0 || !H) {
                    if (violation + PUSH > 0.0) total.merit += (violation + PUSH) * (violation + PUSH);
                    if (last_defined) break;
                    continue;
                }
                total.merit += (violation + PUSH) * (violation + PUSH);
                if (!have_gradient) cosine_gradient(discs, z, gradient), have_gradient = true;
                double sign = cosine[j] < 0.0 ? -1.0 : 1.0; /* d|cos| = sign d cos */
                /* The row d|cos| / d omega: through F and this interval's node map. */
                double through[ENDS] = {0.0};
                for (int q = 0; q < ENDS; q++) {
                    for (int r = q; r < CONSTRAINED; r++) through[q] += sign * gradient[j][r] * chain->F[m][r][q];
                }
                double row[UNKNOWNS] = {0.0};
                for (int u = 0; u <= i + 1 && u < UNKNOWNS; u++) {
                    double sum = 0.0;
                    for (int q = 0; q < ENDS; q++) sum += through[q] * chain->node[i][q][1 + u];
                    row[u] = sum;
                }
                for (int r = 0; r < CONSTRAINED; r++) {
                    row[i] += sign * gradient[j][r] * chain->alpha[m][r];
                    row[i + 1] += sign * gradient[j][r] * chain->beta[m][r];
                }
                double residual = violation + PUSH;
                for (int a = 0; a <= i + 1; a++) {
                    if (row[a] == 0.0) continue;
                    g[a] += residual * row[a];
                    for (int b = 0; b <= i + 1; b++) H[a * UNKNOWNS + b] += row[a] * row[b];
                }
                if (last_defined) break;
            }
        }
    }
    return total;
}

/* The step: minimise |r + J d|^2 + damping |d|^2 + smoothing |omega + d|^2 subject to the end
 * conditions E (omega + d) = rhs, through the KKT system. */
static bool kkt_step(const Chain *chain, const double *H, const double *g, double omega[UNKNOWNS],
                     double regular) {
    double K[SYSTEM * SYSTEM] = {0.0}, x[SYSTEM];
    for (int a = 0; a < UNKNOWNS; a++) {
        for (int b = 0; b < UNKNOWNS; b++) K[a * SYSTEM + b] = H[a * UNKNOWNS + b];
        K[a * SYSTEM + a] += regular;
        x[a] = -g[a] - SMOOTHING * omega[a];
    }
    for (int r = 0; r < ENDS; r++) {
        double reached = 0.0;
        for (int a = 0; a < UNKNOWNS; a++) {
            double e = chain->node[SCP_INTERVALS][r][1 + a];
            K[(UNKNOWNS + r) * SYSTEM + a] = e;
            K[a * SYSTEM + UNKNOWNS + r] = e;
            reached += e * omega[a];
        }
        x[UNKNOWNS + r] = chain->rhs[r] - reached;
    }
    if (nh_solve_dense(K, x, SYSTEM) != 0) return false;
    for (int a = 0; a < UNKNOWNS; a++) {
        if (!isfinite(x[a])) return false;
    }
    for (int a = 0; a < UNKNOWNS; a++) omega[a] += x[a];
    return true;
}

/* The least-norm omega that meets the end conditions, E omega = rhs: omega = E^T y with
 * (E E^T) y = rhs, an ENDS x ENDS solve where the KKT system with H = I is UNKNOWNS + ENDS
 * square (the same path; every excursion's ranking starts with it). The rows of E are scaled to
 * unit length first: they span (S tau)^r / r!, 1e7 apart for eight joints at S = 40, and the
 * Gram matrix would square that. */
static bool least_norm(const Chain *chain, double omega[UNKNOWNS]) {
    const double (*E)[COLUMNS] = chain->node[SCP_INTERVALS];
    double gram[ENDS * ENDS], y[ENDS], scale[ENDS];
    for (int r = 0; r < ENDS; r++) {
        for (int q = 0; q < ENDS; q++) {
            double sum = 0.0;
            for (int a = 0; a < UNKNOWNS; a++) sum += E[r][1 + a] * E[q][1 + a];
            gram[r * ENDS + q] = sum;
        }
    }
    for (int r = 0; r < ENDS; r++) { /* the rows' lengths are the diagonal */
        double length_squared = gram[r * ENDS + r];
        if (!(length_squared > 0.0) || !isfinite(length_squared)) return false;
        scale[r] = 1.0 / sqrt(length_squared);
    }
    for (int r = 0; r < ENDS; r++) {
        for (int q = 0; q < ENDS; q++) gram[r * ENDS + q] = scale[r] * gram[r * ENDS + q] * scale[q];
        y[r] = scale[r] * chain->rhs[r];
    }
    if (nh_solve_dense(gram, y, ENDS) != 0) return false;
    for (int a = 0; a < UNKNOWNS; a++) {
        double sum = 0.0;
        for (int r = 0; r < ENDS; r++) sum += E[r][1 + a] * scale[r] * y[r];
        if (!isfinite(sum)) return false;
        omega[a] = sum;
    }
    return true;
}

/* Gauss-Newton from the least-norm path. Returns true when every sample meets the aim. An
 * excursion whose path stays far outside the domain (a cosine past 1 + FAR_OUTSIDE - aim) after
 * two successive steps is given up: most excursions tried fail, and nearly all of those stay that
 * far out at every step, while of the ones that succeed 1 in 200 was that far out twice (measured
 * on 1,845 runs of 500 seeded pairs; the next excursion then serves). On those runs it left
 * 40% of the scans. */
#define FAR_OUTSIDE 1.5

static bool steer(const Chain *chain, const Discs *discs, double aim_cos, double omega[UNKNOWNS],
                  int *iterations) {
    if (!least_norm(chain, omega)) return false;
    double H[UNKNOWNS * UNKNOWNS], g[UNKNOWNS];
    int far_in_a_row = 0;
    for (int iteration = 0; iteration < MAX_ITERATIONS; iteration++) {
        memset(H, 0, sizeof H);
        memset(g, 0, sizeof g);
        Violations v = scan(chain, discs, aim_cos, omega, H, g);
        if (v.worst <= 0.0) return true;
        far_in_a_row = iteration > 0 && v.worst > FAR_OUTSIDE ? far_in_a_row + 1 : 0;
        if (far_in_a_row == 2) return false;
        (*iterations)++;
        if (!kkt_step(chain, H, g, omega, DAMPING + SMOOTHING)) return false;
    }
    return scan(chain, discs, aim_cos, omega, NULL, NULL).worst <= 0.0;
}

typedef struct {
    double merit;
    double S;
} Candidate;

static int by_merit(const void *a, const void *b) {
    const Candidate *x = a, *y = b;
    if (x->merit != y->merit) return x->merit < y->merit ? -1 : 1;
    return (x->S > y->S) - (x->S < y->S); /* deterministic order on ties */
}

/* The route for omega: one segment per interval, v1 = S / T and v2 = omega / T linear in t,
 * each segment starting where the last one ended (phi included). */
static void route_from(const PlanRequest *request, const Chain *chain, const double omega[UNKNOWNS],
                       Route *route) {
    memset(route, 0, sizeof *route);
    route->count = SCP_INTERVALS;
    route->discs = request->discs;
    route->T = request->T;
    double T = request->T, segment_T = T / SCP_INTERVALS;
    PlanRequest piece = *request;
    piece.T = segment_T;
    piece.domain_points = request->domain_points / SCP_INTERVALS + 2;
    /* Each segment starts where the last one's polynomials end, the nodes come from the chain's
     * transition maps: the two part by rounding, which accumulates along the route and grows with
     * the chain's terms ((S tau)^d / d! times the coordinates: 1e5 for eight joints at S = 40). A
     * segment counts as converged within what rounding of the terms so far can leave, or the
     * tolerance where that is larger (four joints: always); the plant's check at T decides the rest. */
    double rounding = 0.0;
    for (int i = 0; i < SCP_INTERVALS; i++) {
        Plan *segment = &route->segment[i];
        segment->coefficients = 3;
        segment->b[0] = chain->S / T;
        segment->b[1] = omega[i] / T;
        segment->b[2] = (omega[i + 1] - omega[i]) / (chain->h * T * T);
        if (i + 1 < SCP_INTERVALS) { /* the goal of a segment is the next node */
            double x[ENDS];
            node_state(chain, i + 1, omega, x);
            for (int r = 0; r < ENDS; r++) piece.z_goal[r + 1] = x[r];
        } else {
            memcpy(piece.z_goal, request->z_goal, sizeof piece.z_goal);
        }
        segment->converged = true; /* provisional: the residual decides */
        nh_plan_from_coefficients(&piece, segment);
        rounding += nh_plan_magnitude(segment);
        segment->converged = segment->residual < fmax(request->tolerance, ROUNDING_FACTOR * DBL_EPSILON * rounding);
        segment->feasible = segment->feasible && segment->converged; /* domain, clearance: checked */
        route->offset[i] = i * segment_T;
        double z_end[NH_CHAIN], v1, v2;
        nh_plan_evaluate(segment, segment_T, z_end, &v1, &v2);
        memcpy(piece.z_start, z_end, sizeof piece.z_start);
    }
    nh_route_summarise(route);
    route->outcome.s = chain->S;
}

bool nh_plan_scp(const PlanRequest *request, int excursions, Route *route) {
    return nh_plan_scp_ranks(request, 0, excursions, route);
}

bool nh_plan_scp_ranks(const PlanRequest *request, int first, int excursions, Route *route) {
    Chain chain;
    double omega[UNKNOWNS];
    double aim_sin = sin(asin(fmin(1.0, fmax(0.0, request->min_sin))) + EXTRA_CLEARANCE);
    double aim_cos = sqrt(1.0 - aim_sin * aim_sin);
    Candidate candidates[CANDIDATES];
    for (int n = 0; n < CANDIDATES; n++) {
        double S = (n % 2 ? -1.0 : 1.0) * EXCURSIONS[n / 2];
        build_chain(request, S, &chain);
        bool solved = least_norm(&chain, omega);
        candidates[n].S = S;
        candidates[n].merit = solved ? scan(&chain, &request->discs, aim_cos, omega, NULL, NULL).merit
                                     : INFINITY;
        /* v1 = S / T is motor 1's speed throughout: excursions beyond its limit come after all
         * those within it (still tried: a route over the limit can be slowed down in time). */
        if (request->u_limit[0] > 0.0 && fabs(S) / request->T > request->u_limit[0] && isfinite(candidates[n].merit)) {
            candidates[n].merit += OVER_LIMIT_MERIT;
        }
        if (!isfinite(candidates[n].merit)) candidates[n].merit = INFINITY;
    }
    qsort(candidates, CANDIDATES, sizeof candidates[0], by_merit);
    int iterations = 0;
    for (int n = first < 0 ? 0 : first; n < CANDIDATES && n < first + excursions; n++) {
        if (!isfinite(candidates[n].merit)) break;
        build_chain(request, candidates[n].S, &chain);
        if (!steer(&chain, &request->discs, aim_cos, omega, &iterations)) continue;
        route_from(request, &chain, omega, route);
        route->outcome.iterations = iterations;
        if (route->outcome.feasible) return true;
    }
    /* Nothing met the aim: report the least-norm path of the most promising excursion. */
    build_chain(request, candidates[0].S, &chain);
    /* Through the KKT system (H = 0, unit regularisation: the same least-norm path), whose end
     * conditions hold to rounding where the Gram matrix's solve leaves a little more, so that
     * the report says where the path leaves the domain rather than that it missed its ends. */
    double zero_H[UNKNOWNS * UNKNOWNS] = {0.0}, zero_g[UNKNOWNS] = {0.0};
    memset(omega, 0, sizeof omega);
    kkt_step(&chain, zero_H, zero_g, omega, 1.0);
    route_from(request, &chain, omega, route);
    route->outcome.iterations = iterations;
    route->outcome.feasible = false;
    return false;
}
