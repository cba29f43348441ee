/* The channel between the isolation proxy (_isolate_proxy.c, loaded by the master in place of an
 * FMU's library) and the host (_isolate_host.c, a child process that loads the real library).
 *
 * One shared-memory Channel per isolated component (a memfd mapped by both). Each side rings the
 * other's doorbell (a futex word it increments) after posting: the proxy a request, the host its
 * answer or a log message of the FMU. A waiter spins briefly on the doorbell, then sleeps on the
 * futex in short slices (between slices the proxy checks that the child lives and the call
 * timeout; the host that its parent lives). One round trip per FMI call; SetReal values in step
 * mode travel with the next request, and the Reals read after the previous DoStep are read back
 * with the next DoStep (prefetch), so a macro step of set + doStep + get is one round trip. Model
 * Exchange: SetTime and SetContinuousStates travel with the next request too (applied before it
 * in that order: time, states, the deferred SetReals), so one right-hand side evaluation
 * (set time, set states, get derivatives) is one round trip.
 */
#ifndef ORCHESTRATOR_ISOLATE_H
#define ORCHESTRATOR_ISOLATE_H

#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "fmi3FunctionTypes.h"

#define ISO_ABI 2
#define ISO_PAYLOAD (1u << 20)   /* bytes of each payload area (request, answer) */
#define ISO_MAXP 4096            /* deferred SetReal values */
#define ISO_MAXB 64              /* deferred SetReal calls */
#define ISO_MAXPF 4096           /* prefetched Reals */
#define ISO_MAXX 4096            /* deferred continuous states (Model Exchange) */

/* operations: one per forwarded FMI call (names in iso_op_name, also isolation.py) */
enum {
    OP_NONE = 0, OP_INSTANTIATE, OP_FREE, OP_SETUP, OP_ENTER_INIT, OP_EXIT_INIT, OP_TERMINATE,
    OP_RESET, OP_GET_REAL, OP_GET_INTEGER, OP_GET_BOOLEAN, OP_GET_STRING, OP_SET_REAL,
    OP_SET_INTEGER, OP_SET_BOOLEAN, OP_SET_STRING, OP_DO_STEP, OP_CANCEL_STEP, OP_GET_STATE,
    OP_SET_STATE, OP_FREE_STATE, OP_STATE_SIZE, OP_SERIALIZE, OP_DESERIALIZE, OP_DIR_DERIV,
    OP_SET_IN_DERIV, OP_GET_OUT_DERIV, OP_GET_STATUS, OP_GET_REAL_STATUS, OP_GET_INTEGER_STATUS,
    OP_GET_BOOLEAN_STATUS, OP_GET_STRING_STATUS, OP_DEBUG_LOGGING,
    /* FMI 3.0 only (the calls both versions have share the ops above) */
    OP_GET_FLOAT32, OP_SET_FLOAT32, OP_GET_INT8, OP_SET_INT8, OP_GET_UINT8, OP_SET_UINT8,
    OP_GET_INT16, OP_SET_INT16, OP_GET_UINT16, OP_SET_UINT16, OP_GET_UINT32, OP_SET_UINT32,
    OP_GET_INT64, OP_SET_INT64, OP_GET_UINT64, OP_SET_UINT64, OP_GET_BINARY, OP_SET_BINARY,
    /* Model Exchange (both versions) */
    OP_SET_TIME, OP_SET_STATES, OP_GET_STATES, OP_GET_DERIVATIVES, OP_GET_EVENT_INDICATORS,
    OP_GET_NOMINALS, OP_COMPLETED_STEP, OP_ENTER_EVENT_MODE, OP_NEW_DISCRETE_STATES,
    OP_ENTER_CT_MODE,
    OP_COUNT
};

static const char *const iso_op_names[OP_COUNT] = {
    "(none)", "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment",
    "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
    "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2DoStep", "fmi2CancelStep",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
    "fmi2SetDebugLogging",
    [OP_SET_TIME] = "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetContinuousStates",
    "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetNominalsOfContinuousStates",
    "fmi2CompletedIntegratorStep", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode"};

/* the same ops of an FMI 3.0 library (NULL: no such call in FMI 3.0) */
static const char *const iso_op_names3[OP_COUNT] = {
    "(none)", "fmi3InstantiateCoSimulation", "fmi3FreeInstance", NULL,
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset",
    "fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3GetString", "fmi3SetFloat64",
    "fmi3SetInt32", "fmi3SetBoolean", "fmi3SetString", "fmi3DoStep", NULL,
    "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState", NULL, NULL, NULL, NULL, NULL, NULL,
    NULL, NULL, "fmi3SetDebugLogging",
    "fmi3GetFloat32", "fmi3SetFloat32", "fmi3GetInt8", "fmi3SetInt8", "fmi3GetUInt8",
    "fmi3SetUInt8", "fmi3GetInt16", "fmi3SetInt16", "fmi3GetUInt16", "fmi3SetUInt16",
    "fmi3GetUInt32", "fmi3SetUInt32", "fmi3GetInt64", "fmi3SetInt64", "fmi3GetUInt64",
    "fmi3SetUInt64", "fmi3GetBinary", "fmi3SetBinary",
    "fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStates",
    "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
    "fmi3GetNominalsOfContinuousStates", "fmi3CompletedIntegratorStep", "fmi3EnterEventMode",
    "fmi3UpdateDiscreteStates", "fmi3EnterContinuousTimeMode"};

/* the name of an op in messages: its FMI 2.0 or 3.0 function */
static inline const char *iso_name(int version, int op) {
    const char *s = op >= 0 && op < OP_COUNT
        ? (version == 3 ? iso_op_names3 : iso_op_names)[op] : NULL;
    return s ? s : "(unknown call)";
}

typedef struct {
    _Atomic uint32_t to_host;        /* doorbell rung by the proxy (request, log read) */
    _Atomic uint32_t to_proxy;       /* doorbell rung by the host (answer, log message) */
    _Atomic uint32_t host_sleeping;  /* the host sleeps on to_host: wake it */
    _Atomic uint32_t proxy_sleeping;
    _Atomic uint32_t req;            /* sequence number of the posted request */
    _Atomic uint32_t resp;           /* sequence number of the answered request */
    _Atomic uint32_t log_pending;    /* the host posted a log message, waits for it to be read */
    _Atomic int32_t running;         /* op the host is executing (crash reports); -1 none */
    int32_t abi;
    int32_t version;                 /* FMI version of the library the host loads: 2 or 3 */
    int32_t op, status;
    int32_t failed_op;               /* the deferred call that failed (OP_SET_REAL, OP_SET_TIME,
                                        OP_SET_STATES), else OP_NONE */
    int32_t i0, i1;
    double d0, d1, d2, d3;
    uint64_t n0, n1;
    uint64_t handle;                 /* FMU state handle (the host's pointer) */
    /* SetReal calls deferred to the next request (applied in order before it) */
    uint32_t npend, nbatch;
    uint32_t batch_end[ISO_MAXB];
    fmi2ValueReference pend_vr[ISO_MAXP];
    double pend_val[ISO_MAXP];
    /* Model Exchange: time and continuous states deferred to the next request */
    int32_t pend_time_set;
    double pend_time;
    uint32_t pend_nx;                /* 0: no states deferred */
    double pend_x[ISO_MAXX];
    /* Reals the host reads after each DoStep (the proxy learns them from the GetReal after) */
    uint32_t npf;
    int32_t pf_status;               /* status of that read, -1 not read */
    fmi2ValueReference pf_vr[ISO_MAXPF];
    double pf_val[ISO_MAXPF];
    /* fmi3DoStep's out-arguments */
    int32_t event_needed, terminate, early_return;
    double last_successful_time;
    /* one log message of the FMU */
    int32_t log_status;
    char log_category[128];
    char log_text[8192];
    /* payloads: arguments, results */
    unsigned char req_data[ISO_PAYLOAD];
    unsigned char resp_data[ISO_PAYLOAD];
} Channel;

/* ---------------------------------------------------------------- doorbells */
#include <errno.h>
#include <linux/futex.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

static inline double iso_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static inline void iso_ring(_Atomic uint32_t *bell, _Atomic uint32_t *sleeping) {
    atomic_fetch_add(bell, 1);
    if (atomic_load(sleeping))
        syscall(SYS_futex, (uint32_t *)bell, FUTEX_WAKE, 1, NULL, NULL, 0);
}

static inline void iso_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

/* Adaptive spin before sleeping: a waiter spins up to max_s for the peer's ring, and keeps
 * doing so while that pays (the peer answers within the window, as on a machine with a core
 * free for each side); each spin that ends without the ring makes it skip the next 1, 2, 4 ...
 * (at most ISO_SPIN_SKIP_MAX) waits before it tries again, so on a loaded machine, where the
 * peer is not running while one spins, it costs almost nothing. Fixed (no adaptation) when
 * fixed is set; max_s 0 (one CPU) never spins. */
#define ISO_SPIN_SKIP_MAX 256u

typedef struct {
    double max_s;
    int fixed;
    uint32_t skip, backoff;
    /* waits: rung before the spin, during it, not within it, spin skipped */
    unsigned long ready, ok, fail, skipped;
} IsoSpin;
#define ISO_STAT(sp, f) ((sp)->f++)

/* ORCHESTRATOR_ISOLATE_STATS=1: each side prints its waits to stderr when the instance is
 * freed (to see on a given machine whether the spin pays) */
static inline void iso_spin_report(const IsoSpin *sp, const char *side) {
    if (getenv("ORCHESTRATOR_ISOLATE_STATS"))
        fprintf(stderr, "isolation %s waits: %lu answered at once, %lu within the %.0f us spin, "
                "%lu after it, %lu without spinning\n", side, sp->ready, sp->ok,
                sp->max_s * 1e6, sp->fail, sp->skipped);
}

static inline void iso_spin_init(IsoSpin *sp, double adaptive_s) {
    const char *env = getenv("ORCHESTRATOR_ISOLATE_SPIN_US");
    sp->fixed = env != NULL;
    sp->max_s = env ? atof(env) * 1e-6 : sysconf(_SC_NPROCESSORS_ONLN) > 1 ? adaptive_s : 0.0;
    sp->skip = 0;
    sp->backoff = 1;
}

/* 1 once *bell differs from seen within the spin, else 0 (then sleep with iso_wait) */
static inline int iso_spin(_Atomic uint32_t *bell, uint32_t seen, IsoSpin *sp) {
    if (atomic_load(bell) != seen) { ISO_STAT(sp, ready); return 1; }
    if (sp->max_s <= 0) return 0;
    if (sp->skip) {
        sp->skip--;
        ISO_STAT(sp, skipped);
        return 0;
    }
    double end = iso_now() + sp->max_s;
    int k = 0;
    while (atomic_load(bell) == seen) {
        iso_relax();
        if (++k % 64 == 0 && iso_now() > end) break;
    }
    if (atomic_load(bell) != seen) {
        sp->backoff = 1;
        ISO_STAT(sp, ok);
        return 1;
    }
    ISO_STAT(sp, fail);
    if (!sp->fixed) {
        sp->skip = sp->backoff;
        sp->backoff = sp->backoff < ISO_SPIN_SKIP_MAX ? 2 * sp->backoff : ISO_SPIN_SKIP_MAX;
    }
    return 0;
}

/* Wait until *bell differs from seen: spin for spin_s seconds, then sleep on the futex for at
 * most slice_s. Returns 1 when it changed, 0 after the slice (the caller checks its peer). */
static inline int iso_wait(_Atomic uint32_t *bell, uint32_t seen, _Atomic uint32_t *sleeping,
                           double spin_s, double slice_s) {
    if (atomic_load(bell) != seen) return 1;
    if (spin_s > 0) {
        double end = iso_now() + spin_s;
        int k = 0;
        while (atomic_load(bell) == seen) {
            iso_relax();
            if (++k % 64 == 0 && iso_now() > end) break;
        }
        if (atomic_load(bell) != seen) return 1;
    }
    struct timespec ts = {(time_t)slice_s, (long)((slice_s - (double)(time_t)slice_s) * 1e9)};
    atomic_store(sleeping, 1);
    if (atomic_load(bell) == seen)
        syscall(SYS_futex, (uint32_t *)bell, FUTEX_WAIT, seen, &ts, NULL, 0);
    atomic_store(sleeping, 0);
    return atomic_load(bell) != seen;
}

#endif
