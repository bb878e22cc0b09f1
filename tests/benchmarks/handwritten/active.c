/*
 * Loop (e), road + active quarter car + StateFeedback (see handwritten.h):
 * states z1, z2, z1', z2'; the actuator force is the demand (no lag), held
 * over each step; u = -K y from the measurements at each communication
 * point. Records the body acceleration.
 */
#include "handwritten.h"

typedef struct {
    double Mb, Mw, Ks, Cs, Kt, Ct;
} Car;

typedef struct {
    double deflection, body_road, road, wheel_velocity, body_velocity;
} Gains;

static inline double suspension_force(const Car *c, const double *x, double force) {
    return c->Ks * (x[0] - x[1]) + c->Cs * (x[2] - x[3]) + force;
}

static inline void rates(const Car *c, const Wheel *w, double dt, double force, const double *x, double *dx) {
    double tyre = c->Kt * (w->height + dt * w->d_height - x[0]) + c->Ct * (w->velocity + dt * w->d_velocity - x[2]);
    double suspension = suspension_force(c, x, force);
    dx[0] = x[2];
    dx[1] = x[3];
    dx[2] = (tyre - suspension) / c->Mw;
    dx[3] = suspension / c->Mb;
}

static inline double demand(const Gains *K, const double *x, double road) {
    return -(K->deflection * (x[0] - x[1]) + K->body_road * (x[1] - road) + K->road * road +
             K->wheel_velocity * x[2] + K->body_velocity * x[3]);
}

int main(int argc, char **argv) {
    Run run = run_from_arguments(argc, argv, 1);
    const Road road = run.road;
    const double h = run.h;
    const long n = run.n;
    double *out = run.out;
    double step, t_fmu, started, u;
    double x[4], k1[4], k2[4], k3[4], k4[4], xs[4];
    int substeps;
    Car c;
    Gains K;
    Wheel w;
    c.Mb = parameter("car.Mb"), c.Mw = parameter("car.Mw"), c.Ks = parameter("car.Ks"), c.Cs = parameter("car.Cs");
    c.Kt = parameter("car.Kt"), c.Ct = parameter("car.Ct");
    if (parameter("car.T_actuator") != 0.0) {
        fprintf(stderr, "only car.T_actuator = 0 is written here\n");
        return 1;
    }
    step = parameter("car.integrator_step");
    K.deflection = parameter("ctrl.K_deflection"), K.body_road = parameter("ctrl.K_body_road");
    K.road = parameter("ctrl.K_road"), K.wheel_velocity = parameter("ctrl.K_wheel_velocity");
    K.body_velocity = parameter("ctrl.K_body_velocity");
    substeps = substeps_of(h, step);

    w = wheel_at(&road, road.wheelbase);
    x[0] = x[1] = w.height;
    x[2] = x[3] = w.velocity;
    t_fmu = 0.0;

    started = seconds_now();
    for (long k = 0;; k++) {
        double tc = (double)k * h;
        w = wheel_at(&road, road.wheelbase + road.V * t_fmu);
        u = demand(&K, x, w.height);
        out[k] = suspension_force(&c, x, u) / c.Mb;
        if (k == n) break;
        for (int j = 0; j < substeps; j++) {
            double t = tc + h * (double)j / (double)substeps;
            double hs = tc + h * (double)(j + 1) / (double)substeps - t;
            rates(&c, &w, t - tc, u, x, k1);
            for (int i = 0; i < 4; i++) xs[i] = x[i] + 0.5 * hs * k1[i];
            rates(&c, &w, t + 0.5 * hs - tc, u, xs, k2);
            for (int i = 0; i < 4; i++) xs[i] = x[i] + 0.5 * hs * k2[i];
            rates(&c, &w, t + 0.5 * hs - tc, u, xs, k3);
            for (int i = 0; i < 4; i++) xs[i] = x[i] + hs * k3[i];
            rates(&c, &w, t + hs - tc, u, xs, k4);
            for (int i = 0; i < 4; i++) x[i] += hs / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        t_fmu = tc + h;
    }
    finish(seconds_now() - started, &run);
    return 0;
}
