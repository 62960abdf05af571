#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "linalg.h"

#define NH_PI 3.14159265358979323846

int nh_pinv_solve(const double *A, int m, int n, const double *b, double *x, double rcond) {
    double W[NH_LINALG_MAX][NH_LINALG_MAX]; /* W[i][j]: row i of column j, orthogonalised */
    double V[NH_LINALG_MAX][NH_LINALG_MAX];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) W[i][j] = A[i * n + j];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) V[i][j] = (i == j) ? 1.0 : 0.0;

    /* Hestenes: rotate column pairs until all are mutually orthogonal; then W = U S. */
    for (int sweep = 0; sweep < 60; sweep++) {
        int rotated = 0;
        for (int p = 0; p < n - 1; p++) {
            for (int q = p + 1; q < n; q++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (int i = 0; i < m; i++) {
                    alpha += W[i][p] * W[i][p];
                    beta += W[i][q] * W[i][q];
                    gamma += W[i][p] * W[i][q];
                }
                if (gamma == 0.0 || fabs(gamma) <= DBL_EPSILON * sqrt(alpha * beta)) continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma);
                double t = copysign(1.0, zeta) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                for (int i = 0; i < m; i++) {
                    double wp = W[i][p], wq = W[i][q];
                    W[i][p] = c * wp - s * wq;
                    W[i][q] = s * wp + c * wq;
                }
                for (int i = 0; i < n; i++) {
                    double vp = V[i][p], vq = V[i][q];
                    V[i][p] = c * vp - s * vq;
                    V[i][q] = s * vp + c * vq;
                }
            }
        }
        if (!rotated) break;
    }

    double sigma2[NH_LINALG_MAX], largest = 0.0;
    for (int j = 0; j < n; j++) {
        sigma2[j] = 0.0;
        for (int i = 0; i < m; i++) sigma2[j] += W[i][j] * W[i][j];
        if (sigma2[j] > largest) largest = sigma2[j];
    }
    for (int j = 0; j < n; j++) x[j] = 0.0;
    int rank = 0;
    for (int j = 0; j < n; j++) {
        if (largest == 0.0 || sigma2[j] <= rcond * rcond * largest) continue;
        rank++;
        double projection = 0.0; /* (U_j . b) / sigma_j = (W_j . b) / sigma_j^2 */
        for (int i = 0; i < m; i++) projection += W[i][j] * b[i];
        projection /= sigma2[j];
        for (int i = 0; i < n; i++) x[i] += V[i][j] * projection;
    }
    return rank;
}

static double cubic_value(const double a[4], double x) {
    return ((a[3] * x + a[2]) * x + a[1]) * x + a[0];
}

static double cubic_slope(const double a[4], double x) {
    return (3.0 * a[3] * x + 2.0 * a[2]) * x + a[1];
}

static int quadratic_roots(double a2, double a1, double a0, double roots[2]) {
    if (a2 == 0.0) {
        if (a1 == 0.0) return 0;
        roots[0] = -a0 / a1;
        return 1;
    }
    double disc = a1 * a1 - 4.0 * a2 * a0;
    if (disc < 0.0) return 0;
    /* The stable form: no cancellation between -a1 and the square root. */
    double q = -0.5 * (a1 + copysign(sqrt(disc), a1));
    if (q == 0.0) {
        roots[0] = 0.0;
        return 1;
    }
    roots[0] = q / a2;
    roots[1] = a0 / q;
    return 2;
}

int nh_real_roots_cubic(double a3, double a2, double a1, double a0, double roots[3]) {
    const double a[4] = {a0, a1, a2, a3};
    double scale = fmax(fmax(fabs(a0), fabs(a1)), fmax(fabs(a2), fabs(a3)));
    int count;
    if (scale == 0.0 || !isfinite(scale)) return 0;
    if (fabs(a3) <= 1e-14 * scale) {
        count = quadratic_roots(a2, a1, a0, roots);
    } else {
        double b = a2 / a3, c = a1 / a3, d = a0 / a3;
        double p = c - b * b / 3.0;
        double q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d;
        double disc = 0.25 * q * q + p * p * p / 27.0;
        if (disc > 0.0) {
            double r = sqrt(disc);
            roots[0] = cbrt(-0.5 * q + r) + cbrt(-0.5 * q - r) - b / 3.0;
            count = 1;
        } else if (p == 0.0) {
            roots[0] = -b / 3.0;
            count = 1;
        } else {
            double m = 2.0 * sqrt(-p / 3.0);
            double argument = 3.0 * q / (p * m);
            argument = argument > 1.0 ? 1.0 : (argument < -1.0 ? -1.0 : argument);
            double angle = acos(argument) / 3.0;
            for (int i = 0; i < 3; i++) {
                roots[i] = m * cos(angle - 2.0 * NH_PI * i / 3.0) - b / 3.0;
            }
            count = 3;
        }
    }
    for (int i = 0; i < count; i++) {
        for (int step = 0; step < 3; step++) {
            double slope = cubic_slope(a, roots[i]);
            if (slope == 0.0) break;
            roots[i] -= cubic_value(a, roots[i]) / slope;
        }
    }
    for (int i = 1; i < count; i++) { /* insertion sort of at most three */
        for (int j = i; j > 0 && roots[j - 1] > roots[j]; j--) {
            double t = roots[j];
            roots[j] = roots[j - 1];
            roots[j - 1] = t;
        }
    }
    return count;
}

/* The root of a in [low, high], where a changes sign: bisection, with a Newton step taken
 * whenever it stays inside the bracket (it converges fast near a simple root). */
static double bracketed_root(const double *a, int degree, double low, double high) {
    double f_low = nh_poly_value(a, degree + 1, low), x = 0.5 * (low + high);
    for (int i = 0; i < 200 && high - low > 4.0 * DBL_EPSILON * fmax(fabs(low), fabs(high)); i++) {
        double f = nh_poly_value(a, degree + 1, x);
        if (f == 0.0) return x;
        if ((f < 0.0) == (f_low < 0.0)) low = x, f_low = f;
        else high = x;
        double slope = nh_poly_slope(a, degree + 1, x), newton = x - f / slope;
        bool inside = slope != 0.0 && newton > low && newton < high;
        if (inside && fabs(newton - x) <= 2.0 * DBL_EPSILON * fabs(x)) return newton;
        x = inside ? newton : 0.5 * (low + high);
    }
    return x;
}

/* Whether `value` (of a at x) is zero within the rounding of its terms. */
static bool rounds_to_zero(const double *a, int degree, double x, double value) {
    double size = 0.0;
    for (int p = degree; p >= 0; p--) size = size * fabs(x) + fabs(a[p]);
    return fabs(value) <= 64.0 * DBL_EPSILON * size;
}

int nh_real_roots_polynomial(const double *coefficients, int degree, double *roots) {
    if (degree < 0 || degree > NH_MAX_POLY_DEGREE) return 0;
    double scale = 0.0;
    for (int p = 0; p <= degree; p++) scale = fmax(scale, fabs(coefficients[p]));
    if (scale == 0.0 || !isfinite(scale)) return 0;
    /* Vanishing leading coefficients lower the degree (as the cubic solver does). */
    while (degree > 0 && fabs(coefficients[degree]) <= 1e-14 * scale) degree--;
    if (degree <= 3) {
        double a[4] = {0.0};
        for (int p = 0; p <= degree; p++) a[p] = coefficients[p];
        return nh_real_roots_cubic(a[3], a[2], a[1], a[0], roots);
    }
    /* Between two neighbouring real roots of the derivative the polynomial is monotone, so
     * each stretch between them (and out to the Cauchy bound) holds at most one root, found
     * where its ends differ in sign; a root of even multiplicity touches zero at a critical
     * point and is taken there. */
    double a[NH_MAX_POLY_DEGREE + 1], derivative[NH_MAX_POLY_DEGREE], critical[NH_MAX_POLY_DEGREE];
    double bound = 0.0;
    for (int p = 0; p <= degree; p++) a[p] = coefficients[p] / coefficients[degree];
    for (int p = 0; p < degree; p++) bound = fmax(bound, fabs(a[p]));
    bound += 1.0;
    for (int p = 1; p <= degree; p++) derivative[p - 1] = p * a[p];
    int count = 0, critical_count = nh_real_roots_polynomial(derivative, degree - 1, critical);
    double ends[NH_MAX_POLY_DEGREE + 1];
    int end_count = 0;
    ends[end_count++] = -bound;
    for (int i = 0; i < critical_count; i++) {
        if (critical[i] > -bound && critical[i] < bound) ends[end_count++] = critical[i];
    }
    ends[end_count++] = bound;
    for (int i = 0; i + 1 < end_count; i++) {
        double low = ends[i], high = ends[i + 1];
        double f_low = nh_poly_value(a, degree + 1, low), f_high = nh_poly_value(a, degree + 1, high);
        if (i > 0 && rounds_to_zero(a, degree, low, f_low)) {
            roots[count++] = low; /* a touching root, at the critical point */
            continue;
        }
        /* A critical point at `high` whose value is zero to rounding is the next stretch's
         * touching root: its sign here is noise, and bracketing it would count it twice. */
        bool touching_high = i + 2 < end_count && rounds_to_zero(a, degree, high, f_high);
        if (f_low == 0.0) roots[count++] = low;
        else if (!touching_high && (f_low < 0.0) != (f_high < 0.0) && f_high != 0.0) {
            roots[count++] = bracketed_root(a, degree, low, high);
        }
    }
    return count;
}

int nh_solve_dense(double *A, double *b, int n) {
    int pivot[NH_DENSE_MAX];
    if (n < 1 || n > NH_DENSE_MAX || nh_lu_factor(A, n, pivot) != 0) return -1;
    nh_lu_solve(A, n, pivot, b);
    return 0;
}

void nh_equilibrate(double *A, int m, int n, double *b, double *row, double *column) {
    for (int r = 0; r < m; r++) {
        double largest = 0.0;
        for (int c = 0; c < n; c++) largest = fmax(largest, fabs(A[r * n + c]));
        double scale = largest > 0.0 && isfinite(largest) ? 1.0 / largest : 1.0;
        for (int c = 0; c < n; c++) A[r * n + c] *= scale;
        if (b) b[r] *= scale;
        if (row) row[r] = scale;
    }
    for (int c = 0; c < n; c++) {
        double largest = 0.0;
        for (int r = 0; r < m; r++) largest = fmax(largest, fabs(A[r * n + c]));
        column[c] = largest > 0.0 && isfinite(largest) ? 1.0 / largest : 1.0;
        for (int r = 0; r < m; r++) A[r * n + c] *= column[c];
    }
}

int nh_pinv_solve_scaled(const double *A, int m, int n, const double *b, double *x, double rcond) {
    double scaled[NH_LINALG_MAX * NH_LINALG_MAX], rhs[NH_LINALG_MAX], column[NH_LINALG_MAX];
    memcpy(scaled, A, sizeof(double) * (size_t)(m * n));
    memcpy(rhs, b, sizeof(double) * (size_t)m);
    nh_equilibrate(scaled, m, n, rhs, NULL, column);
    int rank = nh_pinv_solve(scaled, m, n, rhs, x, rcond);
    for (int c = 0; c < n; c++) x[c] *= column[c];
    return rank;
}

int nh_lu_factor(double *A, int n, int *pivot) {
    for (int col = 0; col < n; col++) {
        int best = col;
        for (int row = col + 1; row < n; row++) {
            if (fabs(A[row * n + col]) > fabs(A[best * n + col])) best = row;
        }
        pivot[col] = best;
        if (!(fabs(A[best * n + col]) > 0.0)) return -1; /* also refuses NaN */
        if (best != col) {
            for (int j = 0; j < n; j++) {
                double swap = A[col * n + j];
                A[col * n + j] = A[best * n + j];
                A[best * n + j] = swap;
            }
        }
        for (int row = col + 1; row < n; row++) {
            double factor = A[row * n + col] / A[col * n + col];
            A[row * n + col] = factor;
            if (factor == 0.0) continue; /* nothing to eliminate (and no 0 * inf to make NaN) */
            for (int j = col + 1; j < n; j++) A[row * n + j] -= factor * A[col * n + j];
        }
    }
    return 0;
}

void nh_lu_solve(const double *LU, int n, const int *pivot, double *b) {
    /* The factors' rows were swapped whole, multipliers included: every swap first, then L. */
    for (int col = 0; col < n; col++) {
        double swap = b[col];
        b[col] = b[pivot[col]];
        b[pivot[col]] = swap;
    }
    for (int col = 0; col < n; col++) {
        for (int row = col + 1; row < n; row++) {
            if (LU[row * n + col] != 0.0) b[row] -= LU[row * n + col] * b[col];
        }
    }
    for (int row = n - 1; row >= 0; row--) {
        double sum = b[row];
        for (int j = row + 1; j < n; j++) sum -= LU[row * n + j] * b[j];
        b[row] = sum / LU[row * n + row];
    }
}
