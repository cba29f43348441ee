/* newt_checks.c - see newt_checks.h */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 %g ("1e-05"), not msvcrt's ("1e-005") */
#endif
#include "newt_checks.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

int newt_param_error(NewtInstance *inst, const char *name, double value, const char *unit,
                     const char *reason_fmt, ...)
{
    char buf[32], reason[256];
    va_list ap;
    va_start(ap, reason_fmt);
    vsnprintf(reason, sizeof reason, reason_fmt, ap);
    va_end(ap);
    newt_error(inst, "parameter '%s' = %s%s%s is invalid: %s", name, newt_repr(value, buf),
               unit[0] ? " " : "", unit, reason);
    return -1;
}

int newt_check_finite(NewtInstance *inst, const char *name, double v, const char *unit)
{
    return isfinite(v) ? 0 : newt_param_error(inst, name, v, unit, "must be finite");
}

int newt_check_positive(NewtInstance *inst, const char *name, double v, const char *unit,
                        int allow_zero)
{
    if (newt_check_finite(inst, name, v, unit))
        return -1;
    if (allow_zero ? v < 0.0 : v <= 0.0)
        return newt_param_error(inst, name, v, unit,
                                allow_zero ? "must be >= 0" : "must be > 0");
    return 0;
}

int newt_lift_off_substeps(NewtInstance *inst, double dt, double detect_dt, int max_substeps,
                           double *n)
{
    double q = dt / detect_dt - 1e-9;
    if (!(q <= max_substeps)) { /* NaN too */
        char need[400];         /* up to 309 digits */
        if (isfinite(q))
            snprintf(need, sizeof need, "%.0f", ceil(q)); /* Python's int: exact digits */
        else
            newt_repr(q, need);
        newt_error(inst, "a step of %g s needs %s contact-detection sub-steps of detect_dt = "
                   "%g s; at most %d per step with tyre_lift_off (steps <= %g s)", dt, need,
                   detect_dt, max_substeps, max_substeps * detect_dt);
        return -1;
    }
    *n = ceil(q) < 1.0 ? 1.0 : ceil(q);
    return 0;
}

int newt_too_many_resolves(NewtInstance *inst, int limit, double dt)
{
    newt_error(inst, "more than %d sub-steps with a contact change in a step of %g s with "
               "tyre_lift_off: use shorter steps", limit, dt);
    return -1;
}

int newt_too_many_switches(NewtInstance *inst, int limit, double dt)
{
    newt_error(inst, "more than %d contact switches in a step of %g s with tyre_lift_off: use "
               "shorter steps", limit, dt);
    return -1;
}
