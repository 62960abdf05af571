#include <math.h>

#include "chain.h"
#include "chained.h"

#if NH_SCAN_WIDTH != NH_CHAIN_SCAN_WIDTH
#error "chained.h's scan width must be the generated scan's"
#endif

#if NH_JOINTS < 2 || NH_JOINTS > NH_CHAIN_MAX_JOINTS
#error "the chained form is built for 2 to NH_CHAIN_MAX_JOINTS joints"
#endif

/* The FMU's manipulator: NH_JOINTS joints and their discs' ratios. */
static ChainModel manipulator(const Discs *discs) {
    ChainModel model;
    model.n = NH_JOINTS;
    for (int i = 0; i + 1 < NH_JOINTS; i++) model.k[i] = discs->k[i];
    return model;
}

void nh_to_chained(const Discs *discs, const double q[NH_STATES], double z[NH_CHAIN]) {
    ChainModel model = manipulator(discs);
    nh_chain_coordinates(&model, q, z);
}

void nh_to_chained_transform(const Discs *discs, const double q[NH_STATES], double z[NH_CHAIN], double *a, double *e) {
    ChainModel model = manipulator(discs);
    nh_chain_coordinates_transform(&model, q, z, a, e);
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

/* The joints of a solved point of z (Eq. 10's branch, arguments clamped). */
static void point_joints(const ChainPoint *point, const double z[NH_CHAIN], double q[NH_STATES]) {
    q[0] = z[0];
    for (int j = 1; j < NH_JOINTS; j++) q[j] = acos(fmax(-1.0, fmin(1.0, point->cosine[j - 1])));
    q[NH_JOINTS] = z[NH_JOINTS];
}

/* The motor speeds at a solved point (zero outside the domain). */
static void point_inputs(const ChainPoint *point, bool inside, double v1, double v2, double *u1, double *u2) {
    *u1 = inside ? v1 : 0.0;
    *u2 = inside ? (v2 - point->a * v1) / point->e : 0.0; /* e = dz2/dtheta1 != 0 inside the domain */
}

DomainMargin nh_from_chained(const Discs *discs, const double z[NH_CHAIN], double q[NH_STATES]) {
    ChainModel model = manipulator(discs);
    ChainPoint point;
    nh_chain_point(&model, z, false, &point);
    point_joints(&point, z, q);
    return nh_margin_from_worst(point.worst);
}

DomainMargin nh_from_chained_inputs(const Discs *discs, const double z[NH_CHAIN], double v1, double v2,
                                    double q[NH_STATES], double *u1, double *u2) {
    ChainModel model = manipulator(discs);
    ChainPoint point;
    bool inside = nh_chain_point(&model, z, true, &point);
    point_joints(&point, z, q);
    point_inputs(&point, inside, v1, v2, u1, u2);
    return nh_margin_from_worst(point.worst);
}

double nh_chained_motor_inputs(const Discs *discs, const double z[NH_CHAIN], double v1, double v2,
                               double *u1, double *u2) {
    ChainModel model = manipulator(discs);
    ChainPoint point;
    point_inputs(&point, nh_chain_point(&model, z, true, &point), v1, v2, u1, u2);
    return point.worst;
}

void nh_chained_motor_inputs_lanes(const Discs *discs, const double z[NH_SCAN_WIDTH][NH_CHAIN],
                                   const double v1[NH_SCAN_WIDTH], const double v2[NH_SCAN_WIDTH],
                                   double worst[NH_SCAN_WIDTH], double u1[NH_SCAN_WIDTH], double u2[NH_SCAN_WIDTH]) {
    ChainModel model = manipulator(discs);
    nh_chain_scan(&model, z[0], NH_CHAIN, v1, v2, worst, u2);
    for (int p = 0; p < NH_SCAN_WIDTH; p++) u1[p] = worst[p] < 1.0 ? v1[p] : 0.0; /* as point_inputs */
}

double nh_chained_cosines(const Discs *discs, const double z[NH_CHAIN], double cosine[NH_JOINTS - 1]) {
    ChainModel model = manipulator(discs);
    ChainPoint point;
    nh_chain_point(&model, z, false, &point);
    for (int j = 0; j + 1 < NH_JOINTS; j++) cosine[j] = point.cosine[j];
    return point.worst;
}
