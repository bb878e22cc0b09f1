/*
 * Loop (e), road + semi-active quarter car + Karnopp (see handwritten.h):
 * the car's states z1, z2, z1', z2', c; the valve accepts a demand that has
 * persisted for T_threshold, clamped to [C_min, C_max], and c follows it
 * through the lag T_valve. Records the body acceleration.
 */
#include "handwritten.h"

typedef struct {
    double Mb, Mw, Ks, Kt, Ct, C_min, C_max, T_valve, T_threshold;
} Car;

typedef struct {
    double accepted, pending, since;
} Valve;

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* The valve after seeing `demand` at time t. */
static inline void valve_see(const Car *c, Valve *v, double demand, double t) {
    double clamped = clamp(demand, c->C_min, c->C_max);
    if (clamped != v->pending) {
        v->pending = clamped;
        v->since = t;
    }
    if (t - v->since >= c->T_threshold - 1e-9) v->accepted = v->pending;
}

/* dx at time t, the road's height and rate extrapolated from the point tc. */
static inline void rates(const Car *c, const Valve *v, const Wheel *w, double dt, const double *x, double *dx) {
    double tyre = c->Kt * (w->height + dt * w->d_height - x[0]) + c->Ct * (w->velocity + dt * w->d_velocity - x[2]);
    double coefficient = c->T_valve > 0.0 ? x[4] : v->accepted;
    double suspension = c->Ks * (x[0] - x[1]) + coefficient * (x[2] - x[3]);
    dx[0] = x[2];
    dx[1] = x[3];
    dx[2] = (tyre - suspension) / c->Mw;
    dx[3] = suspension / c->Mb;
    dx[4] = c->T_valve > 0.0 ? (v->accepted - x[4]) / c->T_valve : 0.0;
}

static inline double body_acceleration(const Car *c, const Valve *v, const double *x) {
    double coefficient = c->T_valve > 0.0 ? x[4] : v->accepted;
    return (c->Ks * (x[0] - x[1]) + coefficient * (x[2] - x[3])) / c->Mb;
}

int main(int argc, char **argv) {
    Run run = run_from_arguments(argc, argv, 1);
    const Road road = run.road;
    const double h = run.h;
    const long n = run.n;
    double *out = run.out;
    double step, C_soft, C_hard, demand, t_car, started;
    double x[5], k1[5], k2[5], k3[5], k4[5], xs[5];
    int substeps;
    Car c;
    Valve v;
    Wheel w;
    c.Mb = parameter("car.Mb"), c.Mw = parameter("car.Mw"), c.Ks = parameter("car.Ks");
    c.Kt = parameter("car.Kt"), c.Ct = parameter("car.Ct");
    c.C_min = parameter("car.C_min"), c.C_max = parameter("car.C_max");
    c.T_valve = parameter("car.T_valve"), c.T_threshold = parameter("car.T_threshold");
    step = parameter("car.integrator_step");
    C_soft = parameter("ctrl.C_soft"), C_hard = parameter("ctrl.C_hard");
    substeps = substeps_of(h, step);

    /* on the road at rest relative to it; the first demand in force from the start */
    w = wheel_at(&road, road.wheelbase);
    x[0] = x[1] = w.height;
    x[2] = x[3] = w.velocity;
    demand = x[3] * (x[3] - x[2]) > 0.0 ? C_hard : C_soft;
    v.pending = v.accepted = clamp(demand, c.C_min, c.C_max);
    v.since = 0.0 - c.T_threshold;
    x[4] = v.accepted;
    t_car = 0.0; /* the time the FMUs hold: the last step's end, as they computed it */

    started = seconds_now();
    for (long k = 0;; k++) {
        double tc = (double)k * h;
        Valve seen = v;
        w = wheel_at(&road, road.wheelbase + road.V * t_car);
        demand = x[3] * (x[3] - x[2]) > 0.0 ? C_hard : C_soft;
        valve_see(&c, &seen, demand, t_car); /* what the outputs show: the demand just set */
        out[k] = body_acceleration(&c, &seen, x);
        if (k == n) break;
        for (int j = 0; j < substeps; j++) {
            double t = tc + h * (double)j / (double)substeps;
            double hs = tc + h * (double)(j + 1) / (double)substeps - t;
            valve_see(&c, &v, demand, t);
            if (c.T_valve <= 0.0) x[4] = v.accepted;
            rates(&c, &v, &w, t - tc, x, k1);
            for (int i = 0; i < 5; i++) xs[i] = x[i] + 0.5 * hs * k1[i];
            rates(&c, &v, &w, t + 0.5 * hs - tc, xs, k2);
            for (int i = 0; i < 5; i++) xs[i] = x[i] + 0.5 * hs * k2[i];
            rates(&c, &v, &w, t + 0.5 * hs - tc, xs, k3);
            for (int i = 0; i < 5; i++) xs[i] = x[i] + hs * k3[i];
            rates(&c, &v, &w, t + hs - tc, xs, k4);
            for (int i = 0; i < 5; i++) x[i] += hs / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        t_car = tc + h;
    }
    finish(seconds_now() - started, &run);
    return 0;
}
