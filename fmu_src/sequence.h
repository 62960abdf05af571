/* Closed-loop execution of a homing route (pure_plan.h): its motions as legs of one motor each.
 *
 * A pure motion ends where its motors' travel says, however the lagging motors time it: with
 * joint 1 held the later joints are functions of phi alone, and with phi held only joint 1
 * moves. So each motion runs as a correction sequence's legs do (steering.h): the moving motor
 * follows the motion's minimum-jerk profile (led by the motors' lag, averaged over the held
 * step), and then settles before the next motion starts. A proportional pull on both motor
 * angles towards the route's (absolute: the sums of the motions so far) keeps a saturated or
 * mismatched motor from carrying its miss into the next motion; its gain is bounded by the lag
 * as the path loop's is, and the next motion waits until both angles are on the route (the
 * later joints move with phi at the angle joint 1 then has). A motion faster than the speed
 * limits allow, or shorter than a few lags and held steps, is stretched: the arm slows along the
 * route instead of leaving it. The clock starts at the first update that knows the held step. What is left at the end, of second order in the
 * overlaps of the motors' tails, the tracker's correction sequences remove. FMI-free. */
#ifndef NH_SEQUENCE_H
#define NH_SEQUENCE_H

#include <stdbool.h>

#include "pure_plan.h"

typedef struct {
    double lag;         /* the motors' lag, led by the profile, s (>= 0) */
    double hold;        /* the references are held this long (the communication step), s (0: unknown) */
    double settle;      /* each motion is followed by this much settling, s (>= 0) */
    double gain;        /* the pull on the motor angles, 1/s (>= 0) */
    double u_limit[2];  /* motor speed limits, rad/s (0: none) */
    double share;       /* a stretched motion's profile peaks at this share of its motor's limit */
    double min_duration; /* no motion's profile is shorter than this, s (a few lags and held steps) */
    double tolerance;   /* the next motion waits until both motor angles are this close, rad (> 0) */
    double patience;    /* ... but no longer than this after its settling, s */
} SequenceControl;

typedef struct {
    bool started;        /* the clock runs (from the first update that knows the held step) */
    int motion;          /* the motion in force; the route's count once all have settled */
    double motion_start; /* when it began, s */
    double from[2];      /* phi and theta1 as the route has them where it begins, rad */
} PureSequence;

/* Start at the route's first motion at `time`, from q (the route's start). */
void nh_sequence_start(PureSequence *sequence, const double q[NH_STATES], double time);

/* The two motor speed references at `time` for the measured q; error: the larger motor angle
 * error against the route's; path_time: how far along the route's own time the arm is. Returns
 * true once the last motion has settled (the references then only hold the route's end). */
bool nh_sequence_update(PureSequence *sequence, const PurePlan *plan, const SequenceControl *control, double time,
                        const double q[NH_STATES], double reference[2], double *error, double *path_time);

/* How long the motions take at the most from the sequence's start: each stretched, settled and
 * awaited for its whole patience, with the held step taken as `hold` (control->hold is ignored). */
double nh_sequence_time_bound(const PurePlan *plan, const SequenceControl *control, double hold);

/* Whether restored bytes can be a sequence over a route of `count` motions. */
bool nh_sequence_consistent(const PureSequence *sequence, int count);

#endif
