/*
 * Part of the runtime (fmu_runtime.c): derived data (what the model's prepare
 * hook builds, e.g. a generated road), prepared once per set of parameter
 * values and released with the instance or when they change.
 */

static uint64_t fmu_hash_bytes(uint64_t h, const void *data, size_t n) {
    const unsigned char *p = data;
    for (size_t k = 0; k < n; k++) h = (h ^ p[k]) * 1099511628211ULL; /* FNV-1a */
    return h;
}

/* What prepare may read: the parameters and the experiment's time span. */
static uint64_t fmu_parameter_hash(const FmuInstance *m) {
    uint64_t h = 14695981039346656037ULL;
    const FmuModel *md = fmu_the_model();
    h = fmu_hash_bytes(h, &m->start_time, sizeof m->start_time);
    h = fmu_hash_bytes(h, &m->stop_time, sizeof m->stop_time);
    h = fmu_hash_bytes(h, &m->stop_time_defined, sizeof m->stop_time_defined);
    for (size_t k = 0; k < md->n_variables; k++) {
        const FmuVariable *v = &md->variables[k];
        if (v->causality != FMU_PARAMETER) continue;
        if (v->type == FMU_STRING) {
            const char *text = m->s[v->slot] ? m->s[v->slot] : "";
            h = fmu_hash_bytes(h, text, strlen(text) + 1);
        } else {
            double value = fmu_value_as_double(m, v);
            h = fmu_hash_bytes(h, &value, sizeof value);
        }
    }
    return h;
}

static void fmu_release(FmuInstance *m) {
    if (m->prepared && model_hooks.release) model_hooks.release(m);
    m->prepared = 0;
    m->model_data = NULL;
}

static fmi2Status fmu_prepare(FmuInstance *m, const char *call) {
    uint64_t h = fmu_parameter_hash(m);
    fmi2Status status = fmi2OK;
    if (m->prepared && m->prepared_for == h) return fmi2OK;
    fmu_release(m);
    if (model_hooks.prepare) status = model_hooks.prepare(m);
    if (status > fmi2Warning) {
        if (model_hooks.release) model_hooks.release(m);
        m->model_data = NULL;
        return fmu_hook_failed(m, call, "prepare", status);
    }
    m->prepared = 1;
    m->prepared_for = h;
    return status;
}
