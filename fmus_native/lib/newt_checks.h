/* newt_checks.h - parameter checks of newt_physics/errors.py with the same ParameterError
 * text: "parameter 'm_v' = -1.0 kg is invalid: must be > 0" (value as Python's repr, the unit
 * after a space if there is one). Each returns 0, or -1 after newt_error(). */
#ifndef NEWT_CHECKS_H
#define NEWT_CHECKS_H

#include "newt_model.h"

/* ParameterError(name, value, reason, unit) with the reason given printf-style (%g prints as
 * Python's :g); always returns -1 */
int newt_param_error(NewtInstance *inst, const char *name, double value, const char *unit,
                     const char *reason_fmt, ...);

/* errors.check_finite */
int newt_check_finite(NewtInstance *inst, const char *name, double v, const char *unit);

/* errors.check_positive: > 0, or >= 0 with allow_zero */
int newt_check_positive(NewtInstance *inst, const char *name, double v, const char *unit,
                        int allow_zero);

/* errors.lift_off_substeps: *n = sub-steps of at most detect_dt for a lift-off step of dt; -1
 * after newt_error beyond max_substeps (NaN too) */
int newt_lift_off_substeps(NewtInstance *inst, double dt, double detect_dt, int max_substeps,
                           double *n);

/* errors.too_many_resolves / too_many_switches (WorkLimitError texts); always return -1 */
int newt_too_many_resolves(NewtInstance *inst, int limit, double dt);
int newt_too_many_switches(NewtInstance *inst, int limit, double dt);

#endif
