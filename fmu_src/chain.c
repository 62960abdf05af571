#include <math.h>

#include "chain.h"

#define MAX_ORDER (NH_CHAIN_MAX_JOINTS + 1) /* Taylor coefficients 0 .. n: z2 needs n-1, a one more */

/* A Taylor coefficient with its derivative in theta1's initial value (a dual number). */
typedef struct {
    double value, slope;
} Dual;

static Dual dual_add_product(Dual sum, double scale, Dual a, Dual b) {
    sum.value += scale * a.value * b.value;
    sum.slope += scale * (a.slope * b.value + a.value * b.slope);
    return sum;
}

/* The Taylor coefficients theta_i[0..order] of the joints along the flow of f1 from q. */
static void flow_series(const ChainModel *model, const double *q, int order,
                        Dual theta[NH_CHAIN_MAX_JOINTS][MAX_ORDER + 1]) {
    int n = model->n;
    Dual cosine[NH_CHAIN_MAX_JOINTS][MAX_ORDER + 1], sine[NH_CHAIN_MAX_JOINTS][MAX_ORDER + 1];
    for (int i = 0; i < n; i++) {
        for (int m = 0; m <= order; m++) theta[i][m] = (Dual){0.0, 0.0};
        theta[i][0] = (Dual){q[i + 1], i == 0 ? 1.0 : 0.0};
    }
    for (int m = 0; m <= order; m++) {
        for (int i = 0; i < n; i++) {
            if (m == 0) {
                double c = cos(theta[i][0].value), s = sin(theta[i][0].value);
                cosine[i][0] = (Dual){c, -s * theta[i][0].slope};
                sine[i][0] = (Dual){s, c * theta[i][0].slope};
            } else { /* C[m] = -(1/m) sum p x[p] S[m-p],  S[m] = (1/m) sum p x[p] C[m-p] */
                Dual c = {0.0, 0.0}, s = {0.0, 0.0};
                for (int p = 1; p <= m; p++) {
                    c = dual_add_product(c, -(double)p / m, theta[i][p], sine[i][m - p]);
                    s = dual_add_product(s, (double)p / m, theta[i][p], cosine[i][m - p]);
                }
                cosine[i][m] = c;
                sine[i][m] = s;
            }
        }
        if (m == order) break;
        /* theta_{i+1}' = k_i cos theta_i: coefficient m+1 from the cosine's coefficient m;
         * theta1 is still along f1 */
        for (int i = 0; i + 1 < n; i++) {
            theta[i + 1][m + 1] = (Dual){model->k[i] * cosine[i][m].value / (m + 1),
                                         model->k[i] * cosine[i][m].slope / (m + 1)};
        }
    }
}

static double factorial(int m) {
    double f = 1.0;
    for (int i = 2; i <= m; i++) f *= i;
    return f;
}

static int valid_joints(const ChainModel *model) {
    return model->n >= 2 && model->n <= NH_CHAIN_MAX_JOINTS;
}

void nh_chain_coordinates(const ChainModel *model, const double *q, double *z) {
    int n = model->n;
    if (!valid_joints(model)) return;
    Dual theta[NH_CHAIN_MAX_JOINTS][MAX_ORDER + 1];
    flow_series(model, q, n - 1, theta);
    z[0] = q[0];
    for (int j = 2; j <= n + 1; j++) { /* z_j = (n+1-j)! theta_n[n+1-j] */
        int m = n + 1 - j;
        z[j - 1] = factorial(m) * theta[n - 1][m].value;
    }
}

void nh_chain_transform(const ChainModel *model, const double *q, double *a, double *e) {
    int n = model->n;
    *a = *e = NAN;
    if (!valid_joints(model)) return;
    Dual theta[NH_CHAIN_MAX_JOINTS][MAX_ORDER + 1];
    flow_series(model, q, n, theta);
    *a = factorial(n) * theta[n - 1][n].value;           /* L_f1 z2: one order past z2 */
    *e = factorial(n - 1) * theta[n - 1][n - 1].slope;    /* dz2 / dtheta1 */
}

double nh_chain_inverse(const ChainModel *model, const double *z, double *q) {
    int n = model->n;
    if (!valid_joints(model)) return -INFINITY;
    double slack = INFINITY, trial[NH_CHAIN_MAX_JOINTS + 1], coordinates[NH_CHAIN_MAX_JOINTS + 1];
    q[0] = z[0];
    q[n] = z[n];
    for (int i = 0; i <= n; i++) trial[i] = q[i];
    /* theta_{j-1} from z_j, j = n .. 2, the later joints already known; the earlier ones do not
     * enter z_j (any value serves: pi/2) */
    for (int j = n; j >= 2; j--) {
        for (int i = 1; i < j - 1; i++) trial[i] = 0.5 * 3.14159265358979323846;
        trial[j - 1] = 0.0; /* cos = 1 */
        nh_chain_coordinates(model, trial, coordinates);
        double at_one = coordinates[j - 1];
        trial[j - 1] = 0.5 * 3.14159265358979323846; /* cos = 0 */
        nh_chain_coordinates(model, trial, coordinates);
        double at_zero = coordinates[j - 1], scale = at_one - at_zero;
        double c = scale != 0.0 ? (z[j - 1] - at_zero) / scale : 2.0; /* a vanished sine: undefined */
        slack = fmin(slack, 1.0 - fabs(c));
        q[j - 1] = acos(fmax(-1.0, fmin(1.0, c)));
        trial[j - 1] = q[j - 1];
    }
    return slack;
}
