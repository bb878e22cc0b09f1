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

/* The last evaluation at one wheel: h, h', h'' at distance s. */
typedef struct {
    int valid;
    double s, h, dh, d2h;
} WheelMemo;

/* What prepare builds: the profile, and a memo per wheel, so that the
   output derivatives asked at a communication point reuse the evaluation
   the outputs made there (a pure cache: the same distance, the same values). */
typedef struct {
    RoadProfile *profile;
    WheelMemo front, rear;
} RoadData;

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
    m->model_data = fmu_calloc(m, 1, sizeof(RoadData));
    if (!m->model_data) {
        road_free(profile, &a);
        fmu_log(m, fmi2Error, "logStatusError", "out of memory for the road");
        return fmi2Error;
    }
    ((RoadData *)m->model_data)->profile = profile;
    return fmi2OK;
}

static void release(FmuInstance *m) {
    RoadAllocator a = allocator_of(m);
    if (!m->model_data) return;
    road_free(((RoadData *)m->model_data)->profile, &a);
    fmu_free(m, m->model_data);
}

/* Fill the memo with the profile at distance s: the other wheel's memo serves
   when it holds the same distance (wheelbase 0: both wheels on one point of
   the road). Out of line, with its message buffer, so the memo's hits stay cheap. */
static fmi2Status wheel_evaluate(FmuInstance *m, WheelMemo *memo, const WheelMemo *other, double s) {
    char err[512];
    if (other->valid && memcmp(&other->s, &s, sizeof s) == 0) {
        *memo = *other;
    } else if (road_eval(((RoadData *)m->model_data)->profile, s, &memo->h, &memo->dh, &memo->d2h, err,
                         sizeof err) != 0) {
        memo->valid = 0;
        fmu_log(m, fmi2Error, "logStatusError", "at t = %.9g s: %s", m->time, err);
        return fmi2Error;
    } else {
        memo->s = s;
        memo->valid = 1;
    }
    return fmi2OK;
}

/* h, dh/ds and d2h/ds2 at distance s of the wheel whose memo is given. */
static inline fmi2Status wheel(FmuInstance *m, WheelMemo *memo, const WheelMemo *other, double s, double *h,
                               double *dh, double *d2h) {
    if (!memo) { /* asked for output derivatives before (or after a failed) initialisation */
        fmu_log(m, fmi2Error, "logStatusError", "at t = %.9g s: the road profile is not built", m->time);
        return fmi2Error;
    }
    if ((!memo->valid || memcmp(&memo->s, &s, sizeof s) != 0) && wheel_evaluate(m, memo, other, s) != fmi2OK)
        return fmi2Error;
    if (h) *h = memo->h;
    if (dh) *dh = memo->dh;
    if (d2h) *d2h = memo->d2h;
    return fmi2OK;
}

static fmi2Status outputs(FmuInstance *m, double t, const double *x) {
    double *r = m->r;
    RoadData *data = m->model_data;
    double h, dh;
    (void)x;
    if (m->i[I_source] == RoadSource_step) {
        r[R_front_height] = step_height(m, t, r[R_step_time]);
        r[R_rear_height] = step_height(m, t, r[R_step_time] + r[R_wheelbase] / r[R_V]);
        r[R_front_velocity] = r[R_rear_velocity] = 0.0;
        r[R_distance] = r[R_V] * t;
        return fmi2OK;
    }
    if (wheel(m, data ? &data->front : NULL, data ? &data->rear : NULL, r[R_wheelbase] + r[R_V] * t, &h, &dh, NULL) !=
        fmi2OK)
        return fmi2Error;
    r[R_front_height] = h;
    r[R_front_velocity] = r[R_V] * dh;
    if (wheel(m, data ? &data->rear : NULL, data ? &data->front : NULL, r[R_V] * t, &h, &dh, NULL) != fmi2OK)
        return fmi2Error;
    r[R_rear_height] = h;
    r[R_rear_velocity] = r[R_V] * dh;
    r[R_distance] = r[R_V] * t;
    return fmi2OK;
}

static fmi2Status output_derivative(FmuInstance *m, int slot, int order, double *value) {
    const double *r = m->r;
    double s = r[R_V] * m->time, dh, d2h;
    int front = slot == R_front_height || slot == R_front_velocity;
    RoadData *data = m->model_data;
    (void)order; /* order 1 only: maxOutputDerivativeOrder = 1 */
    if (front) s += r[R_wheelbase];
    if (slot == R_distance) {
        *value = r[R_V];
        return fmi2OK;
    }
    if (m->i[I_source] == RoadSource_step) {
        *value = 0.0;
        return fmi2OK;
    }
    if (wheel(m, data ? (front ? &data->front : &data->rear) : NULL, data ? (front ? &data->rear : &data->front) : NULL,
              s, NULL, &dh, &d2h) != fmi2OK)
        return fmi2Error;
    *value = (slot == R_front_height || slot == R_rear_height) ? r[R_V] * dh : r[R_V] * r[R_V] * d2h;
    return fmi2OK;
}

static const FmuHooks model_hooks = {
    .prepare = prepare,
    .release = release,
    .outputs = outputs,
    .output_derivative = output_derivative,
    .next_event_time = next_event_time,
};
