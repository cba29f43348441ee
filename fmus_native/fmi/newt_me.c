/* newt_me.c - the version-neutral Model Exchange core of the FMI layer: continuous states,
 * their derivatives, event indicators and the event update over the same model as the
 * co-simulation step (see newt_model.h, "Model Exchange"). The FMI 2.0 and FMI 3.0 entry
 * points (newt_fmi2.c, newt_fmi3.c) check the state of each call and call these.
 *
 * The states and the derivatives are variables the model's evaluation writes (the
 * declaration's STATES): an evaluation after new inputs, time or states brings both up to
 * date (nl_refresh), so a derivative is the same expression as the output that names it and
 * the NaN/Inf guard covers it. A co-simulation instance never enters Event Mode or
 * Continuous-Time Mode, so every call here is refused there by the state check. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf instead of msvcrt's */
#endif

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "newt_layer.h"

#if MODEL_NX > 0
static const int STATE_VRS[MODEL_NX] = {NEWT_STATE_VRS};
static const int DERIVATIVE_VRS[MODEL_NX] = {NEWT_DERIVATIVE_VRS};
static const double NOMINALS[MODEL_NX] = {NEWT_STATE_NOMINALS};
#endif

/* the array argument of a vector call: not NULL and exactly the declared length */
static NlStatus check_vector(NewtInstance *inst, const char *fname, const void *v, size_t n,
                             size_t want, const char *what)
{
    if (n != want)
        return nl_fail(inst, "%s: %s = %lu, but " MODEL_NAME " has %lu", fname,
                       what, (unsigned long)n, (unsigned long)want);
    if (n && !v) return nl_fail(inst, "%s: argument '%s' must not be NULL", fname, "values");
    return NL_OK;
}

/* ExitInitializationMode: as in co-simulation, then Event Mode */
NlStatus nl_me_exit_initialization(NewtInstance *inst)
{
    NlStatus status = nl_exit_initialization(inst);
    if (status == NL_OK) inst->layer->st = S_EVENT;
    return status;
}

NlStatus nl_me_set_time(NewtInstance *inst, const char *fname, double t)
{
    char a[32];
    if (!isfinite(t))
        return nl_fail(inst, "%s: time = %s s is invalid: must be finite", fname,
                       newt_repr(t, a));
    inst->time = t;
    model_set_time(inst, t);
    inst->layer->dirty = 1;
    return NL_OK;
}

NlStatus nl_me_set_states(NewtInstance *inst, const char *fname, const double x[], size_t nx)
{
    NlStatus status = check_vector(inst, fname, x, nx, MODEL_NX, "nx");
    size_t k;
    char a[32];
    if (status != NL_OK) return status;
    for (k = 0; k < nx; k++)
        if (!isfinite(x[k]))
#if MODEL_NX > 0
            return nl_fail(inst, "%s: state '%s' = %s is invalid: must be finite", fname,
                           VARS[STATE_VRS[k]].name, newt_repr(x[k], a));
#else
            return nl_fail(inst, "%s: %s", fname, newt_repr(x[k], a)); /* unreachable */
#endif
    if (nx) model_set_states(inst, x);
    inst->layer->dirty = 1;
    return NL_OK;
}

/* the states or the derivatives (vrs) after an evaluation of the current values */
static NlStatus get_evaluated(NewtInstance *inst, const char *fname, double out[], size_t n,
                              const int *vrs)
{
    NlStatus status = check_vector(inst, fname, out, n, MODEL_NX, "nx");
    size_t k;
    if (status != NL_OK) return status;
    status = nl_refresh(inst, fname);
    if (status > NL_WARNING) return status;
    for (k = 0; k < n; k++) out[k] = inst->r[vrs[k]];
    return status;
}

NlStatus nl_me_get_states(NewtInstance *inst, const char *fname, double x[], size_t nx)
{
#if MODEL_NX > 0
    return get_evaluated(inst, fname, x, nx, STATE_VRS);
#else
    return get_evaluated(inst, fname, x, nx, NULL);
#endif
}

NlStatus nl_me_get_derivatives(NewtInstance *inst, const char *fname, double dx[], size_t nx)
{
#if MODEL_NX > 0
    return get_evaluated(inst, fname, dx, nx, DERIVATIVE_VRS);
#else
    return get_evaluated(inst, fname, dx, nx, NULL);
#endif
}

NlStatus nl_me_get_nominals(NewtInstance *inst, const char *fname, double x[], size_t nx)
{
    NlStatus status = check_vector(inst, fname, x, nx, MODEL_NX, "nx");
    size_t k;
    if (status != NL_OK) return status;
#if MODEL_NX > 0
    for (k = 0; k < nx; k++) x[k] = NOMINALS[k];
#else
    (void)k;
#endif
    return NL_OK;
}

NlStatus nl_me_get_event_indicators(NewtInstance *inst, const char *fname, double z[],
                                    size_t nz)
{
    NlStatus status = check_vector(inst, fname, z, nz, MODEL_NZ, "ni");
    char a[32];
    size_t k;
    if (status != NL_OK) return status;
    status = nl_refresh(inst, fname); /* in Initialization Mode (FMI 3.0) this builds the model */
    if (status > NL_WARNING || nz == 0) return status;
    if (!inst->layer->built) /* an instance never initialised: its error state, or parameters
                                Initialization Mode cannot build the model with yet */
        return nl_fail(inst, "%s: the event indicators are not defined before the "
                       "initialisation", fname);
    model_event_indicators(inst, z);
    for (k = 0; k < nz; k++)
        if (!isfinite(z[k]))
            return nl_fail(inst, "%s: event indicator %lu = %s is not finite", fname,
                           (unsigned long)k, newt_repr(z[k], a));
    return status;
}

/* The event update: the model switches what the event switches; the outputs are evaluated
 * again (a failure leaves values and state as before the call). */
NlStatus nl_me_update(NewtInstance *inst, const char *fname, int *states_changed,
                      double *next_time)
{
    struct NewtLayer *L = inst->layer;
    NlStatus status = nl_refresh(inst, fname);
    if (status > NL_WARNING) return status;
    *states_changed = 0;
    *next_time = INFINITY;
    nl_save_values(inst);
    L->msg[0] = '\0';
    if (model_event_update(inst, states_changed, next_time) != 0 || nl_evaluate(inst) != 0) {
        nl_restore_values(inst);
        if (!L->msg[0]) snprintf(L->msg, MSG_SIZE, "the model failed without a message");
        return nl_fail(inst, "%s: the event update at t = %.17g s failed: %s", fname,
                       inst->time, L->msg);
    }
    return NL_OK;
}

double nl_me_indicator(NewtInstance *inst, size_t k)
{
    double z[MODEL_NZ > 0 ? MODEL_NZ : 1];
    size_t nz = MODEL_NZ; /* a variable: no "always true" comparison for MODEL_NZ = 0 */
    if (k >= nz || !inst->layer->built) return 0.0;
    model_event_indicators(inst, z);
    return z[k];
}
