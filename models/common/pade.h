/*
 * A pure time delay e^(-tau s) approximated by a rational all-pass function
 * of order N (thesis eqs 7.34-7.41), realised as a state space of relative
 * degree 0:
 *     eta' = A eta + B u,    y = C eta + D u    (y approximates u(t - tau))
 *
 * The approximant is Q(-sigma) / Q(sigma) with Q monic of degree N in the
 * normalised frequency sigma = tau s:
 *   - standard: the [N/N] Pade approximant, q_k = (2N - k)! / (k! (N - k)!)
 *     (N = 4: 1680, 840, 180, 20, 1), computed here from that closed form;
 *   - thesis: eq 7.37's set 1072, 536, 120, 13.55, 1 (N = 4 only), which is
 *     not the [4/4] approximant but a band-optimised all-pass fit.
 *
 * Conditioning: in sigma the constant coefficient grows like (2N)!/N!
 * (6.7e11 at N = 10). The realisation therefore uses the time unit
 * tau / rho with rho = q_0^(1/N), in which the polynomial's roots all have
 * magnitude near 1 and its coefficients stay below about 120 up to N = 10.
 * A is the companion matrix of that rescaled polynomial, so the states are
 * eta_k = d^k w / dt'^k of w = u / Q (t' = rho t / tau), and in steady state
 * eta_0 = u, the others 0. D = (-1)^N; C_k = ((-1)^k - (-1)^N) qs_k.
 *
 * No FMI dependency: plain C99 arithmetic, internal linkage.
 */
#ifndef PADE_H
#define PADE_H

#include <math.h>

#define PADE_MAX_ORDER 10

/* Not every user calls every function: no unused-function warnings. */
#if defined(__GNUC__)
#define PADE_API static __attribute__((unused))
#else
#define PADE_API static
#endif

typedef struct {
    int order;                   /* N, 1..PADE_MAX_ORDER */
    double rate;                 /* rho / tau: d/dt = rate d/dt' (1/s) */
    double q[PADE_MAX_ORDER];    /* rescaled monic denominator qs_0..qs_{N-1} (qs_N = 1) */
    double c[PADE_MAX_ORDER];    /* output row C */
    double d;                    /* feedthrough D = (-1)^N */
} PadeDelay;

/* The realisation from the monic denominator q_0..q_{N-1} in sigma = tau s. */
PADE_API void pade_from_monic(PadeDelay *p, int order, const double *q_sigma, double tau) {
    double rho = pow(q_sigma[0], 1.0 / (double)order);
    double sign_n = (order % 2 == 0) ? 1.0 : -1.0;
    p->order = order;
    p->rate = rho / tau;
    p->d = sign_n;
    for (int k = 0; k < PADE_MAX_ORDER; k++) p->q[k] = p->c[k] = 0.0;
    for (int k = 0; k < order; k++) {
        double sign_k = (k % 2 == 0) ? 1.0 : -1.0;
        p->q[k] = q_sigma[k] * pow(rho, (double)(k - order));
        p->c[k] = (sign_k - sign_n) * p->q[k];
    }
}

/* The standard [N/N] Pade approximant: q_N = 1, q_{k-1} = q_k k (2N - k + 1) / (N - k + 1),
   i.e. q_k = (2N - k)! / (k! (N - k)!). Returns 0, or -1 for an order outside 1..10. */
PADE_API int pade_standard(PadeDelay *p, int order, double tau) {
    double q[PADE_MAX_ORDER + 1];
    if (order < 1 || order > PADE_MAX_ORDER) return -1;
    q[order] = 1.0;
    for (int k = order; k >= 1; k--) q[k - 1] = q[k] * (double)k * (double)(2 * order - k + 1) / (double)(order - k + 1);
    pade_from_monic(p, order, q, tau);
    return 0;
}

/* The thesis's fourth-order set, eq 7.37: alpha_k tau^k = 1072, 536, 120, 13.55 (alpha_4 = 1). */
PADE_API void pade_thesis(PadeDelay *p, double tau) {
    static const double q[4] = {1072.0, 536.0, 120.0, 13.55};
    pade_from_monic(p, 4, q, tau);
}

/* d eta / dt in physical time for the input u; states beyond the order get 0. */
PADE_API void pade_rates(const PadeDelay *p, const double *eta, double u, double *deta) {
    int n = p->order;
    double last = u;
    for (int k = 0; k < n; k++) last -= p->q[k] * eta[k];
    for (int k = 0; k + 1 < n; k++) deta[k] = p->rate * eta[k + 1];
    deta[n - 1] = p->rate * last;
    for (int k = n; k < PADE_MAX_ORDER; k++) deta[k] = 0.0;
}

/* y = C eta + D u, the delayed input. */
PADE_API double pade_output(const PadeDelay *p, const double *eta, double u) {
    double y = p->d * u;
    for (int k = 0; k < p->order; k++) y += p->c[k] * eta[k];
    return y;
}

/* dy/dt = C (A eta + B u) + D u', from the rates pade_rates gave. */
PADE_API double pade_output_rate(const PadeDelay *p, const double *deta, double u_dot) {
    double y = p->d * u_dot;
    for (int k = 0; k < p->order; k++) y += p->c[k] * deta[k];
    return y;
}

/* The steady state for an input held at u for ever (A eta + B u = 0): eta_0 = u / qs_0 = u. */
PADE_API void pade_steady_state(const PadeDelay *p, double u, double *eta) {
    for (int k = 0; k < PADE_MAX_ORDER; k++) eta[k] = 0.0;
    eta[0] = u / p->q[0];
}

#endif
