/* Chained form of the FMU's NH_JOINTS-joint manipulator (one friction ratio per disc), by chain.c's
 * generic recursion: coordinates (for four joints the paper's Eq. 4), their inverse (Eq. 10)
 * and the input transform (Eq. 5 as corrected in docs/model.md). */
#ifndef NH_CHAINED_H
#define NH_CHAINED_H

#include "kinematics.h"

/* z1 = phi, z_{N+1} = th_N, z_j = L_f1 z_{j+1}; for four joints Eq. 4:
 * z2 = k^3 (c1 s2 s3 - c2^2 c3), z3 = -k^2 c2 s3, z4 = k c3, z5 = th4 with one k (with one per
 * disc: z2 = k1 k2 k3 c1 s2 s3 - k2^2 k3 c2^2 c3, z3 = -k2 k3 c2 s3, z4 = k3 c3). */
void nh_to_chained(const Discs *discs, const double q[NH_STATES], double z[NH_CHAIN]);

/* The same, and the input transform at q (v2 = a u1 + e u2), from one set of sines and cosines. */
void nh_to_chained_transform(const Discs *discs, const double q[NH_STATES], double z[NH_CHAIN], double *a, double *e);

/* How far a point (or a path) of z is inside Eq. 10's domain. */
typedef struct {
    double min_sin;   /* min of sin th1..th_{N-1} on the branch th in (0, pi) */
    double min_slack; /* min of 1 - |acos argument| over the N-1 acos of Eq. 10 */
} DomainMargin;

/* On the branch th1..th_{N-1} in (0, pi) every acos argument of Eq. 10 is a cosine, and the
 * domain and the sines follow from the squared cosines. The largest squared cosine ("worst")
 * therefore decides the margin: >= 1 means outside; NH_CHAIN_UNDEFINED (4) marks a cosine that
 * is undefined because a sine before it vanished. */
DomainMargin nh_margin_from_worst(double worst_cos_squared);

/* The single number the FMU reports: min(min_sin, min_slack). */
double nh_margin_value(DomainMargin margin);

/* Eq. 10 on the branch th1..th_{N-1} in (0, pi). Arguments outside [-1, 1] are clamped so the
 * angles stay finite; the returned margin is then negative, which is how callers tell. */
DomainMargin nh_from_chained(const Discs *discs, const double z[NH_CHAIN], double q[NH_STATES]);

/* nh_from_chained and nh_chained_motor_inputs at one point from one solve (the same values to
 * the bit): the plan's joints and its motor speeds at a sample. */
DomainMargin nh_from_chained_inputs(const Discs *discs, const double z[NH_CHAIN], double v1, double v2,
                                    double q[NH_STATES], double *u1, double *u2);

/* The input transform, v1 = u1, v2 = a u1 + e u2 (for four joints the corrected Eq. 5:
 * a = k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3), e = -k^3 s1 s2 s3), solved for the motor speeds
 * at a point of z with no trigonometry.
 * Returns the worst squared cosine; the speeds are zero where it is >= 1. */
double nh_chained_motor_inputs(const Discs *discs, const double z[NH_CHAIN], double v1, double v2,
                               double *u1, double *u2);

/* The cosines of th1..th_{N-1} at a point of z, not clamped (see ChainPoint); returns the worst
 * squared cosine. */
double nh_chained_cosines(const Discs *discs, const double z[NH_CHAIN], double cosine[NH_JOINTS - 1]);

/* nh_chained_motor_inputs for NH_SCAN_WIDTH points at once (their independent solves overlap),
 * to the bit: point p is z[p], v1[p], v2[p]; its worst squared cosine, and its motor speeds
 * (zero where it is >= 1). */
#define NH_SCAN_WIDTH 4
void nh_chained_motor_inputs_lanes(const Discs *discs, const double z[NH_SCAN_WIDTH][NH_CHAIN],
                                   const double v1[NH_SCAN_WIDTH], const double v2[NH_SCAN_WIDTH],
                                   double worst[NH_SCAN_WIDTH], double u1[NH_SCAN_WIDTH], double u2[NH_SCAN_WIDTH]);

#endif
