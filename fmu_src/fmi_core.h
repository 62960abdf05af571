/* The half of the FMI interface that FMI 2 and FMI 3 share: instances, logging, the table of
 * states in which each operation is allowed, argument checks, variable access by value
 * reference, stepping, Model Exchange and FMU states. It knows neither version's types: the
 * wrappers fmi2.c and fmi3.c convert arguments and statuses and call in here. */
#ifndef NH_FMI_CORE_H
#define NH_FMI_CORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "model.h"

/* The same numbers as fmi2Status and fmi3Status for OK, Warning, Discard and Error. */
typedef enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3 } CoreStatus;

typedef enum { CORE_CO_SIMULATION = 1, CORE_MODEL_EXCHANGE = 2 } CoreInterface;

/* The states of both versions' state machines; FMI 2's "step complete" is FMI 3's step mode. */
typedef enum {
    CORE_INSTANTIATED = 1 << 0,
    CORE_INITIALIZATION = 1 << 1,
    CORE_STEP_MODE = 1 << 2,
    CORE_EVENT_MODE = 1 << 3,
    CORE_CONTINUOUS_TIME_MODE = 1 << 4,
    CORE_TERMINATED = 1 << 5,
    CORE_ERROR_STATE = 1 << 6,
} CoreState;

#define CORE_ANY_STATE 0x7f

/* Every operation a wrapper exports, for the table of allowed states (fmi_core.c). */
typedef enum {
    OP_SET_DEBUG_LOGGING,
    OP_SETUP_EXPERIMENT, /* FMI 2 only; FMI 3 passes the experiment to EnterInitializationMode */
    OP_ENTER_INITIALIZATION,
    OP_EXIT_INITIALIZATION,
    OP_TERMINATE,
    OP_RESET,
    OP_GET,
    OP_SET,
    OP_DO_STEP,
    OP_GET_STATUS,
    OP_FMU_STATE,
    OP_ENTER_EVENT_MODE,
    OP_UPDATE_DISCRETE_STATES,
    OP_ENTER_CONTINUOUS_TIME_MODE,
    OP_COMPLETED_INTEGRATOR_STEP,
    OP_SET_TIME,
    OP_SET_CONTINUOUS_STATES,
    OP_GET_CONTINUOUS_STATES, /* also derivatives and event indicators */
    OP_GET_NOMINALS,
    OP_COUNTS, /* numbers of states and event indicators */
    OP_UNSUPPORTED,
    OP_COUNT
} CoreOperation;


typedef struct CoreInstance CoreInstance;
typedef struct CoreSavedNode CoreSavedNode;

/* A wrapper's bridge to the importer's logger: CoreInstance.callback is that logger, cast to a
 * plain function pointer (converting back is well defined in C). */
typedef void (*CoreForward)(const CoreInstance *instance, CoreStatus status, const char *category,
                            const char *message);

struct CoreInstance {
    ModelData model;
    int fmi_version; /* 2 or 3 */
    CoreInterface interface;
    CoreState state;
    bool logging_on;
    bool outputs_stale; /* inputs, time or states changed since the outputs were computed */
    bool stop_time_defined;
    double start_time;
    double stop_time;
    char *name;
    CoreForward forward;
    void *environment;
    void (*callback)(void);
    CoreSavedNode *saved; /* the FMU states this instance handed out and has not freed */
    /* The plan's verifying integration, for planned-mode stepping to replay (not part of the
     * FMU state: a restored state does not use it). No steps (NULL) if it could not be had. */
    StepLog log;
    HomingWork *homing; /* the homing planner's working space (NULL: it could not be had) */
};

#define CORE_TIME_VR 0u /* FMI 3's independent variable `time`: readable, never settable */

/* Every function below starts with the call-sequence check (a NULL instance included) and checks
 * its arguments; an error is logged through the importer's callback and puts the instance into
 * the error state. `function` is the exported name, for the messages. */
CoreInstance *core_instantiate(const char *function, int fmi_version, CoreInterface interface,
                               const char *name, const char *token, bool logging_on,
                               CoreForward forward, void *environment, void (*callback)(void));
void core_free(CoreInstance *instance);

void core_log(const CoreInstance *instance, CoreStatus status, const char *category, const char *format, ...)
    __attribute__((format(printf, 4, 5)));

/* The call-sequence check plus NULL checks of a wrapper's own output arguments (names[i] names
 * pointers[i]); true when the call must end (logged). */
bool core_outputs_missing(CoreInstance *instance, const char *function, CoreOperation operation, size_t count,
                          const void *const pointers[], const char *const names[]);

CoreStatus core_set_debug_logging(CoreInstance *instance, const char *function, bool on, size_t count,
                                  const char *const categories[]);
CoreStatus core_setup_experiment(CoreInstance *instance, const char *function, double start_time,
                                 bool stop_time_defined, double stop_time);
CoreStatus core_enter_initialization(CoreInstance *instance, const char *function);
CoreStatus core_exit_initialization(CoreInstance *instance, const char *function);
CoreStatus core_terminate(CoreInstance *instance, const char *function);
CoreStatus core_reset(CoreInstance *instance, const char *function);

/* Values by value reference; nvalues must equal nvr (every variable is a scalar). */
CoreStatus core_get_reals(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                          double values[], size_t nvalues);
CoreStatus core_get_int32s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           int32_t values[], size_t nvalues);
CoreStatus core_get_int64s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           int64_t values[], size_t nvalues);
/* Booleans are int in FMI 2 and bool in FMI 3: value_size says which. */
CoreStatus core_get_booleans(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                             void *values, size_t nvalues, size_t value_size);
CoreStatus core_set_reals(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                          const double values[], size_t nvalues);
CoreStatus core_set_int32s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           const int32_t values[], size_t nvalues);
CoreStatus core_set_int64s(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                           const int64_t values[], size_t nvalues);
CoreStatus core_set_booleans(CoreInstance *instance, const char *function, const unsigned vr[], size_t nvr,
                             const void *values, size_t nvalues, size_t value_size);
/* A Get or Set for a type this FMU has no variables of: every value reference is unknown. */
CoreStatus core_no_variables(CoreInstance *instance, const char *function, CoreOperation operation,
                             const unsigned vr[], size_t nvr);

CoreStatus core_do_step(CoreInstance *instance, const char *function, double current, double step);
double core_time(const CoreInstance *instance);
bool core_step_failed(const CoreInstance *instance);

/* Model Exchange */
CoreStatus core_enter_event_mode(CoreInstance *instance, const char *function);
CoreStatus core_update_discrete_states(CoreInstance *instance, const char *function, bool *next_event_defined,
                                       double *next_event_time);
CoreStatus core_enter_continuous_time_mode(CoreInstance *instance, const char *function);
/* Sets *enter_event_mode and *terminate_simulation (Booleans of value_size bytes) to false:
 * this FMU has no state events and never asks to stop. */
CoreStatus core_completed_integrator_step(CoreInstance *instance, const char *function, void *enter_event_mode,
                                          void *terminate_simulation, size_t value_size);
CoreStatus core_set_time(CoreInstance *instance, const char *function, double time);
CoreStatus core_set_states(CoreInstance *instance, const char *function, const double x[], size_t nx);
CoreStatus core_get_states(CoreInstance *instance, const char *function, double x[], size_t nx);
CoreStatus core_get_derivatives(CoreInstance *instance, const char *function, double dx[], size_t nx);
CoreStatus core_get_nominals(CoreInstance *instance, const char *function, double nominals[], size_t nx);
CoreStatus core_get_event_indicators(CoreInstance *instance, const char *function, size_t ni);
CoreStatus core_counts(CoreInstance *instance, const char *function, size_t *count, size_t value);

/* FMU states: only pointers this instance handed out are accepted (compared, never followed). */
CoreStatus core_get_state(CoreInstance *instance, const char *function, void **state);
CoreStatus core_set_state(CoreInstance *instance, const char *function, const void *state);
CoreStatus core_free_state(CoreInstance *instance, const char *function, void **state);
CoreStatus core_state_size(CoreInstance *instance, const char *function, const void *state, size_t *size);
CoreStatus core_serialize_state(CoreInstance *instance, const char *function, const void *state,
                                unsigned char bytes[], size_t size);
CoreStatus core_deserialize_state(CoreInstance *instance, const char *function, const unsigned char bytes[],
                                  size_t size, void **state);

/* FMI 2's status queries: CORE_OK when the wrapper may fill in *value (the kind asked is
 * provided), CORE_DISCARD (logged) when it is not, CORE_ERROR for a call out of sequence or NULL. */
CoreStatus core_status_query(CoreInstance *instance, const char *function, const void *value, bool provided,
                             int kind);
/* An optional capability this FMU does not declare. */
CoreStatus core_unsupported(CoreInstance *instance, const char *function);

#endif
