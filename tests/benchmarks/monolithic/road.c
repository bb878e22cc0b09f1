#define DIRECT_PREFIX road_
#include "direct.h"

void *road_new(double V, int seed, double length) {
    FmuInstance *m = direct_new();
    m->r[R_V] = V;
    m->r[R_length] = length;
    m->i[I_seed] = seed;
    return m;
}

int road_start(void *p) { return direct_start(p); }

void road_outputs(void *p, double *height, double *velocity, double *d_height, double *d_velocity) {
    FmuInstance *m = p;
    fmu_before_get(m, "direct");
    *height = m->r[R_front_height];
    *velocity = m->r[R_front_velocity];
    if (d_height) *d_height = *fmu_output_derivative(m, R_front_height, 1);
    if (d_velocity) *d_velocity = *fmu_output_derivative(m, R_front_velocity, 1);
}

int road_step(void *p, double t, double h) { return fmu_do_step(p, t, h) > fmi2Warning; }
