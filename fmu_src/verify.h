/* Verification of a plan on the plant itself: Eq. 2 integrated under the route's motor
 * commands, not the chained form the planner solved. */
#ifndef NH_VERIFY_H
#define NH_VERIFY_H

#include "planner.h"

/* The largest |theta_j(T) - goal_j| after integrating Eq. 2 from q_start over the route's
 * horizon under its commands, segment by segment (no step straddles a joint of two segments).
 * Returns a negative value when the integrator gives up (commands near a singularity). */
double nh_route_plant_error(const Route *route, const double q_start[NH_STATES],
                            const double q_goal[NH_STATES], double tolerance, double max_step);

#endif
