/* The `gentle` planner: a small move for a small displacement, as closed-loop execution needs for
 * its corrections near the goal. Moving phi in one direction drags z_{N+1} by the integral of z_N (and
 * the others likewise), so a one-way path needs a long excursion just to undo that drift, however
 * small the displacement. Out and back cancels it: phi runs out by an amplitude a and back over
 * two legs of T/2 (v1 = +-2a/T), and with v2 = 0 on both legs the path retraces itself exactly.
 * The end state is affine in the two legs' v2 coefficients (cubics), so for each amplitude the
 * least-norm v2 that reaches the goal is one pseudo-inverse solve: zero displacement gives zero
 * v2, a small one a small v2. The amplitude is searched for the slowest motors (the larger of
 * max |u1| and max |u2|, each over its limit where one is set) among the paths that keep the
 * clearance. */
#ifndef NH_GENTLE_H
#define NH_GENTLE_H

#include <stdbool.h>

#include "planner.h"

/* Plan a two-segment out-and-back route; returns false (route->outcome infeasible) when no
 * amplitude tried keeps the clearance and reaches the goal. */
bool nh_plan_gentle(const PlanRequest *request, Route *route);

#endif
