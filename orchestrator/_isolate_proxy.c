/* Isolation proxy: an FMI 2.0 and FMI 3.0 co-simulation and Model Exchange library that the
 * master loads in place of an FMU's own binary (orchestrator/isolation.py). Each instance starts
 * a host process (_isolate_host.c) that loads the real binary, and forwards every FMI call over
 * a shared-memory channel (_isolate.h). To the master (the Python loop and the C kernels alike)
 * it is an FMU with the FMI signatures, so nothing in the master changes.
 *
 * This file is what both versions share: the instance (Proxy), the host's start and end, the
 * round trip (post, wait with the adaptive spin, the host's liveness, the call timeout, an
 * interrupt), a doStep posted without waiting and collected by the next call, and the value
 * transfers with the deferred sets and prefetched gets. The FMI calls are in the files
 * included at the end: FMI 2.0 in _isolate_proxy2.c, its Model Exchange calls in
 * _isolate_proxy_me.c, FMI 3.0 in _isolate_proxy3.c (one library, one translation unit).
 *
 * Before fmi2Instantiate, isolate_configure(host, library, timeout) names the host program,
 * the real binary and the call timeout for the next instance created on this thread.
 *
 * When the host dies (signal, abort, exit) or a call does not return within the timeout (the
 * host is then killed), the call returns fmi2Fatal after logging what happened; every later
 * call returns fmi2Fatal at once. isolate_failure() gives the details (how it died, the FMI call
 * the host was executing, its pid) for the master's error message.
 */
#define _GNU_SOURCE
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/wait.h>

#include "_isolate.h"

extern char **environ;

#define SLICE_S 0.02
#define FREE_LIMIT_S 10.0
#define SPIN_S 20e-6     /* the adaptive spin's window (_isolate.h) */

enum { ALIVE = 0, EXITED = 1, SIGNALLED = 2, TIMED_OUT = 3, INTERRUPTED = 4 };

/* SIGINT/SIGTERM while a call waits: the master's own handler (chained) cannot run until the
 * call returns, so the wait ends the call itself (the host is killed, the call returns
 * fmi2Fatal, isolate_failure says INTERRUPTED and which signal). */
static volatile sig_atomic_t interrupted;
static struct sigaction chained[2];
static const int watched[2] = {SIGINT, SIGTERM};

static void on_signal(int sig, siginfo_t *info, void *ctx) {
    interrupted = sig;
    const struct sigaction *old = &chained[sig == SIGTERM];
    if (old->sa_flags & SA_SIGINFO) {
        if (old->sa_sigaction) old->sa_sigaction(sig, info, ctx);
    } else if (old->sa_handler == SIG_DFL) {
        signal(sig, SIG_DFL);
        raise(sig);
    } else if (old->sa_handler != SIG_IGN && old->sa_handler) {
        old->sa_handler(sig);
    }
}

static void watch_signals(void) {
    for (int k = 0; k < 2; k++) {
        struct sigaction cur, act;
        if (sigaction(watched[k], NULL, &cur) != 0) continue;
        if ((cur.sa_flags & SA_SIGINFO) && cur.sa_sigaction == on_signal) continue;
        chained[k] = cur;
        memset(&act, 0, sizeof act);
        act.sa_sigaction = on_signal;
        act.sa_flags = SA_SIGINFO | (cur.sa_flags & SA_ONSTACK);
        sigemptyset(&act.sa_mask);
        sigaction(watched[k], &act, NULL);
    }
}

void isolate_clear_interrupt(void) { interrupted = 0; }

typedef struct {
    Channel *ch;
    int fd;
    pid_t pid;
    int dead;                /* ALIVE or how it ended */
    int code;                /* exit status or signal number */
    int dead_op;             /* the call the host was executing */
    int dead_sent;           /* OP_DO_STEP if it died in a step collected by a later call */
    double time;             /* the FMU's simulation time (NaN before fmi2SetupExperiment) */
    double dead_time;        /* its time when the host died */
    uint32_t seq, seen;
    uint32_t posted;         /* sequence number of the request waiting for its answer */
    double posted_at;        /* when it was posted (call timeout) */
    int async_step;          /* fmi2DoStep returns once posted (isolate_async_step) */
    int inflight;            /* such an fmi2DoStep has not been collected yet */
    int step_failed;         /* the last collected one failed: its status was returned */
    int step_terminated;     /* FMI 3.0: it asked to end the simulation (discarded) */
    double step_last;        /* then its lastSuccessfulTime */
    int settling;            /* collecting it now */
    double timeout;
    IsoSpin spin;
    fmi2CallbackFunctions cb;
    char name[256];
    int step_mode;           /* after fmi2ExitInitializationMode: SetReal deferred */
    int after_step;          /* no call but gets since the last fmi2DoStep */
    int pf_valid;            /* ch->pf_val holds this step's Reals */
    int fatal;               /* the real FMU returned fmi2Fatal: call nothing more */
    char *strbuf;
    size_t strcap;
    fmi2String *strptr;
    size_t strn;
    int version;             /* 3: made by an fmi3Instantiate... (else FMI 2.0) */
    int me;                  /* a Model Exchange instance: SetTime, SetContinuousStates deferred */
    fmi3LogMessageCallback log3;
    fmi3InstanceEnvironment env3;
} Proxy;

static __thread struct {
    int set;
    char host[4096], library[4096], preload[4096], pythonpath[65536];
    double timeout;
} config;

int isolate_abi(void) { return ISO_ABI; }

int isolate_configure(const char *host, const char *library, double timeout,
                      const char *preload, const char *pythonpath) {
    if (!preload) preload = "";
    if (!pythonpath) pythonpath = "";
    if (!host || !library || strlen(host) >= sizeof config.host
        || strlen(library) >= sizeof config.library || strlen(preload) >= sizeof config.preload
        || strlen(pythonpath) >= sizeof config.pythonpath)
        return -1;
    strcpy(config.host, host);
    strcpy(config.library, library);
    strcpy(config.preload, preload);
    strcpy(config.pythonpath, pythonpath);
    config.timeout = timeout > 0 ? timeout : 0.0;
    config.set = 1;
    return 0;
}

int isolate_failure(fmi2Component c, int *how, int *code, int *op, int *pid, double *time) {
    Proxy *p = c;
    if (!p) return -1;
    *how = p->dead;
    *code = p->code;
    *op = p->dead_op;
    *pid = (int)p->pid;
    *time = p->dead_time;
    return 0;
}

/* fmi2DoStep or fmi3DoStep of this co-simulation instance returns as soon as it is posted
 * (on != 0): the host steps while the master steps the other components; the next call
 * collects the answer, and a failed step is that call's status (isolate_step_failed; FMI 3.0:
 * terminateSimulation too, isolate_step_terminated). -1 if not possible. */
int isolate_async_step(fmi2Component c, int on) {
    Proxy *p = c;
    if (!p || p->me) return -1;
    p->async_step = on != 0;
    return 0;
}

/* OP_DO_STEP if the last failed status came from an fmi2DoStep collected by a later call (its
 * time in *t), else -1 */
int isolate_step_failed(fmi2Component c, double *t) {
    Proxy *p = c;
    if (!p || !p->step_failed) return -1;
    *t = p->ch->d0;
    return OP_DO_STEP;
}

/* 1 if the failed status of the last call came from a posted fmi3DoStep that asked to end
 * the simulation (its lastSuccessfulTime in *last), else 0 */
int isolate_step_terminated(fmi2Component c, double *last) {
    Proxy *p = c;
    if (!p || !p->step_failed || !p->step_terminated) return 0;
    *last = p->step_last;
    return 1;
}

/* OP_DO_STEP if the host died in an fmi2DoStep that a later call collected (the call to name
 * as the one it was sent with), else -1 */
int isolate_failure_sent(fmi2Component c) { return c ? ((Proxy *)c)->dead_sent : 0; }

/* requests sent to the host so far (round trips; deferred sets and prefetched gets are none) */
unsigned isolate_requests(fmi2Component c) { return c ? ((Proxy *)c)->seq : 0; }

const char *isolate_op_name(int op) { return iso_name(2, op); }
const char *isolate_op_name3(int op) { return iso_name(3, op); }

/* ---------------------------------------------------------------- logging */

/* one message to the master's logger: FMI 3.0's takes the text, FMI 2.0's a format */
static void emit(Proxy *p, int st, const char *category, const char *text) {
    if (p->version == 3) {
        if (p->log3) p->log3(p->env3, (fmi3Status)st, category, text);
        return;
    }
    if (!p->cb.logger) return;
    char out[sizeof p->ch->log_text * 2];
    size_t j = 0;                              /* escape % */
    for (size_t i = 0; text[i] && j + 2 < sizeof out; i++) {
        if (text[i] == '%') out[j++] = '%';
        out[j++] = text[i];
    }
    out[j] = 0;
    p->cb.logger(p->cb.componentEnvironment, p->name, (fmi2Status)st, category, out);
}

static void plog(Proxy *p, fmi2Status st, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(p, st, st >= fmi2Error ? "logStatusFatal" : "logStatusWarning", buf);
}

static void deliver_log(Proxy *p) {
    emit(p, p->ch->log_status, p->ch->log_category, p->ch->log_text);
}

/* ---------------------------------------------------------------- the round trip */

static void reap(Proxy *p, int status) {
    if (WIFSIGNALED(status)) {
        p->dead = SIGNALLED;
        p->code = WTERMSIG(status);
    } else {
        p->dead = EXITED;
        p->code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
}

static fmi2Status died(Proxy *p, int op) {
    int running = atomic_load(&p->ch->running);
    p->dead_sent = p->settling ? OP_DO_STEP : -1;
    p->dead_op = running >= 0 ? running : op;
    /* the values read with fmi2DoStep are those at its end */
    p->dead_time = op == OP_DO_STEP && p->dead_op == OP_GET_REAL ? p->ch->d0 + p->ch->d1
                                                                 : p->time;
    if (p->dead == INTERRUPTED)
        plog(p, fmi2Fatal, "%s interrupted by signal %d (%s): the isolated process (pid %d) "
             "was killed", iso_name(p->version, p->dead_op), p->code, strsignal(p->code), (int)p->pid);
    else if (p->dead == TIMED_OUT)
        plog(p, fmi2Fatal, "%s did not return within %g s: the isolated process (pid %d) was "
             "killed", iso_name(p->version, p->dead_op), p->timeout > 0 ? p->timeout : FREE_LIMIT_S,
             (int)p->pid);
    else if (p->dead == SIGNALLED)
        plog(p, fmi2Fatal, "the isolated process (pid %d) was killed by signal %d (%s) in %s",
             (int)p->pid, p->code, strsignal(p->code), iso_name(p->version, p->dead_op));
    else
        plog(p, fmi2Fatal, "the isolated process (pid %d) exited with status %d in %s%s%s",
             (int)p->pid, p->code, iso_name(p->version, p->dead_op),
             p->ch->log_text[0] && op == OP_INSTANTIATE ? ": " : "",
             op == OP_INSTANTIATE ? p->ch->log_text : "");
    return fmi2Fatal;
}

/* Post a request (its arguments in the channel) and ring the host */
static void post(Proxy *p, int op) {
    Channel *ch = p->ch;
    p->step_failed = 0;                /* a new request: an earlier step's failure is told */
    ch->op = op;
    p->posted = ++p->seq;
    atomic_store(&ch->req, p->posted);
    iso_ring(&ch->to_host, &ch->host_sleeping);
    p->posted_at = p->timeout > 0 || op == OP_FREE ? iso_now() : 0.0;
}

/* Wait for the answer to the posted request op (delivering the FMU's log messages meanwhile);
 * its status, or fmi2Fatal when the host died, was killed after the call timeout or by an
 * interrupt */
static fmi2Status answer(Proxy *p, int op) {
    Channel *ch = p->ch;
    /* freeing is bounded even without a call timeout: the run is over, its results written */
    double limit = p->timeout > 0 ? p->timeout : op == OP_FREE ? FREE_LIMIT_S : 0.0;
    int spun = iso_spin(&ch->to_proxy, p->seen, &p->spin);
    for (;;) {
        if (spun || iso_wait(&ch->to_proxy, p->seen, &ch->proxy_sleeping, 0.0, SLICE_S)) {
            spun = 0;
            p->seen = atomic_load(&ch->to_proxy);
            if (atomic_load(&ch->log_pending)) {
                deliver_log(p);
                atomic_store(&ch->log_pending, 0);
                iso_ring(&ch->to_host, &ch->host_sleeping);
            }
            if (atomic_load(&ch->resp) == p->posted) break;
            continue;
        }
        int status;
        if (waitpid(p->pid, &status, WNOHANG) == p->pid) {
            reap(p, status);
            return died(p, op);
        }
        if (interrupted) {
            kill(p->pid, SIGKILL);
            waitpid(p->pid, &status, 0);
            p->dead = INTERRUPTED;
            p->code = interrupted;
            return died(p, op);
        }
        if (limit > 0 && iso_now() - p->posted_at > limit) {
            kill(p->pid, SIGKILL);
            waitpid(p->pid, &status, 0);
            p->dead = TIMED_OUT;
            p->code = SIGKILL;
            return died(p, op);
        }
    }
    ch->npend = ch->nbatch = 0;
    ch->pend_time_set = 0;
    ch->pend_nx = 0;
    if (ch->failed_op != OP_NONE)
        plog(p, ch->status, "%s returned status %d (its values were sent with %s)",
             iso_name(p->version, ch->failed_op), ch->status, iso_name(p->version, op));
    if (ch->status == fmi2Fatal) p->fatal = 1;
    return (fmi2Status)ch->status;
}

/* After an fmi2DoStep answered (st): the FMU's time, the prefetched Reals */
static void step_done(Proxy *p, fmi2Status st) {
    Channel *ch = p->ch;
    if (st <= fmi2Warning) {
        p->time = ch->d0 + ch->d1;
        p->after_step = 1;
        p->pf_valid = ch->npf && ch->pf_status >= 0 && ch->pf_status <= fmi2Warning;
    }
}

/* After a posted fmi3DoStep answered (st): its out-arguments as the status, as the
 * in-process master reads them (orchestrator/fmi3_instance.py): terminateSimulation makes it a
 * discarded step whose lastSuccessfulTime isolate_step_terminated gives; an early return
 * cannot be continued from here (steps are posted only when it is not allowed), an error;
 * eventHandlingNeeded is not used (no event mode) */
static fmi2Status step_done3(Proxy *p, fmi2Status st) {
    Channel *ch = p->ch;
    if (p->dead) return st;
    if (ch->terminate) {
        p->step_terminated = 1;
        p->step_last = ch->last_successful_time;
        return fmi2Discard;
    }
    if (st <= fmi2Warning && ch->early_return) {
        plog(p, fmi2Error, "fmi3DoStep returned early at lastSuccessfulTime=%.17g (step %.17g "
             "-> %.17g), which it was not allowed to", ch->last_successful_time, ch->d0,
             ch->d0 + ch->d1);
        return fmi2Error;
    }
    step_done(p, st);
    return st;
}

/* Collect the answer of a doStep posted without waiting (isolate_async_step). A failure is
 * the status of the call that collects it; isolate_step_failed then says so. */
static fmi2Status settle(Proxy *p) {
    p->inflight = 0;
    p->settling = 1;
    p->step_terminated = 0;
    fmi2Status st = answer(p, OP_DO_STEP);
    p->settling = 0;
    if (p->version == 3) st = step_done3(p, st);
    else step_done(p, st);
    p->step_failed = st > fmi2Warning;
    return st;
}

/* A doStep's arguments into the channel; posted without waiting (1) when this instance
 * posts its steps (isolate_async_step), else 0 (the caller sends it and waits) */
static int step_posted(Proxy *p, double t, double h, int noSetPrior) {
    Channel *ch = p->ch;
    ch->d0 = t;
    ch->d1 = h;
    ch->i0 = noSetPrior;
    p->time = t;
    if (!p->async_step) return 0;
    p->pf_valid = 0;                   /* the host steps while the master goes on */
    p->after_step = 0;
    post(p, OP_DO_STEP);
    p->inflight = 1;
    return 1;
}

static fmi2Status call(Proxy *p, int op) {
    if (p->dead) return fmi2Fatal;
    if (p->inflight) {
        fmi2Status st = settle(p);
        if (st > fmi2Warning) return st;
    }
    post(p, op);
    return answer(p, op);
}

/* Any call but a get ends the validity of the prefetched Reals */
static fmi2Status plain(Proxy *p, int op) {
    p->pf_valid = 0;
    p->after_step = 0;
    return call(p, op);
}

static int fits(Proxy *p, size_t bytes) {
    if (bytes <= ISO_PAYLOAD) return 1;
    plog(p, fmi2Error, "%zu bytes of arguments exceed the isolation channel's %u", bytes,
         ISO_PAYLOAD);
    return 0;
}

static size_t align8(size_t n) { return (n + 7u) & ~(size_t)7u; }

/* every call first collects an fmi2DoStep still in flight (and fails with it) */
#define PROXY(c) Proxy *p = (Proxy *)(c); if (!p) return fmi2Error; \
    if (p->dead) return fmi2Fatal; \
    if (p->inflight) { fmi2Status settled_ = settle(p); \
                       if (settled_ > fmi2Warning) return settled_; }

/* ---------------------------------------------------------------- the host's start */

static size_t put_str(unsigned char *dst, size_t off, const char *s) {
    size_t len = strlen(s ? s : "") + 1;
    if (off + len > ISO_PAYLOAD) return (size_t)-1;
    memcpy(dst + off, s ? s : "", len);
    return off + len;
}

static int spawn_host(Proxy *p) {
    int fd = memfd_create("orchestrator-isolate", MFD_CLOEXEC);
    if (fd < 0) return -1;
    if (ftruncate(fd, sizeof(Channel)) != 0) { close(fd); return -1; }
    p->ch = mmap(NULL, sizeof(Channel), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (p->ch == MAP_FAILED) { p->ch = NULL; close(fd); return -1; }
    p->fd = fd;
    p->ch->abi = ISO_ABI;
    p->ch->version = p->version == 3 ? 3 : 2;
    atomic_store(&p->ch->running, -1);
    char fdarg[16], ppid[32];
    snprintf(fdarg, sizeof fdarg, "%d", 3);
    snprintf(ppid, sizeof ppid, "%ld", (long)getpid());
    char *argv[] = {config.host, fdarg, config.library, ppid, config.preload,
                    config.pythonpath, NULL};
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t at;
    posix_spawn_file_actions_init(&fa);
    posix_spawnattr_init(&at);
    int src = fd;
    if (src == 3) {                      /* dup2 onto itself would keep FD_CLOEXEC */
        src = dup(fd);
        if (src < 0) return -1;
    }
    posix_spawn_file_actions_adddup2(&fa, src, 3);
    sigset_t none, all;
    sigemptyset(&none);
    sigfillset(&all);
    posix_spawnattr_setsigmask(&at, &none);
    posix_spawnattr_setsigdefault(&at, &all);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    int rc = posix_spawn(&p->pid, config.host, &fa, &at, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&at);
    if (src != fd) close(src);
    return rc == 0 ? 0 : -1;
}

/* Start the configured host for a new instance (its name and logger set, version 2 or 3);
 * 0, or -1 (logged, p freed) */
static int start_host(Proxy *p, int version) {
    p->version = version;
    if (!config.set) {
        plog(p, fmi2Error, "the isolation proxy was not configured (isolate_configure)");
        free(p);
        return -1;
    }
    config.set = 0;
    p->timeout = config.timeout;
    p->time = p->dead_time = NAN;
    iso_spin_init(&p->spin, SPIN_S);
    watch_signals();
    if (spawn_host(p) != 0) {
        plog(p, fmi2Error, "cannot start the isolation host %s: %s", config.host,
             strerror(errno));
        if (p->ch) munmap(p->ch, sizeof(Channel));
        if (p->fd > 0) close(p->fd);
        free(p);
        return -1;
    }
    p->seen = atomic_load(&p->ch->to_proxy);
    return 0;
}

/* After the instantiate request (its arguments in the channel, ok = 0 if they did not fit):
 * the instance, or NULL with the host ended and p freed */
static Proxy *instantiated(Proxy *p, int ok) {
    if (!ok || call(p, OP_INSTANTIATE) > fmi2Warning) {
        if (!p->dead) {
            kill(p->pid, SIGKILL);
            waitpid(p->pid, NULL, 0);
        }
        munmap(p->ch, sizeof(Channel));
        close(p->fd);
        free(p);
        return NULL;
    }
    return p;
}

/* ---------------------------------------------------------------- values */

/* Get n values (nv: their count with arrays; n for scalars) of size bytes each */
static fmi2Status get_values(Proxy *p, int op, const uint32_t vr[], size_t n, void *out,
                             size_t size, size_t nv) {
    Channel *ch = p->ch;
    if (!fits(p, 4 * n) || !fits(p, size * nv)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    ch->n0 = n;
    ch->n1 = nv;
    fmi2Status st = call(p, op);
    if (st <= fmi2Warning) memcpy(out, ch->resp_data, size * nv);
    return st;
}

static fmi2Status set_values(Proxy *p, int op, const uint32_t vr[], size_t n, const void *v,
                             size_t size, size_t nv) {
    Channel *ch = p->ch;
    size_t off = align8(4 * n);
    if (!fits(p, off + size * nv)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    memcpy(ch->req_data + off, v, size * nv);
    ch->n0 = n;
    ch->n1 = nv;
    return plain(p, op);
}

/* A get of n scalar Reals: answered from the copy the host read right after the last step
 * when they are the ones read then (1, *st its status); else, the first get after a step,
 * they are marked to be read after the next step (0: ask the host) */
static int prefetched(Proxy *p, const uint32_t vr[], size_t n, double out[], int *st) {
    Channel *ch = p->ch;
    if (p->pf_valid && n == ch->npf && memcmp(vr, ch->pf_vr, 4 * n) == 0) {
        memcpy(out, ch->pf_val, 8 * n);
        *st = ch->pf_status;
        return 1;
    }
    if (p->after_step && n <= ISO_MAXPF && ch->nbatch == 0) {
        memcpy(ch->pf_vr, vr, 4 * n);
        ch->npf = (uint32_t)n;
    }
    return 0;
}

/* The response's ch->n1 bytes (strings, binaries) copied into the instance's buffer, which the
 * caller may read until the next such get (FMI's rule); NULL when out of memory */
static const char *kept(Proxy *p) {
    size_t len = (size_t)p->ch->n1;
    if (len > p->strcap) {
        char *b = realloc(p->strbuf, len);
        if (!b) return NULL;
        p->strbuf = b;
        p->strcap = len;
    }
    if (len) memcpy(p->strbuf, p->ch->resp_data, len);
    return p->strbuf ? p->strbuf : "";    /* nothing asked, nothing kept yet */
}

#include "_isolate_proxy2.c"
#include "_isolate_proxy_me.c"
#include "_isolate_proxy3.c"
