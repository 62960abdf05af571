/* Adaptive Dormand-Prince 8(5,3) (DOP853) for the plant: error-controlled steps, so the smooth
 * parts of a plan take few steps and the fast start of joint 1 takes many. */
#ifndef NH_INTEGRATOR_H
#define NH_INTEGRATOR_H

#define NH_MAX_STATES 16

typedef void (*DerivativeFunction)(void *context, double t, const double *x, double *dx);

typedef struct {
    double tolerance; /* per-component error bound: tolerance * (1 + |x_i|) */
    double max_step;  /* no internal step is longer than this */
    double next_step; /* the controller's proposal, carried from one call to the next (0: none) */
    long steps;       /* accepted steps since the last reset */
    long rejected;    /* rejected step attempts since the last reset */
    double reached;   /* the time of the last accepted step */
    long max_attempts; /* step attempts allowed per call (0: NH_MAX_STEP_ATTEMPTS, never more) */
} AdaptiveStepper; /* plain data: it is part of a saved (serialized) FMU state */

/* Called with the context after every accepted step: the steps crowd where the solution moves
 * fast, which is where an observer wants to look. */
typedef void (*StepObserver)(void *context, double t, const double *x);

/* At most this many step attempts in one call: a path that grazes a singularity (u2 ~ 1 /
 * (s1 s2 s3)) would otherwise shrink the steps until the call runs for hours. */
#define NH_MAX_STEP_ATTEMPTS 2000000L

/* Advance x (n states) from t over `duration` exactly (the last step is shortened to land on
 * t + duration). Returns 0, or -1 if the step size collapsed or the attempts ran out (the
 * solution is not smooth enough for the tolerance; x is then left at the last accepted point).
 * observer may be NULL. */
int nh_dopri_advance(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                     void *context, int n, double t, double duration, double *x);

/* An accepted step of nh_dopri_advance as a later run of nh_dopri_step over the same span
 * would take it (the same steps to the bit): its stages K[0..12] (K[12], the end derivative,
 * starts the next step), so that replaying it costs only the continuous extension, and only
 * where a sample falls inside. A plan's verification logs its steps and planned-mode stepping
 * replays them: the plant is integrated once. Plain data. */
#define NH_LOGGED_STAGES 13
typedef struct {
    double t0, step;      /* the step spans [t0, t0 + step], or [t0, end] for the call's last */
    double end;           /* the call's end */
    int first;            /* the call's first step (its K[0] evaluated afresh) */
    int last;             /* the step landed on the call's end (the next call starts afresh) */
    double proposal_in;   /* the stepper's proposal before the step (next_step; 0: none) */
    double proposal;      /* the controller's next step after it */
    long rejected;        /* attempts rejected before it was accepted */
    double x[NH_MAX_STATES], x_new[NH_MAX_STATES];
    double k[NH_LOGGED_STAGES][NH_MAX_STATES];
} LoggedStep;

/* Room for `capacity` steps (the caller's memory). count: the steps logged; once more were
 * taken than there is room for, overflowed is set and the log is incomplete (not to replay). */
typedef struct {
    int capacity;
    int count;
    int overflowed;
    int usable;  /* the owner's judgement: the log holds the steps of the plan in force */
    LoggedStep *steps;
} StepLog;

/* nh_dopri_advance, appending every accepted step to log (NULL: none). */
int nh_dopri_advance_logged(AdaptiveStepper *stepper, DerivativeFunction f, StepObserver observer,
                            void *context, int n, double t, double duration, double *x, StepLog *log);

/* Told, before each step attempt, the times at which the attempt evaluates f, in that order
 * (count of them: the stages t + c_s h, then t + h): a derivative whose inputs depend on time
 * alone can compute them for all the stages at once. */
typedef void (*StageTimes)(void *context, const double *times, int count);

/* nh_dopri_advance_logged with stage_times (NULL: none) told before each attempt. */
int nh_dopri_advance_staged(AdaptiveStepper *stepper, DerivativeFunction f, StageTimes stage_times,
                            StepObserver observer, void *context, int n, double t, double duration, double *x,
                            StepLog *log);

/* One accepted step with what it takes to interpolate inside it (DOP853's continuous extension,
 * order 7): plain data, part of a saved FMU state. */
typedef struct {
    double t0, h, t1; /* the step spans [t0, t1]; t1 = t0 + h but for a step landing on its end */
    int n;
    int has_end_derivative; /* end_derivative may start the next step (first same as last) */
    int has_interpolant;    /* coefficients hold the extension (a sample falls inside the step) */
    double coefficients[8][NH_MAX_STATES];
    double end_derivative[NH_MAX_STATES];
} DenseStep;

/* One accepted step from (t, x), the last one landing on `end` exactly, with the controller of
 * nh_dopri_advance: a run of these calls takes the steps that nh_dopri_advance takes from t to
 * end, whatever times the caller samples in between. fresh: t is where the inputs may have
 * jumped (a segment's start). x becomes the state at dense->t1. A step that ends after `sample`
 * gets its interpolant (three more derivative evaluations; dense->has_interpolant); pass
 * INFINITY where nothing inside will be sampled. Returns 0, or -1 as nh_dopri_advance. */
int nh_dopri_step(AdaptiveStepper *stepper, DerivativeFunction f, void *context, int n, double t, double end,
                  int fresh, double sample, double *x, DenseStep *dense);

/* What nh_dopri_step from t does for the step `logged` (which starts at t), without taking it
 * again: x becomes its end state, dense and the stepper as nh_dopri_step leaves them (the
 * extension, three evaluations of f, only if the step ends after `sample`). */
void nh_dopri_replay(const LoggedStep *logged, AdaptiveStepper *stepper, DerivativeFunction f, void *context,
                     int n, double t, double sample, double *x, DenseStep *dense);

/* The state at t in [dense->t0, dense->t1], for a step with has_interpolant. */
void nh_dense_evaluate(const DenseStep *dense, double t, double *x);

#endif
