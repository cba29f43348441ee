/* newt_instance.c - the version-neutral core of the FMI layer: logging, the state check of
 * every call, instantiation, initialisation, stepping and reset. The FMI 2.0 and FMI 3.0
 * entry points (newt_fmi2.c, newt_fmi3.c) are thin wrappers over these functions, so both
 * versions of a twin compute the same bits and say the same things.
 *
 * The model (models/<Model>.c, see newt_model.h) only builds, advances and evaluates; the
 * layer owns everything FMI: the state machine (a call in a state the standard's table does
 * not allow is an error with a message naming the call and the state), argument checks, the
 * NaN/Inf guard on every Real output and calculated parameter, the discarded step that leaves
 * state and outputs unchanged, FMU state get/set/serialize (bitwise), reset and logging.
 * Semantics follow the PythonFMU twin (fmus_src/newt_fmu_base.py) where the standard leaves
 * room, so every set behaves alike.
 *
 * Every error puts the instance into the error state (FMI 2.0's "error", FMI 3.0's
 * "Terminated"): from there only the getters (values for debugging), the FMU state functions
 * (restore an earlier state), reset and free are accepted. No global mutable state: any
 * number of instances per process.
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf instead of msvcrt's */
#endif

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "newt_layer.h"

/* the categories of the modelDescription (build_native.LOG_CATEGORIES; a test compares) */
const char *const NL_CATEGORIES[N_CATEGORIES] = {"logStatusWarning", "logStatusDiscard",
                                                 "logStatusError", "logStatusFatal", "logAll",
                                                 "logCalls"};

/* ---- text and logging ------------------------------------------------------------------- */

char *nl_dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static const char *category_of(NlStatus status)
{
    return status == NL_OK ? "logCalls" : status == NL_WARNING ? "logStatusWarning"
        : status == NL_DISCARD ? "logStatusDiscard" : status == NL_ERROR ? "logStatusError"
        : "logStatusFatal";
}

/* Messages that explain a status other than OK are always reported; OK messages (the call
 * trace) only once logCalls or logAll is named in SetDebugLogging: loggingOn alone does not
 * turn it on (hosts instantiate with loggingOn to see errors; a trace of every call would cost
 * them a callback per call). */
static void vlog(NewtInstance *inst, NlStatus status, const char *fmt, va_list ap)
{
    struct NewtLayer *L = inst->layer;
    char text[MSG_SIZE];
    if (!L->logger) return;
    if (status == NL_OK && !L->category_on[CAT_CALLS] && !L->category_on[CAT_ALL]) return;
    vsnprintf(text, sizeof text, fmt, ap);
    nl_emit(L->logger, L->env, inst->instance_name, status, category_of(status), text);
}

void nl_log_msg(NewtInstance *inst, NlStatus status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, fmt, ap);
    va_end(ap);
}

/* an error before there is an instance (instantiation refused) */
void nl_log_early(NlAnyFn logger, void *env, const char *instance, const char *text)
{
    if (logger) nl_emit(logger, env, instance, NL_ERROR, category_of(NL_ERROR), text);
}

void newt_error(NewtInstance *inst, const char *fmt, ...)
{
    va_list ap;
    if (!inst || !inst->layer) return;
    va_start(ap, fmt);
    vsnprintf(inst->layer->msg, MSG_SIZE, fmt, ap);
    va_end(ap);
}

/* Log "<instance> (<Model>): <message>" (the PythonFMU twin's form), latch the message and
 * enter the error state. */
NlStatus nl_fail(NewtInstance *inst, const char *fmt, ...)
{
    struct NewtLayer *L = inst->layer;
    char text[MSG_SIZE];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    nl_log_msg(inst, NL_ERROR, "%s (%s): %s", inst->instance_name, MODEL_NAME, text);
    free(L->latched);
    L->latched = nl_dup_str(text);
    L->st = S_ERROR;
    return NL_ERROR;
}

NewtInstance *nl_instance_of(void *c)
{
    NewtInstance *inst = (NewtInstance *)c;
    if (!inst || !inst->layer || inst->layer->magic != LAYER_MAGIC) return NULL;
    return inst;
}

/* NULL if c is not a live instance or the call is not allowed in its state (then logged and
 * the instance is in the error state). */
NewtInstance *nl_enter(void *c, const char *fname, int allowed)
{
    NewtInstance *inst = nl_instance_of(c);
    struct NewtLayer *L;
    if (!inst) return NULL;
    L = inst->layer;
    nl_log_msg(inst, NL_OK, "%s (state %s)", fname, nl_state_name(L->st));
    if (!(L->st & allowed)) {
        if (L->st == S_ERROR && L->latched) {
            char *why = nl_dup_str(L->latched);
            nl_fail(inst, "%s is not allowed in state %s (after: %s)", fname,
                    nl_state_name(S_ERROR), why ? why : "");
            free(L->latched);
            L->latched = why; /* keep the root cause */
        } else {
            nl_fail(inst, "%s is not allowed in state %s", fname, nl_state_name(L->st));
        }
        return NULL;
    }
    return inst;
}

NlStatus nl_unsupported(void *c, const char *fname, int allowed, const char *why)
{
    ENTER(fname, allowed);
    return nl_fail(inst, "%s is not supported: %s", fname, why);
}

/* ---- life cycle --------------------------------------------------------------------------- */

static int hex(char ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    ch = (char)(ch | 0x20);
    return ch >= 'a' && ch <= 'f' ? ch - 'a' + 10 : -1;
}

/* file:///C:/x%20y/ -> C:/x y ; file:///tmp/r -> /tmp/r ; other text is taken as a path
 * (percent escapes decoded only in a URI: FMI 2.0 passes a URI, FMI 3.0 a path) */
static char *uri_to_path(const char *uri, int is_uri)
{
    const char *p = uri;
    char *out, *o;
    size_t n;
    if (!uri) return nl_dup_str("");
    if (is_uri && strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) { /* authority: empty or localhost */
            p += 2;
            while (*p && *p != '/') p++;
        }
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') p++; /* /C:/... */
#endif
    }
    out = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
    for (o = out; *p; p++) {
        if (is_uri && *p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            *o++ = (char)(hex(p[1]) * 16 + hex(p[2]));
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = '\0';
    n = strlen(out);
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\')) out[--n] = '\0';
    return out;
}

static void set_start_values(NewtInstance *inst)
{
    int k;
    for (k = 0; k < NVARS; k++) {
        const NewtVariable *v = &VARS[k];
        inst->r[k] = v->type == NEWT_REAL ? v->start : 0.0;
        inst->i[k] = (v->type == NEWT_INTEGER || v->type == NEWT_BOOLEAN) ? (int)v->start : 0;
    }
}

/* start strings into s[] (String variables only; others stay NULL); -1 if out of memory */
static int set_start_strings(NewtInstance *inst)
{
    int k;
    for (k = 0; k < NVARS; k++) {
        if (VARS[k].type != NEWT_STRING) continue;
        free(inst->s[k]);
        inst->s[k] = nl_dup_str(VARS[k].start_string ? VARS[k].start_string : "");
        if (!inst->s[k]) return -1;
    }
    return 0;
}

static void free_block(Block *b)
{
    int k;
    if (!b) return;
    model_free_cache(&b->inst);
    for (k = 0; k < NVARS; k++) {
        free(b->inst.s[k]);
        free(b->layer.built_s[k]);
    }
    free(b->inst.state);
    free(b->layer.snap_state);
    free(b->layer.latched);
    free((char *)b->inst.resource_dir);
    free((char *)b->inst.instance_name);
    b->layer.magic = 0;
    free(b);
}

/* A new instance in state S_INST, or NULL after logging why (blank name, token mismatch, out
 * of memory). token_name: what the version calls the GUID in its messages; resources: the
 * resources folder as a file URI (resources_is_uri) or a path, or NULL. */
NewtInstance *nl_instantiate(const char *fname, const char *instance_name, const char *token,
                             const char *token_name, const char *resources,
                             int resources_is_uri, NlAnyFn logger, void *env, int logging_on)
{
    const char *name = instance_name ? instance_name : "";
    char text[512];
    Block *b;
    int k;

    if (!instance_name || !instance_name[strspn(instance_name, " \t\r\n")]) {
        snprintf(text, sizeof text, "%s: instanceName must not be NULL or blank", fname);
        nl_log_early(logger, env, name, text);
        return NULL;
    }
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        snprintf(text, sizeof text, "%s: %s %s does not match the FMU's %s", fname, token_name,
                 token ? token : "NULL", MODEL_GUID);
        nl_log_early(logger, env, name, text);
        return NULL;
    }
    b = (Block *)calloc(1, sizeof(Block));
    if (b) {
        b->inst.layer = &b->layer;
        b->layer.magic = LAYER_MAGIC;
        b->layer.logger = logger;
        b->layer.env = env;
        b->inst.instance_name = nl_dup_str(instance_name);
        b->inst.resource_dir = uri_to_path(resources, resources_is_uri);
        b->inst.state = (unsigned char *)calloc(1, MODEL_STATE_SIZE ? MODEL_STATE_SIZE : 1);
        b->layer.snap_state = (unsigned char *)calloc(1, MODEL_STATE_SIZE ? MODEL_STATE_SIZE : 1);
    }
    if (!b || !b->inst.instance_name || !b->inst.resource_dir || !b->inst.state ||
        !b->layer.snap_state || set_start_strings(&b->inst) != 0) {
        free_block(b);
        snprintf(text, sizeof text, "%s: out of memory", fname);
        nl_log_early(logger, env, name, text);
        return NULL;
    }
    for (k = 0; k < CAT_ALL; k++) b->layer.category_on[k] = logging_on != 0;
    set_start_values(&b->inst);
    b->layer.st = S_INST;
    b->layer.dirty = 1;
    return &b->inst;
}

void nl_free_instance(NewtInstance *inst)
{
    free_block((Block *)(void *)inst);
}

NlStatus nl_set_debug_logging(NewtInstance *inst, const char *fname, int logging_on,
                              size_t n, const char *const categories[])
{
    int on[N_CATEGORIES];
    size_t k;
    int j;
    memcpy(on, inst->layer->category_on, sizeof on);
    if (n == 0) { /* all categories; the call trace only ever when named */
        for (j = 0; j < N_CATEGORIES; j++)
            if (j < CAT_ALL || !logging_on) on[j] = logging_on != 0;
    } else {
        NOT_NULL(categories, fname);
        for (k = 0; k < n; k++) {
            for (j = 0; j < N_CATEGORIES; j++)
                if (categories[k] && strcmp(categories[k], NL_CATEGORIES[j]) == 0) break;
            if (j == N_CATEGORIES)
                return nl_fail(inst, "%s: unknown log category '%s'", fname,
                               categories[k] ? categories[k] : "NULL");
            on[j] = logging_on != 0;
        }
    }
    memcpy(inst->layer->category_on, on, sizeof on);
    return NL_OK;
}

/* the experiment's start and stop time (FMI 2.0 fmi2SetupExperiment, FMI 3.0
 * fmi3EnterInitializationMode) */
NlStatus nl_setup(NewtInstance *inst, const char *fname, double start, int has_stop,
                  double stop)
{
    struct NewtLayer *L = inst->layer;
    char a[32], b[32];
    if (!isfinite(start))
        return nl_fail(inst, "%s: startTime = %s s is invalid: must be finite", fname,
                       newt_repr(start, a));
    if (has_stop && !(stop >= start && isfinite(stop)))
        return nl_fail(inst, "%s: stopTime = %s s is invalid: must be finite and >= startTime "
                       "= %s s", fname, newt_repr(stop, a), newt_repr(start, b));
    inst->time = L->t_start = start;
    L->has_stop = has_stop != 0;
    L->t_stop = L->has_stop ? stop : 0.0;
    return NL_OK;
}

NlStatus nl_exit_initialization(NewtInstance *inst)
{
    nl_save_values(inst);
    if (nl_initialise(inst) != 0) {
        nl_restore_values(inst);
        return nl_fail(inst, "initialisation failed: %s", inst->layer->msg);
    }
    inst->layer->st = S_STEP;
    inst->layer->dirty = 0;
    return NL_OK;
}

NlStatus nl_reset(NewtInstance *inst, const char *fname)
{
    struct NewtLayer *L = inst->layer;
    set_start_values(inst);
    if (set_start_strings(inst) != 0) return nl_fail(inst, "%s: out of memory", fname);
    if (MODEL_STATE_SIZE) memset(inst->state, 0, MODEL_STATE_SIZE);
    free(L->latched);
    L->latched = NULL;
    inst->time = L->t_start = L->t_stop = 0.0;
    L->has_stop = 0;
    L->built = 0; /* the cache stays allocated; the next initialisation rebuilds it */
    L->dirty = 1;
    L->st = S_INST;
    return NL_OK;
}

/* ---- stepping ----------------------------------------------------------------------------- */

/* One communication step from t by h with the inputs held. A step the model cannot compute
 * (or that would give a non-finite output) leaves state and outputs as before, logs why and
 * returns NL_DISCARD with the instance in failed_state (FMI 2.0: stepFailed; FMI 3.0: still
 * StepMode, as fmi3Discard leaves the FMU as before the call). */
NlStatus nl_do_step(NewtInstance *inst, const char *fname, double t, double h,
                    int failed_state)
{
    struct NewtLayer *L = inst->layer;
    char a[32], b[32], d[32];
    if (!isfinite(t))
        return nl_fail(inst, "%s: currentCommunicationPoint = %s s is invalid: must be finite",
                       fname, newt_repr(t, a));
    if (!(h > 0.0) || !isfinite(h))
        return nl_fail(inst, "%s: communicationStepSize = %s s is invalid: must be finite and "
                       "> 0", fname, newt_repr(h, a));
    if (L->has_stop && t + h > L->t_stop + 1e-9 * fmax(1.0, fabs(L->t_stop)))
        return nl_fail(inst, "%s: the step from t = %s s by h = %s s ends after the stopTime = "
                       "%s s given to %s", fname, newt_repr(t, a), newt_repr(h, b),
                       newt_repr(L->t_stop, d), NL_STOP_FROM);
    nl_save_values(inst);
    L->msg[0] = '\0';
    if (model_advance(inst, t, h) != 0 || nl_evaluate(inst) != 0) {
        nl_restore_values(inst);
        if (!L->msg[0]) snprintf(L->msg, MSG_SIZE, "the model failed without a message");
        nl_log_msg(inst, NL_DISCARD, "%s (%s): doStep(t = %.9g s, h = %.9g s) failed: %s",
                   inst->instance_name, MODEL_NAME, t, h, L->msg);
        L->st = failed_state;
        return NL_DISCARD;
    }
    inst->time = t + h;
    L->dirty = 0;
    return NL_OK;
}
