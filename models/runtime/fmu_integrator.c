/*
 * Part of the runtime (fmu_runtime.c): one communication step. Classical RK4
 * with a fixed internal step that divides the communication step, time kept
 * as t = tc + k*h/n (never accumulated), and the checks after the step that
 * stop a diverging response.
 */

/* One RK4 step of the first n of the states x: n a constant and the stages on
   the stack, so the compiler unrolls the loops and inlines the derivatives
   hook (model_hooks, same translation unit) into each stage. The states from
   n on rest (derivatives +0.0), which RK4 would turn into x + 0.0: done here
   (`settle`), so they hold exactly what a step over all states gives; the
   caller's stage states xs keep them from one internal step to the next, as
   does x, so that is needed only when they may have changed since. */
enum { FMU_RK4_N = FMU_N_STATES > 0 ? FMU_N_STATES : 1 };
/* The states and the discrete memory after them, as the hooks see them (FMU_MEMORY). */
enum { FMU_N_HELD = FMU_N_STATES + FMU_N_DISCRETE, FMU_HELD_N = FMU_N_HELD > 0 ? FMU_N_HELD : 1 };

static FMU_INLINE void fmu_rk4(FmuInstance *m, double *x, double *xs, double t, double h, int n, int settle) {
    double k1[FMU_RK4_N], k2[FMU_RK4_N], k3[FMU_RK4_N], k4[FMU_RK4_N];
    for (int j = FMU_N_STATES; j < FMU_N_HELD; j++) xs[j] = x[j]; /* the memory the stages see */
    model_hooks.derivatives(m, t, x, k1);
    if (settle)
        for (int j = n; j < FMU_N_STATES; j++) xs[j] = x[j] += 0.0;
    for (int j = 0; j < n; j++) xs[j] = x[j] + 0.5 * h * k1[j];
    model_hooks.derivatives(m, t + 0.5 * h, xs, k2);
    for (int j = 0; j < n; j++) xs[j] = x[j] + 0.5 * h * k2[j];
    model_hooks.derivatives(m, t + 0.5 * h, xs, k3);
    for (int j = 0; j < n; j++) xs[j] = x[j] + h * k3[j];
    model_hooks.derivatives(m, t + h, xs, k4);
    for (int j = 0; j < n; j++) x[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
}

/* Whether every state is finite: integer operations with no branch, which the compiler vectorises. */
static int fmu_states_finite(const FmuInstance *m) {
    uint64_t carry = 0;
    for (size_t j = 0; j < fmu_the_model()->n_states; j++) carry |= fmu_nonfinite_carry(m->x[j]);
    return !(carry >> 63);
}

/* The states overflowed inside the step: name an output they reach (the
   outputs hook is NaN-safe, as the derivatives it shares code with must be),
   so that the importer learns which variable, not only that one did. */
static fmi2Status fmu_nonfinite_states(FmuInstance *m, double tc, double h) {
    const FmuVariable *v = NULL;
    if (model_hooks.outputs && model_hooks.outputs(m, tc + h, m->x) <= fmi2Warning)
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
static fmi2Status fmu_check_limits(FmuInstance *m, const char *call) {
    const FmuModel *md = fmu_the_model();
    for (size_t k = 0; k < md->n_limits; k++) {
        const FmuVariable *v = &md->variables[md->limits[k].variable];
        const FmuVariable *p = &md->variables[md->limits[k].parameter];
        if (fabs(m->r[v->slot]) <= m->r[p->slot]) continue;
        if (!isfinite(m->r[v->slot])) return fmu_refuse_nonfinite(m, v, call);
        return fmu_fail(m, "%s: '%s' = %.6g at t = %.9g s is beyond %s = %g: the response "
                           "diverges (an unstable closed loop, or integrator_step too long for the parameters; "
                           "raise %s if such a value is physical)",
                        call, v->name, m->r[v->slot], m->time, p->name, m->r[p->slot], p->name);
    }
    return fmi2OK;
}

/* The larger of two magnitudes, inline where fmax is a library call; with a
   NaN the result differs from fmax's, but so does nothing else: a NaN time
   makes fabs(a - b) NaN, and the comparison below false, either way. */
static double fmu_larger(double x, double y) { return x > y ? x : y; }

/* Two times name the same communication point when they differ by rounding. */
static int fmu_same_time(double a, double b) {
    return fabs(a - b) <= 1e-9 * fmu_larger(1.0, fmu_larger(fabs(a), fabs(b)));
}

/* A bound on the internal steps of one communication step: beyond it the
   step size is a mistake, and its count would overflow. */
#define FMU_MAX_SUBSTEPS 1000000000.0

/* The internal steps of one communication step on the local states x. */
static FMU_INLINE fmi2Status fmu_substeps(FmuInstance *m, double *x, double tc, double h, size_t substeps,
                                          int cached, int resting) {
    fmi2Status status = fmi2OK;
    double xs[FMU_HELD_N]; /* the stage states while some rest */
    for (size_t k = 0; k < substeps; k++) {
        double t = tc + (cached ? m->offsets[k] : h * (double)k / (double)substeps);
        double t_next = tc + (cached ? m->offsets[k + 1] : h * (double)(k + 1) / (double)substeps);
        if (model_hooks.before_substep) {
            status = fmu_worst(status, model_hooks.before_substep(m, t, x));
            if (status > fmi2Warning) {
                if (FMU_N_HELD) memcpy(m->x, x, FMU_N_HELD * sizeof(double));
                return fmu_hook_failed(m, "fmi2DoStep", "before_substep", status);
            }
        }
        /* The resting states settle in the first internal step; a before_substep hook may change them. */
        if (FMU_N_MOVING_STATES < FMU_N_STATES && resting)
            fmu_rk4(m, x, xs, t, t_next - t, FMU_N_MOVING_STATES, k == 0 || model_hooks.before_substep);
        else if (FMU_N_STATES) {
            double stage[FMU_HELD_N]; /* every state written in each stage: nothing kept */
            fmu_rk4(m, x, stage, t, t_next - t, FMU_N_STATES, 0);
        }
    }
    return status;
}

/* Flattened: the stages inline into the loop over the internal steps, which
   works on a local copy of the states (the compiler can keep it in registers
   from one internal step to the next), written back once. */
#if defined(__GNUC__)
__attribute__((flatten))
#endif
static fmi2Status fmu_do_step(FmuInstance *m, double tc, double h) {
    const FmuModel *md = fmu_the_model(); /* constants: the counts fold, the loops over limits unroll */
    fmi2Status status = fmi2OK;
    size_t substeps = 1;
    int cached, resting;
    double x[FMU_HELD_N]; /* the states and the discrete memory, written back once */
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
        if (!(step > 0.0) || !isfinite(step))
            return fmu_fail(m, "fmi2DoStep: integrator_step = %g must be a positive finite number", step);
        if (m->cached_substeps && h == m->cached_h && step == m->cached_step) {
            substeps = m->cached_substeps;
        } else {
            double ratio = h / step, n = ceil(ratio - 1e-9 * ratio);
            if (!(n <= FMU_MAX_SUBSTEPS))
                return fmu_fail(m, "fmi2DoStep: communicationStepSize = %g needs %.3g internal steps of "
                                   "integrator_step = %g, more than %.0f", h, n, step, (double)FMU_MAX_SUBSTEPS);
            substeps = n < 1.0 ? 1 : (size_t)n;
            m->cached_substeps = 0;
            if (substeps <= FMU_CACHED_SUBSTEPS) {
                for (size_t k = 0; k <= substeps; k++) m->offsets[k] = h * (double)k / (double)substeps;
                m->cached_h = h;
                m->cached_step = step;
                m->cached_substeps = substeps;
            }
        }
    }
    cached = m->cached_substeps != 0; /* for this h and step, or 0 */
    m->time = tc;
    resting = model_hooks.states_rest && model_hooks.states_rest(m);
    if (FMU_N_HELD) memcpy(x, m->x, FMU_N_HELD * sizeof(double));
    /* A copy of the loop for each case, where the compiler knows the model's tests that
       decide it: without second input derivatives fmu_input's, so that every stage drops
       the second-order term; with resting states those of states_rest (e.g. no lag). */
    if (FMU_N_MOVING_STATES < FMU_N_STATES && resting) {
        if (m->second_order_inputs) status = fmu_substeps(m, x, tc, h, substeps, cached, 1);
        else status = fmu_substeps(m, x, tc, h, substeps, cached, 1);
    } else {
        if (m->second_order_inputs) status = fmu_substeps(m, x, tc, h, substeps, cached, 0);
        else status = fmu_substeps(m, x, tc, h, substeps, cached, 0);
    }
    if (status > fmi2Warning) return status;
    if (FMU_N_HELD) memcpy(m->x, x, FMU_N_HELD * sizeof(double));
    if (!fmu_states_finite(m)) return fmu_nonfinite_states(m, tc, h);
    m->time = tc + h;
    fmu_clear_input_derivatives(m);
    m->outputs_stale = 1;
    m->states_unexposed = 1;
    /* Outputs of no input change only with time and states: those of an FMU without inputs (the
       Road) are computed here, so that a step after which they cannot be (a road beyond its end)
       fails, and the read that follows only copies them. Others are computed when read. */
    if (!md->n_limits && FMU_N_INPUTS) return status;
    if (model_hooks.state_outputs && FMU_N_INPUTS) { /* the bounded outputs without the others */
        fmu_update_state_outputs(m);
    } else {
        status = fmu_worst(status, fmu_update_outputs(m, "fmi2DoStep"));
        if (status > fmi2Warning) return status;
    }
    return fmu_worst(status, fmu_check_limits(m, "fmi2DoStep"));
}
