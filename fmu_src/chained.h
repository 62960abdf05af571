/* Chained form of the four-joint manipulator: coordinates (Eq. 4), their inverse (Eq. 10),
 * and the corrected input transform (Eq. 5 as re-derived in docs/model.md). */
#ifndef NH_CHAINED_H
#define NH_CHAINED_H

#include "kinematics.h"

/* Eq. 4: z1 = phi, z2 = k^3 (c1 s2 s3 - c2^2 c3), z3 = -k^2 c2 s3, z4 = k c3, z5 = th4. */
void nh_to_chained(double k, const double q[NH_STATES], double z[NH_CHAIN]);

/* How far a point (or a path) of z is inside Eq. 10's domain. */
typedef struct {
    double min_sin;   /* min of sin th1..th3 on the branch th in (0, pi) */
    double min_slack; /* min of 1 - |acos argument| over the three acos of Eq. 10 */
} DomainMargin;

/* On the branch th1..th3 in (0, pi) every acos argument of Eq. 10 is a cosine, and all of
 * Eq. 10's domain, the sines and the input transform follow from the squared cosines, which z
 * gives with no square root. The largest squared cosine ("worst") therefore decides the
 * margin: >= 1 means outside; 4 marks a cosine that is undefined because a sine before it
 * vanished. */
DomainMargin nh_margin_from_worst(double worst_cos_squared);

/* The single number the FMU reports: min(min_sin, min_slack). */
double nh_margin_value(DomainMargin margin);

/* Eq. 10 on the branch th1..th3 in (0, pi). Arguments outside [-1, 1] are clamped so the
 * angles stay finite; the returned margin is then negative, which is how callers tell. */
DomainMargin nh_from_chained(double k, const double z[NH_CHAIN], double q[NH_STATES]);

/* The corrected input transform, v1 = u1, v2 = k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3) u1
 * - k^3 s1 s2 s3 u2, solved for the motor speeds at a point of z: one square root, no
 * trigonometry.
 * Returns the worst squared cosine; the speeds are zero where it is >= 1. */
double nh_chained_motor_inputs(double k, const double z[NH_CHAIN], double v1, double v2,
                               double *u1, double *u2);

/* The worst (largest) squared cosine of th1..th3 at a point of z: >= 1 outside the domain. */
double nh_chained_worst_cos_squared(double k, const double z[NH_CHAIN]);

/* For scanning a path: the worst squared cosine and u2^2 (zero outside), no square root. */
double nh_chained_scan_point(double k, const double z[NH_CHAIN], double v1, double v2,
                             double *u2_squared);

#endif
