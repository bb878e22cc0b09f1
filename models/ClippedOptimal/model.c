/*
 * Clipped optimal control of a continuously variable damper (eqs 4.29,
 * 5.12, 6.1): the force demand is kept only when dissipative and converted
 * to the coefficient the valve must set.
 * Model Exchange: memoryless; the clipping switch u v > 0 is the event
 * indicator (u v), so an importer locates each switch as a state event.
 */
#include "variables.h"

/* The suspension velocity z1' - z2' and the force demand u. */
static double suspension_velocity(const double *r) { return r[R_wheel_velocity] - r[R_body_velocity]; }

static double force_demand(const double *r) {
    return -(r[R_K_deflection] * r[R_suspension_deflection] + r[R_K_wheel_velocity] * r[R_wheel_velocity] +
             r[R_K_body_velocity] * r[R_body_velocity]);
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double *r = m->r;
    double v = suspension_velocity(r), u = force_demand(r);
    (void)t;
    (void)x;
    r[R_demanded_force] = u;
    r[R_damping_demand] = u * v > 0.0 ? u / v : r[R_C_off];
    return fmi2OK;
}

static void event_indicators(FmuInstance *m, double t, const double *x, double *z) {
    (void)t;
    (void)x;
    z[Z_dissipative] = force_demand(m->r) * suspension_velocity(m->r);
}

static const FmuHooks model_hooks = {
    .outputs = outputs,
    .event_indicators = event_indicators,
};
