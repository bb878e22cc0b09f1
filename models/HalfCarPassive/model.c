/*
 * Passive half vehicle, thesis eqs (7.7)-(7.14) (models/common/half_car.h)
 * with the suspension forces of eqs (7.11)-(7.12):
 *   Ff = Ksf (z1 - z2) + Csf (z1' - z2'),   Fr = Ksr (z3 - z4) + Csr (z3' - z4')
 * States (z1..z4, z1'..z4', the Pade delay states).
 */
#include "variables.h"
#include "half_car.h"

static double front_force(const FmuInstance *m, const double *x) {
    return m->r[R_Ksf] * half_car_front_deflection(x) + m->r[R_Csf] * half_car_front_deflection_rate(x);
}

static double rear_force(const FmuInstance *m, const double *x) {
    return m->r[R_Ksr] * half_car_rear_deflection(x) + m->r[R_Csr] * half_car_rear_deflection_rate(x);
}

static void derivatives(FmuInstance *m, double t, const double *x, double *dx) {
    HalfCarRoad road;
    half_car_road(m, t, x, &road, dx);
    half_car_motion(m, x, &road, front_force(m, x), rear_force(m, x), dx);
}

static fmi2Status start(FmuInstance *m) {
    half_car_start_on_road(m);
    return fmi2OK;
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double dx[FMU_N_STATES];
    HalfCarRoad road;
    half_car_road(m, t, x, &road, dx);
    half_car_motion(m, x, &road, front_force(m, x), rear_force(m, x), dx);
    half_car_outputs(m, x, dx, &road);
    return fmi2OK;
}

static const FmuHooks model_hooks = {
    .prepare = half_car_prepare,
    .release = half_car_release,
    .start = start,
    .derivatives = derivatives,
    .outputs = outputs,
};
