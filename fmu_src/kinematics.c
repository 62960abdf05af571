#include <math.h>

#include "kinematics.h"

Discs nh_discs_uniform(double k) {
    Discs discs;
    for (int i = 0; i + 1 < NH_JOINTS; i++) discs.k[i] = k;
    return discs;
}

double nh_discs_largest(const Discs *discs) {
    double largest = discs->k[0];
    for (int i = 1; i + 1 < NH_JOINTS; i++) largest = fmax(largest, discs->k[i]);
    return largest;
}

double nh_discs_smallest(const Discs *discs) {
    double smallest = discs->k[0];
    for (int i = 1; i + 1 < NH_JOINTS; i++) smallest = fmin(smallest, discs->k[i]);
    return smallest;
}

void nh_plant_derivative(const Discs *discs, const double q[NH_STATES], double u1, double u2,
                         double dq[NH_STATES]) {
    dq[0] = u1;
    dq[1] = u2;
    for (int j = 2; j < NH_STATES; j++) {
        dq[j] = discs->k[j - 2] * cos(q[j - 1]) * u1;
    }
}

double nh_controllability_det(const Discs *discs, const double q[NH_STATES]) {
    /* Joint j (1-based, j < N) enters with power N - j, and so does disc j's ratio: the bracket
     * that first moves joint i+1 carries k_1 .. k_i. */
    double det = 1.0;
    for (int j = 1; j < NH_JOINTS; j++) {
        double factor = discs->k[j - 1] * sin(q[j]);
        for (int p = 0; p < NH_JOINTS - j; p++) {
            det *= factor;
        }
    }
    return det;
}
