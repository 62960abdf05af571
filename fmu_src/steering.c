#include <math.h>
#include <string.h>

#include "flow.h"
#include "linalg.h"
#include "steering.h"

#define NH_STEER_PI 3.14159265358979323846
/* The flows are integrated this finely: far below any residual a sequence corrects. */
#define FLOW_TOLERANCE 1e-12
/* The clearance is checked at least this often along a phi leg, rad of phi (a joint turns at
 * most k times as far). */
#define CHECK_PIECE 0.05
#define MAX_PIECES 10000
/* Unchecked (Newton's residuals), the flow takes steps up to this long, rad of phi: its series
 * grows its order to keep the tolerance (flow.h), and a few long steps cost far less than many
 * short ones (steps of CHECK_PIECE took 4.5 times the instructions for the same plans). */
#define FREE_STEP 1.0
/* Newton's method on the N end conditions: converged below this (rad), at most this many
 * iterations, steps no longer than this (rad) so that a far start does not jump out of the domain. */
#define NEWTON_TOLERANCE 1e-13
#define STALLED_TOLERANCE 1e-11
#define NEWTON_ITERATIONS 25
#define NEWTON_MAX_STEP 0.3
#define DIFFERENCE_STEP 1e-7
/* Pulses of theta1 beyond this would be no small correction (rad). */
#define MAX_PULSE 1.0
/* A sequence that keeps this far from the singular angles is taken at once (rad, 10 deg). */
#define SAFE_MARGIN 0.1745
/* The phi positions a sequence visits, relative to its start, before it returns: pulses of theta1
 * at the start and at each of the N-2 nodes. Tried in turn: larger excursions need smaller pulses
 * (a displacement of the last joint needs pulses of order (error) / (k A)^(N-1)), one-sided ones
 * and smaller ones fit beside the clearance (phi swings joint 2 by k cos(theta1) per radian).
 * A two-sided excursion of amplitude A visits A, -A, A/2, -A/2, ...; a one-sided one A, A/2,
 * A/4, ...: the nodes are distinct from each other and from the start, which keeps the pulses'
 * system regular. Each amplitude is tried with both signs. */
typedef struct {
    double amplitude;
    bool two_sided;
} Excursion;
static const Excursion CANDIDATES[] = {
    {0.6, true}, {1.0, true}, {0.6, false}, {1.0, false}, {0.35, true}, {0.35, false}, {1.4, true}, {0.2, false},
};
/* Tried only where none of those gives a sequence: the larger excursions that six joints and
 * more need for a residual of a few thousandths of a degree. */
static const Excursion WIDER[] = {{2.0, true}, {2.0, false}, {3.0, true}, {3.0, false}, {4.0, true}};
#define CANDIDATE_COUNT (2 * (int)(sizeof CANDIDATES / sizeof CANDIDATES[0]))
#define WIDER_COUNT (2 * (int)(sizeof WIDER / sizeof WIDER[0]))
#define NODES (NH_JOINTS - 2) /* phi positions besides the start */
#define PULSES (NH_JOINTS - 1)
#define UNKNOWNS NH_JOINTS /* the pulses and the last leg's free end */

typedef struct {
    double at[NODES > 0 ? NODES : 1];
} Nodes;

/* Candidate c: CANDIDATES[c / 2], positive first. */
static Nodes candidate_nodes(int c) {
    Excursion excursion = c < CANDIDATE_COUNT ? CANDIDATES[c / 2] : WIDER[(c - CANDIDATE_COUNT) / 2];
    double value = (c % 2 ? -1.0 : 1.0) * excursion.amplitude;
    Nodes nodes = {{0.0}};
    for (int i = 0; i < NODES; i++) {
        nodes.at[i] = excursion.two_sided && i % 2 == 1 ? -nodes.at[i - 1] : value;
        if (!excursion.two_sided || i % 2 == 1) value *= 0.5;
    }
    return nodes;
}

/* The phi turns of the sequence: start to the first node, node to node, the last node back to
 * the start plus the free end. */
static void sequence_turns(const Nodes *nodes, double free_end, double turns[PULSES]) {
    double at = 0.0;
    for (int i = 0; i < NODES; i++) {
        turns[i] = nodes->at[i] - at;
        at = nodes->at[i];
    }
    turns[PULSES - 1] = -at + free_end;
}

/* How far joints 1..N-1 stay from their singular angles 0 and pi (the last one drives nothing), rad. */
static double margin(const double q[NH_STATES]) {
    double nearest = INFINITY;
    for (int j = 1; j < NH_JOINTS; j++) nearest = fmin(nearest, fmin(q[j], NH_STEER_PI - q[j]));
    return nearest;
}

static bool clear(const SteeringRequest *request, const double q[NH_STATES]) {
    double nearest = margin(q);
    return nearest > 0.0 && sin(nearest) >= request->min_sin;
}

/* Turn phi by `turn` with theta1 held; false if the flow fails. With `nearest`, the path's
 * margin (margin()) is checked every CHECK_PIECE of phi and the least one kept in it. */
static bool turn_phi(const SteeringRequest *request, double q[NH_STATES], double turn, double *nearest) {
    double direction = turn >= 0.0 ? 1.0 : -1.0; /* u1 = +-1: phi is the independent variable */
    double count = nearest ? ceil(fabs(turn) / CHECK_PIECE) : 1.0;
    int pieces = count >= 1.0 && count <= MAX_PIECES ? (int)count : (count >= 1.0 ? MAX_PIECES : 1);
    for (int i = 0; i < pieces; i++) {
        if (nh_plant_flow(&request->discs, direction, 0.0, fabs(turn) / pieces, FLOW_TOLERANCE,
                          nearest ? CHECK_PIECE : FREE_STEP, MAX_PIECES, q) != 0) {
            return false;
        }
        if (nearest) *nearest = fmin(*nearest, margin(q));
    }
    return true;
}

/* Where the sequence with pulses x[0..N-2] and free end x[N-1] takes q (in place); with
 * `nearest`, the least margin on the way. */
static bool run_sequence(const SteeringRequest *request, const Nodes *nodes, const double x[UNKNOWNS],
                         double q[NH_STATES], double *nearest) {
    double turns[PULSES];
    sequence_turns(nodes, x[UNKNOWNS - 1], turns);
    for (int i = 0; i < PULSES; i++) {
        q[1] += x[i];
        if (nearest) *nearest = fmin(*nearest, margin(q));
        if (!turn_phi(request, q, turns[i], nearest)) return false;
    }
    return true;
}

static bool residual(const SteeringRequest *request, const Nodes *nodes, const double q0[NH_STATES],
                     const double goal[NH_STATES], const double x[UNKNOWNS], double f[UNKNOWNS]) {
    double q[NH_STATES];
    memcpy(q, q0, sizeof q);
    if (!run_sequence(request, nodes, x, q, NULL)) return false;
    for (int j = 0; j < UNKNOWNS; j++) f[j] = q[j + 1] - goal[j + 1];
    return true;
}

/* Newton's method from no pulses; true with x when converged. */
static bool solve(const SteeringRequest *request, const Nodes *nodes, const double q0[NH_STATES],
                  const double goal[NH_STATES], double x[UNKNOWNS]) {
    double f[UNKNOWNS];
    memset(x, 0, sizeof(double) * UNKNOWNS);
    if (!residual(request, nodes, q0, goal, x, f)) return false;
    for (int iteration = 0; iteration < NEWTON_ITERATIONS; iteration++) {
        double worst = 0.0;
        for (int j = 0; j < UNKNOWNS; j++) worst = isnan(f[j]) ? INFINITY : fmax(worst, fabs(f[j]));
        if (worst < NEWTON_TOLERANCE) return true;
        double jacobian[UNKNOWNS * UNKNOWNS], step[UNKNOWNS];
        for (int i = 0; i < UNKNOWNS; i++) {
            double shifted[UNKNOWNS], g[UNKNOWNS];
            memcpy(shifted, x, sizeof shifted);
            shifted[i] += DIFFERENCE_STEP;
            if (!residual(request, nodes, q0, goal, shifted, g)) return false;
            for (int j = 0; j < UNKNOWNS; j++) jacobian[j * UNKNOWNS + i] = (g[j] - f[j]) / DIFFERENCE_STEP;
        }
        for (int j = 0; j < UNKNOWNS; j++) step[j] = -f[j];
        if (nh_solve_dense(jacobian, step, UNKNOWNS) != 0) return false;
        double longest = 0.0;
        for (int j = 0; j < UNKNOWNS; j++) longest = fmax(longest, fabs(step[j]));
        double scale = longest > NEWTON_MAX_STEP ? NEWTON_MAX_STEP / longest : 1.0;
        for (int j = 0; j < UNKNOWNS; j++) x[j] += scale * step[j];
        if (!residual(request, nodes, q0, goal, x, f)) return false;
    }
    /* Where the flows' series orders change with x the residual can stall near their tolerance:
     * that is still far below any error a sequence corrects. */
    for (int j = 0; j < UNKNOWNS; j++) {
        if (!(fabs(f[j]) < STALLED_TOLERANCE)) return false; /* NaN too */
    }
    return true;
}

/* A smooth profile of `distance` at most `speed` fast (the quintic's peak is 1.875 times its
 * mean speed), no shorter than `shortest`; nothing to turn takes no time. */
static double profile_duration(double shortest, double speed, double distance) {
    if (distance == 0.0) return 0.0;
    return fmax(shortest, 1.875 * fabs(distance) / speed);
}

bool nh_steering_plan(const SteeringRequest *request, const double q[NH_STATES],
                      const double goal[NH_STATES], double time, Steering *steering) {
    if (!clear(request, q) || !(request->speed[0] > 0.0) || !(request->speed[1] > 0.0)) return false;
    /* The first candidate that keeps SAFE_MARGIN, else the one with the largest margin: a path
     * that grazes the clearance leaves a mismatched motor's overshoot no room. */
    double best_margin = -1.0, best_x[UNKNOWNS] = {0.0};
    Nodes best = {{0.0}};
    for (int c = 0; c < CANDIDATE_COUNT + WIDER_COUNT && best_margin < SAFE_MARGIN; c++) {
        if (c == CANDIDATE_COUNT && best_margin >= 0.0) break; /* the wider ones only where none serves */
        Nodes nodes = candidate_nodes(c);
        double x[UNKNOWNS], check[NH_STATES], nearest = margin(q);
        if (!solve(request, &nodes, q, goal, x)) continue;
        bool small = true;
        for (int i = 0; i < PULSES; i++) small = small && fabs(x[i]) <= MAX_PULSE;
        if (!small) continue;
        memcpy(check, q, sizeof check);
        if (!run_sequence(request, &nodes, x, check, &nearest)) continue;
        if (!(nearest > 0.0 && sin(nearest) >= request->min_sin) || nearest <= best_margin) continue;
        best_margin = nearest;
        best = nodes;
        memcpy(best_x, x, sizeof best_x);
    }
    if (best_margin < 0.0) return false;
    Steering plan;
    memset(&plan, 0, sizeof plan);
    plan.count = NH_STEERING_LEGS;
    plan.leg_start = time;
    plan.hold[0] = q[0];
    plan.hold[1] = q[1];
    double turns[PULSES];
    sequence_turns(&best, best_x[UNKNOWNS - 1], turns);
    double phi = q[0], theta1 = q[1];
    for (int i = 0; i < PULSES; i++) {
        theta1 += best_x[i];
        phi += turns[i];
        plan.legs[2 * i] = (SteeringLeg){1, theta1, profile_duration(request->min_duration, request->speed[1], best_x[i])};
        plan.legs[2 * i + 1] = (SteeringLeg){0, phi, profile_duration(request->min_duration, request->speed[0], turns[i])};
    }
    for (int i = 0; i < plan.count; i++) {
        if (!isfinite(plan.legs[i].duration)) return false; /* a speed limit too small to turn at */
    }
    *steering = plan;
    return true;
}

/* The quintic rest-to-rest profile at u (a fraction of its duration): the share of the way,
 * its rate and its second derivative (per unit of duration and its square). */
void nh_quintic(double u, double *position, double *rate, double *curvature) {
    if (u <= 0.0 || u >= 1.0) {
        *position = u <= 0.0 ? 0.0 : 1.0, *rate = 0.0, *curvature = 0.0;
    } else {
        *position = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
        *rate = 30.0 * u * u * (1.0 - u) * (1.0 - u);
        *curvature = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);
    }
}

/* The next leg takes over: its profile from the last one's target. */
static void next_leg(Steering *steering, double time) {
    const SteeringLeg *leg = &steering->legs[steering->leg];
    steering->hold[leg->motor] = leg->target;
    if (leg->duration > 0.0) steering->leg_start = time;
    steering->leg++;
}

bool nh_steering_update(Steering *steering, const SteeringControl *control, double time, double reference[2]) {
    /* Legs with nothing to turn, and legs whose profile and settling are over, give way. */
    while (steering->leg < steering->count) {
        const SteeringLeg *leg = &steering->legs[steering->leg];
        /* (a leg with nothing to turn gives way whatever the time: it has no profile to divide by) */
        if (leg->duration > 0.0 && time - steering->leg_start < leg->duration + control->settle) break;
        next_leg(steering, time);
    }
    reference[0] = reference[1] = 0.0;
    if (steering->leg >= steering->count) return true;
    const SteeringLeg *leg = &steering->legs[steering->leg];
    double distance = leg->target - steering->hold[leg->motor];
    reference[leg->motor] = nh_profile_reference(distance, leg->duration, time - steering->leg_start, control->lag,
                                                 control->hold);
    return false;
}

double nh_profile_reference(double distance, double duration, double elapsed, double lag, double hold) {
    double position, rate, curvature, u = elapsed / duration;
    nh_quintic(u, &position, &rate, &curvature);
    /* The loop lags like a first order system of time constant `lag`, whose exact inverse is
     * v + lag dv/dt. The reference is held over the next step (taken as long as the last one):
     * it is that inverse's mean over the step, so that the held references add up to the leg's
     * travel exactly (the value at each step's start would not). */
    if (hold > 0.0) {
        double next_position, next_rate, next_curvature;
        nh_quintic(u + hold / duration, &next_position, &next_rate, &next_curvature);
        return distance * ((next_position - position) + lag * (next_rate - rate) / duration) / hold;
    }
    return distance * (rate + lag * curvature / duration) / duration;
}

bool nh_steering_rest(const Steering *steering, const Discs *discs, const double q[NH_STATES], double rest[NH_STATES]) {
    memcpy(rest, q, sizeof(double) * NH_STATES);
    if (steering->count < 1 || steering->leg < steering->count) return true;
    /* The loops' remaining travel: each motor's last target less where it is now. */
    SteeringRequest flow = {.discs = *discs};
    rest[1] = steering->hold[1];
    return turn_phi(&flow, rest, steering->hold[0] - q[0], NULL);
}

bool nh_steering_consistent(const Steering *steering) {
    if (steering->count < 0 || steering->count > NH_STEERING_LEGS) return false;
    if (steering->leg < 0 || steering->leg > steering->count) return false;
    if (!isfinite(steering->leg_start)) return false;
    for (int i = 0; i < 2; i++) {
        if (!isfinite(steering->hold[i])) return false;
    }
    for (int i = 0; i < steering->count; i++) {
        const SteeringLeg *leg = &steering->legs[i];
        if ((leg->motor != 0 && leg->motor != 1) || !isfinite(leg->target) || !(leg->duration >= 0.0) ||
            !isfinite(leg->duration)) {
            return false;
        }
    }
    return true;
}
