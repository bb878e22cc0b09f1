#define DIRECT_PREFIX ctrl_
#include "direct.h"

void *ctrl_new(void) {
    return direct_new();
}

int ctrl_start(void *p) { return direct_start(p); }

double ctrl_demand(void *p, double wheel_velocity, double body_velocity) {
    FmuInstance *m = p;
    m->r[R_wheel_velocity] = wheel_velocity;
    m->r[R_body_velocity] = body_velocity;
    m->outputs_stale = 1;
    fmu_before_get(m, "direct");
    return m->r[R_damping_demand];
}

int ctrl_step(void *p, double t, double h) { return fmu_do_step(p, t, h) > fmi2Warning; }
