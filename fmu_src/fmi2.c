/* FMI 2.0 wrapper around the model, Co-Simulation and Model Exchange in one binary: argument
 * and call-sequence checks, the state machine, FMU states, and logging through the importer's
 * callback. */
#include <math.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

typedef enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION = 1 << 1,
    STATE_STEP_COMPLETE = 1 << 2,
    STATE_STEP_FAILED = 1 << 3,
    STATE_TERMINATED = 1 << 4,
    STATE_ERROR = 1 << 5,
    STATE_EVENT_MODE = 1 << 6,           /* Model Exchange */
    STATE_CONTINUOUS_TIME_MODE = 1 << 7, /* Model Exchange */
} InstanceState;

#define ME_RUNNING (STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE)
#define ANY_STATE                                                                     \
    (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_STEP_FAILED | \
     STATE_TERMINATED | STATE_ERROR | ME_RUNNING)
#define READABLE (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_STEP_FAILED | \
                  STATE_TERMINATED | STATE_ERROR | ME_RUNNING)
#define MESSAGE_SIZE 512

typedef struct {
    ModelData model;
    fmi2Type type;
    bool outputs_stale; /* inputs, time or states changed since the outputs were computed */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    char *name;
    InstanceState state;
    bool logging_on;
    bool stop_time_defined;
    double start_time;
    double stop_time;
} Instance;

static const char *state_name(InstanceState state) {
    switch (state) {
    case STATE_INSTANTIATED: return "instantiated";
    case STATE_INITIALIZATION: return "initialization mode";
    case STATE_STEP_COMPLETE: return "step complete";
    case STATE_STEP_FAILED: return "step failed";
    case STATE_TERMINATED: return "terminated";
    case STATE_EVENT_MODE: return "event mode";
    case STATE_CONTINUOUS_TIME_MODE: return "continuous-time mode";
    default: return "error";
    }
}

static void log_message(const Instance *instance, fmi2Status status, const char *category,
                        const char *format, ...) {
    if (!instance->logger) return;
    if (status == fmi2OK && !instance->logging_on) return;
    char message[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    /* Importers differ in whether they format the message again (fmpy does not): keep it
     * free of conversion characters so it reads the same in both. */
    for (char *c = message; *c; c++) {
        if (*c == '%') *c = '#';
    }
    instance->logger(instance->environment, instance->name, status, category, message);
}

static fmi2Status fail(Instance *instance, const char *format, ...) {
    char message[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    log_message(instance, fmi2Error, "logStatusError", "%s", message);
    instance->state = STATE_ERROR;
    return fmi2Error;
}

/* The call-sequence check every entry point starts with. */
static bool invalid_call(fmi2Component component, const char *function, int allowed) {
    Instance *instance = component;
    if (!instance) return true;
    if (instance->state & allowed) return false;
    log_message(instance, fmi2Error, "logStatusError", "%s: not allowed in state '%s'",
                function, state_name(instance->state));
    return true;
}

static bool null_argument(Instance *instance, const char *function, const void *pointer,
                          const char *argument) {
    if (pointer) return false;
    fail(instance, "%s: argument %s is NULL", function, argument);
    return true;
}

/* ---- library, instances -------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nowhere to report anything */
    Instance probe = {.logger = functions->logger, .environment = functions->componentEnvironment,
                      .name = (char *)(instanceName ? instanceName : "?")};
    if (!instanceName || !*instanceName) {
        log_message(&probe, fmi2Error, "logStatusError", "fmi2Instantiate: instanceName is empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_message(&probe, fmi2Error, "logStatusError",
                    "fmi2Instantiate: fmuType = %d is neither fmi2ModelExchange nor fmi2CoSimulation",
                    (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, NH_GUID) != 0) {
        log_message(&probe, fmi2Error, "logStatusError",
                    "fmi2Instantiate: GUID %s does not match this binary's %s",
                    fmuGUID ? fmuGUID : "(NULL)", NH_GUID);
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    char *name = malloc(strlen(instanceName) + 1);
    if (!instance || !name) {
        free(instance);
        free(name);
        log_message(&probe, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        return NULL;
    }
    strcpy(name, instanceName);
    instance->name = name;
    instance->logger = functions->logger;
    instance->environment = functions->componentEnvironment;
    instance->logging_on = loggingOn;
    instance->type = fmuType;
    instance->state = STATE_INSTANTIATED;
    nh_model_reset(&instance->model);
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *instance = c;
    if (!instance) return;
    free(instance->name);
    free(instance);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    if (invalid_call(c, "fmi2SetDebugLogging", ANY_STATE)) return fmi2Error;
    Instance *instance = c;
    if (nCategories > 0 && null_argument(instance, "fmi2SetDebugLogging", categories, "categories"))
        return fmi2Error;
    for (size_t i = 0; i < nCategories; i++) {
        const char *name = categories[i];
        if (!name || (strcmp(name, "logStatusError") && strcmp(name, "logStatusWarning") &&
                      strcmp(name, "logPlanner"))) {
            return fail(instance, "fmi2SetDebugLogging: unknown log category '%s'",
                        name ? name : "(NULL)");
        }
    }
    instance->logging_on = loggingOn;
    return fmi2OK;
}

/* ---- initialization, termination ------------------------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance; /* the parameter integrator_tolerance sets the plant integrator's accuracy */
    if (invalid_call(c, "fmi2SetupExperiment", STATE_INSTANTIATED)) return fmi2Error;
    Instance *instance = c;
    if (!isfinite(startTime)) return fail(instance, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return fail(instance, "fmi2SetupExperiment: stopTime = %.17g is before startTime = %.17g",
                    stopTime, startTime);
    }
    instance->start_time = startTime;
    instance->stop_time_defined = stopTimeDefined;
    instance->stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (invalid_call(c, "fmi2EnterInitializationMode", STATE_INSTANTIATED)) return fmi2Error;
    ((Instance *)c)->state = STATE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (invalid_call(c, "fmi2ExitInitializationMode", STATE_INITIALIZATION)) return fmi2Error;
    Instance *instance = c;
    char message[MESSAGE_SIZE];
    ModelStatus status = nh_model_initialize(&instance->model, instance->start_time, message,
                                             sizeof message);
    if (status == NH_ERROR) return fail(instance, "fmi2ExitInitializationMode: %s", message);
    instance->state = instance->type == fmi2CoSimulation ? STATE_STEP_COMPLETE : STATE_EVENT_MODE;
    instance->outputs_stale = false;
    if (status == NH_WARNING) {
        log_message(instance, fmi2Warning, "logStatusWarning", "%s", message);
        return fmi2Warning;
    }
    log_message(instance, fmi2OK, "logPlanner", "%s", message);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (invalid_call(c, "fmi2Terminate", STATE_STEP_COMPLETE | STATE_STEP_FAILED | ME_RUNNING)) return fmi2Error;
    ((Instance *)c)->state = STATE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (invalid_call(c, "fmi2Reset", ANY_STATE)) return fmi2Error;
    Instance *instance = c;
    nh_model_reset(&instance->model);
    instance->state = STATE_INSTANTIATED;
    instance->start_time = 0.0;
    instance->stop_time_defined = false;
    instance->stop_time = 0.0;
    return fmi2OK;
}

/* ---- getting and setting values --------------------------------------------------------- */

static bool unknown_reference(Instance *instance, const char *function, fmi2ValueReference vr,
                              VariableType type) {
    static const char *type_names[] = {"none", "Real", "Integer", "Boolean"};
    if (vr < VR_COUNT && nh_variables[vr].type == type) return false;
    if (vr < VR_COUNT && nh_variables[vr].type != NH_NONE) {
        fail(instance, "%s: value reference %u is %s '%s', not %s", function, (unsigned)vr,
             type_names[nh_variables[vr].type], nh_variables[vr].name, type_names[type]);
    } else {
        fail(instance, "%s: unknown value reference %u", function, (unsigned)vr);
    }
    return true;
}

static bool check_array_arguments(Instance *instance, const char *function,
                                  const fmi2ValueReference vr[], size_t nvr, const void *value) {
    if (nvr == 0) return false;
    return null_argument(instance, function, vr, "vr") ||
           null_argument(instance, function, value, "value");
}

/* Parameters are fixed once initialization is over; inputs may change between steps. */
static bool not_settable(Instance *instance, const char *function, fmi2ValueReference vr) {
    const VariableInfo *info = &nh_variables[vr];
    if (info->causality == NH_OUTPUT || info->causality == NH_LOCAL) {
        fail(instance, "%s: '%s' is an %s and cannot be set", function, info->name,
             info->causality == NH_OUTPUT ? "output" : "internal variable");
        return true;
    }
    if (info->causality == NH_PARAMETER &&
        !(instance->state & (STATE_INSTANTIATED | STATE_INITIALIZATION))) {
        fail(instance, "%s: parameter '%s' is fixed after initialization (call fmi2Reset first)",
             function, info->name);
        return true;
    }
    return false;
}

/* Outputs follow inputs, time and states lazily: Model Exchange solvers set those far more
 * often than they read outputs. */
static void refresh(Instance *instance) {
    if (instance->outputs_stale && instance->state != STATE_INSTANTIATED &&
        instance->state != STATE_INITIALIZATION) {
        nh_model_update_outputs(&instance->model);
    }
    instance->outputs_stale = false;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    if (invalid_call(c, "fmi2GetReal", READABLE)) return fmi2Error;
    Instance *instance = c;
    refresh(instance);
    if (check_array_arguments(instance, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2GetReal", vr[i], NH_REAL)) return fmi2Error;
        value[i] = instance->model.real[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    if (invalid_call(c, "fmi2GetInteger", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2GetInteger", vr[i], NH_INTEGER)) return fmi2Error;
        value[i] = instance->model.integer[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    if (invalid_call(c, "fmi2GetBoolean", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2GetBoolean", vr[i], NH_BOOLEAN)) return fmi2Error;
        value[i] = instance->model.boolean[vr[i]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    if (invalid_call(c, "fmi2GetString", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    if (nvr > 0) return fail(instance, "fmi2GetString: unknown value reference %u (this FMU has no String variables)", (unsigned)vr[0]);
    return fmi2OK;
}

#define SETTABLE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | ME_RUNNING)

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    if (invalid_call(c, "fmi2SetReal", SETTABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    char message[MESSAGE_SIZE];
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2SetReal", vr[i], NH_REAL) ||
            not_settable(instance, "fmi2SetReal", vr[i])) {
            return fmi2Error;
        }
        if (nh_model_check_real(vr[i], value[i], message, sizeof message) != NH_OK) {
            return fail(instance, "fmi2SetReal: %s", message);
        }
        instance->model.real[vr[i]] = value[i];
    }
    instance->outputs_stale = true;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    if (invalid_call(c, "fmi2SetInteger", SETTABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    char message[MESSAGE_SIZE];
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2SetInteger", vr[i], NH_INTEGER) ||
            not_settable(instance, "fmi2SetInteger", vr[i])) {
            return fmi2Error;
        }
        if (nh_model_check_integer(vr[i], value[i], message, sizeof message) != NH_OK) {
            return fail(instance, "fmi2SetInteger: %s", message);
        }
        instance->model.integer[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    if (invalid_call(c, "fmi2SetBoolean", SETTABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (unknown_reference(instance, "fmi2SetBoolean", vr[i], NH_BOOLEAN) ||
            not_settable(instance, "fmi2SetBoolean", vr[i])) {
            return fmi2Error;
        }
    }
    return fmi2OK; /* every Boolean is an output: not_settable has already refused */
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    if (invalid_call(c, "fmi2SetString", SETTABLE)) return fmi2Error;
    Instance *instance = c;
    if (check_array_arguments(instance, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    if (nvr > 0) return fail(instance, "fmi2SetString: unknown value reference %u (this FMU has no String variables)", (unsigned)vr[0]);
    return fmi2OK;
}

/* ---- optional capabilities this FMU does not declare ------------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *function) {
    if (invalid_call(c, function, ANY_STATE)) return fmi2Error;
    return fail(c, "%s: not supported by this FMU (see its modelDescription.xml capabilities)",
                function);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* ---- stepping ---------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (invalid_call(c, "fmi2DoStep", STATE_STEP_COMPLETE)) return fmi2Error;
    Instance *instance = c;
    if (instance->type != fmi2CoSimulation) return fail(instance, "fmi2DoStep: instantiated for Model Exchange");
    ModelData *model = &instance->model;
    double slack = 1e-9 * fmax(1.0, fabs(model->time));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - model->time) > slack) {
        return fail(instance, "fmi2DoStep: currentCommunicationPoint = %.17g but the FMU is at "
                    "t = %.17g", currentCommunicationPoint, model->time);
    }
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        return fail(instance, "fmi2DoStep: communicationStepSize = %.17g (expected a finite "
                    "number > 0)", communicationStepSize);
    }
    double end = currentCommunicationPoint + communicationStepSize;
    if (instance->stop_time_defined && end > instance->stop_time + slack) {
        return fail(instance, "fmi2DoStep: step to t = %.17g goes past stopTime = %.17g", end,
                    instance->stop_time);
    }
    model->time = currentCommunicationPoint; /* the master's clock, within the slack above */
    char message[MESSAGE_SIZE];
    if (nh_model_step(model, communicationStepSize, message, sizeof message) != NH_OK) {
        return fail(instance, "fmi2DoStep: %s", message);
    }
    return fmi2OK;
}

/* ---- status ----------------------------------------------------------------------------- */

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    if (invalid_call(c, "fmi2GetStatus", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2GetStatus", value, "value")) return fmi2Error;
    if (s == fmi2DoStepStatus) {
        *value = instance->state == STATE_STEP_FAILED ? fmi2Error : fmi2OK;
        return fmi2OK;
    }
    log_message(instance, fmi2Warning, "logStatusWarning", "fmi2GetStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (invalid_call(c, "fmi2GetRealStatus", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2GetRealStatus", value, "value")) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = instance->model.time;
        return fmi2OK;
    }
    log_message(instance, fmi2Warning, "logStatusWarning", "fmi2GetRealStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    if (invalid_call(c, "fmi2GetIntegerStatus", READABLE)) return fmi2Error;
    log_message(c, fmi2Warning, "logStatusWarning", "fmi2GetIntegerStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (invalid_call(c, "fmi2GetBooleanStatus", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2GetBooleanStatus", value, "value")) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False; /* the FMU never asks to stop early */
        return fmi2OK;
    }
    log_message(instance, fmi2Warning, "logStatusWarning", "fmi2GetBooleanStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    if (invalid_call(c, "fmi2GetStringStatus", READABLE)) return fmi2Error;
    log_message(c, fmi2Warning, "logStatusWarning", "fmi2GetStringStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

/* ---- FMU states: a copy of the model and of the wrapper's own state --------------------- */

#define STATE_MAGIC 0x4e485354u /* "NHST" */

typedef struct {
    uint32_t magic;
    uint32_t size;
    char guid[64];
    ModelData model;
    InstanceState state;
    fmi2Type type;
    bool stop_time_defined;
    double start_time;
    double stop_time;
} SavedState;

static void save(const Instance *instance, SavedState *saved) {
    memset(saved, 0, sizeof *saved);
    saved->magic = STATE_MAGIC;
    saved->size = (uint32_t)sizeof *saved;
    strncpy(saved->guid, NH_GUID, sizeof saved->guid - 1);
    saved->model = instance->model;
    saved->state = instance->state;
    saved->type = instance->type;
    saved->stop_time_defined = instance->stop_time_defined;
    saved->start_time = instance->start_time;
    saved->stop_time = instance->stop_time;
}

/* A restored state machine must be in exactly one of the states this wrapper defines. */
static bool one_known_state(int state) {
    return state > 0 && (state & ANY_STATE) == state && (state & (state - 1)) == 0;
}

static bool valid_saved(const SavedState *saved) {
    return saved->magic == STATE_MAGIC && saved->size == sizeof *saved &&
           strncmp(saved->guid, NH_GUID, sizeof saved->guid) == 0 &&
           one_known_state(saved->state) &&
           (saved->type == fmi2CoSimulation || saved->type == fmi2ModelExchange) &&
           nh_bool_bytes_valid(&saved->stop_time_defined) && nh_model_consistent(&saved->model);
}

#define STATE_CALLS (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | \
                     STATE_STEP_FAILED | STATE_TERMINATED | STATE_ERROR | ME_RUNNING)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (invalid_call(c, "fmi2GetFMUstate", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2GetFMUstate", state, "FMUstate")) return fmi2Error;
    SavedState *saved = *state;
    if (saved && !valid_saved(saved)) return fail(instance, "fmi2GetFMUstate: *FMUstate is not a state of this FMU");
    if (!saved) saved = malloc(sizeof *saved);
    if (!saved) return fail(instance, "fmi2GetFMUstate: out of memory");
    save(instance, saved);
    *state = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (invalid_call(c, "fmi2SetFMUstate", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    const SavedState *saved = state;
    if (null_argument(instance, "fmi2SetFMUstate", state, "FMUstate")) return fmi2Error;
    if (!valid_saved(saved)) return fail(instance, "fmi2SetFMUstate: not a state of this FMU (build %s)", NH_GUID);
    if (saved->type != instance->type) {
        return fail(instance, "fmi2SetFMUstate: the state belongs to a %s instance",
                    saved->type == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    }
    instance->model = saved->model;
    instance->state = saved->state;
    instance->stop_time_defined = saved->stop_time_defined;
    instance->start_time = saved->start_time;
    instance->stop_time = saved->stop_time;
    instance->outputs_stale = true;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (invalid_call(c, "fmi2FreeFMUstate", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2FreeFMUstate", state, "FMUstate")) return fmi2Error;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    if (invalid_call(c, "fmi2SerializedFMUstateSize", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2SerializedFMUstateSize", size, "size")) return fmi2Error;
    if (null_argument(instance, "fmi2SerializedFMUstateSize", state, "FMUstate")) return fmi2Error;
    *size = sizeof(SavedState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size) {
    if (invalid_call(c, "fmi2SerializeFMUstate", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2SerializeFMUstate", state, "FMUstate") ||
        null_argument(instance, "fmi2SerializeFMUstate", serialized, "serializedState")) {
        return fmi2Error;
    }
    if (!valid_saved(state)) return fail(instance, "fmi2SerializeFMUstate: not a state of this FMU");
    if (size < sizeof(SavedState)) {
        return fail(instance, "fmi2SerializeFMUstate: size = %zu is too small (expected %zu)", size,
                    sizeof(SavedState));
    }
    memcpy(serialized, state, sizeof(SavedState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state) {
    if (invalid_call(c, "fmi2DeSerializeFMUstate", STATE_CALLS)) return fmi2Error;
    Instance *instance = c;
    if (null_argument(instance, "fmi2DeSerializeFMUstate", serialized, "serializedState") ||
        null_argument(instance, "fmi2DeSerializeFMUstate", state, "FMUstate")) {
        return fmi2Error;
    }
    SavedState candidate;
    if (size != sizeof candidate) {
        return fail(instance, "fmi2DeSerializeFMUstate: size = %zu (expected %zu for this build)",
                    size, sizeof candidate);
    }
    memcpy(&candidate, serialized, sizeof candidate);
    if (!valid_saved(&candidate)) {
        return fail(instance, "fmi2DeSerializeFMUstate: the bytes are not a state of this build (%s)", NH_GUID);
    }
    SavedState *saved = *state ? *state : malloc(sizeof *saved);
    if (!saved) return fail(instance, "fmi2DeSerializeFMUstate: out of memory");
    *saved = candidate;
    *state = saved;
    return fmi2OK;
}

/* ---- Model Exchange --------------------------------------------------------------------- */

static bool wrong_type(Instance *instance, const char *function) {
    if (instance->type == fmi2ModelExchange) return false;
    fail(instance, "%s: instantiated for Co-Simulation, not Model Exchange", function);
    return true;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (invalid_call(c, "fmi2EnterEventMode", ME_RUNNING)) return fmi2Error;
    if (wrong_type(c, "fmi2EnterEventMode")) return fmi2Error;
    ((Instance *)c)->state = STATE_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    if (invalid_call(c, "fmi2NewDiscreteStates", STATE_EVENT_MODE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2NewDiscreteStates") ||
        null_argument(instance, "fmi2NewDiscreteStates", info, "fmi2eventInfo")) {
        return fmi2Error;
    }
    double next;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    /* The planned commands stop at the horizon: a time event, so the solver does not step over it. */
    info->nextEventTimeDefined = nh_model_next_event(&instance->model, &next) ? fmi2True : fmi2False;
    info->nextEventTime = info->nextEventTimeDefined ? next : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (invalid_call(c, "fmi2EnterContinuousTimeMode", STATE_EVENT_MODE)) return fmi2Error;
    if (wrong_type(c, "fmi2EnterContinuousTimeMode")) return fmi2Error;
    ((Instance *)c)->state = STATE_CONTINUOUS_TIME_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (invalid_call(c, "fmi2CompletedIntegratorStep", STATE_CONTINUOUS_TIME_MODE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2CompletedIntegratorStep") ||
        null_argument(instance, "fmi2CompletedIntegratorStep", enterEventMode, "enterEventMode") ||
        null_argument(instance, "fmi2CompletedIntegratorStep", terminateSimulation, "terminateSimulation")) {
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    if (invalid_call(c, "fmi2SetTime", ME_RUNNING | STATE_INSTANTIATED)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2SetTime")) return fmi2Error;
    if (!isfinite(time)) return fail(instance, "fmi2SetTime: time = %g is not finite", time);
    instance->model.time = time;
    instance->outputs_stale = true;
    return fmi2OK;
}

static bool wrong_state_count(Instance *instance, const char *function, size_t nx) {
    if (nx == NH_STATES) return false;
    fail(instance, "%s: nx = %zu (this FMU has %d continuous states: phi, theta1..theta%d)", function, nx,
         NH_STATES, NH_JOINTS);
    return true;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    if (invalid_call(c, "fmi2SetContinuousStates", ME_RUNNING)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2SetContinuousStates") ||
        wrong_state_count(instance, "fmi2SetContinuousStates", nx) ||
        null_argument(instance, "fmi2SetContinuousStates", x, "x")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) return fail(instance, "fmi2SetContinuousStates: x[%zu] = %g is not finite", i, x[i]);
    }
    memcpy(instance->model.q, x, sizeof(double) * NH_STATES);
    instance->outputs_stale = true;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    if (invalid_call(c, "fmi2GetDerivatives", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2GetDerivatives") || wrong_state_count(instance, "fmi2GetDerivatives", nx) ||
        null_argument(instance, "fmi2GetDerivatives", derivatives, "derivatives")) {
        return fmi2Error;
    }
    nh_model_derivatives(&instance->model, derivatives);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    if (invalid_call(c, "fmi2GetEventIndicators", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2GetEventIndicators")) return fmi2Error;
    if (ni != 0) return fail(instance, "fmi2GetEventIndicators: ni = %zu (this FMU has none)", ni);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    if (invalid_call(c, "fmi2GetContinuousStates", READABLE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2GetContinuousStates") ||
        wrong_state_count(instance, "fmi2GetContinuousStates", nx) ||
        null_argument(instance, "fmi2GetContinuousStates", x, "x")) {
        return fmi2Error;
    }
    memcpy(x, instance->model.q, sizeof(double) * NH_STATES);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    if (invalid_call(c, "fmi2GetNominalsOfContinuousStates", ANY_STATE)) return fmi2Error;
    Instance *instance = c;
    if (wrong_type(instance, "fmi2GetNominalsOfContinuousStates") ||
        wrong_state_count(instance, "fmi2GetNominalsOfContinuousStates", nx) ||
        null_argument(instance, "fmi2GetNominalsOfContinuousStates", x_nominal, "x_nominal")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0; /* angles of order one radian */
    return fmi2OK;
}
