/*
 * Controllable-damper quarter car, thesis eqs (5.1)-(5.2) and (6.1)-(6.3):
 *   Mw z1'' = Kt (x0 - z1) + Ct (x0' - z1') - Ks (z1 - z2) - c (z1' - z2')
 *   Mb z2'' = Ks (z1 - z2) + c (z1' - z2')
 * The valve: a demanded coefficient is accepted once it has persisted for
 * T_threshold (a demand that changes sooner is ignored), clamped to
 * [C_min, C_max], and the actual coefficient c follows it through the lag
 * T_valve c' = C_accepted - c (c = C_accepted when T_valve = 0).
 * States (z1, z2, z1', z2', c); the valve's memory is discrete state. The
 * valve logic is models/common/valve.h, shared with the half car.
 *
 * Model Exchange events: a new demand is seen at a step event (the trial
 * update after each integrator step finds it differs from the pending one);
 * its acceptance T_threshold later is a time event (next_event_time); with
 * T_valve = 0 the coefficient state jumps to the accepted demand there.
 */
#include "variables.h"
#include "quarter_car.h"
#include "valve.h"

/* The valve's three discrete states in valve.h's order (a negative array size otherwise). */
typedef char valve_memory_in_order[(D_pending == D_accepted + VALVE_PENDING &&
                                    D_pending_since == D_accepted + VALVE_PENDING_SINCE) ? 1 : -1];

/* The valve's memory (discrete states accepted, pending, pending_since) after seeing the demand at t. */
static void valve_memory_update(const FmuInstance *m, double t, const double *from, double *to) {
    ValveSettings v = valve_settings(m);
    valve_update(&v, m->r[R_damping_demand], t, from, to);
}

/* The actual coefficient: the lagged state, or the accepted demand itself without a lag. */
static double coefficient(const FmuInstance *m, const double *x, const double *valve) {
    ValveSettings v = valve_settings(m);
    return valve_coefficient(&v, x[X_coefficient], valve + D_accepted);
}

static double suspension_force(const FmuInstance *m, const double *x, double c) {
    return m->r[R_Ks] * (x[X_z1] - x[X_z2]) + c * (x[X_z1_dot] - x[X_z2_dot]);
}

static void derivatives(FmuInstance *m, double t, const double *x, double *dx) {
    ValveSettings v = valve_settings(m);
    double c = coefficient(m, x, FMU_MEMORY(x));
    quarter_car_motion(m, x, quarter_car_tyre_force(m, t, x), suspension_force(m, x, c), dx);
    dx[X_coefficient] = valve_rate(&v, x[X_coefficient], FMU_MEMORY(x) + D_accepted);
}

static fmi2Status start(FmuInstance *m) {
    ValveSettings v = valve_settings(m);
    quarter_car_start_on_road(m);
    /* The demand at the start is in force from the start. */
    m->x[X_coefficient] = valve_start(&v, m->r[R_damping_demand], m->time, m->discrete + D_accepted);
    return fmi2OK;
}

static fmi2Status before_substep(FmuInstance *m, double t, double *x) {
    double *valve = FMU_MEMORY(x);
    valve_memory_update(m, t, valve, valve);
    if (m->r[R_T_valve] <= 0.0) x[X_coefficient] = valve[D_accepted];
    return fmi2OK;
}

static double next_event_time(const FmuInstance *m) {
    ValveSettings v = valve_settings(m);
    return valve_next_acceptance(&v, m->discrete + D_accepted);
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double dx[FMU_N_STATES], valve[FMU_N_DISCRETE];
    double tyre = quarter_car_tyre_force(m, t, x);
    double c;
    valve_memory_update(m, t, m->discrete, valve);
    c = coefficient(m, x, valve);
    quarter_car_motion(m, x, tyre, suspension_force(m, x, c), dx);
    quarter_car_outputs(m, x, dx, tyre);
    m->r[R_damping_coefficient] = c;
    m->r[R_damper_force] = c * (x[X_z1_dot] - x[X_z2_dot]);
    m->r[R_accepted_demand] = valve[D_accepted];
    return fmi2OK;
}

/* The outputs of the states alone (the suspension deflection carries the limit). */
static void state_outputs(FmuInstance *m, double t, const double *x) {
    (void)t;
    quarter_car_kinematics(m, x);
}

static const FmuHooks model_hooks = {
    .start = start,
    .derivatives = derivatives,
    .outputs = outputs,
    .state_outputs = state_outputs,
    .before_substep = before_substep,
    .next_event_time = next_event_time,
};
