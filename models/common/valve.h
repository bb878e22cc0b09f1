/*
 * The controllable damper's valve of thesis chapter 6 (eqs 6.1-6.3; per axle
 * in eqs 7.19-7.21), shared by the quarter and half cars: a demanded
 * coefficient is accepted once it has persisted for T_threshold (a demand
 * that changes sooner is ignored), clamped to [C_min, C_max]; the actual
 * coefficient c follows the accepted one through the lag T_valve
 * c' = C_accepted - c (c = C_accepted when T_valve = 0).
 *
 * The valve's memory is three consecutive discrete states: accepted,
 * pending, pending_since (VALVE_ACCEPTED.. offsets below), so a model
 * declares them in that order under any names.
 */
#ifndef VALVE_H
#define VALVE_H

#include <math.h>

#if defined(__GNUC__)
#define VALVE_API static __attribute__((unused))
#else
#define VALVE_API static
#endif

enum { VALVE_ACCEPTED = 0, VALVE_PENDING = 1, VALVE_PENDING_SINCE = 2, VALVE_MEMORY = 3 };

typedef struct {
    double C_min, C_max, T_threshold, T_valve;
} ValveSettings;

/* The settings from the model's parameters, which every valved model declares
   under these names (C_min, C_max, T_threshold, T_valve; include after variables.h). */
VALVE_API ValveSettings valve_settings(const FmuInstance *m) {
    ValveSettings v;
    v.C_min = m->r[R_C_min];
    v.C_max = m->r[R_C_max];
    v.T_threshold = m->r[R_T_threshold];
    v.T_valve = m->r[R_T_valve];
    return v;
}

VALVE_API double valve_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* The valve's memory after seeing `demand` at time t: `from` -> `to` (may be
   the same array). A demand is accepted once it has been pending for
   T_threshold. Outputs use it on a copy, so what they show at a communication
   point reflects the demand just set; only the step commits it. */
VALVE_API void valve_update(const ValveSettings *v, double demand, double t, const double *from, double *to) {
    double clamped = valve_clamp(demand, v->C_min, v->C_max);
    to[VALVE_ACCEPTED] = from[VALVE_ACCEPTED];
    to[VALVE_PENDING] = from[VALVE_PENDING];
    to[VALVE_PENDING_SINCE] = from[VALVE_PENDING_SINCE];
    if (clamped != to[VALVE_PENDING]) {
        to[VALVE_PENDING] = clamped;
        to[VALVE_PENDING_SINCE] = t;
    }
    if (t - to[VALVE_PENDING_SINCE] >= v->T_threshold - 1e-9) to[VALVE_ACCEPTED] = to[VALVE_PENDING];
}

/* The demand at the start is in force from the start; returns the initial coefficient. */
VALVE_API double valve_start(const ValveSettings *v, double demand, double t, double *memory) {
    memory[VALVE_PENDING] = memory[VALVE_ACCEPTED] = valve_clamp(demand, v->C_min, v->C_max);
    memory[VALVE_PENDING_SINCE] = t - v->T_threshold;
    return memory[VALVE_ACCEPTED];
}

/* The actual coefficient: the lagged state, or the accepted demand itself without a lag. */
VALVE_API double valve_coefficient(const ValveSettings *v, double lagged, const double *memory) {
    return v->T_valve > 0.0 ? lagged : memory[VALVE_ACCEPTED];
}

/* When the pending demand will be accepted (a Model Exchange time event), or
   HUGE_VAL when none is pending. */
VALVE_API double valve_next_acceptance(const ValveSettings *v, const double *memory) {
    if (memory[VALVE_PENDING] == memory[VALVE_ACCEPTED]) return HUGE_VAL;
    return memory[VALVE_PENDING_SINCE] + v->T_threshold;
}

/* d c / dt of the lagged coefficient (0 without a lag). */
VALVE_API double valve_rate(const ValveSettings *v, double lagged, const double *memory) {
    return v->T_valve > 0.0 ? (memory[VALVE_ACCEPTED] - lagged) / v->T_valve : 0.0;
}

#endif
