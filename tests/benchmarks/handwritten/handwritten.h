/*
 * Loop (e) of tests/benchmarks/bench_stepping.py: the least C that computes
 * what one co-simulated system computes, for the benchmark only. No runtime,
 * no FMI, no model code: each system's program (semi_active.c, active.c,
 * half_car.c) writes its equations out with its parameters in locals, its
 * own road interpolation and its own RK4. It is deliberately a second,
 * minimal implementation, kept here and nowhere else, so the benchmark can
 * show what the project's generic stepping costs over it; the benchmark
 * checks that it gives the native core's results.
 *
 * The one thing it takes from the models is the road's grid (models/Road's
 * road_generate, run once before the timed loop): generating the profile is
 * set-up, not stepping.
 *
 * Each program: PROGRAM PARAMETERS DURATION STEP OUT
 *   PARAMETERS: lines "component.name value" (every parameter it needs);
 *   prints the CPU seconds of the stepping loop and the number of steps;
 *   writes the recorded outputs at every communication point to OUT (raw
 *   doubles, row after row).
 */
#ifndef HANDWRITTEN_H
#define HANDWRITTEN_H

#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "road_profile.c"

/* ------------------------------------------------------------ parameters */

typedef struct {
    char name[128];
    double value;
} Parameter;

static Parameter parameters[512];
static int n_parameters;

static void read_parameters(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(1);
    }
    while (n_parameters < 512 && fscanf(f, "%127s %lf", parameters[n_parameters].name,
                                        &parameters[n_parameters].value) == 2)
        n_parameters++;
    fclose(f);
}

static double parameter(const char *name) {
    for (int k = 0; k < n_parameters; k++)
        if (strcmp(parameters[k].name, name) == 0) return parameters[k].value;
    fprintf(stderr, "parameter %s is missing\n", name);
    exit(1);
}

/* ------------------------------------------------------------------ road */

/* The generated grid: node values, slopes and curvatures every ds metres. */
typedef struct {
    const double *h, *dh, *d2h;
    size_t n;
    double ds, period, V, wheelbase;
} Road;

static void *road_calloc_plain(size_t n, size_t size, void *ctx) { (void)ctx; return calloc(n, size); }
static void road_free_plain(void *p, void *ctx) { (void)ctx; free(p); }

static Road road_from_parameters(void) {
    RoadAllocator a = {road_calloc_plain, road_free_plain, NULL};
    RoadProfile *profile = NULL;
    RoadSpec spec;
    char err[512];
    Road road;
    if ((int)parameter("road.source") != 1) {
        fprintf(stderr, "only road.source = single_slope is written here\n");
        exit(1);
    }
    spec.form = ROAD_SINGLE_SLOPE;
    spec.G = parameter("road.G");
    spec.p = parameter("road.p");
    spec.n_co = parameter("road.n_co");
    spec.n0 = parameter("road.n0");
    spec.p1 = parameter("road.p1");
    spec.p2 = parameter("road.p2");
    spec.iso_class = (int)parameter("road.iso_class");
    spec.ds = parameter("road.ds");
    spec.length = parameter("road.length");
    spec.seed = (int32_t)parameter("road.seed");
    if (!(spec.length > 0.0) || road_generate(&spec, &a, &profile, err, sizeof err) != 0) {
        fprintf(stderr, "road: %s\n", spec.length > 0.0 ? err : "road.length must be set");
        exit(1);
    }
    road.h = profile->h;
    road.dh = profile->dh;
    road.d2h = profile->d2h;
    road.n = profile->n;
    road.ds = profile->ds;
    road.period = profile->period;
    road.V = parameter("road.V");
    road.wheelbase = parameter("road.wheelbase");
    return road; /* the profile lives as long as the program */
}

/* The quintic on one cell from its left node (value v, slope g, curvature k
   at fraction 0) to its right node, at fraction t: height, slope, curvature. */
static inline void quintic(double ds, double v0, double g0, double k0, double v1, double g1, double k1, double t,
                           double *h, double *dh, double *d2h) {
    double d0 = g0 * ds, c0 = k0 * ds * ds, d1 = g1 * ds, c1 = k1 * ds * ds;
    double r0 = v1 - v0 - d0 - 0.5 * c0, r1 = d1 - d0 - c0, r2 = c1 - c0;
    double a3 = 10.0 * r0 - 4.0 * r1 + 0.5 * r2, a4 = -15.0 * r0 + 7.0 * r1 - r2, a5 = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
    *h = v0 + t * (d0 + t * (0.5 * c0 + t * (a3 + t * (a4 + t * a5))));
    *dh = g0 + t * (c0 + t * (3.0 * a3 + t * (4.0 * a4 + t * 5.0 * a5))) / ds;
    *d2h = k0 + t * (6.0 * a3 + t * (12.0 * a4 + t * 20.0 * a5)) / (ds * ds);
}

/* h, dh/ds, d2h/ds2 at distance s, seen from the nearer node of its cell. */
static inline void road_at(const Road *road, double s, double *h, double *dh, double *d2h) {
    double u = s, x, t;
    size_t i, j;
    if (!(u >= 0.0 && u < road->period)) {
        u = fmod(s, road->period);
        if (u < 0.0) u += road->period;
    }
    x = u / road->ds;
    i = (size_t)x;
    t = x - (double)i;
    if (i >= road->n) i -= road->n;
    j = i + 1 == road->n ? 0 : i + 1;
    if (t <= 0.5) {
        quintic(road->ds, road->h[i], road->dh[i], road->d2h[i], road->h[j], road->dh[j], road->d2h[j], t, h, dh, d2h);
    } else {
        quintic(road->ds, road->h[j], -road->dh[j], road->d2h[j], road->h[i], -road->dh[i], road->d2h[i], 1.0 - t, h,
                dh, d2h);
        *dh = -*dh;
    }
}

/* What a wheel at distance s sees at time t: height and its rate, and their
   rates (what the master passes on as input derivatives). */
typedef struct {
    double height, velocity, d_height, d_velocity;
} Wheel;

static inline Wheel wheel_at(const Road *road, double s) {
    double h, dh, d2h;
    Wheel w;
    road_at(road, s, &h, &dh, &d2h);
    w.height = h;
    w.velocity = road->V * dh;
    w.d_height = road->V * dh;
    w.d_velocity = road->V * road->V * d2h;
    return w;
}

/* ----------------------------------------------------------------- timing */

static double seconds_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts); /* on a shared machine, wall time counts the other jobs */
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The internal steps of one communication step h at integrator step `step`. */
static int substeps_of(double h, double step) {
    double ratio = h / step, n = ceil(ratio - 1e-9 * ratio);
    return n < 1.0 ? 1 : (int)n;
}

/* ------------------------------------------------------- the command line */

/* What each program's command line gives it: the parameters read, the road
   generated, the step and the number of steps, and room for the recorded
   outputs, `columns` at each of the n + 1 communication points. */
typedef struct {
    Road road;
    double h;
    long n;
    size_t columns;
    double *out;
    const char *out_path;
} Run;

static Run run_from_arguments(int argc, char **argv, size_t columns) {
    Run run;
    if (argc != 5) exit(2);
    read_parameters(argv[1]);
    run.h = atof(argv[3]);
    run.n = (long)(atof(argv[2]) / run.h + 0.5);
    run.road = road_from_parameters();
    run.columns = columns;
    run.out = malloc(sizeof(double) * columns * (size_t)(run.n + 1));
    if (!run.out) exit(1);
    run.out_path = argv[4];
    return run;
}

/* Print the loop's CPU seconds and steps; write the recorded outputs. */
static void finish(double seconds, const Run *run) {
    size_t n_values = run->columns * (size_t)(run->n + 1);
    FILE *f = fopen(run->out_path, "wb");
    printf("%.9f %ld\n", seconds, run->n);
    if (!f || fwrite(run->out, sizeof(double), n_values, f) != n_values) {
        fprintf(stderr, "cannot write %s\n", run->out_path);
        exit(1);
    }
    fclose(f);
}

#endif
