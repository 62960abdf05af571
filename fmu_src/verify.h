/* Verification of a plan on the plant itself: Eq. 2 integrated under the route's motor
 * commands, not the chained form the planner solved. */
#ifndef NH_VERIFY_H
#define NH_VERIFY_H

#include "integrator.h" /* StepLog */
#include "planner.h"

/* Step attempts the verification may use in all: typical plans take a few hundred; a plan
 * whose commands need far more spikes near a singularity (where u2 ~ 1 / (s1 s2 s3)) between
 * the samples of the domain check, and no motor could follow it. */
#define NH_VERIFY_MAX_ATTEMPTS 20000L

/* The largest |theta_j(T) - goal_j| after integrating Eq. 2 from q_start over the route's
 * horizon under its commands, segment by segment (no step straddles a joint of two segments).
 * Returns a negative value when the integrator gives up or the attempts run out. min_sin: the
 * smallest sin th1..th3 of the plant at the integrator's accepted steps, which crowd where the
 * path nears a singularity (u2 ~ 1 / (s1 s2 s3)): a check between the domain samples. q_end: the
 * plant at T (stepping in planned mode takes the same steps, so it reaches the same state).
 * log (NULL: none) is emptied and gets the accepted steps, for that stepping to replay. */
double nh_route_plant_error(const Route *route, const double q_start[NH_STATES],
                            const double q_goal[NH_STATES], double tolerance, double max_step,
                            double *min_sin, double q_end[NH_STATES], StepLog *log);

#endif
