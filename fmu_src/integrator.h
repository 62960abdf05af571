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

/* The state at t in [dense->t0, dense->t1], for a step with has_interpolant. */
void nh_dense_evaluate(const DenseStep *dense, double t, double *x);

#endif
