/* The isolation proxy's Model Exchange calls: included by _isolate_proxy.c. The helpers here
 * (me_*) are the calls of both versions; the FMI 2.0 functions follow, FMI 3.0's are in
 * _isolate_proxy3.c. The host executes the same ops for both (_isolate_host_me.c).
 *
 * SetTime and SetContinuousStates only record their values (the channel's pend_time, pend_x),
 * which travel with the next request and are applied before it (time, states, then the
 * deferred SetReals): CVode's right-hand side (set time, set states, get derivatives) and its
 * root function (set time, set states, get event indicators) are one round trip each. A
 * deferred call that fails is reported by the call it travelled with, as for SetReal.
 */

static fmi2Status me_set_time(Proxy *p, double t) {
    p->pf_valid = 0;
    p->after_step = 0;
    p->time = t;
    p->ch->pend_time = t;
    p->ch->pend_time_set = 1;
    return fmi2OK;
}

static fmi2Status me_set_states(Proxy *p, const double x[], size_t nx) {
    Channel *ch = p->ch;
    p->pf_valid = 0;
    p->after_step = 0;
    if (nx <= ISO_MAXX) {
        memcpy(ch->pend_x, x, 8 * nx);
        ch->pend_nx = (uint32_t)nx;      /* 0: nothing to set */
        return fmi2OK;
    }
    if (!fits(p, 8 * nx)) return fmi2Error;       /* too many to defer: sent at once */
    memcpy(ch->req_data, x, 8 * nx);
    ch->n0 = nx;
    return plain(p, OP_SET_STATES);
}

/* a vector the FMU fills: states, derivatives, event indicators, nominals */
static fmi2Status me_vector(Proxy *p, int op, double out[], size_t n) {
    if (!fits(p, 8 * n)) return fmi2Error;
    p->ch->n0 = n;
    fmi2Status st = plain(p, op);
    if (st <= fmi2Warning) memcpy(out, p->ch->resp_data, 8 * n);
    return st;
}

/* CompletedIntegratorStep: enterEventMode, terminateSimulation in resp_data as two int32 */
static fmi2Status me_completed(Proxy *p, int no_set_prior, int *enter, int *term) {
    p->ch->i0 = no_set_prior;
    fmi2Status st = plain(p, OP_COMPLETED_STEP);
    const int32_t *f = (const int32_t *)p->ch->resp_data;
    *enter = st <= fmi2Warning ? f[0] : 0;
    *term = st <= fmi2Warning ? f[1] : 0;
    return st;
}

/* NewDiscreteStates / UpdateDiscreteStates: five flags (int32: update needed, terminate,
 * nominals changed, values changed, next event time defined), then the next event time (a
 * double at byte 24) in resp_data */
static fmi2Status me_discrete(Proxy *p, int flags[5], double *next) {
    fmi2Status st = plain(p, OP_NEW_DISCRETE_STATES);
    const int32_t *f = (const int32_t *)p->ch->resp_data;
    for (int k = 0; k < 5; k++) flags[k] = st <= fmi2Warning ? f[k] : 0;
    memcpy(next, p->ch->resp_data + 24, sizeof *next);
    return st;
}

/* ---------------------------------------------------------------- FMI 2.0 */

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    PROXY(c);
    return me_set_time(p, t);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    PROXY(c);
    return me_set_states(p, x, nx);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    PROXY(c);
    return me_vector(p, OP_GET_STATES, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    PROXY(c);
    return me_vector(p, OP_GET_DERIVATIVES, dx, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    PROXY(c);
    return me_vector(p, OP_GET_EVENT_INDICATORS, z, nz);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    PROXY(c);
    return me_vector(p, OP_GET_NOMINALS, x, nx);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    PROXY(c);
    int enter, term;
    fmi2Status st = me_completed(p, noSetPrior, &enter, &term);
    *enterEventMode = enter;
    *terminateSimulation = term;
    return st;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    PROXY(c);
    return plain(p, OP_ENTER_EVENT_MODE);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    PROXY(c);
    int f[5];
    double next = 0.0;
    fmi2Status st = me_discrete(p, f, &next);
    info->newDiscreteStatesNeeded = f[0];
    info->terminateSimulation = f[1];
    info->nominalsOfContinuousStatesChanged = f[2];
    info->valuesOfContinuousStatesChanged = f[3];
    info->nextEventTimeDefined = f[4];
    info->nextEventTime = next;
    return st;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    PROXY(c);
    return plain(p, OP_ENTER_CT_MODE);
}
