#include <math.h>

#include "chained.h"

#if NH_JOINTS != 4
#error "chained.c implements the four-joint chained transform (Eq. 4, 5, 10)"
#endif

void nh_to_chained(double k, const double q[NH_STATES], double z[NH_CHAIN]) {
    double c1 = cos(q[1]), c2 = cos(q[2]), c3 = cos(q[3]);
    double s2 = sin(q[2]), s3 = sin(q[3]);
    z[0] = q[0];
    z[1] = k * k * k * (c1 * s2 * s3 - c2 * c2 * c3);
    z[2] = -k * k * c2 * s3;
    z[3] = k * c3;
    z[4] = q[4];
}

/* The cosines of th1..th3 read off z (Eq. 10's acos arguments) and their sines. */
typedef struct {
    double c[4], s[4]; /* index 1..3 used */
    DomainMargin margin;
} BranchPoint;

static double clamp_unit(double x) {
    return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

static void update_margin(DomainMargin *margin, double argument, double *cosine, double *sine) {
    double slack = 1.0 - fabs(argument);
    if (slack < margin->min_slack) margin->min_slack = slack;
    *cosine = clamp_unit(argument);
    *sine = sqrt(1.0 - *cosine * *cosine);
    if (*sine < margin->min_sin) margin->min_sin = *sine;
}

static void branch_point(double k, const double z[NH_CHAIN], BranchPoint *p) {
    p->margin.min_sin = 1.0;
    p->margin.min_slack = 1.0;
    update_margin(&p->margin, z[3] / k, &p->c[3], &p->s[3]);
    /* Where a sine vanishes the next argument is undefined: report the margin, keep finite. */
    double argument2 = p->s[3] > 0.0 ? -z[2] / (k * k * p->s[3]) : copysign(2.0, -z[2]);
    update_margin(&p->margin, argument2, &p->c[2], &p->s[2]);
    double denominator = p->s[2] * p->s[3];
    double numerator = z[1] / (k * k * k) + p->c[3] * p->c[2] * p->c[2];
    double argument1 = denominator > 0.0 ? numerator / denominator : copysign(2.0, numerator);
    update_margin(&p->margin, argument1, &p->c[1], &p->s[1]);
}

DomainMargin nh_from_chained(double k, const double z[NH_CHAIN], double q[NH_STATES]) {
    BranchPoint p;
    branch_point(k, z, &p);
    q[0] = z[0];
    q[1] = acos(p.c[1]);
    q[2] = acos(p.c[2]);
    q[3] = acos(p.c[3]);
    q[4] = z[4];
    return p.margin;
}

/* a = k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3) and d = k^3 s1 s2 s3, so v2 = a u1 - d u2. */
static void input_transform(double k, const double c[4], const double s[4], double *a,
                            double *d) {
    double k3 = k * k * k;
    *a = k3 * k * c[2] * (c[1] * c[1] * s[3] + 3.0 * c[1] * s[2] * c[3] + c[2] * c[2] * s[3]);
    *d = k3 * s[1] * s[2] * s[3];
}

static void trig(const double q[NH_STATES], double c[4], double s[4]) {
    for (int j = 1; j <= 3; j++) {
        c[j] = cos(q[j]);
        s[j] = sin(q[j]);
    }
}

void nh_motor_to_chained_inputs(double k, const double q[NH_STATES], double u1, double u2,
                                double *v1, double *v2) {
    double c[4], s[4], a, d;
    trig(q, c, s);
    input_transform(k, c, s, &a, &d);
    *v1 = u1;
    *v2 = a * u1 - d * u2;
}

void nh_chained_to_motor_inputs(double k, const double q[NH_STATES], double v1, double v2,
                                double *u1, double *u2) {
    double c[4], s[4], a, d;
    trig(q, c, s);
    input_transform(k, c, s, &a, &d);
    *u1 = v1;
    *u2 = (a * v1 - v2) / d;
}

DomainMargin nh_chained_motor_inputs(double k, const double z[NH_CHAIN], double v1, double v2,
                                     double *u1, double *u2) {
    BranchPoint p;
    double a, d;
    branch_point(k, z, &p);
    if (p.margin.min_slack <= 0.0 || p.margin.min_sin <= 0.0) {
        *u1 = 0.0;
        *u2 = 0.0;
        return p.margin;
    }
    input_transform(k, p.c, p.s, &a, &d);
    *u1 = v1;
    *u2 = (a * v1 - v2) / d;
    return p.margin;
}

DomainMargin nh_chained_margin(double k, const double z[NH_CHAIN]) {
    BranchPoint p;
    branch_point(k, z, &p);
    return p.margin;
}

double nh_margin_value(DomainMargin margin) {
    return fmin(margin.min_sin, margin.min_slack);
}
