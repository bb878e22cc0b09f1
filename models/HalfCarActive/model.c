/*
 * Active half vehicle, thesis eqs (7.7)-(7.10) (models/common/half_car.h)
 * with the actuator forces of eqs (7.15)-(7.17), optionally in parallel with
 * a passive spring and damper:
 *   Ff = Ksf (z1 - z2) + Csf (z1' - z2') + Faf,   Fr = Ksr (z3 - z4) + Csr (z3' - z4') + Far
 * Each actuator force is its demand (T_actuator = 0) or follows it through
 * the lag T_actuator Fa' = u - Fa. States (z1..z4, z1'..z4', the Pade delay
 * states, Faf, Far).
 */
#include "variables.h"
#include "half_car.h"

static double front_actuator(const FmuInstance *m, double t, const double *x) {
    return m->r[R_T_actuator] > 0.0 ? x[X_front_actuator] : fmu_input(m, R_front_force_demand, t);
}

static double rear_actuator(const FmuInstance *m, double t, const double *x) {
    return m->r[R_T_actuator] > 0.0 ? x[X_rear_actuator] : fmu_input(m, R_rear_force_demand, t);
}

static double front_force(const FmuInstance *m, double t, const double *x) {
    return m->r[R_Ksf] * half_car_front_deflection(x) + m->r[R_Csf] * half_car_front_deflection_rate(x) +
           front_actuator(m, t, x);
}

static double rear_force(const FmuInstance *m, double t, const double *x) {
    return m->r[R_Ksr] * half_car_rear_deflection(x) + m->r[R_Csr] * half_car_rear_deflection_rate(x) +
           rear_actuator(m, t, x);
}

static void derivatives(FmuInstance *m, double t, const double *x, double *dx) {
    double lag = m->r[R_T_actuator];
    HalfCarRoad road;
    half_car_road(m, t, x, &road, dx);
    half_car_motion(m, x, &road, front_force(m, t, x), rear_force(m, t, x), dx);
    dx[X_front_actuator] = lag > 0.0 ? (fmu_input(m, R_front_force_demand, t) - x[X_front_actuator]) / lag : 0.0;
    dx[X_rear_actuator] = lag > 0.0 ? (fmu_input(m, R_rear_force_demand, t) - x[X_rear_actuator]) / lag : 0.0;
}

/* On the road's delayed track the delay states never move, nor without a lag the actuator states. */
static int states_rest(const FmuInstance *m) {
    return m->i[I_rear_input] != RearInput_pade && !(m->r[R_T_actuator] > 0.0);
}

static fmi2Status start(FmuInstance *m) {
    half_car_start_on_road(m);
    m->x[X_front_actuator] = m->r[R_front_force_demand];
    m->x[X_rear_actuator] = m->r[R_rear_force_demand];
    return fmi2OK;
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double dx[FMU_N_STATES];
    HalfCarRoad road;
    half_car_road(m, t, x, &road, dx);
    half_car_motion(m, x, &road, front_force(m, t, x), rear_force(m, t, x), dx);
    half_car_outputs(m, x, dx, &road);
    m->r[R_front_actuator_force] = front_actuator(m, t, x);
    m->r[R_rear_actuator_force] = rear_actuator(m, t, x);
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
    .states_rest = states_rest,
};
