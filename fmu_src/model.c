#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#include "flow.h"

#define NH_PI 3.14159265358979323846
/* Counts of steps a restored state may carry: far beyond any run, far below overflow. */
#define NH_MAX_STATE_STEPS (LONG_MAX / 2)

void nh_model_reset(ModelData *m) {
    /* All but the homing route's arrays (over 500 kB, most of the model): their counts alone
     * make entries live, and clearing them cost a few percent of a case. */
    char *bytes = (char *)m, *arrays = (char *)&m->pure_plan, *after = arrays + sizeof m->pure_plan;
    memset(bytes, 0, (size_t)(arrays - bytes));
    memset(after, 0, sizeof *m - (size_t)(after - bytes));
    m->pure_plan.route.count = 0;
    m->pure_plan.timing.count = 0;
    m->pure_plan.timing.T = 0.0;
    m->pure_plan.timing.offset[0] = 0.0;
    for (int vr = 0; vr < VR_COUNT; vr++) {
        const VariableInfo *info = &nh_variables[vr];
        if (info->type == NH_REAL) m->real[vr] = info->start;
        if (info->type == NH_INTEGER) m->integer[vr] = (int)info->start;
        if (info->type == NH_BOOLEAN) m->boolean[vr] = info->start != 0.0;
    }
}

bool nh_model_consistent(const ModelData *m) {
    char message[8];
    if (!nh_bool_bytes_valid(&m->plan_usable) || !nh_route_consistent(&m->plan)) return false;
    if (!nh_bool_bytes_valid(&m->pure) || !nh_pure_consistent(&m->pure_plan.route, &m->pure_plan.timing, &m->pure_cursor)) {
        return false;
    }
    if (m->pure && m->plan.count != 0) return false;
    if (m->stale_outputs > NH_OUTPUTS_ALL) return false;
    for (int vr = 0; vr < VR_COUNT; vr++) {
        if (!nh_bool_bytes_valid(&m->boolean[vr])) return false;
    }
    if (nh_model_check_integer(VR_PLANNER_METHOD, m->integer[VR_PLANNER_METHOD], message, sizeof message) ||
        nh_model_check_integer(VR_INPUT_MODE, m->integer[VR_INPUT_MODE], message, sizeof message)) {
        return false;
    }
    if (!nh_tracker_consistent(&m->tracker)) return false;
    if (m->tracker.pure && (!m->pure || m->tracker.sequence.motion > m->pure_plan.route.count)) return false;
    if (!nh_bool_bytes_valid(&m->running_ahead)) return false;
    if (m->running_ahead) {
        const DenseStep *d = &m->dense;
        if (!(d->n == 0 || d->n == NH_STATES) || !isfinite(d->t0) || !isfinite(d->t1) || !(d->t1 >= d->t0)) {
            return false;
        }
        /* A step the time lies inside is sampled again: it was made with its interpolant. */
        if (!(d->has_interpolant == 0 || d->has_interpolant == 1) || (m->time < d->t1 && !d->has_interpolant)) {
            return false;
        }
        if (!(d->has_end_derivative == 0 || d->has_end_derivative == 1)) return false;
        if (d->has_interpolant || d->has_end_derivative) {
            if (d->n != NH_STATES || !(d->h > 0.0) || !isfinite(d->h) || !(d->t1 - d->t0 <= 2.0 * d->h)) return false;
            for (int i = 0; i < NH_STATES; i++) {
                if (!isfinite(d->end_derivative[i])) return false;
                for (int c = 0; c < 8; c++) {
                    if (!isfinite(d->coefficients[c][i])) return false;
                }
            }
        }
        for (int i = 0; i < NH_STATES; i++) {
            if (!isfinite(m->ahead[i])) return false;
        }
    }
    if (!isfinite(m->time) || !isfinite(m->start_time) || !(m->last_step >= 0.0) || !isfinite(m->last_step)) {
        return false;
    }
    /* The integrator's own state (all zero before initialization sets it): a step bound of 0
     * would never advance, a count at its limit would overflow. */
    const AdaptiveStepper *stepper = &m->stepper;
    bool unset = stepper->tolerance == 0.0 && stepper->max_step == 0.0 && stepper->next_step == 0.0 &&
                 stepper->steps == 0 && stepper->rejected == 0 && stepper->max_attempts == 0;
    if (!unset && (!(stepper->tolerance > 0.0) || !isfinite(stepper->tolerance) || !(stepper->max_step > 0.0) ||
        !isfinite(stepper->max_step) || !(stepper->next_step >= 0.0) || !isfinite(stepper->next_step) ||
        stepper->steps < 0 || stepper->steps > NH_MAX_STATE_STEPS || stepper->rejected < 0 ||
        stepper->rejected > NH_MAX_STATE_STEPS || stepper->max_attempts < 0 ||
        stepper->max_attempts > NH_MAX_STEP_ATTEMPTS || !isfinite(stepper->reached))) {
        return false;
    }
    for (int i = 0; i < NH_STATES; i++) {
        if (!isfinite(m->q[i])) return false;
    }
    return true;
}

/* The range from variables.toml (the generated table): the model description declares the same. */
static bool outside_range(const VariableInfo *info, double value) {
    if (info->has_min && (value < info->min || (info->min_open && value == info->min))) return true;
    return info->has_max && (value > info->max || (info->max_open && value == info->max));
}

ModelStatus nh_model_check_real(ValueReference vr, double value, char *message, size_t size) {
    const VariableInfo *info = &nh_variables[vr];
    const char *expected = NULL;
    if (!isfinite(value)) expected = "a finite number";
    else if (outside_range(info, value)) expected = info->expected;
    if (!expected) return NH_OK;
    snprintf(message, size, "invalid value: %s = %.17g (expected %s)", info->name, value, expected);
    return NH_ERROR;
}

ModelStatus nh_model_check_integer(ValueReference vr, int value, char *message, size_t size) {
    const VariableInfo *info = &nh_variables[vr];
    /* An encoder with 1 to 3 counts per revolution cannot tell a quadrant: refused as well. */
    bool refused = outside_range(info, value) || (vr == VR_ENCODER_COUNTS && value > 0 && value < 4);
    if (!refused) return NH_OK;
    snprintf(message, size, "invalid value: %s = %d (expected %s)", info->name, value, info->expected);
    return NH_ERROR;
}

/* Whether the plant follows the plan's own commands (planned, deviation) rather than the
 * speed inputs alone (external and the tracking modes). */
static bool follows_plan(const ModelData *m) {
    int mode = m->integer[VR_INPUT_MODE];
    return mode == INPUT_MODE_PLANNED || mode == INPUT_MODE_DEVIATION;
}

static bool is_tracking(const ModelData *m) {
    int mode = m->integer[VR_INPUT_MODE];
    return mode == INPUT_MODE_TRACKING || mode == INPUT_MODE_TRACKING_MEASURED;
}

/* Whether the plan commands the motors at plan time tau (zero speeds before and after it). */
static bool plan_commands(const ModelData *m, double tau) {
    return m->plan_usable && !(tau < 0.0 || tau > m->plan.T);
}

/* The last motion of a homing route whose start (in the times segment_end compares) is at or
 * before t; 0 before the first. */
static int pure_motion_from(const ModelData *m, double t) {
    const PureTiming *timing = &m->pure_plan.timing;
    int low = 0, high = timing->count - 1;
    while (low < high) {
        int middle = low + (high - low + 1) / 2;
        if (m->start_time + timing->offset[middle] <= t) low = middle;
        else high = middle - 1;
    }
    return low;
}

/* The discs' ratios the parameters give: k{d} where set (nonzero), else k. */
static Discs parameter_discs(const ModelData *m) {
    Discs discs = nh_discs_uniform(m->real[VR_K]);
    for (int i = 0; i + 1 < NH_JOINTS; i++) {
        if (m->real[VR_K1 + i] != 0.0) discs.k[i] = m->real[VR_K1 + i];
    }
    return discs;
}

static void planned_speeds(const ModelData *m, double t, double *u1, double *u2) {
    *u1 = 0.0;
    *u2 = 0.0;
    double tau = t - m->start_time;
    if (!plan_commands(m, tau)) return;
    if (m->pure) {
        nh_pure_speeds(&m->pure_plan.route, &m->pure_plan.timing, pure_motion_from(m, t), tau, u1, u2);
        return;
    }
    double z[NH_CHAIN] = {0.0}, v1, v2;
    nh_route_evaluate_inputs(&m->plan, tau, z, &v1, &v2);
    nh_chained_motor_inputs(&m->plan.discs, z, v1, v2, u1, u2);
}

/* Motor speeds at time t: the plan's commands, or the external inputs. */
static void motor_speeds(const ModelData *m, double t, double *u1, double *u2) {
    if (!follows_plan(m)) {
        *u1 = m->real[VR_U1_EXTERNAL];
        *u2 = m->real[VR_U2_EXTERNAL];
        return;
    }
    planned_speeds(m, t, u1, u2);
    if (m->integer[VR_INPUT_MODE] == INPUT_MODE_DEVIATION) {
        *u1 += m->real[VR_U1_EXTERNAL];
        *u2 += m->real[VR_U2_EXTERNAL];
    }
}

static void plant_derivative(void *context, double t, const double *q, double *dq) {
    const ModelData *m = context;
    double u1, u2;
    motor_speeds(m, t, &u1, &u2);
    Discs discs = parameter_discs(m);
    nh_plant_derivative(&discs, q, u1, u2, dq);
}

/* The plant on one segment of the route (planned and deviation modes): the segment's commands up
 * to and at its end, as the verification integrates it (verify.c), so that a step landing on a
 * joint never sees the next segment's commands and both take the same steps. */
typedef struct {
    const ModelData *m;
    int segment;
} SegmentPlant;

static void segment_plant_derivative(void *context, double t, const double *q, double *dq) {
    const SegmentPlant *plant = context;
    const ModelData *m = plant->m;
    double z[NH_CHAIN] = {0.0}, v1, v2, u1, u2;
    if (m->pure) { /* a motion's commands, as nh_pure_plant_error integrates them */
        nh_pure_speeds(&m->pure_plan.route, &m->pure_plan.timing, plant->segment, t - m->start_time, &u1, &u2);
    } else {
        nh_route_evaluate_segment_inputs(&m->plan, plant->segment, t - m->start_time, z, &v1, &v2);
        nh_chained_motor_inputs(&m->plan.discs, z, v1, v2, &u1, &u2);
    }
    if (m->integer[VR_INPUT_MODE] == INPUT_MODE_DEVIATION) {
        u1 += m->real[VR_U1_EXTERNAL];
        u2 += m->real[VR_U2_EXTERNAL];
    }
    Discs discs = parameter_discs(m);
    nh_plant_derivative(&discs, q, u1, u2, dq);
}

/* The segment the plant integrates on from t (before the horizon), or -1 (after it: no
 * commands): the last one whose start is at or before t, in the times segment_end compares. */
static int segment_from(const ModelData *m, double t) {
    int count = m->pure ? m->pure_plan.timing.count : m->plan.count;
    if (!m->plan_usable || count < 1 || !(t >= m->start_time && t < m->start_time + m->plan.T)) return -1;
    if (m->pure) return pure_motion_from(m, t);
    int segment = 0;
    for (int i = 1; i < m->plan.count; i++) {
        if (m->start_time + m->plan.offset[i] <= t) segment = i;
    }
    return segment;
}

void nh_model_derivatives(const ModelData *m, double dq[NH_STATES]) {
    plant_derivative((void *)m, m->time, m->q, dq);
}

bool nh_model_next_event(const ModelData *m, double *time) {
    double horizon = m->start_time + m->plan.T;
    if (!follows_plan(m) || !m->plan_usable || m->time >= horizon) {
        return false;
    }
    *time = horizon;
    return true;
}

static void plan_outputs(ModelData *m) {
    double z[NH_CHAIN], q_plan[NH_STATES], v1, v2, u1 = 0.0, u2 = 0.0, tau = m->time - m->start_time;
    if (m->pure) {
        const PurePlan *pure = &m->pure_plan;
        nh_pure_configuration(&m->plan.discs, &pure->route, &pure->timing, tau, &m->pure_cursor, q_plan);
        nh_to_chained(&m->plan.discs, q_plan, z);
        planned_speeds(m, m->time, &u1, &u2);
        for (int j = 0; j < NH_JOINTS; j++) m->real[VR_THETA1_PLAN + j] = q_plan[j + 1];
        for (int c = 0; c < NH_CHAIN; c++) m->real[VR_Z1 + c] = z[c];
        m->real[VR_U1_COMMAND] = u1;
        m->real[VR_U2_COMMAND] = u2;
        return;
    }
    nh_route_evaluate(&m->plan, tau, z, &v1, &v2);
    /* Before a plan exists its ratios are 0: map the (zero) path with the parameters instead. */
    Discs discs = m->plan.count > 0 ? m->plan.discs : parameter_discs(m);
    /* planned_speeds at m->time, from the same evaluation of the route (its z1..z_N are the
     * coordinates the inputs need, to the bit), and from the same solve as the joints. */
    if (plan_commands(m, tau)) {
        nh_from_chained_inputs(&discs, z, v1, v2, q_plan, &u1, &u2);
    } else {
        nh_from_chained(&discs, z, q_plan);
    }
    for (int j = 0; j < NH_JOINTS; j++) m->real[VR_THETA1_PLAN + j] = q_plan[j + 1];
    for (int c = 0; c < NH_CHAIN; c++) m->real[VR_Z1 + c] = z[c];
    m->real[VR_U1_COMMAND] = u1;
    m->real[VR_U2_COMMAND] = u2;
}

static void chained_outputs(ModelData *m) {
    double z_plant[NH_CHAIN];
    Discs discs = parameter_discs(m);
    nh_to_chained(&discs, m->q, z_plant);
    for (int c = 0; c < NH_CHAIN; c++) m->real[VR_Z1_PLANT + c] = z_plant[c];
}

static void derivative_outputs(ModelData *m) {
    double dq[NH_STATES], u1 = m->real[VR_U1_EXTERNAL], u2 = m->real[VR_U2_EXTERNAL];
    if (follows_plan(m)) { /* the plan's speeds at m->time are its outputs u1/u2_command */
        if (m->stale_outputs & NH_OUTPUTS_PLAN) {
            plan_outputs(m);
            m->stale_outputs &= ~(unsigned)NH_OUTPUTS_PLAN;
        }
        bool deviation = m->integer[VR_INPUT_MODE] == INPUT_MODE_DEVIATION;
        u1 = m->real[VR_U1_COMMAND] + (deviation ? u1 : 0.0);
        u2 = m->real[VR_U2_COMMAND] + (deviation ? u2 : 0.0);
    }
    Discs discs = parameter_discs(m);
    nh_plant_derivative(&discs, m->q, u1, u2, dq);
    m->real[VR_DER_PHI] = dq[0];
    for (int j = 0; j < NH_JOINTS; j++) m->real[VR_DER_THETA1 + j] = dq[j + 1];
}

static void compute(ModelData *m, unsigned groups) {
    groups &= m->stale_outputs;
    if (groups & NH_OUTPUTS_PLAN) plan_outputs(m);
    if (groups & NH_OUTPUTS_CHAINED) chained_outputs(m);
    if (groups & NH_OUTPUTS_DET) {
        Discs discs = parameter_discs(m);
        m->real[VR_CONTROLLABILITY_DET] = nh_controllability_det(&discs, m->q);
    }
    if (groups & NH_OUTPUTS_DERIVATIVES) derivative_outputs(m);
    m->stale_outputs &= ~groups;
}

static unsigned output_group(unsigned vr) {
    if (vr >= VR_Z1 && vr < VR_Z1 + NH_CHAIN) return NH_OUTPUTS_PLAN;
    if (vr >= VR_THETA1_PLAN && vr < VR_THETA1_PLAN + NH_JOINTS) return NH_OUTPUTS_PLAN;
    if (vr == VR_U1_COMMAND || vr == VR_U2_COMMAND) return NH_OUTPUTS_PLAN;
    if (vr >= VR_Z1_PLANT && vr < VR_Z1_PLANT + NH_CHAIN) return NH_OUTPUTS_CHAINED;
    if (vr == VR_CONTROLLABILITY_DET) return NH_OUTPUTS_DET;
    if (vr == VR_DER_PHI || (vr >= VR_DER_THETA1 && vr < VR_DER_THETA1 + NH_JOINTS)) return NH_OUTPUTS_DERIVATIVES;
    return 0;
}

void nh_model_refresh_outputs(ModelData *m, const unsigned vr[], size_t nvr) {
    unsigned groups = 0;
    for (size_t i = 0; i < nvr && (groups & m->stale_outputs) != m->stale_outputs; i++) groups |= output_group(vr[i]);
    compute(m, groups);
}

void nh_model_update_cheap_outputs(ModelData *m) {
    m->real[VR_PHI] = m->q[0];
    for (int j = 0; j < NH_JOINTS; j++) m->real[VR_THETA1 + j] = m->q[j + 1];
    const Tracker *tracker = &m->tracker;
    m->real[VR_U1_REFERENCE] = tracker->reference[0];
    m->real[VR_U2_REFERENCE] = tracker->reference[1];
    m->real[VR_PATH_PROGRESS] = tracker->move.T > 0.0 ? tracker->path_time / tracker->move.T : 0.0;
    m->real[VR_TRACKING_ERROR] = tracker->chained_error;
    m->real[VR_GOAL_ERROR] = tracker->goal_error;
    m->real[VR_DONE_TIME] = tracker->done_time;
    m->boolean[VR_TRACKING_DONE] = tracker->phase == NH_TRACK_DONE || tracker->phase == NH_TRACK_LOST;
    m->boolean[VR_TRACKING_LOST] = tracker->phase == NH_TRACK_LOST;
    m->integer[VR_TRACKING_CORRECTIONS] = tracker->corrections;
    m->stale_outputs = NH_OUTPUTS_ALL;
}

void nh_model_update_outputs(ModelData *m) {
    nh_model_update_cheap_outputs(m);
    compute(m, NH_OUTPUTS_ALL);
}

/* The configuration the controller sees: the FMU's own plant or the measured-angle inputs,
 * through encoders of encoder_counts per revolution where set. */
static void measured_configuration(const ModelData *m, double q[NH_STATES]) {
    if (m->integer[VR_INPUT_MODE] == INPUT_MODE_TRACKING_MEASURED) {
        q[0] = m->real[VR_PHI_MEASURED];
        for (int j = 0; j < NH_JOINTS; j++) q[j + 1] = m->real[VR_THETA1_MEASURED + j];
    } else {
        memcpy(q, m->q, sizeof(double) * NH_STATES);
    }
    int counts = m->integer[VR_ENCODER_COUNTS];
    if (counts > 0) {
        double resolution = 2.0 * NH_PI / counts;
        for (int i = 0; i < NH_STATES; i++) q[i] = resolution * floor(q[i] / resolution + 0.5);
    }
}

static void tracking_settings(const ModelData *m, TrackingSettings *settings) {
    settings->gain = m->real[VR_TRACKING_GAIN];
    settings->progress_gain = m->real[VR_PROGRESS_GAIN];
    settings->correction_time = m->real[VR_CORRECTION_TIME];
    settings->ramp_time = m->real[VR_RAMP_TIME];
    settings->hold = m->last_step;
    settings->lag = m->real[VR_MOTOR_LAG];
    settings->max_corrections = m->integer[VR_MAX_CORRECTIONS];
    settings->goal_tolerance = m->real[VR_GOAL_TOLERANCE];
    settings->u_limit[0] = m->real[VR_U1_LIMIT];
    settings->u_limit[1] = m->real[VR_U2_LIMIT];
    int counts = m->integer[VR_ENCODER_COUNTS];
    settings->resolution = counts > 0 ? 2.0 * NH_PI / counts : 0.0;
}

/* The controller samples the measured configuration at the model's time. */
static void update_tracker(ModelData *m, bool at_start) {
    if (!is_tracking(m)) return;
    TrackingSettings settings;
    double q[NH_STATES];
    tracking_settings(m, &settings);
    /* At initialization the measured-angle inputs may not be connected yet: the controller
     * starts from the configuration it planned from. */
    if (at_start) memcpy(q, m->q, sizeof q);
    else measured_configuration(m, q);
    nh_tracker_update(&m->tracker, &settings, m->time, q, m->pure ? &m->pure_plan : NULL);
}

/* Back and forth summed: the polynomial segments' |b1 T| (v1 = b1 is constant on each), or the
 * homing route's wheel motions. */
static double wheel_travel(const ModelData *m) {
    if (m->pure) return nh_homing_wheel_travel(&m->pure_plan.route);
    double travel = 0.0;
    for (int i = 0; i < m->plan.count; i++) travel += fabs(m->plan.segment[i].b[0] * m->plan.segment[i].T);
    return travel;
}

static ModelStatus check_all(const ModelData *m, char *message, size_t size) {
    for (int vr = 0; vr < VR_COUNT; vr++) {
        const VariableInfo *info = &nh_variables[vr];
        if (info->causality == NH_OUTPUT || info->causality == NH_LOCAL) continue;
        ModelStatus status = NH_OK;
        if (info->type == NH_REAL) status = nh_model_check_real(vr, m->real[vr], message, size);
        if (info->type == NH_INTEGER) status = nh_model_check_integer(vr, m->integer[vr], message, size);
        if (status != NH_OK) return status;
    }
    return NH_OK;
}

ModelStatus nh_model_initialize(ModelData *m, StepLog *log, HomingWork *work, double start_time, char *message,
                                size_t size) {
    if (log) log->count = 0, log->overflowed = 0, log->usable = 0;
    ModelStatus status = check_all(m, message, size);
    if (status != NH_OK) return status;
    /* The Integer stand-ins for importers without enumerations win where set. */
    if (m->integer[VR_PLANNER_METHOD_NUMBER]) m->integer[VR_PLANNER_METHOD] = m->integer[VR_PLANNER_METHOD_NUMBER];
    if (m->integer[VR_INPUT_MODE_NUMBER]) m->integer[VR_INPUT_MODE] = m->integer[VR_INPUT_MODE_NUMBER];
    if (m->real[VR_T] / m->real[VR_INTEGRATOR_MAX_STEP] > NH_MAX_SUBSTEPS_PER_CALL) {
        snprintf(message, size, "verifying the plan over T = %.17g s needs more than %.0f internal steps "
                 "of integrator_max_step = %.17g s", m->real[VR_T], NH_MAX_SUBSTEPS_PER_CALL,
                 m->real[VR_INTEGRATOR_MAX_STEP]);
        return NH_ERROR;
    }
    Discs discs = parameter_discs(m);
    double q_goal[NH_STATES];
    PlanRequest request = {
        .discs = discs,
        .T = m->real[VR_T],
        .tolerance = m->real[VR_NEWTON_TOLERANCE],
        .max_iterations = m->integer[VR_NEWTON_MAX_ITERATIONS],
        .method = m->integer[VR_PLANNER_METHOD],
        .domain_points = m->integer[VR_DOMAIN_CHECK_POINTS],
        .min_sin = sin(m->real[VR_JOINT_CLEARANCE]),
        .end_error_limit = m->real[VR_END_ERROR_LIMIT],
        .integrator_tolerance = m->real[VR_INTEGRATOR_TOLERANCE],
        .integrator_max_step = m->real[VR_INTEGRATOR_MAX_STEP],
        .u_limit = {m->real[VR_U1_LIMIT], m->real[VR_U2_LIMIT]},
    };
    m->q[0] = m->real[VR_PHI_START];
    q_goal[0] = m->real[VR_PHI_START]; /* unused: the planner leaves phi free */
    for (int j = 0; j < NH_JOINTS; j++) {
        m->q[j + 1] = m->real[VR_THETA1_START + j];
        q_goal[j + 1] = m->real[VR_THETA1_GOAL + j];
    }
    memcpy(request.q_start, m->q, sizeof request.q_start);
    memcpy(request.q_goal, q_goal, sizeof request.q_goal);
    for (int i = 0; i < NH_COEFFICIENTS; i++) request.b_initial[i] = m->real[VR_B1_INITIAL + i];
    nh_to_chained(&discs, m->q, request.z_start);
    nh_to_chained(&discs, q_goal, request.z_goal);
    /* A start or goal inside the clearance cannot be joined by a path that keeps it: say so
     * instead of searching. */
    const char *crowded = NULL;
    double crowded_angle = 0.0;
    for (int j = 1; j < NH_JOINTS && !crowded; j++) {
        if (sin(m->q[j]) < request.min_sin) {
            crowded = nh_variables[VR_THETA1_START + j - 1].name;
            crowded_angle = m->q[j];
        } else if (sin(q_goal[j]) < request.min_sin) {
            crowded = nh_variables[VR_THETA1_GOAL + j - 1].name;
            crowded_angle = q_goal[j];
        }
    }
    m->pure = false;
    m->pure_plan.route.count = m->pure_plan.timing.count = 0;
    if (crowded) {
        memset(&m->plan, 0, sizeof m->plan);
        m->plan.discs = discs;
        m->plan.T = request.T;
    } else {
        m->pure = nh_plan_any(&request, work, &m->plan, &m->pure_plan, log);
        /* Robust verifies several candidates and may return one verified before the last: the
         * log serves only if its integration ends where the plan's verification did. */
        if (log && log->count > 0 && !log->overflowed && m->plan.outcome.verified) {
            const LoggedStep *last = &log->steps[log->count - 1];
            log->usable = memcmp(last->x_new, m->plan.outcome.q_end, sizeof(double) * NH_STATES) == 0;
        }
    }

    const Plan *plan = &m->plan.outcome;
    for (int i = 0; i < NH_COEFFICIENTS; i++) m->real[VR_B1 + i] = plan->b[i];
    m->real[VR_B_FAMILY] = plan->coefficients > NH_COEFFICIENTS ? plan->b[NH_COEFFICIENTS] : 0.0;
    m->real[VR_PLAN_S] = plan->s;
    m->real[VR_PLAN_WHEEL_TRAVEL] = wheel_travel(m);
    m->boolean[VR_PLAN_HOMING] = m->pure;
    m->real[VR_PLAN_RESIDUAL] = plan->residual;
    m->real[VR_DOMAIN_MARGIN] = nh_margin_value(plan->margin);
    m->real[VR_PLAN_END_ERROR] = plan->end_error;
    m->real[VR_PLAN_MIN_SIN] = plan->margin.min_sin;
    m->real[VR_U1_MAX_ABS] = plan->max_abs_u[0];
    m->real[VR_U2_MAX_ABS] = plan->max_abs_u[1];
    m->real[VR_HORIZON_MIN] = nh_plan_shortest_horizon(&request, plan);
    m->integer[VR_PLAN_ITERATIONS] = plan->iterations;
    m->integer[VR_PLAN_ROOT_COUNT] = plan->root_count;
    m->integer[VR_PLAN_SEGMENTS] = m->pure ? m->pure_plan.route.count : m->plan.count;
    nh_pure_cursor_start(&m->pure_cursor, m->q);
    m->boolean[VR_PLAN_CONVERGED] = plan->converged;
    m->boolean[VR_PLAN_FEASIBLE] = plan->feasible;
    m->boolean[VR_PLAN_WITHIN_LIMITS] = nh_route_within_limits(&request, &m->plan);
    m->plan_usable = plan->converged && plan->feasible;
    m->start_time = start_time;
    m->time = start_time;
    m->stepper = (AdaptiveStepper){.tolerance = m->real[VR_INTEGRATOR_TOLERANCE],
                                   .max_step = m->real[VR_INTEGRATOR_MAX_STEP]};
    if (m->plan_usable && m->pure) {
        nh_tracker_start_pure(&m->tracker, &m->pure_plan, &request, start_time);
    } else if (m->plan_usable) {
        nh_tracker_start(&m->tracker, &m->plan, &request, start_time);
    } else {
        memset(&m->tracker, 0, sizeof m->tracker);
        m->tracker.request = request;
        m->tracker.done_time = -1.0;
    }
    update_tracker(m, true);
    TrackingSettings settings;
    tracking_settings(m, &settings);
    m->real[VR_TRACKING_TIME_BOUND] = nh_tracker_time_bound(&m->tracker, &settings, &m->pure_plan, 0.0);
    nh_model_update_outputs(m);

    const char *consequence = follows_plan(m) ? "; the plant holds still (commands are zero)"
                              : is_tracking(m) ? "; the speed references are zero" : "";
    if (m->pure && !work) {
        snprintf(message, size, "not planned: no working memory for the homing planner (out of memory)%s",
                 consequence);
        return NH_WARNING;
    }
    if (crowded) {
        snprintf(message, size, "not planned: %s = %.6g deg is within joint_clearance = %.3g deg of "
                 "0 or 180 deg, so no path can keep the clearance%s", crowded,
                 crowded_angle * 180.0 / NH_PI, m->real[VR_JOINT_CLEARANCE] * 180.0 / NH_PI, consequence);
        return NH_WARNING;
    }
    if (m->pure && !plan->converged) {
        snprintf(message, size, "no homing route found: every search brought a joint 1 .. %d within "
                 "joint_clearance = %.3g deg of 0 or 180 deg, or its route did not end on the goal (a "
                 "last joint far from its start: more than %.0f rad of wheel travel, or its replay off by "
                 "more than %.0e rad)%s", NH_JOINTS - 1, m->real[VR_JOINT_CLEARANCE] * 180.0 / NH_PI,
                 NH_HOMING_LONGEST_TRAVEL, NH_HOMING_END_ERROR, consequence);
        return NH_WARNING;
    }
    if (!plan->converged) {
        snprintf(message, size, "plan did not converge: residual %.3g after %d iterations "
                 "(tolerance %.3g)%s", plan->residual, plan->iterations, request.tolerance,
                 consequence);
        return NH_WARNING;
    }
    if (!plan->feasible) {
        if (plan->verified && plan->end_error < 0.0) {
            snprintf(message, size, "plan infeasible: integrating the plant under its commands "
                     "failed (commands too close to a singularity for integrator_tolerance = %.3g)%s",
                     request.integrator_tolerance, consequence);
        } else if (plan->verified && plan->end_error > request.end_error_limit) {
            snprintf(message, size, "plan infeasible: the plant under its commands ends %.3g rad "
                     "from the goal (end_error_limit = %.3g; a smaller newton_tolerance gets closer)%s",
                     plan->end_error, request.end_error_limit, consequence);
        } else if (nh_margin_value(plan->margin) > 0.0) {
            snprintf(message, size, "plan infeasible: the path comes within %.3g deg of a singular "
                     "joint angle (min sin %.3g; joint_clearance = %.3g deg)%s",
                     asin(fmin(1.0, plan->margin.min_sin)) * 180.0 / NH_PI, plan->margin.min_sin,
                     m->real[VR_JOINT_CLEARANCE] * 180.0 / NH_PI, consequence);
        } else {
            /* The sines are not sampled past where the path leaves the domain: show them only
             * when they were (a 0 there would read as a singular joint). */
            if (plan->margin.min_sin > 0.0) {
                snprintf(message, size, "plan infeasible: the path leaves Eq. 10's domain (margin %.3g: "
                         "min sin %.3g, min acos slack %.3g)%s", nh_margin_value(plan->margin),
                         plan->margin.min_sin, plan->margin.min_slack, consequence);
            } else {
                snprintf(message, size, "plan infeasible: the path leaves Eq. 10's domain (margin %.3g, "
                         "the acos argument of Eq. 10 off [-1, 1] by %.3g)%s", nh_margin_value(plan->margin),
                         -plan->margin.min_slack, consequence);
            }
        }
        return NH_WARNING;
    }
    if (m->pure) {
        const PureRoute *route = &m->pure_plan.route;
        int wheel = 0;
        for (int i = 0; i < route->count; i++) wheel += route->kind[i] == PURE_WHEEL;
        int wrote = snprintf(message, size, "planned: a homing route of %d pure motions (%d of the wheel, "
                             "%.4g rad of wheel travel), margin %.4g, plant end error %.3g rad", route->count,
                             wheel, m->real[VR_PLAN_WHEEL_TRAVEL], nh_margin_value(plan->margin), plan->end_error);
        if (wrote >= 0 && (size_t)wrote < size && (request.u_limit[0] > 0.0 || request.u_limit[1] > 0.0)) {
            snprintf(message + wrote, size - (size_t)wrote, ", shortest horizon within the speed limits "
                              "%.4g s", m->real[VR_HORIZON_MIN]);
        }
        return NH_OK;
    }
    char coefficients[NH_MAX_COEFFICIENTS * 24] = "";
    for (int i = 0, used = 0; i < plan->coefficients && i < NH_MAX_COEFFICIENTS; i++) {
        int wrote = snprintf(coefficients + used, sizeof coefficients - (size_t)used, "%s%.10g", i ? ", " : "", plan->b[i]);
        if (wrote < 0 || (size_t)(used + wrote) >= sizeof coefficients) break;
        used += wrote;
    }
    snprintf(message, size, "planned: b = [%s], %d iterations, residual %.3g, margin %.4g, plant end error %.3g rad",
             coefficients, plan->iterations, plan->residual, nh_margin_value(plan->margin), plan->end_error);
    return NH_OK;
}

/* One Euler step of the plant: for slivers of a step, whose error (their duration squared times
 * the commands' rate of change) is far below any tolerance. */
static void euler(ModelData *m, double from, double duration) {
    double dq[NH_STATES];
    plant_derivative(m, from, m->q, dq);
    for (int i = 0; i < NH_STATES; i++) m->q[i] += duration * dq[i];
}

/* The speed-input modes hold u1, u2 over a step: the plant's flow is a Taylor series there
 * (flow.h), exact to the tolerance in one step where the adaptive integrator takes two or three. */
static ModelStatus flow(ModelData *m, double duration, char *message, size_t size) {
    double u1 = m->real[VR_U1_EXTERNAL], u2 = m->real[VR_U2_EXTERNAL];
    Discs discs = parameter_discs(m);
    int status = nh_plant_flow(&discs, u1, u2, duration, m->stepper.tolerance, m->stepper.max_step,
                               NH_MAX_STEP_ATTEMPTS, m->q);
    if (status == 0) return NH_OK;
    if (status == -2) {
        snprintf(message, size, "the plant's flow from t = %.17g over %.17g s needs more than %ld steps of "
                 "integrator_max_step = %.3g s (all attempts used)", m->time, duration, NH_MAX_STEP_ATTEMPTS,
                 m->stepper.max_step);
    } else {
        snprintf(message, size, "the plant's flow could not advance from t = %.17g under u1_external = %.17g, "
                 "u2_external = %.17g (not finite)", m->time, u1, u2);
    }
    return NH_ERROR;
}

static ModelStatus integrate(ModelData *m, double from, double duration, char *message, size_t size) {
    if (!follows_plan(m)) return flow(m, duration, message, size);
    /* A clock summed over many steps lands a few ulps beside a route joint, and the commands
     * jump there (a via configuration): what is left of a step that close to its end is a
     * sliver, not a task for the adaptive integrator, which can collapse on it. */
    double sliver = NH_JOINT_SNAP * fmax(1.0, fabs(from));
    /* A homing route's commands are continuous at its joints (the profile starts and ends at
     * rest): only a clock's rounding is a sliver there, and its motions can be shorter than the
     * polynomial routes' snap at a large start time (0.01 s at 1e7 s). */
    if (m->pure) sliver = NH_PURE_SNAP * fmax(1.0, fabs(from));
    if (duration < sliver) {
        euler(m, from, duration);
        return NH_OK;
    }
    SegmentPlant plant = {m, segment_from(m, from)};
    int status = plant.segment >= 0
                     ? nh_dopri_advance(&m->stepper, segment_plant_derivative, NULL, &plant, NH_STATES, from, duration,
                                        m->q)
                     : nh_dopri_advance(&m->stepper, plant_derivative, NULL, m, NH_STATES, from, duration, m->q);
    if (status == 0) return NH_OK;
    double left = from + duration - m->stepper.reached;
    if (left >= 0.0 && left < sliver) {
        euler(m, m->stepper.reached, left);
        m->stepper.reached = from + duration;
        return NH_OK;
    }
    snprintf(message, size, "the integrator could not advance past t = %.17g (step size collapsed or "
             "%ld attempts used: integrator_tolerance = %.3g is too tight for the motion there, commands "
             "near a singularity, or not finite)", m->stepper.reached, NH_MAX_STEP_ATTEMPTS,
             m->stepper.tolerance);
    return NH_ERROR;
}

/* The end of the route segment that the plant is in at t (strictly after t): the plan's steps
 * end on every joint and on the horizon. */
static double segment_end(const ModelData *m, double t) {
    double end = m->start_time + m->plan.T;
    if (m->pure) {
        const PureTiming *timing = &m->pure_plan.timing;
        int next = pure_motion_from(m, t) + 1;
        if (next < timing->count && m->start_time + timing->offset[next] > t) {
            end = fmin(end, m->start_time + timing->offset[next]);
        }
        return end;
    }
    for (int i = 1; i < m->plan.count; i++) {
        double joint = m->start_time + m->plan.offset[i];
        if (joint > t && joint < end) end = joint;
    }
    return end;
}

/* The logged step that starts exactly where the plant stands ahead (from, m->ahead, the
 * stepper's proposal, the first-same-as-last derivative) and ends its call at `call_end`, as
 * nh_dopri_step would take it; NULL if there is none. */
static const LoggedStep *logged_step(const ModelData *m, const StepLog *log, double from, double call_end) {
    if (!log || !log->usable || log->count < 1 || m->start_time != 0.0) return NULL;
    int low = 0, high = log->count - 1; /* the steps' starts increase */
    while (low < high) {
        int middle = low + (high - low) / 2;
        if (log->steps[middle].t0 < from) low = middle + 1;
        else high = middle;
    }
    const LoggedStep *step = &log->steps[low];
    size_t bytes = sizeof(double) * NH_STATES;
    int fresh = !m->dense.has_end_derivative;
    if (step->t0 != from || step->end != call_end || step->first != fresh ||
        step->proposal_in != m->stepper.next_step || memcmp(step->x, m->ahead, bytes) != 0) {
        return NULL;
    }
    if (!fresh && memcmp(step->k[0], m->dense.end_derivative, bytes) != 0) return NULL;
    return step;
}

/* Planned mode: step the plant on its own steps until they pass `end`, then sample it there.
 * The steps the plan's verification logged are replayed, not taken again. */
static ModelStatus run_ahead_to(ModelData *m, const StepLog *log, double end, char *message, size_t size) {
    if (!m->running_ahead) {
        m->running_ahead = true;
        memset(&m->dense, 0, sizeof m->dense);
        m->dense.t0 = m->dense.t1 = m->time;
        memcpy(m->ahead, m->q, sizeof m->ahead);
    }
    double horizon = m->start_time + m->plan.T;
    if (m->dense.t1 == m->time && m->time == m->start_time && end >= horizon && m->plan.outcome.verified) {
        /* One step over the whole plan (a summary-only run): the verification took exactly the
         * steps this would take and kept where they end, so the plant is there already. */
        memcpy(m->ahead, m->plan.outcome.q_end, sizeof m->ahead);
        m->dense.t0 = m->dense.t1 = horizon;
    }
    long attempts_before = m->stepper.steps + m->stepper.rejected;
    while (m->dense.t1 < end && m->dense.t1 < horizon) {
        double from = m->dense.t1;
        int fresh = !m->dense.has_end_derivative; /* at the start or on a joint */
        m->stepper.max_attempts = NH_MAX_STEP_ATTEMPTS - (m->stepper.steps + m->stepper.rejected - attempts_before);
        SegmentPlant plant = {m, segment_from(m, from)};
        double call_end = segment_end(m, from);
        const LoggedStep *logged = logged_step(m, log, from, call_end);
        if (logged) {
            nh_dopri_replay(logged, &m->stepper, segment_plant_derivative, &plant, NH_STATES, from, end, m->ahead,
                            &m->dense);
            continue;
        }
        /* max_attempts 0 would mean no limit of this call's own: the budget is spent. */
        if (m->stepper.max_attempts <= 0 ||
            nh_dopri_step(&m->stepper, segment_plant_derivative, &plant, NH_STATES, from, call_end, fresh,
                          end, m->ahead, &m->dense) != 0) {
            m->stepper.max_attempts = 0;
            snprintf(message, size, "the integrator could not advance past t = %.17g (step size collapsed or "
                     "%ld attempts used: integrator_tolerance = %.3g is too tight for the motion there)", from,
                     NH_MAX_STEP_ATTEMPTS, m->stepper.tolerance);
            return NH_ERROR;
        }
    }
    m->stepper.max_attempts = 0;
    /* A master's summed clock lands a few ulps beside the joint it means: the joint it is. */
    double joint = segment_end(m, m->dense.t0);
    if (fabs(end - joint) <= NH_JOINT_SNAP * fmax(1.0, fabs(joint)) && m->dense.t1 == joint) end = joint;
    /* Past the horizon the commands are zero: the plant holds the state it reached there. */
    if (end >= m->dense.t1) {
        memcpy(m->q, m->ahead, sizeof m->q);
    } else if (m->dense.has_interpolant) {
        nh_dense_evaluate(&m->dense, fmax(end, m->dense.t0), m->q);
    } else { /* nh_dopri_step extends every step a sample falls inside: not reached */
        snprintf(message, size, "no interpolant for t = %.17g inside the step [%.17g, %.17g]", end, m->dense.t0,
                 m->dense.t1);
        return NH_ERROR;
    }
    return NH_OK;
}

ModelStatus nh_model_step(ModelData *m, StepLog *log, double h, char *message, size_t size) {
    if (!(h > 0.0) || !isfinite(h)) {
        snprintf(message, size, "invalid communication step size %.17g (expected > 0)", h);
        return NH_ERROR;
    }
    if (h / m->real[VR_INTEGRATOR_MAX_STEP] > NH_MAX_SUBSTEPS_PER_CALL) {
        snprintf(message, size, "communication step %.17g s needs more than %.0f internal steps "
                 "of integrator_max_step = %.17g s", h, NH_MAX_SUBSTEPS_PER_CALL,
                 m->real[VR_INTEGRATOR_MAX_STEP]);
        return NH_ERROR;
    }
    double t = m->time, end = m->time + h;
    ModelStatus status = NH_OK;
    if (m->integer[VR_INPUT_MODE] == INPUT_MODE_PLANNED && m->plan_usable && m->pure) {
        /* The plant under a homing route's commands is its motions' exact flows, as verified
         * (pure_plan.h): sampled at the step's end, whatever the communication grid. */
        const PurePlan *pure = &m->pure_plan;
        if (!nh_pure_configuration(&m->plan.discs, &pure->route, &pure->timing, end - m->start_time, &m->pure_cursor,
                                   m->q)) {
            snprintf(message, size, "the plant's flow along the homing route failed before t = %.17g", end);
            return NH_ERROR;
        }
        t = end;
    } else if (m->integer[VR_INPUT_MODE] == INPUT_MODE_PLANNED && m->plan_usable) {
        status = run_ahead_to(m, log, end, message, size);
        t = end;
    }
    /* The planned commands kink where two segments of the route join and stop at the horizon:
     * no integrator step straddles either, as in the plan's verification. */
    while (status == NH_OK && t < end) {
        double next = end;
        if (follows_plan(m) && m->plan_usable) {
            double joint = segment_end(m, t); /* the horizon once t is past every joint */
            if (joint > t && joint < next) next = joint;
        }
        status = integrate(m, t, next - t, message, size);
        t = next;
    }
    if (status != NH_OK) return status;
    m->time = end;
    m->last_step = h;
    update_tracker(m, false);
    nh_model_update_cheap_outputs(m); /* the rest when read */
    for (int i = 0; i < NH_STATES; i++) {
        if (!isfinite(m->q[i])) {
            snprintf(message, size, "plant state became non-finite at t = %.17g (inputs "
                     "u1_external = %.17g, u2_external = %.17g)", m->time, m->real[VR_U1_EXTERNAL],
                     m->real[VR_U2_EXTERNAL]);
            return NH_ERROR;
        }
    }
    return NH_OK;
}
