/* newt_values.c - the checks of get/set (variability and causality rules), (re)building the
 * model's cache, evaluating outputs with the NaN/Inf guard. Part of the version-neutral FMI
 * layer; the entry points (newt_fmi2.c, newt_fmi3.c) copy the values in their own types. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf instead of msvcrt's */
#endif

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "newt_layer.h"

/* ---- values ------------------------------------------------------------------------------- */

void nl_input_summary(NewtInstance *inst, char *out, size_t n)
{
    char v[64];
    size_t o = 0;
    int k, first = 1;
    out[0] = '\0';
    for (k = 0; k < NVARS && o + 1 < n; k++) {
        const NewtVariable *var = &VARS[k];
        const char *txt;
        char sbuf[256];
        if (var->causality != NEWT_INPUT) continue;
        switch (var->type) {
        case NEWT_REAL: txt = newt_repr(inst->r[k], v); break;
        case NEWT_INTEGER: sprintf(v, "%d", inst->i[k]); txt = v; break;
        case NEWT_BOOLEAN: txt = inst->i[k] ? "True" : "False"; break;
        default: txt = newt_repr_str(inst->s[k], sbuf, sizeof sbuf); break;
        }
        o += (size_t)snprintf(out + o, n - o, "%s%s = %s", first ? "" : ", ", var->name, txt);
        first = 0;
        if (o >= n) o = n - 1;
    }
}

/* Every Real output and calculated parameter finite, else newt_error naming the first. */
int nl_check_outputs(NewtInstance *inst)
{
    int k;
    for (k = 0; k < NVARS; k++) {
        const NewtVariable *var = &VARS[k];
        if (var->type == NEWT_REAL && var->causality != NEWT_PARAMETER &&
            var->causality != NEWT_INPUT && !isfinite(inst->r[k])) {
            char v[32], inputs[1024];
            nl_input_summary(inst, inputs, sizeof inputs);
            newt_error(inst, "output '%s' = %s is not finite (inputs: %s)", var->name,
                       newt_repr(inst->r[k], v), inputs);
            return -1;
        }
    }
    return 0;
}

int nl_evaluate(NewtInstance *inst)
{
    return model_evaluate(inst) == 0 && nl_check_outputs(inst) == 0 ? 0 : -1;
}

void nl_save_values(NewtInstance *inst)
{
    struct NewtLayer *L = inst->layer;
    memcpy(L->snap_r, inst->r, sizeof inst->r);
    memcpy(L->snap_i, inst->i, sizeof inst->i);
    if (MODEL_STATE_SIZE) memcpy(L->snap_state, inst->state, MODEL_STATE_SIZE);
}

void nl_restore_values(NewtInstance *inst)
{
    struct NewtLayer *L = inst->layer;
    memcpy(inst->r, L->snap_r, sizeof inst->r);
    memcpy(inst->i, L->snap_i, sizeof inst->i);
    if (MODEL_STATE_SIZE) memcpy(inst->state, L->snap_state, MODEL_STATE_SIZE);
}

int nl_params_equal_built(NewtInstance *inst)
{
    struct NewtLayer *L = inst->layer;
    int k;
    if (!L->built) return 0;
    for (k = 0; k < NVARS; k++) {
        if (VARS[k].causality != NEWT_PARAMETER) continue;
        switch (VARS[k].type) {
        case NEWT_REAL:
            if (memcmp(&inst->r[k], &L->built_r[k], sizeof(double)) != 0) return 0;
            break;
        case NEWT_STRING:
            if (!L->built_s[k] || strcmp(inst->s[k], L->built_s[k]) != 0) return 0;
            break;
        default:
            if (inst->i[k] != L->built_i[k]) return 0;
        }
    }
    return 1;
}

/* newt_fmu_base._check_parameters: every Real parameter finite and within its declared
 * min/max, before the physics (a value outside them is named as itself, not as the overflow it
 * would cause). min = DBL_MIN is newt_fmu_base.POSITIVE (FMI's min is inclusive): "> 0". */
static int check_parameters(NewtInstance *inst)
{
    int k;
    for (k = 0; k < NVARS; k++) {
        const NewtVariable *var = &VARS[k];
        double val = inst->r[k];
        int positive = var->has_min && var->min == DBL_MIN;
        char v[32], lo[32] = "", reason[160];
        if (var->type != NEWT_REAL || var->causality != NEWT_PARAMETER) continue;
        if (isfinite(val) && (!var->has_min || val >= var->min) &&
            (!var->has_max || val <= var->max))
            continue;
        if (positive) snprintf(lo, sizeof lo, "0");
        else if (var->has_min) snprintf(lo, sizeof lo, "%g", var->min);
        if (!isfinite(val))
            snprintf(reason, sizeof reason, "must be finite");
        else if (var->has_max && positive)
            snprintf(reason, sizeof reason, "must lie in (%s, %g]", lo, var->max);
        else if (var->has_max && var->has_min)
            snprintf(reason, sizeof reason, "must lie in [%s, %g]", lo, var->max);
        else if (var->has_max)
            snprintf(reason, sizeof reason, "must be <= %g", var->max);
        else if (positive && val <= 0.0)
            snprintf(reason, sizeof reason, "must be > 0");
        else if (positive)
            snprintf(reason, sizeof reason, "must be > 0 and not subnormal (>= %s)",
                     newt_repr(DBL_MIN, v));
        else
            snprintf(reason, sizeof reason, "must be >= %s", lo);
        newt_error(inst, "parameter '%s' = %s%s%s is invalid: %s", var->name, newt_repr(val, v),
                   strcmp(var->unit, "") && strcmp(var->unit, "1") ? " " : "",
                   strcmp(var->unit, "1") ? var->unit : "", reason);
        return -1;
    }
    return 0;
}

/* the declared bounds checked, model_build and remember for which parameters; -1 with the
 * message in layer->msg */
int nl_build(NewtInstance *inst)
{
    struct NewtLayer *L = inst->layer;
    int k;
    L->built = 0;
    L->msg[0] = '\0';
    if (check_parameters(inst) != 0 || model_build(inst) != 0) {
        if (!L->msg[0]) snprintf(L->msg, MSG_SIZE, "model_build failed");
        return -1;
    }
    for (k = 0; k < NVARS; k++) {
        if (VARS[k].causality != NEWT_PARAMETER) continue;
        L->built_r[k] = inst->r[k];
        L->built_i[k] = inst->i[k];
        if (VARS[k].type == NEWT_STRING) {
            free(L->built_s[k]);
            L->built_s[k] = nl_dup_str(inst->s[k]);
            if (!L->built_s[k]) {
                snprintf(L->msg, MSG_SIZE, "out of memory");
                return -1;
            }
        }
    }
    L->built = 1;
    return 0;
}

/* parameters -> cache, initial state, outputs (newt_fmu_base._initialise) */
int nl_initialise(NewtInstance *inst)
{
    struct NewtLayer *L = inst->layer;
    if (nl_build(inst) != 0) return -1;
    L->msg[0] = '\0';
    model_initial_state(inst);
    if (nl_evaluate(inst) != 0) {
        if (!L->msg[0]) snprintf(L->msg, MSG_SIZE, "model_evaluate failed");
        return -1;
    }
    return 0;
}

/* Outputs up to date before a get (newt_fmu_base._refresh). Warning: in initialization mode
 * the parameters cannot be evaluated (yet); Error: evaluation after new inputs failed. */
NlStatus nl_refresh(NewtInstance *inst, const char *fname)
{
    struct NewtLayer *L = inst->layer;
    if (!L->dirty || L->st == S_ERROR || L->st == S_INST) return NL_OK;
    nl_save_values(inst);
    L->dirty = 0;
    if (L->st == S_INIT) {
        if (nl_initialise(inst) == 0) return NL_OK;
        nl_restore_values(inst);
        nl_log_msg(inst, NL_WARNING, "%s: outputs not available yet: %s", inst->instance_name,
                L->msg);
        return NL_WARNING;
    }
    L->msg[0] = '\0';
    if (nl_evaluate(inst) == 0) return NL_OK;
    nl_restore_values(inst);
    return nl_fail(inst, "%s: evaluating the outputs for the new inputs failed: %s", fname, L->msg);
}

static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};
static const char *CAUSALITY_NAMES[] = {"parameter", "calculatedParameter", "input", "output"};

/* 0 if every vr is a variable of type t that can be read (set = 0) or set now (set = 1). In
 * Instantiated (FMI 3.0 allows a get there) only the variables with a start value can be read:
 * the others have no value before the initialisation. */
static int check_refs(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                      NewtType t, int set)
{
    size_t k;
    for (k = 0; k < nvr; k++) {
        const NewtVariable *v;
        int ok;
        if (NL_HAS_TIME && vr[k] == NL_TIME_VR) {
            if (t == NEWT_REAL && !set) continue;
            nl_fail(inst, "%s: valueReference %u ('time', the independent variable) is not a %s "
                    "%s variable", fname, (unsigned)vr[k], set ? "settable now" : "readable",
                    TYPE_NAMES[t]);
            return -1;
        }
        if (NL_HAS_TIME && vr[k] > NL_TIME_VR && vr[k] <= NL_TIME_VR + MODEL_NZ) {
            /* an event indicator (FMI 3.0 names each by a local variable) */
            if (t == NEWT_REAL && !set && (inst->layer->st & (S_RUNNING | S_ERROR))) continue;
            nl_fail(inst, "%s: valueReference %u (event indicator %u) is not a %s %s variable%s",
                    fname, (unsigned)vr[k], (unsigned)(vr[k] - NL_TIME_VR - 1),
                    set ? "settable now" : "readable", TYPE_NAMES[t],
                    set || t != NEWT_REAL ? "" : " before the initialisation");
            return -1;
        }
        if (vr[k] >= (NlRef)NVARS) {
            nl_fail(inst, "%s: valueReference %u does not exist", fname, (unsigned)vr[k]);
            return -1;
        }
        v = &VARS[vr[k]];
        ok = v->type == t;
        if (ok && set) {
            ok = v->causality == NEWT_INPUT ||
                 (v->causality == NEWT_PARAMETER && !(inst->layer->st & S_RUNNING));
        }
        if (ok && !set && inst->layer->st == S_INST && v->causality != NEWT_INPUT &&
            v->causality != NEWT_PARAMETER) {
            nl_fail(inst, "%s: valueReference %u ('%s', %s %s) has no value before the "
                    "initialisation", fname, (unsigned)vr[k], v->name, TYPE_NAMES[v->type],
                    CAUSALITY_NAMES[v->causality]);
            return -1;
        }
        if (!ok) {
            nl_fail(inst, "%s: valueReference %u ('%s', %s %s) is not a %s %s variable", fname,
                 (unsigned)vr[k], v->name, TYPE_NAMES[v->type], CAUSALITY_NAMES[v->causality],
                 set ? "settable now" : "readable", TYPE_NAMES[t]);
            return -1;
        }
    }
    return 0;
}

NlStatus nl_get_check(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                      const void *value, NewtType t)
{
    if (nvr == 0) return NL_OK;
    NOT_NULL(vr, fname);
    NOT_NULL(value, fname);
    if (check_refs(inst, fname, vr, nvr, t, 0) != 0) return NL_ERROR;
    return nl_refresh(inst, fname);
}

NlStatus nl_set_check(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                      const void *value, NewtType t)
{
    if (nvr == 0) return NL_OK;
    NOT_NULL(vr, fname);
    NOT_NULL(value, fname);
    if (check_refs(inst, fname, vr, nvr, t, 1) != 0) return NL_ERROR;
    inst->layer->dirty = 1; /* the caller copies the values (it cannot fail) */
    return NL_OK;
}

NlStatus nl_set_strings(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                        const char *const value[])
{
    size_t k;
    if (nvr == 0) return NL_OK;
    NOT_NULL(vr, fname);
    NOT_NULL(value, fname);
    if (check_refs(inst, fname, vr, nvr, NEWT_STRING, 1) != 0) return NL_ERROR;
    for (k = 0; k < nvr; k++)
        if (!value[k])
            return nl_fail(inst, "%s: value[%u] must not be NULL", fname, (unsigned)k);
    for (k = 0; k < nvr; k++) {
        char *d = nl_dup_str(value[k]);
        if (!d) return nl_fail(inst, "%s: out of memory", fname);
        free(inst->s[vr[k]]);
        inst->s[vr[k]] = d;
    }
    inst->layer->dirty = 1;
    return NL_OK;
}

/* a get/set of a type the FMU declares no variable of (FMI 3.0's Float32, Int8, ... Binary) */
NlStatus nl_no_such_type(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                         const char *type_name)
{
    if (nvr == 0) return NL_OK;
    NOT_NULL(vr, fname);
    if (NL_HAS_TIME && vr[0] == NL_TIME_VR)
        return nl_fail(inst, "%s: valueReference %u ('time', the independent variable) is not a "
                       "%s variable (the FMU has none)", fname, (unsigned)vr[0], type_name);
    if (vr[0] >= (NlRef)NVARS)
        return nl_fail(inst, "%s: valueReference %u does not exist", fname, (unsigned)vr[0]);
    return nl_fail(inst, "%s: valueReference %u ('%s', %s %s) is not a %s variable (the FMU has "
                   "none)", fname, (unsigned)vr[0], VARS[vr[0]].name, TYPE_NAMES[VARS[vr[0]].type],
                   CAUSALITY_NAMES[VARS[vr[0]].causality], type_name);
}
