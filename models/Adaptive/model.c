/*
 * Three-state adaptive damper controller (sections 5.3.3, 9.2.3). The
 * setting follows |z1 - z2| against speed-dependent limits; a rise is taken
 * at once and held for `hold`, a fall waits for the hold to expire. The
 * decision is a function of the memory (setting, hold end), the input and
 * the time: outputs show it for the deflection just set, the step commits it.
 *
 * Model Exchange events: |z1 - z2| crossing the soft or the hard limit is a
 * state event (two event indicators); the end of a hold, when a fall may be
 * due, is a time event; with retrigger, the hold restarted while the target
 * stays at the setting is a step event (the trial update after each
 * integrator step moves the hold's end).
 */
#include <math.h>
#include "variables.h"

/* Linear interpolation in the three-speed table, constant outside it. */
static double at_speed(const double *r, double low, double mid, double high) {
    double v = r[R_V];
    if (v <= r[R_V_low]) return low;
    if (v >= r[R_V_high]) return high;
    if (v <= r[R_V_mid]) return low + (mid - low) * (v - r[R_V_low]) / (r[R_V_mid] - r[R_V_low]);
    return mid + (high - mid) * (v - r[R_V_mid]) / (r[R_V_high] - r[R_V_mid]);
}

static void decide(const FmuInstance *m, double t, const double *from, double *to) {
    const double *r = m->r;
    double d = fabs(r[R_suspension_deflection]);
    double target = d > r[R_hard_limit] ? DamperSetting_hard : d > r[R_soft_limit] ? DamperSetting_intermediate
                                                                                  : DamperSetting_soft;
    to[D_level] = from[D_level];
    to[D_hold_until] = from[D_hold_until];
    if (target > to[D_level] || (m->b[B_retrigger] && target == to[D_level] && target > DamperSetting_soft)) {
        to[D_level] = target;
        to[D_hold_until] = t + r[R_hold];
    } else if (target < to[D_level] && t >= to[D_hold_until] - 1e-9) {
        to[D_level] = target;
    }
}

static double coefficient(const double *r, double level) {
    return level == DamperSetting_hard ? r[R_C_hard] : level == DamperSetting_intermediate ? r[R_C_intermediate]
                                                                                          : r[R_C_soft];
}

/* The setting a memory level stands for. The level comes from the FMU state, which an
   importer may restore from bytes it damaged: compared, never cast, so any double gives a setting. */
static int setting_of(double level) {
    return level >= DamperSetting_hard ? DamperSetting_hard
           : level >= DamperSetting_intermediate ? DamperSetting_intermediate : DamperSetting_soft;
}

static fmi2Status start(FmuInstance *m) {
    double *r = m->r;
    if (!(r[R_V_low] < r[R_V_mid] && r[R_V_mid] < r[R_V_high])) {
        fmu_log(m, fmi2Error, "logStatusError", "the limit table needs V_low < V_mid < V_high; got %g, %g, %g",
                r[R_V_low], r[R_V_mid], r[R_V_high]);
        return fmi2Error;
    }
    r[R_soft_limit] = at_speed(r, r[R_soft_limit_low], r[R_soft_limit_mid], r[R_soft_limit_high]);
    r[R_hard_limit] = at_speed(r, r[R_hard_limit_low], r[R_hard_limit_mid], r[R_hard_limit_high]);
    m->discrete[D_level] = DamperSetting_soft;
    m->discrete[D_hold_until] = -HUGE_VAL;
    return fmi2OK;
}

static fmi2Status before_substep(FmuInstance *m, double t, double *x) {
    decide(m, t, FMU_MEMORY(x), FMU_MEMORY(x));
    return fmi2OK;
}

static double next_event_time(const FmuInstance *m) {
    return m->discrete[D_level] > DamperSetting_soft ? m->discrete[D_hold_until] : HUGE_VAL;
}

static void event_indicators(FmuInstance *m, double t, const double *x, double *z) {
    double d = fabs(m->r[R_suspension_deflection]);
    (void)t;
    (void)x;
    z[Z_soft_limit_crossed] = d - m->r[R_soft_limit];
    z[Z_hard_limit_crossed] = d - m->r[R_hard_limit];
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double memory[FMU_N_DISCRETE];
    (void)x;
    decide(m, t, m->discrete, memory);
    m->r[R_damping_demand] = coefficient(m->r, memory[D_level]);
    m->i[I_setting] = setting_of(memory[D_level]);
    return fmi2OK;
}

static const FmuHooks model_hooks = {
    .start = start,
    .outputs = outputs,
    .before_substep = before_substep,
    .next_event_time = next_event_time,
    .event_indicators = event_indicators,
};
