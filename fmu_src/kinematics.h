/* The plant: kinematics of the parallel-chain manipulator (paper Eq. 2, Eq. 3). */
#ifndef NH_KINEMATICS_H
#define NH_KINEMATICS_H

#include "variables.h"

/* Configuration q = [phi, theta1..thetaN]; phi is the friction-wheel angle (motor 1). */
#define NH_STATES (NH_JOINTS + 1)

/* Eq. 2: phi' = u1, theta1' = u2, theta_{j+1}' = k cos(theta_j) u1. */
void nh_plant_derivative(double k, const double q[NH_STATES], double u1, double u2,
                         double dq[NH_STATES]);

/* det[p1, p2, [p1,p2], [p1,[p1,p2]], ...] = k^6 sin^3 th1 sin^2 th2 sin th3 (for 4 joints):
 * zero exactly where the system loses controllability. */
double nh_controllability_det(double k, const double q[NH_STATES]);

#endif
