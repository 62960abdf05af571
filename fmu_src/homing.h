/* Routes of pure motions through the home configuration, for any number of joints.
 *
 * A pure motion turns one motor only: joint 1 alone (phi held, nothing else moves), or the
 * friction wheel alone (joint 1 held; joints 2..n move along phi). With joints 1..j-2 at 90 deg
 * a wheel motion leaves joints 1..j-1 where they are and moves joint j at the constant rate
 * k_{j-1} cos(theta_{j-1}) (disc j-1's ratio): so joint j can be set exactly by a wheel motion between a sequence that
 * takes joint j-1 from 90 deg to 90 + delta and that sequence reversed (which undoes its effect
 * on joint j exactly). Applied from joint 1 up, this takes any configuration to home (joints
 * 1..n-1 at 90 deg); a route is start -> home, the last joint set at home, home -> goal (the
 * goal's homing reversed). Only the joints after the one being set drift, and the search is
 * over the choices that keep them inside the clearance: the sign and size of each level's
 * delta, the pieces a homing move and its swings are cut into, and a first wheel motion. docs/joints.md
 * explains it. FMI-free. */
#ifndef NH_HOMING_H
#define NH_HOMING_H

#include <stdbool.h>

#include "kinematics.h"

/* Eight joints' routes take about 2,000 motions, but a tangled configuration's route, split into
 * many pieces, takes up to ten times that: at 4,096, 11 of 60 seeded eight-joint configurations
 * failed to home (some only on this limit), at 16,384 7 of 60; seven joints 6 and 3 of 200. At
 * 32,768, with the finest cuts, 10 of 1,000 seven-joint configurations fail instead of 18, and
 * 10 of 100 eight-joint ones instead of 13. The price is memory: a route is 295 kB, a homing
 * search's working space 1.2 MB, and a saved FMU state (the timed route in it) about 0.6 MB. */
#if NH_JOINTS <= 6 /* (homing_library.py's max_motions says the same) */
#define NH_PURE_MAX_MOTIONS 4096 /* six joints: 1 of 2,000 configurations fails to home either way */
#else
#define NH_PURE_MAX_MOTIONS 32768
#endif
#define NH_HOMING_MIN_K 1e-3        /* each disc's: a wheel motion's length goes as 1 / k */
#define NH_HOMING_END_ERROR 1e-10   /* rad */
/* No wheel motion is longer than this (rad): a far goal for the last joint, or a vanishing rate,
 * would otherwise turn the wheel for ever. */
#define NH_HOMING_LONGEST_WHEEL 1e4
/* Nor is a route's wheel travel, all motions summed (rad): planned routes turn it 23 to 600 rad,
 * and a restored state's route is replayed (about 2e-6 s a radian) wherever it is sampled. */
#define NH_HOMING_LONGEST_TRAVEL 2e4

typedef enum { PURE_JOINT1 = 0, PURE_WHEEL = 1 } PureKind;

typedef struct {
    int count;
    unsigned char kind[NH_PURE_MAX_MOTIONS]; /* PureKind */
    double amount[NH_PURE_MAX_MOTIONS];      /* joint 1's or the wheel's travel (rad) */
} PureRoute;

/* The planner's working space (about 150 kB up to six joints, 1.2 MB for seven and eight: an
 * FMU instance owns one). */
typedef struct {
    PureRoute start_home, goal_home, last, scratch;
    double end_miss; /* the last route planned: its replay's largest joint miss at the goal (rad) */
} HomingWork;

/* A route of pure motions from q_start to q_goal (phi, theta1..thetaN) keeping joints 1..N-1
 * within [asin(min_sin), pi - asin(min_sin)]; the last joint turns freely. Returns the
 * route's smallest distance to those bounds (rad) along its sampled paths, -INFINITY where no
 * route was found (route is then empty) or the arguments cannot be planned: a disc ratio not finite or
 * below NH_HOMING_MIN_K, tolerance not in (0, 1e-6], min_sin not in [0, 1), an angle not finite.
 * `tolerance`: the flows' accuracy. A route is returned only if its replay by the same flows
 * ends within NH_HOMING_END_ERROR of q_goal (phi aside). */
double nh_plan_homing(const Discs *discs, const double q_start[NH_STATES], const double q_goal[NH_STATES], double min_sin,
                      double tolerance, HomingWork *work, PureRoute *route);

/* How far the wheel turns along the route, its motions' amounts summed in size (rad). */
double nh_homing_wheel_travel(const PureRoute *route);

/* Apply motions first..last-1 of route to q (the plant's exact flows at `tolerance`; indices
 * clamped to the route). Returns the smallest distance of joints 1..N-1 to the bounds on the
 * way, sampled closely enough near the bounds to miss a crossing by at most 5e-5 rad, or
 * -INFINITY where a flow failed. */
double nh_homing_apply(const Discs *discs, const PureRoute *route, int first, int last, double min_sin, double tolerance,
                       double q[NH_STATES]);

#endif
