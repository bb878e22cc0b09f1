/*
 * Controllable-damper half vehicle, thesis eqs (7.7)-(7.10)
 * (models/common/half_car.h) with eqs (7.18)-(7.22):
 *   Ff = Ksf (z1 - z2) + caf (z1' - z2'),   Fr = Ksr (z3 - z4) + car (z3' - z4')
 * Each axle has the quarter car's valve (models/common/valve.h): its demand
 * is accepted after T_threshold, clamped to [C_min, C_max], and the actual
 * coefficient follows it through the lag T_valve (eq 7.19). States (z1..z4,
 * z1'..z4', the Pade delay states, caf, car); the valves' memories are
 * discrete state.
 *
 * Model Exchange events, per valve as in QuarterCarSemiActive: a new demand
 * is a step event, its acceptance T_threshold later a time event (the
 * earlier of the two valves'); with T_valve = 0 the coefficient states jump
 * to the accepted demands there.
 */
#include <math.h>
#include "variables.h"
#include "half_car.h"
#include "valve.h"

/* Each valve's three discrete states in valve.h's order (a negative array size otherwise). */
typedef char valve_memories_in_order[(D_front_pending == D_front_accepted + VALVE_PENDING &&
                                      D_front_pending_since == D_front_accepted + VALVE_PENDING_SINCE &&
                                      D_rear_pending == D_rear_accepted + VALVE_PENDING &&
                                      D_rear_pending_since == D_rear_accepted + VALVE_PENDING_SINCE) ? 1 : -1];

/* Both valves' memories after seeing the demands at time t: `from` -> `to` (may be the same array). */
static void valves_update(const FmuInstance *m, double t, const double *from, double *to) {
    ValveSettings v = valve_settings(m);
    valve_update(&v, m->r[R_front_damping_demand], t, from + D_front_accepted, to + D_front_accepted);
    valve_update(&v, m->r[R_rear_damping_demand], t, from + D_rear_accepted, to + D_rear_accepted);
}

static double front_coefficient(const FmuInstance *m, const double *x, const double *valves) {
    ValveSettings v = valve_settings(m);
    return valve_coefficient(&v, x[X_front_coefficient], valves + D_front_accepted);
}

static double rear_coefficient(const FmuInstance *m, const double *x, const double *valves) {
    ValveSettings v = valve_settings(m);
    return valve_coefficient(&v, x[X_rear_coefficient], valves + D_rear_accepted);
}

static void motion(FmuInstance *m, double t, const double *x, const double *valves, HalfCarRoad *road, double *dx) {
    double front = m->r[R_Ksf] * half_car_front_deflection(x) + front_coefficient(m, x, valves) * half_car_front_deflection_rate(x);
    double rear = m->r[R_Ksr] * half_car_rear_deflection(x) + rear_coefficient(m, x, valves) * half_car_rear_deflection_rate(x);
    half_car_road(m, t, x, road, dx);
    half_car_motion(m, x, road, front, rear, dx);
}

static void derivatives(FmuInstance *m, double t, const double *x, double *dx) {
    ValveSettings v = valve_settings(m);
    HalfCarRoad road;
    const double *valves = FMU_MEMORY(x);
    motion(m, t, x, valves, &road, dx);
    dx[X_front_coefficient] = valve_rate(&v, x[X_front_coefficient], valves + D_front_accepted);
    dx[X_rear_coefficient] = valve_rate(&v, x[X_rear_coefficient], valves + D_rear_accepted);
}

static fmi2Status start(FmuInstance *m) {
    ValveSettings v = valve_settings(m);
    half_car_start_on_road(m);
    /* The demands at the start are in force from the start. */
    m->x[X_front_coefficient] = valve_start(&v, m->r[R_front_damping_demand], m->time, m->discrete + D_front_accepted);
    m->x[X_rear_coefficient] = valve_start(&v, m->r[R_rear_damping_demand], m->time, m->discrete + D_rear_accepted);
    return fmi2OK;
}

static fmi2Status before_substep(FmuInstance *m, double t, double *x) {
    double *valves = FMU_MEMORY(x);
    valves_update(m, t, valves, valves);
    if (m->r[R_T_valve] <= 0.0) {
        x[X_front_coefficient] = valves[D_front_accepted];
        x[X_rear_coefficient] = valves[D_rear_accepted];
    }
    return fmi2OK;
}

static double next_event_time(const FmuInstance *m) {
    ValveSettings v = valve_settings(m);
    return fmin(valve_next_acceptance(&v, m->discrete + D_front_accepted),
                valve_next_acceptance(&v, m->discrete + D_rear_accepted));
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double dx[FMU_N_STATES], valves[FMU_N_DISCRETE];
    double *r = m->r;
    double cf, cr;
    HalfCarRoad road;
    valves_update(m, t, m->discrete, valves);
    motion(m, t, x, valves, &road, dx);
    half_car_outputs(m, x, dx, &road);
    cf = front_coefficient(m, x, valves);
    cr = rear_coefficient(m, x, valves);
    r[R_front_damping_coefficient] = cf;
    r[R_rear_damping_coefficient] = cr;
    r[R_front_damper_force] = cf * half_car_front_deflection_rate(x);
    r[R_rear_damper_force] = cr * half_car_rear_deflection_rate(x);
    r[R_front_accepted_demand] = valves[D_front_accepted];
    r[R_rear_accepted_demand] = valves[D_rear_accepted];
    return fmi2OK;
}

/* The outputs of the states alone (the suspension deflections carry the limits). */
static void state_outputs(FmuInstance *m, double t, const double *x) {
    (void)t;
    half_car_kinematics(m, x);
}

static const FmuHooks model_hooks = {
    .prepare = half_car_prepare,
    .release = half_car_release,
    .start = start,
    .derivatives = derivatives,
    .outputs = outputs,
    .state_outputs = state_outputs,
    .before_substep = before_substep,
    .next_event_time = next_event_time,
};
