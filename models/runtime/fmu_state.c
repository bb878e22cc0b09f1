/*
 * Part of the runtime (fmu_runtime.c): the FMU state as one pointer-free byte
 * image, used both for the opaque fmi2FMUstate (a saved copy of the bytes)
 * and for serialisation; an image is checked completely before it is loaded.
 */

#define FMU_STATE_MAGIC 0x53434653u /* "SFCS" */
#define FMU_STATE_VERSION 2u /* 2: model_hash */

typedef struct {
    uint32_t magic, version;
    uint32_t n_real, n_integer, n_boolean, n_string, n_states, n_discrete;
    uint32_t lifecycle, stop_time_defined, outputs_stale, model_hash;
    uint64_t total_size;
    double start_time, time, stop_time;
} FmuStateHeader;

typedef struct {
    size_t size;
    unsigned char *bytes;
} FmuSavedState;

/* Which model a state belongs to: two models may have the same variable counts. */
static uint32_t fmu_model_hash(const FmuModel *md) {
    uint32_t h = 2166136261u;
    for (const char *p = md->guid; *p; p++) h = (h ^ (unsigned char)*p) * 16777619u;
    return h;
}

static size_t fmu_state_size(const FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
    size_t size = sizeof(FmuStateHeader);
    size += (md->n_real * (1 + FMU_MAX_INPUT_DERIVATIVE_ORDER) + md->n_states + md->n_discrete) * sizeof(double);
    size += (md->n_integer + md->n_boolean) * sizeof(int32_t);
    for (size_t k = 0; k < md->n_string; k++) size += sizeof(uint32_t) + strlen(m->s[k] ? m->s[k] : "");
    return size;
}

static unsigned char *fmu_put(unsigned char *p, const void *data, size_t n) {
    if (n) memcpy(p, data, n);
    return p + n;
}

static void fmu_state_write(const FmuInstance *m, unsigned char *p, size_t size) {
    const FmuModel *md = fmu_the_model();
    FmuStateHeader hd;
    memset(&hd, 0, sizeof hd);
    hd.magic = FMU_STATE_MAGIC;
    hd.version = FMU_STATE_VERSION;
    hd.n_real = (uint32_t)md->n_real;
    hd.n_integer = (uint32_t)md->n_integer;
    hd.n_boolean = (uint32_t)md->n_boolean;
    hd.n_string = (uint32_t)md->n_string;
    hd.n_states = (uint32_t)md->n_states;
    hd.n_discrete = (uint32_t)md->n_discrete;
    hd.lifecycle = (uint32_t)m->state;
    hd.stop_time_defined = (uint32_t)m->stop_time_defined;
    /* the image keeps no input bits; a computed Real that is not finite (refused when read) is computed
       again after a restore, so the image may hold it */
    hd.outputs_stale = (uint32_t)(m->outputs_stale || m->inputs_changed || fmu_nonfinite_result(m));
    hd.model_hash = fmu_model_hash(md);
    hd.total_size = size;
    hd.start_time = m->start_time;
    hd.time = m->time;
    hd.stop_time = m->stop_time;
    p = fmu_put(p, &hd, sizeof hd);
    p = fmu_put(p, m->r, md->n_real * sizeof(double));
    p = fmu_put(p, m->input_derivatives, md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double));
    p = fmu_put(p, m->x, md->n_states * sizeof(double));
    p = fmu_put(p, m->discrete, md->n_discrete * sizeof(double));
    for (size_t k = 0; k < md->n_integer; k++) {
        int32_t v = m->i[k];
        p = fmu_put(p, &v, sizeof v);
    }
    for (size_t k = 0; k < md->n_boolean; k++) {
        int32_t v = m->b[k];
        p = fmu_put(p, &v, sizeof v);
    }
    for (size_t k = 0; k < md->n_string; k++) {
        const char *text = m->s[k] ? m->s[k] : "";
        uint32_t len = (uint32_t)strlen(text);
        p = fmu_put(p, &len, sizeof len);
        p = fmu_put(p, text, len);
    }
}

static const unsigned char *fmu_get(const unsigned char *p, void *data, size_t n) {
    if (n) memcpy(data, p, n);
    return p + n;
}

static double fmu_payload_double(const unsigned char *p, size_t index) {
    double v;
    memcpy(&v, p + index * sizeof v, sizeof v);
    return v;
}

static int32_t fmu_payload_int(const unsigned char *p, size_t index) {
    int32_t v;
    memcpy(&v, p + index * sizeof v, sizeof v);
    return v;
}

/* The values of a well-formed image must be ones the FMU could have reached
   itself (a damaged or forged image may be well-formed): times finite, Real
   inputs and input derivatives finite, and once initialised, parameters and
   inputs within their bounds, the integrator step positive, states and
   computed Reals finite (a computed Real may not be when the image has the
   outputs computed again before any is read). Checked on the image, before
   the instance is touched. */
static fmi2Status fmu_state_check_values(FmuInstance *m, const FmuStateHeader *hd, const unsigned char *q,
                                         const char *call) {
    const FmuModel *md = fmu_the_model();
    const unsigned char *reals = q, *derivs = reals + md->n_real * sizeof(double);
    const unsigned char *states = derivs + md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double);
    const unsigned char *ints = states + (md->n_states + md->n_discrete) * sizeof(double);
    int initialised = (hd->lifecycle & (FMU_RUNNING | FMU_STEP_FAILED | FMU_TERMINATED)) != 0;
    if (!isfinite(hd->start_time) || !isfinite(hd->time) || hd->stop_time_defined > 1 || hd->outputs_stale > 1 ||
        (hd->stop_time_defined && !(hd->stop_time >= hd->start_time)))
        return fmu_fail(m, "%s: the state's times or flags are invalid (start %g, time %g, stop %g)", call,
                        hd->start_time, hd->time, hd->stop_time);
    for (size_t k = 0; k < md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER; k++)
        if (!isfinite(fmu_payload_double(derivs, k)))
            return fmu_fail(m, "%s: the state holds a non-finite input derivative", call);
    for (size_t k = 0; k < md->n_variables; k++) {
        const FmuVariable *v = &md->variables[k];
        double value;
        if (v->type == FMU_STRING || v->type == FMU_BOOLEAN) continue;
        value = v->type == FMU_REAL ? fmu_payload_double(reals, (size_t)v->slot) : fmu_payload_int(ints, (size_t)v->slot);
        if (v->type == FMU_REAL && v->causality == FMU_INPUT && !isfinite(value))
            return fmu_fail(m, "%s: the state holds input '%s' = %g, not a finite number", call, v->name, value);
        if (!initialised) continue;
        if (v->causality == FMU_PARAMETER || v->causality == FMU_INPUT) {
            if (!isfinite(value) || (v->has_min && value < v->min) || (v->has_max && value > v->max))
                return fmu_fail(m, "%s: the state holds variable '%s' = %.17g, outside its bounds or not finite",
                                call, v->name, value);
        } else if (v->type == FMU_REAL && !isfinite(value) && !(hd->outputs_stale && fmu_is_result(md, v)))
            return fmu_fail(m, "%s: the state holds variable '%s' = %g, not a finite number", call, v->name, value);
    }
    if (initialised) {
        if (md->n_states && !(fmu_payload_double(reals, (size_t)md->integrator_step_slot) > 0.0))
            return fmu_fail(m, "%s: the state holds integrator_step = %g, not positive", call,
                            fmu_payload_double(reals, (size_t)md->integrator_step_slot));
        for (size_t k = 0; k < md->n_states; k++)
            if (!isfinite(fmu_payload_double(states, k)))
                return fmu_fail(m, "%s: the state holds a non-finite continuous state", call);
    }
    /* The model's memory may hold an infinity (a time that never comes), never a NaN. */
    for (size_t k = 0; k < md->n_discrete; k++)
        if (isnan(fmu_payload_double(states, md->n_states + k)))
            return fmu_fail(m, "%s: the state holds a discrete state that is not a number", call);
    return fmi2OK;
}

/* Check a byte image completely before touching the instance: a state from
   another model, a truncated buffer or a wrong size is refused. */
static fmi2Status fmu_state_read(FmuInstance *m, const unsigned char *p, size_t size, const char *call) {
    const FmuModel *md = fmu_the_model();
    const unsigned char *end = p + size, *q;
    FmuStateHeader hd;
    size_t fixed;
    if (!p || size < sizeof hd) return fmu_fail(m, "%s: the state has %zu bytes, fewer than its header", call, size);
    q = fmu_get(p, &hd, sizeof hd);
    if (hd.magic != FMU_STATE_MAGIC || hd.version != FMU_STATE_VERSION)
        return fmu_fail(m, "%s: the bytes are not an FMU state of this runtime (bad magic or version)", call);
    if (hd.n_real != md->n_real || hd.n_integer != md->n_integer || hd.n_boolean != md->n_boolean ||
        hd.n_string != md->n_string || hd.n_states != md->n_states || hd.n_discrete != md->n_discrete)
        return fmu_fail(m, "%s: the state belongs to another model (its variable counts differ)", call);
    if (hd.model_hash != fmu_model_hash(md))
        return fmu_fail(m, "%s: the state belongs to another model (its GUID differs)", call);
    if (hd.total_size != size)
        return fmu_fail(m, "%s: the state declares %llu bytes but %zu were given", call,
                        (unsigned long long)hd.total_size, size);
    fixed = (md->n_real * (1 + FMU_MAX_INPUT_DERIVATIVE_ORDER) + md->n_states + md->n_discrete) * sizeof(double) +
            (md->n_integer + md->n_boolean) * sizeof(int32_t);
    if ((size_t)(end - q) < fixed) return fmu_fail(m, "%s: the state is truncated", call);
    /* Walk the strings to validate their lengths before changing anything. */
    {
        const unsigned char *w = q + fixed;
        for (size_t k = 0; k < md->n_string; k++) {
            uint32_t len;
            if ((size_t)(end - w) < sizeof len) return fmu_fail(m, "%s: the state is truncated", call);
            w = fmu_get(w, &len, sizeof len);
            if ((size_t)(end - w) < len) return fmu_fail(m, "%s: the state is truncated", call);
            w += len;
        }
        if (w != end) return fmu_fail(m, "%s: the state has trailing bytes", call);
    }
    switch (hd.lifecycle) {
    case FMU_INSTANTIATED: case FMU_INITIALIZATION_MODE: case FMU_STEP_COMPLETE: case FMU_STEP_FAILED:
    case FMU_EVENT_MODE: case FMU_CONTINUOUS_TIME_MODE: case FMU_TERMINATED: case FMU_ERROR: break;
    default: return fmu_fail(m, "%s: the state has an unknown lifecycle %u", call, (unsigned)hd.lifecycle);
    }
    if (!(hd.lifecycle & (m->interface == fmi2ModelExchange ? ME_STATES : CS_STATES)))
        return fmu_fail(m, "%s: the state was saved in state %s, which a %s instance never is", call,
                        fmu_state_name((FmuLifecycle)hd.lifecycle), fmu_interface_name(m->interface));
    if (fmu_state_check_values(m, &hd, q, call) > fmi2Warning) return fmi2Error;
    q = fmu_get(q, m->r, md->n_real * sizeof(double));
    q = fmu_get(q, m->input_derivatives, md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double));
    m->second_order_inputs = fmu_any_second_derivative(m);
    /* Input derivatives are Co-Simulation's: an image from a CS instance brings none into ME. */
    if (m->interface == fmi2ModelExchange) fmu_clear_input_derivatives(m);
    q = fmu_get(q, m->x, md->n_states * sizeof(double));
    q = fmu_get(q, m->discrete, md->n_discrete * sizeof(double));
    for (size_t k = 0; k < md->n_integer; k++) {
        int32_t v;
        q = fmu_get(q, &v, sizeof v);
        m->i[k] = v;
    }
    for (size_t k = 0; k < md->n_boolean; k++) {
        int32_t v;
        q = fmu_get(q, &v, sizeof v);
        m->b[k] = v;
    }
    for (size_t k = 0; k < md->n_string; k++) {
        uint32_t len;
        char *text;
        q = fmu_get(q, &len, sizeof len);
        text = fmu_calloc(m, (size_t)len + 1, 1);
        if (!text) return fmu_fail(m, "%s: out of memory", call);
        memcpy(text, q, len);
        q += len;
        fmu_free(m, m->s[k]);
        m->s[k] = text;
    }
    m->state = (FmuLifecycle)hd.lifecycle;
    m->stop_time_defined = (int)hd.stop_time_defined;
    m->outputs_stale = (int)hd.outputs_stale;
    m->inputs_changed = 0;
    m->states_unexposed = 1; /* the image need not hold them filled: filled again when read */
    m->start_time = hd.start_time;
    m->time = hd.time;
    m->stop_time = hd.stop_time;
    /* Derived data follows the restored parameters. */
    if (m->state & (FMU_RUNNING | FMU_STEP_FAILED | FMU_TERMINATED)) return fmu_prepare(m, call);
    fmu_release(m);
    return fmi2OK;
}
