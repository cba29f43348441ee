/* The isolation proxy's FMI 2.0 calls, co-simulation and the calls Model Exchange shares with
 * it (its own in _isolate_proxy_me.c): included by _isolate_proxy.c after the round trip they
 * forward over. In step mode fmi2SetReal only records its values, which travel with the next
 * request (a failure is then reported by that call, naming fmi2SetReal); the Reals read by the
 * first fmi2GetReal after an fmi2DoStep are read by the host right after the next fmi2DoStep
 * too and answered from that copy while no other call intervenes (prefetched()).
 */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    Proxy *p = calloc(1, sizeof *p);
    if (!p) return NULL;
    if (cb) p->cb = *cb;
    snprintf(p->name, sizeof p->name, "%s", name ? name : "");
    p->me = type == fmi2ModelExchange;
    if (start_host(p, 2)) return NULL;
    Channel *ch = p->ch;
    size_t off = put_str(ch->req_data, 0, name);
    off = put_str(ch->req_data, off, guid);
    off = put_str(ch->req_data, off, resources);
    ch->i0 = visible;
    ch->i1 = logging;
    ch->n1 = (uint64_t)type;
    return instantiated(p, off != (size_t)-1);
}

void fmi2FreeInstance(fmi2Component c) {
    Proxy *p = c;
    if (!p) return;
    iso_spin_report(&p->spin, "proxy");
    if (p->inflight && !p->dead) settle(p);
    if (!p->dead) {
        if (!p->fatal) call(p, OP_FREE);
        if (!p->dead) {
            int status;
            if (p->fatal) kill(p->pid, SIGKILL);
            waitpid(p->pid, &status, 0);
        }
    }
    munmap(p->ch, sizeof(Channel));
    close(p->fd);
    free(p->strbuf);
    free(p->strptr);
    free(p);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String cat[]) {
    PROXY(c);
    size_t off = 0;
    for (size_t i = 0; i < n; i++)
        if ((off = put_str(p->ch->req_data, off, cat[i])) == (size_t)-1) return fmi2Error;
    p->ch->i0 = on;
    p->ch->n0 = n;
    return plain(p, OP_DEBUG_LOGGING);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    PROXY(c);
    Channel *ch = p->ch;
    ch->i0 = tolDefined; ch->d0 = tol; ch->d1 = start; ch->i1 = stopDefined; ch->d2 = stop;
    p->time = start;
    return plain(p, OP_SETUP);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    PROXY(c);
    return plain(p, OP_ENTER_INIT);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    PROXY(c);
    fmi2Status st = plain(p, OP_EXIT_INIT);
    p->step_mode = st <= fmi2Warning;
    return st;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    PROXY(c);
    p->step_mode = 0;
    return plain(p, OP_TERMINATE);
}

fmi2Status fmi2Reset(fmi2Component c) {
    PROXY(c);
    p->step_mode = 0;
    return plain(p, OP_RESET);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    PROXY(c);
    int st;
    if (prefetched(p, vr, n, value, &st)) return (fmi2Status)st;
    p->after_step = 0;
    return get_values(p, OP_GET_REAL, vr, n, value, sizeof(fmi2Real), n);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    PROXY(c);
    return get_values(p, OP_GET_INTEGER, vr, n, value, sizeof(fmi2Integer), n);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    PROXY(c);
    return get_values(p, OP_GET_BOOLEAN, vr, n, value, sizeof(fmi2Boolean), n);
}

static fmi2Status take_strings(Proxy *p, size_t n, fmi2String value[]) {
    const char *s = kept(p);
    if (!s) return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        value[i] = s;
        s += strlen(s) + 1;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    PROXY(c);
    Channel *ch = p->ch;
    if (!fits(p, 4 * n)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    ch->n0 = n;
    fmi2Status st = call(p, OP_GET_STRING);
    if (st <= fmi2Warning && take_strings(p, n, value) != fmi2OK) return fmi2Error;
    return st;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    PROXY(c);
    Channel *ch = p->ch;
    p->pf_valid = 0;
    p->after_step = 0;
    if (p->step_mode && n <= ISO_MAXP) {
        if (ch->npend + n > ISO_MAXP || ch->nbatch == ISO_MAXB) {
            fmi2Status st = call(p, OP_NONE);        /* send what waits first */
            if (st > fmi2Warning) return st;
        }
        memcpy(ch->pend_vr + ch->npend, vr, 4 * n);
        memcpy(ch->pend_val + ch->npend, value, 8 * n);
        ch->npend += (uint32_t)n;
        ch->batch_end[ch->nbatch++] = ch->npend;
        return fmi2OK;
    }
    return set_values(p, OP_SET_REAL, vr, n, value, sizeof(fmi2Real), n);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    PROXY(c);
    return set_values(p, OP_SET_INTEGER, vr, n, value, sizeof(fmi2Integer), n);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    PROXY(c);
    return set_values(p, OP_SET_BOOLEAN, vr, n, value, sizeof(fmi2Boolean), n);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    PROXY(c);
    Channel *ch = p->ch;
    size_t off = align8(4 * n);
    if (!fits(p, off)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    for (size_t i = 0; i < n; i++)
        if ((off = put_str(ch->req_data, off, value[i])) == (size_t)-1) return fmi2Error;
    ch->n0 = n;
    return plain(p, OP_SET_STRING);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    PROXY(c);
    if (step_posted(p, t, h, noSetPrior)) return fmi2OK;
    fmi2Status st = plain(p, OP_DO_STEP);
    step_done(p, st);
    return st;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    PROXY(c);
    return plain(p, OP_CANCEL_STEP);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    PROXY(c);
    p->ch->handle = (uint64_t)(uintptr_t)*state;
    fmi2Status st = plain(p, OP_GET_STATE);
    if (st <= fmi2Warning) *state = (fmi2FMUstate)(uintptr_t)p->ch->handle;
    return st;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    PROXY(c);
    p->ch->handle = (uint64_t)(uintptr_t)state;
    return plain(p, OP_SET_STATE);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    PROXY(c);
    p->ch->handle = (uint64_t)(uintptr_t)*state;
    fmi2Status st = plain(p, OP_FREE_STATE);
    if (st <= fmi2Warning) *state = (fmi2FMUstate)(uintptr_t)p->ch->handle;
    return st;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    PROXY(c);
    p->ch->handle = (uint64_t)(uintptr_t)state;
    fmi2Status st = plain(p, OP_STATE_SIZE);
    if (st <= fmi2Warning) *size = (size_t)p->ch->n1;
    return st;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    PROXY(c);
    if (!fits(p, size)) return fmi2Error;
    p->ch->handle = (uint64_t)(uintptr_t)state;
    p->ch->n0 = size;
    fmi2Status st = plain(p, OP_SERIALIZE);
    if (st <= fmi2Warning) memcpy(bytes, p->ch->resp_data, size);
    return st;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    PROXY(c);
    if (!fits(p, size)) return fmi2Error;
    memcpy(p->ch->req_data, bytes, size);
    p->ch->n0 = size;
    fmi2Status st = plain(p, OP_DESERIALIZE);
    if (st <= fmi2Warning) *state = (fmi2FMUstate)(uintptr_t)p->ch->handle;
    return st;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    PROXY(c);
    Channel *ch = p->ch;
    size_t off = align8(4 * (nu + nz));
    if (!fits(p, off + 8 * nu) || !fits(p, 8 * nz)) return fmi2Error;
    memcpy(ch->req_data, u, 4 * nu);
    memcpy(ch->req_data + 4 * nu, z, 4 * nz);
    memcpy(ch->req_data + off, dv, 8 * nu);
    ch->n0 = nu;
    ch->n1 = nz;
    fmi2Status st = plain(p, OP_DIR_DERIV);
    if (st <= fmi2Warning) memcpy(dz, ch->resp_data, 8 * nz);
    return st;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    PROXY(c);
    Channel *ch = p->ch;
    size_t off = align8(4 * n);
    if (!fits(p, 2 * off + 8 * n)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    memcpy(ch->req_data + off, order, 4 * n);
    memcpy(ch->req_data + 2 * off, value, 8 * n);
    ch->n0 = n;
    return plain(p, OP_SET_IN_DERIV);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[], fmi2Real value[]) {
    PROXY(c);
    Channel *ch = p->ch;
    size_t off = align8(4 * n);
    if (!fits(p, 2 * off) || !fits(p, 8 * n)) return fmi2Error;
    memcpy(ch->req_data, vr, 4 * n);
    memcpy(ch->req_data + off, order, 4 * n);
    ch->n0 = n;
    fmi2Status st = plain(p, OP_GET_OUT_DERIV);
    if (st <= fmi2Warning) memcpy(value, ch->resp_data, 8 * n);
    return st;
}

static fmi2Status status_of(Proxy *p, int op, fmi2StatusKind s, void *out, size_t size) {
    p->ch->i0 = s;
    fmi2Status st = plain(p, op);
    if (st <= fmi2Warning) memcpy(out, p->ch->resp_data, size);
    return st;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    PROXY(c);
    return status_of(p, OP_GET_STATUS, s, value, sizeof *value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    PROXY(c);
    return status_of(p, OP_GET_REAL_STATUS, s, value, sizeof *value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    PROXY(c);
    return status_of(p, OP_GET_INTEGER_STATUS, s, value, sizeof *value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    PROXY(c);
    return status_of(p, OP_GET_BOOLEAN_STATUS, s, value, sizeof *value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    PROXY(c);
    p->ch->i0 = s;
    fmi2Status st = plain(p, OP_GET_STRING_STATUS);
    if (st <= fmi2Warning && take_strings(p, 1, value) != fmi2OK) return fmi2Error;
    return st;
}
