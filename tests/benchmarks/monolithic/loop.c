/*
 * The monolithic benchmark: road + semi-active car + Karnopp controller
 * stepped in one C loop, signals passed as plain doubles in the master's
 * order, no FMI call. Prints the CPU time of the stepping loop and the
 * number of steps; writes the body acceleration at every point to OUT (raw
 * doubles) so the benchmark can check it against the co-simulation.
 *   loop DURATION STEP OUT
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

void *road_new(double V, int seed, double length);
void road_outputs(void *p, double *height, double *velocity, double *d_height, double *d_velocity);
int road_step(void *p, double t, double h);
int road_start(void *p);
int car_start(void *p);
int ctrl_start(void *p);
void *car_new(double T_valve, double T_threshold);
void car_road(void *p, double height, double velocity, double d_height, double d_velocity);
void car_measure(void *p, double *wheel_velocity, double *body_velocity);
void car_demand(void *p, double demand);
void car_record(void *p, double *row);
int car_step(void *p, double t, double h);
void *ctrl_new(void);
double ctrl_demand(void *p, double wheel_velocity, double body_velocity);
int ctrl_step(void *p, double t, double h);

int main(int argc, char **argv) {
    double duration = argc > 1 ? atof(argv[1]) : 100.0, h = argc > 2 ? atof(argv[2]) : 1e-3;
    long n = (long)(duration / h + 0.5);
    void *road = road_new(20.0, 1, 20.0 * duration), *car = car_new(0.01, 0.01), *ctrl = ctrl_new();
    double *out = malloc(sizeof(double) * 3 * (size_t)(n + 1));
    FILE *file;
    struct timespec a, b;
    if (!road || !car || !ctrl || !out) return 1;
    {   /* initial values flow in the master's order, then every FMU leaves initialisation */
        double x0, v0, v1, v2;
        road_outputs(road, &x0, &v0, NULL, NULL);
        car_road(car, x0, v0, 0.0, 0.0);
        car_measure(car, &v1, &v2);
        car_demand(car, ctrl_demand(ctrl, v1, v2));
        if (road_start(road) || car_start(car) || ctrl_start(ctrl)) return 1;
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    for (long k = 0; k <= n; k++) {
        double t = (double)k * h, x0, v0, dx0, dv0, v1, v2;
        road_outputs(road, &x0, &v0, &dx0, &dv0);
        car_road(car, x0, v0, dx0, dv0);
        car_measure(car, &v1, &v2);
        car_demand(car, ctrl_demand(ctrl, v1, v2));
        car_record(car, out + 3 * k);
        if (k == n) break;
        if (road_step(road, t, h) || car_step(car, t, h) || ctrl_step(ctrl, t, h)) return 2;
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    printf("%.9f %ld\n", (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec), n);
    if (argc > 3 && (file = fopen(argv[3], "wb")) != NULL) {
        for (long k = 0; k <= n; k++) fwrite(out + 3 * k, sizeof(double), 1, file);
        fclose(file);
    }
    free(out);
    return 0;
}
