/* The shared FMI core: see fmi_core.h. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_core.h"

#define MESSAGE_SIZE 512

#define I CORE_INSTANTIATED
#define INIT CORE_INITIALIZATION
#define STEP CORE_STEP_MODE
#define EVENT CORE_EVENT_MODE
#define CT CORE_CONTINUOUS_TIME_MODE
#define TERM CORE_TERMINATED
#define ERR CORE_ERROR_STATE
#define ANY CORE_ANY_STATE

/* The states in which each operation is allowed, per FMI version: the standards' state tables
 * (FMI 2.0 section 4.2.4 and 3.2.3; FMI 3.0 section 3.2 and 4.2). FMI 3 lets importers read
 * values already while instantiated (start values and parameters); FMI 2 does not. */
static const struct {
    int fmi2;
    int fmi3;
} ALLOWED[OP_COUNT] = {
    [OP_SET_DEBUG_LOGGING] = {ANY, ANY},
    [OP_SETUP_EXPERIMENT] = {I, I}, /* FMI 3: within EnterInitializationMode */
    [OP_ENTER_INITIALIZATION] = {I, I},
    [OP_EXIT_INITIALIZATION] = {INIT, INIT},
    [OP_TERMINATE] = {STEP | EVENT | CT, STEP | EVENT | CT},
    [OP_RESET] = {ANY, ANY},
    [OP_GET] = {INIT | STEP | EVENT | CT | TERM | ERR, I | INIT | STEP | EVENT | CT | TERM | ERR},
    [OP_SET] = {I | INIT | STEP | EVENT | CT, I | INIT | STEP | EVENT | CT},
    [OP_DO_STEP] = {STEP, STEP},
    [OP_GET_STATUS] = {INIT | STEP | EVENT | CT | TERM | ERR, 0},
    [OP_FMU_STATE] = {ANY, ANY},
    [OP_ENTER_EVENT_MODE] = {EVENT | CT, CT},
    [OP_UPDATE_DISCRETE_STATES] = {EVENT, EVENT},
    [OP_ENTER_CONTINUOUS_TIME_MODE] = {EVENT, EVENT},
    [OP_COMPLETED_INTEGRATOR_STEP] = {CT, CT},
    [OP_SET_TIME] = {I | EVENT | CT, EVENT | CT},
    [OP_SET_CONTINUOUS_STATES] = {EVENT | CT, CT},
    [OP_GET_CONTINUOUS_STATES] = {INIT | STEP | EVENT | CT | TERM | ERR, INIT | EVENT | CT | TERM | ERR},
    [OP_GET_NOMINALS] = {ANY, INIT | EVENT | CT | TERM | ERR},
    [OP_COUNTS] = {ANY, ANY},
    [OP_UNSUPPORTED] = {ANY, ANY},
};

#undef I

static const char *state_name(const CoreInstance *instance) {
    switch (instance->state) {
    case CORE_INSTANTIATED: return "instantiated";
    case CORE_INITIALIZATION: return "initialization mode";
    case CORE_STEP_MODE: return instance->fmi_version == 2 ? "step complete" : "step mode";
    case CORE_EVENT_MODE: return "event mode";
    case CORE_CONTINUOUS_TIME_MODE: return "continuous-time mode";
    case CORE_TERMINATED: return "terminated";
    default: return "error";
    }
}

/* ---- logging ------------------------------------------------------------------------------- */

static void emit(const CoreInstance *instance, CoreStatus status, const char *category, const char *format,
                 va_list args) {
    if (!instance->forward) return;
    if (status == CORE_OK && !instance->logging_on) return;
    char message[MESSAGE_SIZE];
    vsnprintf(message, sizeof message, format, args);
    if (instance->fmi_version == 2) {
        /* FMI 2 importers differ in whether they format the message again (fmpy does not): keep
         * it free of conversion characters so it reads the same in both. */
        for (char *c = message; *c; c++) {
            if (*c == '%') *c = '#';
        }
    }
    instance->forward(instance, status, category, message);
}

void core_log(const CoreInstance *instance, CoreStatus status, const char *category, const char *format, ...) {
    va_list args;
    va_start(args, format);
    emit(instance, status, category, format, args);
    va_end(args);
}

static CoreStatus fail(CoreInstance *instance, const char *format, ...) __attribute__((format(printf, 2, 3)));

static CoreStatus fail(CoreInstance *instance, const char *format, ...) {
    va_list args;
    va_start(args, format);
    emit(instance, CORE_ERROR, "logStatusError", format, args);
    va_end(args);
    instance->state = CORE_ERROR_STATE;
    return CORE_ERROR;
}

/* The call-sequence check every entry point starts with. */
static bool allowed(CoreInstance *instance, CoreOperation operation, const char *function) {
    if (!instance) return false;
    int allowed = instance->fmi_version == 2 ? ALLOWED[operation].fmi2 : ALLOWED[operation].fmi3;
    if (instance->state & allowed) return true;
    core_log(instance, CORE_ERROR, "logStatusError", "%s: not allowed in state '%s'", function,
             state_name(instance));
    return false;
}

static bool null_argument(CoreInstance *instance, const char *function, const void *pointer, const char *argument) {
    if (pointer) return false;
    fail(instance, "%s: argument %s is NULL", function, argument);
    return true;
}

/* Every exported operation starts here: a NULL instance or a call out of sequence ends it. */
#define BEGIN(operation)                                 \
    do {                                                 \
        if (!allowed(instance, operation, function)) return CORE_ERROR; \
    } while (0)

static bool is_model_exchange(CoreInstance *instance, const char *function) {
    if (instance->interface == CORE_MODEL_EXCHANGE) return true;
    fail(instance, "%s: instantiated for Co-Simulation, not Model Exchange", function);
    return false;
}

bool core_outputs_missing(CoreInstance *instance, const char *function, CoreOperation operation, size_t count,
                          const void *const pointers[], const char *const names[]) {
    if (!allowed(instance, operation, function)) return true;
    for (size_t i = 0; i < count; i++) {
        if (null_argument(instance, function, pointers[i], names[i])) return true;
    }
    return false;
}

/* ---- instances ----------------------------------------------------------------------------- */

/* Steps of a plan's verifying integration kept for stepping (about 2 kB each). */
#define NH_LOG_CAPACITY 1024

CoreInstance *core_instantiate(const char *function, int fmi_version, CoreInterface interface,
                               const char *name, const char *token, bool logging_on,
                               CoreForward forward, void *environment, void (*callback)(void)) {
    CoreInstance probe = {.fmi_version = fmi_version, .forward = forward, .environment = environment,
                          .callback = callback, .name = (char *)(name ? name : "?")};
    if (!name || !*name) {
        core_log(&probe, CORE_ERROR, "logStatusError", "%s: instanceName is empty", function);
        return NULL;
    }
    if (!token || strcmp(token, NH_GUID) != 0) {
        core_log(&probe, CORE_ERROR, "logStatusError", "%s: %s %s does not match this binary's %s", function,
                 fmi_version == 2 ? "GUID" : "instantiationToken", token ? token : "(NULL)", NH_GUID);
        return NULL;
    }
    CoreInstance *instance = calloc(1, sizeof *instance);
    char *copy = malloc(strlen(name) + 1);
    if (!instance || !copy) {
        free(instance);
        free(copy);
        core_log(&probe, CORE_ERROR, "logStatusError", "%s: out of memory", function);
        return NULL;
    }
    strcpy(copy, name);
    *instance = probe;
    instance->name = copy;
    /* Without room for the log the instance works as well, integrating twice. A plan's
     * verification takes a median 32 steps and at most 483 on 600 seeded plans (robust's
     * candidates included): longer ones integrate again. */
    instance->log.steps = calloc(NH_LOG_CAPACITY, sizeof(LoggedStep));
    instance->log.capacity = instance->log.steps ? NH_LOG_CAPACITY : 0;
    /* The homing planner's working space (about 150 kB, touched only by homing routes). Without
     * it the instance plans polynomial routes alone. */
    instance->homing = calloc(1, sizeof *instance->homing);
    instance->interface = interface;
    instance->logging_on = logging_on;
    instance->state = CORE_INSTANTIATED;
    nh_model_reset(&instance->model);
    return instance;
}

CoreStatus core_set_debug_logging(CoreInstance *instance, const char *function, bool on, size_t count,
                                  const char *const categories[]) {
    BEGIN(OP_SET_DEBUG_LOGGING);
    if (count > 0 && null_argument(instance, function, categories, "categories")) return CORE_ERROR;
    for (size_t i = 0; i < count; i++) {
        const char *name = categories[i];
        if (!name || (strcmp(name, "logStatusError") && strcmp(name, "logStatusWarning") &&
                      strcmp(name, "logPlanner"))) {
            return fail(instance, "%s: unknown log category '%s'", function, name ? name : "(NULL)");
        }
    }
    instance->logging_on = on;
    return CORE_OK;
}

/* ---- initialization, termination ----------------------------------------------------------- */

CoreStatus core_setup_experiment(CoreInstance *instance, const char *function, double start_time,
                                 bool stop_time_defined, double stop_time) {
    BEGIN(OP_SETUP_EXPERIMENT);
    if (!isfinite(start_time)) return fail(instance, "%s: startTime = %g is not finite", function, start_time);
    if (stop_time_defined && !(stop_time >= start_time)) {
        return fail(instance, "%s: stopTime = %.17g is before startTime = %.17g", function, stop_time,
                         start_time);
    }
    instance->start_time = start_time;
    instance->model.time = start_time;
    instance->stop_time_defined = stop_time_defined;
    instance->stop_time = stop_time;
    return CORE_OK;
}

CoreStatus core_enter_initialization(CoreInstance *instance, const char *function) {
    BEGIN(OP_ENTER_INITIALIZATION);
    instance->state = CORE_INITIALIZATION;
    return CORE_OK;
}

CoreStatus core_exit_initialization(CoreInstance *instance, const char *function) {
    BEGIN(OP_EXIT_INITIALIZATION);
    char message[MESSAGE_SIZE];
    ModelStatus status = nh_model_initialize(&instance->model, &instance->log, instance->homing, instance->start_time, message, sizeof message);
    if (status == NH_ERROR) return fail(instance, "%s: %s", function, message);
    instance->state = instance->interface == CORE_CO_SIMULATION ? CORE_STEP_MODE : CORE_EVENT_MODE;
    instance->outputs_stale = false;
    /* A plan that failed is a result (plan_feasible, plan_converged say so; the plant holds
     * still), not a failed call: importers that stop on a warning status still run the case. */
    if (status == NH_WARNING) core_log(instance, CORE_WARNING, "logStatusWarning", "%s", message);
    else core_log(instance, CORE_OK, "logPlanner", "%s", message);
    return CORE_OK;
}

CoreStatus core_terminate(CoreInstance *instance, const char *function) {
    BEGIN(OP_TERMINATE);
    instance->state = CORE_TERMINATED;
    return CORE_OK;
}

CoreStatus core_reset(CoreInstance *instance, const char *function) {
    BEGIN(OP_RESET);
    nh_model_reset(&instance->model);
    instance->log.usable = 0;
    instance->state = CORE_INSTANTIATED;
    instance->start_time = 0.0;
    instance->stop_time_defined = false;
    instance->stop_time = 0.0;
    instance->outputs_stale = false;
    return CORE_OK;
}

/* ---- values -------------------------------------------------------------------------------- */

/* The type a value is read or written as. FMI 2 reads enumerations as Integer, FMI 3 as Int64. */
typedef enum { KIND_REAL, KIND_INT32, KIND_INT64, KIND_BOOLEAN } CoreKind;

static const char *const KIND_NAMES[2][4] = {
    {"Real", "Integer", "Integer", "Boolean"},
    {"Float64", "Int32", "Int64 (Enumeration)", "Boolean"},
};

static CoreKind kind_of(const CoreInstance *instance, const VariableInfo *info) {
    if (info->type == NH_REAL) return KIND_REAL;
    if (info->type == NH_BOOLEAN) return KIND_BOOLEAN;
    return info->enumeration && instance->fmi_version == 3 ? KIND_INT64 : KIND_INT32;
}

static const char *kind_name(const CoreInstance *instance, CoreKind kind) {
    return KIND_NAMES[instance->fmi_version == 2 ? 0 : 1][kind];
}

static bool is_time(const CoreInstance *instance, unsigned vr) {
    return instance->fmi_version == 3 && vr == CORE_TIME_VR;
}

static bool bad_access(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                       const void *values, size_t nvalues, CoreKind kind, bool reading) {
    if (nvr == 0) return false;
    if (null_argument(instance, function, vr, "vr") || null_argument(instance, function, values, "value")) return true;
    if (nvalues != nvr) {
        fail(instance, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)", function,
                  nvalues, nvr);
        return true;
    }
    if (reading && kind == KIND_REAL) { /* every sample: known Reals pass at a few instructions each */
        size_t known = 0;
        while (known < nvr && vr[known] < VR_COUNT && nh_variables[vr[known]].type == NH_REAL) known++;
        if (known == nvr) return false; /* else the loop below says what is wrong (or passes time) */
    }
    for (size_t i = 0; i < nvr; i++) {
        if (is_time(instance, vr[i]) && kind == KIND_REAL) {
            if (reading) continue;
            fail(instance, "%s: value reference 0 is the independent variable 'time', which cannot be set",
                      function);
            return true;
        }
        if (vr[i] >= VR_COUNT || nh_variables[vr[i]].type == NH_NONE) {
            fail(instance, "%s: unknown value reference %u", function, vr[i]);
            return true;
        }
        const VariableInfo *info = &nh_variables[vr[i]];
        if (kind_of(instance, info) != kind) {
            fail(instance, "%s: value reference %u is %s '%s', not %s", function, vr[i],
                      kind_name(instance, kind_of(instance, info)), info->name, kind_name(instance, kind));
            return true;
        }
        if (reading) continue;
        if (info->causality == NH_OUTPUT || info->causality == NH_LOCAL) {
            fail(instance, "%s: '%s' is an %s and cannot be set", function, info->name,
                      info->causality == NH_OUTPUT ? "output" : "internal variable");
            return true;
        }
        if (info->causality == NH_PARAMETER && !(instance->state & (CORE_INSTANTIATED | CORE_INITIALIZATION))) {
            fail(instance, "%s: parameter '%s' is fixed after initialization (call fmi%dReset first)",
                      function, info->name, instance->fmi_version);
            return true;
        }
    }
    return false;
}

/* Outputs follow inputs, time and states lazily: Model Exchange solvers set those far more often
 * than they read outputs. Before initialization there is nothing to compute yet. */
static void refresh(CoreInstance *instance, const unsigned vr[], size_t nvr) {
    if (instance->state & (CORE_INSTANTIATED | CORE_INITIALIZATION)) {
        instance->outputs_stale = false;
        return;
    }
    if (instance->outputs_stale) nh_model_update_outputs(&instance->model);
    else nh_model_refresh_outputs(&instance->model, vr, nvr); /* after a step: what is read */
    instance->outputs_stale = false;
}

/* Reading and writing share the checks: BEGIN, arguments, references and kinds (checked before
 * anything is computed for the references read). */
#define ACCESS(operation, kind, reading)                                                   \
    BEGIN(operation);                                                                      \
    if (bad_access(instance, function, vr, nvr, values, nvalues, kind, reading)) return CORE_ERROR; \
    if (reading) refresh(instance, vr, nvr)

CoreStatus core_get_reals(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                          double values[], size_t nvalues) {
    ACCESS(OP_GET, KIND_REAL, true);
    for (size_t i = 0; i < nvr; i++) values[i] = is_time(instance, vr[i]) ? instance->model.time : instance->model.real[vr[i]];
    return CORE_OK;
}

CoreStatus core_get_int32s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           int32_t values[], size_t nvalues) {
    ACCESS(OP_GET, KIND_INT32, true);
    for (size_t i = 0; i < nvr; i++) values[i] = instance->model.integer[vr[i]];
    return CORE_OK;
}

CoreStatus core_get_int64s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           int64_t values[], size_t nvalues) {
    ACCESS(OP_GET, KIND_INT64, true);
    for (size_t i = 0; i < nvr; i++) values[i] = instance->model.integer[vr[i]];
    return CORE_OK;
}

CoreStatus core_get_booleans(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                             void *values, size_t nvalues, size_t value_size) {
    ACCESS(OP_GET, KIND_BOOLEAN, true);
    for (size_t i = 0; i < nvr; i++) {
        bool value = instance->model.boolean[vr[i]];
        if (value_size == sizeof(int)) ((int *)values)[i] = value ? 1 : 0;
        else ((bool *)values)[i] = value;
    }
    return CORE_OK;
}

CoreStatus core_set_reals(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                          const double values[], size_t nvalues) {
    ACCESS(OP_SET, KIND_REAL, false);
    char message[MESSAGE_SIZE];
    for (size_t i = 0; i < nvr; i++) {
        if (nh_model_check_real(vr[i], values[i], message, sizeof message) != NH_OK) {
            return fail(instance, "%s: %s", function, message);
        }
        instance->model.real[vr[i]] = values[i];
    }
    instance->outputs_stale = true;
    return CORE_OK;
}

static CoreStatus set_integer(CoreInstance *instance, const char *function, unsigned vr, int64_t value) {
    if (value < INT32_MIN || value > INT32_MAX) {
        return fail(instance, "%s: %s = %lld is out of range (expected a 32-bit integer)", function,
                    nh_variables[vr].name, (long long)value);
    }
    char message[MESSAGE_SIZE];
    if (nh_model_check_integer(vr, (int)value, message, sizeof message) != NH_OK) {
        return fail(instance, "%s: %s", function, message);
    }
    instance->model.integer[vr] = (int)value;
    instance->outputs_stale = true;
    return CORE_OK;
}

/* Int32 or Int64 values, whichever array is given, each checked and stored. */
static CoreStatus set_integers(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                               const int32_t *values32, const int64_t *values64) {
    for (size_t i = 0; i < nvr; i++) {
        int64_t value = values64 ? values64[i] : values32[i];
        if (set_integer(instance, function, vr[i], value) != CORE_OK) return CORE_ERROR;
    }
    return CORE_OK;
}

CoreStatus core_set_int32s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           const int32_t values[], size_t nvalues) {
    ACCESS(OP_SET, KIND_INT32, false);
    return set_integers(instance, function, vr, nvr, values, NULL);
}

CoreStatus core_set_int64s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           const int64_t values[], size_t nvalues) {
    ACCESS(OP_SET, KIND_INT64, false);
    return set_integers(instance, function, vr, nvr, NULL, values);
}

CoreStatus core_set_booleans(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                             const void *values, size_t nvalues, size_t value_size) {
    (void)value_size; /* every Boolean is an output: bad_access has refused any reference */
    ACCESS(OP_SET, KIND_BOOLEAN, false);
    return CORE_OK;
}

CoreStatus core_no_variables(CoreInstance *instance, const char *function, CoreOperation operation,
                             const unsigned vr[], size_t nvr) {
    BEGIN(operation);
    if (nvr == 0) return CORE_OK;
    if (null_argument(instance, function, vr, "vr")) return CORE_ERROR;
    return fail(instance, "%s: unknown value reference %u (this FMU has no variables of this type)", function,
                vr[0]);
}

/* ---- Co-Simulation ------------------------------------------------------------------------- */

CoreStatus core_do_step(CoreInstance *instance, const char *function, double current, double step) {
    BEGIN(OP_DO_STEP);
    ModelData *model = &instance->model;
    /* The master's clock may differ from the FMU's by the rounding of its own sums. */
    double slack = 1e-9 * fmax(1.0, fabs(model->time));
    if (!isfinite(current) || fabs(current - model->time) > slack) {
        return fail(instance, "%s: currentCommunicationPoint = %.17g but the FMU is at t = %.17g", function,
                         current, model->time);
    }
    if (!(step > 0.0) || !isfinite(step)) {
        return fail(instance, "%s: communicationStepSize = %.17g (expected a finite number > 0)", function,
                         step);
    }
    double end = current + step;
    if (instance->stop_time_defined && end > instance->stop_time + slack) {
        return fail(instance, "%s: step to t = %.17g goes past stopTime = %.17g", function, end,
                         instance->stop_time);
    }
    model->time = current;
    char message[MESSAGE_SIZE];
    if (nh_model_step(model, &instance->log, step, message, sizeof message) != NH_OK) {
        return fail(instance, "%s: %s", function, message);
    }
    instance->outputs_stale = false;
    return CORE_OK;
}

double core_time(const CoreInstance *instance) { return instance->model.time; }

bool core_step_failed(const CoreInstance *instance) { return instance->state == CORE_ERROR_STATE; }

/* ---- Model Exchange ------------------------------------------------------------------------ */

CoreStatus core_enter_event_mode(CoreInstance *instance, const char *function) {
    BEGIN(OP_ENTER_EVENT_MODE);
    if (!is_model_exchange(instance, function)) return CORE_ERROR;
    instance->state = CORE_EVENT_MODE;
    return CORE_OK;
}

CoreStatus core_update_discrete_states(CoreInstance *instance, const char *function, bool *defined, double *time) {
    BEGIN(OP_UPDATE_DISCRETE_STATES);
    if (!is_model_exchange(instance, function)) return CORE_ERROR;
    if (null_argument(instance, function, defined, "nextEventTimeDefined") ||
        null_argument(instance, function, time, "nextEventTime")) {
        return CORE_ERROR;
    }
    /* The planned commands stop at the horizon: a time event, so the solver does not step over it. */
    *defined = nh_model_next_event(&instance->model, time);
    if (!*defined) *time = 0.0;
    return CORE_OK;
}

CoreStatus core_enter_continuous_time_mode(CoreInstance *instance, const char *function) {
    BEGIN(OP_ENTER_CONTINUOUS_TIME_MODE);
    if (!is_model_exchange(instance, function)) return CORE_ERROR;
    instance->state = CORE_CONTINUOUS_TIME_MODE;
    return CORE_OK;
}

CoreStatus core_completed_integrator_step(CoreInstance *instance, const char *function, void *enter_event_mode,
                                          void *terminate_simulation, size_t value_size) {
    BEGIN(OP_COMPLETED_INTEGRATOR_STEP);
    if (!is_model_exchange(instance, function) ||
        null_argument(instance, function, enter_event_mode, "enterEventMode") ||
        null_argument(instance, function, terminate_simulation, "terminateSimulation")) {
        return CORE_ERROR;
    }
    memset(enter_event_mode, 0, value_size); /* false, as int (FMI 2) or bool (FMI 3) */
    memset(terminate_simulation, 0, value_size);
    return CORE_OK;
}

CoreStatus core_set_time(CoreInstance *instance, const char *function, double time) {
    BEGIN(OP_SET_TIME);
    if (!is_model_exchange(instance, function)) return CORE_ERROR;
    if (!isfinite(time)) return fail(instance, "%s: time = %g is not finite", function, time);
    instance->model.time = time;
    instance->outputs_stale = true;
    return CORE_OK;
}

static bool bad_state_vector(CoreInstance *instance, const char *function, const void *x, size_t nx,
                             const char *argument) {
    if (!is_model_exchange(instance, function)) return true;
    if (nx != NH_STATES) {
        fail(instance, "%s: nx = %zu (this FMU has %d continuous states: phi, theta1..theta%d)", function, nx,
                  NH_STATES, NH_JOINTS);
        return true;
    }
    return null_argument(instance, function, x, argument);
}

CoreStatus core_set_states(CoreInstance *instance, const char *function, const double x[], size_t nx) {
    BEGIN(OP_SET_CONTINUOUS_STATES);
    if (bad_state_vector(instance, function, x, nx, "x")) return CORE_ERROR;
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) return fail(instance, "%s: x[%zu] = %g is not finite", function, i, x[i]);
    }
    memcpy(instance->model.q, x, sizeof(double) * NH_STATES);
    instance->outputs_stale = true;
    return CORE_OK;
}

CoreStatus core_get_states(CoreInstance *instance, const char *function, double x[], size_t nx) {
    BEGIN(OP_GET_CONTINUOUS_STATES);
    if (bad_state_vector(instance, function, x, nx, "x")) return CORE_ERROR;
    memcpy(x, instance->model.q, sizeof(double) * NH_STATES);
    return CORE_OK;
}

CoreStatus core_get_derivatives(CoreInstance *instance, const char *function, double dx[], size_t nx) {
    BEGIN(OP_GET_CONTINUOUS_STATES);
    if (bad_state_vector(instance, function, dx, nx, "derivatives")) return CORE_ERROR;
    nh_model_derivatives(&instance->model, dx);
    return CORE_OK;
}

CoreStatus core_get_nominals(CoreInstance *instance, const char *function, double nominals[], size_t nx) {
    BEGIN(OP_GET_NOMINALS);
    if (bad_state_vector(instance, function, nominals, nx, "nominals")) return CORE_ERROR;
    for (size_t i = 0; i < nx; i++) nominals[i] = 1.0; /* angles of order one radian */
    return CORE_OK;
}

CoreStatus core_get_event_indicators(CoreInstance *instance, const char *function, size_t ni) {
    BEGIN(OP_GET_CONTINUOUS_STATES);
    if (!is_model_exchange(instance, function)) return CORE_ERROR;
    if (ni != 0) return fail(instance, "%s: ni = %zu (this FMU has no event indicators)", function, ni);
    return CORE_OK;
}

CoreStatus core_counts(CoreInstance *instance, const char *function, size_t *count, size_t value) {
    BEGIN(OP_COUNTS);
    if (null_argument(instance, function, count, "count")) return CORE_ERROR;
    *count = value;
    return CORE_OK;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

#define STATE_MAGIC 0x4e485354u /* "NHST" */
#define NODE_GUARD 0x4e48534e4f444521ull

typedef struct {
    uint32_t magic;
    uint32_t size;
    char token[64];
    int fmi_version;
    CoreInterface interface;
    CoreState state;
    bool stop_time_defined;
    double start_time;
    double stop_time;
    ModelData model;
} SavedState;

/* What an importer holds as an FMU state. The guard comes first: an importer that passes the
 * state where its address belongs makes the FMU read the guard, which is never a node's address,
 * instead of another node's. */
struct CoreSavedNode {
    uint64_t guard;
    CoreSavedNode *next;
    SavedState saved;
};

/* A restored state machine must be in exactly one of the states the core defines. */
static bool one_known_state(int state) {
    return state > 0 && (state & CORE_ANY_STATE) == state && (state & (state - 1)) == 0;
}

static bool valid_saved(const CoreInstance *instance, const SavedState *saved) {
    return saved->magic == STATE_MAGIC && saved->size == sizeof *saved &&
           strncmp(saved->token, NH_GUID, sizeof saved->token) == 0 && saved->fmi_version == instance->fmi_version &&
           (saved->interface == CORE_CO_SIMULATION || saved->interface == CORE_MODEL_EXCHANGE) &&
           one_known_state(saved->state) && nh_bool_bytes_valid(&saved->stop_time_defined) &&
           nh_model_consistent(&saved->model);
}

/* The node behind a pointer, if this instance handed it out: pointers are compared, never followed. */
static CoreSavedNode *find_node(const CoreInstance *instance, const void *state) {
    for (CoreSavedNode *node = instance->saved; node; node = node->next) {
        if ((const void *)node == state) return node;
    }
    return NULL;
}

static CoreSavedNode *new_node(CoreInstance *instance) {
    CoreSavedNode *node = calloc(1, sizeof *node);
    if (!node) return NULL;
    node->guard = NODE_GUARD;
    node->next = instance->saved;
    instance->saved = node;
    return node;
}

static CoreSavedNode *reused_or_new(CoreInstance *instance, const char *function, void *state) {
    if (!state) {
        CoreSavedNode *node = new_node(instance);
        if (!node) fail(instance, "%s: out of memory", function);
        return node;
    }
    CoreSavedNode *node = find_node(instance, state);
    if (!node) fail(instance, "%s: the FMU state given to overwrite is not one of this instance's", function);
    return node;
}

CoreStatus core_get_state(CoreInstance *instance, const char *function, void **state) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, state, "FMUstate")) return CORE_ERROR;
    CoreSavedNode *node = reused_or_new(instance, function, *state);
    if (!node) return CORE_ERROR;
    SavedState *saved = &node->saved;
    memset(saved, 0, sizeof *saved);
    saved->magic = STATE_MAGIC;
    saved->size = (uint32_t)sizeof *saved;
    strncpy(saved->token, NH_GUID, sizeof saved->token - 1);
    saved->fmi_version = instance->fmi_version;
    saved->interface = instance->interface;
    saved->state = instance->state;
    saved->stop_time_defined = instance->stop_time_defined;
    saved->start_time = instance->start_time;
    saved->stop_time = instance->stop_time;
    saved->model = instance->model;
    *state = node;
    return CORE_OK;
}

CoreStatus core_set_state(CoreInstance *instance, const char *function, const void *state) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, state, "FMUstate")) return CORE_ERROR;
    const CoreSavedNode *node = find_node(instance, state);
    if (!node) return fail(instance, "%s: not an FMU state of this instance", function);
    const SavedState *saved = &node->saved;
    if (!valid_saved(instance, saved)) return fail(instance, "%s: the FMU state is damaged", function);
    if (saved->interface != instance->interface) {
        return fail(instance, "%s: the state belongs to a %s instance", function,
                         saved->interface == CORE_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
    }
    instance->model = saved->model;
    instance->log.usable = 0; /* it may hold another plan's steps than the restored one */
    instance->state = saved->state;
    instance->stop_time_defined = saved->stop_time_defined;
    instance->start_time = saved->start_time;
    instance->stop_time = saved->stop_time;
    instance->outputs_stale = true;
    return CORE_OK;
}

CoreStatus core_free_state(CoreInstance *instance, const char *function, void **state) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, state, "FMUstate")) return CORE_ERROR;
    if (!*state) return CORE_OK; /* freeing NULL does nothing, as free() */
    for (CoreSavedNode **link = &instance->saved; *link; link = &(*link)->next) {
        if ((void *)*link == *state) {
            CoreSavedNode *node = *link;
            *link = node->next;
            free(node);
            *state = NULL;
            return CORE_OK;
        }
    }
    return fail(instance, "%s: *FMUstate is not an FMU state of this instance (pass the address of the "
                               "state, not the state)", function);
}

CoreStatus core_state_size(CoreInstance *instance, const char *function, const void *state, size_t *size) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, size, "size") || null_argument(instance, function, state, "FMUstate")) {
        return CORE_ERROR;
    }
    if (!find_node(instance, state)) return fail(instance, "%s: not an FMU state of this instance", function);
    *size = sizeof(SavedState);
    return CORE_OK;
}

CoreStatus core_serialize_state(CoreInstance *instance, const char *function, const void *state,
                                unsigned char bytes[], size_t size) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, state, "FMUstate") || null_argument(instance, function, bytes, "serializedState")) {
        return CORE_ERROR;
    }
    const CoreSavedNode *node = find_node(instance, state);
    if (!node) return fail(instance, "%s: not an FMU state of this instance", function);
    if (size < sizeof(SavedState)) {
        return fail(instance, "%s: size = %zu is too small (expected %zu)", function, size, sizeof(SavedState));
    }
    memcpy(bytes, &node->saved, sizeof(SavedState));
    return CORE_OK;
}

CoreStatus core_deserialize_state(CoreInstance *instance, const char *function, const unsigned char bytes[],
                                  size_t size, void **state) {
    BEGIN(OP_FMU_STATE);
    if (null_argument(instance, function, bytes, "serializedState") || null_argument(instance, function, state, "FMUstate")) {
        return CORE_ERROR;
    }
    if (size != sizeof(SavedState)) {
        return fail(instance, "%s: size = %zu (expected %zu for this build)", function, size, sizeof(SavedState));
    }
    /* Checked in a copy first: bytes from outside must not become a state before they pass. */
    SavedState *candidate = malloc(sizeof *candidate);
    if (!candidate) return fail(instance, "%s: out of memory", function);
    memcpy(candidate, bytes, sizeof *candidate);
    if (!valid_saved(instance, candidate)) {
        free(candidate);
        return fail(instance, "%s: the bytes are not a state of this build (%s)", function, NH_GUID);
    }
    CoreSavedNode *node = reused_or_new(instance, function, *state);
    if (node) node->saved = *candidate;
    free(candidate);
    if (!node) return CORE_ERROR;
    *state = node;
    return CORE_OK;
}

void core_free(CoreInstance *instance) {
    if (!instance) return;
    /* States the importer did not free go with their instance. */
    while (instance->saved) {
        CoreSavedNode *next = instance->saved->next;
        free(instance->saved);
        instance->saved = next;
    }
    free(instance->name);
    free(instance->log.steps);
    free(instance->homing);
    free(instance);
}

CoreStatus core_status_query(CoreInstance *instance, const char *function, const void *value, bool provided,
                             int kind) {
    BEGIN(OP_GET_STATUS);
    if (null_argument(instance, function, value, "value")) return CORE_ERROR;
    if (provided) return CORE_OK;
    core_log(instance, CORE_WARNING, "logStatusWarning", "%s: status kind %d is not provided", function, kind);
    return CORE_DISCARD;
}

CoreStatus core_unsupported(CoreInstance *instance, const char *function) {
    BEGIN(OP_UNSUPPORTED);
    return fail(instance, "%s: not supported by this FMU (see its modelDescription.xml capabilities)",
                     function);
}
