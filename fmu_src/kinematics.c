#include <math.h>

#include "kinematics.h"

void nh_plant_derivative(double k, const double q[NH_STATES], double u1, double u2,
                         double dq[NH_STATES]) {
    dq[0] = u1;
    dq[1] = u2;
    for (int j = 2; j < NH_STATES; j++) {
        dq[j] = k * cos(q[j - 1]) * u1;
    }
}

double nh_controllability_det(double k, const double q[NH_STATES]) {
    /* Joint j (1-based, j < N) enters with power N - j, and k with power 1 + 2 + ... + (N - 1). */
    double det = 1.0;
    for (int j = 1; j < NH_JOINTS; j++) {
        double s = sin(q[j]);
        for (int p = 0; p < NH_JOINTS - j; p++) {
            det *= k * s;
        }
    }
    return det;
}
