/* The `scp` planner: steering with phi as the independent variable. With s = z1 - z1(0) the
 * chained form is a chain of integrators (dz2/ds = w, dz3/ds = z2, dz4/ds = z3, dz5/ds = z4),
 * so for a given total excursion S every path is affine in w, the end conditions are linear
 * and Eq. 10's domain becomes state constraints on (z2, z3, z4). w is piecewise linear over
 * SCP_INTERVALS equal pieces of s; the domain constraints are linearised about the current
 * path and the path moved by Gauss-Newton steps on their violations, the end conditions held
 * exactly (sequential convex programming). S is searched over sign and size. */
#ifndef NH_SCP_H
#define NH_SCP_H

#include <stdbool.h>

#include "planner.h"

#define SCP_INTERVALS 32

#if SCP_INTERVALS > NH_MAX_SEGMENTS
#error "an scp route needs one segment per interval of w"
#endif

/* Plan a route of SCP_INTERVALS segments (v1 = S / T, v2 linear in t on each), trying the
 * `excursions` most promising values of S, whose sampled path keeps every |cos th1..th3| at or below sqrt(1 - request->min_sin^2) with room to spare.
 * Returns false, with route->outcome describing the least-violating attempt, when no excursion
 * tried leads there. The route's feasibility is then decided by the caller's finer checks. */
bool nh_plan_scp(const PlanRequest *request, int excursions, Route *route);

/* As nh_plan_scp, trying the excursions ranked `first` .. `first + excursions - 1` (0: the most
 * promising), so that a caller can try the few likeliest first and the rest later. */
bool nh_plan_scp_ranks(const PlanRequest *request, int first, int excursions, Route *route);

/* Excursions tried by default (both signs of every size), and by the legs of a via route,
 * where many legs are tried and each should fail fast. */
#define SCP_ALL_EXCURSIONS 22
#define SCP_LEG_EXCURSIONS 6
/* robust tries this many of the likeliest before its via configurations and the rest after
 * them: on 2,000 seeded pairs 415 of 421 scp plans came from the best six, and a pair that
 * gets none tried all 22 before its via route (a 10 ms scan). */
#define SCP_FIRST_EXCURSIONS 6

#endif
