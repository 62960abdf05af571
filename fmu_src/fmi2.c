/* FMI 2.0, Co-Simulation and Model Exchange in one binary: the exported functions, converting
 * FMI 2's types and statuses for the shared core (fmi_core.c), which does all the checking. */
#include "fmi2Functions.h"
#include "fmi_core.h"

/* FMI 2's logger takes the instance name; the core keeps the importer's logger as a plain
 * function pointer, converted back here. */
static void forward(const CoreInstance *instance, CoreStatus status, const char *category, const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)instance->callback;
    logger(instance->environment, instance->name, (fmi2Status)status, category, message);
}

#define S(call) return (fmi2Status)(call)

/* ---- library, instances -------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; /* the FMU needs no resources */
    (void)visible;
    if (!functions || !functions->logger) return NULL; /* nowhere to report anything */
    void (*callback)(void) = (void (*)(void))functions->logger;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        CoreInstance probe = {.fmi_version = 2, .forward = forward, .environment = functions->componentEnvironment,
                              .callback = callback, .name = (char *)(instanceName ? instanceName : "?")};
        core_log(&probe, CORE_ERROR, "logStatusError",
                 "fmi2Instantiate: fmuType = %d is neither fmi2ModelExchange nor fmi2CoSimulation", (int)fmuType);
        return NULL;
    }
    CoreInterface interface = fmuType == fmi2CoSimulation ? CORE_CO_SIMULATION : CORE_MODEL_EXCHANGE;
    return core_instantiate(__func__, 2, interface, instanceName, fmuGUID, loggingOn, forward,
                            functions->componentEnvironment, callback);
}

void fmi2FreeInstance(fmi2Component c) { core_free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    S(core_set_debug_logging(c, __func__, loggingOn, nCategories, categories));
}

/* ---- initialization, termination ----------------------------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; /* the parameter integrator_tolerance sets the plant integrator's accuracy */
    (void)tolerance;
    S(core_setup_experiment(c, __func__, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { S(core_enter_initialization(c, __func__)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { S(core_exit_initialization(c, __func__)); }
fmi2Status fmi2Terminate(fmi2Component c) { S(core_terminate(c, __func__)); }
fmi2Status fmi2Reset(fmi2Component c) { S(core_reset(c, __func__)); }

/* ---- values: fmi2Real is double, fmi2Integer and fmi2Boolean are int ------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    S(core_get_reals(c, __func__, vr, nvr, value, nvr));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    S(core_get_int32s(c, __func__, vr, nvr, value, nvr));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    S(core_get_booleans(c, __func__, vr, nvr, value, nvr, sizeof *value));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    S(core_no_variables(c, __func__, OP_GET, vr, nvr));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    S(core_set_reals(c, __func__, vr, nvr, value, nvr));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    S(core_set_int32s(c, __func__, vr, nvr, value, nvr));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    S(core_set_booleans(c, __func__, vr, nvr, value, nvr, sizeof *value));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    S(core_no_variables(c, __func__, OP_SET, vr, nvr));
}

/* ---- Co-Simulation -------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    S(core_do_step(c, __func__, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) { S(core_unsupported(c, __func__)); }

/* The status queries: only those of a finished step are answered (steps never run asynchronously). */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CoreStatus status = core_status_query(c, __func__, value, s == fmi2DoStepStatus, (int)s);
    if (status == CORE_OK) *value = core_step_failed(c) ? fmi2Error : fmi2OK;
    return (fmi2Status)status;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CoreStatus status = core_status_query(c, __func__, value, s == fmi2LastSuccessfulTime, (int)s);
    if (status == CORE_OK) *value = core_time(c);
    return (fmi2Status)status;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    S(core_status_query(c, __func__, value, false, (int)s));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CoreStatus status = core_status_query(c, __func__, value, s == fmi2Terminated, (int)s);
    if (status == CORE_OK) *value = fmi2False; /* the FMU never asks to stop early */
    return (fmi2Status)status;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    S(core_status_query(c, __func__, value, false, (int)s));
}

/* ---- FMU states ------------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { S(core_get_state(c, __func__, state)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { S(core_set_state(c, __func__, state)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { S(core_free_state(c, __func__, state)); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    S(core_state_size(c, __func__, state, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[], size_t size) {
    S(core_serialize_state(c, __func__, state, (unsigned char *)serialized, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state) {
    S(core_deserialize_state(c, __func__, (const unsigned char *)serialized, size, state));
}

/* ---- Model Exchange --------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { S(core_enter_event_mode(c, __func__)); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    if (core_outputs_missing(c, __func__, OP_UPDATE_DISCRETE_STATES, 1, (const void *[]){info},
                             (const char *[]){"fmi2eventInfo"})) {
        return fmi2Error;
    }
    fmi2EventInfo none = {0};
    bool defined = false;
    double next = 0.0;
    CoreStatus status = core_update_discrete_states(c, __func__, &defined, &next);
    if (status == CORE_OK) {
        *info = none;
        info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
        info->nextEventTime = next;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { S(core_enter_continuous_time_mode(c, __func__)); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    S(core_completed_integrator_step(c, __func__, enterEventMode, terminateSimulation, sizeof *enterEventMode));
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { S(core_set_time(c, __func__, time)); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    S(core_set_states(c, __func__, x, nx));
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    S(core_get_derivatives(c, __func__, derivatives, nx));
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    S(core_get_event_indicators(c, __func__, ni));
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    S(core_get_states(c, __func__, x, nx));
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    S(core_get_nominals(c, __func__, x_nominal, nx));
}

/* ---- optional capabilities this FMU does not declare: they only report ---------------------- */

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    S(core_unsupported(c, __func__));
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    S(core_unsupported(c, __func__));
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    S(core_unsupported(c, __func__));
}

#pragma GCC diagnostic pop
