/* Adaptive Dormand-Prince 5(4) for the plant: error-controlled steps, so the smooth parts of
 * a plan take few steps and the fast start of joint 1 takes many. */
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

#endif
