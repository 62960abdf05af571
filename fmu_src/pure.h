/* A route of pure motions (homing.h) in time, and the plant under it.
 *
 * Motion i runs over [offset[i], offset[i+1]]: one motor turns by the motion's amount along the
 * minimum-jerk profile s(r) = 10 r^3 - 15 r^4 + 6 r^5 (r = 0..1 of the motion's time), whose speed
 * and acceleration are zero at both ends, so the commands are continuous and a motor's speed
 * loop can follow them; the other motor is still. A motion's peak speed is 15/8 of its amount
 * over its duration, and durations are shared so that every motion reaches the same fraction of
 * its motor's limit: the route's shortest horizon within the limits is then the sum of 15/8
 * |amount| / limit over its motions, and any longer one scales all durations alike. FMI-free. */
#ifndef NH_PURE_H
#define NH_PURE_H

#include <stdbool.h>

#include "homing.h"
#include "integrator.h" /* StepLog */

/* The exact flows' accuracy for homing routes, in planning and in the planned configuration. */
#define NH_PURE_FLOW_TOLERANCE 1e-13

typedef struct {
    int count;                              /* motions, as the route's */
    double T;                               /* the whole horizon */
    double offset[NH_PURE_MAX_MOTIONS + 1]; /* when each motion starts; offset[count] = T */
} PureTiming;

/* Time the route over T (> 0) for the motor speed limits u_limit (wheel, joint 1; rad/s; one not
 * above 0 counts as 1 rad/s).
 * Returns the shortest horizon within the limits (the T at which the fastest motion just
 * reaches its limit). */
double nh_pure_time(const PureRoute *route, double T, const double u_limit[2], PureTiming *timing);

/* The motion in force at time t (clamped into 0 .. count-1; -1 for an empty route). */
int nh_pure_motion_at(const PureTiming *timing, double t);

/* The motor speeds u1 (wheel), u2 (joint 1) of motion i at time t (zero outside its span). */
void nh_pure_speeds(const PureRoute *route, const PureTiming *timing, int i, double t, double *u1, double *u2);

/* The largest speed of each motor over the route (u_max[0]: the wheel, u_max[1]: joint 1). */
void nh_pure_peak_speeds(const PureRoute *route, const PureTiming *timing, double u_max[2]);

/* Integrate the plant (Eq. 2, DOP853 at `tolerance`) from q_start under the timed route, motion
 * by motion (no step straddles two), and return the largest |theta_j(T) - goal_j|, negative if
 * the integrator gives up or more than max_attempts step attempts would be needed. min_sin: the
 * smallest sine of joints 1..N-1 at the accepted steps. log (NULL: none) is emptied and gets the
 * accepted steps, for planned-mode stepping to replay (it integrates each motion the same way). */
double nh_pure_plant_error(const Discs *discs, const PureRoute *route, const PureTiming *timing, const double q_start[NH_STATES],
                           const double q_goal[NH_STATES], double tolerance, double max_step, long max_attempts,
                           double *min_sin, double q_end[NH_STATES], StepLog *log);

/* The commands of motion i at time t (nh_pure_speeds) drive the plant: its derivative. */
void nh_pure_plant_derivative(const Discs *discs, const PureRoute *route, const PureTiming *timing, int i, double t,
                              const double q[NH_STATES], double dq[NH_STATES]);

/* Where a route says the arm is: the motions before time t applied by the exact flows, then the
 * one in force along its profile. The cursor keeps the configuration at the start of the last
 * motion reached, so a run of increasing times costs one flow per motion; an earlier time
 * starts over from the route's start. Plain data (part of a saved FMU state). */
typedef struct {
    int motion;              /* 0 .. count: the configuration q is at this motion's start */
    double start[NH_STATES]; /* the route's start */
    double q[NH_STATES];
} PureCursor;

void nh_pure_cursor_start(PureCursor *cursor, const double q_start[NH_STATES]);

/* The planned configuration (phi, theta1..thetaN) at time t (clamped to the horizon). Returns
 * false (q left at the cursor's) where a flow failed, which a consistent route cannot do. */
bool nh_pure_configuration(const Discs *discs, const PureRoute *route, const PureTiming *timing, double t, PureCursor *cursor,
                           double q[NH_STATES]);

/* Whether restored bytes can be a timed route with its cursor: counts within their arrays, the
 * kinds known, amounts finite and within a wheel motion's bound, offsets from 0 to T in order. */
bool nh_pure_consistent(const PureRoute *route, const PureTiming *timing, const PureCursor *cursor);

#endif
