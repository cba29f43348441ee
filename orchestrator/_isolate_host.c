/* Isolation host: a child process that loads one FMU's real shared library and executes the FMI
 * calls the proxy (_isolate_proxy.c) forwards over the shared-memory channel (_isolate.h).
 *
 * The library is FMI 2.0 or, if the channel says version 3, FMI 3.0 (its calls in
 * _isolate_host3.c, included here), co-simulation or Model Exchange (the Model Exchange calls
 * of both versions in _isolate_host_me.c): the loop below is the same for all.
 *
 * usage: isolate_host FD LIBRARY PARENT_PID [PRELOAD [PYTHONPATH]]
 *   FD: the channel's memfd; LIBRARY: the FMU's binary; PARENT_PID: the master's process;
 *   PRELOAD: a library loaded first with its symbols global (libpython for an FMU that embeds
 *   the interpreter it expects to find in its host, as PythonFMU's do; '' for none);
 *   PYTHONPATH: that interpreter's module path.
 *
 * A crash of the FMU ends this process (signal, abort, exit): the proxy sees it and reports the
 * call, time and signal. The host ignores SIGINT and SIGTERM (the master handles them and frees
 * the host) and dies with the thread that started it (PR_SET_PDEATHSIG), so a hanging FMU never
 * outlives its master. No core files (RLIMIT_CORE 0): a crash is reported, not dumped.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>

#include "_isolate.h"

#define SPIN_S 20e-6     /* the adaptive spin's window (_isolate.h) */
#define SLICE_S 0.5

static Channel *ch;
static pid_t parent;
static pthread_mutex_t log_lock = PTHREAD_MUTEX_INITIALIZER;
static uint32_t seen_to_host;
static IsoSpin spin;

#define FMI(name) static fmi2##name##TYPE *p_##name;
FMI(Instantiate) FMI(FreeInstance) FMI(SetupExperiment) FMI(EnterInitializationMode)
FMI(ExitInitializationMode) FMI(Terminate) FMI(Reset) FMI(GetReal) FMI(GetInteger)
FMI(GetBoolean) FMI(GetString) FMI(SetReal) FMI(SetInteger) FMI(SetBoolean) FMI(SetString)
FMI(DoStep) FMI(CancelStep) FMI(GetFMUstate) FMI(SetFMUstate) FMI(FreeFMUstate)
FMI(SerializedFMUstateSize) FMI(SerializeFMUstate) FMI(DeSerializeFMUstate)
FMI(GetDirectionalDerivative) FMI(SetRealInputDerivatives) FMI(GetRealOutputDerivatives)
FMI(GetStatus) FMI(GetRealStatus) FMI(GetIntegerStatus) FMI(GetBooleanStatus)
FMI(GetStringStatus) FMI(SetDebugLogging)
#undef FMI

static void load(void *lib) {
#define SYM(name) p_##name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name);
    SYM(Instantiate) SYM(FreeInstance) SYM(SetupExperiment) SYM(EnterInitializationMode)
    SYM(ExitInitializationMode) SYM(Terminate) SYM(Reset) SYM(GetReal) SYM(GetInteger)
    SYM(GetBoolean) SYM(GetString) SYM(SetReal) SYM(SetInteger) SYM(SetBoolean) SYM(SetString)
    SYM(DoStep) SYM(CancelStep) SYM(GetFMUstate) SYM(SetFMUstate) SYM(FreeFMUstate)
    SYM(SerializedFMUstateSize) SYM(SerializeFMUstate) SYM(DeSerializeFMUstate)
    SYM(GetDirectionalDerivative) SYM(SetRealInputDerivatives) SYM(GetRealOutputDerivatives)
    SYM(GetStatus) SYM(GetRealStatus) SYM(GetIntegerStatus) SYM(GetBooleanStatus)
    SYM(GetStringStatus) SYM(SetDebugLogging)
#undef SYM
}

static void wait_proxy(void) {
    if (iso_spin(&ch->to_host, seen_to_host, &spin)) {
        seen_to_host = atomic_load(&ch->to_host);
        return;
    }
    for (;;) {
        if (iso_wait(&ch->to_host, seen_to_host, &ch->host_sleeping, 0.0, SLICE_S)) break;
        if (getppid() != parent) _exit(0);          /* the master is gone */
    }
    seen_to_host = atomic_load(&ch->to_host);
}

/* The FMU's logger: the message goes to the proxy, which hands it to the master's logger
 * before the call returns (so it is in order with the call's status). */
static void post_log(int status, const char *category) {
    snprintf(ch->log_category, sizeof ch->log_category, "%s", category ? category : "");
    ch->log_status = status;
    atomic_store(&ch->log_pending, 1);
    iso_ring(&ch->to_proxy, &ch->proxy_sleeping);
    while (atomic_load(&ch->log_pending)) wait_proxy();
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name;
    pthread_mutex_lock(&log_lock);
    va_list ap;
    va_start(ap, message);
    vsnprintf(ch->log_text, sizeof ch->log_text, message ? message : "", ap);
    va_end(ap);
    post_log(status, category);
    pthread_mutex_unlock(&log_lock);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
static fmi2Component comp;

static size_t align8(size_t n) { return (n + 7u) & ~(size_t)7u; }

#define NEED(f) do { if (!p_##f) { ch->status = fmi2Error; return; } } while (0)

static int set_reals3(const fmi3ValueReference *vr, size_t n, const double *v);

/* the deferred Reals: fmi2SetReal, or fmi3SetFloat64 of an FMI 3.0 library */
static int set_reals(const fmi2ValueReference *vr, size_t n, const double *v) {
    if (ch->version == 3) return set_reals3(vr, n, v);
    return p_SetReal ? p_SetReal(comp, vr, n, v) : fmi2Error;
}

static int me_set_time(double t);
static int me_set_states(const double *x, size_t nx);

/* the deferred calls, in this order: SetTime, SetContinuousStates, the SetReal batches */
static void apply_deferred(void) {
    int st;
    if (ch->pend_time_set) {
        atomic_store(&ch->running, OP_SET_TIME);
        if ((st = me_set_time(ch->pend_time)) > fmi2Warning) {
            ch->status = st;
            ch->failed_op = OP_SET_TIME;
            return;
        }
    }
    if (ch->pend_nx) {
        atomic_store(&ch->running, OP_SET_STATES);
        if ((st = me_set_states(ch->pend_x, ch->pend_nx)) > fmi2Warning) {
            ch->status = st;
            ch->failed_op = OP_SET_STATES;
            return;
        }
    }
    atomic_store(&ch->running, OP_SET_REAL);
    uint32_t lo = 0;
    for (uint32_t b = 0; b < ch->nbatch; b++) {
        uint32_t hi = ch->batch_end[b];
        st = set_reals(ch->pend_vr + lo, hi - lo, ch->pend_val + lo);
        if (st > fmi2Warning) {
            ch->status = st;
            ch->failed_op = OP_SET_REAL;
            break;
        }
        lo = hi;
    }
}

static void strings_out(const fmi2String *v, size_t n) {
    size_t off = 0;
    for (size_t i = 0; i < n; i++) {
        const char *s = v[i] ? v[i] : "";
        size_t len = strlen(s) + 1;
        if (off + len > ISO_PAYLOAD) { ch->status = fmi2Error; return; }
        memcpy(ch->resp_data + off, s, len);
        off += len;
    }
    ch->n1 = off;
}

static void strings_in(const unsigned char *p, size_t n, fmi2String *out) {
    for (size_t i = 0; i < n; i++) {
        out[i] = (const char *)p;
        p += strlen((const char *)p) + 1;
    }
}

static void execute(int op) {
    unsigned char *q = ch->req_data, *r = ch->resp_data;
    size_t n = (size_t)ch->n0;
    const fmi2ValueReference *vr = (const fmi2ValueReference *)q;
    void *vals = q + align8(4 * n);
    fmi2FMUstate st = (fmi2FMUstate)(uintptr_t)ch->handle;
    ch->status = fmi2OK;
    switch (op) {
    case OP_NONE: break;                     /* only the deferred SetReals */
    case OP_INSTANTIATE: {
        const char *name = (const char *)q, *guid = name + strlen(name) + 1;
        const char *res = guid + strlen(guid) + 1;
        NEED(Instantiate);
        comp = p_Instantiate(name, (fmi2Type)ch->n1, guid, res, &callbacks, ch->i0, ch->i1);
        ch->status = comp ? fmi2OK : fmi2Error;
        break;
    }
    case OP_FREE: if (p_FreeInstance && comp) p_FreeInstance(comp); comp = NULL; break;
    case OP_SETUP: NEED(SetupExperiment);
        ch->status = p_SetupExperiment(comp, ch->i0, ch->d0, ch->d1, ch->i1, ch->d2); break;
    case OP_ENTER_INIT: NEED(EnterInitializationMode);
        ch->status = p_EnterInitializationMode(comp); break;
    case OP_EXIT_INIT: NEED(ExitInitializationMode);
        ch->status = p_ExitInitializationMode(comp); break;
    case OP_TERMINATE: NEED(Terminate); ch->status = p_Terminate(comp); break;
    case OP_RESET: NEED(Reset); ch->status = p_Reset(comp); break;
    case OP_GET_REAL: NEED(GetReal); ch->status = p_GetReal(comp, vr, n, (fmi2Real *)r); break;
    case OP_GET_INTEGER: NEED(GetInteger);
        ch->status = p_GetInteger(comp, vr, n, (fmi2Integer *)r); break;
    case OP_GET_BOOLEAN: NEED(GetBoolean);
        ch->status = p_GetBoolean(comp, vr, n, (fmi2Boolean *)r); break;
    case OP_GET_STRING: {
        NEED(GetString);
        fmi2String *v = calloc(n ? n : 1, sizeof *v);
        ch->status = v ? p_GetString(comp, vr, n, v) : fmi2Error;
        if (v && ch->status <= fmi2Warning) strings_out(v, n);
        free(v);
        break;
    }
    case OP_SET_REAL: NEED(SetReal); ch->status = p_SetReal(comp, vr, n, vals); break;
    case OP_SET_INTEGER: NEED(SetInteger); ch->status = p_SetInteger(comp, vr, n, vals); break;
    case OP_SET_BOOLEAN: NEED(SetBoolean); ch->status = p_SetBoolean(comp, vr, n, vals); break;
    case OP_SET_STRING: {
        NEED(SetString);
        fmi2String *v = calloc(n ? n : 1, sizeof *v);
        if (!v) { ch->status = fmi2Error; break; }
        strings_in(vals, n, v);
        ch->status = p_SetString(comp, vr, n, v);
        free(v);
        break;
    }
    case OP_DO_STEP:
        NEED(DoStep);
        ch->status = p_DoStep(comp, ch->d0, ch->d1, ch->i0);
        ch->pf_status = -1;
        if (ch->status <= fmi2Warning && ch->npf && p_GetReal) {
            atomic_store(&ch->running, OP_GET_REAL);
            ch->pf_status = p_GetReal(comp, ch->pf_vr, ch->npf, ch->pf_val);
        }
        break;
    case OP_CANCEL_STEP: NEED(CancelStep); ch->status = p_CancelStep(comp); break;
    case OP_GET_STATE: {
        NEED(GetFMUstate);
        fmi2FMUstate s = st;
        ch->status = p_GetFMUstate(comp, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    case OP_SET_STATE: NEED(SetFMUstate); ch->status = p_SetFMUstate(comp, st); break;
    case OP_FREE_STATE: {
        NEED(FreeFMUstate);
        fmi2FMUstate s = st;
        ch->status = p_FreeFMUstate(comp, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    case OP_STATE_SIZE: {
        NEED(SerializedFMUstateSize);
        size_t size = 0;
        ch->status = p_SerializedFMUstateSize(comp, st, &size);
        ch->n1 = size;
        break;
    }
    case OP_SERIALIZE: NEED(SerializeFMUstate);
        ch->status = n > ISO_PAYLOAD ? fmi2Error : p_SerializeFMUstate(comp, st, (fmi2Byte *)r, n);
        break;
    case OP_DESERIALIZE: {
        NEED(DeSerializeFMUstate);
        fmi2FMUstate s = NULL;
        ch->status = p_DeSerializeFMUstate(comp, (const fmi2Byte *)q, n, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    case OP_DIR_DERIV: {
        NEED(GetDirectionalDerivative);
        size_t nz = (size_t)ch->n1;
        const fmi2ValueReference *z = vr + n;
        const fmi2Real *dv = (const fmi2Real *)(q + align8(4 * (n + nz)));
        ch->status = p_GetDirectionalDerivative(comp, vr, n, z, nz, dv, (fmi2Real *)r);
        break;
    }
    case OP_SET_IN_DERIV: {
        NEED(SetRealInputDerivatives);
        const fmi2Integer *order = (const fmi2Integer *)(q + align8(4 * n));
        const fmi2Real *v = (const fmi2Real *)(q + align8(4 * n) + align8(4 * n));
        ch->status = p_SetRealInputDerivatives(comp, vr, n, order, v);
        break;
    }
    case OP_GET_OUT_DERIV: {
        NEED(GetRealOutputDerivatives);
        const fmi2Integer *order = (const fmi2Integer *)(q + align8(4 * n));
        ch->status = p_GetRealOutputDerivatives(comp, vr, n, order, (fmi2Real *)r);
        break;
    }
    case OP_GET_STATUS: NEED(GetStatus);
        ch->status = p_GetStatus(comp, ch->i0, (fmi2Status *)r); break;
    case OP_GET_REAL_STATUS: NEED(GetRealStatus);
        ch->status = p_GetRealStatus(comp, ch->i0, (fmi2Real *)r); break;
    case OP_GET_INTEGER_STATUS: NEED(GetIntegerStatus);
        ch->status = p_GetIntegerStatus(comp, ch->i0, (fmi2Integer *)r); break;
    case OP_GET_BOOLEAN_STATUS: NEED(GetBooleanStatus);
        ch->status = p_GetBooleanStatus(comp, ch->i0, (fmi2Boolean *)r); break;
    case OP_GET_STRING_STATUS: {
        NEED(GetStringStatus);
        fmi2String s = NULL;
        ch->status = p_GetStringStatus(comp, ch->i0, &s);
        if (ch->status <= fmi2Warning) strings_out(&s, 1);
        break;
    }
    case OP_DEBUG_LOGGING: {
        NEED(SetDebugLogging);
        fmi2String *v = calloc(n ? n : 1, sizeof *v);
        if (!v) { ch->status = fmi2Error; break; }
        strings_in(q, n, v);
        ch->status = p_SetDebugLogging(comp, ch->i0, n, v);
        free(v);
        break;
    }
    default: ch->status = fmi2Error;
    }
}

#include "_isolate_host3.c"
#include "_isolate_host_me.c"

int main(int argc, char **argv) {
    if (argc < 4 || argc > 6) {
        fprintf(stderr, "usage: %s FD LIBRARY PARENT_PID [PRELOAD [PYTHONPATH]]\n", argv[0]);
        return 2;
    }
    int fd = atoi(argv[1]);
    parent = (pid_t)atol(argv[3]);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) return 0;
    signal(SIGINT, SIG_IGN);
    signal(SIGTERM, SIG_IGN);
    struct rlimit nocore = {0, 0};
    setrlimit(RLIMIT_CORE, &nocore);
    ch = mmap(NULL, sizeof(Channel), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (ch == MAP_FAILED) return 3;
    close(fd);
    iso_spin_init(&spin, SPIN_S);
    /* the library's own folder as working directory while it loads (as FMPy does: some FMU
     * binaries find their dependencies so) */
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", argv[2]);
    char *slash = strrchr(dir, '/');
    char cwd[4096];
    int have_cwd = getcwd(cwd, sizeof cwd) != NULL;
    if (slash) { *slash = 0; if (chdir(dir)) { /* keep the current folder */ } }
    if (argc > 5 && argv[5][0]) setenv("PYTHONPATH", argv[5], 1);
    if (argc > 4 && argv[4][0] && !dlopen(argv[4], RTLD_NOW | RTLD_GLOBAL)) {
        snprintf(ch->log_text, sizeof ch->log_text, "%s", dlerror());
        return 4;
    }
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (have_cwd && chdir(cwd)) { /* keep the library folder */ }
    if (!lib) {
        snprintf(ch->log_text, sizeof ch->log_text, "%s", dlerror());
        return 4;
    }
    if (ch->version == 3) load3(lib); else load(lib);
    load_me(lib, ch->version);
    seen_to_host = 0;                 /* the first request may be posted already */
    uint32_t done = 0;
    for (;;) {
        wait_proxy();
        uint32_t req = atomic_load(&ch->req);
        if (req == done) continue;                /* a log acknowledgement, not a request */
        int op = ch->op;
        ch->failed_op = OP_NONE;
        ch->status = fmi2OK;
        if (ch->nbatch || ch->pend_time_set || ch->pend_nx) apply_deferred();
        if (ch->failed_op == OP_NONE) {
            atomic_store(&ch->running, op);
            if (op >= OP_SET_TIME) execute_me(op);
            else if (ch->version == 3) execute3(op);
            else execute(op);
        }
        atomic_store(&ch->running, -1);
        done = req;
        atomic_store(&ch->resp, req);
        iso_ring(&ch->to_proxy, &ch->proxy_sleeping);
        if (op == OP_FREE) iso_spin_report(&spin, "host");
        if (op == OP_FREE) return 0;
    }
}
