/*
 * The FMI 2.0 Co-Simulation layer, written once for every model.
 *
 * Included last into each FMU's single translation unit (fmu.c), after the
 * model's variable table and physics. It owns the instance lifecycle, the
 * legal-call table, variable access, parameter checks, the fixed-step RK4
 * integrator, input extrapolation and FMU state serialisation. It keeps no
 * global state: every instance is independent.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"

/* ------------------------------------------------------------------ */
/* Which call is legal in which state (FMI 2.0, section 4.2.4).        */

#define ANY_STATE (FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE | \
                   FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR)
#define AFTER_INIT_START (FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE | FMU_STEP_FAILED | \
                          FMU_TERMINATED | FMU_ERROR)

enum {
    LEGAL_SET_DEBUG_LOGGING = ANY_STATE,
    LEGAL_SETUP_EXPERIMENT = FMU_INSTANTIATED,
    LEGAL_ENTER_INIT = FMU_INSTANTIATED,
    LEGAL_EXIT_INIT = FMU_INITIALIZATION_MODE,
    LEGAL_TERMINATE = FMU_STEP_COMPLETE | FMU_STEP_FAILED,
    LEGAL_RESET = ANY_STATE,
    LEGAL_GET = AFTER_INIT_START,
    LEGAL_SET = FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE,
    LEGAL_FMU_STATE = ANY_STATE,
    LEGAL_INPUT_DERIVATIVES = FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE,
    LEGAL_OUTPUT_DERIVATIVES = FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR,
    LEGAL_DO_STEP = FMU_STEP_COMPLETE,
    LEGAL_STATUS = FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED
};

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

static const char *fmu_state_name(FmuLifecycle s) {
    switch (s) {
    case FMU_INSTANTIATED: return "Instantiated";
    case FMU_INITIALIZATION_MODE: return "InitializationMode";
    case FMU_STEP_COMPLETE: return "StepComplete";
    case FMU_STEP_FAILED: return "StepFailed";
    case FMU_TERMINATED: return "Terminated";
    case FMU_ERROR: return "Error";
    default: return "Fatal";
    }
}

/* Every entry point starts here: a null instance or a call that is illegal in
   the current state is refused with a logged reason. */
static int fmu_allowed(FmuInstance *m, const char *call, int legal_states) {
    if (!m) return 0;
    if (m->state & legal_states) {
        if (m->logging_on) fmu_log(m, fmi2OK, "logCalls", "%s", call); /* a hot path: no call when off */
        return 1;
    }
    fmu_fail(m, "%s is not allowed in state %s", call, fmu_state_name(m->state));
    return 0;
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

/* ------------------------------------------------------------------ */
/* Variables.                                                          */

static const FmuVariable *fmu_variable(FmuInstance *m, fmi2ValueReference vr, FmuType type, const char *call) {
    const FmuModel *md = m->model;
    if (vr < md->n_vr && md->vr_index[vr] >= 0) {
        const FmuVariable *v = &md->variables[md->vr_index[vr]];
        if (v->type == type) return v;
    }
    fmu_fail(m, "%s: value reference %u is not a variable of this type", call, (unsigned)vr);
    return NULL;
}

static void fmu_apply_start_values(FmuInstance *m) {
    const FmuModel *md = m->model;
    for (size_t k = 0; k < md->n_variables; k++) {
        const FmuVariable *v = &md->variables[k];
        switch (v->type) {
        case FMU_REAL: m->r[v->slot] = v->start; break;
        case FMU_INTEGER: m->i[v->slot] = (int)v->start; break;
        case FMU_BOOLEAN: m->b[v->slot] = v->start != 0.0; break;
        case FMU_STRING:
            fmu_free(m, m->s[v->slot]);
            m->s[v->slot] = fmu_strdup(m, v->start_string ? v->start_string : "");
            break;
        }
    }
}

/* A value may be set when the variable is a parameter or an input, and after
   initialisation only when it is an input or a tunable parameter. */
static int fmu_settable(FmuInstance *m, const FmuVariable *v, const char *call) {
    int initialised = m->state == FMU_STEP_COMPLETE;
    if (v->causality == FMU_INPUT) return 1;
    if (v->causality == FMU_PARAMETER && v->variability != FMU_CONSTANT &&
        (!initialised || v->variability == FMU_TUNABLE))
        return 1;
    fmu_fail(m, "%s: variable '%s' cannot be set %s", call, v->name,
             initialised ? "after initialisation" : "(it is not a parameter or an input)");
    return 0;
}

/* After initialisation nothing checks a tunable parameter again: check it
   when it is set. */
static int fmu_tunable_ok(FmuInstance *m, const FmuVariable *v, double value, const char *call) {
    if (m->state != FMU_STEP_COMPLETE || v->causality != FMU_PARAMETER) return 1;
    if (!isfinite(value) || (v->has_min && value < v->min) || (v->has_max && value > v->max) ||
        (v->slot == m->model->integrator_step_slot && v->type == FMU_REAL && !(value > 0.0))) {
        fmu_fail(m, "%s: tunable parameter '%s' = %.17g is not finite or outside [%.17g, %.17g]", call, v->name, value,
                 v->has_min ? v->min : -HUGE_VAL, v->has_max ? v->max : HUGE_VAL);
        return 0;
    }
    return 1;
}

static double fmu_value_as_double(const FmuInstance *m, const FmuVariable *v) {
    switch (v->type) {
    case FMU_REAL: return m->r[v->slot];
    case FMU_INTEGER: return m->i[v->slot];
    case FMU_BOOLEAN: return m->b[v->slot];
    default: return 0.0;
    }
}

/* Parameters and inputs against their declared bounds: at initialisation,
   out of range, NaN or Inf is refused with the variable, value and bound. */
static fmi2Status fmu_check_bounds(FmuInstance *m) {
    const FmuModel *md = m->model;
    for (size_t k = 0; k < md->n_variables; k++) {
        const FmuVariable *v = &md->variables[k];
        double value;
        if (v->type == FMU_STRING || (v->causality != FMU_PARAMETER && v->causality != FMU_INPUT)) continue;
        value = fmu_value_as_double(m, v);
        if (!isfinite(value))
            return fmu_fail(m, "variable '%s' = %g is not a finite number", v->name, value);
        if (v->has_min && value < v->min)
            return fmu_fail(m, "variable '%s' = %.17g is below its minimum %.17g", v->name, value, v->min);
        if (v->has_max && value > v->max)
            return fmu_fail(m, "variable '%s' = %.17g is above its maximum %.17g", v->name, value, v->max);
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ */
/* Inputs, extrapolated inside a step from the derivatives the master  */
/* set at the communication point (canInterpolateInputs).              */

static double fmu_input(const FmuInstance *m, int slot, double t) {
    const double *d = &m->input_derivatives[(size_t)slot * FMU_MAX_INPUT_DERIVATIVE_ORDER];
    double dt = t - m->time;
    return m->r[slot] + dt * (d[0] + 0.5 * dt * d[1]);
}

static void fmu_clear_input_derivatives(FmuInstance *m) {
    memset(m->input_derivatives, 0,
           m->model->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double));
}

/* A computed Real (output, local, calculated parameter) that is NaN or
   infinite is never handed out: the call that computed it fails instead.
   Inline: it runs at every output update, and without the hint gcc stops
   inlining it once the cold path of fmu_nonfinite_states calls it too. */
static inline const FmuVariable *fmu_nonfinite_result(const FmuInstance *m) {
    const FmuModel *md = m->model;
    for (size_t k = 0; k < md->n_variables; k++) {
        const FmuVariable *v = &md->variables[k];
        if (v->type == FMU_REAL && v->causality != FMU_PARAMETER && v->causality != FMU_INPUT &&
            !isfinite(m->r[v->slot]))
            return v;
    }
    return NULL;
}

static fmi2Status fmu_update_outputs(FmuInstance *m, const char *call) {
    fmi2Status status = fmi2OK;
    if (m->outputs_stale && m->model->hooks->outputs) {
        const FmuVariable *v;
        status = m->model->hooks->outputs(m, m->time, m->x);
        if (status > fmi2Warning) return fmu_hook_failed(m, call, "outputs", status);
        if ((v = fmu_nonfinite_result(m)) != NULL) {
            m->outputs_stale = 1;
            return fmu_fail(m, "%s: variable '%s' = %g at t = %.17g is not a finite number; "
                               "check the parameters and inputs", call, v->name, m->r[v->slot], m->time);
        }
    }
    m->outputs_stale = 0;
    return status;
}

/* ------------------------------------------------------------------ */
/* Derived data: prepared once per set of parameter values.            */

static uint64_t fmu_hash_bytes(uint64_t h, const void *data, size_t n) {
    const unsigned char *p = data;
    for (size_t k = 0; k < n; k++) h = (h ^ p[k]) * 1099511628211ULL; /* FNV-1a */
    return h;
}

/* What prepare may read: the parameters and the experiment's time span. */
static uint64_t fmu_parameter_hash(const FmuInstance *m) {
    uint64_t h = 14695981039346656037ULL;
    const FmuModel *md = m->model;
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
    if (m->prepared && m->model->hooks->release) m->model->hooks->release(m);
    m->prepared = 0;
    m->model_data = NULL;
}

static fmi2Status fmu_prepare(FmuInstance *m, const char *call) {
    uint64_t h = fmu_parameter_hash(m);
    fmi2Status status = fmi2OK;
    if (m->prepared && m->prepared_for == h) return fmi2OK;
    fmu_release(m);
    if (m->model->hooks->prepare) status = m->model->hooks->prepare(m);
    if (status > fmi2Warning) {
        if (m->model->hooks->release) m->model->hooks->release(m);
        m->model_data = NULL;
        return fmu_hook_failed(m, call, "prepare", status);
    }
    m->prepared = 1;
    m->prepared_for = h;
    return status;
}

/* ------------------------------------------------------------------ */
/* Instance lifecycle.                                                 */

static void fmu_to_instantiated(FmuInstance *m) {
    const FmuModel *md = m->model;
    fmu_release(m);
    fmu_apply_start_values(m);
    if (md->n_states) memset(m->x, 0, md->n_states * sizeof(double));
    if (md->n_discrete) memset(m->discrete, 0, md->n_discrete * sizeof(double));
    fmu_clear_input_derivatives(m);
    m->start_time = m->time = 0.0;
    m->stop_time = 0.0;
    m->stop_time_defined = 0;
    m->outputs_stale = 1;
    m->state = FMU_INSTANTIATED;
}

static void fmu_free_instance(FmuInstance *m) {
    if (!m) return;
    fmu_release(m);
    if (m->s)
        for (size_t k = 0; k < m->model->n_string; k++) fmu_free(m, m->s[k]);
    fmu_free(m, m->s);
    fmu_free(m, m->r);
    fmu_free(m, m->i);
    fmu_free(m, m->b);
    fmu_free(m, m->x);
    fmu_free(m, m->discrete);
    fmu_free(m, m->input_derivatives);
    fmu_free(m, m->work);
    fmu_free(m, m->name);
    m->cb.freeMemory(m);
}

static const FmuModel *fmu_the_model(void);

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
    if (type != fmi2CoSimulation) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: this FMU supports Co-Simulation only, not Model Exchange");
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
    m->model = md;
    m->cb = *cb;
    m->logging_on = logging_on != fmi2False;
    m->name = fmu_strdup(m, name);
    m->r = fmu_calloc(m, md->n_real, sizeof(double));
    m->i = fmu_calloc(m, md->n_integer, sizeof(int));
    m->b = fmu_calloc(m, md->n_boolean, sizeof(int));
    m->s = fmu_calloc(m, md->n_string, sizeof(char *));
    m->x = fmu_calloc(m, md->n_states, sizeof(double));
    m->discrete = fmu_calloc(m, md->n_discrete, sizeof(double));
    m->input_derivatives = fmu_calloc(m, md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER, sizeof(double));
    m->work = fmu_calloc(m, 5 * md->n_states, sizeof(double));
    if (!m->name || (md->n_real && (!m->r || !m->input_derivatives)) || (md->n_integer && !m->i) ||
        (md->n_boolean && !m->b) || (md->n_string && !m->s) ||
        (md->n_states && (!m->x || !m->work)) || (md->n_discrete && !m->discrete)) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "fmi2Instantiate: out of memory");
        fmu_free_instance(m);
        return NULL;
    }
    fmu_to_instantiated(m);
    return m;
}

/* ------------------------------------------------------------------ */
/* Time stepping: classical RK4 with a fixed internal step that divides */
/* the communication step; time is t = tc + k*h/n, never accumulated.  */

static void fmu_rk4(FmuInstance *m, double t, double h) {
    size_t n = m->model->n_states;
    double *k1 = m->work, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *xs = k4 + n;
    double *x = m->x;
    m->model->hooks->derivatives(m, t, x, k1);
    for (size_t j = 0; j < n; j++) xs[j] = x[j] + 0.5 * h * k1[j];
    m->model->hooks->derivatives(m, t + 0.5 * h, xs, k2);
    for (size_t j = 0; j < n; j++) xs[j] = x[j] + 0.5 * h * k2[j];
    m->model->hooks->derivatives(m, t + 0.5 * h, xs, k3);
    for (size_t j = 0; j < n; j++) xs[j] = x[j] + h * k3[j];
    m->model->hooks->derivatives(m, t + h, xs, k4);
    for (size_t j = 0; j < n; j++) x[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
}

static int fmu_states_finite(const FmuInstance *m) {
    for (size_t j = 0; j < m->model->n_states; j++)
        if (!isfinite(m->x[j])) return 0;
    return 1;
}

/* The states overflowed inside the step: name an output they reach (the
   outputs hook is NaN-safe, as the derivatives it shares code with must be),
   so that the importer learns which variable, not only that one did. */
static fmi2Status fmu_nonfinite_states(FmuInstance *m, double tc, double h) {
    const FmuVariable *v = NULL;
    if (m->model->hooks->outputs && m->model->hooks->outputs(m, tc + h, m->x) <= fmi2Warning)
        v = fmu_nonfinite_result(m);
    m->outputs_stale = 1;
    if (!v)
        return fmu_fail(m, "fmi2DoStep: the states became non-finite in the step from t = %.17g; "
                           "reduce integrator_step or check the parameters", tc);
    return fmu_fail(m, "fmi2DoStep: the states became non-finite in the step from t = %.17g ('%s' = %g at "
                       "t = %.9g s); reduce integrator_step or check the parameters", tc, v->name, m->r[v->slot],
                    tc + h);
}

/* A diverging response (an unstable closed loop, an integrator step too long
   for the stiffness) stays finite for a long time and would hand out huge,
   wrong values that look like a result. The check lives here, not in a
   master, so every importer gets fmi2Error and a log line; it runs once per
   communication step on the few outputs the table bounds (`limit`), which
   costs a compare each, where a check per RK4 stage would cost four. */
static fmi2Status fmu_check_limits(FmuInstance *m) {
    const FmuModel *md = m->model;
    for (size_t k = 0; k < md->n_limits; k++) {
        const FmuVariable *v = &md->variables[md->limits[k].variable];
        const FmuVariable *p = &md->variables[md->limits[k].parameter];
        if (fabs(m->r[v->slot]) > m->r[p->slot])
            return fmu_fail(m, "fmi2DoStep: '%s' = %.6g at t = %.9g s is beyond %s = %g: the response "
                               "diverges (an unstable closed loop, or integrator_step too long for the parameters; "
                               "raise %s if such a value is physical)",
                            v->name, m->r[v->slot], m->time, p->name, m->r[p->slot], p->name);
    }
    return fmi2OK;
}

/* Two times name the same communication point when they differ by rounding. */
static int fmu_same_time(double a, double b) {
    return fabs(a - b) <= 1e-9 * fmax(1.0, fmax(fabs(a), fabs(b)));
}

/* A bound on the internal steps of one communication step: beyond it the
   step size is a mistake, and its count would overflow. */
#define FMU_MAX_SUBSTEPS 1000000000.0

static fmi2Status fmu_do_step(FmuInstance *m, double tc, double h) {
    const FmuModel *md = m->model;
    fmi2Status status = fmi2OK;
    size_t substeps = 1;
    if (!(h > 0.0) || !isfinite(h))
        return fmu_fail(m, "fmi2DoStep: communicationStepSize = %g must be a positive finite number", h);
    if (!isfinite(tc) || !isfinite(tc + h))
        return fmu_fail(m, "fmi2DoStep: currentCommunicationPoint = %g with communicationStepSize = %g "
                           "does not give a finite time", tc, h);
    if (!fmu_same_time(tc, m->time))
        return fmu_fail(m, "fmi2DoStep: currentCommunicationPoint = %.17g does not match the FMU time %.17g",
                        tc, m->time);
    if (m->stop_time_defined && tc + h > m->stop_time && !fmu_same_time(tc + h, m->stop_time))
        return fmu_fail(m, "fmi2DoStep: a step to t = %.17g passes the stopTime %.17g set in fmi2SetupExperiment",
                        tc + h, m->stop_time);
    if (md->n_states) {
        double step = m->r[md->integrator_step_slot];
        double ratio = h / step, n;
        if (!(step > 0.0) || !isfinite(step))
            return fmu_fail(m, "fmi2DoStep: integrator_step = %g must be a positive finite number", step);
        n = ceil(ratio - 1e-9 * ratio);
        if (!(n <= FMU_MAX_SUBSTEPS))
            return fmu_fail(m, "fmi2DoStep: communicationStepSize = %g needs %.3g internal steps of "
                               "integrator_step = %g, more than %.0f", h, n, step, (double)FMU_MAX_SUBSTEPS);
        substeps = n < 1.0 ? 1 : (size_t)n;
    }
    m->time = tc;
    for (size_t k = 0; k < substeps; k++) {
        double t = tc + h * (double)k / (double)substeps;
        double t_next = tc + h * (double)(k + 1) / (double)substeps;
        if (md->hooks->before_substep) {
            status = fmu_worst(status, md->hooks->before_substep(m, t, m->x));
            if (status > fmi2Warning) return fmu_hook_failed(m, "fmi2DoStep", "before_substep", status);
        }
        if (md->n_states) fmu_rk4(m, t, t_next - t);
    }
    if (!fmu_states_finite(m)) return fmu_nonfinite_states(m, tc, h);
    m->time = tc + h;
    fmu_clear_input_derivatives(m);
    m->outputs_stale = 1;
    status = fmu_worst(status, fmu_update_outputs(m, "fmi2DoStep"));
    if (status > fmi2Warning) return status;
    return fmu_worst(status, fmu_check_limits(m));
}

/* ------------------------------------------------------------------ */
/* FMU state: one pointer-free byte format, used both for the opaque   */
/* fmi2FMUstate (a saved copy of the bytes) and for serialisation.     */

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
    const FmuModel *md = m->model;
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
    const FmuModel *md = m->model;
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
    hd.outputs_stale = (uint32_t)m->outputs_stale;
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
   computed Reals finite. Checked on the image, before the instance is touched. */
static fmi2Status fmu_state_check_values(FmuInstance *m, const FmuStateHeader *hd, const unsigned char *q,
                                         const char *call) {
    const FmuModel *md = m->model;
    const unsigned char *reals = q, *derivs = reals + md->n_real * sizeof(double);
    const unsigned char *states = derivs + md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double);
    const unsigned char *ints = states + (md->n_states + md->n_discrete) * sizeof(double);
    int initialised = (hd->lifecycle & (FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED)) != 0;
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
        } else if (v->type == FMU_REAL && !isfinite(value))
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
    return fmi2OK;
}

/* Check a byte image completely before touching the instance: a state from
   another model, a truncated buffer or a wrong size is refused. */
static fmi2Status fmu_state_read(FmuInstance *m, const unsigned char *p, size_t size, const char *call) {
    const FmuModel *md = m->model;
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
    case FMU_INSTANTIATED: case FMU_INITIALIZATION_MODE: case FMU_STEP_COMPLETE:
    case FMU_STEP_FAILED: case FMU_TERMINATED: case FMU_ERROR: break;
    default: return fmu_fail(m, "%s: the state has an unknown lifecycle %u", call, (unsigned)hd.lifecycle);
    }
    if (fmu_state_check_values(m, &hd, q, call) > fmi2Warning) return fmi2Error;
    q = fmu_get(q, m->r, md->n_real * sizeof(double));
    q = fmu_get(q, m->input_derivatives, md->n_real * FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double));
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
    m->start_time = hd.start_time;
    m->time = hd.time;
    m->stop_time = hd.stop_time;
    /* Derived data follows the restored parameters. */
    if (m->state & (FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED)) return fmu_prepare(m, call);
    fmu_release(m);
    return fmi2OK;
}

/* The initial values from parameters and inputs: bounds checked, derived
   data prepared, states started, outputs computed. Run when leaving
   initialisation and whenever outputs are read during it, since the master
   may read them to initialise the FMUs they feed. */
static fmi2Status fmu_initial_values(FmuInstance *m, const char *call) {
    fmi2Status status = fmu_check_bounds(m);
    if (status > fmi2Warning) return status;
    if (m->model->n_states && !(m->r[m->model->integrator_step_slot] > 0.0))
        return fmu_fail(m, "variable 'integrator_step' = %g must be positive", m->r[m->model->integrator_step_slot]);
    status = fmu_worst(status, fmu_prepare(m, call));
    if (status > fmi2Warning) return status;
    if (m->model->hooks->start) {
        status = fmu_worst(status, m->model->hooks->start(m));
        if (status > fmi2Warning) return fmu_hook_failed(m, call, "start", status);
    }
    m->outputs_stale = 1;
    return fmu_worst(status, fmu_update_outputs(m, call));
}

/* ================================================================== */
/* The FMI 2.0 API.                                                    */

#define INSTANCE(c) FmuInstance *m = (FmuInstance *)(c)
#define REQUIRE(call, legal)                  \
    do {                                      \
        if (!fmu_allowed(m, call, legal)) return fmi2Error; \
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
    m->state = FMU_STEP_COMPLETE;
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

/* Outputs are computed on demand, so values read during initialisation and
   at communication points reflect the inputs set just before. */
static fmi2Status fmu_before_get(FmuInstance *m, const char *call) {
    if (m->state == FMU_INITIALIZATION_MODE && m->outputs_stale) return fmu_initial_values(m, call);
    if (m->state == FMU_STEP_COMPLETE) return fmu_update_outputs(m, call);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    fmi2Status status;
    INSTANCE(c);
    REQUIRE("fmi2GetReal", LEGAL_GET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2GetReal", "vr and value");
    status = fmu_before_get(m, "fmi2GetReal");
    if (status > fmi2Warning) return status;
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_REAL, "fmi2GetReal");
        if (!v) return fmi2Error;
        value[k] = m->r[v->slot];
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    fmi2Status status;
    INSTANCE(c);
    REQUIRE("fmi2GetInteger", LEGAL_GET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2GetInteger", "vr and value");
    status = fmu_before_get(m, "fmi2GetInteger");
    if (status > fmi2Warning) return status;
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_INTEGER, "fmi2GetInteger");
        if (!v) return fmi2Error;
        value[k] = m->i[v->slot];
    }
    return status;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    fmi2Status status;
    INSTANCE(c);
    REQUIRE("fmi2GetBoolean", LEGAL_GET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2GetBoolean", "vr and value");
    status = fmu_before_get(m, "fmi2GetBoolean");
    if (status > fmi2Warning) return status;
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_BOOLEAN, "fmi2GetBoolean");
        if (!v) return fmi2Error;
        value[k] = m->b[v->slot] ? fmi2True : fmi2False;
    }
    return status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    INSTANCE(c);
    REQUIRE("fmi2GetString", LEGAL_GET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2GetString", "vr and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_STRING, "fmi2GetString");
        if (!v) return fmi2Error;
        value[k] = m->s[v->slot] ? m->s[v->slot] : ""; /* NULL only after an allocation failed */
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    INSTANCE(c);
    REQUIRE("fmi2SetReal", LEGAL_SET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2SetReal", "vr and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_REAL, "fmi2SetReal");
        if (!v || !fmu_settable(m, v, "fmi2SetReal")) return fmi2Error;
        if (v->causality == FMU_INPUT && !isfinite(value[k]))
            return fmu_fail(m, "fmi2SetReal: input '%s' = %g is not a finite number", v->name, value[k]);
        if (!fmu_tunable_ok(m, v, value[k], "fmi2SetReal")) return fmi2Error;
        m->r[v->slot] = value[k];
    }
    m->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    INSTANCE(c);
    REQUIRE("fmi2SetInteger", LEGAL_SET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2SetInteger", "vr and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_INTEGER, "fmi2SetInteger");
        if (!v || !fmu_settable(m, v, "fmi2SetInteger") || !fmu_tunable_ok(m, v, value[k], "fmi2SetInteger"))
            return fmi2Error;
        m->i[v->slot] = value[k];
    }
    m->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    INSTANCE(c);
    REQUIRE("fmi2SetBoolean", LEGAL_SET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2SetBoolean", "vr and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_BOOLEAN, "fmi2SetBoolean");
        if (!v || !fmu_settable(m, v, "fmi2SetBoolean")) return fmi2Error;
        m->b[v->slot] = value[k] != fmi2False;
    }
    m->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    INSTANCE(c);
    REQUIRE("fmi2SetString", LEGAL_SET);
    REQUIRE_ARG(n == 0 || (vr && value), "fmi2SetString", "vr and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_STRING, "fmi2SetString");
        char *copy;
        if (!v || !fmu_settable(m, v, "fmi2SetString")) return fmi2Error;
        copy = fmu_strdup(m, value[k] ? value[k] : "");
        if (!copy) return fmu_fail(m, "fmi2SetString: out of memory");
        fmu_free(m, m->s[v->slot]);
        m->s[v->slot] = copy;
    }
    m->outputs_stale = 1;
    return fmi2OK;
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
    REQUIRE("fmi2SetRealInputDerivatives", LEGAL_INPUT_DERIVATIVES);
    REQUIRE_ARG(n == 0 || (vr && order && value), "fmi2SetRealInputDerivatives", "vr, order and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_REAL, "fmi2SetRealInputDerivatives");
        if (!v) return fmi2Error;
        if (v->causality != FMU_INPUT || v->variability != FMU_CONTINUOUS)
            return fmu_fail(m, "fmi2SetRealInputDerivatives: '%s' is not a continuous input", v->name);
        if (order[k] < 1 || order[k] > FMU_MAX_INPUT_DERIVATIVE_ORDER)
            return fmu_fail(m, "fmi2SetRealInputDerivatives: order %d for '%s' is outside 1..%d", (int)order[k],
                            v->name, FMU_MAX_INPUT_DERIVATIVE_ORDER);
        if (!isfinite(value[k]))
            return fmu_fail(m, "fmi2SetRealInputDerivatives: derivative of '%s' = %g is not finite", v->name,
                            value[k]);
        m->input_derivatives[(size_t)v->slot * FMU_MAX_INPUT_DERIVATIVE_ORDER + (size_t)(order[k] - 1)] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    fmi2Status status = fmi2OK;
    INSTANCE(c);
    REQUIRE("fmi2GetRealOutputDerivatives", LEGAL_OUTPUT_DERIVATIVES);
    REQUIRE_ARG(n == 0 || (vr && order && value), "fmi2GetRealOutputDerivatives", "vr, order and value");
    for (size_t k = 0; k < n; k++) {
        const FmuVariable *v = fmu_variable(m, vr[k], FMU_REAL, "fmi2GetRealOutputDerivatives");
        if (!v) return fmi2Error;
        if (v->causality != FMU_OUTPUT)
            return fmu_fail(m, "fmi2GetRealOutputDerivatives: '%s' is not an output", v->name);
        if (order[k] < 1 || order[k] > m->model->max_output_derivative_order || !m->model->hooks->output_derivative)
            return fmu_fail(m, "fmi2GetRealOutputDerivatives: order %d for '%s' is outside 1..%d", (int)order[k],
                            v->name, m->model->max_output_derivative_order);
        status = fmu_worst(status, m->model->hooks->output_derivative(m, v->slot, (int)order[k], &value[k]));
        if (status > fmi2Warning) return fmu_hook_failed(m, "fmi2GetRealOutputDerivatives", "output_derivative", status);
    }
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real tc, fmi2Real h, fmi2Boolean no_set_prior) {
    INSTANCE(c);
    REQUIRE("fmi2DoStep", LEGAL_DO_STEP);
    (void)no_set_prior;
    return fmu_do_step(m, tc, h);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE(c);
    if (!m) return fmi2Error;
    return fmu_fail(m, "fmi2CancelStep: steps are never asynchronous (canRunAsynchronuously=\"false\")");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE(c);
    REQUIRE("fmi2GetStatus", LEGAL_STATUS);
    (void)s;
    (void)value;
    fmu_log(m, fmi2Discard, "logStatusDiscard", "fmi2GetStatus: no asynchronous step is pending");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE(c);
    REQUIRE("fmi2GetRealStatus", LEGAL_STATUS);
    REQUIRE_ARG(value, "fmi2GetRealStatus", "value");
    if (s != fmi2LastSuccessfulTime) {
        fmu_log(m, fmi2Discard, "logStatusDiscard", "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
        return fmi2Discard;
    }
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    INSTANCE(c);
    REQUIRE("fmi2GetIntegerStatus", LEGAL_STATUS);
    (void)s;
    (void)value;
    fmu_log(m, fmi2Discard, "logStatusDiscard", "fmi2GetIntegerStatus: no integer status is provided");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE(c);
    REQUIRE("fmi2GetBooleanStatus", LEGAL_STATUS);
    REQUIRE_ARG(value, "fmi2GetBooleanStatus", "value");
    if (s != fmi2Terminated) {
        fmu_log(m, fmi2Discard, "logStatusDiscard", "fmi2GetBooleanStatus: only fmi2Terminated is provided");
        return fmi2Discard;
    }
    *value = fmi2False; /* the models never ask to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    INSTANCE(c);
    REQUIRE("fmi2GetStringStatus", LEGAL_STATUS);
    (void)s;
    (void)value;
    fmu_log(m, fmi2Discard, "logStatusDiscard", "fmi2GetStringStatus: no string status is provided");
    return fmi2Discard;
}

/* ------------------------------------------------------------------ */
/* Model Exchange entry points: exported because fmi2Functions.h       */
/* declares them, refused because these FMUs are Co-Simulation only.   */

static fmi2Status fmu_not_model_exchange(fmi2Component c, const char *call) {
    INSTANCE(c);
    if (!m) return fmi2Error;
    return fmu_fail(m, "%s: this FMU supports Co-Simulation only, not Model Exchange", call);
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmu_not_model_exchange(c, "fmi2EnterEventMode"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)info;
    return fmu_not_model_exchange(c, "fmi2NewDiscreteStates");
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return fmu_not_model_exchange(c, "fmi2EnterContinuousTimeMode");
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior, fmi2Boolean *enter_event,
                                       fmi2Boolean *terminate) {
    (void)no_set_prior; (void)enter_event; (void)terminate;
    return fmu_not_model_exchange(c, "fmi2CompletedIntegratorStep");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    (void)t;
    return fmu_not_model_exchange(c, "fmi2SetTime");
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    (void)x; (void)n;
    return fmu_not_model_exchange(c, "fmi2SetContinuousStates");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    (void)dx; (void)n;
    return fmu_not_model_exchange(c, "fmi2GetDerivatives");
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    (void)z; (void)n;
    return fmu_not_model_exchange(c, "fmi2GetEventIndicators");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    (void)x; (void)n;
    return fmu_not_model_exchange(c, "fmi2GetContinuousStates");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    (void)x; (void)n;
    return fmu_not_model_exchange(c, "fmi2GetNominalsOfContinuousStates");
}
