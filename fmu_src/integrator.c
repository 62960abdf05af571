#include <math.h>
#include <string.h>

#include "integrator.h"

/* Dormand and Prince's 8(5,3) pair as Hairer, Norsett and Wanner give it (Solving Ordinary
 * Differential Equations I, section II.10, and their code DOP853): 12 stages of order 8, an
 * error estimate that blends a 5th- and a 3rd-order embedded solution, and a continuous
 * extension of order 7 from 3 more stages. At the tolerances a plan is verified to (1e-12) it
 * takes about half the derivative evaluations of the 5(4) pair used before (measured on 15
 * random exact plans with SciPy's implementations of both: a median 1,154 against 2,030).
 * STAGES stages K[0..11], then K[12] = f(t + h, x_new) (first same as last: the next step's
 * K[0]), then K[13..15] for the continuous extension. */
#define STAGES 12
#define EXTENDED 16

static const double C[EXTENDED] = {
    0.0, 0.526001519587677318785587544488e-01, 0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510, 0.281649658092772603273242802490, 0.333333333333333333333333333333,
    0.25, 0.307692307692307692307692307692, 0.651282051282051282051282051282,
    0.6, 0.857142857142857142857142857142, 1.0,
    1.0, 0.1, 0.2,
    0.777777777777777777777777777778,
};
static const double A[EXTENDED][EXTENDED] = {
    [1] = {[0] = 5.26001519587677318785587544488e-2},
    [2] = {[0] = 1.97250569845378994544595329183e-2, [1] = 5.91751709536136983633785987549e-2},
    [3] = {[0] = 2.95875854768068491816892993775e-2, [2] = 8.87627564304205475450678981324e-2},
    [4] = {[0] = 2.41365134159266685502369798665e-1, [2] = -8.84549479328286085344864962717e-1,
            [3] = 9.24834003261792003115737966543e-1},
    [5] = {[0] = 3.7037037037037037037037037037e-2, [3] = 1.70828608729473871279604482173e-1,
            [4] = 1.25467687566822425016691814123e-1},
    [6] = {[0] = 3.7109375e-2, [3] = 1.70252211019544039314978060272e-1,
            [4] = 6.02165389804559606850219397283e-2, [5] = -1.7578125e-2},
    [7] = {[0] = 3.70920001185047927108779319836e-2, [3] = 1.70383925712239993810214054705e-1,
            [4] = 1.07262030446373284651809199168e-1, [5] = -1.53194377486244017527936158236e-2,
            [6] = 8.27378916381402288758473766002e-3},
    [8] = {[0] = 6.24110958716075717114429577812e-1, [3] = -3.36089262944694129406857109825,
            [4] = -8.68219346841726006818189891453e-1, [5] = 2.75920996994467083049415600797e1,
            [6] = 2.01540675504778934086186788979e1, [7] = -4.34898841810699588477366255144e1},
    [9] = {[0] = 4.77662536438264365890433908527e-1, [3] = -2.48811461997166764192642586468,
            [4] = -5.90290826836842996371446475743e-1, [5] = 2.12300514481811942347288949897e1,
            [6] = 1.52792336328824235832596922938e1, [7] = -3.32882109689848629194453265587e1,
            [8] = -2.03312017085086261358222928593e-2},
    [10] = {[0] = -9.3714243008598732571704021658e-1, [3] = 5.18637242884406370830023853209,
            [4] = 1.09143734899672957818500254654, [5] = -8.14978701074692612513997267357,
            [6] = -1.85200656599969598641566180701e1, [7] = 2.27394870993505042818970056734e1,
            [8] = 2.49360555267965238987089396762, [9] = -3.0467644718982195003823669022},
    [11] = {[0] = 2.27331014751653820792359768449, [3] = -1.05344954667372501984066689879e1,
            [4] = -2.00087205822486249909675718444, [5] = -1.79589318631187989172765950534e1,
            [6] = 2.79488845294199600508499808837e1, [7] = -2.85899827713502369474065508674,
            [8] = -8.87285693353062954433549289258, [9] = 1.23605671757943030647266201528e1,
            [10] = 6.43392746015763530355970484046e-1},
    [12] = {[0] = 5.42937341165687622380535766363e-2, [5] = 4.45031289275240888144113950566,
            [6] = 1.89151789931450038304281599044, [7] = -5.8012039600105847814672114227,
            [8] = 3.1116436695781989440891606237e-1, [9] = -1.52160949662516078556178806805e-1,
            [10] = 2.01365400804030348374776537501e-1, [11] = 4.47106157277725905176885569043e-2},
    [13] = {[0] = 5.61675022830479523392909219681e-2, [6] = 2.53500210216624811088794765333e-1,
            [7] = -2.46239037470802489917441475441e-1, [8] = -1.24191423263816360469010140626e-1,
            [9] = 1.5329179827876569731206322685e-1, [10] = 8.20105229563468988491666602057e-3,
            [11] = 7.56789766054569976138603589584e-3, [12] = -8.298e-3},
    [14] = {[0] = 3.18346481635021405060768473261e-2, [5] = 2.83009096723667755288322961402e-2,
            [6] = 5.35419883074385676223797384372e-2, [7] = -5.49237485713909884646569340306e-2,
            [10] = -1.08347328697249322858509316994e-4, [11] = 3.82571090835658412954920192323e-4,
            [12] = -3.40465008687404560802977114492e-4, [13] = 1.41312443674632500278074618366e-1},
    [15] = {[0] = -4.28896301583791923408573538692e-1, [5] = -4.69762141536116384314449447206,
            [6] = 7.68342119606259904184240953878, [7] = 4.06898981839711007970213554331,
            [8] = 3.56727187455281109270669543021e-1, [12] = -1.39902416515901462129418009734e-3,
            [13] = 2.9475147891527723389556272149, [14] = -9.15095847217987001081870187138},
};
static const double E5[STAGES + 1] = {[0] = 0.1312004499419488073250102996e-1,
        [5] = -0.1225156446376204440720569753e+1, [6] = -0.4957589496572501915214079952,
        [7] = 0.1664377182454986536961530415e+1, [8] = -0.3503288487499736816886487290,
        [9] = 0.3341791187130174790297318841, [10] = 0.8192320648511571246570742613e-1,
        [11] = -0.2235530786388629525884427845e-1};
/* E3 = B - the third-order weights: */
static const double THIRD_ORDER[STAGES] = {[0] = 0.244094488188976377952755905512,
        [8] = 0.733846688281611857341361741547, [11] = 0.220588235294117647058823529412e-1};
static const double D[4][EXTENDED] = {
    [0] = {[0] = -0.84289382761090128651353491142e+1, [5] = 0.56671495351937776962531783590,
            [6] = -0.30689499459498916912797304727e+1, [7] = 0.23846676565120698287728149680e+1,
            [8] = 0.21170345824450282767155149946e+1, [9] = -0.87139158377797299206789907490,
            [10] = 0.22404374302607882758541771650e+1, [11] = 0.63157877876946881815570249290,
            [12] = -0.88990336451333310820698117400e-1, [13] = 0.18148505520854727256656404962e+2,
            [14] = -0.91946323924783554000451984436e+1, [15] = -0.44360363875948939664310572000e+1},
    [1] = {[0] = 0.10427508642579134603413151009e+2, [5] = 0.24228349177525818288430175319e+3,
            [6] = 0.16520045171727028198505394887e+3, [7] = -0.37454675472269020279518312152e+3,
            [8] = -0.22113666853125306036270938578e+2, [9] = 0.77334326684722638389603898808e+1,
            [10] = -0.30674084731089398182061213626e+2, [11] = -0.93321305264302278729567221706e+1,
            [12] = 0.15697238121770843886131091075e+2, [13] = -0.31139403219565177677282850411e+2,
            [14] = -0.93529243588444783865713862664e+1, [15] = 0.35816841486394083752465898540e+2},
    [2] = {[0] = 0.19985053242002433820987653617e+2, [5] = -0.38703730874935176555105901742e+3,
            [6] = -0.18917813819516756882830838328e+3, [7] = 0.52780815920542364900561016686e+3,
            [8] = -0.11573902539959630126141871134e+2, [9] = 0.68812326946963000169666922661e+1,
            [10] = -0.10006050966910838403183860980e+1, [11] = 0.77771377980534432092869265740,
            [12] = -0.27782057523535084065932004339e+1, [13] = -0.60196695231264120758267380846e+2,
            [14] = 0.84320405506677161018159903784e+2, [15] = 0.11992291136182789328035130030e+2},
    [3] = {[0] = -0.25693933462703749003312586129e+2, [5] = -0.15418974869023643374053993627e+3,
            [6] = -0.23152937917604549567536039109e+3, [7] = 0.35763911791061412378285349910e+3,
            [8] = 0.93405324183624310003907691704e+2, [9] = -0.37458323136451633156875139351e+2,
            [10] = 0.10409964950896230045147246184e+3, [11] = 0.29840293426660503123344363579e+2,
            [12] = -0.43533456590011143754432175058e+2, [13] = 0.96324553959188282948394950600e+2,
            [14] = -0.39177261675615439165231486172e+2, [15] = -0.14972683625798562581422125276e+3},
};

/* The stages of one attempted step and its dense extension. */
typedef double Stages[EXTENDED][NH_MAX_STATES];

/* x + h sum_{j < s} A[s][j] K[j]: the state at which stage s is evaluated. Written out row by
 * row over A's nonzero entries (stages 4 to 11 skip K[1] and K[2]): with loops over j these sums,
 * not the derivatives, were a step's largest cost. */
static void stage_state(int s, int n, double h, const double *x, Stages k, double *stage) {
    switch (s) {
    case 1:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[1][0] * k[0][i]);
        break;
    case 2:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[2][0] * k[0][i] + A[2][1] * k[1][i]);
        break;
    case 3:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[3][0] * k[0][i] + A[3][2] * k[2][i]);
        break;
    case 4:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[4][0] * k[0][i] + A[4][2] * k[2][i] + A[4][3] * k[3][i]);
        break;
    case 5:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[5][0] * k[0][i] + A[5][3] * k[3][i] + A[5][4] * k[4][i]);
        break;
    case 6:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[6][0] * k[0][i] + A[6][3] * k[3][i] + A[6][4] * k[4][i] +
                A[6][5] * k[5][i]);
        break;
    case 7:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[7][0] * k[0][i] + A[7][3] * k[3][i] + A[7][4] * k[4][i] +
                A[7][5] * k[5][i] + A[7][6] * k[6][i]);
        break;
    case 8:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[8][0] * k[0][i] + A[8][3] * k[3][i] + A[8][4] * k[4][i] +
                A[8][5] * k[5][i] + A[8][6] * k[6][i] + A[8][7] * k[7][i]);
        break;
    case 9:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[9][0] * k[0][i] + A[9][3] * k[3][i] + A[9][4] * k[4][i] +
                A[9][5] * k[5][i] + A[9][6] * k[6][i] + A[9][7] * k[7][i] + A[9][8] * k[8][i]);
        break;
    case 10:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[10][0] * k[0][i] + A[10][3] * k[3][i] +
                A[10][4] * k[4][i] + A[10][5] * k[5][i] + A[10][6] * k[6][i] + A[10][7] * k[7][i] +
                A[10][8] * k[8][i] + A[10][9] * k[9][i]);
        break;
    case 11:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[11][0] * k[0][i] + A[11][3] * k[3][i] +
                A[11][4] * k[4][i] + A[11][5] * k[5][i] + A[11][6] * k[6][i] + A[11][7] * k[7][i] +
                A[11][8] * k[8][i] + A[11][9] * k[9][i] + A[11][10] * k[10][i]);
        break;
    case 12:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[12][0] * k[0][i] + A[12][5] * k[5][i] +
                A[12][6] * k[6][i] + A[12][7] * k[7][i] + A[12][8] * k[8][i] + A[12][9] * k[9][i] +
                A[12][10] * k[10][i] + A[12][11] * k[11][i]);
        break;
    case 13:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[13][0] * k[0][i] + A[13][6] * k[6][i] +
                A[13][7] * k[7][i] + A[13][8] * k[8][i] + A[13][9] * k[9][i] + A[13][10] * k[10][i] +
                A[13][11] * k[11][i] + A[13][12] * k[12][i]);
        break;
    case 14:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[14][0] * k[0][i] + A[14][5] * k[5][i] +
                A[14][6] * k[6][i] + A[14][7] * k[7][i] + A[14][10] * k[10][i] + A[14][11] * k[11][i] +
                A[14][12] * k[12][i] + A[14][13] * k[13][i]);
        break;
    case 15:
        for (int i = 0; i < n; i++) stage[i] = x[i] + h * (A[15][0] * k[0][i] + A[15][5] * k[5][i] +
                A[15][6] * k[6][i] + A[15][7] * k[7][i] + A[15][8] * k[8][i] + A[15][12] * k[12][i] +
                A[15][13] * k[13][i] + A[15][14] * k[14][i]);
        break;
    default:
        break;
    }
}

/* One attempted step from (t, x) with derivative k[0] there; writes the candidate state and the
 * stages k[1..12], and returns the scaled error norm (<= 1: accept). */
static double attempt(DerivativeFunction f, StageTimes stage_times, void *context, int n, double t, double h,
                      const double *x, Stages k, double tolerance, double *x_new) {
    double stage[NH_MAX_STATES] = {0.0}; /* entries past n are never read; zeroed for the compiler */
    double times[STAGES];
    for (int s = 1; s < STAGES; s++) times[s - 1] = t + C[s] * h;
    times[STAGES - 1] = t + h;
    if (stage_times) stage_times(context, times, STAGES);
    for (int s = 1; s < STAGES; s++) {
        stage_state(s, n, h, x, k, stage);
        f(context, times[s - 1], stage, k[s]);
    }
    stage_state(STAGES, n, h, x, k, x_new); /* row STAGES of A holds the weights of order 8 */
    f(context, times[STAGES - 1], x_new, k[STAGES]);
    double fifth = 0.0, third = 0.0;
    for (int i = 0; i < n; i++) {
        double e5 = E5[0] * k[0][i] + E5[5] * k[5][i] + E5[6] * k[6][i] + E5[7] * k[7][i] + E5[8] * k[8][i] +
                E5[9] * k[9][i] + E5[10] * k[10][i] + E5[11] * k[11][i];
        double e3 = (A[STAGES][0] - THIRD_ORDER[0]) * k[0][i] + (A[STAGES][5] - THIRD_ORDER[5]) * k[5][i] +
                (A[STAGES][6] - THIRD_ORDER[6]) * k[6][i] + (A[STAGES][7] - THIRD_ORDER[7]) * k[7][i] +
                (A[STAGES][8] - THIRD_ORDER[8]) * k[8][i] + (A[STAGES][9] - THIRD_ORDER[9]) * k[9][i] +
                (A[STAGES][10] - THIRD_ORDER[10]) * k[10][i] + (A[STAGES][11] - THIRD_ORDER[11]) * k[11][i];
        double scale = tolerance * (1.0 + fmax(fabs(x[i]), fabs(x_new[i])));
        fifth += (e5 / scale) * (e5 / scale);
        third += (e3 / scale) * (e3 / scale);
    }
    if (fifth == 0.0 && third == 0.0) return 0.0;
    /* Hairer's blend: |err5|^2 / sqrt(|err5|^2 + 0.01 |err3|^2), an estimate of order 8 that
     * the 3rd-order term keeps from being too optimistic on large steps. */
    return fabs(h) * fifth / sqrt((fifth + 0.01 * third) * n);
}

/* Standard controller for an error estimate of order 8: safety 0.9, growth limited to [0.2, 5]. */
static double step_factor(double error) {
    if (error == 0.0) return 5.0;
    return fmin(5.0, fmax(0.2, 0.9 / sqrt(sqrt(sqrt(error))))); /* error^(-1/8) */
}

/* Whether a step of h from t reaches `end` (or ends so close before it that a sliver would be left). */
static int reaches(double t, double h, double end) {
    return (t + h >= end) || (end - (t + h) < 1e-12 * fmax(1.0, fabs(end)));
}

/* Attempts from (t, x) until one is accepted (its stages in k, its state in x_new): step is the
 * step taken, last whether it lands on end, h the controller's next proposal. Returns 0, or -1
 * when the step size collapses or *attempts reaches limit. */
static int accepted_step(AdaptiveStepper *stepper, DerivativeFunction f, StageTimes stage_times, void *context,
                         int n, double t, double end, const double *x, Stages k, double *x_new, double *h,
                         double *step, int *last, long *attempts, long limit) {
    for (;;) {
        if (++*attempts > limit) return -1;
        *h = fmin(*h, stepper->max_step);
        *last = reaches(t, *h, end);
        *step = *last ? end - t : *h;
        if (!(*step > 0.0)) return -1; /* a step that does not advance (a restored max_step of 0, NaN) */
        double error = attempt(f, stage_times, context, n, t, *step, x, k, stepper->tolerance, x_new);
        double factor = step_factor(error);
        if (error <= 1.0) {
            stepper->steps++;
            /* A shortened last step says nothing about the step the solution allows. */
            if (!*last || *step >= *h) *h = *step * factor;
            return 0;
        }
        stepper->rejected++;
        *h = *step * fmin(factor, 0.9);
        if (*h < 1e-14 * fmax(1.0, fabs(t))) return -1;
    }
}

/* The first step where the inputs may have changed (a segment's start, kinks and jumps of the
 * commands): the proposal carried from the step before describes another function, and the
 * blended error estimate of the 8(5,3) pair can pass a step that is far too long for what
 * follows (measured: a 0.085 s step after an scp joint passed with a local error of 1e-9 at
 * tolerance 1e-12). Hairer's starting step (his code's hinit) from the derivative and its
 * change over a small Euler step, one more evaluation; never longer than the proposal. */
static double starting_step(const AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t,
                            double end, const double *x, const double *dx, double proposal) {
    double state_norm = 0.0, slope_norm = 0.0;
    for (int i = 0; i < n; i++) {
        double scale = stepper->tolerance * (1.0 + fabs(x[i]));
        state_norm += (x[i] / scale) * (x[i] / scale);
        slope_norm += (dx[i] / scale) * (dx[i] / scale);
    }
    double h = state_norm <= 1e-10 || slope_norm <= 1e-10 ? 1e-6 : 0.01 * sqrt(state_norm / slope_norm);
    h = fmin(h, stepper->max_step);
    if (end > t) h = fmin(h, end - t); /* the probe stays on the segment: past it the commands differ */
    double euler[NH_MAX_STATES] = {0.0}, slope[NH_MAX_STATES] = {0.0};
    for (int i = 0; i < n; i++) euler[i] = x[i] + h * dx[i];
    f(context, t + h, euler, slope);
    double change = 0.0;
    for (int i = 0; i < n; i++) {
        double scale = stepper->tolerance * (1.0 + fabs(x[i]));
        change += ((slope[i] - dx[i]) / scale) * ((slope[i] - dx[i]) / scale);
    }
    double largest = fmax(sqrt(change) / h, sqrt(slope_norm));
    double estimate = largest <= 1e-15 ? fmax(1e-6, h * 1e-3) : pow(0.01 / largest, 1.0 / 8.0);
    double step = fmin(fmin(100.0 * h, estimate), fmin(proposal, stepper->max_step));
    /* Not finite or not positive (a slope that overflows the norms): the controller's floor. */
    return step > 0.0 && isfinite(step) ? step : fmax(1e-12, 1e-12 * fabs(t));
}

static long attempt_limit(const AdaptiveStepper *stepper) {
    long limit = NH_MAX_STEP_ATTEMPTS;
    if (stepper->max_attempts > 0 && stepper->max_attempts < limit) limit = stepper->max_attempts;
    return limit;
}

int nh_dopri_advance(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                     void *context, int n, double t, double duration, double *x) {
    return nh_dopri_advance_logged(stepper, f, observer, context, n, t, duration, x, NULL);
}

/* A logged step; `proposal_in` as nh_dopri_step would find it in the stepper. */
typedef struct {
    double t, step, end, proposal_in, proposal;
    int first, last;
    long rejected;
} StepFacts;

static void log_step(StepLog *log, int n, const StepFacts *facts, const double *x, const double *x_new, Stages k) {
    if (!log) return;
    if (log->count >= log->capacity) {
        log->overflowed = 1;
        return;
    }
    LoggedStep *logged = &log->steps[log->count++];
    logged->t0 = facts->t;
    logged->step = facts->step;
    logged->end = facts->end;
    logged->first = facts->first;
    logged->last = facts->last;
    logged->proposal_in = facts->proposal_in;
    logged->proposal = facts->proposal;
    logged->rejected = facts->rejected;
    memcpy(logged->x, x, sizeof(double) * (size_t)n);
    memcpy(logged->x_new, x_new, sizeof(double) * (size_t)n);
    for (int s = 0; s < NH_LOGGED_STAGES; s++) memcpy(logged->k[s], k[s], sizeof(double) * (size_t)n);
}

int nh_dopri_advance_logged(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                            void *context, int n, double t, double duration, double *x, StepLog *log) {
    return nh_dopri_advance_staged(stepper, f, NULL, observer, context, n, t, duration, x, log);
}

int nh_dopri_advance_staged(AdaptiveStepper *stepper, DerivativeFunction f, StageTimes stage_times,
                            StepObserver observer, void *context, int n, double t, double duration, double *x,
                            StepLog *log) {
    stepper->reached = t;
    if (duration <= 0.0) return 0;
    Stages k;
    double x_new[NH_MAX_STATES];
    double end = t + duration;
    /* k1 is evaluated afresh at every call: inputs may have changed since the last one. */
    f(context, t, x, k[0]);
    double h = starting_step(stepper, f, context, n, t, end, x, k[0],
                             stepper->next_step > 0.0 ? stepper->next_step : stepper->max_step);
    long attempts = 0, limit = attempt_limit(stepper);
    /* nh_dopri_step takes the call's first step from the stepper's proposal, the later ones from
     * the one before (which it keeps in the stepper): the proposals it would find, logged. */
    double proposal_in = stepper->next_step;
    int first = 1;
    while (t < end) {
        double step;
        int last;
        long rejected = stepper->rejected;
        if (accepted_step(stepper, f, stage_times, context, n, t, end, x, k, x_new, &h, &step, &last, &attempts,
                          limit) != 0) {
            return -1;
        }
        StepFacts facts = {t, step, end, proposal_in, h, first, last, stepper->rejected - rejected};
        log_step(log, n, &facts, x, x_new, k);
        proposal_in = h;
        first = 0;
        t = last ? end : t + step;
        stepper->reached = t;
        for (int i = 0; i < n; i++) {
            x[i] = x_new[i];
            k[0][i] = k[STAGES][i];
        }
        if (observer) observer(context, t, x);
    }
    stepper->next_step = h;
    return 0;
}

/* The continuous extension of the accepted step from (t, x) over `step` to x_new, stages in k:
 * three more evaluations, then Hairer's seven coefficients (dense->coefficients[1..7]). */
static void extend(DerivativeFunction f, void *context, int n, double t, double step, const double *x,
                   const double *x_new, Stages k, DenseStep *dense) {
    double stage[NH_MAX_STATES] = {0.0};
    for (int s = STAGES + 1; s < EXTENDED; s++) {
        stage_state(s, n, step, x, k, stage);
        f(context, t + C[s] * step, stage, k[s]);
    }
    for (int i = 0; i < n; i++) {
        double difference = x_new[i] - x[i];
        dense->coefficients[0][i] = x[i];
        dense->coefficients[1][i] = difference;
        dense->coefficients[2][i] = step * k[0][i] - difference;
        dense->coefficients[3][i] = 2.0 * difference - step * (k[STAGES][i] + k[0][i]);
    }
    for (int i = 0; i < n; i++) {
        dense->coefficients[4][i] = step * (D[0][0] * k[0][i] + D[0][5] * k[5][i] + D[0][6] * k[6][i] +
                D[0][7] * k[7][i] + D[0][8] * k[8][i] + D[0][9] * k[9][i] + D[0][10] * k[10][i] +
                D[0][11] * k[11][i] + D[0][12] * k[12][i] + D[0][13] * k[13][i] + D[0][14] * k[14][i] +
                D[0][15] * k[15][i]);
        dense->coefficients[5][i] = step * (D[1][0] * k[0][i] + D[1][5] * k[5][i] + D[1][6] * k[6][i] +
                D[1][7] * k[7][i] + D[1][8] * k[8][i] + D[1][9] * k[9][i] + D[1][10] * k[10][i] +
                D[1][11] * k[11][i] + D[1][12] * k[12][i] + D[1][13] * k[13][i] + D[1][14] * k[14][i] +
                D[1][15] * k[15][i]);
        dense->coefficients[6][i] = step * (D[2][0] * k[0][i] + D[2][5] * k[5][i] + D[2][6] * k[6][i] +
                D[2][7] * k[7][i] + D[2][8] * k[8][i] + D[2][9] * k[9][i] + D[2][10] * k[10][i] +
                D[2][11] * k[11][i] + D[2][12] * k[12][i] + D[2][13] * k[13][i] + D[2][14] * k[14][i] +
                D[2][15] * k[15][i]);
        dense->coefficients[7][i] = step * (D[3][0] * k[0][i] + D[3][5] * k[5][i] + D[3][6] * k[6][i] +
                D[3][7] * k[7][i] + D[3][8] * k[8][i] + D[3][9] * k[9][i] + D[3][10] * k[10][i] +
                D[3][11] * k[11][i] + D[3][12] * k[12][i] + D[3][13] * k[13][i] + D[3][14] * k[14][i] +
                D[3][15] * k[15][i]);
    }
}

/* What an accepted step from (t, x) to x_new leaves behind, taken (nh_dopri_step) or replayed
 * (nh_dopri_replay) alike: the dense step, x_out at its end (x_out may be x) and the stepper's
 * proposal for the next one. */
static void close_step(AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t, double step,
                       double end, int last, double proposal, double sample, const double *x, const double *x_new,
                       Stages k, double *x_out, DenseStep *dense) {
    dense->t0 = t;
    dense->h = step;
    dense->t1 = last ? end : t + step;
    dense->n = n;
    /* Only a step that a sample falls inside needs its continuous extension (three more
     * evaluations): the others are passed through. */
    dense->has_interpolant = dense->t1 > sample;
    if (dense->has_interpolant) extend(f, context, n, t, step, x, x_new, k, dense);
    for (int i = 0; i < n; i++) {
        dense->end_derivative[i] = k[STAGES][i];
        x_out[i] = x_new[i];
    }
    dense->has_end_derivative = !last; /* past a segment's end the next call starts fresh */
    stepper->reached = dense->t1;
    stepper->next_step = proposal;
}

int nh_dopri_step(AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t, double end,
                  int fresh, double sample, double *x, DenseStep *dense) {
    Stages k;
    double x_new[NH_MAX_STATES];
    double h = stepper->next_step > 0.0 ? stepper->next_step : stepper->max_step;
    /* As nh_dopri_advance: the derivative afresh where a call of it would start (a segment's
     * start), else the last step's end derivative (first same as last), so that both take the
     * same steps to the bit. */
    if (fresh || !dense->has_end_derivative) { /* then the same starting step too */
        f(context, t, x, k[0]);
        h = starting_step(stepper, f, context, n, t, end, x, k[0], h);
    } else {
        memcpy(k[0], dense->end_derivative, sizeof(double) * (size_t)n);
    }
    double step;
    int last;
    long attempts = 0;
    if (accepted_step(stepper, f, NULL, context, n, t, end, x, k, x_new, &h, &step, &last, &attempts,
                      attempt_limit(stepper)) != 0) {
        return -1;
    }
    close_step(stepper, f, context, n, t, step, end, last, h, sample, x, x_new, k, x, dense);
    return 0;
}

void nh_dopri_replay(const LoggedStep *logged, AdaptiveStepper *stepper, DerivativeFunction f, void *context,
                     int n, double t, double sample, double *x, DenseStep *dense) {
    Stages k;
    for (int s = 0; s < NH_LOGGED_STAGES; s++) memcpy(k[s], logged->k[s], sizeof(double) * (size_t)n);
    stepper->steps++;
    stepper->rejected += logged->rejected;
    close_step(stepper, f, context, n, t, logged->step, logged->end, logged->last, logged->proposal, sample, logged->x,
               logged->x_new, k, x, dense);
}

void nh_dense_evaluate(const DenseStep *dense, double t, double *x) {
    double theta = (t - dense->t0) / dense->h, rest = 1.0 - theta;
    for (int i = 0; i < dense->n; i++) {
        const double(*c)[NH_MAX_STATES] = dense->coefficients;
        double sum = c[7][i] * theta + c[6][i];
        sum = sum * rest + c[5][i];
        sum = sum * theta + c[4][i];
        sum = sum * rest + c[3][i];
        sum = sum * theta + c[2][i];
        sum = sum * rest + c[1][i];
        x[i] = c[0][i] + theta * sum;
    }
}
