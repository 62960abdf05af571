/* A batch of cases through one FMI 2 co-simulation instance, natively.
 *
 * A case is a dozen FMI calls and more: reset, set the parameters, initialize (the FMU plans and
 * verifies), read the plan, then step through its communication points reading the outputs at
 * each (a summary-only case: one step over the horizon).
 * From Python each call costs about a microsecond of ctypes and list handling, and the lists
 * and arrays around them as much again: together more than a quarter of a case. This makes
 * the same calls, in the same order, through the loaded FMU's function pointers, for every
 * case of a batch. It knows nothing of the model: any FMI 2 CS FMU works. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */

#include <stddef.h>
#include <time.h>

typedef unsigned int ValueReference;
typedef int (*PlainFunction)(void *component);
typedef int (*SetupFunction)(void *component, int tolerance_defined, double tolerance, double start_time,
                             int stop_time_defined, double stop_time);
typedef int (*SetRealFunction)(void *component, const ValueReference vr[], size_t nvr, const double value[]);
typedef int (*SetIntegerFunction)(void *component, const ValueReference vr[], size_t nvr, const int value[]);
typedef int (*GetRealFunction)(void *component, const ValueReference vr[], size_t nvr, double value[]);
typedef int (*GetIntegerFunction)(void *component, const ValueReference vr[], size_t nvr, int value[]);
typedef int (*DoStepFunction)(void *component, double current, double step, int no_set_prior);

#define FMI2_ERROR 3
#define FMI2_FATAL 4

#if defined(_WIN32)
#define NH_EXPORT __declspec(dllexport)
#else
#define NH_EXPORT __attribute__((visibility("default")))
#endif

/* The FMU's functions, in the order of CASE_CALLS below. */
typedef struct {
    PlainFunction reset;
    SetRealFunction set_real;
    SetIntegerFunction set_integer;
    SetupFunction setup_experiment;
    PlainFunction enter_initialization;
    PlainFunction exit_initialization;
    GetRealFunction get_real;
    GetIntegerFunction get_integer;
    GetIntegerFunction get_boolean; /* fmi2Boolean is an int */
    DoStepFunction do_step;
    PlainFunction terminate;
} CaseFunctions;

/* Which call of a case failed (CaseBatch.failed_call): Python names them for the message. */
enum {
    CALL_RESET,
    CALL_SET_REAL,
    CALL_SET_INTEGER,
    CALL_SETUP_EXPERIMENT,
    CALL_ENTER_INITIALIZATION,
    CALL_EXIT_INITIALIZATION,
    CALL_GET_REAL,
    CALL_GET_INTEGER,
    CALL_GET_BOOLEAN,
    CALL_DO_STEP,
    CALL_TERMINATE,
    CALL_NONE = -1
};

/* Case i's inputs are row i of each input table, its results row i of each output table. */
typedef struct {
    size_t count;
    const ValueReference *real_vr; /* parameters set by one fmi2SetReal and one fmi2SetInteger */
    size_t reals;
    const double *real_values; /* count x reals */
    const ValueReference *integer_vr;
    size_t integers;
    const int *integer_values;   /* count x integers */
    const double *stop_times;    /* count: each case's stop time (fmi2SetupExperiment) */
    const double *times;         /* count x points: each case's communication points, from 0 */
    size_t points;
    const ValueReference *plan_real_vr; /* read after initialization */
    size_t plan_reals;
    double *plan_real_values; /* count x plan_reals */
    const ValueReference *plan_integer_vr;
    size_t plan_integers;
    int *plan_integer_values;
    const ValueReference *plan_boolean_vr;
    size_t plan_booleans;
    int *plan_boolean_values;
    const ValueReference *output_vr; /* read at every communication point */
    size_t outputs;
    double *samples;   /* count x points x (1 + outputs): each row the time, then the outputs */
    int *statuses;     /* count: the worst status of the case's calls */
    int *failed_call;  /* count: the call that returned an error (CALL_NONE if none) */
    double *seconds;   /* count: the case's calls, wall time */
    int *cursor;       /* the case being run, for the logger callback to file messages under */
} CaseBatch;

static double now(void) {
    struct timespec clock;
    clock_gettime(CLOCK_MONOTONIC, &clock);
    return (double)clock.tv_sec + 1e-9 * (double)clock.tv_nsec;
}

/* One case's calls; returns its worst status (an error: failed_call says which). */
static int run_case(const CaseFunctions *f, void *c, const CaseBatch *b, size_t i, int reset, int *failed_call) {
    int worst = 0, status = 0;
    const double *times = b->times + i * b->points;
    double *row = b->samples + i * b->points * (1 + b->outputs);
#define CALL(which, expression)                         \
    do {                                                \
        status = (expression);                          \
        if (status > worst) worst = status;             \
        if (status >= FMI2_ERROR) {                     \
            *failed_call = (which);                     \
            return worst;                               \
        }                                               \
    } while (0)
    *failed_call = CALL_NONE;
    if (reset) CALL(CALL_RESET, f->reset(c));
    if (b->reals) CALL(CALL_SET_REAL, f->set_real(c, b->real_vr, b->reals, b->real_values + i * b->reals));
    if (b->integers) {
        CALL(CALL_SET_INTEGER, f->set_integer(c, b->integer_vr, b->integers, b->integer_values + i * b->integers));
    }
    CALL(CALL_SETUP_EXPERIMENT, f->setup_experiment(c, 0, 0.0, 0.0, 1, b->stop_times[i]));
    CALL(CALL_ENTER_INITIALIZATION, f->enter_initialization(c));
    CALL(CALL_EXIT_INITIALIZATION, f->exit_initialization(c));
    CALL(CALL_GET_REAL, f->get_real(c, b->plan_real_vr, b->plan_reals, b->plan_real_values + i * b->plan_reals));
    CALL(CALL_GET_INTEGER,
         f->get_integer(c, b->plan_integer_vr, b->plan_integers, b->plan_integer_values + i * b->plan_integers));
    CALL(CALL_GET_BOOLEAN,
         f->get_boolean(c, b->plan_boolean_vr, b->plan_booleans, b->plan_boolean_values + i * b->plan_booleans));
    for (size_t j = 0; j < b->points; j++, row += 1 + b->outputs) {
        if (j > 0) CALL(CALL_DO_STEP, f->do_step(c, times[j - 1], times[j] - times[j - 1], 1));
        row[0] = times[j];
        CALL(CALL_GET_REAL, f->get_real(c, b->output_vr, b->outputs, row + 1));
    }
    CALL(CALL_TERMINATE, f->terminate(c));
#undef CALL
    return worst;
}

/* Run the batch's cases in order; the first is reset first if `reset_first` (the instance has
 * run a case before), every later one always. A case whose call fails is left there and the
 * next one goes on (it begins with a reset), except after a fatal status, which ends the batch.
 * Returns how many cases ran (their statuses are set). */
NH_EXPORT size_t nh_run_case_batch(const CaseFunctions *functions, void *component, int reset_first,
                                   const CaseBatch *batch) {
    for (size_t i = 0; i < batch->count; i++) {
        *batch->cursor = (int)i;
        double started = now();
        int status = run_case(functions, component, batch, i, i > 0 || reset_first, &batch->failed_call[i]);
        batch->seconds[i] = now() - started;
        batch->statuses[i] = status;
        if (status >= FMI2_FATAL) {
            *batch->cursor = -1;
            return i + 1;
        }
    }
    *batch->cursor = -1;
    return batch->count;
}
