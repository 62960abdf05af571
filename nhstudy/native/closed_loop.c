/* The native closed-loop co-simulation master: two digital motor loops and the FMU in tracking
 * mode, stepped together with no Python in the loop.
 *
 * It does what nhstudy.cosim.track does with nhstudy.motors.DigitalLoop, in the same order and
 * with the same arithmetic, so that both give the same trajectories: at every communication point
 * it reads the FMU's speed references and the sampled outputs, advances each motor over the step
 * (its digital PI at the control period, voltage-limited with anti-windup, the motor discretised
 * by python-control's c2d and passed in as matrices), gives the FMU the motors' mean speeds and
 * steps it. It knows nothing of the model beyond the value references it is given. */
#include <stddef.h>

#if defined(_WIN32)
#define NH_EXPORT __declspec(dllexport)
#else
#define NH_EXPORT __attribute__((visibility("default")))
#endif

#define FMI2_ERROR 3
#define NH_MOTOR_STATES 3
#define NH_AUGMENTED (NH_MOTOR_STATES + 2) /* x0, x1, x2, the integral, the reference */
#define NH_MAX_COMPOSED 64                   /* nhstudy.loop_step.MAX_COMPOSED_SUBSTEPS */

typedef int (*DoStepFunction)(void *component, double current, double step, int no_set_prior);
typedef int (*GetRealFunction)(void *component, const unsigned int vr[], size_t nvr, double value[]);
typedef int (*SetRealFunction)(void *component, const unsigned int vr[], size_t nvr, const double value[]);

/* One motor's digital loop, as nhstudy.motors.DigitalLoopMatrices. */
typedef struct {
    int states;                          /* 2 (no inductance) or 3 */
    double a[NH_MOTOR_STATES * NH_MOTOR_STATES]; /* row-major, states x states */
    double b[NH_MOTOR_STATES];
    double speed_row[NH_MOTOR_STATES];
    double kp, ki, kd, derivative_tau, voltage_limit, period;
    int substeps;
    int anti_windup;
    /* nhstudy.loop_step.ComposedStep on the augmented state (x, integral, reference), row-major with
     * states + 2 columns: voltage rows for composed_substeps substeps (0: no composed map; else
     * equal to substeps), the end map's states + 1 rows, and the largest voltage it serves. */
    int composed_substeps;
    double voltage_rows[NH_MAX_COMPOSED * NH_AUGMENTED];
    double end[(NH_AUGMENTED - 1) * NH_AUGMENTED];
    double composed_bound;
} MotorModel;

typedef struct {
    double x[NH_MOTOR_STATES];
    double integral, derivative, last_error, max_voltage, saturated_time;
} MotorState;

/* A motor's loop as three states whatever its order: a two-state motor (no inductance) gets a
 * first state that nothing drives and nothing reads, so the loops below have fixed bounds the
 * compiler unrolls. Adding its zero terms changes no sum (0.0 + x is x), so the arithmetic is
 * the same as DigitalLoop's to the bit. */
typedef struct {
    double a[NH_MOTOR_STATES][NH_MOTOR_STATES];
    double b[NH_MOTOR_STATES];
    double speed_row[NH_MOTOR_STATES];
    const MotorModel *loop; /* the gains, limits and periods as given */
    /* The composed map (MotorModel's, if composed_substeps > 0), padded likewise: substep k's
     * voltage is voltage_row[k] . s and the step ends at end . s, s = (x0, x1, x2, integral,
     * reference). */
    double voltage_row[NH_MAX_COMPOSED][NH_AUGMENTED];
    double end[NH_AUGMENTED - 1][NH_AUGMENTED];
} PaddedMotor;

static void pad(const MotorModel *m, PaddedMotor *p) {
    int shift = NH_MOTOR_STATES - m->states;
    for (int i = 0; i < NH_MOTOR_STATES; i++) {
        p->b[i] = p->speed_row[i] = 0.0;
        for (int j = 0; j < NH_MOTOR_STATES; j++) p->a[i][j] = 0.0;
    }
    for (int i = 0; i < m->states; i++) {
        p->b[shift + i] = m->b[i];
        p->speed_row[shift + i] = m->speed_row[i];
        for (int j = 0; j < m->states; j++) p->a[shift + i][shift + j] = m->a[i * m->states + j];
    }
    p->loop = m;
    /* Column j of the unpadded augmented state: x_j, then the integral and the reference. */
    int columns = m->states + 2;
    for (int k = 0; k < NH_MAX_COMPOSED; k++) {
        for (int j = 0; j < NH_AUGMENTED; j++) p->voltage_row[k][j] = 0.0;
    }
    for (int i = 0; i < NH_AUGMENTED - 1; i++) {
        for (int j = 0; j < NH_AUGMENTED; j++) p->end[i][j] = 0.0;
    }
    for (int j = 0; j < columns; j++) {
        int column = j < m->states ? shift + j : j - m->states + NH_MOTOR_STATES;
        for (int k = 0; k < m->composed_substeps; k++) p->voltage_row[k][column] = m->voltage_rows[k * columns + j];
        for (int i = 0; i < m->states + 1; i++) {
            int row = i < m->states ? shift + i : NH_MOTOR_STATES;
            p->end[row][column] = m->end[i * columns + j];
        }
    }
}

static double speed(const PaddedMotor *m, const MotorState *s) {
    double value = 0.0;
    for (int i = 0; i < NH_MOTOR_STATES; i++) value += m->speed_row[i] * s->x[i];
    return value;
}

/* A whole step of a PI loop at once, from its composed map (nhstudy.loop_step.ComposedStep), as
 * DigitalLoop._composed_step: about a sixth of the substeps' work. False, with nothing changed,
 * when a voltage would come near its limit (the substeps then decide on saturation and
 * anti-windup). last_error is read by a derivative term only, which a composed loop has not. */
static double augmented_dot(const double row[NH_AUGMENTED], const double s[NH_AUGMENTED]) {
    return ((((0.0 + row[0] * s[0]) + row[1] * s[1]) + row[2] * s[2]) + row[3] * s[3]) + row[4] * s[4];
}

static int composed_advance(const PaddedMotor *p, MotorState *s, double reference, double step, double *mean) {
    const MotorModel *m = p->loop;
    if (m->composed_substeps == 0 || s->derivative != 0.0) return 0;
    const double augmented[NH_AUGMENTED] = {s->x[0], s->x[1], s->x[2], s->integral, reference};
    double largest = 0.0;
    for (int k = 0; k < m->substeps; k++) {
        double voltage = augmented_dot(p->voltage_row[k], augmented);
        double magnitude = voltage < 0.0 ? -voltage : voltage;
        if (!(magnitude < m->composed_bound)) return 0; /* NaN too */
        if (magnitude > largest) largest = magnitude;
    }
    double next[NH_AUGMENTED - 1];
    for (int i = 0; i < NH_AUGMENTED - 1; i++) next[i] = augmented_dot(p->end[i], augmented);
    *mean = (next[2] - s->x[2]) / step;
    s->x[0] = next[0], s->x[1] = next[1], s->x[2] = next[2], s->integral = next[3];
    if (largest > s->max_voltage) s->max_voltage = largest;
    return 1;
}

/* Hold the reference over one communication step; the mean output speed over it. The angle is
 * the last state. The composed map takes the step where it can; else the substeps, with the loop
 * state in locals for the whole step (stores through `s` would alias the matrices for the
 * compiler and keep every value in memory). The arithmetic and its order are DigitalLoop's. */
static double advance(const PaddedMotor *padded, MotorState *s, double reference, double step) {
    double mean;
    if (composed_advance(padded, s, reference, step, &mean)) return mean;
    const MotorModel *m = padded->loop;
    const double (*a)[NH_MOTOR_STATES] = padded->a;
    const double *b = padded->b, *row = padded->speed_row;
    const double kp = m->kp, ki = m->ki, kd = m->kd, tau = m->derivative_tau, period = m->period;
    const double limit = m->voltage_limit;
    const int anti_windup = m->anti_windup, substeps = m->substeps;
    double x0 = s->x[0], x1 = s->x[1], x2 = s->x[2];
    double integral = s->integral, derivative = s->derivative, last_error = s->last_error;
    double max_voltage = s->max_voltage, saturated_time = s->saturated_time;
    const double start = x2;
    for (int k = 0; k < substeps; k++) {
        double error = reference - (((0.0 + row[0] * x0) + row[1] * x1) + row[2] * x2);
        /* A PI loop (kd = 0) keeps its derivative term at 0 exactly: no division needed. */
        if (kd != 0.0 || derivative != 0.0) derivative = (tau * derivative + kd * (error - last_error)) / (tau + period);
        last_error = error;
        double unlimited = kp * error + integral + derivative;
        double voltage = unlimited < -limit ? -limit : (unlimited > limit ? limit : unlimited);
        int saturated = voltage != unlimited;
        if (!(saturated && anti_windup) || error * unlimited < 0.0) integral += ki * period * error;
        if (saturated) saturated_time += period;
        double magnitude = voltage < 0.0 ? -voltage : voltage;
        if (magnitude > max_voltage) max_voltage = magnitude;
        double n0 = (((0.0 + a[0][0] * x0) + a[0][1] * x1) + a[0][2] * x2) + b[0] * voltage;
        double n1 = (((0.0 + a[1][0] * x0) + a[1][1] * x1) + a[1][2] * x2) + b[1] * voltage;
        double n2 = (((0.0 + a[2][0] * x0) + a[2][1] * x1) + a[2][2] * x2) + b[2] * voltage;
        x0 = n0, x1 = n1, x2 = n2;
    }
    s->x[0] = x0, s->x[1] = x1, s->x[2] = x2;
    s->integral = integral, s->derivative = derivative, s->last_error = last_error;
    s->max_voltage = max_voltage, s->saturated_time = saturated_time;
    return (x2 - start) / step;
}

/* Run `steps` communication steps of length `step` from time 0. Row k of samples (width columns)
 * holds the Real outputs sample_vr at k * step, and the first two of them are the speed
 * references the motors follow (the tracking controller's, or the plan's commands); row k of
 * actual holds the motors' speeds then. The FMU gets the motors' mean speeds over each step,
 * less the reference when `deviation` is set (open loop: input mode deviation adds them to its
 * own plan). The outputs once_vr (once_width of them, e.g. the chained coordinates, which cost
 * a transform to compute) are read into once_values at step `once` only. stats receives the
 * largest voltage of either motor and their summed time saturated. Returns the worst FMI
 * status, stopping at the first error; *completed counts the rows written. */
NH_EXPORT int nh_closed_loop(DoStepFunction do_step, GetRealFunction get_real, SetRealFunction set_real,
                             void *component, const MotorModel motors[2], double step, size_t steps,
                             const unsigned int input_vr[2], int deviation, const unsigned int *sample_vr,
                             size_t width, double *samples, double *actual, size_t once,
                             const unsigned int *once_vr, size_t once_width, double *once_values,
                             double stats[2], size_t *completed) {
    MotorState state[2] = {{{0.0}, 0.0, 0.0, 0.0, 0.0, 0.0}, {{0.0}, 0.0, 0.0, 0.0, 0.0, 0.0}};
    int worst = 0, status;
    *completed = 0;
    stats[0] = stats[1] = 0.0;
    if (motors[0].states < 2 || motors[0].states > NH_MOTOR_STATES || motors[1].states < 2 ||
        motors[1].states > NH_MOTOR_STATES || motors[0].substeps < 1 || motors[1].substeps < 1 || width < 2) {
        return FMI2_ERROR;
    }
    for (int i = 0; i < 2; i++) {
        int composed = motors[i].composed_substeps;
        if (composed != 0 && (composed != motors[i].substeps || composed > NH_MAX_COMPOSED)) return FMI2_ERROR;
    }
    PaddedMotor padded[2];
    pad(&motors[0], &padded[0]);
    pad(&motors[1], &padded[1]);
    for (size_t k = 0; k <= steps; k++) {
        double *row = samples + width * k, mean[2];
        status = get_real(component, sample_vr, width, row);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) break;
        if (k == once && once_width > 0) {
            status = get_real(component, once_vr, once_width, once_values);
            if (status > worst) worst = status;
            if (status >= FMI2_ERROR) break;
        }
        for (int i = 0; i < 2; i++) actual[2 * k + i] = speed(&padded[i], &state[i]);
        *completed = k + 1;
        if (k == steps) break;
        for (int i = 0; i < 2; i++) {
            mean[i] = advance(&padded[i], &state[i], row[i], step);
            if (deviation) mean[i] -= row[i];
        }
        status = set_real(component, input_vr, 2, mean);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) break;
        status = do_step(component, (double)k * step, step, 1);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) break;
    }
    for (int i = 0; i < 2; i++) {
        if (state[i].max_voltage > stats[0]) stats[0] = state[i].max_voltage;
        stats[1] += state[i].saturated_time;
    }
    return worst;
}
