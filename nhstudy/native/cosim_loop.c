/* A native co-simulation stepping loop for nhstudy's runner.
 *
 * From Python every FMI call costs about a microsecond of ctypes overhead, which for a
 * 200-point trajectory is more than the FMU's own work. This loop makes the same
 * fmi2DoStep / fmi2GetReal calls, through the function pointers of the loaded FMU, with
 * none of that overhead. It knows nothing of the model: any FMI 2 CS FMU works. */
#include <stddef.h>

typedef int (*DoStepFunction)(void *component, double current, double step, int no_set_prior);
typedef int (*GetRealFunction)(void *component, const unsigned int vr[], size_t nvr,
                               double value[]);

#define FMI2_ERROR 3

#if defined(_WIN32)
#define NH_EXPORT __declspec(dllexport)
#else
#define NH_EXPORT __attribute__((visibility("default")))
#endif

/* Sample the outputs vr[0..width) at times[0], then step to each later time and sample again.
 * Row i of samples (row length stride) receives the values at times[i] from column offset on.
 * Returns the worst status seen, stopping at the first error; *completed counts the rows
 * written. */
NH_EXPORT int nh_cosim_loop(DoStepFunction do_step, GetRealFunction get_real, void *component,
                            const double *times, size_t points, const unsigned int *vr,
                            size_t width, double *samples, size_t stride, size_t offset,
                            size_t *completed) {
    int worst = 0;
    *completed = 0;
    if (points == 0) return worst;
    int status = get_real(component, vr, width, samples + offset);
    if (status > worst) worst = status;
    if (status >= FMI2_ERROR) return worst;
    *completed = 1;
    for (size_t i = 1; i < points; i++) {
        status = do_step(component, times[i - 1], times[i] - times[i - 1], 1);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) return worst;
        status = get_real(component, vr, width, samples + i * stride + offset);
        if (status > worst) worst = status;
        if (status >= FMI2_ERROR) return worst;
        *completed = i + 1;
    }
    return worst;
}
