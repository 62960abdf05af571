/* The chained form of the n-joint manipulator (2 <= n <= NH_CHAIN_MAX_JOINTS) from one generic
 * recursion, which chain_form.py runs for each n and writes out as straight-line C
 * (chain_form.h, generated at build time): no formula is written by hand per n.
 *
 * The plant is phi' = u1, theta1' = u2, theta_{i+1}' = k_i cos(theta_i) u1 (i = 1..n-1). The
 * chained coordinates are z1 = phi, z_{n+1} = theta_n, and each z_j is the Lie derivative of
 * z_{j+1} along the u1 field f1 = d/dphi + sum_i k_i cos(theta_i) d/dtheta_{i+1}. Along the flow
 * of f1 (u1 = 1, u2 = 0) that derivative is the derivative in phi. So z_j is
 * (n+1-j)! times the Taylor coefficient of order n+1-j of theta_n(phi) along that flow. The
 * coefficients come from Taylor-mode arithmetic on the ODE: the cos and sin series of a series
 * follow from C' = -S x', S' = C x'. The input transform v2 = z2' = a u1 + e u2 takes one more
 * coefficient (a = L_f1 z2) and the derivative of z2 in theta1 (e).
 *
 * Each z_j depends on theta_{j-1} only through cos theta_{j-1}, and linearly (theta_{j-1} enters
 * the chain once, at its deepest level). Given the later joints, that cosine is therefore
 * (z_j - B) / A: the inverse is a chain of acos from theta_{n-1} down to theta1. The recursion
 * finds A and B by carrying each new coefficient as value + slope * cosine. FMI-free. */
#ifndef NH_CHAIN_H
#define NH_CHAIN_H

#include <stdbool.h>

#define NH_CHAIN_MAX_JOINTS 8

/* The squared cosine reported where a cosine is undefined (a sine before it in the chain
 * vanished): above every real one, so it ranks as the worst. */
#define NH_CHAIN_UNDEFINED 4.0

typedef struct {
    int n;                                   /* joints, 2 .. NH_CHAIN_MAX_JOINTS */
    double k[NH_CHAIN_MAX_JOINTS - 1];       /* friction ratio of each disc, k_1 .. k_{n-1} */
} ChainModel;

/* z[0..n] = z1..z_{n+1} of q[0..n] = phi, theta1..theta_n. A model with n outside
 * 2 .. NH_CHAIN_MAX_JOINTS gets nothing written (the transform: NaN; the inverse: -inf). */
void nh_chain_coordinates(const ChainModel *model, const double *q, double *z);

/* Both at once: z from q, and the input transform at q (one set of sines and cosines). */
void nh_chain_coordinates_transform(const ChainModel *model, const double *q, double *z, double *a, double *e);

/* The input transform at q: v1 = u1 and v2 = a u1 + e u2, with a = L_f1 z2 and e = dz2/dtheta1
 * (for n = 4, e = -k^3 s1 s2 s3: u2 is defined off the singular set). */
void nh_chain_transform(const ChainModel *model, const double *q, double *a, double *e);

/* A point of z on the branch theta1..theta_{n-1} in (0, pi). */
typedef struct {
    double cosine[NH_CHAIN_MAX_JOINTS - 1]; /* of theta1..theta_{n-1}, not clamped: beyond
                                             * [-1, 1] outside the domain (the later joints'
                                             * follow from the clamped value); 1 where undefined */
    double sine[NH_CHAIN_MAX_JOINTS - 1];   /* >= 0 on the branch; theta1's only with the
                                             * transform (NaN otherwise) */
    double worst; /* largest squared cosine before clamping: >= 1 outside the domain,
                   * NH_CHAIN_UNDEFINED where a cosine is undefined */
    double a, e;  /* the input transform at the point (v2 = a u1 + e u2), when asked inside the
                   * domain; NaN otherwise */
} ChainPoint;

/* The cosines and sines of z's joints with no trigonometry, and the transform if `transform`.
 * Reads z2..z_n. Returns whether z is inside the domain (worst < 1). */
bool nh_chain_point(const ChainModel *model, const double *z, bool transform, ChainPoint *point);

/* The points a scan solves at once (chain_form.py's SCAN_WIDTH). */
#define NH_CHAIN_SCAN_WIDTH 4

/* For NH_CHAIN_SCAN_WIDTH points of z, point p's z2..z_n at z[p * stride + 1 ..], with its
 * v1[p], v2[p]: each point's worst squared cosine (as nh_chain_point's) and, inside the domain,
 * its u2 = (v2 - a v1) / e (0 outside), the same to the bit as one point at a time. */
void nh_chain_scan(const ChainModel *model, const double *z, int stride, const double *v1, const double *v2,
                   double *worst, double *u2);

/* The joints of z (phi = z1, theta_n = z_{n+1}), on the branch theta1..theta_{n-1} in (0, pi).
 * Returns the least slack 1 - |cos| over the n-1 acos; negative where z is outside the domain
 * (that cosine is clamped to +-1 so the angles stay finite). */
double nh_chain_inverse(const ChainModel *model, const double *z, double *q);

#endif
