/* The isolation host's FMI 3.0 calls (Model Exchange's in _isolate_host_me.c): included by _isolate_host.c, whose loop,
 * channel, logging and crash behaviour are the same for both versions. The proxy's FMI 3.0
 * layer (_isolate_proxy3.c) posts the same ops as its FMI 2.0 one where the call exists in both
 * (OP_DO_STEP is fmi3DoStep here, OP_GET_REAL fmi3GetFloat64, ...) and the OP_*  of _isolate.h
 * marked FMI 3.0 only for the other scalar types. Payloads as in FMI 2.0: value references,
 * then the values at the next 8-byte boundary; ch->n0 value references, ch->n1 values.
 */

#define FMI3(name) static fmi3##name##TYPE *q_##name;
FMI3(InstantiateCoSimulation) FMI3(InstantiateModelExchange) FMI3(FreeInstance)
FMI3(SetDebugLogging) FMI3(EnterInitializationMode) FMI3(ExitInitializationMode)
FMI3(Terminate) FMI3(Reset)
FMI3(GetFloat32) FMI3(SetFloat32) FMI3(GetFloat64) FMI3(SetFloat64) FMI3(GetInt8) FMI3(SetInt8)
FMI3(GetUInt8) FMI3(SetUInt8) FMI3(GetInt16) FMI3(SetInt16) FMI3(GetUInt16) FMI3(SetUInt16)
FMI3(GetInt32) FMI3(SetInt32) FMI3(GetUInt32) FMI3(SetUInt32) FMI3(GetInt64) FMI3(SetInt64)
FMI3(GetUInt64) FMI3(SetUInt64) FMI3(GetBoolean) FMI3(SetBoolean) FMI3(GetString)
FMI3(SetString) FMI3(GetBinary) FMI3(SetBinary) FMI3(DoStep) FMI3(GetFMUState)
FMI3(SetFMUState) FMI3(FreeFMUState) FMI3(SerializedFMUStateSize) FMI3(SerializeFMUState)
FMI3(DeserializeFMUState)
#undef FMI3

static void load3(void *lib) {
#define SYM(name) q_##name = (fmi3##name##TYPE *)dlsym(lib, "fmi3" #name);
    SYM(InstantiateCoSimulation) SYM(InstantiateModelExchange) SYM(FreeInstance)
    SYM(SetDebugLogging) SYM(EnterInitializationMode) SYM(ExitInitializationMode)
    SYM(Terminate) SYM(Reset)
    SYM(GetFloat32) SYM(SetFloat32) SYM(GetFloat64) SYM(SetFloat64) SYM(GetInt8) SYM(SetInt8)
    SYM(GetUInt8) SYM(SetUInt8) SYM(GetInt16) SYM(SetInt16) SYM(GetUInt16) SYM(SetUInt16)
    SYM(GetInt32) SYM(SetInt32) SYM(GetUInt32) SYM(SetUInt32) SYM(GetInt64) SYM(SetInt64)
    SYM(GetUInt64) SYM(SetUInt64) SYM(GetBoolean) SYM(SetBoolean) SYM(GetString)
    SYM(SetString) SYM(GetBinary) SYM(SetBinary) SYM(DoStep) SYM(GetFMUState)
    SYM(SetFMUState) SYM(FreeFMUState) SYM(SerializedFMUStateSize) SYM(SerializeFMUState)
    SYM(DeserializeFMUState)
#undef SYM
}

/* the FMU's log callback: the message goes to the proxy as an FMI 2.0 one does */
static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message) {
    (void)env;
    pthread_mutex_lock(&log_lock);
    snprintf(ch->log_text, sizeof ch->log_text, "%s", message ? message : "");
    post_log(status, category);
    pthread_mutex_unlock(&log_lock);
}

static int set_reals3(const fmi3ValueReference *vr, size_t n, const double *v) {
    return q_SetFloat64 ? q_SetFloat64(comp, vr, n, v, n) : fmi3Error;
}

#define NEED3(f) do { if (!q_##f) { ch->status = fmi3Error; return; } } while (0)

/* get and set of one scalar type: the values after the value references */
#define VALUES3(GET, SET, T, CT)                                                              \
    case GET: NEED3(Get##T);                                                                  \
        ch->status = q_Get##T(comp, vr, n, (CT *)r, (size_t)ch->n1); break;                  \
    case SET: NEED3(Set##T);                                                                  \
        ch->status = q_Set##T(comp, vr, n, (const CT *)vals, (size_t)ch->n1); break;

static void execute3(int op) {
    unsigned char *q = ch->req_data, *r = ch->resp_data;
    size_t n = (size_t)ch->n0;
    const fmi3ValueReference *vr = (const fmi3ValueReference *)q;
    void *vals = q + align8(4 * n);
    fmi3FMUState st = (fmi3FMUState)(uintptr_t)ch->handle;
    ch->status = fmi3OK;
    switch (op) {
    case OP_NONE: break;                     /* only the deferred SetFloat64s */
    case OP_INSTANTIATE: {
        /* name, token, resources, then the required intermediate variables (n0) */
        const char *name = (const char *)q, *token = name + strlen(name) + 1;
        const char *res = token + strlen(token) + 1;
        size_t off = (size_t)((const unsigned char *)res + strlen(res) + 1 - q);
        const fmi3ValueReference *req = (const fmi3ValueReference *)(q + align8(off));
        if (ch->i1) {                        /* Model Exchange */
            NEED3(InstantiateModelExchange);
            comp = q_InstantiateModelExchange(name, token, res, ch->i0 & 1, (ch->i0 >> 1) & 1,
                                              NULL, logger3);
            ch->status = comp ? fmi3OK : fmi3Error;
            break;
        }
        NEED3(InstantiateCoSimulation);
        comp = q_InstantiateCoSimulation(name, token, res, ch->i0 & 1, (ch->i0 >> 1) & 1,
                                         (ch->i0 >> 2) & 1, (ch->i0 >> 3) & 1, n ? req : NULL,
                                         n, NULL, logger3, NULL);
        ch->status = comp ? fmi3OK : fmi3Error;
        break;
    }
    case OP_FREE: if (q_FreeInstance && comp) q_FreeInstance(comp); comp = NULL; break;
    case OP_DEBUG_LOGGING: {
        NEED3(SetDebugLogging);
        fmi3String *v = calloc(n ? n : 1, sizeof *v);
        if (!v) { ch->status = fmi3Error; break; }
        strings_in(q, n, v);
        ch->status = q_SetDebugLogging(comp, ch->i0, n, v);
        free(v);
        break;
    }
    case OP_ENTER_INIT: NEED3(EnterInitializationMode);
        ch->status = q_EnterInitializationMode(comp, ch->i0, ch->d0, ch->d1, ch->i1, ch->d2);
        break;
    case OP_EXIT_INIT: NEED3(ExitInitializationMode);
        ch->status = q_ExitInitializationMode(comp); break;
    case OP_TERMINATE: NEED3(Terminate); ch->status = q_Terminate(comp); break;
    case OP_RESET: NEED3(Reset); ch->status = q_Reset(comp); break;
    VALUES3(OP_GET_REAL, OP_SET_REAL, Float64, fmi3Float64)
    VALUES3(OP_GET_FLOAT32, OP_SET_FLOAT32, Float32, fmi3Float32)
    VALUES3(OP_GET_INT8, OP_SET_INT8, Int8, fmi3Int8)
    VALUES3(OP_GET_UINT8, OP_SET_UINT8, UInt8, fmi3UInt8)
    VALUES3(OP_GET_INT16, OP_SET_INT16, Int16, fmi3Int16)
    VALUES3(OP_GET_UINT16, OP_SET_UINT16, UInt16, fmi3UInt16)
    VALUES3(OP_GET_INTEGER, OP_SET_INTEGER, Int32, fmi3Int32)
    VALUES3(OP_GET_UINT32, OP_SET_UINT32, UInt32, fmi3UInt32)
    VALUES3(OP_GET_INT64, OP_SET_INT64, Int64, fmi3Int64)
    VALUES3(OP_GET_UINT64, OP_SET_UINT64, UInt64, fmi3UInt64)
    VALUES3(OP_GET_BOOLEAN, OP_SET_BOOLEAN, Boolean, fmi3Boolean)
    case OP_GET_STRING: {
        NEED3(GetString);
        fmi3String *v = calloc(n ? n : 1, sizeof *v);
        ch->status = v ? q_GetString(comp, vr, n, v, n) : fmi3Error;
        if (v && ch->status <= fmi3Warning) strings_out(v, n);
        free(v);
        break;
    }
    case OP_SET_STRING: {
        NEED3(SetString);
        fmi3String *v = calloc(n ? n : 1, sizeof *v);
        if (!v) { ch->status = fmi3Error; break; }
        strings_in(vals, n, v);
        ch->status = q_SetString(comp, vr, n, v, n);
        free(v);
        break;
    }
    case OP_GET_BINARY: {
        /* answer: n sizes, then the bytes one after the other */
        NEED3(GetBinary);
        size_t *sizes = (size_t *)r;
        fmi3Binary *v = calloc(n ? n : 1, sizeof *v);
        ch->status = v ? q_GetBinary(comp, vr, n, sizes, v, n) : fmi3Error;
        if (v && ch->status <= fmi3Warning) {
            size_t off = 8 * n;
            for (size_t i = 0; i < n; i++) {
                if (off + sizes[i] > ISO_PAYLOAD) { ch->status = fmi3Error; break; }
                if (sizes[i]) memcpy(r + off, v[i], sizes[i]);
                off += sizes[i];
            }
            ch->n1 = off;
        }
        free(v);
        break;
    }
    case OP_SET_BINARY: {
        /* request: value references, n sizes, then the bytes */
        NEED3(SetBinary);
        const size_t *sizes = (const size_t *)vals;
        const unsigned char *b = (const unsigned char *)vals + 8 * n;
        fmi3Binary *v = calloc(n ? n : 1, sizeof *v);
        if (!v) { ch->status = fmi3Error; break; }
        for (size_t i = 0; i < n; i++) { v[i] = b; b += sizes[i]; }
        ch->status = q_SetBinary(comp, vr, n, sizes, v, n);
        free(v);
        break;
    }
    case OP_DO_STEP: {
        NEED3(DoStep);
        fmi3Boolean event = fmi3False, term = fmi3False, early = fmi3False;
        fmi3Float64 last = ch->d0;
        ch->status = q_DoStep(comp, ch->d0, ch->d1, ch->i0, &event, &term, &early, &last);
        ch->event_needed = event;
        ch->terminate = term;
        ch->early_return = early;
        ch->last_successful_time = last;
        ch->pf_status = -1;
        if (ch->status <= fmi3Warning && ch->npf && q_GetFloat64) {
            atomic_store(&ch->running, OP_GET_REAL);
            ch->pf_status = q_GetFloat64(comp, ch->pf_vr, ch->npf, ch->pf_val, ch->npf);
        }
        break;
    }
    case OP_GET_STATE: {
        NEED3(GetFMUState);
        fmi3FMUState s = st;
        ch->status = q_GetFMUState(comp, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    case OP_SET_STATE: NEED3(SetFMUState); ch->status = q_SetFMUState(comp, st); break;
    case OP_FREE_STATE: {
        NEED3(FreeFMUState);
        fmi3FMUState s = st;
        ch->status = q_FreeFMUState(comp, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    case OP_STATE_SIZE: {
        NEED3(SerializedFMUStateSize);
        size_t size = 0;
        ch->status = q_SerializedFMUStateSize(comp, st, &size);
        ch->n1 = size;
        break;
    }
    case OP_SERIALIZE: NEED3(SerializeFMUState);
        ch->status = n > ISO_PAYLOAD ? fmi3Error : q_SerializeFMUState(comp, st, (fmi3Byte *)r, n);
        break;
    case OP_DESERIALIZE: {
        NEED3(DeserializeFMUState);
        fmi3FMUState s = NULL;
        ch->status = q_DeserializeFMUState(comp, (const fmi3Byte *)q, n, &s);
        ch->handle = (uint64_t)(uintptr_t)s;
        break;
    }
    default: ch->status = fmi3Error;
    }
}
