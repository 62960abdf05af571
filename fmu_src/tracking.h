/* Closed-loop execution of a planned route: a path-following controller that turns the measured
 * configuration into the two motor speed references, and correction moves near the goal.
 *
 * Every route the planner makes is a chain of polynomial segments with v1 = b1 constant on each,
 * so on a segment phi = phi0 + b1 tau and the measured phi says how far along the segment the arm
 * is (its path time tau), whatever motor 1's lag (a segment with b1 = 0 turns theta1 alone: its
 * path time is the schedule's). Along the path the chained form is a chain of
 * integrators in tau (dz_{c+1}/dtau = b1 z_c, dz2/dtau = v2 / rate), so the error of z2..z_{N+1} against
 * the reference at the measured tau has linear dynamics; a state feedback on dz2/dtau places its
 * poles at -gain (per second of path time). Time enters only through the progress rate, which the
 * controller sets (1 while the plan runs, a proportional pull towards the path's end after it) and
 * scales down when a motor would exceed its speed limit: the arm slows on the path rather than
 * leave it. See docs/closed_loop.md. FMI-free. */
#ifndef NH_TRACKING_H
#define NH_TRACKING_H

#include <stdbool.h>

#include "planner.h"
#include "sequence.h"
#include "steering.h"

typedef struct {
    double gain;            /* poles of the path error, per second of path time (> 0) */
    double progress_gain;   /* pull of phi towards the scheduled path time, 1/s (> 0) */
    double correction_time; /* the shortest leg of a correction sequence, s (> 0) */
    int max_corrections;    /* correction moves at most (>= 0) */
    double goal_tolerance;  /* done when every joint is this close to the goal, rad (> 0) */
    double u_limit[2];      /* motor speed limits, rad/s (0: none) */
    double ramp_time;       /* the rate ramps between 0 and 1 over this, at starts and stops, s (> 0) */
    double lag;             /* the motor loops' lag (1 / bandwidth), led by the feedforward, s (>= 0) */
    double hold;            /* the communication step the references are held over, s (0: unknown) */
    double resolution;      /* angle quantum of the measurement, rad (0: exact) */
} TrackingSettings;

/* LOST: the arm left the path so far (or the joints' clearance) that the linearised feedback no
 * longer holds; the controller stops the motors rather than drive on blindly. */
typedef enum { NH_TRACK_IDLE = 0, NH_TRACK_MOVING, NH_TRACK_DONE, NH_TRACK_LOST, NH_TRACK_CORRECTING } TrackingPhase;

typedef struct {
    int phase;          /* TrackingPhase */
    Route move;         /* the route being followed (a homing route: only its T) */
    bool pure;          /* the route is a homing route, run motion by motion (sequence.h) */
    PureSequence sequence;
    PlanRequest request; /* the plan's request (its goal, k and clearance) */
    Steering steering;  /* the correction sequence in force or done (count 0: none yet) */
    bool stopped;       /* the route has ended and the arm was stopped (corrections allowed) */
    double correction_start; /* correcting, before the first sequence: when it is planned */
    double move_start;  /* when the move in force began */
    int stop_count;     /* where the route stops (its end, phi's reversals, motor 2's jumps) */
    double stops[NH_MAX_SEGMENTS]; /* as path times, increasing */
    int segment;        /* its segment in force */
    int corrections;    /* correction sequences started */
    double done_time;   /* when the motion ended: the goal reached within the tolerance, no correction
                           left or possible, or tracking lost (-1: not yet) */
    double path_time;   /* tau reached on the move, 0 .. move.T (from the measured phi) */
    double chained_error; /* largest |z_c - z_c,ref| over z2..z_{N+1} at the measured tau */
    double goal_error;    /* largest |theta_j - goal_j| of the measured configuration, rad */
    double rate;          /* the progress rate commanded */
    double measured_rate; /* the progress rate measured over the last update */
    double last_time;     /* time and phi of the last update, for the measured rate */
    double last_phi;
    double reference[2];  /* the motor speed references u1, u2, rad/s */
} Tracker;

/* Start following `route` (usable: converged and feasible) at `time`. */
void nh_tracker_start(Tracker *tracker, const Route *route, const PlanRequest *request, double time);

/* Start running a homing route (usable) from request->q_start at `time`; nh_tracker_update
 * then gets it as `pure`. */
void nh_tracker_start_pure(Tracker *tracker, const PurePlan *pure, const PlanRequest *request, double time);

/* The references for the measured configuration q at `time`: moves along the route; when it has
 * ended off the goal, runs correction sequences of pure motions (steering.h) planned from q;
 * once done, holds the route's end or the last sequence's. */
void nh_tracker_update(Tracker *tracker, const TrackingSettings *settings, double time,
                       const double q[NH_STATES], const PurePlan *pure);

/* The longest the route's own run can take from the tracker's start (s), before any correction:
 * a polynomial route's schedule (its horizon and ramps); a homing route's motions, each stretched
 * within the limits, settled, and awaited for its whole patience, for a communication step of
 * `hold`. */
double nh_tracker_time_bound(const Tracker *tracker, const TrackingSettings *settings, const PurePlan *pure,
                             double hold);

/* Whether restored bytes can be a tracker: phase known, counts and indices in range (a homing
 * route's motion index: against NH_PURE_MAX_MOTIONS; the owner checks it against its route). */
bool nh_tracker_consistent(const Tracker *tracker);

#endif
