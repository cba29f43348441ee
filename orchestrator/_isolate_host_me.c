/* The isolation host's Model Exchange calls, FMI 2.0 and 3.0: included by _isolate_host.c. The
 * proxy posts the same ops for both versions (_isolate_proxy_me.c); the deferred SetTime and
 * SetContinuousStates are applied by apply_deferred() before the request they travel with.
 * Vectors (states, derivatives, event indicators, nominals) are ch->n0 doubles in the payload.
 */

#define ME2(name) static fmi2##name##TYPE *m2_##name;
ME2(SetTime) ME2(SetContinuousStates) ME2(GetContinuousStates) ME2(GetDerivatives)
ME2(GetEventIndicators) ME2(GetNominalsOfContinuousStates) ME2(CompletedIntegratorStep)
ME2(EnterEventMode) ME2(NewDiscreteStates) ME2(EnterContinuousTimeMode)
#undef ME2
#define ME3(name) static fmi3##name##TYPE *m3_##name;
ME3(SetTime) ME3(SetContinuousStates) ME3(GetContinuousStates)
ME3(GetContinuousStateDerivatives) ME3(GetEventIndicators) ME3(GetNominalsOfContinuousStates)
ME3(CompletedIntegratorStep) ME3(EnterEventMode) ME3(UpdateDiscreteStates)
ME3(EnterContinuousTimeMode)
#undef ME3

static void load_me(void *lib, int version) {
#define SYM(v, name) m##v##_##name = (fmi##v##name##TYPE *)dlsym(lib, "fmi" #v #name);
    if (version == 3) {
        SYM(3, SetTime) SYM(3, SetContinuousStates) SYM(3, GetContinuousStates)
        SYM(3, GetContinuousStateDerivatives) SYM(3, GetEventIndicators)
        SYM(3, GetNominalsOfContinuousStates) SYM(3, CompletedIntegratorStep)
        SYM(3, EnterEventMode) SYM(3, UpdateDiscreteStates) SYM(3, EnterContinuousTimeMode)
    } else {
        SYM(2, SetTime) SYM(2, SetContinuousStates) SYM(2, GetContinuousStates)
        SYM(2, GetDerivatives) SYM(2, GetEventIndicators) SYM(2, GetNominalsOfContinuousStates)
        SYM(2, CompletedIntegratorStep) SYM(2, EnterEventMode) SYM(2, NewDiscreteStates)
        SYM(2, EnterContinuousTimeMode)
    }
#undef SYM
}

/* the call of the library's version (fmi2Error when the library lacks it) */
#define ME_CALL(f2, f3, ...)                                                                  \
    (ch->version == 3 ? (m3_##f3 ? (int)m3_##f3(__VA_ARGS__) : fmi2Error)                     \
                      : (m2_##f2 ? (int)m2_##f2(__VA_ARGS__) : fmi2Error))

static int me_set_time(double t) { return ME_CALL(SetTime, SetTime, comp, t); }

static int me_set_states(const double *x, size_t nx) {
    return ME_CALL(SetContinuousStates, SetContinuousStates, comp, x, nx);
}

static void execute_me(int op) {
    double *r = (double *)ch->resp_data;
    size_t n = (size_t)ch->n0;
    int32_t *flags = (int32_t *)ch->resp_data;
    switch (op) {
    case OP_SET_TIME: ch->status = me_set_time(ch->d0); break;
    case OP_SET_STATES:
        ch->status = me_set_states((const double *)ch->req_data, n); break;
    case OP_GET_STATES:
        ch->status = ME_CALL(GetContinuousStates, GetContinuousStates, comp, r, n); break;
    case OP_GET_DERIVATIVES:
        ch->status = ME_CALL(GetDerivatives, GetContinuousStateDerivatives, comp, r, n); break;
    case OP_GET_EVENT_INDICATORS:
        ch->status = ME_CALL(GetEventIndicators, GetEventIndicators, comp, r, n); break;
    case OP_GET_NOMINALS:
        ch->status = ME_CALL(GetNominalsOfContinuousStates, GetNominalsOfContinuousStates, comp,
                             r, n);
        break;
    case OP_ENTER_EVENT_MODE:
        ch->status = ME_CALL(EnterEventMode, EnterEventMode, comp); break;
    case OP_ENTER_CT_MODE:
        ch->status = ME_CALL(EnterContinuousTimeMode, EnterContinuousTimeMode, comp); break;
    case OP_COMPLETED_STEP:
        if (ch->version == 3) {
            fmi3Boolean enter = fmi3False, term = fmi3False;
            ch->status = m3_CompletedIntegratorStep
                ? m3_CompletedIntegratorStep(comp, ch->i0 != 0, &enter, &term) : fmi3Error;
            flags[0] = enter;
            flags[1] = term;
        } else {
            fmi2Boolean enter = fmi2False, term = fmi2False;
            ch->status = m2_CompletedIntegratorStep
                ? m2_CompletedIntegratorStep(comp, ch->i0, &enter, &term) : fmi2Error;
            flags[0] = enter;
            flags[1] = term;
        }
        break;
    case OP_NEW_DISCRETE_STATES: {
        double next = 0.0;
        if (ch->version == 3) {
            fmi3Boolean f[5] = {fmi3False, fmi3False, fmi3False, fmi3False, fmi3False};
            ch->status = m3_UpdateDiscreteStates
                ? m3_UpdateDiscreteStates(comp, &f[0], &f[1], &f[2], &f[3], &f[4], &next)
                : fmi3Error;
            for (int k = 0; k < 5; k++) flags[k] = f[k];
        } else {
            fmi2EventInfo info = {0};
            ch->status = m2_NewDiscreteStates ? m2_NewDiscreteStates(comp, &info) : fmi2Error;
            flags[0] = info.newDiscreteStatesNeeded;
            flags[1] = info.terminateSimulation;
            flags[2] = info.nominalsOfContinuousStatesChanged;
            flags[3] = info.valuesOfContinuousStatesChanged;
            flags[4] = info.nextEventTimeDefined;
            next = info.nextEventTime;
        }
        memcpy(ch->resp_data + 24, &next, sizeof next);
        break;
    }
    default: ch->status = fmi2Error;
    }
}
