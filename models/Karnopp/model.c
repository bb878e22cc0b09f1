/* Karnopp's switching law (eq 5.13): hard when the damper force would act
   against the body's absolute velocity, soft otherwise.
   Model Exchange: a memoryless switch; its switching function
   z2' (z2' - z1') is the event indicator, so an importer locates each switch
   as a state event. */
#include "variables.h"

static double switching(const double *r) {
    double body = r[R_body_velocity];
    return body * (body - r[R_wheel_velocity]);
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double *r = m->r;
    (void)t;
    (void)x;
    r[R_damping_demand] = switching(r) > 0.0 ? r[R_C_hard] : r[R_C_soft];
    return fmi2OK;
}

static void event_indicators(FmuInstance *m, double t, const double *x, double *z) {
    (void)t;
    (void)x;
    z[Z_switching] = switching(m->r);
}

static const FmuHooks model_hooks = {
    .outputs = outputs,
    .event_indicators = event_indicators,
};
