/*
 * Part of the runtime (fmu_runtime.c): one instance of the model. Which FMI
 * call is legal in which state (the calling-sequence table), and the
 * instance's lifecycle: instantiation, reset, release.
 */

/* ------------------------------------------------------------------ */
/* Which call is legal in which state (FMI 2.0, sections 3.2.3 for Model  */
/* Exchange and 4.2.4 for Co-Simulation; the two share every state but    */
/* StepComplete/StepFailed (CS) and EventMode/ContinuousTimeMode (ME)).   */

#define ANY_STATE (FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE | FMU_STEP_FAILED | \
                   FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE | FMU_TERMINATED | FMU_ERROR)
#define AFTER_INIT_START (FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE | FMU_STEP_FAILED | \
                          FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE | FMU_TERMINATED | FMU_ERROR)

enum {
    LEGAL_SET_DEBUG_LOGGING = ANY_STATE,
    LEGAL_SETUP_EXPERIMENT = FMU_INSTANTIATED,
    LEGAL_ENTER_INIT = FMU_INSTANTIATED,
    LEGAL_EXIT_INIT = FMU_INITIALIZATION_MODE,
    LEGAL_TERMINATE = FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE,
    LEGAL_RESET = ANY_STATE,
    LEGAL_GET = AFTER_INIT_START,
    LEGAL_SET = FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_RUNNING, /* further restricted per variable */
    LEGAL_FMU_STATE = ANY_STATE,
    LEGAL_INPUT_DERIVATIVES = FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE,
    LEGAL_OUTPUT_DERIVATIVES = FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR,
    LEGAL_DO_STEP = FMU_STEP_COMPLETE,
    LEGAL_STATUS = FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED,
    /* Model Exchange only */
    LEGAL_SET_TIME = FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE,
    LEGAL_SET_STATES = FMU_CONTINUOUS_TIME_MODE,
    LEGAL_GET_STATES = FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE | FMU_TERMINATED | FMU_ERROR,
    LEGAL_NOMINALS = FMU_INSTANTIATED | LEGAL_GET_STATES,
    LEGAL_ENTER_EVENT_MODE = FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE,
    LEGAL_NEW_DISCRETE_STATES = FMU_EVENT_MODE,
    LEGAL_ENTER_CONTINUOUS_TIME_MODE = FMU_EVENT_MODE,
    LEGAL_COMPLETED_STEP = FMU_CONTINUOUS_TIME_MODE
};

/* The states an instance of each interface can be in. */
#define CS_STATES (ANY_STATE & ~(FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE))
#define ME_STATES (ANY_STATE & ~(FMU_STEP_COMPLETE | FMU_STEP_FAILED))

static const char *fmu_interface_name(fmi2Type interface) {
    return interface == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation";
}

static const char *fmu_state_name(FmuLifecycle s) {
    switch (s) {
    case FMU_INSTANTIATED: return "Instantiated";
    case FMU_INITIALIZATION_MODE: return "InitializationMode";
    case FMU_STEP_COMPLETE: return "StepComplete";
    case FMU_STEP_FAILED: return "StepFailed";
    case FMU_EVENT_MODE: return "EventMode";
    case FMU_CONTINUOUS_TIME_MODE: return "ContinuousTimeMode";
    case FMU_TERMINATED: return "Terminated";
    case FMU_ERROR: return "Error";
    default: return "Fatal";
    }
}

static FMU_OUT_OF_LINE void fmu_refuse_call(FmuInstance *m, const char *call) {
    fmu_fail(m, "%s is not allowed in state %s", call, fmu_state_name(m->state));
}

/* The trace of a call with debug logging on (logCalls). */
static FMU_OUT_OF_LINE void fmu_trace_call(FmuInstance *m, const char *call) {
    fmu_log(m, fmi2OK, "logCalls", "%s", call);
}

/* Every entry point starts here: a null instance or a call that is illegal in
   the current state is refused with a logged reason. Inlined (a hot path: a
   test and a branch per call when legal and not logging), the refusal not. */
static FMU_INLINE int fmu_allowed(FmuInstance *m, const char *call, int legal_states) {
    if (!m) return 0;
    if (m->state & legal_states) {
        if (m->logging_on) fmu_trace_call(m, call);
        return 1;
    }
    fmu_refuse_call(m, call);
    return 0;
}

/* An entry point of one interface only: refused, with a log line, in an
   instance of the other, then checked as any call is. */
static FMU_INLINE int fmu_allowed_in(FmuInstance *m, fmi2Type interface, const char *call, int legal_states) {
    if (!m) return 0;
    if (m->interface != interface) {
        fmu_fail(m, "%s is a %s function, but this instance was instantiated for %s", call,
                 fmu_interface_name(interface), fmu_interface_name(m->interface));
        return 0;
    }
    return fmu_allowed(m, call, legal_states);
}

/* ------------------------------------------------------------------ */
/* Instance lifecycle.                                                 */

static void fmu_to_instantiated(FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
    fmu_release(m);
    fmu_apply_start_values(m);
    if (md->n_states) memset(m->x, 0, md->n_states * sizeof(double));
    if (md->n_discrete) memset(m->discrete, 0, md->n_discrete * sizeof(double));
    fmu_clear_input_derivatives(m);
    m->start_time = m->time = 0.0;
    m->stop_time = 0.0;
    m->stop_time_defined = 0;
    m->outputs_stale = 1;
    m->inputs_changed = 0;
    m->states_unexposed = 1;
    m->state = FMU_INSTANTIATED;
}

static void fmu_free_instance(FmuInstance *m) {
    if (!m) return;
    fmu_release(m);
    if (m->s)
        for (size_t k = 0; k < fmu_the_model()->n_string; k++) fmu_free(m, m->s[k]);
    fmu_free(m, m->s);
    fmu_free(m, m->r);
    fmu_free(m, m->i);
    fmu_free(m, m->b);
    fmu_free(m, m->x);
    fmu_free(m, m->input_derivatives);
    fmu_free(m, m->output_derivatives);
    fmu_free(m, m->work);
    fmu_free(m, m->trial);
    fmu_free(m, m->name);
    m->cb.freeMemory(m);
}

static FmuInstance *fmu_instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                    const fmi2CallbackFunctions *cb, fmi2Boolean logging_on) {
    const FmuModel *md = fmu_the_model();
    FmuInstance *m;
    /* Without a logger and an allocator we can neither report nor run. */
    if (!cb || !cb->logger || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (!name || !name[0]) {
        cb->logger(cb->componentEnvironment, "?", fmi2Error, "logStatusError",
                   "fmi2Instantiate: the instance name must not be empty");
        return NULL;
    }
    if (type != fmi2CoSimulation && type != fmi2ModelExchange) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: fmuType must be fmi2ModelExchange (0) or fmi2CoSimulation (1)");
        return NULL;
    }
    if (!guid || strcmp(guid, md->guid) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: GUID does not match this binary (expected the one of its modelDescription.xml)");
        return NULL;
    }
    m = cb->allocateMemory(1, sizeof *m);
    if (!m) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        return NULL;
    }
    m->interface = type;
    m->cb = *cb;
    m->logging_on = logging_on != fmi2False;
    m->name = fmu_strdup(m, name);
    m->r = fmu_calloc(m, md->n_real, sizeof(double));
    m->i = fmu_calloc(m, md->n_integer, sizeof(int));
    m->b = fmu_calloc(m, md->n_boolean, sizeof(int));
    m->s = fmu_calloc(m, md->n_string, sizeof(char *));
    /* the discrete memory after the states, as the hooks see it (FMU_MEMORY) */
    m->x = fmu_calloc(m, md->n_states + md->n_discrete, sizeof(double));
    m->discrete = m->x ? m->x + md->n_states : NULL;
    m->input_derivatives = fmu_calloc(m, md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER, sizeof(double));
    m->output_derivatives = md->max_output_derivative_order
                                ? fmu_calloc(m, md->n_real * (size_t)md->max_output_derivative_order, sizeof(double))
                                : NULL;
    m->work = fmu_calloc(m, md->n_states, sizeof(double));
    m->trial = fmu_calloc(m, md->n_discrete + md->n_states, sizeof(double));
    if (!m->name || (md->n_real && (!m->r || !m->input_derivatives)) || (md->n_integer && !m->i) ||
        (md->n_real && md->max_output_derivative_order && !m->output_derivatives) ||
        (md->n_boolean && !m->b) || (md->n_string && !m->s) ||
        (md->n_states + md->n_discrete && !m->x) || (md->n_states && !m->work) ||
        (md->n_discrete + md->n_states && !m->trial)) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: out of memory");
        fmu_free_instance(m);
        return NULL;
    }
    fmu_to_instantiated(m);
    return m;
}
