/* FMI 3.0, Co-Simulation and Model Exchange: the exported functions, converting FMI 3's types
 * and statuses for the shared core (fmi_core.c), which does all the checking. */
#include "fmi3Functions.h"
#include "fmi_core.h"

/* FMI 3's logger takes no instance name; the core keeps it as a plain function pointer. */
static void forward(const CoreInstance *instance, CoreStatus status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)instance->callback;
    logger(instance->environment, (fmi3Status)status, category, message);
}

#define S(call) return (fmi3Status)(call)

/* ---- instances ------------------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* FMI 3 allows a NULL logger: then nothing is logged. */
static CoreInstance *instantiate(const char *function, CoreInterface interface, fmi3String name, fmi3String token,
                                 fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                 fmi3LogMessageCallback logMessage) {
    return core_instantiate(function, 3, interface, name, token, loggingOn, logMessage ? forward : NULL, environment,
                            (void (*)(void))logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; /* the FMU needs no resources */
    (void)visible;
    (void)earlyReturnAllowed; /* it never returns early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed: this FMU has no events (hasEventMode=false)");
        }
        return NULL;
    }
    return instantiate(__func__, CORE_CO_SIMULATION, instanceName, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(__func__, CORE_MODEL_EXCHANGE, instanceName, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
}

void fmi3FreeInstance(fmi3Instance instance) { core_free(instance); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    S(core_set_debug_logging(instance, __func__, loggingOn, nCategories, categories));
}

/* ---- Co-Simulation --------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (core_outputs_missing(instance, __func__, OP_DO_STEP, 4,
                             (const void *[]){eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime},
                             (const char *[]){"eventHandlingNeeded", "terminateSimulation", "earlyReturn",
                                              "lastSuccessfulTime"})) {
        return fmi3Error;
    }
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    CoreStatus status = core_do_step(instance, __func__, currentCommunicationPoint, communicationStepSize);
    *lastSuccessfulTime = core_time(instance);
    return (fmi3Status)status;
}

/* ---- initialization, termination ------------------------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; /* the parameter integrator_tolerance sets the plant integrator's accuracy */
    (void)tolerance;
    CoreStatus status = core_setup_experiment(instance, __func__, startTime, stopTimeDefined, stopTime);
    if (status == CORE_OK) status = core_enter_initialization(instance, __func__);
    return (fmi3Status)status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { S(core_exit_initialization(instance, __func__)); }
fmi3Status fmi3Terminate(fmi3Instance instance) { S(core_terminate(instance, __func__)); }
fmi3Status fmi3Reset(fmi3Instance instance) { S(core_reset(instance, __func__)); }

/* ---- Model Exchange ----------------------------------------------------------------------------- */

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { S(core_enter_event_mode(instance, __func__)); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (core_outputs_missing(instance, __func__, OP_UPDATE_DISCRETE_STATES, 5,
                             (const void *[]){discreteStatesNeedUpdate, terminateSimulation,
                                              nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged,
                                              nextEventTimeDefined},
                             (const char *[]){"discreteStatesNeedUpdate", "terminateSimulation",
                                              "nominalsOfContinuousStatesChanged",
                                              "valuesOfContinuousStatesChanged", "nextEventTimeDefined"})) {
        return fmi3Error;
    }
    bool defined = false;
    CoreStatus status = core_update_discrete_states(instance, __func__, &defined, nextEventTime);
    if (status == CORE_OK) {
        *discreteStatesNeedUpdate = *terminateSimulation = fmi3False;
        *nominalsOfContinuousStatesChanged = *valuesOfContinuousStatesChanged = fmi3False;
        *nextEventTimeDefined = defined;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    S(core_enter_continuous_time_mode(instance, __func__));
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { S(core_set_time(instance, __func__, time)); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    S(core_completed_integrator_step(instance, __func__, enterEventMode, terminateSimulation, sizeof *enterEventMode));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    S(core_set_states(instance, __func__, continuousStates, nContinuousStates));
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    S(core_counts(instance, __func__, nContinuousStates, NH_STATES));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    S(core_get_states(instance, __func__, continuousStates, nContinuousStates));
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    S(core_get_nominals(instance, __func__, nominals, nContinuousStates));
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    S(core_get_derivatives(instance, __func__, derivatives, nContinuousStates));
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    S(core_counts(instance, __func__, nEventIndicators, 0));
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    S(core_get_event_indicators(instance, __func__, nEventIndicators));
}

/* ---- values: Float64 is double, Int32 int32_t, enumerations Int64, Boolean bool -------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    S(core_get_reals(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    S(core_get_int32s(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues) {
    S(core_get_int64s(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    S(core_get_booleans(instance, __func__, vr, nvr, values, nValues, sizeof *values));
}
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    S(core_set_reals(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    S(core_set_int32s(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues) {
    S(core_set_int64s(instance, __func__, vr, nvr, values, nValues));
}
fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    S(core_set_booleans(instance, __func__, vr, nvr, values, nValues, sizeof *values));
}

/* The types this FMU has no variables of: any value reference is unknown. */
#define NO_VARIABLES(function, operation, value_type)                                                      \
    fmi3Status function(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, value_type values[], \
                        size_t nValues) {                                                                  \
        (void)values;                                                                                      \
        (void)nValues;                                                                                     \
        S(core_no_variables(instance, #function, operation, vr, nvr));                                     \
    }

NO_VARIABLES(fmi3GetFloat32, OP_GET, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, OP_GET, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, OP_GET, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, OP_GET, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, OP_GET, fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, OP_GET, fmi3UInt32)
NO_VARIABLES(fmi3GetUInt64, OP_GET, fmi3UInt64)
NO_VARIABLES(fmi3GetString, OP_GET, fmi3String)
NO_VARIABLES(fmi3SetFloat32, OP_SET, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, OP_SET, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, OP_SET, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, OP_SET, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, OP_SET, const fmi3UInt16)
NO_VARIABLES(fmi3SetUInt32, OP_SET, const fmi3UInt32)
NO_VARIABLES(fmi3SetUInt64, OP_SET, const fmi3UInt64)
NO_VARIABLES(fmi3SetString, OP_SET, const fmi3String)

/* ---- FMU states -------------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) { S(core_get_state(instance, __func__, state)); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) { S(core_set_state(instance, __func__, state)); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    S(core_free_state(instance, __func__, state));
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    S(core_state_size(instance, __func__, state, size));
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte serialized[], size_t size) {
    S(core_serialize_state(instance, __func__, state, serialized, size));
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *state) {
    S(core_deserialize_state(instance, __func__, serialized, size, state));
}

/* ---- what this FMU does not provide (modelDescription.xml says so): they only report ---------- */

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU implements Co-Simulation and Model Exchange only");
    }
    return NULL;
}

#define UNSUPPORTED(function, ...) \
    fmi3Status function(fmi3Instance instance, __VA_ARGS__) { S(core_unsupported(instance, #function)); }

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { S(core_unsupported(instance, __func__)); }
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { S(core_unsupported(instance, __func__)); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { S(core_unsupported(instance, __func__)); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { S(core_unsupported(instance, __func__)); }
UNSUPPORTED(fmi3GetBinary, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary values[],
            size_t nValues)
UNSUPPORTED(fmi3SetBinary, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
            const fmi3Binary values[], size_t nValues)
UNSUPPORTED(fmi3GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
UNSUPPORTED(fmi3SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *nDependencies)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
            fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
            fmi3DependencyKind dependencyKinds[], size_t nDependencies)
UNSUPPORTED(fmi3GetDirectionalDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
            const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
            fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetAdjointDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
            const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
            fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
            fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
UNSUPPORTED(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
            fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[])
UNSUPPORTED(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
UNSUPPORTED(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
            fmi3Float64 values[], size_t nValues)
UNSUPPORTED(fmi3ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)

#pragma GCC diagnostic pop
