/* The plant: kinematics of the parallel-chain manipulator (paper Eq. 2, Eq. 3). */
#ifndef NH_KINEMATICS_H
#define NH_KINEMATICS_H

#include <stdbool.h>

#include "variables.h"

/* Configuration q = [phi, theta1..thetaN]; phi is the friction-wheel angle (motor 1). */
#define NH_STATES (NH_JOINTS + 1)

/* The friction ratio of each disc: disc i turns joint i+1 at k_i cos(theta_i) per radian of phi.
 * The paper has one k for all of them. */
typedef struct {
    double k[NH_JOINTS - 1]; /* k_1 .. k_{N-1} */
} Discs;

/* Every disc at the ratio k. */
Discs nh_discs_uniform(double k);

/* The largest and the smallest ratio: no joint moves faster than the largest per radian of phi. */
double nh_discs_largest(const Discs *discs);
double nh_discs_smallest(const Discs *discs);

/* Eq. 2: phi' = u1, theta1' = u2, theta_{j+1}' = k_j cos(theta_j) u1. */
void nh_plant_derivative(const Discs *discs, const double q[NH_STATES], double u1, double u2,
                         double dq[NH_STATES]);

/* det[p1, p2, [p1,p2], [p1,[p1,p2]], ...] = k1^3 k2^2 k3 sin^3 th1 sin^2 th2 sin th3 (for 4
 * joints, one k: k^6 sin^3 th1 sin^2 th2 sin th3): zero exactly where the system loses
 * controllability. */
double nh_controllability_det(const Discs *discs, const double q[NH_STATES]);

#endif
