/* newt_layer.h - private to the FMI layer: the instance's layer data, the FMU state and the
 * version-neutral core that the FMI 2.0 (newt_fmi2.c) and FMI 3.0 (newt_fmi3.c) entry points
 * share (newt_instance.c, newt_values.c, newt_fmustate.c). Each FMU binary links exactly one
 * of the two entry-point files, as the Reference FMUs compile fmi2Functions.c or
 * fmi3Functions.c over one model. Models see only newt_model.h. */
#ifndef NEWT_LAYER_H
#define NEWT_LAYER_H

#include <stddef.h>
#include <stdint.h>

#include "newt_model.h"

#define STR2(x) #x
#define STR(x) STR2(x)
#define MODEL_NAME STR(MODEL_IDENTIFIER)

/* the instance's state; each FMI version names them (nl_state_name) and uses those it has */
enum { S_INST = 1, S_INIT = 2, S_STEP = 4, S_FAILED = 8, S_TERM = 16, S_ERROR = 32,
       S_EVENT = 64, S_CONT = 128 }; /* the last two: Model Exchange's event and continuous-time modes */
#define S_ME (S_EVENT | S_CONT)
#define S_ANY (S_INST | S_INIT | S_STEP | S_FAILED | S_TERM | S_ERROR | S_ME)
#define S_GET (S_INIT | S_STEP | S_FAILED | S_TERM | S_ERROR | S_ME)
#define S_SET (S_INST | S_INIT | S_STEP | S_ME)
#define S_RUNNING (S_STEP | S_FAILED | S_TERM | S_ME) /* initialised: the cache is built */
#define S_STATUS (S_STEP | S_FAILED | S_TERM)

/* status codes: the values fmi2Status and fmi3Status share (OK ... Fatal); plain ints, so
 * that each entry point returns them as its own status type */
typedef int NlStatus;
#define NL_OK 0
#define NL_WARNING 1
#define NL_DISCARD 2
#define NL_ERROR 3
#define NL_FATAL 4

/* value references (fmi2ValueReference and fmi3ValueReference: 32-bit unsigned) */
typedef uint32_t NlRef;

/* the importer's logger, kept as a generic function pointer; only the entry-point file
 * knows its type (nl_emit) */
typedef void (*NlAnyFn)(void);

#define LAYER_MAGIC 0x4e657774u /* "Newt" */
#define SNAP_MAGIC 0x4e535431u  /* "NST1" */
#define MSG_SIZE 4096

/* the declaration (model_interface.h); value reference = index */
static const NewtVariable VARS[NVARS] = {NEWT_VARIABLE_TABLE};

#define N_CATEGORIES 6
enum { CAT_ALL = 4, CAT_CALLS = 5 };

/* an FMU state: everything the instance holds but the model's cache */
typedef struct {
    uint32_t magic;           /* magic and guid first: the same place in every model's layout */
    const char *guid;         /* MODEL_GUID: a state of another FMU (or build) is refused */
    int st, dirty, has_stop;
    double t, t_start, t_stop;
    double r[NVARS];
    int i[NVARS];
    char *s[NVARS];
    unsigned char *state;
    char *latched;
} Snapshot;

struct NewtLayer {
    uint32_t magic;
    NlAnyFn logger;
    void *env;
    int category_on[N_CATEGORIES];
    int st, dirty, has_stop, built;
    int me;                /* instantiated for Model Exchange (else co-simulation) */
    double t_start, t_stop;
    double built_r[NVARS]; /* parameter values the model's cache was built for */
    int built_i[NVARS];
    char *built_s[NVARS];
    char *latched;         /* the message that put the instance into the error state */
    char msg[MSG_SIZE];    /* newt_error() of the current call */
    double snap_r[NVARS];  /* before a step or an evaluation, restored if it fails */
    int snap_i[NVARS];
    unsigned char *snap_state;
};

typedef struct {
    NewtInstance inst;
    struct NewtLayer layer;
} Block;

/* ---- provided by the entry-point file of the FMI version (newt_fmi2.c or newt_fmi3.c) ---- */

/* the name of state st in this version's messages ("stepComplete", "StepMode", ...) */
const char *nl_state_name(int st);
/* hand text to the importer's logger (NULL: nothing), escaped as the version's logger wants */
void nl_emit(NlAnyFn logger, void *env, const char *instance, NlStatus status,
             const char *category, const char *text);
/* the states an instance of this version can be in (a deserialized state must be one) */
extern const int NL_STATES;
/* the call that sets the stop time (named when a step would pass it) */
extern const char NL_STOP_FROM[];
/* 1 if the version declares the independent variable time, value reference NL_TIME_VR (FMI
 * 3.0 requires it; FMI 2.0 has none): readable with the Real getter, never settable */
extern const int NL_HAS_TIME;
#define NL_TIME_VR ((NlRef)NVARS)

/* ---- newt_instance.c: text, logging, life cycle, stepping -------------------------------- */
extern const char *const NL_CATEGORIES[N_CATEGORIES];
char *nl_dup_str(const char *s);
void nl_log_msg(NewtInstance *inst, NlStatus status, const char *fmt, ...);
void nl_log_early(NlAnyFn logger, void *env, const char *instance, const char *text);
NlStatus nl_fail(NewtInstance *inst, const char *fmt, ...);
NewtInstance *nl_instance_of(void *c);
NewtInstance *nl_enter(void *c, const char *fname, int allowed);
NewtInstance *nl_instantiate(const char *fname, const char *instance_name, const char *token,
                             const char *token_name, const char *resources,
                             int resources_is_uri, NlAnyFn logger, void *env, int logging_on);
void nl_free_instance(NewtInstance *inst);
NlStatus nl_set_debug_logging(NewtInstance *inst, const char *fname, int logging_on,
                              size_t n, const char *const categories[]);
NlStatus nl_setup(NewtInstance *inst, const char *fname, double start, int has_stop,
                  double stop);
NlStatus nl_exit_initialization(NewtInstance *inst);
NlStatus nl_reset(NewtInstance *inst, const char *fname);
NlStatus nl_do_step(NewtInstance *inst, const char *fname, double t, double h,
                    int failed_state);
NlStatus nl_unsupported(void *c, const char *fname, int allowed, const char *why);

/* ---- newt_values.c: get/set, building, evaluating ---------------------------------------- */
void nl_input_summary(NewtInstance *inst, char *out, size_t n);
int nl_check_outputs(NewtInstance *inst);
int nl_evaluate(NewtInstance *inst);
void nl_save_values(NewtInstance *inst);
void nl_restore_values(NewtInstance *inst);
int nl_params_equal_built(NewtInstance *inst);
int nl_build(NewtInstance *inst);
int nl_initialise(NewtInstance *inst);
NlStatus nl_refresh(NewtInstance *inst, const char *fname);
/* the checks of a get (value references of type t readable now, outputs evaluated) and of a
 * set (settable now); the entry point copies the values after NL_OK/NL_WARNING */
NlStatus nl_get_check(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                      const void *value, NewtType t);
NlStatus nl_set_check(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                      const void *value, NewtType t);
NlStatus nl_set_strings(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                        const char *const value[]);
NlStatus nl_no_such_type(NewtInstance *inst, const char *fname, const NlRef vr[], size_t nvr,
                         const char *type_name);

/* ---- newt_me.c: Model Exchange over the same model ---------------------------------------- */
NlStatus nl_me_exit_initialization(NewtInstance *inst);
NlStatus nl_me_set_time(NewtInstance *inst, const char *fname, double t);
NlStatus nl_me_set_states(NewtInstance *inst, const char *fname, const double x[], size_t nx);
NlStatus nl_me_get_states(NewtInstance *inst, const char *fname, double x[], size_t nx);
NlStatus nl_me_get_derivatives(NewtInstance *inst, const char *fname, double dx[], size_t nx);
NlStatus nl_me_get_nominals(NewtInstance *inst, const char *fname, double x[], size_t nx);
NlStatus nl_me_get_event_indicators(NewtInstance *inst, const char *fname, double z[],
                                    size_t nz);
/* event indicator k at the current values (0 before the model is built) */
double nl_me_indicator(NewtInstance *inst, size_t k);
/* the event update of Event Mode: *states_changed, *next_time (INFINITY: no time event) */
NlStatus nl_me_update(NewtInstance *inst, const char *fname, int *states_changed,
                      double *next_time);

/* ---- newt_fmustate.c: FMU state and its serialized form --------------------------------- */
NlStatus nl_get_fmu_state(NewtInstance *inst, const char *fname, void **state);
NlStatus nl_set_fmu_state(NewtInstance *inst, const char *fname, void *state);
NlStatus nl_free_fmu_state(NewtInstance *inst, const char *fname, void **state);
NlStatus nl_serialized_size(NewtInstance *inst, const char *fname, void *state,
                            size_t *size);
NlStatus nl_serialize(NewtInstance *inst, const char *fname, void *state, unsigned char *out,
                      size_t size);
NlStatus nl_deserialize(NewtInstance *inst, const char *fname, const unsigned char *in,
                        size_t size, void **state);

/* the prologue of every FMI function taking an instance: live instance, allowed state */
#define ENTER(fname, allowed)                                                                 \
    NewtInstance *inst = nl_enter(c, fname, allowed);                                         \
    if (!inst) return NL_ERROR

#define NOT_NULL(p, fname)                                                                    \
    if (!(p)) return nl_fail(inst, "%s: argument '%s' must not be NULL", fname, #p)

#endif
