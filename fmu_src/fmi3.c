/* FMI 3.0 Co-Simulation wrapper around the same model as fmi2.c: argument and call-sequence
 * checks, the state machine, FMU states, and logging through the importer's callback. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

typedef enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION = 1 << 1,
    STATE_STEP_MODE = 1 << 2,
    STATE_TERMINATED = 1 << 3,
    STATE_ERROR = 1 << 4,
} InstanceState;

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_MODE | STATE_TERMINATED | STATE_ERROR)
#define READABLE (STATE_INITIALIZATION | STATE_STEP_MODE | STATE_TERMINATED | STATE_ERROR)
#define SETTABLE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_MODE)
#define MESSAGE_SIZE 512

typedef struct {
    ModelData model;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment environment;
    char *name;
    InstanceState state;
    bool logging_on;
    bool stop_time_defined;
    double stop_time;
} Instance;

static const char *state_name(InstanceState state) {
    switch (state) {
    case STATE_INSTANTIATED: return "instantiated";
    case STATE_INITIALIZATION: return "initialization mode";
    case STATE_STEP_MODE: return "step mode";
    case STATE_TERMINATED: return "terminated";
    default: return "error";
    }
}

static void log_message(const Instance *instance, fmi3Status status, const char *category,
                        const char *format, ...) {
    if (!instance->logger) return;
    if (status == fmi3OK && !instance->logging_on) return;
    char message[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    instance->logger(instance->environment, status, category, message);
}

static fmi3Status fail(Instance *instance, const char *format, ...) {
    char message[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    log_message(instance, fmi3Error, "logStatusError", "%s", message);
    instance->state = STATE_ERROR;
    return fmi3Error;
}

static bool invalid_call(fmi3Instance handle, const char *function, int allowed) {
    Instance *instance = handle;
    if (!instance) return true;
    if (instance->state & allowed) return false;
    log_message(instance, fmi3Error, "logStatusError", "%s: not allowed in state '%s'", function,
                state_name(instance->state));
    return true;
}

static bool null_argument(Instance *instance, const char *function, const void *pointer,
                          const char *argument) {
    if (pointer) return false;
    fail(instance, "%s: argument %s is NULL", function, argument);
    return true;
}

/* ---- instances --------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* never returns early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    Instance probe = {.logger = logMessage, .environment = instanceEnvironment};
    if (!instanceName || !*instanceName) {
        log_message(&probe, fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: instanceName is empty");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, NH_GUID) != 0) {
        log_message(&probe, fmi3Error, "logStatusError",
                    "fmi3InstantiateCoSimulation: instantiationToken %s does not match this binary's %s",
                    instantiationToken ? instantiationToken : "(NULL)", NH_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        log_message(&probe, fmi3Error, "logStatusError",
                    "fmi3InstantiateCoSimulation: eventModeUsed: this FMU has no events (hasEventMode=false)");
        return NULL;
    }
    Instance *instance = calloc(1, sizeof *instance);
    char *name = malloc(strlen(instanceName) + 1);
    if (!instance || !name) {
        free(instance);
        free(name);
        log_message(&probe, fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    strcpy(name, instanceName);
    instance->name = name;
    instance->logger = logMessage;
    instance->environment = instanceEnvironment;
    instance->logging_on = loggingOn;
    instance->state = STATE_INSTANTIATED;
    nh_model_reset(&instance->model);
    return instance;
}

void fmi3FreeInstance(fmi3Instance handle) {
    Instance *instance = handle;
    if (!instance) return;
    free(instance->name);
    free(instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance handle, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    if (invalid_call(handle, "fmi3SetDebugLogging", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    if (nCategories > 0 && null_argument(instance, "fmi3SetDebugLogging", categories, "categories"))
        return fmi3Error;
    for (size_t i = 0; i < nCategories; i++) {
        const char *name = categories[i];
        if (!name || (strcmp(name, "logStatusError") && strcmp(name, "logStatusWarning") &&
                      strcmp(name, "logPlanner"))) {
            return fail(instance, "fmi3SetDebugLogging: unknown log category '%s'", name ? name : "(NULL)");
        }
    }
    instance->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance handle, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance; /* the parameter integrator_tolerance sets the plant integrator's accuracy */
    if (invalid_call(handle, "fmi3EnterInitializationMode", STATE_INSTANTIATED)) return fmi3Error;
    Instance *instance = handle;
    if (!isfinite(startTime)) return fail(instance, "fmi3EnterInitializationMode: startTime = %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return fail(instance, "fmi3EnterInitializationMode: stopTime = %.17g is before startTime = %.17g",
                    stopTime, startTime);
    }
    instance->model.time = startTime;
    instance->stop_time_defined = stopTimeDefined;
    instance->stop_time = stopTime;
    instance->state = STATE_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance handle) {
    if (invalid_call(handle, "fmi3ExitInitializationMode", STATE_INITIALIZATION)) return fmi3Error;
    Instance *instance = handle;
    char message[MESSAGE_SIZE];
    ModelStatus status = nh_model_initialize(&instance->model, instance->model.time, message, sizeof message);
    if (status == NH_ERROR) return fail(instance, "fmi3ExitInitializationMode: %s", message);
    instance->state = STATE_STEP_MODE;
    if (status == NH_WARNING) {
        log_message(instance, fmi3Warning, "logStatusWarning", "%s", message);
        return fmi3Warning;
    }
    log_message(instance, fmi3OK, "logPlanner", "%s", message);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance handle) {
    if (invalid_call(handle, "fmi3Terminate", STATE_STEP_MODE)) return fmi3Error;
    ((Instance *)handle)->state = STATE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance handle) {
    if (invalid_call(handle, "fmi3Reset", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    nh_model_reset(&instance->model);
    instance->state = STATE_INSTANTIATED;
    instance->stop_time_defined = false;
    instance->stop_time = 0.0;
    return fmi3OK;
}

/* ---- values ------------------------------------------------------------------------------ */

typedef enum { KIND_FLOAT64, KIND_INT32, KIND_INT64, KIND_BOOLEAN } Kind;
static const char *kind_name[] = {"Float64", "Int32", "Int64 (Enumeration)", "Boolean"};

static Kind kind_of(const VariableInfo *info) {
    if (info->type == NH_REAL) return KIND_FLOAT64;
    if (info->type == NH_BOOLEAN) return KIND_BOOLEAN;
    return info->enumeration ? KIND_INT64 : KIND_INT32;
}

/* The independent variable `time` (declared in modelDescription.xml, not in variables.toml): FMI
 * 3.0 lets importers read it (fmusim reads every variable) but not set it. */
#define TIME_VR 0u

/* Arguments, value references and their types; nValues equals nValueReferences (all scalars).
 * reading_time: `time` may be among them (fmi3GetFloat64). */
static bool bad_access_of(Instance *instance, const char *function, const fmi3ValueReference vr[],
                          size_t nvr, const void *values, size_t nvalues, Kind kind, bool reading_time) {
    if (nvr == 0) return false;
    if (null_argument(instance, function, vr, "valueReferences") ||
        null_argument(instance, function, values, "values")) {
        return true;
    }
    if (nvalues != nvr) {
        fail(instance, "%s: nValues = %zu but nValueReferences = %zu (every variable is a scalar)",
             function, nvalues, nvr);
        return true;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VR && kind == KIND_FLOAT64) {
            if (reading_time) continue;
            fail(instance, "%s: value reference 0 is the independent variable 'time', which cannot be set",
                 function);
            return true;
        }
        if (vr[i] >= VR_COUNT || nh_variables[vr[i]].type == NH_NONE) {
            fail(instance, "%s: unknown value reference %u", function, (unsigned)vr[i]);
            return true;
        }
        if (kind_of(&nh_variables[vr[i]]) != kind) {
            fail(instance, "%s: value reference %u is %s '%s', not %s", function, (unsigned)vr[i],
                 kind_name[kind_of(&nh_variables[vr[i]])], nh_variables[vr[i]].name, kind_name[kind]);
            return true;
        }
    }
    return false;
}

static bool bad_access(Instance *instance, const char *function, const fmi3ValueReference vr[],
                       size_t nvr, const void *values, size_t nvalues, Kind kind) {
    return bad_access_of(instance, function, vr, nvr, values, nvalues, kind, false);
}

static bool not_settable(Instance *instance, const char *function, fmi3ValueReference vr) {
    const VariableInfo *info = &nh_variables[vr];
    if (info->causality == NH_OUTPUT || info->causality == NH_LOCAL) {
        fail(instance, "%s: '%s' is an %s and cannot be set", function, info->name,
             info->causality == NH_OUTPUT ? "output" : "internal variable");
        return true;
    }
    if (info->causality == NH_PARAMETER && !(instance->state & (STATE_INSTANTIATED | STATE_INITIALIZATION))) {
        fail(instance, "%s: parameter '%s' is fixed after initialization (call fmi3Reset first)", function,
             info->name);
        return true;
    }
    return false;
}

fmi3Status fmi3GetFloat64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3GetFloat64", READABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access_of(instance, "fmi3GetFloat64", vr, nvr, values, nValues, KIND_FLOAT64, true)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = vr[i] == TIME_VR ? instance->model.time : instance->model.real[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3GetInt32", READABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3GetInt32", vr, nvr, values, nValues, KIND_INT32)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = instance->model.integer[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3GetInt64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int64 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3GetInt64", READABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3GetInt64", vr, nvr, values, nValues, KIND_INT64)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = instance->model.integer[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    if (invalid_call(handle, "fmi3GetBoolean", READABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3GetBoolean", vr, nvr, values, nValues, KIND_BOOLEAN)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) values[i] = instance->model.boolean[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3SetFloat64", SETTABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3SetFloat64", vr, nvr, values, nValues, KIND_FLOAT64)) return fmi3Error;
    char message[MESSAGE_SIZE];
    for (size_t i = 0; i < nvr; i++) {
        if (not_settable(instance, "fmi3SetFloat64", vr[i])) return fmi3Error;
        if (nh_model_check_real(vr[i], values[i], message, sizeof message) != NH_OK) {
            return fail(instance, "fmi3SetFloat64: %s", message);
        }
        instance->model.real[vr[i]] = values[i];
    }
    return fmi3OK;
}

static fmi3Status set_integers(Instance *instance, const char *function, const fmi3ValueReference vr[],
                               size_t nvr, const int64_t *values64, const int32_t *values32) {
    char message[MESSAGE_SIZE];
    for (size_t i = 0; i < nvr; i++) {
        if (not_settable(instance, function, vr[i])) return fmi3Error;
        int64_t value = values64 ? values64[i] : values32[i];
        if (value < INT32_MIN || value > INT32_MAX) {
            return fail(instance, "%s: %s = %lld is out of range", function, nh_variables[vr[i]].name,
                        (long long)value);
        }
        if (nh_model_check_integer(vr[i], (int)value, message, sizeof message) != NH_OK) {
            return fail(instance, "%s: %s", function, message);
        }
        instance->model.integer[vr[i]] = (int)value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3SetInt32", SETTABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3SetInt32", vr, nvr, values, nValues, KIND_INT32)) return fmi3Error;
    return set_integers(instance, "fmi3SetInt32", vr, nvr, NULL, values);
}

fmi3Status fmi3SetInt64(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int64 values[], size_t nValues) {
    if (invalid_call(handle, "fmi3SetInt64", SETTABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3SetInt64", vr, nvr, values, nValues, KIND_INT64)) return fmi3Error;
    return set_integers(instance, "fmi3SetInt64", vr, nvr, values, NULL);
}

fmi3Status fmi3SetBoolean(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    if (invalid_call(handle, "fmi3SetBoolean", SETTABLE)) return fmi3Error;
    Instance *instance = handle;
    if (bad_access(instance, "fmi3SetBoolean", vr, nvr, values, nValues, KIND_BOOLEAN)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (not_settable(instance, "fmi3SetBoolean", vr[i])) return fmi3Error;
    }
    return fmi3OK; /* every Boolean is an output: not_settable has already refused */
}

/* The types this FMU has no variables of: any value reference is unknown. */
#define NO_VARIABLES(function, value_type)                                                             \
    fmi3Status function(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, value_type values[], \
                        size_t nValues) {                                                            \
        (void)values;                                                                                \
        (void)nValues;                                                                               \
        if (invalid_call(handle, #function, ANY_STATE)) return fmi3Error;                           \
        if (nvr == 0) return fmi3OK;                                                                 \
        if (null_argument(handle, #function, vr, "valueReferences")) return fmi3Error;               \
        return fail(handle, "%s: unknown value reference %u (this FMU has no such variables)", #function, \
                    (unsigned)vr[0]);                                                                \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES(fmi3GetString, fmi3String)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16)
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64)
NO_VARIABLES(fmi3SetString, const fmi3String)

/* ---- stepping ---------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance handle, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (invalid_call(handle, "fmi3DoStep", STATE_STEP_MODE)) return fmi3Error;
    Instance *instance = handle;
    if (null_argument(instance, "fmi3DoStep", eventHandlingNeeded, "eventHandlingNeeded") ||
        null_argument(instance, "fmi3DoStep", terminateSimulation, "terminateSimulation") ||
        null_argument(instance, "fmi3DoStep", earlyReturn, "earlyReturn") ||
        null_argument(instance, "fmi3DoStep", lastSuccessfulTime, "lastSuccessfulTime")) {
        return fmi3Error;
    }
    ModelData *model = &instance->model;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = model->time;
    double slack = 1e-9 * fmax(1.0, fabs(model->time));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - model->time) > slack) {
        return fail(instance, "fmi3DoStep: currentCommunicationPoint = %.17g but the FMU is at t = %.17g",
                    currentCommunicationPoint, model->time);
    }
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        return fail(instance, "fmi3DoStep: communicationStepSize = %.17g (expected a finite number > 0)",
                    communicationStepSize);
    }
    double end = currentCommunicationPoint + communicationStepSize;
    if (instance->stop_time_defined && end > instance->stop_time + slack) {
        return fail(instance, "fmi3DoStep: step to t = %.17g goes past stopTime = %.17g", end, instance->stop_time);
    }
    model->time = currentCommunicationPoint;
    char message[MESSAGE_SIZE];
    if (nh_model_step(model, communicationStepSize, message, sizeof message) != NH_OK) {
        return fail(instance, "fmi3DoStep: %s", message);
    }
    *lastSuccessfulTime = model->time;
    return fmi3OK;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

#define STATE_MAGIC 0x4e485333u /* "NHS3" */

typedef struct {
    uint32_t magic;
    uint32_t size;
    char token[64];
    ModelData model;
    InstanceState state;
    bool stop_time_defined;
    double stop_time;
} SavedState;

/* A restored state machine must be in exactly one of the states this wrapper defines. */
static bool one_known_state(int state) {
    return state > 0 && (state & ANY_STATE) == state && (state & (state - 1)) == 0;
}

static bool valid_saved(const SavedState *saved) {
    return saved->magic == STATE_MAGIC && saved->size == sizeof *saved &&
           strncmp(saved->token, NH_GUID, sizeof saved->token) == 0 &&
           one_known_state(saved->state) && nh_bool_bytes_valid(&saved->stop_time_defined) &&
           nh_model_consistent(&saved->model);
}

fmi3Status fmi3GetFMUState(fmi3Instance handle, fmi3FMUState *state) {
    if (invalid_call(handle, "fmi3GetFMUState", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    if (null_argument(instance, "fmi3GetFMUState", state, "FMUState")) return fmi3Error;
    SavedState *saved = *state;
    if (saved && !valid_saved(saved)) return fail(instance, "fmi3GetFMUState: *FMUState is not a state of this FMU");
    if (!saved) saved = malloc(sizeof *saved);
    if (!saved) return fail(instance, "fmi3GetFMUState: out of memory");
    memset(saved, 0, sizeof *saved);
    saved->magic = STATE_MAGIC;
    saved->size = (uint32_t)sizeof *saved;
    strncpy(saved->token, NH_GUID, sizeof saved->token - 1);
    saved->model = instance->model;
    saved->state = instance->state;
    saved->stop_time_defined = instance->stop_time_defined;
    saved->stop_time = instance->stop_time;
    *state = saved;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance handle, fmi3FMUState state) {
    if (invalid_call(handle, "fmi3SetFMUState", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    if (null_argument(instance, "fmi3SetFMUState", state, "FMUState")) return fmi3Error;
    const SavedState *saved = state;
    if (!valid_saved(saved)) return fail(instance, "fmi3SetFMUState: not a state of this FMU (build %s)", NH_GUID);
    instance->model = saved->model;
    instance->state = saved->state;
    instance->stop_time_defined = saved->stop_time_defined;
    instance->stop_time = saved->stop_time;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance handle, fmi3FMUState *state) {
    if (invalid_call(handle, "fmi3FreeFMUState", ANY_STATE)) return fmi3Error;
    if (null_argument(handle, "fmi3FreeFMUState", state, "FMUState")) return fmi3Error;
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance handle, fmi3FMUState state, size_t *size) {
    if (invalid_call(handle, "fmi3SerializedFMUStateSize", ANY_STATE)) return fmi3Error;
    if (null_argument(handle, "fmi3SerializedFMUStateSize", state, "FMUState") ||
        null_argument(handle, "fmi3SerializedFMUStateSize", size, "size")) {
        return fmi3Error;
    }
    *size = sizeof(SavedState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance handle, fmi3FMUState state, fmi3Byte serialized[], size_t size) {
    if (invalid_call(handle, "fmi3SerializeFMUState", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    if (null_argument(instance, "fmi3SerializeFMUState", state, "FMUState") ||
        null_argument(instance, "fmi3SerializeFMUState", serialized, "serializedState")) {
        return fmi3Error;
    }
    if (!valid_saved(state)) return fail(instance, "fmi3SerializeFMUState: not a state of this FMU");
    if (size < sizeof(SavedState)) {
        return fail(instance, "fmi3SerializeFMUState: size = %zu is too small (expected %zu)", size, sizeof(SavedState));
    }
    memcpy(serialized, state, sizeof(SavedState));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance handle, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *state) {
    if (invalid_call(handle, "fmi3DeserializeFMUState", ANY_STATE)) return fmi3Error;
    Instance *instance = handle;
    if (null_argument(instance, "fmi3DeserializeFMUState", serialized, "serializedState") ||
        null_argument(instance, "fmi3DeserializeFMUState", state, "FMUState")) {
        return fmi3Error;
    }
    SavedState candidate;
    if (size != sizeof candidate) {
        return fail(instance, "fmi3DeserializeFMUState: size = %zu (expected %zu for this build)", size,
                    sizeof candidate);
    }
    memcpy(&candidate, serialized, sizeof candidate);
    if (!valid_saved(&candidate)) {
        return fail(instance, "fmi3DeserializeFMUState: the bytes are not a state of this build (%s)", NH_GUID);
    }
    SavedState *saved = *state ? *state : malloc(sizeof *saved);
    if (!saved) return fail(instance, "fmi3DeserializeFMUState: out of memory");
    *saved = candidate;
    *state = saved;
    return fmi3OK;
}

/* ---- what this FMU does not provide (modelDescription.xml says so) -------------------------- */

static fmi3Status unsupported(fmi3Instance handle, const char *function) {
    if (invalid_call(handle, function, ANY_STATE)) return fmi3Error;
    return fail(handle, "%s: not supported by this FMU (see its modelDescription.xml capabilities)", function);
}

/* The stubs below ignore their arguments by design: they only report. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateModelExchange: this FMI 3 FMU implements Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateScheduledExecution: this FMI 3 FMU implements Co-Simulation only");
    return NULL;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode"); }
fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    return unsupported(instance, "fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    return unsupported(instance, "fmi3SetBinary");
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    return unsupported(instance, "fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    return unsupported(instance, "fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    return unsupported(instance, "fmi3GetVariableDependencies");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return unsupported(instance, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    return unsupported(instance, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    return unsupported(instance, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    return unsupported(instance, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    return unsupported(instance, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    return unsupported(instance, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    return unsupported(instance, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return unsupported(instance, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return unsupported(instance, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return unsupported(instance, "fmi3SetContinuousStates");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    return unsupported(instance, "fmi3GetEventIndicators");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetContinuousStates");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterStepMode"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    return unsupported(instance, "fmi3GetOutputDerivatives");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    return unsupported(instance, "fmi3ActivateModelPartition");
}

#pragma GCC diagnostic pop
