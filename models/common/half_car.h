/*
 * What every half-car model shares (thesis chapter 7): the rigid body in
 * bounce and pitch, written through its front and rear suspension points
 * z2 and z4 (eqs 7.5-7.10, with eq 7.14's coupling term corrected to
 * s2 = 1/M_bh - a b / I_b, as eq 7.8 gives it), the two wheels (eqs 7.7,
 * 7.9), the tyre forces, the rear road input (the exactly delayed road from
 * the rear inputs, or the front input through the Pade delay of pade.h,
 * eqs 7.34-7.41) and the kinematic outputs.
 *
 *   Mwf z1'' = Ktf (x0f - z1) + Ctf (x0f' - z1') - Ff
 *   Mwr z3'' = Ktr (x0r - z3) + Ctr (x0r' - z3') - Fr
 *   z2'' = s1 Ff + s2 Fr,   z4'' = s2 Ff + s3 Fr
 *   s1 = 1/Mb + a^2/Ib,  s2 = 1/Mb - a b/Ib,  s3 = 1/Mb + b^2/Ib
 *
 * Ff, Fr are the suspension forces (wheel on body, positive up on the body)
 * each model supplies. Bounce z_b and pitch theta at the centre of gravity
 * follow from z2 = z_b - a theta, z4 = z_b + b theta (eqs 7.5-7.6).
 *
 * Included by a model's model.c after its variables.h, whose generated names
 * (R_*, I_*, X_*) it uses; each half-car table declares these variables under
 * the same names, and the Pade states pade1..pade10 consecutively.
 */
#ifndef HALF_CAR_H
#define HALF_CAR_H

#include "pade.h"

/* The Pade states must be consecutive in the state vector (a negative array size otherwise). */
typedef char half_car_pade_states_are_consecutive[(X_pade10 - X_pade1 == PADE_MAX_ORDER - 1) ? 1 : -1];

#if defined(__GNUC__)
#define HALF_CAR_API static __attribute__((unused))
#else
#define HALF_CAR_API static
#endif

/* The road under both wheels at one instant. */
typedef struct {
    double front_height, front_velocity, rear_height, rear_velocity;
} HalfCarRoad;

/* What follows from the (fixed) parameters alone, built once by
   half_car_prepare: the delay approximation and eq 7.8's couplings. */
typedef struct {
    PadeDelay pade;
    double s1, s2, s3;        /* 1/Mb + a^2/Ib, 1/Mb - a b/Ib, 1/Mb + b^2/Ib */
} HalfCarData;

/* Eq 7.8's couplings from the parameters. */
HALF_CAR_API void half_car_couplings(const double *r, double *s1, double *s2, double *s3) {
    *s1 = 1.0 / r[R_Mb] + r[R_a] * r[R_a] / r[R_Ib];
    *s2 = 1.0 / r[R_Mb] - r[R_a] * r[R_b] / r[R_Ib];
    *s3 = 1.0 / r[R_Mb] + r[R_b] * r[R_b] / r[R_Ib];
}

/* The wheelbase delay tau = (a + b) / V. */
HALF_CAR_API double half_car_delay(const FmuInstance *m) {
    return (m->r[R_a] + m->r[R_b]) / m->r[R_V];
}

/* Check the delay parameters and build the delay approximation (a function of
   parameters only). A thesis set with an order other than 4 is refused. */
HALF_CAR_API fmi2Status half_car_prepare(FmuInstance *m) {
    HalfCarData *data;
    const double *r = m->r;
    int kind = m->i[I_pade_kind], order = m->i[I_pade_order];
    if (kind == PadeKind_thesis && order != 4) {
        fmu_log(m, fmi2Error, "logStatusError",
                "variable 'pade_order' = %d is not allowed with pade_kind = thesis: eq 7.37's set is of order 4 "
                "only, so pade_order must be 4 (or pade_kind = standard, which takes orders 1-%d)",
                order, PADE_MAX_ORDER);
        return fmi2Error;
    }
    data = fmu_calloc(m, 1, sizeof *data);
    if (!data) {
        fmu_log(m, fmi2Error, "logStatusError", "out of memory for the delay approximation");
        return fmi2Error;
    }
    if (kind == PadeKind_thesis) {
        pade_thesis(&data->pade, half_car_delay(m));
    } else if (pade_standard(&data->pade, order, half_car_delay(m)) != 0) {
        fmu_free(m, data);
        fmu_log(m, fmi2Error, "logStatusError", "variable 'pade_order' = %d is outside 1-%d", order, PADE_MAX_ORDER);
        return fmi2Error;
    }
    half_car_couplings(r, &data->s1, &data->s2, &data->s3);
    m->model_data = data;
    return fmi2OK;
}

HALF_CAR_API void half_car_release(FmuInstance *m) {
    fmu_free(m, m->model_data);
}

/* The road at time t (inputs extrapolated inside a step) and the Pade state
   derivatives into dx: in pade mode the rear road is y = C eta + D x0f and its
   velocity C (A eta + B x0f) + D x0f'; in road mode it is the rear inputs and
   the Pade states stay at rest. */
HALF_CAR_API void half_car_road(const FmuInstance *m, double t, const double *x, HalfCarRoad *road, double *dx) {
    road->front_height = fmu_input(m, R_front_road_height, t);
    road->front_velocity = fmu_input(m, R_front_road_velocity, t);
    if (m->i[I_rear_input] == RearInput_pade) {
        const PadeDelay *p = &((const HalfCarData *)m->model_data)->pade;
        pade_rates(p, &x[X_pade1], road->front_height, &dx[X_pade1]);
        road->rear_height = pade_output(p, &x[X_pade1], road->front_height);
        road->rear_velocity = pade_output_rate(p, &dx[X_pade1], road->front_velocity);
    } else {
        for (int k = 0; k < PADE_MAX_ORDER; k++) dx[X_pade1 + k] = 0.0;
        road->rear_height = fmu_input(m, R_rear_road_height, t);
        road->rear_velocity = fmu_input(m, R_rear_road_velocity, t);
    }
}

/* Dynamic tyre loads Ktf (x0f - z1) + Ctf (x0f' - z1') and Ktr (x0r - z3) + Ctr (x0r' - z3'). */
HALF_CAR_API double half_car_front_tyre(const FmuInstance *m, const double *x, const HalfCarRoad *road) {
    return m->r[R_Ktf] * (road->front_height - x[X_z1]) + m->r[R_Ctf] * (road->front_velocity - x[X_z1_dot]);
}

HALF_CAR_API double half_car_rear_tyre(const FmuInstance *m, const double *x, const HalfCarRoad *road) {
    return m->r[R_Ktr] * (road->rear_height - x[X_z3]) + m->r[R_Ctr] * (road->rear_velocity - x[X_z3_dot]);
}

/* Suspension deflections z1 - z2, z3 - z4 and their rates, positive in compression. */
HALF_CAR_API double half_car_front_deflection(const double *x) { return x[X_z1] - x[X_z2]; }
HALF_CAR_API double half_car_rear_deflection(const double *x) { return x[X_z3] - x[X_z4]; }
HALF_CAR_API double half_car_front_deflection_rate(const double *x) { return x[X_z1_dot] - x[X_z2_dot]; }
HALF_CAR_API double half_car_rear_deflection_rate(const double *x) { return x[X_z3_dot] - x[X_z4_dot]; }

/* Eqs 7.7-7.10: the vehicle state derivatives from the road and the suspension forces. */
HALF_CAR_API void half_car_motion(const FmuInstance *m, const double *x, const HalfCarRoad *road, double front,
                                  double rear, double *dx) {
    const double *r = m->r;
    const HalfCarData *data = m->model_data;
    double s1, s2, s3;
    if (data) s1 = data->s1, s2 = data->s2, s3 = data->s3;
    else half_car_couplings(r, &s1, &s2, &s3); /* an importer may ask for derivatives before initialisation */
    dx[X_z1] = x[X_z1_dot];
    dx[X_z2] = x[X_z2_dot];
    dx[X_z3] = x[X_z3_dot];
    dx[X_z4] = x[X_z4_dot];
    dx[X_z1_dot] = (half_car_front_tyre(m, x, road) - front) / r[R_Mwf];
    dx[X_z2_dot] = s1 * front + s2 * rear;
    dx[X_z3_dot] = (half_car_rear_tyre(m, x, road) - rear) / r[R_Mwr];
    dx[X_z4_dot] = s2 * front + s3 * rear;
}

/* The outputs every half car has that follow from the states alone (what a
   model's state_outputs hook writes). */
HALF_CAR_API void half_car_kinematics(FmuInstance *m, const double *x) {
    double *r = m->r;
    double l = r[R_a] + r[R_b];
    r[R_front_wheel_displacement] = x[X_z1];
    r[R_front_body_displacement] = x[X_z2];
    r[R_rear_wheel_displacement] = x[X_z3];
    r[R_rear_body_displacement] = x[X_z4];
    r[R_front_wheel_velocity] = x[X_z1_dot];
    r[R_front_body_velocity] = x[X_z2_dot];
    r[R_rear_wheel_velocity] = x[X_z3_dot];
    r[R_rear_body_velocity] = x[X_z4_dot];
    r[R_front_suspension_deflection] = half_car_front_deflection(x);
    r[R_rear_suspension_deflection] = half_car_rear_deflection(x);
    r[R_front_suspension_velocity] = half_car_front_deflection_rate(x);
    r[R_rear_suspension_velocity] = half_car_rear_deflection_rate(x);
    r[R_bounce] = (r[R_b] * x[X_z2] + r[R_a] * x[X_z4]) / l;
    r[R_pitch] = (x[X_z4] - x[X_z2]) / l;
}

/* The kinematic outputs every half car has. */
HALF_CAR_API void half_car_outputs(FmuInstance *m, const double *x, const double *dx, const HalfCarRoad *road) {
    double *r = m->r;
    double l = r[R_a] + r[R_b];
    half_car_kinematics(m, x);
    r[R_front_wheel_acceleration] = dx[X_z1_dot];
    r[R_front_body_acceleration] = dx[X_z2_dot];
    r[R_rear_wheel_acceleration] = dx[X_z3_dot];
    r[R_rear_body_acceleration] = dx[X_z4_dot];
    r[R_front_tyre_load] = half_car_front_tyre(m, x, road);
    r[R_rear_tyre_load] = half_car_rear_tyre(m, x, road);
    r[R_pitch_acceleration] = (dx[X_z4_dot] - dx[X_z2_dot]) / l;
    r[R_rear_input_height] = road->rear_height;
    r[R_rear_input_velocity] = road->rear_velocity;
}

/* Start in equilibrium on the road as it is at the start time: the delay
   line (pade mode) in the steady state of the front height held constant,
   each wheel and body point at its road height, moving with its road. */
HALF_CAR_API void half_car_start_on_road(FmuInstance *m) {
    double *x = m->x, dx[FMU_N_STATES];
    HalfCarRoad road;
    if (m->i[I_rear_input] == RearInput_pade) pade_steady_state(&((const HalfCarData *)m->model_data)->pade, m->r[R_front_road_height], &x[X_pade1]);
    else
        for (int k = 0; k < PADE_MAX_ORDER; k++) x[X_pade1 + k] = 0.0;
    half_car_road(m, m->time, x, &road, dx);
    x[X_z1] = x[X_z2] = road.front_height;
    x[X_z3] = x[X_z4] = road.rear_height;
    x[X_z1_dot] = x[X_z2_dot] = road.front_velocity;
    x[X_z3_dot] = x[X_z4_dot] = road.rear_velocity;
}

#endif
