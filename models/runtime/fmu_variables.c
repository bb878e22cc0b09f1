/*
 * Part of the runtime (fmu_runtime.c): the model's variables in an instance.
 * Lookup by value reference and type, start values, who may set what, the
 * declared bounds, and the copy of one value in or out of an instance.
 */

/* A double is Inf or NaN when its exponent field is all ones, and only then does adding one
   to that field carry into the sign bit: the OR of these carries over many values has bit 63
   set when any is not finite. A few integer operations, no branch. */
static FMU_INLINE uint64_t fmu_nonfinite_carry(double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    return (bits & 0x7ff0000000000000u) + 0x0010000000000000u;
}

static FMU_OUT_OF_LINE void fmu_refuse_reference(FmuInstance *m, fmi2ValueReference vr, const char *call) {
    fmu_fail(m, "%s: value reference %u is not a variable of this type", call, (unsigned)vr);
}

/* What the value calls check of vr, when it is a variable of that type (the packed table has
   the type's bit only then); else NULL, with the failure. A few loads per value. */
static FMU_INLINE const FmuAccess *fmu_access(FmuInstance *m, fmi2ValueReference vr, FmuType type, const char *call) {
    const FmuModel *md = fmu_the_model();
    if (vr < md->n_vr && (md->access[vr].flags & FMU_ACCESS_TYPE(type))) return &md->access[vr];
    fmu_refuse_reference(m, vr, call);
    return NULL;
}

/* The variable of a value reference fmu_access accepted. */
static const FmuVariable *fmu_variable_of(fmi2ValueReference vr) {
    return &fmu_the_model()->variables[fmu_the_model()->vr_index[vr]];
}

static void fmu_apply_start_values(FmuInstance *m) {
    const FmuModel *md = fmu_the_model();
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
   initialisation only when it is an input or a tunable parameter; in Model
   Exchange's Continuous-Time Mode only a continuous input (anything else
   changes at an event, in Event Mode). */
static FMU_INLINE int fmu_settable(FmuInstance *m, const FmuVariable *v, const char *call) {
    int initialised = (m->state & FMU_RUNNING) != 0;
    if (m->state == FMU_CONTINUOUS_TIME_MODE && !(v->causality == FMU_INPUT && v->variability == FMU_CONTINUOUS)) {
        fmu_fail(m, "%s: variable '%s' can be set in Event Mode, not in Continuous-Time Mode", call, v->name);
        return 0;
    }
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
    if (!(m->state & FMU_RUNNING) || v->causality != FMU_PARAMETER) return 1;
    if (!isfinite(value) || (v->has_min && value < v->min) || (v->has_max && value > v->max) ||
        (v->slot == fmu_the_model()->integrator_step_slot && v->type == FMU_REAL && !(value > 0.0))) {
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
    const FmuModel *md = fmu_the_model();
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
/* Values in and out, written once for the four basic types: the       */
/* caller's array holds fmi2Real, fmi2Integer, fmi2Boolean or          */
/* fmi2String, as the variable's type says.                            */

/* values[k] = the value of the variable of that type in slot. */
static FMU_INLINE void fmu_copy_out(const FmuInstance *m, FmuType type, int slot, void *values, size_t k) {
    switch (type) {
    case FMU_REAL: ((fmi2Real *)values)[k] = m->r[slot]; break;
    case FMU_INTEGER: ((fmi2Integer *)values)[k] = m->i[slot]; break;
    case FMU_BOOLEAN: ((fmi2Boolean *)values)[k] = m->b[slot] ? fmi2True : fmi2False; break;
    case FMU_STRING: /* NULL only after an allocation failed */
        ((fmi2String *)values)[k] = m->s[slot] ? m->s[slot] : "";
        break;
    }
}

/* Whether values[k] is what the variable holds, bit for bit (a String by
   its text), so setting it changes nothing. */
static FMU_INLINE int fmu_same_value(const FmuInstance *m, const FmuVariable *v, const void *values, size_t k) {
    switch (v->type) {
    case FMU_REAL: return memcmp(&m->r[v->slot], &((const fmi2Real *)values)[k], sizeof(fmi2Real)) == 0;
    case FMU_INTEGER: return m->i[v->slot] == ((const fmi2Integer *)values)[k];
    case FMU_BOOLEAN: return m->b[v->slot] == (((const fmi2Boolean *)values)[k] != fmi2False);
    case FMU_STRING: {
        const char *text = ((const fmi2String *)values)[k];
        return m->s[v->slot] && strcmp(m->s[v->slot], text ? text : "") == 0;
    }
    }
    return 0;
}

/* The variable's value = values[k], after the checks its type needs; 0 when
   refused (the instance has then failed, with a log line). */
static FMU_INLINE int fmu_copy_in(FmuInstance *m, const FmuVariable *v, const void *values, size_t k,
                                   const char *call) {
    switch (v->type) {
    case FMU_REAL: {
        fmi2Real value = ((const fmi2Real *)values)[k];
        if (v->causality == FMU_INPUT && !isfinite(value)) {
            fmu_fail(m, "%s: input '%s' = %g is not a finite number", call, v->name, value);
            return 0;
        }
        if (v->causality == FMU_PARAMETER && !fmu_tunable_ok(m, v, value, call)) return 0;
        m->r[v->slot] = value;
        return 1;
    }
    case FMU_INTEGER: {
        fmi2Integer value = ((const fmi2Integer *)values)[k];
        if (v->causality == FMU_PARAMETER && !fmu_tunable_ok(m, v, value, call)) return 0;
        m->i[v->slot] = value;
        return 1;
    }
    case FMU_BOOLEAN:
        m->b[v->slot] = ((const fmi2Boolean *)values)[k] != fmi2False;
        return 1;
    case FMU_STRING: {
        const char *text = ((const fmi2String *)values)[k];
        char *copy = fmu_strdup(m, text ? text : "");
        if (!copy) {
            fmu_fail(m, "%s: out of memory", call);
            return 0;
        }
        fmu_free(m, m->s[v->slot]);
        m->s[v->slot] = copy;
        return 1;
    }
    }
    return 0;
}
