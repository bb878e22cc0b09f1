/*
 * Limited-state feedback of the half vehicle (eqs 7.32-7.33), with each
 * axle's force demand also given as the coefficient a controllable damper
 * must set: kept only when dissipative (eq 5.12) and divided by that axle's
 * suspension velocity (eq 6.1), as ClippedOptimal does for the quarter car.
 * Model Exchange: memoryless; each axle's clipping switch u v > 0 is an event
 * indicator (u v), so an importer locates each switch as a state event.
 */
#include "variables.h"

/* The damping coefficient that gives force u at suspension velocity v, or C_off when it cannot. */
static double clipped(double u, double v, double c_off) { return u * v > 0.0 ? u / v : c_off; }

static double front_velocity(const double *r) { return r[R_front_wheel_velocity] - r[R_front_body_velocity]; }
static double rear_velocity(const double *r) { return r[R_rear_wheel_velocity] - r[R_rear_body_velocity]; }

/* Each axle's force demand (eqs 7.32-7.33). */
static void force_demands(const double *r, double *front_out, double *rear_out) {
    double front = -(r[R_Kf_front_deflection] * r[R_front_suspension_deflection] +
                     r[R_Kf_rear_deflection] * r[R_rear_suspension_deflection] +
                     r[R_Kf_front_wheel_velocity] * r[R_front_wheel_velocity] +
                     r[R_Kf_front_body_velocity] * r[R_front_body_velocity] +
                     r[R_Kf_rear_wheel_velocity] * r[R_rear_wheel_velocity] +
                     r[R_Kf_rear_body_velocity] * r[R_rear_body_velocity]);
    double rear = -(r[R_Kr_front_deflection] * r[R_front_suspension_deflection] +
                    r[R_Kr_rear_deflection] * r[R_rear_suspension_deflection] +
                    r[R_Kr_front_wheel_velocity] * r[R_front_wheel_velocity] +
                    r[R_Kr_front_body_velocity] * r[R_front_body_velocity] +
                    r[R_Kr_rear_wheel_velocity] * r[R_rear_wheel_velocity] +
                    r[R_Kr_rear_body_velocity] * r[R_rear_body_velocity]);
    *front_out = front;
    *rear_out = rear;
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double *r = m->r;
    double front, rear;
    (void)t;
    (void)x;
    force_demands(r, &front, &rear);
    r[R_front_force_demand] = front;
    r[R_rear_force_demand] = rear;
    r[R_front_damping_demand] = clipped(front, front_velocity(r), r[R_C_off]);
    r[R_rear_damping_demand] = clipped(rear, rear_velocity(r), r[R_C_off]);
    return fmi2OK;
}

static void event_indicators(FmuInstance *m, double t, const double *x, double *z) {
    double front, rear;
    (void)t;
    (void)x;
    force_demands(m->r, &front, &rear);
    z[Z_front_dissipative] = front * front_velocity(m->r);
    z[Z_rear_dissipative] = rear * rear_velocity(m->r);
}

static const FmuHooks model_hooks = {
    .outputs = outputs,
    .event_indicators = event_indicators,
};
