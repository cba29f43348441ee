/* LayerProbe.c - a test model of the native FMI layer (tests/native only, never shipped): one
 * variable of every type and causality, a cache that the outputs depend on (so a stale cache is
 * visible), a step that fails on request (u < 0) and outputs that overflow on request. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "newt_model.h"

typedef struct {
    double x;
    int count;
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

int model_build(NewtInstance *inst)
{
    double k = inst->r[VR_k];
    char v[32];
    model_free_cache(inst);
    if (!(k > 0.0) || !isfinite(k)) {
        newt_error(inst, "parameter 'k' = %s is invalid: must be > 0", newt_repr(k, v));
        return -1;
    }
    if (strcmp(inst->s[VR_label], "bad") == 0) {
        newt_error(inst, "parameter 'label' = 'bad' is invalid: must not be 'bad'");
        return -1;
    }
    inst->cache = malloc(sizeof(double));
    if (!inst->cache) {
        newt_error(inst, "out of memory");
        return -1;
    }
    *(double *)inst->cache = k; /* the outputs use the cached k */
    inst->r[VR_k2] = k * k;
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    State *s = (State *)inst->state;
    s->x = inst->time;
    s->count = 0;
}

int model_advance(NewtInstance *inst, double t, double h)
{
    State *s = (State *)inst->state;
    char v[32];
    (void)t;
    if (inst->r[VR_u] < 0.0) {
        newt_error(inst, "u = %s < 0: cannot step", newt_repr(inst->r[VR_u], v));
        return -1;
    }
    s->x += *(double *)inst->cache * inst->r[VR_u] * h;
    s->count += 1 + inst->i[VR_m];
    return 0;
}

int model_evaluate(NewtInstance *inst)
{
    const State *s = (const State *)inst->state;
    inst->r[VR_x] = s->x;
    inst->r[VR_y] = *(double *)inst->cache * inst->r[VR_u] + s->x;
    inst->i[VR_count] = s->count;
    inst->i[VR_on] = inst->i[VR_b] && inst->i[VR_flag];
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    free(inst->cache);
    inst->cache = NULL;
}

/* Model Exchange hooks: the probe declares no Model Exchange interface (no states, no events) */
NEWT_ALGEBRAIC_MODEL_EXCHANGE
