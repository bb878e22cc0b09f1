/*
 * Part of the runtime (fmu_runtime.c): what the model computes outside the
 * integrator's stages. Its inputs extrapolated inside a step, its outputs
 * computed on demand (and refused when not finite), its initial values.
 */

/* ------------------------------------------------------------------ */
/* Inputs, extrapolated inside a step from the derivatives the master  */
/* set at the communication point (canInterpolateInputs).              */

/* Without second derivatives the usual first-order extrapolation: t >= m->time, so the
   second-order term is +0.0, and d[0] + 0.0 the same sum without its two multiplications
   (fmi2SetRealInputDerivatives keeps the first derivative as that sum: not added in every stage). */
static double fmu_input(const FmuInstance *m, int slot, double t) {
    const double *d = &m->input_derivatives[(size_t)slot * FMU_MAX_INPUT_DERIVATIVE_ORDER];
    double dt = t - m->time;
    if (!m->second_order_inputs) return m->r[slot] + dt * d[0];
    return m->r[slot] + dt * (d[0] + 0.5 * dt * d[1]);
}

/* Where d^order/dt^order of the Real output in slot is kept (order 1..max_output_derivative_order). */
static FMU_INLINE double *fmu_output_derivative(const FmuInstance *m, int slot, int order) {
    return &m->output_derivatives[(size_t)slot * (size_t)fmu_the_model()->max_output_derivative_order +
                                  (size_t)(order - 1)];
}

/* Written by the outputs hook with the outputs, so that fmi2GetRealOutputDerivatives only copies. */
static void fmu_set_output_derivative(FmuInstance *m, int slot, int order, double value) {
    *fmu_output_derivative(m, slot, order) = value;
}

/* Whether an input's second derivative is other than +0.0 (after a state restore). */
static int fmu_any_second_derivative(const FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
    for (size_t k = 0; k < md->n_continuous_inputs; k++) {
        uint64_t bits;
        memcpy(&bits, &m->input_derivatives[(size_t)md->continuous_inputs[k] * FMU_MAX_INPUT_DERIVATIVE_ORDER + 1],
               sizeof bits);
        if (bits) return 1;
    }
    return 0;
}

/* Only a continuous input can have derivatives (fmi2SetRealInputDerivatives
   refuses any other): clear those, not the whole array, after each step. */
static void fmu_clear_input_derivatives(FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
    for (size_t k = 0; k < md->n_continuous_inputs; k++) {
        double *d = &m->input_derivatives[(size_t)md->continuous_inputs[k] * FMU_MAX_INPUT_DERIVATIVE_ORDER];
        for (int order = 0; order < FMU_MAX_INPUT_DERIVATIVE_ORDER; order++) d[order] = 0.0;
    }
    m->second_order_inputs = 0;
}

/* Is v one of the state and derivative variables Model Exchange declares (s
   and der(s))? fmu_build.py gives them the last Real slots, states first. */
static int fmu_is_state_variable(const FmuModel *md, const FmuVariable *v) {
    return md->n_states && v->type == FMU_REAL && v->slot >= md->state_slots[0];
}

/* A computed Real: an output, local or calculated parameter, but not a state
   or derivative variable (those are filled, and checked, by fmu_expose_states). */
static int fmu_is_result(const FmuModel *md, const FmuVariable *v) {
    return v->type == FMU_REAL && v->causality != FMU_PARAMETER && v->causality != FMU_INPUT &&
           !fmu_is_state_variable(md, v);
}

/* A computed Real that is NaN or infinite is never handed out: fmi2GetReal
   refuses the value it would return (fmu_get_values). This one looks for any,
   so that a failed step or initialisation can name one: one test per result
   (the generated model->results), the variable looked up only when one fails. */
static const FmuVariable *fmu_nonfinite_result(const FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
    int bad = 0;
    for (size_t k = 0; k < md->n_results; k++) bad |= !isfinite(m->r[md->results[k]]);
    if (!bad) return NULL;
    for (size_t j = 0; j < md->n_variables; j++) {
        const FmuVariable *v = &md->variables[j];
        if (fmu_is_result(md, v) && !isfinite(m->r[v->slot])) return v;
    }
    return NULL;
}

static fmi2Status fmu_refuse_nonfinite(FmuInstance *m, const FmuVariable *v, const char *call) {
    return fmu_fail(m, "%s: variable '%s' = %g at t = %.17g is not a finite number; "
                       "check the parameters and inputs", call, v->name, m->r[v->slot], m->time);
}

/* Fill the state and derivative variables from the states and the
   derivatives hook, so every importer can read them. Only when one is read:
   a Co-Simulation step does not pay a derivatives evaluation for them. */
static fmi2Status fmu_expose_states(FmuInstance *m, const char *call) {
    const FmuModel *md = fmu_the_model();
    double *dx = m->work;
    if (!md->n_states) return fmi2OK;
    model_hooks.derivatives(m, m->time, m->x, dx);
    for (size_t k = 0; k < md->n_states; k++) {
        m->r[md->state_slots[k]] = m->x[k];
        m->r[md->derivative_slots[k]] = dx[k];
    }
    for (size_t j = 0; j < md->n_variables; j++) { /* a state is finite: only a derivative can fail */
        const FmuVariable *v = &md->variables[j];
        if (fmu_is_state_variable(md, v) && !isfinite(m->r[v->slot]))
            return fmu_fail(m, "%s: variable '%s' = %g at t = %.17g is not a finite number; "
                               "check the parameters and inputs", call, v->name, m->r[v->slot], m->time);
    }
    m->states_unexposed = 0;
    return fmi2OK;
}

/* Whether computed values that depend on `inputs` must be computed again before they are read:
   time, states or parameters changed since the outputs were computed, or one of those inputs. */
static FMU_INLINE int fmu_outputs_outdated(const FmuInstance *m, uint64_t inputs) {
    return m->outputs_stale || (inputs & m->inputs_changed) != 0;
}

/* The state_outputs hook's outputs, when time or states changed since they were computed. */
static void fmu_update_state_outputs(FmuInstance *m) {
    if (m->outputs_stale != 1) return;
    model_hooks.state_outputs(m, m->time, m->x);
    m->outputs_stale = FMU_STATE_OUTPUTS_ONLY;
}

/* Every output (and calculated variable) from the current time, states and
   inputs, unless they are already; NaN and Inf are refused when read. */
static fmi2Status fmu_update_outputs(FmuInstance *m, const char *call) {
    fmi2Status status = fmi2OK;
    if (!fmu_outputs_outdated(m, UINT64_MAX)) return fmi2OK; /* for any input */
    m->states_unexposed = 1;
    if (model_hooks.outputs) {
        status = model_hooks.outputs(m, m->time, m->x);
        if (status > fmi2Warning) return fmu_hook_failed(m, call, "outputs", status);
    }
    m->outputs_stale = 0;
    m->inputs_changed = 0;
    return status;
}

/* The initial values from parameters and inputs: bounds checked, derived
   data prepared, states started, outputs computed. Run when leaving
   initialisation and whenever outputs are read during it, since the master
   may read them to initialise the FMUs they feed. */
static fmi2Status fmu_initial_values(FmuInstance *m, const char *call) {
    fmi2Status status = fmu_check_bounds(m);
    if (status > fmi2Warning) return status;
    if (fmu_the_model()->n_states && !(m->r[fmu_the_model()->integrator_step_slot] > 0.0))
        return fmu_fail(m, "variable 'integrator_step' = %g must be positive", m->r[fmu_the_model()->integrator_step_slot]);
    status = fmu_worst(status, fmu_prepare(m, call));
    if (status > fmi2Warning) return status;
    if (model_hooks.start) {
        status = fmu_worst(status, model_hooks.start(m));
        if (status > fmi2Warning) return fmu_hook_failed(m, call, "start", status);
    }
    m->outputs_stale = 1;
    status = fmu_worst(status, fmu_update_outputs(m, call));
    if (status <= fmi2Warning) { /* once, here: a start that is not finite fails initialisation */
        const FmuVariable *v = fmu_nonfinite_result(m);
        if (v) {
            m->outputs_stale = 1;
            return fmu_refuse_nonfinite(m, v, call);
        }
    }
    return status;
}

/* Outputs are computed on demand, so values read during initialisation and
   at communication points reflect the inputs set just before. fmu_get_values
   calls this in Initialization Mode only (once running, it brings the outputs
   current once per call, for the inputs its variables depend on); the running
   case serves the monolithic benchmark (tests/benchmarks/monolithic/), which
   reads the variables directly. */
static fmi2Status fmu_before_get(FmuInstance *m, const char *call) {
    if (m->state == FMU_INITIALIZATION_MODE && m->outputs_stale) return fmu_initial_values(m, call);
    if (m->state & FMU_RUNNING) return fmu_update_outputs(m, call);
    return fmi2OK;
}
