/*
 * What every quarter-car model shares: the tyre force and the outputs that
 * follow from the states z1, z2, z1', z2'. Included by a model's model.c
 * after its variables.h, whose generated names (R_*, X_*) it uses; each
 * quarter-car table declares these variables under the same names.
 */
#ifndef QUARTER_CAR_H
#define QUARTER_CAR_H

/* Dynamic tyre load Kt (x0 - z1) + Ct (x0' - z1'), with the road input
   extrapolated to time t inside a step. */
static double quarter_car_tyre_force(const FmuInstance *m, double t, const double *x) {
    const double *r = m->r;
    return r[R_Kt] * (fmu_input(m, R_road_height, t) - x[X_z1]) +
           r[R_Ct] * (fmu_input(m, R_road_velocity, t) - x[X_z1_dot]);
}

/* z1'' and z2'' from the tyre force and the suspension force (wheel on body, positive up on the body). */
static void quarter_car_motion(const FmuInstance *m, const double *x, double tyre, double suspension, double *dx) {
    dx[X_z1] = x[X_z1_dot];
    dx[X_z2] = x[X_z2_dot];
    dx[X_z1_dot] = (tyre - suspension) / m->r[R_Mw];
    dx[X_z2_dot] = suspension / m->r[R_Mb];
}

/* The outputs every quarter car has that follow from the states alone (what
   a model's state_outputs hook writes). */
static void quarter_car_kinematics(FmuInstance *m, const double *x) {
    double *r = m->r;
    r[R_wheel_displacement] = x[X_z1];
    r[R_body_displacement] = x[X_z2];
    r[R_wheel_velocity] = x[X_z1_dot];
    r[R_body_velocity] = x[X_z2_dot];
    r[R_suspension_deflection] = x[X_z1] - x[X_z2];
    r[R_suspension_velocity] = x[X_z1_dot] - x[X_z2_dot];
}

/* The kinematic outputs every quarter car has. */
static void quarter_car_outputs(FmuInstance *m, const double *x, const double *dx, double tyre) {
    double *r = m->r;
    quarter_car_kinematics(m, x);
    r[R_wheel_acceleration] = dx[X_z1_dot];
    r[R_body_acceleration] = dx[X_z2_dot];
    r[R_tyre_load] = tyre;
}

/* Start in equilibrium on the road as it is at the start time, so a rough
   road does not begin with a step of its height. */
static void quarter_car_start_on_road(FmuInstance *m) {
    m->x[X_z1] = m->x[X_z2] = m->r[R_road_height];
    m->x[X_z1_dot] = m->x[X_z2_dot] = m->r[R_road_velocity];
}

#endif
