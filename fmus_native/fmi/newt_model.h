/* newt_model.h - the contract between the shared FMI layer (written once for every Newt native
 * FMU: the version-neutral core newt_instance.c, newt_values.c, newt_fmustate.c and the entry
 * points of FMI 2.0, newt_fmi2.c, or FMI 3.0, newt_fmi3.c) and one model's equations
 * (models/<model>.c).
 *
 * Like the Modelica Reference FMUs: a model is its equations plus this thin interface; the FMI
 * state machine, get/set, FMU state, serialisation, logging and the NaN/Inf guard live in the
 * layer. Each FMU binary is compiled from the layer + models/<model>.c + the generated
 * model_interface.h, which build_native.py writes from the same FMU class declaration
 * (fmus_src/newt_fmu_<model>.py, VARIABLES) as the PythonFMU twin's modelDescription.xml:
 *
 *   #define MODEL_IDENTIFIER QuarterCar          (also the exported-symbol prefix, if used)
 *   #define MODEL_GUID "{...}"
 *   #define NVARS 27                             (number of variables; value reference = index)
 *   #define VR_m_v 0  ...  #define VR_r_k 26     (one per variable, thesis names)
 *   #define NEWT_VARIABLE_TABLE \
 *       { "m_v", NEWT_REAL, NEWT_PARAMETER, "kg", 230.0, NULL, 1, 0.0, 0, 0.0 }, ...
 *   #define DEFAULT_STEP 0.001
 *
 * Values live in the instance, indexed by value reference: Reals in r[], Integers and Booleans
 * (0/1) in i[], Strings in s[] (owned, never NULL once instantiated). The model keeps whatever
 * else it integrates in its plain-data state (inst->state, MODEL_STATE_SIZE bytes, copied bitwise
 * for fmi2GetFMUstate/serialisation: no pointers in it) and whatever it derives from the
 * parameters (tables, matrix exponentials) in its cache (inst->cache, owned by the model,
 * rebuilt by model_build; never part of the FMU state).
 *
 * What the layer relies on (so that rollback is bitwise and instances are independent):
 * - model_build may be called again with a cache from an earlier build (free or reuse it); on
 *   -1 the cache must still be freeable by model_free_cache. The cache is a function of the
 *   parameters only: the layer rebuilds it when an FMU state of other parameters is restored
 *   and skips the rebuild otherwise (search hints that change no result are fine).
 * - model_advance and model_evaluate write only inst->state, the outputs in r[]/i[] and, in
 *   model_build, the calculated parameters; never s[], inputs or parameters.
 * - The work of one model_advance is bounded whatever the inputs (NaN included): refuse with
 *   newt_error rather than loop; the layer has no time-out.
 * - String variables have s[k] != NULL; s[] of other types is NULL. Messages are plain text
 *   (the layer escapes '%' for the logger); newt_error keeps the last call's text.
 */
#ifndef NEWT_MODEL_H
#define NEWT_MODEL_H

#include <stddef.h>

typedef enum { NEWT_REAL, NEWT_INTEGER, NEWT_BOOLEAN, NEWT_STRING } NewtType;
typedef enum {
    NEWT_PARAMETER,
    NEWT_CALCULATED_PARAMETER,
    NEWT_INPUT,
    NEWT_OUTPUT
} NewtCausality;

typedef struct {
    const char *name;
    NewtType type;
    NewtCausality causality;
    const char *unit;          /* "" for non-Real */
    double start;              /* Real/Integer/Boolean start (parameters and inputs), else 0 */
    const char *start_string;  /* String start, else NULL */
    int has_min;
    double min;
    int has_max;
    double max;
} NewtVariable;

#include "model_interface.h"

typedef struct NewtInstance {
    double r[NVARS];
    int i[NVARS];
    char *s[NVARS];
    void *state;              /* MODEL_STATE_SIZE bytes of plain data, zeroed at instantiation */
    void *cache;              /* model-owned, NULL until model_build */
    const char *resource_dir; /* the FMU's resources folder as a file-system path ("" if none) */
    const char *instance_name;
    struct NewtLayer *layer;  /* private to the layer (newt_layer.h) */
    double time;              /* the FMU's time: the start time of fmi2SetupExperiment or
                               * fmi3EnterInitializationMode (0 if none) until the first step,
                               * then the end of the last successful step; kept by the layer,
                               * read-only for the model */
} NewtInstance;

/* ---- provided by each model (models/<model>.c) ------------------------------------------ */

extern const size_t MODEL_STATE_SIZE;

/* Validate the parameters, (re)build inst->cache from them and set the calculated parameters.
 * Return 0, or -1 after newt_error() with the same message text the Python twin's exception
 * carries, e.g. "parameter 'm_v' = -1.0 kg is invalid: must be > 0" (use newt_repr for values).
 * The layer calls it only once every Real parameter is finite and within its declared min/max
 * (newt_fmu_base._check_parameters; min = DBL_MIN reads "> 0"): the model checks the rest. */
int model_build(NewtInstance *inst);

/* The physics state at the start of the simulation (called after a successful model_build). */
void model_initial_state(NewtInstance *inst);

/* Advance the state from t to t + h with the inputs held. Return 0, or -1 after newt_error();
 * on -1 the layer restores the state and outputs from before the step (fmi2Discard). */
int model_advance(NewtInstance *inst, double t, double h);

/* All outputs from the state and the current inputs. Return 0, or -1 after newt_error(). The
 * layer checks every Real output and calculated parameter for NaN/Inf afterwards. */
int model_evaluate(NewtInstance *inst);

/* Free inst->cache (it may be NULL) and set it to NULL. */
void model_free_cache(NewtInstance *inst);

/* ---- Model Exchange: the same equations as the step, seen as x' = f(t, x, u) -------------
 *
 * The declaration's STATES (state, derivative) pairs give MODEL_NX, NEWT_STATE_VRS and
 * NEWT_DERIVATIVE_VRS: both are variables the model's model_evaluate writes (the state's value
 * and its time derivative at the current time, state and inputs), so the layer reads the
 * continuous states and their derivatives from r[] after an evaluation, and the step (exact
 * zero-order hold or its own integrator) and the derivative are one set of equations.
 * EVENT_INDICATORS gives MODEL_NZ. */

/* Write the continuous states x[MODEL_NX] (in NEWT_STATE_VRS order) into the model's state. */
void model_set_states(NewtInstance *inst, const double *x);

/* The model's time is t (Model Exchange's SetTime; a step sets it itself). */
void model_set_time(NewtInstance *inst, double t);

/* The event indicators z[MODEL_NZ] at the current time, state and inputs (outputs evaluated):
 * a state event happens where one changes sign. */
void model_event_indicators(NewtInstance *inst, double *z);

/* An event at the current time (state, time or input event): update what the event switches;
 * set *states_changed to 1 if the continuous states were reset, *next_time to the time of the
 * next time event after inst->time (INFINITY: none). 0, or -1 after newt_error(). */
int model_event_update(NewtInstance *inst, int *states_changed, double *next_time);

/* The four hooks above of an algebraic model (no states, no events: its Model Exchange outputs
 * are those of the current inputs); a model without either writes this once at file scope. */
#define NEWT_ALGEBRAIC_MODEL_EXCHANGE                                                          \
    void model_set_states(NewtInstance *inst, const double *x) { (void)inst, (void)x; }       \
    void model_set_time(NewtInstance *inst, double t) { (void)inst, (void)t; }                \
    void model_event_indicators(NewtInstance *inst, double *z) { (void)inst, (void)z; }       \
    int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)         \
    {                                                                                          \
        (void)inst, (void)states_changed, (void)next_time;                                     \
        return 0;                                                                              \
    }

/* ---- provided by the layer (newt_instance.c, newt_support.c) ---------------------------- */

/* Record the error message of the failing call (printf format); the layer logs it with the
 * instance name and the model name, as the PythonFMU twin does, and returns the status. */
void newt_error(NewtInstance *inst, const char *fmt, ...);

/* Python's repr() of a float (shortest round-trip: "-1.0", "0.001", "1e-05", "inf", "nan")
 * into buf (at least 32 bytes); returns buf. Messages must match the Python twin's. */
const char *newt_repr(double value, char *buf);

/* Python's repr() of a str (quotes and escapes as Python writes them) into buf (size n, at
 * least 8; longer text is cut with "..."); returns buf. (Added by the layer: compatible.) */
const char *newt_repr_str(const char *s, char *buf, size_t n);

/* Absolute path of a file parameter's value: an absolute path as is, else looked up in the
 * resources folder, then relative to the working directory. Returns 0 and fills out (size n),
 * or -1 after newt_error() with the Python twin's message. */
int newt_resolve_file(NewtInstance *inst, const char *parameter, const char *name, char *out,
                      size_t n);

#endif
