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
}

static double speed(const PaddedMotor *m, const MotorState *s) {
    double value = 0.0;
    for (int i = 0; i < NH_MOTOR_STATES; i++) value += m->speed_row[i] * s->x[i];
    return value;
}

/* Hold the reference over one communication step; the mean output speed over it. The angle is
 * the last state. */
static double advance(const PaddedMotor *padded, MotorState *s, double reference, double step) {
    const MotorModel *m = padded->loop;
    const int angle = NH_MOTOR_STATES - 1;
    double start = s->x[angle];
    for (int k = 0; k < m->substeps; k++) {
        double error = reference - speed(padded, s);
        /* A PI loop (kd = 0) keeps its derivative term at 0 exactly: no division needed. */
        if (m->kd != 0.0 || s->derivative != 0.0) {
            s->derivative = (m->derivative_tau * s->derivative + m->kd * (error - s->last_error)) /
                            (m->derivative_tau + m->period);
        }
        s->last_error = error;
        double unlimited = m->kp * error + s->integral + s->derivative;
        double voltage = unlimited < -m->voltage_limit ? -m->voltage_limit
                         : (unlimited > m->voltage_limit ? m->voltage_limit : unlimited);
        int saturated = voltage != unlimited;
        if (!(saturated && m->anti_windup) || error * unlimited < 0.0) s->integral += m->ki * m->period * error;
        if (saturated) s->saturated_time += m->period;
        double magnitude = voltage < 0.0 ? -voltage : voltage;
        if (magnitude > s->max_voltage) s->max_voltage = magnitude;
        double next[NH_MOTOR_STATES];
        for (int i = 0; i < NH_MOTOR_STATES; i++) {
            double sum = 0.0;
            for (int j = 0; j < NH_MOTOR_STATES; j++) sum += padded->a[i][j] * s->x[j];
            next[i] = sum + padded->b[i] * voltage;
        }
        for (int i = 0; i < NH_MOTOR_STATES; i++) s->x[i] = next[i];
    }
    return (s->x[angle] - start) / step;
}

/* Run `steps` communication steps of length `step` from time 0. Row k of references, actual
 * (2 columns each) and samples (width columns) holds the values at k * step. The FMU gets the
 * motors' mean speeds over each step, less the reference when `deviation` is set (open loop:
 * input mode deviation adds them to its own plan). stats receives the largest voltage of
 * either motor and their summed time saturated. Returns the worst FMI status, stopping at the
 * first error; *completed counts the rows written. */
NH_EXPORT int nh_closed_loop(DoStepFunction do_step, GetRealFunction get_real, SetRealFunction set_real,
                             void *component, const MotorModel motors[2], double step, size_t steps,
                             const unsigned int reference_vr[2], const unsigned int input_vr[2], int deviation,
                             const unsigned int *sample_vr, size_t width, double *references,
                             double *actual, double *samples, double stats[2], size_t *completed) {
    MotorState state[2] = {{{0.0}, 0.0, 0.0, 0.0, 0.0, 0.0}, {{0.0}, 0.0, 0.0, 0.0, 0.0, 0.0}};
    int worst = 0, status;
    *completed = 0;
    stats[0] = stats[1] = 0.0;
    if (motors[0].states < 2 || motors[0].states > NH_MOTOR_STATES || motors[1].states < 2 ||
        motors[1].states > NH_MOTOR_STATES || motors[0].substeps < 1 || motors[1].substeps < 1) {
        return FMI2_ERROR;
    }
    PaddedMotor padded[2];
    pad(&motors[0], &padded[0]);
    pad(&motors[1], &padded[1]);
    for (size_t k = 0; k <= steps; k++) {
        double *reference = references + 2 * k, mean[2];
        status = get_real(component, reference_vr, 2, reference);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) break;
        status = get_real(component, sample_vr, width, samples + width * k);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) break;
        for (int i = 0; i < 2; i++) actual[2 * k + i] = speed(&padded[i], &state[i]);
        *completed = k + 1;
        if (k == steps) break;
        for (int i = 0; i < 2; i++) {
            mean[i] = advance(&padded[i], &state[i], reference[i], step);
            if (deviation) mean[i] -= reference[i];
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
