#define DIRECT_PREFIX car_
#include "direct.h"

void *car_new(double T_valve, double T_threshold) {
    FmuInstance *m = direct_new();
    m->r[R_T_valve] = T_valve;
    m->r[R_T_threshold] = T_threshold;
    return m;
}

int car_start(void *p) { return direct_start(p); }

/* The road input with its derivatives, as the master sets them. */
void car_road(void *p, double height, double velocity, double d_height, double d_velocity) {
    FmuInstance *m = p;
    m->r[R_road_height] = height;
    m->r[R_road_velocity] = velocity;
    m->input_derivatives[R_road_height * FMU_MAX_INPUT_DERIVATIVE_ORDER] = d_height;
    m->input_derivatives[R_road_velocity * FMU_MAX_INPUT_DERIVATIVE_ORDER] = d_velocity;
    m->outputs_stale = 1;
}

void car_measure(void *p, double *wheel_velocity, double *body_velocity) {
    FmuInstance *m = p;
    fmu_before_get(m, "direct");
    *wheel_velocity = m->r[R_wheel_velocity];
    *body_velocity = m->r[R_body_velocity];
}

void car_demand(void *p, double demand) {
    FmuInstance *m = p;
    m->r[R_damping_demand] = demand;
    m->outputs_stale = 1;
}

void car_record(void *p, double *row) {
    FmuInstance *m = p;
    fmu_before_get(m, "direct");
    row[0] = m->r[R_body_acceleration];
    row[1] = m->r[R_tyre_load];
    row[2] = m->r[R_suspension_deflection];
}

int car_step(void *p, double t, double h) { return fmu_do_step(p, t, h) > fmi2Warning; }
