/* Correction moves near the goal made of pure motions: one motor turns while the other holds.
 *
 * With theta1 held (u2 = 0) the joints 2..N are functions of phi alone (theta_{j+1}' = k cos
 * theta_j u1 integrates in phi), and with phi held (u1 = 0) only theta1 moves. So a sequence of
 * such legs ends where its leg *displacements* say, however the lagging motors time them: the
 * motors' dynamics, which make a tracked route miss its end by up to a tenth of a degree, drop
 * out. A sequence from the measured configuration: theta1 pulses at N-1 phi positions (the
 * start and N-2 nodes, e.g. +A and -A for four joints) and a last phi leg of free length, has N
 * unknowns for the N joints, which Newton's method finds on the exact flows (the pulses act like the columns of a Vandermonde
 * matrix in the remaining phi travel, so the system is regular for distinct nodes). Each sequence leaves
 * only where its legs overlap (a motor's settling tail while the other turns), an error of second
 * order in the pulses, so repeated sequences contract the residual geometrically. See
 * docs/closed_loop.md. FMI-free. */
#ifndef NH_STEERING_H
#define NH_STEERING_H

#include <stdbool.h>

#include "kinematics.h"

/* pulse, phi to the first node, ..., pulse, phi back plus the free end: a pulse and a phi leg
 * for each of the N-1 pulses */
#define NH_STEERING_LEGS (2 * (NH_JOINTS - 1))

typedef struct {
    int motor;       /* 0: motor 1 turns phi; 1: motor 2 turns theta1 */
    double target;   /* where the turned angle goes, rad */
    double duration; /* the leg's smooth profile lasts this long, s (0: nothing to turn) */
} SteeringLeg;

typedef struct {
    int count;        /* legs planned (0: none) */
    int leg;          /* the leg in force; count once every leg is done (then both angles hold) */
    double leg_start; /* when the leg in force began, s */
    double hold[2];   /* phi's and theta1's last targets: where the leg in force starts, rad */
    SteeringLeg legs[NH_STEERING_LEGS];
} Steering;

typedef struct {
    Discs discs;       /* friction ratio of each disc */
    double min_sin;    /* joints 1..N-1 keep sin(theta) >= this along the sequence */
    double speed[2];   /* the legs' profiles turn each motor at most this fast, rad/s (> 0) */
    double min_duration; /* no leg is shorter than this, s (>= 0): lagging motors follow smoothly */
} SteeringRequest;

/* Plan a sequence from the measured q to the goal's joints (phi is free). False if no
 * candidate excursion gives a converged sequence within the clearance; *steering is then
 * untouched. */
bool nh_steering_plan(const SteeringRequest *request, const double q[NH_STATES],
                      const double goal[NH_STATES], double time, Steering *steering);

typedef struct {
    double lag;    /* the motors' lag, led by the profiles, s */
    double hold;   /* the references are held this long (the communication step), s (0: unknown) */
    double settle; /* a leg's profile is followed by this much settling before the next leg, s */
} SteeringControl;

/* The two motor speed references at `time`: the leg in force follows its profile, the other
 * motor is still. The legs are open loop: a speed loop with integral action has unit gain at
 * rest, so the references' integral is the travel it makes, however it lags (its inductance,
 * a mismatched motor); the loop closes between sequences, each planned from the measured
 * configuration. Returns true once every leg is done (the references then stay zero). */
bool nh_steering_update(Steering *steering, const SteeringControl *control, double time, double reference[2]);

/* Where the arm comes to rest from the measured q once a finished sequence's motors have
 * settled: theta1 and phi at their last targets (their loops' remaining travel), joints 2..N
 * along phi's flow; q itself while a sequence runs or before one. False if the flow fails. */
bool nh_steering_rest(const Steering *steering, const Discs *discs, const double q[NH_STATES], double rest[NH_STATES]);

/* The minimum-jerk profile 10 u^3 - 15 u^4 + 6 u^5 at u (0 before, 1 after), with its first and
 * second derivatives in u: every leg's, and a homing route's motions' (sequence.h). */
void nh_quintic(double u, double *position, double *rate, double *curvature);

/* The speed reference at `elapsed` into a profile of `distance` over `duration` for a loop that
 * lags by `lag` (led by the lag's exact inverse), held over the next `hold` seconds as its mean
 * there (0: its value now): every leg's, and a homing route's motions' (sequence.h). */
double nh_profile_reference(double distance, double duration, double elapsed, double lag, double hold);

/* Whether restored bytes can be a sequence: counts and indices in range, values finite. */
bool nh_steering_consistent(const Steering *steering);

#endif
