/*
 * Part of the runtime (fmu_runtime.c): the FMI 2.0 entry points, the only
 * functions with external linkage. Each checks that the call is legal in the
 * instance's state and its arguments are there, then hands over to the part
 * that does the work.
 */

#define INSTANCE(c) FmuInstance *m = (FmuInstance *)(c)
#define REQUIRE(call, legal)                  \
    do {                                      \
        if (!fmu_allowed(m, call, legal)) return fmi2Error; \
    } while (0)
/* A call of one interface only (REQUIRE_CS, REQUIRE_ME). */
#define REQUIRE_CS(call, legal)                 \
    do {                                      \
        if (!fmu_allowed_in(m, fmi2CoSimulation, call, legal)) return fmi2Error; \
    } while (0)
#define REQUIRE_ME(call, legal)                 \
    do {                                      \
        if (!fmu_allowed_in(m, fmi2ModelExchange, call, legal)) return fmi2Error; \
    } while (0)
#define REQUIRE_ARG(cond, call, what)                                     \
    do {                                                                  \
        if (!(cond)) return fmu_fail(m, "%s: %s must not be NULL", call, what); \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    INSTANCE(c);
    REQUIRE("fmi2SetDebugLogging", LEGAL_SET_DEBUG_LOGGING);
    (void)n;
    (void)categories;
    m->logging_on = on != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging_on) {
    (void)resources; /* may be NULL: the models need no resources */
    (void)visible;
    return fmu_instantiate(name, type, guid, functions, logging_on);
}

void fmi2FreeInstance(fmi2Component c) { fmu_free_instance((FmuInstance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start_time, fmi2Boolean stop_time_defined, fmi2Real stop_time) {
    INSTANCE(c);
    REQUIRE("fmi2SetupExperiment", LEGAL_SETUP_EXPERIMENT);
    (void)tolerance_defined; /* fixed-step integration: the step is the integrator_step parameter */
    (void)tolerance;
    if (!isfinite(start_time)) return fmu_fail(m, "fmi2SetupExperiment: startTime = %g is not finite", start_time);
    if (stop_time_defined && !(stop_time >= start_time))
        return fmu_fail(m, "fmi2SetupExperiment: stopTime = %.17g is before startTime = %.17g", stop_time, start_time);
    m->start_time = m->time = start_time;
    m->stop_time_defined = stop_time_defined != fmi2False;
    m->stop_time = m->stop_time_defined ? stop_time : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE(c);
    REQUIRE("fmi2EnterInitializationMode", LEGAL_ENTER_INIT);
    m->state = FMU_INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    fmi2Status status;
    INSTANCE(c);
    REQUIRE("fmi2ExitInitializationMode", LEGAL_EXIT_INIT);
    status = fmu_initial_values(m, "fmi2ExitInitializationMode");
    if (status > fmi2Warning) return status;
    m->state = m->interface == fmi2ModelExchange ? FMU_EVENT_MODE : FMU_STEP_COMPLETE;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE(c);
    REQUIRE("fmi2Terminate", LEGAL_TERMINATE);
    m->state = FMU_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE(c);
    REQUIRE("fmi2Reset", LEGAL_RESET);
    fmu_to_instantiated(m);
    return fmi2OK;
}

/* The typed getters and setters, written once: the caller's array holds the
   C type of `type` (fmu_copy_out, fmu_copy_in). Inlined into each typed entry
   point, so the type is a constant there and its switches fold. */
static FMU_INLINE fmi2Status fmu_get_values(fmi2Component c, const char *call, FmuType type,
                                            const fmi2ValueReference vr[], size_t n, void *values) {
    const FmuAccess *access = fmu_the_model()->access;
    fmi2Status status = fmi2OK;
    uint32_t full = 0, alone = 0; /* the flags of the variables that need every output, or the state outputs only */
    uint64_t inputs = 0;          /* the inputs the computed ones depend on */
    uint64_t nonfinite = 0;       /* fmu_nonfinite_carry of every value copied */
    int running;
    INSTANCE(c);
    REQUIRE(call, LEGAL_GET);
    REQUIRE_ARG(n == 0 || (vr && values), call, "vr and value");
    if (type != FMU_STRING && m->state == FMU_INITIALIZATION_MODE) { /* a String is never computed */
        status = fmu_before_get(m, call);
        if (status > fmi2Warning) return status;
    }
    /* Every variable checked, and what they need made current once for them all (by the
       contract of state_outputs, the same values as variable by variable). */
    for (size_t k = 0; k < n; k++) {
        const FmuAccess *a = fmu_access(m, vr[k], type, call);
        if (!a) return fmi2Error;
        if (model_hooks.state_outputs && (a->flags & FMU_ACCESS_NO_INPUTS)) {
            alone |= a->flags;
        } else {
            full |= a->flags;
            if (a->flags & FMU_ACCESS_COMPUTED) inputs |= a->inputs;
        }
    }
    running = (m->state & FMU_RUNNING) != 0;
    if (running && (full & FMU_ACCESS_COMPUTED) && fmu_outputs_outdated(m, inputs)) {
        status = fmu_worst(status, fmu_update_outputs(m, call));
        if (status > fmi2Warning) return status;
    } else if (running && alone) {
        fmu_update_state_outputs(m);
    }
    if ((full & FMU_ACCESS_STATE) && m->states_unexposed && m->prepared && m->state != FMU_ERROR) {
        status = fmu_worst(status, fmu_expose_states(m, call));
        if (status > fmi2Warning) return status;
    }
    for (size_t k = 0; k < n; k++) {
        fmu_copy_out(m, type, access[vr[k]].slot, values, k);
        if (type == FMU_REAL) nonfinite |= fmu_nonfinite_carry(((const fmi2Real *)values)[k]);
    }
    /* a computed Real that is NaN or infinite is refused here, where it would be handed out (the carry
       says whether any value is, the loop which, of the computed ones, only then) */
    if ((nonfinite >> 63) && (running || m->state == FMU_INITIALIZATION_MODE))
        for (size_t k = 0; k < n; k++)
            if ((access[vr[k]].flags & FMU_ACCESS_RESULT) && !isfinite(((fmi2Real *)values)[k]))
                return fmu_refuse_nonfinite(m, fmu_variable_of(vr[k]), call);
    return status;
}

static FMU_INLINE fmi2Status fmu_set_values(fmi2Component c, const char *call, FmuType type,
                                            const fmi2ValueReference vr[], size_t n, const void *values) {
    fmi2Status status = fmi2OK;
    uint64_t outdated = 0; /* the bits of the inputs changed once running */
    int changed = 0, running;
    double *r;
    INSTANCE(c);
    REQUIRE(call, LEGAL_SET);
    REQUIRE_ARG(n == 0 || (vr && values), call, "vr and value");
    r = m->r;
    running = (m->state & FMU_RUNNING) != 0;
    for (size_t k = 0; k < n; k++) {
        const FmuAccess *a = fmu_access(m, vr[k], type, call);
        int input = 1;
        if (!a) {
            status = fmi2Error;
            break;
        }
        if (type == FMU_REAL && (a->flags & FMU_ACCESS_CONTINUOUS_INPUT)) {
            /* a continuous Real input, settable in every state this call is: its checks on the packed table */
            fmi2Real value = ((const fmi2Real *)values)[k];
            if (memcmp(&r[a->slot], &value, sizeof value) == 0) continue;
            if (!isfinite(value)) {
                status = fmu_fail(m, "%s: input '%s' = %g is not a finite number", call,
                                  fmu_variable_of(vr[k])->name, value);
                break;
            }
            r[a->slot] = value;
        } else {
            const FmuVariable *v = fmu_variable_of(vr[k]);
            if (!fmu_settable(m, v, call)) {
                status = fmi2Error;
                break;
            }
            if (fmu_same_value(m, v, values, k)) continue; /* the outputs computed from it still hold */
            if (!fmu_copy_in(m, v, values, k, call)) {
                status = fmi2Error;
                break;
            }
            input = v->causality == FMU_INPUT;
        }
        if (input && running) outdated |= a->inputs;
        else changed = 1; /* a parameter, or an input before the start values are computed from it */
    }
    /* what the values set outdate, also those set before one that failed: once running, an
       input outdates only the outputs that depend on it (and the derivatives) */
    if (outdated) {
        m->inputs_changed |= outdated;
        m->states_unexposed = 1;
    }
    if (changed) m->outputs_stale = 1;
    return status;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    return fmu_get_values(c, "fmi2GetReal", FMU_REAL, vr, n, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    return fmu_get_values(c, "fmi2GetInteger", FMU_INTEGER, vr, n, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    return fmu_get_values(c, "fmi2GetBoolean", FMU_BOOLEAN, vr, n, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    return fmu_get_values(c, "fmi2GetString", FMU_STRING, vr, n, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    return fmu_set_values(c, "fmi2SetReal", FMU_REAL, vr, n, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    return fmu_set_values(c, "fmi2SetInteger", FMU_INTEGER, vr, n, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    return fmu_set_values(c, "fmi2SetBoolean", FMU_BOOLEAN, vr, n, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    return fmu_set_values(c, "fmi2SetString", FMU_STRING, vr, n, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FmuSavedState *saved;
    INSTANCE(c);
    REQUIRE("fmi2GetFMUstate", LEGAL_FMU_STATE);
    REQUIRE_ARG(state, "fmi2GetFMUstate", "FMUstate");
    saved = *state;
    if (!saved) {
        saved = fmu_calloc(m, 1, sizeof *saved);
        if (!saved) return fmu_fail(m, "fmi2GetFMUstate: out of memory");
    }
    {
        size_t size = fmu_state_size(m);
        if (saved->size != size) {
            fmu_free(m, saved->bytes);
            saved->bytes = fmu_calloc(m, size, 1);
            saved->size = saved->bytes ? size : 0;
            if (!saved->bytes) {
                if (!*state) fmu_free(m, saved);
                return fmu_fail(m, "fmi2GetFMUstate: out of memory");
            }
        }
        fmu_state_write(m, saved->bytes, size);
    }
    *state = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    const FmuSavedState *saved = state;
    INSTANCE(c);
    REQUIRE("fmi2SetFMUstate", LEGAL_FMU_STATE);
    REQUIRE_ARG(saved, "fmi2SetFMUstate", "FMUstate");
    return fmu_state_read(m, saved->bytes, saved->size, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    INSTANCE(c);
    REQUIRE("fmi2FreeFMUstate", LEGAL_FMU_STATE);
    if (state && *state) {
        FmuSavedState *saved = *state;
        fmu_free(m, saved->bytes);
        fmu_free(m, saved);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    const FmuSavedState *saved = state;
    INSTANCE(c);
    REQUIRE("fmi2SerializedFMUstateSize", LEGAL_FMU_STATE);
    REQUIRE_ARG(saved && size, "fmi2SerializedFMUstateSize", "FMUstate and size");
    *size = saved->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    const FmuSavedState *saved = state;
    INSTANCE(c);
    REQUIRE("fmi2SerializeFMUstate", LEGAL_FMU_STATE);
    REQUIRE_ARG(saved && bytes, "fmi2SerializeFMUstate", "FMUstate and bytes");
    if (!saved->bytes)
        return fmu_fail(m, "fmi2SerializeFMUstate: the FMUstate is empty (the call that should have filled it failed)");
    if (size != saved->size)
        return fmu_fail(m, "fmi2SerializeFMUstate: buffer of %zu bytes given, the state has %zu", size, saved->size);
    memcpy(bytes, saved->bytes, size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    FmuSavedState *saved;
    fmi2Status status;
    INSTANCE(c);
    REQUIRE("fmi2DeSerializeFMUstate", LEGAL_FMU_STATE);
    REQUIRE_ARG(bytes && state, "fmi2DeSerializeFMUstate", "bytes and FMUstate");
    /* Validate by loading into a scratch copy of this instance's state. */
    {
        FmuSavedState current = {0, NULL};
        current.size = fmu_state_size(m);
        current.bytes = fmu_calloc(m, current.size, 1);
        if (!current.bytes) return fmu_fail(m, "fmi2DeSerializeFMUstate: out of memory");
        fmu_state_write(m, current.bytes, current.size);
        status = fmu_state_read(m, (const unsigned char *)bytes, size, "fmi2DeSerializeFMUstate");
        if (status <= fmi2Warning) status = fmu_state_read(m, current.bytes, current.size, "fmi2DeSerializeFMUstate");
        else {
            FmuLifecycle failed = m->state;
            fmu_state_read(m, current.bytes, current.size, "fmi2DeSerializeFMUstate");
            m->state = failed;
        }
        fmu_free(m, current.bytes);
        if (status > fmi2Warning) return status;
    }
    saved = *state;
    if (!saved) {
        saved = fmu_calloc(m, 1, sizeof *saved);
        if (!saved) return fmu_fail(m, "fmi2DeSerializeFMUstate: out of memory");
    }
    fmu_free(m, saved->bytes);
    saved->bytes = fmu_calloc(m, size, 1);
    saved->size = saved->bytes ? size : 0;
    if (!saved->bytes) {
        if (!*state) fmu_free(m, saved);
        return fmu_fail(m, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(saved->bytes, bytes, size);
    saved->size = size;
    *state = saved;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[], size_t nu,
                                        const fmi2ValueReference vk[], size_t nk, const fmi2Real dvk[],
                                        fmi2Real dvu[]) {
    INSTANCE(c);
    (void)vu; (void)nu; (void)vk; (void)nk; (void)dvk; (void)dvu;
    if (!m) return fmi2Error;
    return fmu_fail(m, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=\"false\")");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE(c);
    REQUIRE_CS("fmi2SetRealInputDerivatives", LEGAL_INPUT_DERIVATIVES);
    REQUIRE_ARG(n == 0 || (vr && order && value), "fmi2SetRealInputDerivatives", "vr, order and value");
    for (size_t k = 0; k < n; k++) {
        const FmuAccess *a = fmu_access(m, vr[k], FMU_REAL, "fmi2SetRealInputDerivatives");
        if (!a) return fmi2Error;
        if (!(a->flags & FMU_ACCESS_CONTINUOUS_INPUT))
            return fmu_fail(m, "fmi2SetRealInputDerivatives: '%s' is not a continuous input", fmu_variable_of(vr[k])->name);
        if (order[k] < 1 || order[k] > FMU_MAX_INPUT_DERIVATIVE_ORDER)
            return fmu_fail(m, "fmi2SetRealInputDerivatives: order %d for '%s' is outside 1..%d", (int)order[k],
                            fmu_variable_of(vr[k])->name, FMU_MAX_INPUT_DERIVATIVE_ORDER);
        if (!isfinite(value[k]))
            return fmu_fail(m, "fmi2SetRealInputDerivatives: derivative of '%s' = %g is not finite",
                            fmu_variable_of(vr[k])->name, value[k]);
        /* a first derivative kept as d + 0.0, the sum fmu_input's first-order extrapolation takes of it */
        m->input_derivatives[(size_t)a->slot * FMU_MAX_INPUT_DERIVATIVE_ORDER + (size_t)(order[k] - 1)] =
            order[k] == 1 ? value[k] + 0.0 : value[k];
        if (order[k] == 2 && (value[k] != 0.0 || signbit(value[k]))) m->second_order_inputs = 1;
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    const int max_order = fmu_the_model()->max_output_derivative_order;
    fmi2Status status = fmi2OK;
    uint64_t inputs = 0; /* the inputs the outputs asked for depend on */
    INSTANCE(c);
    REQUIRE_CS("fmi2GetRealOutputDerivatives", LEGAL_OUTPUT_DERIVATIVES);
    REQUIRE_ARG(n == 0 || (vr && order && value), "fmi2GetRealOutputDerivatives", "vr, order and value");
    for (size_t k = 0; k < n; k++) {
        const FmuAccess *a = fmu_access(m, vr[k], FMU_REAL, "fmi2GetRealOutputDerivatives");
        if (!a) return fmi2Error;
        if (!(a->flags & FMU_ACCESS_OUTPUT))
            return fmu_fail(m, "fmi2GetRealOutputDerivatives: '%s' is not an output", fmu_variable_of(vr[k])->name);
        if (order[k] < 1 || order[k] > max_order)
            return fmu_fail(m, "fmi2GetRealOutputDerivatives: order %d for '%s' is outside 1..%d", (int)order[k],
                            fmu_variable_of(vr[k])->name, max_order);
        inputs |= a->inputs;
    }
    /* the outputs hook writes the derivatives with the outputs: brought up to date as fmi2GetReal does */
    if ((m->state & FMU_RUNNING) && fmu_outputs_outdated(m, inputs)) {
        status = fmu_update_outputs(m, "fmi2GetRealOutputDerivatives");
        if (status > fmi2Warning) return status;
    }
    for (size_t k = 0; k < n; k++) value[k] = *fmu_output_derivative(m, fmu_the_model()->access[vr[k]].slot, order[k]);
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real tc, fmi2Real h, fmi2Boolean no_set_prior) {
    INSTANCE(c);
    REQUIRE_CS("fmi2DoStep", LEGAL_DO_STEP);
    (void)no_set_prior;
    return fmu_do_step(m, tc, h);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE(c);
    if (!m) return fmi2Error;
    return fmu_fail(m, "fmi2CancelStep: steps are never asynchronous (canRunAsynchronuously=\"false\")");
}

/* The status queries: nothing runs asynchronously, so only the last
   successful time and "not terminated" have an answer; any other is
   discarded with a log line saying why. */
static fmi2Status fmu_discard(FmuInstance *m, const char *call, const char *why) {
    fmu_log(m, fmi2Discard, "logStatusDiscard", "%s: %s", call, why);
    return fmi2Discard;
}

static fmi2Status fmu_no_status(fmi2Component c, const char *call, const char *why) {
    INSTANCE(c);
    REQUIRE_CS(call, LEGAL_STATUS);
    return fmu_discard(m, call, why);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return fmu_no_status(c, "fmi2GetStatus", "no asynchronous step is pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE(c);
    REQUIRE_CS("fmi2GetRealStatus", LEGAL_STATUS);
    REQUIRE_ARG(value, "fmi2GetRealStatus", "value");
    if (s != fmi2LastSuccessfulTime)
        return fmu_discard(m, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is provided");
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fmu_no_status(c, "fmi2GetIntegerStatus", "no integer status is provided");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE(c);
    REQUIRE_CS("fmi2GetBooleanStatus", LEGAL_STATUS);
    REQUIRE_ARG(value, "fmi2GetBooleanStatus", "value");
    if (s != fmi2Terminated) return fmu_discard(m, "fmi2GetBooleanStatus", "only fmi2Terminated is provided");
    *value = fmi2False; /* the models never ask to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fmu_no_status(c, "fmi2GetStringStatus", "no string status is provided");
}

/* ------------------------------------------------------------------ */
/* Model Exchange entry points (FMI 2.0, section 3.2): the calling     */
/* sequence checked here, the work in fmu_events.c.                    */

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    INSTANCE(c);
    REQUIRE_ME("fmi2SetTime", LEGAL_SET_TIME);
    if (!isfinite(t)) return fmu_fail(m, "fmi2SetTime: time = %g is not finite", t);
    m->time = t;
    m->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    INSTANCE(c);
    REQUIRE_ME("fmi2SetContinuousStates", LEGAL_SET_STATES);
    return fmu_set_continuous_states(m, x, n);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    INSTANCE(c);
    REQUIRE_ME("fmi2GetDerivatives", LEGAL_GET_STATES);
    return fmu_get_derivatives(m, dx, n);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    INSTANCE(c);
    REQUIRE_ME("fmi2GetEventIndicators", LEGAL_GET_STATES);
    return fmu_get_event_indicators(m, z, n);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    INSTANCE(c);
    REQUIRE_ME("fmi2GetContinuousStates", LEGAL_GET_STATES);
    return fmu_get_continuous_states(m, x, n);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    INSTANCE(c);
    REQUIRE_ME("fmi2GetNominalsOfContinuousStates", LEGAL_NOMINALS);
    return fmu_get_nominals(m, x, n);
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    INSTANCE(c);
    REQUIRE_ME("fmi2EnterEventMode", LEGAL_ENTER_EVENT_MODE);
    m->state = FMU_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    INSTANCE(c);
    REQUIRE_ME("fmi2NewDiscreteStates", LEGAL_NEW_DISCRETE_STATES);
    REQUIRE_ARG(info, "fmi2NewDiscreteStates", "eventInfo");
    return fmu_new_discrete_states(m, info);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    INSTANCE(c);
    REQUIRE_ME("fmi2EnterContinuousTimeMode", LEGAL_ENTER_CONTINUOUS_TIME_MODE);
    m->state = FMU_CONTINUOUS_TIME_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior, fmi2Boolean *enter_event,
                                       fmi2Boolean *terminate) {
    INSTANCE(c);
    (void)no_set_prior; /* nothing is kept for a rollback: the FMU state covers it */
    REQUIRE_ME("fmi2CompletedIntegratorStep", LEGAL_COMPLETED_STEP);
    REQUIRE_ARG(enter_event && terminate, "fmi2CompletedIntegratorStep", "enterEventMode and terminateSimulation");
    return fmu_completed_integrator_step(m, enter_event, terminate);
}
