/*
 * Active quarter car, thesis eqs (4.1)-(4.2), with an optional parallel
 * spring and damper:
 *   Mw z1'' = Kt (x0 - z1) + Ct (x0' - z1') - Fs
 *   Mb z2'' = Fs,   Fs = Ks (z1 - z2) + Cs (z1' - z2') + Fa
 * The actuator force Fa is the demand u (T_actuator = 0) or follows it through
 * a first-order lag T_actuator Fa' = u - Fa. States (z1, z2, z1', z2', Fa).
 */
#include "variables.h"
#include "quarter_car.h"

static double actuator_force(const FmuInstance *m, double t, const double *x) {
    return m->r[R_T_actuator] > 0.0 ? x[X_actuator] : fmu_input(m, R_force_demand, t);
}

static double suspension_force(const FmuInstance *m, double t, const double *x) {
    const double *r = m->r;
    return r[R_Ks] * (x[X_z1] - x[X_z2]) + r[R_Cs] * (x[X_z1_dot] - x[X_z2_dot]) + actuator_force(m, t, x);
}

static void derivatives(FmuInstance *m, double t, const double *x, double *dx) {
    double lag = m->r[R_T_actuator];
    quarter_car_motion(m, x, quarter_car_tyre_force(m, t, x), suspension_force(m, t, x), dx);
    dx[X_actuator] = lag > 0.0 ? (fmu_input(m, R_force_demand, t) - x[X_actuator]) / lag : 0.0;
}

/* Without a lag the actuator state never moves. */
static int states_rest(const FmuInstance *m) { return !(m->r[R_T_actuator] > 0.0); }

static fmi2Status start(FmuInstance *m) {
    quarter_car_start_on_road(m);
    m->x[X_actuator] = m->r[R_force_demand];
    return fmi2OK;
}

/* The bounded x2 - x0: from the states and the road input as set at the communication point. */
static double body_road_displacement(const FmuInstance *m, const double *x) { return x[X_z2] - m->r[R_road_height]; }

/* The outputs of the states alone and the bounded body_road_displacement. */
static void state_outputs(FmuInstance *m, double t, const double *x) {
    (void)t;
    quarter_car_kinematics(m, x);
    m->r[R_body_road_displacement] = body_road_displacement(m, x);
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double dx[FMU_N_STATES];
    double tyre = quarter_car_tyre_force(m, t, x);
    quarter_car_motion(m, x, tyre, suspension_force(m, t, x), dx);
    quarter_car_outputs(m, x, dx, tyre); /* with the kinematics */
    m->r[R_body_road_displacement] = body_road_displacement(m, x);
    m->r[R_actuator_force] = actuator_force(m, t, x);
    return fmi2OK;
}

static const FmuHooks model_hooks = {
    .start = start,
    .derivatives = derivatives,
    .outputs = outputs,
    .state_outputs = state_outputs,
    .states_rest = states_rest,
};
