/*
 * Road FMU: a profile h(s) (road_profile.c) seen by two wheels at constant
 * speed: front at s = wheelbase + V t, rear at s = V t. Heights and their
 * time derivatives are outputs; their own time derivatives (V h', V^2 h'')
 * are offered through fmi2GetRealOutputDerivatives so an importer can pass
 * them on to a vehicle that interpolates its road input.
 *
 * source = step needs no profile: a step of step_height reaching the front
 * wheel at step_time and the rear at step_time + wheelbase / V. Its heights
 * are exact at each time asked (0 before, step_height from that instant on,
 * with a 1e-9 relative tolerance on the time so a communication point that
 * names the step time by rounding sees the step); its velocities and all
 * output derivatives are 0 (the true derivative is a Dirac impulse).
 *
 * Model Exchange events: the step reaching each wheel is a time event
 * (next_event_time); a generated or measured profile is continuous (linear
 * between its samples) and has none.
 */
#include <math.h>
#include <string.h>
#include "variables.h"
#include "road_profile.h"

static void *allocate_for_road(size_t n, size_t size, void *ctx) { return fmu_calloc(ctx, n, size); }
static void free_for_road(void *p, void *ctx) { fmu_free(ctx, p); }

static RoadAllocator allocator_of(FmuInstance *m) {
    RoadAllocator a;
    a.calloc_fn = allocate_for_road;
    a.free_fn = free_for_road;
    a.ctx = m;
    return a;
}

/* The profile must reach from the rear wheel at the start to the front wheel
   at the stop time; without a stop time, 2^18 samples. */
static double needed_length(const FmuInstance *m) {
    const double *r = m->r;
    if (r[R_length] > 0.0) return r[R_length];
    if (m->stop_time_defined) return fmax(r[R_V] * (m->stop_time - m->start_time) + r[R_wheelbase], 1.0);
    return 262144.0 * r[R_ds];
}

/* Has the step reached, at time t, a wheel it reaches at t_step? */
static int step_reached(double t, double t_step) { return t >= t_step - 1e-9 * fmax(1.0, fabs(t_step)); }

/* The step's height at time t for a wheel it reaches at t_step. */
static double step_height(const FmuInstance *m, double t, double t_step) {
    return step_reached(t, t_step) ? m->r[R_step_height] : 0.0;
}

/* The step's arrival at the next wheel it has not reached yet. */
static double next_event_time(const FmuInstance *m) {
    double front = m->r[R_step_time], rear = front + m->r[R_wheelbase] / m->r[R_V];
    if (m->i[I_source] != RoadSource_step) return HUGE_VAL;
    if (!step_reached(m->time, front)) return front;
    if (!step_reached(m->time, rear)) return rear;
    return HUGE_VAL;
}

static fmi2Status prepare(FmuInstance *m) {
    const double *r = m->r;
    RoadAllocator a = allocator_of(m);
    RoadProfile *profile = NULL;
    char err[512];
    int rc;
    if (m->i[I_source] == RoadSource_step) {
        m->model_data = NULL; /* nothing to build */
        return fmi2OK;
    }
    if (m->i[I_source] == RoadSource_file) {
        if (!m->s[S_file] || !m->s[S_file][0]) {
            fmu_log(m, fmi2Error, "logStatusError", "variable 'file' is empty: source = file needs a CSV path");
            return fmi2Error;
        }
        rc = road_load_csv(m->s[S_file], &a, &profile, err, sizeof err);
        if (rc == 0 && m->stop_time_defined) {
            double first, last, s0 = r[R_V] * m->start_time, s1 = r[R_wheelbase] + r[R_V] * m->stop_time;
            road_extent(profile, &first, &last);
            if (s0 < first || s1 > last) {
                snprintf(err, sizeof err,
                         "road file '%s' covers %.6g..%.6g m, but the experiment needs %.6g..%.6g m "
                         "(V = %g m/s, wheelbase = %g m)", m->s[S_file], first, last, s0, s1, r[R_V], r[R_wheelbase]);
                road_free(profile, &a);
                profile = NULL;
                rc = 1;
            }
        }
    } else {
        RoadSpec spec;
        spec.form = m->i[I_source] == RoadSource_two_slope ? ROAD_TWO_SLOPE
                    : m->i[I_source] == RoadSource_iso8608 ? ROAD_ISO8608 : ROAD_SINGLE_SLOPE;
        spec.G = r[R_G];
        spec.p = r[R_p];
        spec.n_co = r[R_n_co];
        spec.n0 = r[R_n0];
        spec.p1 = r[R_p1];
        spec.p2 = r[R_p2];
        spec.iso_class = m->i[I_iso_class];
        spec.ds = r[R_ds];
        spec.length = needed_length(m);
        spec.seed = (int32_t)m->i[I_seed];
        rc = road_generate(&spec, &a, &profile, err, sizeof err);
    }
    if (rc != 0) {
        fmu_log(m, fmi2Error, "logStatusError", "%s", err);
        return fmi2Error;
    }
    m->model_data = profile;
    return fmi2OK;
}

static void release(FmuInstance *m) {
    RoadAllocator a = allocator_of(m);
    road_free(m->model_data, &a);
}

/* The profile under one wheel: h, dh/ds and d2h/ds2 at its distance. */
typedef struct {
    double h, dh, d2h;
} Wheel;

static fmi2Status wheel_at(FmuInstance *m, double s, Wheel *w) {
    char err[512];
    if (road_eval(m->model_data, s, &w->h, &w->dh, &w->d2h, err, sizeof err) == 0) return fmi2OK;
    fmu_log(m, fmi2Error, "logStatusError", "at t = %.9g s: %s", m->time, err);
    return fmi2Error;
}

/* A wheel's height and the height's rate, and their rates (the output derivatives), in the
   slots of its height and velocity. */
static void wheel_outputs(FmuInstance *m, const Wheel *w, int height, int velocity) {
    double V = m->r[R_V];
    m->r[height] = w->h;
    m->r[velocity] = V * w->dh;
    fmu_set_output_derivative(m, height, 1, V * w->dh);
    fmu_set_output_derivative(m, velocity, 1, V * V * w->d2h);
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double *r = m->r;
    Wheel front = {0.0, 0.0, 0.0}, rear = front; /* a step's slopes; road_eval fills what it is given */
    (void)x;
    r[R_distance] = r[R_V] * t;
    fmu_set_output_derivative(m, R_distance, 1, r[R_V]);
    if (m->i[I_source] == RoadSource_step) { /* slopes left 0: a step's derivative is a Dirac impulse */
        front.h = step_height(m, t, r[R_step_time]);
        rear.h = step_height(m, t, r[R_step_time] + r[R_wheelbase] / r[R_V]);
    } else {
        if (wheel_at(m, r[R_wheelbase] + r[R_V] * t, &front) != fmi2OK) return fmi2Error;
        if (r[R_wheelbase] == 0.0) rear = front; /* both wheels on one point of the road: evaluated once */
        else if (wheel_at(m, r[R_V] * t, &rear) != fmi2OK) return fmi2Error;
    }
    wheel_outputs(m, &front, R_front_height, R_front_velocity);
    wheel_outputs(m, &rear, R_rear_height, R_rear_velocity);
    return fmi2OK;
}

static const FmuHooks model_hooks = {
    .prepare = prepare,
    .release = release,
    .outputs = outputs,
    .next_event_time = next_event_time,
};
