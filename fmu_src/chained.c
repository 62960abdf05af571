#include <math.h>

#include "chained.h"

#if NH_JOINTS != 4
#error "chained.c implements the four-joint chained transform (Eq. 4, 5, 10)"
#endif

#define UNDEFINED_COS_SQUARED 4.0

void nh_to_chained(double k, const double q[NH_STATES], double z[NH_CHAIN]) {
    double c1 = cos(q[1]), c2 = cos(q[2]), c3 = cos(q[3]);
    double s2 = sin(q[2]), s3 = sin(q[3]);
    z[0] = q[0];
    z[1] = k * k * k * (c1 * s2 * s3 - c2 * c2 * c3);
    z[2] = -k * k * c2 * s3;
    z[3] = k * c3;
    z[4] = q[4];
}

/* A point of z on the branch, in squares: cos^2 and sin^2 of th1..th3 (index j - 1). */
typedef struct {
    double c3;      /* cos th3 = z4 / k (Eq. 10, with its sign) */
    double c1s2s3;  /* cos th1 sin th2 sin th3 = z2 / k^3 + c3 cos^2 th2 (Eq. 4): sign of cos th1 */
    double cos_sq[3];
    double sin_sq[3];
    double worst;   /* max of cos_sq */
} BranchSquares;

static void branch_squares(double k, const double z[NH_CHAIN], BranchSquares *b) {
    double k2 = k * k;
    b->c3 = z[3] / k;
    b->cos_sq[2] = b->c3 * b->c3;
    b->sin_sq[2] = 1.0 - b->cos_sq[2];
    /* cos th2 = -z3 / (k^2 sin th3): cos^2 = z3^2 / (k^4 sin^2 th3) */
    b->cos_sq[1] = b->sin_sq[2] > 0.0 ? z[2] * z[2] / (k2 * k2 * b->sin_sq[2]) : UNDEFINED_COS_SQUARED;
    b->sin_sq[1] = 1.0 - b->cos_sq[1];
    /* cos th1 = c1s2s3 / (sin th2 sin th3) */
    b->c1s2s3 = z[1] / (k2 * k) + b->c3 * b->cos_sq[1];
    double sines = b->sin_sq[1] * b->sin_sq[2];
    b->cos_sq[0] = (b->sin_sq[1] > 0.0 && b->sin_sq[2] > 0.0) ? b->c1s2s3 * b->c1s2s3 / sines
                                                              : UNDEFINED_COS_SQUARED;
    b->sin_sq[0] = 1.0 - b->cos_sq[0];
    b->worst = fmax(b->cos_sq[0], fmax(b->cos_sq[1], b->cos_sq[2]));
}

DomainMargin nh_margin_from_worst(double worst) {
    DomainMargin margin;
    margin.min_slack = 1.0 - sqrt(worst);
    margin.min_sin = worst < 1.0 ? sqrt(1.0 - worst) : 0.0;
    return margin;
}

double nh_margin_value(DomainMargin margin) {
    return fmin(margin.min_sin, margin.min_slack);
}

DomainMargin nh_from_chained(double k, const double z[NH_CHAIN], double q[NH_STATES]) {
    BranchSquares b;
    branch_squares(k, z, &b);
    double c3 = fmax(-1.0, fmin(1.0, b.c3));
    double c2 = copysign(sqrt(fmin(1.0, b.cos_sq[1])), -z[2]);
    double c1 = copysign(sqrt(fmin(1.0, b.cos_sq[0])), b.c1s2s3);
    q[0] = z[0];
    q[1] = acos(c1);
    q[2] = acos(c2);
    q[3] = acos(c3);
    q[4] = z[4];
    return nh_margin_from_worst(b.worst);
}

/* The corrected transform is v2 = a u1 - d u2 with a = k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3)
 * and d = k^3 s1 s2 s3. From squares, with c2 s3 = -z3 / k^2 and c1 s2 s3 = c1s2s3:
 * a = -k^2 z3 (cos^2 th1 + cos^2 th2 + 3 c3 c1s2s3 / sin^2 th3) and d^2 = k^6 s1^2 s2^2 s3^2. */
static void input_transform_squares(double k, const double z[NH_CHAIN], const BranchSquares *b,
                                    double *a, double *d_squared) {
    double k2 = k * k;
    *a = -k2 * z[2] * (b->cos_sq[0] + b->cos_sq[1] + 3.0 * b->c3 * b->c1s2s3 / b->sin_sq[2]);
    *d_squared = k2 * k2 * k2 * b->sin_sq[0] * b->sin_sq[1] * b->sin_sq[2];
}

double nh_chained_motor_inputs(double k, const double z[NH_CHAIN], double v1, double v2,
                               double *u1, double *u2) {
    BranchSquares b;
    double a, d_squared;
    branch_squares(k, z, &b);
    if (!(b.worst < 1.0)) {
        *u1 = 0.0;
        *u2 = 0.0;
        return b.worst;
    }
    input_transform_squares(k, z, &b, &a, &d_squared);
    *u1 = v1;
    *u2 = (a * v1 - v2) / sqrt(d_squared); /* d > 0 on the branch */
    return b.worst;
}

double nh_chained_scan_point(double k, const double z[NH_CHAIN], double v1, double v2,
                             double *u2_squared) {
    BranchSquares b;
    double a, d_squared;
    branch_squares(k, z, &b);
    *u2_squared = 0.0;
    if (b.worst < 1.0) {
        input_transform_squares(k, z, &b, &a, &d_squared);
        double numerator = a * v1 - v2;
        *u2_squared = numerator * numerator / d_squared;
    }
    return b.worst;
}

double nh_chained_worst_cos_squared(double k, const double z[NH_CHAIN]) {
    BranchSquares b;
    branch_squares(k, z, &b);
    return b.worst;
}
