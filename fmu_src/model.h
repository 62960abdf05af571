/* The model behind every FMI wrapper: variables, validation, planning at initialization and
 * the plant integrated over a communication step. Knows nothing of FMI types. */
#ifndef NH_MODEL_H
#define NH_MODEL_H

#include <stdbool.h>
#include <stddef.h>

#include "integrator.h"
#include "planner.h"
#include "pure_plan.h"
#include "tracking.h"

/* A communication step may need at most this many internal steps of integrator_max_step
 * (guards against a tiny maximum step turning one call into hours). */
#define NH_MAX_SUBSTEPS_PER_CALL 10000000.0

/* Sub-steps shorter than this, relative to the time, take one Euler step (slivers beside a joint). */
#define NH_JOINT_SNAP 1e-9
#define NH_PURE_SNAP 1e-13 /* the same for a homing route's motions (deviation mode), about 450 ulps */

typedef enum { NH_OK = 0, NH_WARNING, NH_ERROR } ModelStatus;

/* The outputs that cost more than a copy, by what they need: after a step they are computed when
 * read, so a master that reads a few outputs at every step (the plant and the controller's, say)
 * does not pay for the rest. */
typedef enum {
    NH_OUTPUTS_PLAN = 1,        /* z1..z(N+1), theta1_plan.., u1_command, u2_command: the route at the time */
    NH_OUTPUTS_CHAINED = 2,     /* z1_plant..: the plant's chained coordinates */
    NH_OUTPUTS_DET = 4,         /* controllability_det */
    NH_OUTPUTS_DERIVATIVES = 8, /* der(phi), der(theta1)..: Eq. 2 under the current speeds */
    NH_OUTPUTS_ALL = 15
} OutputGroup;

typedef struct {
    /* Values indexed by value reference; nh_variables[vr].type says which array is live. */
    double real[VR_COUNT];
    int integer[VR_COUNT];
    bool boolean[VR_COUNT];
    double time;       /* current simulation time */
    double start_time; /* plan time 0 */
    double q[NH_STATES];
    Route plan;       /* a polynomial route; for a homing route, its summary (outcome) alone */
    bool pure;        /* the plan in force is pure_plan, a homing route (pure_plan.h) */
    PurePlan pure_plan;
    PureCursor pure_cursor; /* where the planned configuration was last evaluated (a cache) */
    bool plan_usable; /* converged and feasible: planned mode may drive the plant */
    AdaptiveStepper stepper;
    Tracker tracker; /* closed-loop execution, in the tracking input modes */
    /* Planned mode: the plant runs ahead on its own integrator steps (those of the plan's
     * verification) and is sampled at the communication points by dense output, so every
     * communication grid sees the same trajectory. ahead is the state at dense.t1. */
    bool running_ahead;
    DenseStep dense;
    double ahead[NH_STATES];
    double last_step; /* the last communication step, s (0 before the first) */
    unsigned stale_outputs; /* OutputGroup bits not computed since the last step */
} ModelData;

/* Whether restored bytes can be a model at all: counts and indices within their arrays, the
 * enumerations known, times and the plant state finite. A saved state passes; garbage that
 * kept the header intact must not make the model read out of bounds. */
bool nh_model_consistent(const ModelData *m);

/* All values back to their start values from variables.toml. */
void nh_model_reset(ModelData *m);

/* Validate one value before it is stored; on failure the message names it and the range. */
ModelStatus nh_model_check_real(ValueReference vr, double value, char *message, size_t size);
ModelStatus nh_model_check_integer(ValueReference vr, int value, char *message, size_t size);

/* Validate every parameter, plan, and put the plant at the start configuration. NH_WARNING
 * when the plan did not converge or leaves the domain (the plant then holds still). log (the
 * caller's, NULL: none; not part of the model's state) gets the plan's verifying integration,
 * which planned-mode stepping then replays instead of integrating again (the same steps: the
 * results are the same to the bit). work (NULL: none, then no homing routes): the homing
 * planner's working space, the caller's like the log. */
ModelStatus nh_model_initialize(ModelData *m, StepLog *log, HomingWork *work, double start_time, char *message,
                                size_t size);

/* Advance the plant from m->time over h (> 0) and refresh the outputs. log: as given to
 * nh_model_initialize, or NULL; a step is replayed from it only where the model is exactly where
 * the logged step starts (time, state, step proposal, first-same-as-last derivative). The caller
 * sets log->usable to 0 when it restores another state. */
ModelStatus nh_model_step(ModelData *m, StepLog *log, double h, char *message, size_t size);

/* Eq. 2 at the model's time and plant state, under the current motor speeds. */
void nh_model_derivatives(const ModelData *m, double dq[NH_STATES]);

/* The next time the plant's inputs jump (the end of the horizon in planned mode), if any. */
bool nh_model_next_event(const ModelData *m, double *time);

/* Recompute every output from the plant state and the plan at m->time. */
void nh_model_update_outputs(ModelData *m);

/* After a step: the outputs that are copies now, the OutputGroup ones marked stale. */
void nh_model_update_cheap_outputs(ModelData *m);

/* Compute the stale groups that the given value references belong to (before they are read). */
void nh_model_refresh_outputs(ModelData *m, const unsigned vr[], size_t nvr);

#endif
