/*
 * Part of the runtime (fmu_runtime.c): Model Exchange's discrete side. The
 * importer integrates the states itself; the model's discrete memory changes
 * only at events, in Event Mode, through the same before_substep hook that
 * Co-Simulation runs at each internal step. Three kinds of event reach it:
 *  - time events: the hook next_event_time says when a change is due;
 *  - state events: the model's event indicators (hook event_indicators);
 *  - step events: after each completed integrator step, before_substep runs
 *    on a trial copy, and a change it would make (a new input seen, a delay
 *    expired) asks the importer for an event.
 */

/* Would the model's discrete update change its memory or states at the
   current time? Run on the instance, then undone from m->trial. */
static fmi2Status fmu_discrete_change_due(FmuInstance *m, const char *call, int *due) {
    const FmuModel *md = fmu_the_model();
    double *memory = m->trial, *states = m->trial + md->n_discrete;
    fmi2Status status;
    *due = 0;
    if (!model_hooks.before_substep) return fmi2OK;
    if (md->n_discrete) memcpy(memory, m->discrete, md->n_discrete * sizeof(double));
    if (md->n_states) memcpy(states, m->x, md->n_states * sizeof(double));
    status = model_hooks.before_substep(m, m->time, m->x);
    *due = (md->n_discrete && memcmp(memory, m->discrete, md->n_discrete * sizeof(double)) != 0) ||
           (md->n_states && memcmp(states, m->x, md->n_states * sizeof(double)) != 0);
    if (md->n_discrete) memcpy(m->discrete, memory, md->n_discrete * sizeof(double));
    if (md->n_states) memcpy(m->x, states, md->n_states * sizeof(double));
    if (status > fmi2Warning) return fmu_hook_failed(m, call, "before_substep", status);
    return status;
}

/* fmi2NewDiscreteStates: the discrete update at this event instant. The hook
   gives the same result when run again at the same time and inputs, so one
   update converges the event iteration. */
static fmi2Status fmu_new_discrete_states(FmuInstance *m, fmi2EventInfo *info) {
    const FmuModel *md = fmu_the_model();
    fmi2Status status = fmi2OK;
    double next = HUGE_VAL;
    int states_changed = 0;
    if (model_hooks.before_substep) {
        double *states = m->trial + md->n_discrete;
        if (md->n_states) memcpy(states, m->x, md->n_states * sizeof(double));
        status = model_hooks.before_substep(m, m->time, m->x);
        if (status > fmi2Warning) return fmu_hook_failed(m, "fmi2NewDiscreteStates", "before_substep", status);
        states_changed = md->n_states && memcmp(states, m->x, md->n_states * sizeof(double)) != 0;
    }
    if (model_hooks.next_event_time) next = model_hooks.next_event_time(m);
    m->outputs_stale = 1;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = states_changed ? fmi2True : fmi2False;
    /* A time event is always ahead of the current time. */
    info->nextEventTimeDefined = isfinite(next) && next > m->time ? fmi2True : fmi2False;
    info->nextEventTime = info->nextEventTimeDefined ? next : 0.0;
    return status;
}

/* fmi2CompletedIntegratorStep: the step's outputs within their limits (the
   divergence check of fmi2DoStep), and a step event when a discrete change
   is due. */
static fmi2Status fmu_completed_integrator_step(FmuInstance *m, fmi2Boolean *enter_event, fmi2Boolean *terminate) {
    const char *call = "fmi2CompletedIntegratorStep";
    fmi2Status status = fmu_update_outputs(m, call);
    int due = 0;
    if (status > fmi2Warning) return status;
    status = fmu_worst(status, fmu_check_limits(m, call));
    if (status > fmi2Warning) return status;
    status = fmu_worst(status, fmu_discrete_change_due(m, call, &due));
    if (status > fmi2Warning) return status;
    *enter_event = due ? fmi2True : fmi2False;
    *terminate = fmi2False;
    return status;
}

/* The vector calls of Model Exchange pass their length: it must be the model's. */
static int fmu_vector_length_ok(FmuInstance *m, const char *call, const char *what, size_t n, size_t expected,
                                const void *values) {
    if (n != expected) {
        fmu_fail(m, "%s: %s = %zu, but this model has %zu", call, what, n, expected);
        return 0;
    }
    if (n && !values) {
        fmu_fail(m, "%s: the array must not be NULL (%s = %zu)", call, what, n);
        return 0;
    }
    return 1;
}

static fmi2Status fmu_set_continuous_states(FmuInstance *m, const fmi2Real x[], size_t n) {
    const char *call = "fmi2SetContinuousStates";
    if (!fmu_vector_length_ok(m, call, "nx", n, fmu_the_model()->n_states, x)) return fmi2Error;
    for (size_t k = 0; k < n; k++)
        if (!isfinite(x[k])) return fmu_fail(m, "%s: x[%zu] = %g is not a finite number", call, k, x[k]);
    if (n) memcpy(m->x, x, n * sizeof(double));
    m->outputs_stale = 1;
    return fmi2OK;
}

static fmi2Status fmu_get_derivatives(FmuInstance *m, fmi2Real dx[], size_t n) {
    const char *call = "fmi2GetDerivatives";
    if (!fmu_vector_length_ok(m, call, "nx", n, fmu_the_model()->n_states, dx)) return fmi2Error;
    if (!n) return fmi2OK;
    model_hooks.derivatives(m, m->time, m->x, dx);
    for (size_t k = 0; k < n; k++)
        if (!isfinite(dx[k]))
            return fmu_fail(m, "%s: the derivative of state %zu is %g at t = %.17g; check the parameters and "
                               "inputs", call, k, dx[k], m->time);
    return fmi2OK;
}

static fmi2Status fmu_get_event_indicators(FmuInstance *m, fmi2Real z[], size_t n) {
    const char *call = "fmi2GetEventIndicators";
    if (!fmu_vector_length_ok(m, call, "ni", n, fmu_the_model()->n_event_indicators, z)) return fmi2Error;
    if (!n) return fmi2OK;
    model_hooks.event_indicators(m, m->time, m->x, z);
    for (size_t k = 0; k < n; k++)
        if (!isfinite(z[k])) return fmu_fail(m, "%s: event indicator %zu is %g", call, k, z[k]);
    return fmi2OK;
}

static fmi2Status fmu_get_continuous_states(FmuInstance *m, fmi2Real x[], size_t n) {
    if (!fmu_vector_length_ok(m, "fmi2GetContinuousStates", "nx", n, fmu_the_model()->n_states, x)) return fmi2Error;
    if (n) memcpy(x, m->x, n * sizeof(double));
    return fmi2OK;
}

/* The states are SI displacements, velocities and forces of very different
   sizes; no single scale fits them, so the nominals say "unknown" (1). */
static fmi2Status fmu_get_nominals(FmuInstance *m, fmi2Real x[], size_t n) {
    if (!fmu_vector_length_ok(m, "fmi2GetNominalsOfContinuousStates", "nx", n, fmu_the_model()->n_states, x))
        return fmi2Error;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi2OK;
}
