/* c_host.c - a plain C FMI 2.0 co-simulation host, as Simulink, Dymola, OMSimulator or a C++
 * master load an FMU: dlopen/LoadLibrary, the standard's callbacks, no Python in the process.
 * Compiled with -DHOST_FMI3 it is the same host for FMI 3.0 FMUs (GUID = the
 * instantiationToken, RESOURCE_URI = the resources folder as a path): the same loops, the same
 * options and output, the FMI 3.0 calls.
 *
 *   c_host LIBRARY GUID RESOURCE_URI [options]
 *     -n STEPS   doSteps per instance (default 1000)       -h STEP   step size (default 1e-3)
 *     -u VR:BASE:AMP  Real input set before every step to BASE + AMP sin(2 pi t) (repeatable)
 *     -r VR / -i VR / -b VR / -s VR   Real/Integer/Boolean/String output read after every step
 *     -k K       K instances stepped side by side (default 1)
 *     -c N       cycle mode: N x (instantiate, init, 10 steps, terminate, free), RSS reported
 *     -m M       memory mode: M initialised instances held at once, bytes per instance reported
 *     -e LIBRARY,GUID,RESOURCE_URI  one more FMU (own library) stepped alongside (repeatable)
 *     -K         keep the libraries loaded at exit (no dlclose/FreeLibrary)
 *     -x NX:NZ   Model Exchange: one instance with NX states and NZ event indicators
 *                integrated by forward Euler at the step size, a state event at a step end
 *                where an indicator changed sign, time events where the FMU asks; prints
 *                "events N" too
 *     -P         allow libpython in the process (PythonFMU FMUs); by default it is an error
 *
 * Every call must return fmi2OK and every Real output must be finite. Prints one line per
 * output of instance 0 after the last step ("real VR VALUE", %.17g), the measurements of the
 * cycle and memory modes ("rss_kb ...", "per_instance_bytes ..."), then "ok". Exit status: 0,
 * 2 (an FMI call failed), 3 (libpython mapped), 4 (usage, loading).
 * C99, compiles warning-free with gcc and x86_64-w64-mingw32-gcc (-std=c99 -Wall -Wextra).
 */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf (%zu, %g) instead of msvcrt's */
#endif
#if !defined(_WIN32) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE /* mallinfo2 */
#endif

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef HOST_FMI3
#include "fmi3FunctionTypes.h"
#else
#include "fmi2FunctionTypes.h"
#endif

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Lib;
#define LIB_OPEN(p) LoadLibraryA(p)
#define LIB_CLOSE(h) (FreeLibrary(h) ? 0 : -1)
typedef void (*AnyFn)(void);
static AnyFn lib_sym(Lib h, const char *name)
{
    return (AnyFn)(void (*)(void))GetProcAddress(h, name);
}
#else
#include <dlfcn.h>
#include <malloc.h>
#include <unistd.h>
typedef void *Lib;
#define LIB_OPEN(p) dlopen(p, RTLD_NOW | RTLD_LOCAL)
#define LIB_CLOSE(h) dlclose(h)
typedef void (*AnyFn)(void);
static AnyFn lib_sym(Lib h, const char *name)
{
    AnyFn f;
    void *p = dlsym(h, name);
    memcpy(&f, &p, sizeof f); /* POSIX: object pointer to function pointer */
    return f;
}
#endif

#define MAX_IO 64
#define MAX_INST 100000
#define MAX_EXTRA 8

#ifdef HOST_FMI3
/* every FMI 3.0 function: each must be exported (also those of other interfaces) */
static const char *const ALL_FUNCTIONS[] = {
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation", "fmi3InstantiateScheduledExecution", "fmi3FreeInstance",
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3EnterEventMode",
    "fmi3Terminate", "fmi3Reset", "fmi3GetFloat32", "fmi3GetFloat64", "fmi3GetInt8",
    "fmi3GetUInt8", "fmi3GetInt16", "fmi3GetUInt16", "fmi3GetInt32", "fmi3GetUInt32",
    "fmi3GetInt64", "fmi3GetUInt64", "fmi3GetBoolean", "fmi3GetString", "fmi3GetBinary",
    "fmi3GetClock", "fmi3SetFloat32", "fmi3SetFloat64", "fmi3SetInt8", "fmi3SetUInt8",
    "fmi3SetInt16", "fmi3SetUInt16", "fmi3SetInt32", "fmi3SetUInt32", "fmi3SetInt64",
    "fmi3SetUInt64", "fmi3SetBoolean", "fmi3SetString", "fmi3SetBinary", "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies", "fmi3GetFMUState",
    "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState", "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative", "fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction", "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal", "fmi3SetShiftFraction", "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates", "fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep",
    "fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators", "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates", "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives", "fmi3DoStep", "fmi3ActivateModelPartition"};

/* the FMI 2.0 names of the loop below, in FMI 3.0 */
#define FMI_PREFIX "fmi3"
typedef fmi3Instance fmi2Component;
typedef fmi3Status fmi2Status;
typedef fmi3ValueReference fmi2ValueReference;
typedef fmi3Float64 fmi2Real;
typedef fmi3Boolean fmi2Boolean;
typedef fmi3String fmi2String;
#define fmi2OK fmi3OK
#define fmi2True fmi3True
#define fmi2False fmi3False
#define fmi2Pending fmi3Fatal

typedef struct {
    fmi3GetVersionTYPE *getVersion;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *freeInstance;
    fmi3EnterInitializationModeTYPE *enterInit;
    fmi3ExitInitializationModeTYPE *exitInit;
    fmi3TerminateTYPE *terminate;
    fmi3DoStepTYPE *doStep;
    fmi3SetFloat64TYPE *setReal;
    fmi3GetFloat64TYPE *getReal;
    fmi3GetInt32TYPE *getInteger;
    fmi3GetBooleanTYPE *getBoolean;
    fmi3GetStringTYPE *getString;
    /* Model Exchange (-x) */
    fmi3InstantiateModelExchangeTYPE *instantiateME;
    fmi3EnterEventModeTYPE *enterEventMode;
    fmi3UpdateDiscreteStatesTYPE *updateDiscrete;
    fmi3EnterContinuousTimeModeTYPE *enterContinuous;
    fmi3CompletedIntegratorStepTYPE *completedStep;
    fmi3SetTimeTYPE *setTime;
    fmi3SetContinuousStatesTYPE *setStates;
    fmi3GetContinuousStatesTYPE *getStates;
    fmi3GetContinuousStateDerivativesTYPE *getDerivatives;
    fmi3GetEventIndicatorsTYPE *getIndicators;
    fmi3GetNominalsOfContinuousStatesTYPE *getNominals;
} Api;
/* the Model Exchange calls whose names differ between the versions */
#define NAME_UPDATE "fmi3UpdateDiscreteStates"
#define NAME_DERIVATIVES "fmi3GetContinuousStateDerivatives"
#else
#define FMI_PREFIX "fmi2"
/* every FMI 2.0 co-simulation function: each must be exported */
static const char *const ALL_FUNCTIONS[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"};

typedef struct {
    fmi2GetTypesPlatformTYPE *getTypesPlatform;
    fmi2GetVersionTYPE *getVersion;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2TerminateTYPE *terminate;
    fmi2DoStepTYPE *doStep;
    fmi2SetRealTYPE *setReal;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    /* Model Exchange (-x): not among ALL_FUNCTIONS (a co-simulation-only FMU lacks them) */
    fmi2EnterEventModeTYPE *enterEventMode;
    fmi2NewDiscreteStatesTYPE *updateDiscrete;
    fmi2EnterContinuousTimeModeTYPE *enterContinuous;
    fmi2CompletedIntegratorStepTYPE *completedStep;
    fmi2SetTimeTYPE *setTime;
    fmi2SetContinuousStatesTYPE *setStates;
    fmi2GetContinuousStatesTYPE *getStates;
    fmi2GetDerivativesTYPE *getDerivatives;
    fmi2GetEventIndicatorsTYPE *getIndicators;
    fmi2GetNominalsOfContinuousStatesTYPE *getNominals;
} Api;
#define NAME_UPDATE "fmi2NewDiscreteStates"
#define NAME_DERIVATIVES "fmi2GetDerivatives"
#endif

/* what an event update tells the Model Exchange loop (fmi2EventInfo, fmi3UpdateDiscreteStates'
 * out arguments) */
typedef struct {
    int again;          /* the discrete states need another update */
    int terminate;      /* the FMU asks to end the simulation */
    int time_defined;   /* a time event is due at time */
    double time;
} MeEvent;

typedef struct {
    unsigned int vr;
    double base, amp;
} Input;

typedef struct {
    char path[1024], guid[128], resources[1024];
} Extra;

typedef struct {
    const char *guid, *resources;
    Extra extra[MAX_EXTRA];
    int n_extra;
    long steps, cycles, hold;
    int instances, allow_python, keep_loaded, me_nx, me_nz;
    double h;
    Input in[MAX_IO];
    int n_in;
    fmi2ValueReference out[4][MAX_IO]; /* Real, Integer, Boolean, String */
    int n_out[4];
} Options;

static const char *const STATUS_NAMES[] = {"OK", "Warning", "Discard", "Error", "Fatal",
                                           "Pending"};

#ifdef HOST_FMI3
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    fprintf(stderr, "[%s] %s %s: %s\n", status <= fmi3Fatal ? STATUS_NAMES[status] : "?",
            env ? (const char *)env : "(null)", category ? category : "",
            message ? message : "");
}
#else
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s %s: ", status <= fmi2Pending ? STATUS_NAMES[status] : "?",
            name ? name : "(null)", category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fputc('\n', stderr);
}
#endif

static int fail(const char *what, fmi2Status status)
{
    fprintf(stderr, "c_host: %s returned " FMI_PREFIX "%s\n", what,
            (unsigned)status <= fmi2Pending ? STATUS_NAMES[status] : "?");
    return 2;
}

/* 1 if a libpython is mapped into this process (Linux), else 0 */
static int python_mapped(void)
{
#ifdef _WIN32
    return GetModuleHandleA("python3.dll") != NULL;
#else
    char line[4096];
    int found = 0;
    FILE *f = fopen("/proc/self/maps", "r");
    if (!f)
        return 0;
    while (fgets(line, sizeof line, f))
        if (strstr(line, "libpython"))
            found = 1;
    fclose(f);
    return found;
#endif
}

static long rss_kb(void)
{
#ifdef _WIN32
    return -1;
#else
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f)
        return -1;
    if (fscanf(f, "%ld %ld", &pages, &resident) != 2)
        resident = -1;
    fclose(f);
    return resident < 0 ? -1 : resident * (sysconf(_SC_PAGESIZE) / 1024);
#endif
}

static double heap_bytes(void)
{
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 33))
    struct mallinfo2 m = mallinfo2();
    return (double)m.uordblks + (double)m.hblkhd;
#else
    return -1.0;
#endif
}

#define CHECK(call, what)                                                                    \
    do {                                                                                     \
        fmi2Status st_ = (call);                                                             \
        if (st_ != fmi2OK)                                                                   \
            return fail(what, st_);                                                          \
    } while (0)

/* a cast from void (*)(void) to another function pointer type is well defined */
#ifdef HOST_FMI3
#define LOAD(field, fn) api->field = (fmi3##fn##TYPE *)lib_sym(lib, "fmi3" #fn)

/* a co-simulation instance, or a Model Exchange one if me */
static int instantiate(const Api *api, const Options *o, const char *name, int me,
                       fmi2Component *c)
{
    /* the instance name is the logger's environment (FMI 3.0 passes no name) */
    static char names[16 + MAX_EXTRA][32];
    static int next;
    char *env = names[next++ % (16 + MAX_EXTRA)];
    snprintf(env, sizeof names[0], "%s", name);
    *c = me ? api->instantiateME(name, o->guid, o->resources, fmi3False, fmi3False, env, logger)
            : api->instantiate(name, o->guid, o->resources, fmi3False, fmi3False, fmi3False,
                               fmi3False, NULL, 0, env, logger, NULL);
    if (!*c) {
        fprintf(stderr, "c_host: fmi3Instantiate%s returned NULL\n",
                me ? "ModelExchange" : "CoSimulation");
        return 2;
    }
    return 0;
}

static int initialise(const Api *api, fmi2Component c)
{
    CHECK(api->enterInit(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), "fmi3EnterInitializationMode");
    CHECK(api->exitInit(c), "fmi3ExitInitializationMode");
    return 0;
}

static fmi3Status update_discrete(const Api *api, fmi3Instance c, MeEvent *ev)
{
    fmi3Boolean again, terminate, nominals, values, defined;
    fmi3Float64 next;
    fmi3Status st = api->updateDiscrete(c, &again, &terminate, &nominals, &values, &defined,
                                        &next);
    ev->again = again;
    ev->terminate = terminate;
    ev->time_defined = defined;
    ev->time = next;
    return st;
}

static fmi3Status do_step(const Api *api, fmi3Instance c, double t, double h)
{
    fmi3Boolean event, terminate, early;
    fmi3Float64 reached;
    fmi3Status st = api->doStep(c, t, h, fmi3True, &event, &terminate, &early, &reached);
    if (st == fmi3OK && (event || terminate || early || reached != t + h)) {
        fprintf(stderr, "c_host: fmi3DoStep(t = %g, h = %g): event %d, terminate %d, early %d, "
                "lastSuccessfulTime %.17g\n", t, h, event, terminate, early, reached);
        return fmi3Error;
    }
    return st;
}
#define SET_REAL(api, c, vr, n, v) (api)->setReal(c, vr, n, v, n)
#define GET(api, fn, c, vr, n, v) (api)->fn(c, vr, n, v, n)
#else
#define LOAD(field, fn) api->field = (fmi2##fn##TYPE *)lib_sym(lib, "fmi2" #fn)

static fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

/* a co-simulation instance, or a Model Exchange one if me */
static int instantiate(const Api *api, const Options *o, const char *name, int me,
                       fmi2Component *c)
{
    *c = api->instantiate(name, me ? fmi2ModelExchange : fmi2CoSimulation, o->guid,
                          o->resources, &CALLBACKS, fmi2False, fmi2False);
    if (!*c) {
        fprintf(stderr, "c_host: fmi2Instantiate(%s) returned NULL\n",
                me ? "fmi2ModelExchange" : "fmi2CoSimulation");
        return 2;
    }
    return 0;
}

static int initialise(const Api *api, fmi2Component c)
{
    CHECK(api->setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    CHECK(api->enterInit(c), "fmi2EnterInitializationMode");
    CHECK(api->exitInit(c), "fmi2ExitInitializationMode");
    return 0;
}

static fmi2Status update_discrete(const Api *api, fmi2Component c, MeEvent *ev)
{
    fmi2EventInfo info;
    fmi2Status st = api->updateDiscrete(c, &info);
    ev->again = info.newDiscreteStatesNeeded;
    ev->terminate = info.terminateSimulation;
    ev->time_defined = info.nextEventTimeDefined;
    ev->time = info.nextEventTime;
    return st;
}

static fmi2Status do_step(const Api *api, fmi2Component c, double t, double h)
{
    return api->doStep(c, t, h, fmi2True);
}
#define SET_REAL(api, c, vr, n, v) (api)->setReal(c, vr, n, v)
#define GET(api, fn, c, vr, n, v) (api)->fn(c, vr, n, v)
#endif

/* an initialised co-simulation instance */
static int start(const Api *api, const Options *o, const char *name, fmi2Component *c)
{
    int rc = instantiate(api, o, name, 0, c);
    return rc ? rc : initialise(api, *c);
}

/* set the inputs for time t, step, read every output; print them if print */
static int step(const Api *api, const Options *o, fmi2Component c, double t, int print)
{
    double r[MAX_IO];
#ifdef HOST_FMI3
    fmi3Int32 iv[MAX_IO];
    int j;
#else
    int iv[MAX_IO], j;
#endif
    fmi2Boolean bv[MAX_IO];
    fmi2String sv[MAX_IO];
    for (j = 0; j < o->n_in; j++) {
        fmi2Real u = o->in[j].base + o->in[j].amp * sin(2.0 * 3.14159265358979323846 * t);
        CHECK(SET_REAL(api, c, &o->in[j].vr, 1, &u), FMI_PREFIX "SetReal");
    }
    CHECK(do_step(api, c, t, o->h), FMI_PREFIX "DoStep");
    if (o->n_out[0]) {
        CHECK(GET(api, getReal, c, o->out[0], (size_t)o->n_out[0], r), FMI_PREFIX "GetReal");
        for (j = 0; j < o->n_out[0]; j++)
            if (!isfinite(r[j])) {
                fprintf(stderr, "c_host: Real vr %u is %g at t = %g\n", o->out[0][j], r[j], t);
                return 2;
            }
    }
    if (o->n_out[1])
        CHECK(GET(api, getInteger, c, o->out[1], (size_t)o->n_out[1], iv),
              FMI_PREFIX "GetInteger");
    if (o->n_out[2])
        CHECK(GET(api, getBoolean, c, o->out[2], (size_t)o->n_out[2], bv),
              FMI_PREFIX "GetBoolean");
    if (o->n_out[3])
        CHECK(GET(api, getString, c, o->out[3], (size_t)o->n_out[3], sv),
              FMI_PREFIX "GetString");
    if (!print)
        return 0;
    for (j = 0; j < o->n_out[0]; j++)
        printf("real %u %.17g\n", o->out[0][j], r[j]);
    for (j = 0; j < o->n_out[1]; j++)
        printf("integer %u %d\n", o->out[1][j], (int)iv[j]);
    for (j = 0; j < o->n_out[2]; j++)
        printf("boolean %u %d\n", o->out[2][j], (int)bv[j]);
    for (j = 0; j < o->n_out[3]; j++)
        printf("string %u %s\n", o->out[3][j], sv[j] ? sv[j] : "(null)");
    return 0;
}

static int finish(const Api *api, fmi2Component c)
{
    CHECK(api->terminate(c), FMI_PREFIX "Terminate");
    api->freeInstance(c);
    return 0;
}

/* K instances side by side, o->steps steps each, plus one instance of every extra FMU
 * (stepped alongside, no inputs set, no outputs read) */
static int run(const Api *api, const Options *o, const Api *extra_api)
{
    fmi2Component c[16], xc[MAX_EXTRA];
    Options xo[MAX_EXTRA];
    char name[32];
    int k, e, rc;
    long n;
    for (k = 0; k < o->instances; k++) {
        sprintf(name, "host%d", k);
        if ((rc = start(api, o, name, &c[k])) != 0)
            return rc;
    }
    for (e = 0; e < o->n_extra; e++) {
        memset(&xo[e], 0, sizeof xo[e]);
        xo[e].guid = o->extra[e].guid;
        xo[e].resources = o->extra[e].resources;
        xo[e].h = o->h;
        sprintf(name, "extra%d", e);
        if ((rc = start(&extra_api[e], &xo[e], name, &xc[e])) != 0)
            return rc;
    }
    for (n = 0; n < o->steps; n++) {
        for (k = 0; k < o->instances; k++)
            if ((rc = step(api, o, c[k], (double)n * o->h, k == 0 && n == o->steps - 1)) != 0)
                return rc;
        for (e = 0; e < o->n_extra; e++)
            if ((rc = step(&extra_api[e], &xo[e], xc[e], (double)n * o->h, 0)) != 0)
                return rc;
    }
    for (k = 0; k < o->instances; k++)
        if ((rc = finish(api, c[k])) != 0)
            return rc;
    for (e = 0; e < o->n_extra; e++)
        if ((rc = finish(&extra_api[e], xc[e])) != 0)
            return rc;
    return 0;
}

static int cycles(const Api *api, const Options *o)
{
    long n, warm = o->cycles / 10 > 0 ? o->cycles / 10 : 1, rss_warm = 0, rss_end;
    double heap_warm = 0.0, heap_end;
    int j, rc;
    fmi2Component c;
    for (n = 0; n < o->cycles; n++) {
        if (n == warm) {
            rss_warm = rss_kb();
            heap_warm = heap_bytes();
        }
        if ((rc = start(api, o, "cycle", &c)) != 0)
            return rc;
        for (j = 0; j < 10; j++)
            if ((rc = step(api, o, c, j * o->h, 0)) != 0)
                return rc;
        if ((rc = finish(api, c)) != 0)
            return rc;
    }
    rss_end = rss_kb(); /* both before the first printf allocates stdout's buffer */
    heap_end = heap_bytes();
    printf("rss_kb after_%ld_cycles %ld after_%ld_cycles %ld\n", warm, rss_warm, o->cycles,
           rss_end);
    printf("heap_bytes after_%ld_cycles %.0f after_%ld_cycles %.0f\n", warm, heap_warm,
           o->cycles, heap_end);
    return 0;
}

static int hold(const Api *api, const Options *o)
{
    fmi2Component *c = calloc((size_t)o->hold, sizeof *c);
    long n, rss0 = rss_kb();
    double heap0 = heap_bytes();
    int rc = 0;
    if (!c)
        return 4;
    for (n = 0; n < o->hold && rc == 0; n++)
        if ((rc = start(api, o, "held", &c[n])) == 0)
            rc = step(api, o, c[n], 0.0, 0);
    if (rc == 0) {
        printf("per_instance_bytes rss %.0f heap %.0f\n",
               (rss_kb() - rss0) * 1024.0 / (double)o->hold,
               (heap_bytes() - heap0) / (double)o->hold);
        for (n = 0; n < o->hold && rc == 0; n++)
            rc = finish(api, c[n]);
    }
    free(c);
    return rc;
}

static int parse(int argc, char **argv, Options *o)
{
    int a;
    memset(o, 0, sizeof *o);
    o->steps = 1000;
    o->h = 1e-3;
    o->instances = 1;
    if (argc < 4)
        return -1;
    o->guid = argv[2];
    o->resources = argv[3];
    for (a = 4; a < argc; a++) {
        const char *opt = argv[a], *val = a + 1 < argc ? argv[a + 1] : NULL;
        const char *types = "ribs", *t;
        if (strcmp(opt, "-P") == 0 || strcmp(opt, "-K") == 0) {
            *(opt[1] == 'P' ? &o->allow_python : &o->keep_loaded) = 1;
            continue;
        }
        if (!val || opt[0] != '-' || strlen(opt) != 2)
            return -1;
        a++;
        if ((t = strchr(types, opt[1])) != NULL) {
            int ty = (int)(t - types);
            if (o->n_out[ty] == MAX_IO)
                return -1;
            o->out[ty][o->n_out[ty]++] = (fmi2ValueReference)strtoul(val, NULL, 10);
        } else if (opt[1] == 'u') {
            Input *in = &o->in[o->n_in];
            if (o->n_in == MAX_IO || sscanf(val, "%u:%lf:%lf", &in->vr, &in->base, &in->amp) != 3)
                return -1;
            o->n_in++;
        } else if (opt[1] == 'n')
            o->steps = strtol(val, NULL, 10);
        else if (opt[1] == 'h')
            o->h = strtod(val, NULL);
        else if (opt[1] == 'x') {
            if (sscanf(val, "%d:%d", &o->me_nx, &o->me_nz) != 2 || o->me_nx < 0 ||
                o->me_nx > MAX_IO || o->me_nz < 0 || o->me_nz > MAX_IO)
                return -1;
            o->me_nx += 1; /* stored + 1: 0 = co-simulation */
        }
        else if (opt[1] == 'k')
            o->instances = atoi(val);
        else if (opt[1] == 'c')
            o->cycles = strtol(val, NULL, 10);
        else if (opt[1] == 'm')
            o->hold = strtol(val, NULL, 10);
        else if (opt[1] == 'e') {
            Extra *x = &o->extra[o->n_extra];
            if (o->n_extra == MAX_EXTRA ||
                sscanf(val, "%1023[^,],%127[^,],%1023s", x->path, x->guid, x->resources) != 3)
                return -1;
            o->n_extra++;
        }
        else
            return -1;
    }
    if (o->instances < 1 || o->instances > 16 || o->steps < 1 || !(o->h > 0.0) ||
        o->hold < 0 || o->hold > MAX_INST || o->cycles < 0)
        return -1;
    return 0;
}

/* the event iteration of Event Mode, then Continuous-Time Mode; none of the FMUs this host
 * runs ends the simulation by itself, so a request to is a failure */
static int me_event_iteration(const Api *api, fmi2Component c, MeEvent *ev)
{
    do {
        CHECK(update_discrete(api, c, ev), NAME_UPDATE);
        if (ev->terminate) {
            fprintf(stderr, "c_host: " NAME_UPDATE " asks to terminate the simulation\n");
            return 2;
        }
    } while (ev->again);
    CHECK(api->enterContinuous(c), FMI_PREFIX "EnterContinuousTimeMode");
    return 0;
}

/* -x: one Model Exchange instance over o->steps Euler steps of o->h (the outputs read and
 * checked after every step, printed after the last). The same loop for both versions: only
 * instantiate, initialise and update_discrete differ. */
static int me_run(const Api *api, const Options *o)
{
    size_t nx = (size_t)(o->me_nx - 1), nz = (size_t)o->me_nz, j;
    double x[MAX_IO + 1], dx[MAX_IO + 1], z[MAX_IO + 1], zp[MAX_IO + 1], r[MAX_IO];
    MeEvent ev;
    fmi2Boolean enter, stop;
    fmi2Component c;
    long n, events = 0;
    int k, rc;
    if (!api->enterEventMode || !api->updateDiscrete || !api->enterContinuous ||
        !api->completedStep || !api->setTime || !api->setStates || !api->getStates ||
        !api->getDerivatives || !api->getIndicators || !api->getNominals) {
        fprintf(stderr, "c_host: -x: the FMU exports no Model Exchange functions\n");
        return 4;
    }
    if ((rc = instantiate(api, o, "me", 1, &c)) != 0)
        return rc;
    CHECK(api->getNominals(c, x, nx), FMI_PREFIX "GetNominalsOfContinuousStates");
    if ((rc = initialise(api, c)) != 0 || (rc = me_event_iteration(api, c, &ev)) != 0)
        return rc;
    CHECK(api->getStates(c, x, nx), FMI_PREFIX "GetContinuousStates");
    CHECK(api->getIndicators(c, zp, nz), FMI_PREFIX "GetEventIndicators");
    for (n = 0; n < o->steps; n++) {
        double t = (double)n * o->h, t1 = (double)(n + 1) * o->h;
        int event = 0;
        for (k = 0; k < o->n_in; k++) {
            fmi2Real u = o->in[k].base + o->in[k].amp * sin(2.0 * 3.14159265358979323846 * t);
            CHECK(SET_REAL(api, c, &o->in[k].vr, 1, &u), FMI_PREFIX "SetReal");
        }
        CHECK(api->getDerivatives(c, dx, nx), NAME_DERIVATIVES);
        if (ev.time_defined && ev.time <= t1) {
            t1 = ev.time > t ? ev.time : t1;
            event = 1;
        }
        for (j = 0; j < nx; j++)
            x[j] += (t1 - t) * dx[j];
        CHECK(api->setTime(c, t1), FMI_PREFIX "SetTime");
        CHECK(api->setStates(c, x, nx), FMI_PREFIX "SetContinuousStates");
        CHECK(api->getIndicators(c, z, nz), FMI_PREFIX "GetEventIndicators");
        for (j = 0; j < nz; j++)
            event |= (z[j] > 0.0) != (zp[j] > 0.0);
        CHECK(api->completedStep(c, fmi2True, &enter, &stop), FMI_PREFIX "CompletedIntegratorStep");
        if (stop) {
            fprintf(stderr, "c_host: " FMI_PREFIX "CompletedIntegratorStep asks to terminate "
                    "the simulation at t = %g\n", t1);
            return 2;
        }
        if (event || enter) {
            events++;
            CHECK(api->enterEventMode(c), FMI_PREFIX "EnterEventMode");
            if ((rc = me_event_iteration(api, c, &ev)) != 0)
                return rc;
            CHECK(api->getStates(c, x, nx), FMI_PREFIX "GetContinuousStates");
            CHECK(api->getIndicators(c, z, nz), FMI_PREFIX "GetEventIndicators");
        }
        for (j = 0; j < nz; j++)
            zp[j] = z[j];
        if (o->n_out[0]) {
            CHECK(GET(api, getReal, c, o->out[0], (size_t)o->n_out[0], r), FMI_PREFIX "GetReal");
            for (k = 0; k < o->n_out[0]; k++)
                if (!isfinite(r[k])) {
                    fprintf(stderr, "c_host: Real vr %u is %g at t = %g\n", o->out[0][k], r[k],
                            t1);
                    return 2;
                }
        }
    }
    for (k = 0; k < o->n_out[0]; k++)
        printf("real %u %.17g\n", o->out[0][k], r[k]);
    printf("events %ld\n", events);
    return finish(api, c);
}

/* open a library, check that every FMI function is exported, fill api; NULL on error */
static Lib load(const char *path, Api *api)
{
    size_t j;
    Lib lib = LIB_OPEN(path);
    if (!lib) {
#ifdef _WIN32
        fprintf(stderr, "c_host: cannot load %s (error %lu)\n", path, GetLastError());
#else
        fprintf(stderr, "c_host: cannot load %s: %s\n", path, dlerror());
#endif
        return NULL;
    }
    for (j = 0; j < sizeof ALL_FUNCTIONS / sizeof *ALL_FUNCTIONS; j++)
        if (!lib_sym(lib, ALL_FUNCTIONS[j])) {
            fprintf(stderr, "c_host: %s: %s is not exported\n", path, ALL_FUNCTIONS[j]);
            return NULL;
        }
#ifdef HOST_FMI3
    LOAD(getVersion, GetVersion);
    LOAD(instantiate, InstantiateCoSimulation);
    LOAD(freeInstance, FreeInstance);
    LOAD(enterInit, EnterInitializationMode);
    LOAD(exitInit, ExitInitializationMode);
    LOAD(terminate, Terminate);
    LOAD(doStep, DoStep);
    LOAD(setReal, SetFloat64);
    LOAD(getReal, GetFloat64);
    LOAD(getInteger, GetInt32);
    LOAD(getBoolean, GetBoolean);
    LOAD(getString, GetString);
    LOAD(instantiateME, InstantiateModelExchange);
    LOAD(updateDiscrete, UpdateDiscreteStates);
    LOAD(getDerivatives, GetContinuousStateDerivatives);
    if (strcmp(api->getVersion(), "3.0") != 0) {
        fprintf(stderr, "c_host: %s: version %s\n", path, api->getVersion());
        return NULL;
    }
#else
    LOAD(getTypesPlatform, GetTypesPlatform);
    LOAD(getVersion, GetVersion);
    LOAD(instantiate, Instantiate);
    LOAD(freeInstance, FreeInstance);
    LOAD(setupExperiment, SetupExperiment);
    LOAD(enterInit, EnterInitializationMode);
    LOAD(exitInit, ExitInitializationMode);
    LOAD(terminate, Terminate);
    LOAD(doStep, DoStep);
    LOAD(setReal, SetReal);
    LOAD(getReal, GetReal);
    LOAD(getInteger, GetInteger);
    LOAD(getBoolean, GetBoolean);
    LOAD(getString, GetString);
    LOAD(updateDiscrete, NewDiscreteStates);
    LOAD(getDerivatives, GetDerivatives);
    if (strcmp(api->getVersion(), "2.0") != 0 || strcmp(api->getTypesPlatform(), "default")) {
        fprintf(stderr, "c_host: %s: version %s, types platform %s\n", path,
                api->getVersion(), api->getTypesPlatform());
        return NULL;
    }
#endif
    LOAD(enterEventMode, EnterEventMode);
    LOAD(enterContinuous, EnterContinuousTimeMode);
    LOAD(completedStep, CompletedIntegratorStep);
    LOAD(setTime, SetTime);
    LOAD(setStates, SetContinuousStates);
    LOAD(getStates, GetContinuousStates);
    LOAD(getIndicators, GetEventIndicators);
    LOAD(getNominals, GetNominalsOfContinuousStates);
    return lib;
}

int main(int argc, char **argv)
{
    Options o;
    Api api, extra_api[MAX_EXTRA];
    Lib lib, extra_lib[MAX_EXTRA];
    int rc, e;

    if (parse(argc, argv, &o) != 0) {
        fprintf(stderr, "usage: c_host LIBRARY GUID RESOURCE_URI [-n STEPS] [-h STEP] "
                        "[-u VR:BASE:AMP] [-r|-i|-b|-s VR] [-k K] [-c N] [-m M] "
                        "[-e LIBRARY,GUID,RESOURCE_URI] [-K] [-P] [-x NX:NZ]\n");
        return 4;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (!(lib = load(argv[1], &api)))
        return 4;
    for (e = 0; e < o.n_extra; e++)
        if (!(extra_lib[e] = load(o.extra[e].path, &extra_api[e])))
            return 4;
    if (o.me_nx)
        rc = me_run(&api, &o);
    else if (o.cycles)
        rc = cycles(&api, &o);
    else if (o.hold)
        rc = hold(&api, &o);
    else
        rc = run(&api, &o, extra_api);
    if (rc == 0 && !o.allow_python && python_mapped()) {
        fprintf(stderr, "c_host: a libpython is mapped into the host process\n");
        rc = 3;
    }
    for (e = o.n_extra - 1; e >= -1 && !o.keep_loaded; e--)
        if (LIB_CLOSE(e < 0 ? lib : extra_lib[e]) != 0) {
            fprintf(stderr, "c_host: unloading a library failed\n");
            rc = rc ? rc : 4;
        }
    if (rc == 0)
        printf("ok\n");
    return rc;
}
