/* The plant's flow under constant motor speeds, by Taylor series: what a communication step of
 * the external and tracking modes is (the master holds u1, u2 over it), and what a pure motion
 * of the correction sequences is (u2 = 0).
 *
 * With u1, u2 constant, phi and theta1 are linear in t and every later joint is the integral of
 * k_j u1 cos(theta_j), disc j's ratio: the Taylor coefficients of theta_{j+1} follow from those of
 * cos theta_j by one division, and those of cos and sin of a series by the recurrences
 * (cos x)' = -sin x x', (sin x)' = cos x x'. The solution is entire (no singularity at any
 * finite t), so the series converges for every step; the order grows until the terms left out
 * are below the tolerance (7 for a 0.01 s step at 1 rad/s, 13 at 20 rad/s), and the step is cut only
 * when NH_FLOW_MAX_ORDER terms would not do. One step costs about what one or two derivative
 * evaluations of an explicit Runge-Kutta step would, with a truncation error the tolerance
 * bounds term by term rather than by an error estimate. See docs/flow.md. FMI-free. */
#ifndef NH_FLOW_H
#define NH_FLOW_H

#include "kinematics.h"

#define NH_FLOW_MAX_ORDER 24

/* Advance q (phi, theta1..thetaN) by `duration` (>= 0) under constant u1, u2, in steps of at
 * most max_step (> 0), each with a truncation error of at most tolerance * (1 + |q_i|) in every
 * component. Returns 0; -1 when a state is not finite (q is then left at the last finite step);
 * -2 when more than max_steps steps would be needed (q is left where they reached). */
int nh_plant_flow(const Discs *discs, double u1, double u2, double duration, double tolerance, double max_step,
                  long max_steps, double q[NH_STATES]);

#endif
