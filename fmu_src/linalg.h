/* Small dense linear algebra for the planner: minimum-norm least squares (pseudo-inverse). */
#ifndef NH_LINALG_H
#define NH_LINALG_H

#define NH_LINALG_MAX 8

/* x = pinv(A) b for a row-major m x n matrix A (m, n <= NH_LINALG_MAX), through a one-sided
 * Jacobi SVD; singular values below rcond * (largest) count as zero. Returns the rank used. */
int nh_pinv_solve(const double *A, int m, int n, const double *b, double *x, double rcond);

/* Scale each row of the row-major m x n A (and b alike, unless NULL), then each column, to a
 * largest entry of 1, in place; row[r] (unless NULL) receives row r's factor, column[c] column
 * c's (the unscaled solution is column[c] y[c]). */
void nh_equilibrate(double *A, int m, int n, double *b, double *row, double *column);

/* nh_pinv_solve after scaling each row, then each column, to a largest entry of 1: the
 * planner's Jacobians mix columns of t^0 .. t^(2N) over T = 20 s and rows of k^(N-1) .. 1, so
 * unscaled their condition grows past 1e10 for eight joints and the SVD's cut-off drops whole
 * directions. The solution is the same in exact arithmetic (for a full-rank A). */
int nh_pinv_solve_scaled(const double *A, int m, int n, const double *b, double *x, double rcond);

/* Real roots of a3 x^3 + a2 x^2 + a1 x + a0 (degenerating to lower degree when a3 or more
 * leading coefficients vanish), polished by Newton steps; sorted ascending. Returns the
 * count (0..3); an all-zero polynomial has none. */
int nh_real_roots_cubic(double a3, double a2, double a1, double a0, double roots[3]);

/* sum_p coefficients[p] t^p over `length` coefficients, and its derivative in t (Horner). Inline:
 * the domain scans and the verifying integration evaluate a handful of short polynomials at
 * every sample, where the calls themselves cost about as much as the arithmetic. */
static inline double nh_poly_value(const double *coefficients, int length, double t) {
    double value = 0.0;
#if defined(__GNUC__) && !defined(__clang__) /* clang unrolls constant trip counts by itself */
#pragma GCC unroll 16
#endif
    for (int p = length - 1; p >= 0; p--) value = value * t + coefficients[p];
    return value;
}

static inline double nh_poly_slope(const double *coefficients, int length, double t) {
    double value = 0.0;
    for (int p = length - 1; p >= 1; p--) value = value * t + p * coefficients[p];
    return value;
}

#define NH_MAX_POLY_DEGREE 7 /* the closed form of eight joints */

/* Real roots of sum_p coefficients[p] x^p (degree <= NH_MAX_POLY_DEGREE, lower when leading
 * coefficients vanish), sorted ascending; up to degree 3 those of nh_real_roots_cubic, above it
 * isolated between the derivative's real roots and refined by bracketed Newton. roots needs
 * room for `degree`. Returns the count. */
int nh_real_roots_polynomial(const double *coefficients, int degree, double *roots);

#define NH_DENSE_MAX 64 /* the largest system nh_solve_dense takes (scp's: 33 + N) */

/* Solve the row-major n x n system A x = b in place by Gaussian elimination with partial
 * pivoting (A is destroyed, b becomes x). Returns 0, or -1 when a pivot vanishes or n is not in
 * 1..NH_DENSE_MAX. */
int nh_solve_dense(double *A, double *b, int n);

/* The same elimination kept for several right-hand sides: A (row-major n x n) becomes its LU
 * factors in place and pivot[col] the row swapped into col. Returns 0, or -1 when a pivot
 * vanishes. nh_lu_solve then turns b into the solution of the original A x = b. */
int nh_lu_factor(double *A, int n, int *pivot);
void nh_lu_solve(const double *LU, int n, const int *pivot, double *b);
#endif
