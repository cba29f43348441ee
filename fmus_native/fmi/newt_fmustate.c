/* newt_fmustate.c - Get/Set/Free FMU state and the serialized form: bitwise copies of the
 * values, the model state, the time, the mode and the latched error. Part of the
 * version-neutral FMI layer (the same serialized bytes in FMI 2.0 and FMI 3.0). */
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

/* ---- FMU state ---------------------------------------------------------------------------- */

static void snapshot_free(Snapshot *s)
{
    int k;
    if (!s) return;
    for (k = 0; k < NVARS; k++) free(s->s[k]);
    free(s->state);
    free(s->latched);
    s->magic = 0;
    free(s);
}

static Snapshot *snapshot_new(void)
{
    Snapshot *s = (Snapshot *)calloc(1, sizeof(Snapshot));
    if (!s) return NULL;
    s->magic = SNAP_MAGIC;
    s->guid = MODEL_GUID;
    s->state = (unsigned char *)calloc(1, MODEL_STATE_SIZE ? MODEL_STATE_SIZE : 1);
    if (!s->state) {
        free(s);
        return NULL;
    }
    return s;
}

static Snapshot *snapshot_of(void *p)
{
    Snapshot *s = (Snapshot *)p;
    return s && s->magic == SNAP_MAGIC && s->guid && strcmp(s->guid, MODEL_GUID) == 0 ? s : NULL;
}

/* replace the strings of dst by copies of src's (String variables only) */
static int copy_strings(char *dst[], char *const src[])
{
    int k;
    for (k = 0; k < NVARS; k++) {
        char *d;
        if (VARS[k].type != NEWT_STRING) continue;
        d = nl_dup_str(src[k] ? src[k] : "");
        if (!d) return -1;
        free(dst[k]);
        dst[k] = d;
    }
    return 0;
}

static int copy_latched(char **dst, const char *src)
{
    char *d = src ? nl_dup_str(src) : NULL;
    if (src && !d) return -1;
    free(*dst);
    *dst = d;
    return 0;
}

NlStatus nl_get_fmu_state(NewtInstance *inst, const char *fname, void **FMUstate)
{
    struct NewtLayer *L;
    Snapshot *s;
    NOT_NULL(FMUstate, fname);
    L = inst->layer;
    s = snapshot_of(*FMUstate); /* an earlier state of ours is updated in place */
    if (!s && *FMUstate) return nl_fail(inst, "%s: *FMUstate is not NULL and not an FMU state of "
                                        MODEL_NAME, fname);
    if (!s && !(s = snapshot_new())) return nl_fail(inst, "%s: out of memory", fname);
    if (copy_strings(s->s, inst->s) != 0 || copy_latched(&s->latched, L->latched) != 0) {
        if (!*FMUstate) snapshot_free(s);
        return nl_fail(inst, "%s: out of memory", fname);
    }
    s->st = L->st;
    s->dirty = L->dirty;
    s->has_stop = L->has_stop;
    s->t = inst->time;
    s->t_start = L->t_start;
    s->t_stop = L->t_stop;
    memcpy(s->r, inst->r, sizeof s->r);
    memcpy(s->i, inst->i, sizeof s->i);
    if (MODEL_STATE_SIZE) memcpy(s->state, inst->state, MODEL_STATE_SIZE);
    *FMUstate = s;
    return NL_OK;
}

NlStatus nl_set_fmu_state(NewtInstance *inst, const char *fname, void *FMUstate)
{
    struct NewtLayer *L;
    Snapshot *s;
    L = inst->layer;
    s = snapshot_of(FMUstate);
    if (!s) return nl_fail(inst, "%s: not an FMU state of " MODEL_NAME " (%s)", fname,
                           FMUstate ? "foreign or freed" : "NULL");
    if ((s->st & (L->me ? (S_STEP | S_FAILED) : S_ME)) != 0)
        return nl_fail(inst, "%s: an FMU state of a %s instance (state %s) cannot be set in a "
                       "%s instance", fname, L->me ? "co-simulation" : "Model Exchange",
                       nl_state_name(s->st), L->me ? "Model Exchange" : "co-simulation");
    if (copy_strings(inst->s, s->s) != 0 || copy_latched(&L->latched, s->latched) != 0)
        return nl_fail(inst, "%s: out of memory", fname);
    memcpy(inst->r, s->r, sizeof inst->r);
    memcpy(inst->i, s->i, sizeof inst->i);
    if (MODEL_STATE_SIZE) memcpy(inst->state, s->state, MODEL_STATE_SIZE);
    L->st = s->st;
    L->dirty = s->dirty;
    L->has_stop = s->has_stop;
    inst->time = s->t;
    L->t_start = s->t_start;
    L->t_stop = s->t_stop;
    if (L->st & (S_INST | S_INIT)) {
        L->built = 0; /* initialisation rebuilds */
        /* in Initialization Mode the next get rebuilds too (the outputs, states and event
         * indicators readable there are those of the model built for the restored values) */
        if (L->st == S_INIT) L->dirty = 1;
    } else if ((L->st & S_RUNNING) && !nl_params_equal_built(inst)) {
        /* the cache belongs to other parameters: rebuild it (deterministic) */
        double r[NVARS];
        memcpy(r, inst->r, sizeof r);
        if (nl_build(inst) != 0) {
            /* a state with a latched error (e.g. a failed initialisation) need not build */
            memcpy(inst->r, r, sizeof r);
            if (L->latched) return NL_OK;
            return nl_fail(inst, "%s failed: %s", fname, L->msg);
        }
        memcpy(inst->r, r, sizeof r); /* calculated parameters exactly as saved */
    }
    return NL_OK;
}

NlStatus nl_free_fmu_state(NewtInstance *inst, const char *fname, void **FMUstate)
{
    NOT_NULL(FMUstate, fname);
    if (!*FMUstate) return NL_OK;
    if (!snapshot_of(*FMUstate))
        return nl_fail(inst, "%s: not an FMU state of " MODEL_NAME, fname);
    snapshot_free((Snapshot *)*FMUstate);
    *FMUstate = NULL;
    return NL_OK;
}

/* Serialized form (little endian): "NEWTFMU" + format byte, u64 total size, u32 + GUID,
 * u32 NVARS, u64 MODEL_STATE_SIZE, i32 st, dirty, has_stop, f64 t, t_start, t_stop, f64 r[],
 * i32 i[], per String variable u32 + bytes, state bytes, u8 + u32 + latched message,
 * u64 FNV-1a of everything before. */
static const char SER_MAGIC[8] = {'N', 'E', 'W', 'T', 'F', 'M', 'U', 1};

typedef struct {
    unsigned char *p; /* NULL: only count */
    const unsigned char *in;
    size_t pos, size;
    int bad;
} Bytes;

static void put(Bytes *b, const void *data, size_t n)
{
    if (b->p) memcpy(b->p + b->pos, data, n);
    b->pos += n;
}

static void put_u(Bytes *b, uint64_t v, int n)
{
    unsigned char t[8];
    int k;
    for (k = 0; k < n; k++) t[k] = (unsigned char)(v >> (8 * k));
    put(b, t, (size_t)n);
}

static void put_f(Bytes *b, double v)
{
    uint64_t u;
    memcpy(&u, &v, 8);
    put_u(b, u, 8);
}

static const unsigned char *take(Bytes *b, size_t n)
{
    const unsigned char *p;
    if (b->bad || n > b->size - b->pos) {
        b->bad = 1;
        return NULL;
    }
    p = b->in + b->pos;
    b->pos += n;
    return p;
}

static uint64_t take_u(Bytes *b, int n)
{
    const unsigned char *p = take(b, (size_t)n);
    uint64_t v = 0;
    int k;
    if (!p) return 0;
    for (k = n - 1; k >= 0; k--) v = (v << 8) | p[k];
    return v;
}

static double take_f(Bytes *b)
{
    uint64_t u = take_u(b, 8);
    double v;
    memcpy(&v, &u, 8);
    return v;
}

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325u;
    size_t k;
    for (k = 0; k < n; k++) h = (h ^ p[k]) * 0x100000001b3u;
    return h;
}

static void serialize(Bytes *b, const Snapshot *s, size_t total)
{
    int k;
    put(b, SER_MAGIC, 8);
    put_u(b, total, 8);
    put_u(b, strlen(MODEL_GUID), 4);
    put(b, MODEL_GUID, strlen(MODEL_GUID));
    put_u(b, NVARS, 4);
    put_u(b, MODEL_STATE_SIZE, 8);
    put_u(b, (uint32_t)s->st, 4);
    put_u(b, (uint32_t)s->dirty, 4);
    put_u(b, (uint32_t)s->has_stop, 4);
    put_f(b, s->t);
    put_f(b, s->t_start);
    put_f(b, s->t_stop);
    for (k = 0; k < NVARS; k++) put_f(b, s->r[k]);
    for (k = 0; k < NVARS; k++) put_u(b, (uint32_t)s->i[k], 4);
    for (k = 0; k < NVARS; k++) {
        if (VARS[k].type != NEWT_STRING) continue;
        put_u(b, strlen(s->s[k]), 4);
        put(b, s->s[k], strlen(s->s[k]));
    }
    put(b, s->state, MODEL_STATE_SIZE);
    put_u(b, s->latched != NULL, 1);
    put_u(b, s->latched ? strlen(s->latched) : 0, 4);
    if (s->latched) put(b, s->latched, strlen(s->latched));
    put_u(b, b->p ? fnv1a(b->p, b->pos) : 0, 8);
}

static size_t serialized_size(const Snapshot *s)
{
    Bytes b = {NULL, NULL, 0, 0, 0};
    serialize(&b, s, 0);
    return b.pos;
}

NlStatus nl_serialized_size(NewtInstance *inst, const char *fname, void *FMUstate,
                            size_t *size)
{
    Snapshot *s;
    NOT_NULL(size, fname);
    if (!(s = snapshot_of(FMUstate)))
        return nl_fail(inst, "%s: not an FMU state of " MODEL_NAME, fname);
    *size = serialized_size(s);
    return NL_OK;
}

NlStatus nl_serialize(NewtInstance *inst, const char *fname, void *FMUstate,
                      unsigned char *serializedState, size_t size)
{
    Snapshot *s;
    Bytes b = {NULL, NULL, 0, 0, 0};
    size_t need;
    NOT_NULL(serializedState, fname);
    if (!(s = snapshot_of(FMUstate)))
        return nl_fail(inst, "%s: not an FMU state of " MODEL_NAME, fname);
    need = serialized_size(s);
    if (size < need)
        return nl_fail(inst, "%s: size = %lu is too small (need %lu)", fname,
                       (unsigned long)size, (unsigned long)need);
    b.p = serializedState;
    serialize(&b, s, need);
    return NL_OK;
}

/* one of the states this FMI version has (FMI 3.0 has no stepFailed) */
static int valid_state(int st)
{
    return (st == S_INST || st == S_INIT || st == S_STEP || st == S_FAILED || st == S_TERM ||
            st == S_ERROR || st == S_EVENT || st == S_CONT) && (st & NL_STATES);
}

/* parse into s; NULL or the reason the data is refused */
static const char *deserialize(Bytes *b, Snapshot *s)
{
    const unsigned char *p;
    size_t n;
    int k;
    if (b->size < 28 || memcmp(b->in, SER_MAGIC, 8) != 0) return "no Newt FMU state header";
    b->pos = 8;
    if (take_u(b, 8) != b->size) return "size does not match the header";
    b->pos = b->size - 8;
    if (take_u(b, 8) != fnv1a(b->in, b->size - 8)) return "checksum";
    b->pos = 16;
    n = (size_t)take_u(b, 4);
    p = take(b, n);
    if (!p || n != strlen(MODEL_GUID) || memcmp(p, MODEL_GUID, n) != 0)
        return "saved by another FMU (GUID)";
    if (take_u(b, 4) != NVARS || take_u(b, 8) != MODEL_STATE_SIZE) return "layout";
    s->st = (int)take_u(b, 4);
    s->dirty = (int)take_u(b, 4);
    s->has_stop = (int)take_u(b, 4);
    s->t = take_f(b);
    s->t_start = take_f(b);
    s->t_stop = take_f(b);
    for (k = 0; k < NVARS; k++) s->r[k] = take_f(b);
    for (k = 0; k < NVARS; k++) s->i[k] = (int)(int32_t)(uint32_t)take_u(b, 4);
    for (k = 0; k < NVARS; k++) {
        if (VARS[k].type != NEWT_STRING) continue;
        n = (size_t)take_u(b, 4);
        if (!(p = take(b, n))) return "truncated";
        if (!(s->s[k] = (char *)malloc(n + 1))) return "out of memory";
        memcpy(s->s[k], p, n);
        s->s[k][n] = '\0';
        if (strlen(s->s[k]) != n) return "string with NUL";
    }
    if (!(p = take(b, MODEL_STATE_SIZE))) return "truncated";
    if (MODEL_STATE_SIZE) memcpy(s->state, p, MODEL_STATE_SIZE);
    k = (int)take_u(b, 1);
    n = (size_t)take_u(b, 4);
    if (!(p = take(b, n))) return "truncated";
    if (k) {
        if (!(s->latched = (char *)malloc(n + 1))) return "out of memory";
        memcpy(s->latched, p, n);
        s->latched[n] = '\0';
    }
    if (b->bad || b->pos != b->size - 8) return "truncated";
    if (!valid_state(s->st) || (s->dirty & ~1) || (s->has_stop & ~1)) return "invalid mode";
    if (s->st != S_INST && s->st != S_ERROR) {
        for (k = 0; k < NVARS; k++)
            if (VARS[k].type == NEWT_REAL && !isfinite(s->r[k]) &&
                (VARS[k].causality == NEWT_OUTPUT ||
                 VARS[k].causality == NEWT_CALCULATED_PARAMETER))
                return "non-finite output";
    }
    return NULL;
}

NlStatus nl_deserialize(NewtInstance *inst, const char *fname,
                        const unsigned char *serializedState, size_t size, void **FMUstate)
{
    Snapshot *s;
    const char *why;
    Bytes b = {NULL, NULL, 0, 0, 0};
    NOT_NULL(serializedState, fname);
    NOT_NULL(FMUstate, fname);
    if (!(s = snapshot_new())) return nl_fail(inst, "%s: out of memory", fname);
    b.in = serializedState;
    b.size = size;
    why = deserialize(&b, s);
    if (why) {
        snapshot_free(s);
        return nl_fail(inst, "%s: the %lu bytes are not a serialized state of this " MODEL_NAME
                       " build (%s)", fname, (unsigned long)size, why);
    }
    *FMUstate = s;
    return NL_OK;
}

