/* One communication step of K co-simulation FMU instances in one call: for every active instance, set its two
 * inputs, doStep, read its Real outputs and (if any) its Boolean outputs, through the FMU's own FMI entry points.
 *
 * The instances are created and initialised by the caller (FMPy); this file only loops over the per-step calls
 * so that a batch of K landings pays one call from Python per step instead of 3 K. Each instance comes with its
 * own entry points (instances of one FMU loaded from two extracted copies have two sets). Instance i's inputs are
 * u[i * n_in ...], its outputs land in y[i * n_out ...] and b[i * n_bool ...]; status[i] is 0 when every call
 * returned fmiOK or fmiWarning, else (call << 8) | the FMI status of the first call that did not, with call
 * 1 set, 2 doStep, 3 get Real, 4 get Boolean, 5 doStep asked to terminate (FMI 3). An instance that fails is
 * marked inactive (active[i] = 0) and not called again; the function returns the number that failed. Instance i
 * steps from its own time t[i] (the landings of a batch start at different steps) by h. */

#include <stddef.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define EXPORT __attribute__((visibility("default")))

enum { CALL_SET = 1, CALL_STEP = 2, CALL_GET_REAL = 3, CALL_GET_BOOL = 4, CALL_TERMINATE = 5 };

static int failed(int call, int fmi_status) { return (call << 8) | fmi_status; }

/* fmiOK = 0 and fmiWarning = 1 in both versions: a warning is logged by the instance's logger and goes on */
static int bad(int fmi_status) { return fmi_status > 1; }

EXPORT size_t slopeland_batch_step_fmi2(
    size_t k, void *const *instances, unsigned char *active, int *status,
    fmi2SetRealTYPE *const *set_real, fmi2DoStepTYPE *const *do_step, fmi2GetRealTYPE *const *get_real,
    fmi2GetBooleanTYPE *const *get_bool,
    const fmi2ValueReference *vr_in, size_t n_in, const double *u, const double *t, double h,
    const fmi2ValueReference *vr_out, size_t n_out, double *y,
    const fmi2ValueReference *vr_bool, size_t n_bool, fmi2Boolean *b) {
    size_t n_failed = 0;
    for (size_t i = 0; i < k; ++i) {
        if (!active[i]) continue;
        fmi2Component c = instances[i];
        int s, code = 0;
        if (bad(s = set_real[i](c, vr_in, n_in, u + i * n_in))) code = failed(CALL_SET, s);
        else if (bad(s = do_step[i](c, t[i], h, fmi2True))) code = failed(CALL_STEP, s);
        else if (bad(s = get_real[i](c, vr_out, n_out, y + i * n_out))) code = failed(CALL_GET_REAL, s);
        else if (n_bool && bad(s = get_bool[i](c, vr_bool, n_bool, b + i * n_bool))) code = failed(CALL_GET_BOOL, s);
        status[i] = code;
        if (code) {
            active[i] = 0;
            ++n_failed;
        }
    }
    return n_failed;
}

EXPORT size_t slopeland_batch_step_fmi3(
    size_t k, void *const *instances, unsigned char *active, int *status,
    fmi3SetFloat64TYPE *const *set_real, fmi3DoStepTYPE *const *do_step, fmi3GetFloat64TYPE *const *get_real,
    fmi3GetBooleanTYPE *const *get_bool,
    const fmi3ValueReference *vr_in, size_t n_in, const double *u, const double *t, double h,
    const fmi3ValueReference *vr_out, size_t n_out, double *y,
    const fmi3ValueReference *vr_bool, size_t n_bool, fmi3Boolean *b) {
    size_t n_failed = 0;
    for (size_t i = 0; i < k; ++i) {
        if (!active[i]) continue;
        fmi3Instance c = instances[i];
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t[i];
        int s, code = 0;
        if (bad(s = set_real[i](c, vr_in, n_in, u + i * n_in, n_in))) code = failed(CALL_SET, s);
        else if (bad(s = do_step[i](c, t[i], h, fmi3True, &event, &terminate, &early, &last))) code = failed(CALL_STEP, s);
        else if (terminate) code = failed(CALL_TERMINATE, s);
        else if (bad(s = get_real[i](c, vr_out, n_out, y + i * n_out, n_out))) code = failed(CALL_GET_REAL, s);
        else if (n_bool && bad(s = get_bool[i](c, vr_bool, n_bool, b + i * n_bool, n_bool)))
            code = failed(CALL_GET_BOOL, s);
        status[i] = code;
        if (code) {
            active[i] = 0;
            ++n_failed;
        }
    }
    return n_failed;
}
