/*
 * Part of the runtime (fmu_runtime.c): what the runtime and the models do
 * through the importer's callbacks. Log lines, failures that put the instance
 * into the Error state, memory.
 */

/* ------------------------------------------------------------------ */
/* Logging: the importer receives a finished string, with every '%'    */
/* doubled, so it never has to expand arguments of ours.               */

static void fmu_log_v(FmuInstance *m, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    char text[1024], escaped[2 * sizeof text];
    size_t j = 0;
    if (!m || !m->cb.logger) return;
    if (status == fmi2OK && !m->logging_on) return;
    vsnprintf(text, sizeof text, fmt, ap);
    for (size_t k = 0; text[k] && j + 2 < sizeof escaped; k++) {
        if (text[k] == '%') escaped[j++] = '%';
        escaped[j++] = text[k];
    }
    escaped[j] = '\0';
    m->cb.logger(m->cb.componentEnvironment, m->name, status, category, escaped);
}

static void fmu_log(FmuInstance *m, fmi2Status status, const char *category, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fmu_log_v(m, status, category, fmt, ap);
    va_end(ap);
}

/* Log an error, put the instance into the Error state and return fmi2Error. */
static fmi2Status fmu_fail(FmuInstance *m, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static fmi2Status fmu_fail(FmuInstance *m, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fmu_log_v(m, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    m->state = FMU_ERROR;
    return fmi2Error;
}

static fmi2Status fmu_worst(fmi2Status a, fmi2Status b) { return a > b ? a : b; }

/* A model hook refused: the model said why (or not); say which call failed. */
static fmi2Status fmu_hook_failed(FmuInstance *m, const char *call, const char *hook, fmi2Status status) {
    fmu_log(m, status, status == fmi2Discard ? "logStatusDiscard" : "logStatusError",
            "%s: the model's %s failed (status %d)", call, hook, (int)status);
    m->state = FMU_ERROR;
    return status;
}

/* ------------------------------------------------------------------ */
/* Memory through the importer's callbacks.                            */

static void *fmu_calloc(FmuInstance *m, size_t n, size_t size) {
    if (n == 0 || size == 0) return NULL;
    return m->cb.allocateMemory(n, size);
}

static void fmu_free(FmuInstance *m, void *p) {
    if (p) m->cb.freeMemory(p);
}

static char *fmu_strdup(FmuInstance *m, const char *text) {
    size_t n = strlen(text) + 1;
    char *copy = fmu_calloc(m, n, 1);
    if (copy) memcpy(copy, text, n);
    return copy;
}
