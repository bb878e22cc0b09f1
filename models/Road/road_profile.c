/* Road profile library; see road_profile.h. */
#include "road_profile.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ROAD_TWO_PI 6.283185307179586476925286766559005768
#define ROAD_MAX_LOG2N 26    /* 2^26 points: 1.5 GiB of grid, 2.1 GiB while generating */
#define ROAD_MIN_POINTS 4
#define ROAD_LINE_MAX 1024   /* CSV line buffer, including newline and NUL */
#define ROAD_QUOTE_MAX 60    /* file text echoed in messages is cut to this */

struct RoadProfile {
    int from_file;
    size_t n;           /* grid nodes (generated) or knots (file) */
    double *h, *dh, *d2h; /* generated: node values; file: heights and spline h'' (dh unused) */
    /* generated */
    double ds, period;
    /* file */
    double *x;          /* knot distances, strictly increasing */
    size_t *bucket;     /* bucket[b]: last knot i <= n-2 with x[i] <= x[0] + b w; n entries */
    double bucket_w;    /* w = (x[n-1] - x[0]) / (n - 1) */
    char *path;
};

#if defined(__GNUC__)
__attribute__((format(printf, 4, 5)))
#endif
static int road_fail(char *err, size_t err_len, int status, const char *fmt, ...)
{
    if (err && err_len > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, err_len, fmt, ap);
        va_end(ap);
    }
    return status;
}

static int road_check_allocator(const RoadAllocator *a, char *err, size_t err_len)
{
    if (!a || !a->calloc_fn || !a->free_fn)
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road: allocator is missing; calloc_fn and free_fn are required");
    return ROAD_OK;
}

static void *road_calloc(const RoadAllocator *a, size_t n, size_t size)
{
    return a->calloc_fn(n, size, a->ctx);
}

static void road_dealloc(const RoadAllocator *a, void *p)
{
    if (p)
        a->free_fn(p, a->ctx);
}

/* Empty profile; fields set explicitly rather than trusting the host to zero memory. */
static RoadProfile *road_new_profile(const RoadAllocator *a)
{
    RoadProfile *p = (RoadProfile *)road_calloc(a, 1, sizeof *p);
    if (p) {
        RoadProfile empty = {0};
        *p = empty;
    }
    return p;
}

ROAD_API void road_free(RoadProfile *p, const RoadAllocator *a)
{
    if (!p || !a || !a->free_fn)
        return;
    road_dealloc(a, p->h);
    road_dealloc(a, p->dh);
    road_dealloc(a, p->d2h);
    road_dealloc(a, p->x);
    road_dealloc(a, p->bucket);
    road_dealloc(a, p->path);
    road_dealloc(a, p);
}

ROAD_API double road_period(const RoadProfile *p)
{
    return (p && !p->from_file) ? p->period : 0.0;
}

ROAD_API void road_extent(const RoadProfile *p, double *s_first, double *s_last)
{
    double lo = 0.0, hi = 0.0;
    if (p && p->from_file) {
        lo = p->x[0];
        hi = p->x[p->n - 1];
    } else if (p) {
        hi = p->period;
    }
    if (s_first)
        *s_first = lo;
    if (s_last)
        *s_last = hi;
}

/* ------------------------------------------------------------------ spectrum */

static double road_iso_gd0(int iso_class)
{
    if (iso_class < 1 || iso_class > 8)
        return NAN;
    return ldexp(16e-6, 2 * (iso_class - 1)); /* 16e-6 * 4^(class-1), exactly */
}

ROAD_API double road_psd(const RoadSpec *spec, double n)
{
    double nn;
    if (!spec || !(n >= 0.0))
        return NAN;
    nn = n < spec->n_co ? spec->n_co : n; /* flat below the cut-off */
    switch (spec->form) {
    case ROAD_SINGLE_SLOPE:
        return spec->G * pow(nn, -spec->p);
    case ROAD_TWO_SLOPE:
        return spec->G * pow(nn / spec->n0, nn <= spec->n0 ? -spec->p1 : -spec->p2);
    case ROAD_ISO8608:
        return road_iso_gd0(spec->iso_class) * pow(nn / 0.1, -2.0);
    }
    return NAN;
}

/* Validates spec; on success *n_out is the grid size N. */
static int road_check_spec(const RoadSpec *s, size_t *n_out, char *err, size_t err_len)
{
    const size_t n_max = (size_t)1 << ROAD_MAX_LOG2N;
    size_t n = 1;
    if (!s)
        return road_fail(err, err_len, ROAD_EINVAL, "road spec: spec is NULL");
    switch (s->form) {
    case ROAD_SINGLE_SLOPE:
        if (!(s->G > 0.0) || !isfinite(s->G))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: G = %.15g is invalid; allowed: finite and > 0", s->G);
        if (!isfinite(s->p))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: slope p = %.15g is invalid; allowed: finite", s->p);
        break;
    case ROAD_TWO_SLOPE:
        if (!(s->G > 0.0) || !isfinite(s->G))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: G = %.15g is invalid; allowed: finite and > 0", s->G);
        if (!(s->n0 > 0.0) || !isfinite(s->n0))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: corner wavenumber n0 = %.15g cycles/m is invalid; "
                             "allowed: finite and > 0", s->n0);
        if (!isfinite(s->p1))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: slope p1 = %.15g is invalid; allowed: finite", s->p1);
        if (!isfinite(s->p2))
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: slope p2 = %.15g is invalid; allowed: finite", s->p2);
        break;
    case ROAD_ISO8608:
        if (s->iso_class < 1 || s->iso_class > 8)
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: ISO 8608 class %d is invalid; allowed: 1..8 (A..H)",
                             s->iso_class);
        break;
    default:
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: spectrum form %d is invalid; allowed: 0 (single slope), "
                         "1 (two slope), 2 (ISO 8608)", (int)s->form);
    }
    if (!(s->n_co >= 0.0) || !isfinite(s->n_co))
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: cut-off n_co = %.15g cycles/m is invalid; "
                         "allowed: finite and >= 0 (0 = no cut-off)", s->n_co);
    if (!(s->ds > 0.0) || !isfinite(s->ds))
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: grid spacing ds = %.15g m is invalid; allowed: finite and > 0",
                         s->ds);
    if (!(s->length > 0.0) || !isfinite(s->length))
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: length = %.15g m is invalid; allowed: finite and > 0",
                         s->length);
    while ((double)n * s->ds < s->length) {
        if (n >= n_max)
            return road_fail(err, err_len, ROAD_EINVAL,
                             "road spec: length = %.15g m with ds = %.15g m needs more than "
                             "2^%d grid points; allowed: length <= %.15g m",
                             s->length, s->ds, ROAD_MAX_LOG2N, (double)n_max * s->ds);
        n <<= 1;
    }
    if (n < 4)
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: length = %.15g m is too short for ds = %.15g m; "
                         "allowed: length > 2 ds = %.15g m (at least 4 grid points)",
                         s->length, s->ds, 2.0 * s->ds);
    *n_out = n;
    return ROAD_OK;
}

/* ---------------------------------------------------------- PRNG and FFT */

#define ROAD_SPLITMIX_GAMMA UINT64_C(0x9E3779B97F4A7C15)

/* splitmix64: integer-only, so the phase sequence is identical on every platform */
static uint64_t road_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += ROAD_SPLITMIX_GAMMA);
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* uniform in [0, 1) with 53 random bits */
static double road_uniform(uint64_t *state)
{
    return (double)(road_splitmix64(state) >> 11) * (1.0 / 9007199254740992.0);
}

/*
 * c[j] = cos(2 pi j / n) for j = 0..n/4; cos below pi/4 and sin above it, so
 * every entry is accurate to rounding. With symmetry this gives all twiddles.
 */
static void road_cos_table(double *c, size_t n)
{
    const size_t q = n / 4;
    size_t j;
    for (j = 0; j <= q; j++)
        c[j] = 2 * j <= q ? cos(ROAD_TWO_PI * (double)j / (double)n)
                          : sin(ROAD_TWO_PI * (double)(q - j) / (double)n);
}

/* exp(2 pi i m / n) for m in [0, n/2) from the quarter-wave table */
static void road_twiddle(const double *c, size_t n, size_t m, double *wr, double *wi)
{
    const size_t q = n / 4;
    if (m <= q) {
        *wr = c[m];
        *wi = c[q - m];
    } else {
        *wr = -c[n / 2 - m];
        *wi = c[m - q];
    }
}

/* One radix-2 butterfly in place: (a, b) <- (a + w b, a - w b). Every stage's arithmetic is this. */
static inline void road_butterfly(double *ar, double *ai, double *br, double *bi, double wr, double wi)
{
    const double tr = *br * wr - *bi * wi;
    const double ti = *br * wi + *bi * wr;
    *br = *ar - tr;
    *bi = *ai - ti;
    *ar += tr;
    *ai += ti;
}

/* Butterflies a + k, b + k for k < m, with twiddles w[k]: contiguous, so the compiler vectorises them
   (each lane the same IEEE operations as one butterfly alone). */
static void road_butterflies(double *restrict ra, double *restrict ia, double *restrict rb, double *restrict ib,
                             const double *restrict wr, const double *restrict wi, size_t m)
{
    size_t k;
    for (k = 0; k < m; k++)
        road_butterfly(&ra[k], &ia[k], &rb[k], &ib[k], wr[k], wi[k]);
}

/*
 * Two stages at once on the points a, b, c, d = q, q + half, q + len, q + len + half of a group
 * of span 2 len, for m consecutive q: span len (a-b and c-d, twiddles w1), then span 2 len (a-c
 * with w2, b-d with w3): road_butterfly four times, on the same inputs as stage by stage; the
 * points are loaded and stored once for both stages.
 */
static inline void road_butterflies2(double *restrict ar, double *restrict ai,
                                     double *restrict br, double *restrict bi,
                                     double *restrict cr, double *restrict ci,
                                     double *restrict dr, double *restrict di,
                                     const double *restrict w1r, const double *restrict w1i,
                                     const double *restrict w2r, const double *restrict w2i,
                                     const double *restrict w3r, const double *restrict w3i,
                                     size_t m)
{
    size_t k;
    for (k = 0; k < m; k++) { /* in registers: loaded once, stored once */
        double a_r = ar[k], a_i = ai[k], b_r = br[k], b_i = bi[k];
        double c_r = cr[k], c_i = ci[k], d_r = dr[k], d_i = di[k];
        road_butterfly(&a_r, &a_i, &b_r, &b_i, w1r[k], w1i[k]);
        road_butterfly(&c_r, &c_i, &d_r, &d_i, w1r[k], w1i[k]);
        road_butterfly(&a_r, &a_i, &c_r, &c_i, w2r[k], w2i[k]);
        road_butterfly(&b_r, &b_i, &d_r, &d_i, w3r[k], w3i[k]);
        ar[k] = a_r;
        ai[k] = a_i;
        br[k] = b_r;
        bi[k] = b_i;
        cr[k] = c_r;
        ci[k] = c_i;
        dr[k] = d_r;
        di[k] = d_i;
    }
}

/* Stages of spans len and 2 len on groups [from, to) of span 2 len: m butterflies from q of each
   group with twiddles w (6 runs of at least m: w1r, w1i, w2r, w2i, w3r, w3i; see road_butterflies2). */
static void road_fft_stage_pair(double *re, double *im, size_t from, size_t to, size_t len,
                                size_t q, size_t m, double *const w[6])
{
    const size_t half = len >> 1;
    size_t i;
    if (m == 1) { /* spans 2 and 4: a constant m = 1 lets the compiler drop the loop's vector set-up */
        for (i = from + q; i < to; i += 2 * len)
            road_butterflies2(re + i, im + i, re + i + half, im + i + half, re + i + len,
                              im + i + len, re + i + len + half, im + i + len + half, w[0], w[1],
                              w[2], w[3], w[4], w[5], 1);
        return;
    }
    for (i = from + q; i < to; i += 2 * len)
        road_butterflies2(re + i, im + i, re + i + half, im + i + half, re + i + len,
                          im + i + len, re + i + len + half, im + i + len + half, w[0], w[1],
                          w[2], w[3], w[4], w[5], m);
}

/* Stage of span len on groups [from, to): m butterflies from q of each group, twiddles wr, wi. */
static void road_fft_stage(double *re, double *im, size_t from, size_t to, size_t len, size_t q,
                           size_t m, const double *wr, const double *wi)
{
    const size_t half = len >> 1;
    size_t i;
    for (i = from + q; i < to; i += len)
        road_butterflies(re + i, im + i, re + i + half, im + i + half, wr, wi, m);
}

/*
 * In-place unscaled inverse DFT of n = 2^m >= 4 points in split form:
 * x_j = sum_k X_k exp(+2 pi i j k / n). Iterative radix-2, decimation in time; the input
 * must already be in bit-reversed order (road_generate writes it there).
 * Stages up to span ROAD_FFT_BLOCK run block by block while the block is in cache;
 * only the wider stages stream through the whole arrays. Stages go two at a time
 * (road_butterflies2), an odd one last alone. `twiddles`: scratch of 2 ROAD_FFT_BLOCK doubles.
 */
#define ROAD_FFT_BLOCK 4096
/* wide stages: twiddles looked up a run at a time, 6 runs in the 2 ROAD_FFT_BLOCK doubles */
#define ROAD_TWIDDLE_RUN 1024
static void road_ifft(double *re, double *im, size_t n, const double *cos_table, double *twiddles)
{
    const size_t block = n < ROAD_FFT_BLOCK ? n : ROAD_FFT_BLOCK;
    double *wr = twiddles, *wi = twiddles + ROAD_FFT_BLOCK, *w[6];
    size_t i, k, k0, len;
    /* the block stages' twiddles, looked up once rather than per block: span len's at len/2 - 1 */
    for (len = 2; len <= block; len <<= 1)
        for (k = 0; k < len / 2; k++)
            road_twiddle(cos_table, n, k * (n / len), &wr[len / 2 - 1 + k], &wi[len / 2 - 1 + k]);
    for (i = 0; i < n; i += block) {
        for (len = 2; 2 * len <= block; len <<= 2) {
            w[0] = wr + len / 2 - 1;
            w[1] = wi + len / 2 - 1;
            w[2] = wr + len - 1;
            w[3] = wi + len - 1;
            w[4] = w[2] + len / 2;
            w[5] = w[3] + len / 2;
            road_fft_stage_pair(re, im, i, i + block, len, 0, len / 2, w);
        }
        if (len <= block) /* odd number of block stages */
            road_fft_stage(re, im, i, i + block, len, 0, len / 2, wr + len / 2 - 1,
                           wi + len / 2 - 1);
    }
    for (k = 0; k < 6; k++) /* the block table is done with */
        w[k] = twiddles + k * ROAD_TWIDDLE_RUN;
    for (len = 2 * block; len <= n; len <<= 2) {
        const size_t half = len >> 1, stride = n / len, pair = 2 * len <= n;
        for (k0 = 0; k0 < half; k0 += ROAD_TWIDDLE_RUN) {
            const size_t m = half - k0 < ROAD_TWIDDLE_RUN ? half - k0 : ROAD_TWIDDLE_RUN;
            for (k = 0; k < m; k++) {
                road_twiddle(cos_table, n, (k0 + k) * stride, &w[0][k], &w[1][k]);
                if (pair) { /* span 2 len: butterflies k0 + k and half + k0 + k */
                    road_twiddle(cos_table, n, (k0 + k) * (stride / 2), &w[2][k], &w[3][k]);
                    road_twiddle(cos_table, n, (half + k0 + k) * (stride / 2), &w[4][k], &w[5][k]);
                }
            }
            if (pair)
                road_fft_stage_pair(re, im, 0, n, len, k0, m, w);
            else
                road_fft_stage(re, im, 0, n, len, k0, m, w[0], w[1]);
        }
    }
}

/* ---------------------------------------------------------------- generate */

ROAD_API int road_generate(const RoadSpec *spec, const RoadAllocator *a, RoadProfile **out,
                           char *err, size_t err_len)
{
    RoadProfile *p;
    double *scratch, dn;
    size_t n = 0, k, j, o, bad = 0;
    uint64_t seed;
    int st;

    if (!out)
        return road_fail(err, err_len, ROAD_EINVAL, "road_generate: output pointer is NULL");
    *out = NULL;
    if ((st = road_check_allocator(a, err, err_len)) != ROAD_OK)
        return st;
    if ((st = road_check_spec(spec, &n, err, err_len)) != ROAD_OK)
        return st;

    p = road_new_profile(a);
    if (!p)
        return road_fail(err, err_len, ROAD_ENOMEM, "road_generate: out of memory");
    p->n = n;
    p->ds = spec->ds;
    p->period = (double)n * spec->ds;
    p->h = (double *)road_calloc(a, n, sizeof(double));
    p->dh = (double *)road_calloc(a, n, sizeof(double));
    p->d2h = (double *)road_calloc(a, n, sizeof(double));
    /* imaginary part of the h'' transform, then the cosine table, then the FFT's twiddles */
    scratch = (double *)road_calloc(a, n + n / 4 + 1 + 2 * ROAD_FFT_BLOCK, sizeof(double));
    if (!p->h || !p->dh || !p->d2h || !scratch) {
        road_dealloc(a, scratch);
        road_free(p, a);
        return road_fail(err, err_len, ROAD_ENOMEM,
                         "road_generate: out of memory for %lu grid points (%.15g MiB)",
                         (unsigned long)n, 34.0 * (double)n / 1048576.0);
    }
    /* The loop below writes every point except inputs 0 and N/2 (positions 0 and 1): zero
     * those explicitly, as in road_new_profile. */
    p->h[0] = p->h[1] = p->dh[0] = p->dh[1] = 0.0;
    p->d2h[0] = p->d2h[1] = scratch[0] = scratch[1] = 0.0;

    /*
     * X_k = A_k e^{i phi_k} for k = 1..N/2-1. Transform 1 packs two real signals:
     * h (Hermitian spectrum X/2) and h' (spectrum i w X/2, w = 2 pi n_k) as h + i h',
     * so Z_k = X_k (1 - w)/2 and Z_{N-k} = conj(X_k) (1 + w)/2. Transform 2 is
     * one-sided -w^2 X_k, whose real part is h''.
     * Each value goes straight to its bit-reversed position, where road_ifft wants it, and the
     * loop runs over the positions in order: even position j holds Z_k, k = r(j) < N/2 (r
     * reverses log2 N bits); odd position 3 o - 1 - j, in the same octave [o, 2o) as j, holds
     * Z_{N-k}, since r(N-k) = N-1 - r(k-1). Odd positions of transform 2 hold its zeros
     * (k >= N/2). The k-th phase is splitmix64's k-th draw, which needs only the state after
     * k - 1 draws, seed + (k - 1) gamma: so any order gives the same phases.
     */
    dn = 1.0 / p->period;
    seed = (uint64_t)(uint32_t)spec->seed;
    for (o = 2, k = 0; o < n; o <<= 1)
        for (j = o; j < 2 * o; j += 2) {
            const size_t m = 3 * o - 1 - j;
            size_t bit = n >> 2;
            double nk, S, A, phi, w, xr, xi;
            uint64_t rng;
            for (; k & bit; bit >>= 1) /* k = r(j): j / 2 bit-reversed in log2 N - 1 bits */
                k ^= bit;
            k ^= bit;
            nk = (double)k / p->period;
            S = road_psd(spec, nk);
            A = sqrt(2.0 * S * dn);
            rng = seed + (uint64_t)(k - 1) * ROAD_SPLITMIX_GAMMA;
            phi = ROAD_TWO_PI * road_uniform(&rng);
            w = ROAD_TWO_PI * nk;
            xr = A * cos(phi);
            xi = A * sin(phi);
            if (!isfinite(A) && (bad == 0 || k < bad))
                bad = k; /* reported below: the lowest such k */
            p->h[j] = 0.5 * (1.0 - w) * xr;
            p->dh[j] = 0.5 * (1.0 - w) * xi;
            p->h[m] = 0.5 * (1.0 + w) * xr;
            p->dh[m] = -0.5 * (1.0 + w) * xi;
            p->d2h[j] = -w * w * xr;
            scratch[j] = -w * w * xi;
            p->d2h[j + 1] = scratch[j + 1] = 0.0;
        }
    if (bad) {
        const double nk = (double)bad / p->period;
        road_dealloc(a, scratch);
        road_free(p, a);
        return road_fail(err, err_len, ROAD_EINVAL,
                         "road spec: S(n = %.15g cycles/m) = %.15g is not finite; "
                         "allowed: G and slopes that keep S finite over the grid "
                         "wavenumbers %.15g..%.15g cycles/m", nk, road_psd(spec, nk), dn,
                         (double)(n / 2 - 1) * dn);
    }
    road_cos_table(scratch + n, n);
    road_ifft(p->h, p->dh, n, scratch + n, scratch + n + n / 4 + 1);
    road_ifft(p->d2h, scratch, n, scratch + n, scratch + n + n / 4 + 1);
    road_dealloc(a, scratch);
    *out = p;
    return ROAD_OK;
}

/* -------------------------------------------------------------------- eval */

/*
 * Quintic Hermite on a cell of width ds between node 0 (t = 0) and node 1 (t = 1),
 * each given by value v, slope g and curvature k; evaluated at t, result in (h, g, k).
 * Written as node-0 value + t * (...) so that t = 0 returns node 0 exactly.
 */
static void road_hermite(double ds, double v0, double g0, double k0, double v1, double g1,
                         double k1, double t, double out[3])
{
    const double d0 = g0 * ds, c0 = k0 * ds * ds, d1 = g1 * ds, c1 = k1 * ds * ds;
    /* p(t) = v0 + d0 t + c0/2 t^2 + a3 t^3 + a4 t^4 + a5 t^5 matching v1, d1, c1 at t = 1 */
    const double r0 = v1 - v0 - d0 - 0.5 * c0, r1 = d1 - d0 - c0, r2 = c1 - c0;
    const double a3 = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
    const double a4 = -15.0 * r0 + 7.0 * r1 - r2;
    const double a5 = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
    out[0] = v0 + t * (d0 + t * (0.5 * c0 + t * (a3 + t * (a4 + t * a5))));
    out[1] = g0 + t * (c0 + t * (3.0 * a3 + t * (4.0 * a4 + t * 5.0 * a5))) / ds;
    out[2] = k0 + t * (6.0 * a3 + t * (12.0 * a4 + t * 20.0 * a5)) / (ds * ds);
}

/* Profile on grid cell [i, j = i+1 mod N] at fraction t. */
static void road_eval_grid(const RoadProfile *p, size_t i, size_t j, double t,
                           double *h, double *dh, double *d2h)
{
    double r[3];
    if (t <= 0.5) {
        road_hermite(p->ds, p->h[i], p->dh[i], p->d2h[i], p->h[j], p->dh[j], p->d2h[j], t, r);
    } else {
        /* same polynomial seen from node j with mirrored distance 1 - t (exact), so
         * values next to either node are that node's values to rounding */
        road_hermite(p->ds, p->h[j], -p->dh[j], p->d2h[j], p->h[i], -p->dh[i], p->d2h[i],
                     1.0 - t, r);
        r[1] = -r[1];
    }
    if (h)
        *h = r[0];
    if (dh)
        *dh = r[1];
    if (d2h)
        *d2h = r[2];
}

/* Knot interval i (0..n-2) with x[i] <= s <= x[i+1]; s must be inside [x[0], x[n-1]]. */
static size_t road_find_knot(const RoadProfile *p, double s)
{
    const double *x = p->x;
    const size_t last = p->n - 2, nb = p->n - 1;
    double q = (s - x[0]) / p->bucket_w;
    size_t b = q >= (double)(nb - 1) ? nb - 1 : (size_t)q;
    size_t lo = p->bucket[b], hi = p->bucket[b + 1];
    /* rounding in the bucket arithmetic may put s just outside [x[lo], x[hi+1]] */
    while (lo > 0 && x[lo] > s)
        lo--;
    while (hi < last && x[hi + 1] <= s)
        hi++;
    while (lo < hi) { /* largest i in [lo, hi] with x[i] <= s */
        size_t mid = lo + (hi - lo + 1) / 2;
        if (x[mid] <= s)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

/* Natural cubic spline on knot interval i. */
static void road_eval_spline(const RoadProfile *p, size_t i, double s,
                             double *h, double *dh, double *d2h)
{
    const double x0 = p->x[i], x1 = p->x[i + 1], y0 = p->h[i], y1 = p->h[i + 1];
    const double m0 = p->d2h[i], m1 = p->d2h[i + 1], w = x1 - x0;
    const double a = (x1 - s) / w, b = (s - x0) / w; /* exactly 1, 0 at s = x0 */
    if (h)
        *h = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * (w * w / 6.0);
    if (dh)
        *dh = (y1 - y0) / w + ((3.0 * b * b - 1.0) * m1 - (3.0 * a * a - 1.0) * m0) * (w / 6.0);
    if (d2h)
        *d2h = a * m0 + b * m1;
}

ROAD_API int road_eval(const RoadProfile *p, double s, double *h, double *dh, double *d2h,
                       char *err, size_t err_len)
{
    if (!p)
        return road_fail(err, err_len, ROAD_EINVAL, "road_eval: profile is NULL");
    if (p->from_file) {
        const double lo = p->x[0], hi = p->x[p->n - 1];
        if (!(s >= lo && s <= hi))
            return road_fail(err, err_len, ROAD_ERANGE,
                             "road file '%s': distance %.15g m is outside the covered range "
                             "[%.15g, %.15g] m (no extrapolation)", p->path, s, lo, hi);
        road_eval_spline(p, road_find_knot(p, s), s, h, dh, d2h);
    } else {
        double u, x, t;
        size_t i;
        if (!isfinite(s))
            return road_fail(err, err_len, ROAD_ERANGE,
                             "road profile: distance %.15g m is invalid; allowed: finite", s);
        u = s;
        if (!(u >= 0.0 && u < p->period)) { /* fmod is exact, but slow: skip it in range */
            u = fmod(s, p->period);
            if (u < 0.0)
                u += p->period;
        }
        x = u / p->ds;
        i = (size_t)x;
        t = x - (double)i;
        if (i >= p->n) /* u rounded up to the period */
            i -= p->n;
        road_eval_grid(p, i, i + 1 == p->n ? 0 : i + 1, t, h, dh, d2h);
    }
    return ROAD_OK;
}

/* ------------------------------------------------------------------ file */

static int road_is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

static char *road_trim(char *s)
{
    char *end;
    while (road_is_space(*s))
        s++;
    end = s + strlen(s);
    while (end > s && road_is_space(end[-1]))
        *--end = '\0';
    return s;
}

/* Copy of file text fit for a one-line message: control characters replaced, cut short. */
static const char *road_quote(char *dst, size_t dst_len, const char *src)
{
    size_t i = 0;
    for (; src[i] && i < ROAD_QUOTE_MAX && i + 4 < dst_len; i++)
        dst[i] = ((unsigned char)src[i] < 0x20 || src[i] == 0x7f) ? '?' : src[i];
    if (src[i] && i + 4 <= dst_len) {
        memcpy(dst + i, "...", 3);
        i += 3;
    }
    dst[i] = '\0';
    return dst;
}

enum { ROAD_NUM_NONE, ROAD_NUM_PARTIAL, ROAD_NUM_FULL };

/* strtod that always reads '.' as the decimal point, whatever the host set with setlocale */
static int road_parse_double(const char *text, double *v)
{
    char buf[ROAD_LINE_MAX], *end;
    const char *dp = localeconv()->decimal_point;
    size_t len = strlen(text), i;
    if (len == 0 || len >= sizeof buf)
        return ROAD_NUM_NONE;
    memcpy(buf, text, len + 1);
    if (dp && dp[0] && dp[0] != '.' && dp[1] == '\0')
        for (i = 0; i < len; i++)
            if (buf[i] == '.')
                buf[i] = dp[0];
    *v = strtod(buf, &end);
    if (end == buf)
        return ROAD_NUM_NONE;
    return *end == '\0' ? ROAD_NUM_FULL : ROAD_NUM_PARTIAL;
}

/* Copy of old (used elements) in a new array of cap elements; old is kept on failure.
 * The allocator has no realloc. */
static double *road_grow(const RoadAllocator *a, double *old, size_t used, size_t cap)
{
    double *q = (double *)road_calloc(a, cap, sizeof(double));
    if (!q)
        return NULL;
    if (used)
        memcpy(q, old, used * sizeof(double));
    road_dealloc(a, old);
    return q;
}

/* Parses one field into *v; returns a status with the message already written. */
static int road_parse_field(const char *path, unsigned long line_no, const char *name,
                            const char *field, const char *line, double *v,
                            char *err, size_t err_len)
{
    char qf[ROAD_QUOTE_MAX + 8], ql[ROAD_QUOTE_MAX + 8];
    if (road_parse_double(field, v) != ROAD_NUM_FULL)
        return road_fail(err, err_len, ROAD_EFORMAT,
                         "road file '%s' line %lu: %s '%s' is not a number in '%s'", path,
                         line_no, name, road_quote(qf, sizeof qf, field),
                         road_quote(ql, sizeof ql, line));
    if (!isfinite(*v))
        return road_fail(err, err_len, ROAD_EFORMAT,
                         "road file '%s' line %lu: %s '%s' is not a finite number", path,
                         line_no, name, road_quote(qf, sizeof qf, field));
    return ROAD_OK;
}

/* Reads the points of path into p->x, p->h (p->n of them). */
static int road_read_points(FILE *f, const char *path, const RoadAllocator *a, RoadProfile *p,
                            char *err, size_t err_len)
{
    char buf[ROAD_LINE_MAX], text[ROAD_LINE_MAX], ql[ROAD_QUOTE_MAX + 8];
    unsigned long line_no = 0, prev_line = 0;
    size_t cap = 0;
    int seen_content = 0, st;

    while (fgets(buf, sizeof buf, f)) {
        char *s = buf, *comma, *f0, *f1;
        size_t len = strlen(buf), columns = 1;
        double xv, yv;
        line_no++;
        if (len + 1 == sizeof buf && buf[len - 1] != '\n' && !feof(f))
            return road_fail(err, err_len, ROAD_EFORMAT,
                             "road file '%s' line %lu: line is longer than %d characters",
                             path, line_no, ROAD_LINE_MAX - 2);
        if (line_no == 1 && strncmp(s, "\xEF\xBB\xBF", 3) == 0)
            s += 3; /* UTF-8 byte order mark from spreadsheet exports */
        s = road_trim(s);
        if (*s == '\0' || *s == '#')
            continue;
        strcpy(text, s);
        for (comma = s; *comma; comma++)
            columns += *comma == ',';
        comma = strchr(s, ',');
        if (comma)
            *comma = '\0';
        f0 = road_trim(s);
        if (!seen_content) {
            seen_content = 1;
            if (road_parse_double(f0, &xv) == ROAD_NUM_NONE)
                continue; /* header: first content line not starting with a number */
        }
        if (columns != 2)
            return road_fail(err, err_len, ROAD_EFORMAT,
                             "road file '%s' line %lu: expected 2 comma-separated values "
                             "(distance, height), found %lu in '%s'", path, line_no,
                             (unsigned long)columns, road_quote(ql, sizeof ql, text));
        f1 = road_trim(comma + 1);
        if ((st = road_parse_field(path, line_no, "distance", f0, text, &xv, err, err_len)) ||
            (st = road_parse_field(path, line_no, "height", f1, text, &yv, err, err_len)))
            return st;
        if (p->n > 0 && !(xv > p->x[p->n - 1]))
            return road_fail(err, err_len, ROAD_EFORMAT,
                             "road file '%s' line %lu: distance %.15g m is not greater than "
                             "the previous %.15g m (line %lu); distances must strictly increase",
                             path, line_no, xv, p->x[p->n - 1], prev_line);
        if (p->n == cap) {
            size_t new_cap = cap ? 2 * cap : 256;
            double *q = road_grow(a, p->x, p->n, new_cap);
            if (q)
                p->x = q;
            q = q ? road_grow(a, p->h, p->n, new_cap) : NULL;
            if (!q)
                return road_fail(err, err_len, ROAD_ENOMEM,
                                 "road file '%s': out of memory at line %lu", path, line_no);
            p->h = q;
            cap = new_cap;
        }
        p->x[p->n] = xv;
        p->h[p->n] = yv;
        p->n++;
        prev_line = line_no;
    }
    if (ferror(f))
        return road_fail(err, err_len, ROAD_EIO, "road file '%s': read error after line %lu: %s",
                         path, line_no, strerror(errno));
    if (p->n < ROAD_MIN_POINTS)
        return road_fail(err, err_len, ROAD_EFORMAT,
                         "road file '%s': %lu data points; allowed: at least %d", path,
                         (unsigned long)p->n, ROAD_MIN_POINTS);
    return ROAD_OK;
}

/* Natural spline second derivatives into p->d2h and the O(1) knot lookup table. */
static int road_build_spline(RoadProfile *p, const RoadAllocator *a, char *err, size_t err_len)
{
    const size_t n = p->n, nb = n - 1;
    const double *x = p->x, *y = p->h;
    double *m, *c;
    size_t i, b;
    p->d2h = (double *)road_calloc(a, n, sizeof(double));
    p->bucket = (size_t *)road_calloc(a, n, sizeof(size_t));
    c = (double *)road_calloc(a, n, sizeof(double));
    if (!p->d2h || !p->bucket || !c) {
        road_dealloc(a, c);
        return road_fail(err, err_len, ROAD_ENOMEM, "road file '%s': out of memory for %lu "
                         "points", p->path, (unsigned long)n);
    }
    m = p->d2h;
    /* Thomas algorithm for h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = r_i,
     * m_0 = m_{n-1} = 0; diagonally dominant, so no pivoting is needed */
    m[0] = m[n - 1] = 0.0;
    c[0] = 0.0;
    for (i = 1; i + 1 < n; i++) {
        double hl = x[i] - x[i - 1], hr = x[i + 1] - x[i];
        double r = 6.0 * ((y[i + 1] - y[i]) / hr - (y[i] - y[i - 1]) / hl);
        double piv = 2.0 * (hl + hr) - hl * c[i - 1];
        c[i] = hr / piv;
        m[i] = (r - hl * m[i - 1]) / piv;
    }
    for (i = n - 2; i >= 1; i--)
        m[i] -= c[i] * m[i + 1];
    road_dealloc(a, c);

    p->bucket_w = (x[n - 1] - x[0]) / (double)nb;
    for (i = 0; i < n; i++)
        if (!isfinite(m[i]))
            break;
    if (i < n || !isfinite(p->bucket_w) || !(p->bucket_w > 0.0))
        return road_fail(err, err_len, ROAD_EFORMAT, "road file '%s': values too large for a "
                         "spline (overflow); allowed: |distance|, |height| well below 1e300",
                         p->path);
    for (b = 0, i = 0; b < nb; b++) {
        double edge = x[0] + (double)b * p->bucket_w;
        while (i + 1 < nb && x[i + 1] <= edge)
            i++;
        p->bucket[b] = i;
    }
    p->bucket[nb] = nb - 1;
    return ROAD_OK;
}

ROAD_API int road_load_csv(const char *path, const RoadAllocator *a, RoadProfile **out,
                           char *err, size_t err_len)
{
    RoadProfile *p;
    FILE *f;
    size_t len;
    int st;

    if (!out)
        return road_fail(err, err_len, ROAD_EINVAL, "road_load_csv: output pointer is NULL");
    *out = NULL;
    if (!path)
        return road_fail(err, err_len, ROAD_EINVAL, "road_load_csv: path is NULL");
    if ((st = road_check_allocator(a, err, err_len)) != ROAD_OK)
        return st;
    p = road_new_profile(a);
    len = strlen(path);
    if (p)
        p->path = (char *)road_calloc(a, len + 1, 1);
    if (!p || !p->path) {
        road_free(p, a);
        return road_fail(err, err_len, ROAD_ENOMEM, "road file '%s': out of memory", path);
    }
    memcpy(p->path, path, len + 1);
    p->from_file = 1;

    errno = 0;
    f = fopen(path, "r");
    if (!f) {
        road_free(p, a);
        return road_fail(err, err_len, ROAD_EIO, "road file '%s': cannot open: %s", path,
                         errno ? strerror(errno) : "unknown error");
    }
    st = road_read_points(f, path, a, p, err, err_len);
    fclose(f);
    if (st == ROAD_OK)
        st = road_build_spline(p, a, err, err_len);
    if (st != ROAD_OK) {
        road_free(p, a);
        return st;
    }
    *out = p;
    return ROAD_OK;
}
