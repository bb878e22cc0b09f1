/*
 * Loop (e), road + active half car + HalfCarLimitedState (see handwritten.h):
 * states z1..z4 (front wheel, front body point, rear wheel, rear body point)
 * and their rates; the rear wheel on the road's delayed track (no Pade
 * states: the FMU's stay at rest); each actuator force is its axle's demand
 * (no lag), held over each step; the 2x6 law from the measurements at each
 * communication point. Records the front and rear body accelerations.
 */
#include "handwritten.h"

typedef struct {
    double Mwf, Mwr, Ktf, Ktr, Ctf, Ctr, Ksf, Ksr, Csf, Csr, s1, s2, s3;
} Car;

/* One axle's law: gains on the front and rear deflections, then the four velocities. */
typedef struct {
    double front_deflection, rear_deflection, front_wheel, front_body, rear_wheel, rear_body;
} Law;

static inline void suspension_forces(const Car *c, const double *x, const double *u, double *front, double *rear) {
    *front = c->Ksf * (x[0] - x[1]) + c->Csf * (x[4] - x[5]) + u[0];
    *rear = c->Ksr * (x[2] - x[3]) + c->Csr * (x[6] - x[7]) + u[1];
}

static inline void rates(const Car *c, const Wheel *wf, const Wheel *wr, double dt, const double *u, const double *x,
                         double *dx) {
    double front, rear;
    double tyre_f = c->Ktf * (wf->height + dt * wf->d_height - x[0]) + c->Ctf * (wf->velocity + dt * wf->d_velocity - x[4]);
    double tyre_r = c->Ktr * (wr->height + dt * wr->d_height - x[2]) + c->Ctr * (wr->velocity + dt * wr->d_velocity - x[6]);
    suspension_forces(c, x, u, &front, &rear);
    dx[0] = x[4];
    dx[1] = x[5];
    dx[2] = x[6];
    dx[3] = x[7];
    dx[4] = (tyre_f - front) / c->Mwf;
    dx[5] = c->s1 * front + c->s2 * rear;
    dx[6] = (tyre_r - rear) / c->Mwr;
    dx[7] = c->s2 * front + c->s3 * rear;
}

static inline double law(const Law *K, const double *x) {
    return -(K->front_deflection * (x[0] - x[1]) + K->rear_deflection * (x[2] - x[3]) + K->front_wheel * x[4] +
             K->front_body * x[5] + K->rear_wheel * x[6] + K->rear_body * x[7]);
}

static Law law_from_parameters(char axle) {
    char name[64];
    const char *gains[6] = {"front_deflection", "rear_deflection", "front_wheel_velocity", "front_body_velocity",
                            "rear_wheel_velocity", "rear_body_velocity"};
    double value[6];
    Law K;
    for (int k = 0; k < 6; k++) {
        snprintf(name, sizeof name, "ctrl.K%c_%s", axle, gains[k]);
        value[k] = parameter(name);
    }
    K.front_deflection = value[0], K.rear_deflection = value[1], K.front_wheel = value[2];
    K.front_body = value[3], K.rear_wheel = value[4], K.rear_body = value[5];
    return K;
}

int main(int argc, char **argv) {
    Run run = run_from_arguments(argc, argv, 2);
    const Road road = run.road;
    const double h = run.h;
    const long n = run.n;
    double *out = run.out;
    double step, t_fmu, started, Mb, Ib, a, b, front, rear;
    double x[8], k1[8], k2[8], k3[8], k4[8], xs[8], u[2];
    int substeps;
    Car c;
    Law Kf, Kr;
    Wheel wf, wr;
    if (parameter("car.T_actuator") != 0.0 || parameter("car.rear_input") != 1.0) {
        fprintf(stderr, "only car.T_actuator = 0 and car.rear_input = road are written here\n");
        return 1;
    }
    Mb = parameter("car.Mb"), Ib = parameter("car.Ib"), a = parameter("car.a"), b = parameter("car.b");
    c.Mwf = parameter("car.Mwf"), c.Mwr = parameter("car.Mwr"), c.Ktf = parameter("car.Ktf");
    c.Ktr = parameter("car.Ktr"), c.Ctf = parameter("car.Ctf"), c.Ctr = parameter("car.Ctr");
    c.Ksf = parameter("car.Ksf"), c.Ksr = parameter("car.Ksr"), c.Csf = parameter("car.Csf");
    c.Csr = parameter("car.Csr");
    c.s1 = 1.0 / Mb + a * a / Ib;
    c.s2 = 1.0 / Mb - a * b / Ib;
    c.s3 = 1.0 / Mb + b * b / Ib;
    step = parameter("car.integrator_step");
    Kf = law_from_parameters('f');
    Kr = law_from_parameters('r');
    substeps = substeps_of(h, step);

    wf = wheel_at(&road, road.wheelbase);
    wr = wheel_at(&road, 0.0);
    x[0] = x[1] = wf.height;
    x[2] = x[3] = wr.height;
    x[4] = x[5] = wf.velocity;
    x[6] = x[7] = wr.velocity;
    t_fmu = 0.0;

    started = seconds_now();
    for (long k = 0;; k++) {
        double tc = (double)k * h;
        wf = wheel_at(&road, road.wheelbase + road.V * t_fmu);
        wr = wheel_at(&road, road.V * t_fmu);
        u[0] = law(&Kf, x);
        u[1] = law(&Kr, x);
        suspension_forces(&c, x, u, &front, &rear);
        out[2 * k] = c.s1 * front + c.s2 * rear;
        out[2 * k + 1] = c.s2 * front + c.s3 * rear;
        if (k == n) break;
        for (int j = 0; j < substeps; j++) {
            double t = tc + h * (double)j / (double)substeps;
            double hs = tc + h * (double)(j + 1) / (double)substeps - t;
            rates(&c, &wf, &wr, t - tc, u, x, k1);
            for (int i = 0; i < 8; i++) xs[i] = x[i] + 0.5 * hs * k1[i];
            rates(&c, &wf, &wr, t + 0.5 * hs - tc, u, xs, k2);
            for (int i = 0; i < 8; i++) xs[i] = x[i] + 0.5 * hs * k2[i];
            rates(&c, &wf, &wr, t + 0.5 * hs - tc, u, xs, k3);
            for (int i = 0; i < 8; i++) xs[i] = x[i] + hs * k3[i];
            rates(&c, &wf, &wr, t + hs - tc, u, xs, k4);
            for (int i = 0; i < 8; i++) x[i] += hs / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        t_fmu = tc + h;
    }
    finish(seconds_now() - started, &run);
    return 0;
}
