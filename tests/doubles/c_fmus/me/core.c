/* The part of the ME test doubles' FMI layers that does not depend on the FMI version. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "core.h"

void core_init(Core *c, const char *name) {
    snprintf(c->name, sizeof c->name, "%s", name ? name : MODEL_NAME);
    for (int k = 0; k < NV; k++) {
        c->m.r[k] = START[k];
        c->m.i[k] = (int)START[k];
    }
    c->mode = M_INSTANTIATED;
}

void core_log(Core *c, int status, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the text itself is the message (no varargs, see gyro_double.c); no '%' passes */
    for (char *q = buf; *q; q++) if (*q == '%') *q = '?';
    if (c->log) c->log(c, status, buf);
}

static int check(Core *c, unsigned vr, const char *types, int set) {
    if (vr >= NV || !strchr(types, VAR_TYPE[vr])) {
        core_log(c, 3, "%s: value reference %u is not a variable of this type", MODEL_NAME, vr);
        return 3;
    }
    if (set) {
        char s = VAR_SET[vr];
        int early = c->mode == M_INSTANTIATED || c->mode == M_INIT;
        if (s == '-' || ((s == 'p' || s == 'x') && !early)) {
            core_log(c, 3, "%s: value reference %u cannot be set now", MODEL_NAME, vr);
            return 3;
        }
    }
    return 0;
}

int core_get_real(Core *c, const unsigned vr[], size_t n, double v[]) {
    model_update(&c->m);
    for (size_t k = 0; k < n; k++) {
        if (check(c, vr[k], "RT", 0)) return 3;
        v[k] = vr[k] == vr_time ? c->m.time : c->m.r[vr[k]];
    }
    return 0;
}

int core_set_real(Core *c, const unsigned vr[], size_t n, const double v[]) {
    for (size_t k = 0; k < n; k++) {
        if (check(c, vr[k], "R", 1)) return 3;
        c->m.r[vr[k]] = v[k];
    }
    return 0;
}

int core_get_int(Core *c, const char *type, const unsigned vr[], size_t n, int v[]) {
    model_update(&c->m);
    for (size_t k = 0; k < n; k++) {
        if (check(c, vr[k], type, 0)) return 3;
        v[k] = c->m.i[vr[k]];
    }
    return 0;
}

int core_set_int(Core *c, const char *type, const unsigned vr[], size_t n, const int v[]) {
    for (size_t k = 0; k < n; k++) {
        if (check(c, vr[k], type, 1)) return 3;
        c->m.i[vr[k]] = type[0] == 'B' ? (v[k] != 0) : v[k];
    }
    return 0;
}

int core_exit_init(Core *c) {
    model_initialize(&c->m);
    model_update(&c->m);
    c->mode = M_EVENT;
    return 0;
}

int core_event(Core *c, int *again, int *terminate, int *states_changed, int *next_defined,
               double *next) {
    *again = model_event(&c->m);
    *terminate = c->m.terminate;
    *states_changed = c->m.states_changed;
    *next_defined = c->m.next_event_defined;
    *next = c->m.next_event;
    return 0;
}

int core_states(Core *c, double x[], size_t nx, int set) {
    if (nx != NX) {
        core_log(c, 3, "%s: %u continuous states asked, the model has %d", MODEL_NAME,
                 (unsigned)nx, NX);
        return 3;
    }
    for (size_t k = 0; k < nx; k++) {
        if (set) c->m.r[STATE_VR[k]] = x[k];
        else x[k] = c->m.r[STATE_VR[k]];
    }
    return 0;
}

int core_derivatives(Core *c, double dx[], size_t nx) {
    if (nx != NX) return core_states(c, dx, nx, 0);
    model_update(&c->m);
    for (size_t k = 0; k < nx; k++) dx[k] = c->m.r[DER_VR[k]];
    return 0;
}

int core_indicators(Core *c, double z[], size_t nz) {
    if (nz != NZ) {
        core_log(c, 3, "%s: %u event indicators asked, the model has %d", MODEL_NAME,
                 (unsigned)nz, NZ);
        return 3;
    }
    model_update(&c->m);
    model_indicators(&c->m, z);
    return 0;
}
