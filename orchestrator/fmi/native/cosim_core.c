/*
 * The master loop of orchestrator.fmi.master in C, for FMUs that Python has
 * already instantiated and initialised. Python builds the plan (which
 * outputs to read, in dependency order, which inputs to set from them, and
 * the order of those calls) and the readers of the recording; this loop runs
 * the same calls in the same order as the Python master, so the results are
 * the same to the last bit, without the interpreter's cost per call.
 */
#include <stddef.h>
#include "fmi2Functions.h"

#if defined(_WIN32)
#define CORE_API __declspec(dllexport)
#else
#define CORE_API __attribute__((visibility("default")))
#endif

/* The functions in the order of orchestrator.fmi.native.FUNCTIONS. */
typedef struct {
    void *component;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetRealInputDerivativesTYPE *set_input_derivatives;
    fmi2GetRealOutputDerivativesTYPE *get_output_derivatives;
    fmi2DoStepTYPE *do_step;
} CoreFmu;

/* Which fmi2Get/Set functions carry a transfer's or a reader's values
   (native.KIND_CODES): Real as double, Integer and Boolean as int. */
enum { KIND_REAL, KIND_INTEGER, KIND_BOOLEAN };

/* Outputs of one kind of one FMU read together. */
typedef struct {
    int fmu;
    int kind;
    int n;
    const fmi2ValueReference *vrs;
    void *values;
    double *derivatives; /* NULL when the source gives no output derivatives (or they are not Real) */
    const int *orders;
} CoreTransfer;

/* Inputs of one kind of one FMU set by one call: vrs[j] takes the value
   index[j] of transfer source[j], as factor[j] * value + offset[j] when
   factor is not NULL (Real only). whole >= 0: the inputs take the first n
   values of that transfer unchanged, passed to the FMU from its own arrays
   (no scratch, no copy; source and index NULL). */
typedef struct {
    int fmu;
    int kind;
    int n;
    const fmi2ValueReference *vrs;
    int whole;
    const int *source;
    const int *index;
    int with_derivatives;
    void *values;        /* scratch, n of the kind (NULL with whole >= 0) */
    double *derivatives; /* scratch, n (NULL with whole >= 0) */
    const int *orders;   /* n ones */
    const double *factor; /* NULL: identity */
    const double *offset;
} CoreWrite;

/* Recorded variables of one kind of one FMU: vrs[j] goes to column columns[j]. */
typedef struct {
    int fmu;
    int kind;
    int n;
    const fmi2ValueReference *vrs;
    const int *columns;
    void *values;
} CoreReader;

/* Where a run stopped when a call failed. */
typedef struct {
    long step;
    int fmu;
    int call; /* 1 + the function's index in native.FUNCTIONS */
    int status;
} CoreFailure;

enum { CALL_GET_REAL = 1, CALL_SET_REAL, CALL_GET_INTEGER, CALL_SET_INTEGER, CALL_GET_BOOLEAN, CALL_SET_BOOLEAN,
       CALL_SET_DERIVATIVES, CALL_GET_DERIVATIVES, CALL_DO_STEP };
static const int GET_CALL[] = {CALL_GET_REAL, CALL_GET_INTEGER, CALL_GET_BOOLEAN};
static const int SET_CALL[] = {CALL_SET_REAL, CALL_SET_INTEGER, CALL_SET_BOOLEAN};

static fmi2Status get_values(const CoreFmu *fmu, int kind, const fmi2ValueReference *vrs, int n, void *values) {
    switch (kind) {
    case KIND_INTEGER: return fmu->get_integer(fmu->component, vrs, (size_t)n, values);
    case KIND_BOOLEAN: return fmu->get_boolean(fmu->component, vrs, (size_t)n, values);
    default: return fmu->get_real(fmu->component, vrs, (size_t)n, values);
    }
}

static fmi2Status set_values(const CoreFmu *fmu, int kind, const fmi2ValueReference *vrs, int n, const void *values) {
    switch (kind) {
    case KIND_INTEGER: return fmu->set_integer(fmu->component, vrs, (size_t)n, values);
    case KIND_BOOLEAN: return fmu->set_boolean(fmu->component, vrs, (size_t)n, values);
    default: return fmu->set_real(fmu->component, vrs, (size_t)n, values);
    }
}

static int failed(CoreFailure *f, long step, int fmu, int call, fmi2Status status) {
    f->step = step;
    f->fmu = fmu;
    f->call = call;
    f->status = (int)status;
    return 1;
}

static int read_outputs(const CoreFmu *fmus, const CoreTransfer *t, int derivatives, long k, CoreFailure *f) {
    const CoreFmu *src = &fmus[t->fmu];
    fmi2Status s = get_values(src, t->kind, t->vrs, t->n, t->values);
    if (s > fmi2Warning) return failed(f, k, t->fmu, GET_CALL[t->kind], s);
    if (derivatives && t->derivatives) {
        s = src->get_output_derivatives(src->component, t->vrs, (size_t)t->n, t->orders, t->derivatives);
        if (s > fmi2Warning) return failed(f, k, t->fmu, CALL_GET_DERIVATIVES, s);
    }
    return 0;
}

/* The write's values from the transfers into its scratch (scaled); derivatives alike, without the offset. */
static void gather(const CoreTransfer *transfers, const CoreWrite *g) {
    if (g->kind == KIND_REAL) {
        double *to = g->values;
        if (g->factor) /* tested once per write, not per value */
            for (int i = 0; i < g->n; i++)
                to[i] = g->factor[i] * ((const double *)transfers[g->source[i]].values)[g->index[i]] + g->offset[i];
        else
            for (int i = 0; i < g->n; i++) to[i] = ((const double *)transfers[g->source[i]].values)[g->index[i]];
    } else { /* fmi2Integer and fmi2Boolean are both int */
        int *to = g->values;
        for (int i = 0; i < g->n; i++) to[i] = ((const int *)transfers[g->source[i]].values)[g->index[i]];
    }
}

static void gather_derivatives(const CoreTransfer *transfers, const CoreWrite *g) {
    if (g->factor)
        for (int i = 0; i < g->n; i++)
            g->derivatives[i] = g->factor[i] * transfers[g->source[i]].derivatives[g->index[i]];
    else
        for (int i = 0; i < g->n; i++) g->derivatives[i] = transfers[g->source[i]].derivatives[g->index[i]];
}

static int write_inputs(const CoreFmu *fmus, const CoreTransfer *transfers, const CoreWrite *g, int derivatives,
                        long k, CoreFailure *f) {
    const CoreFmu *dst = &fmus[g->fmu];
    const CoreTransfer *whole = g->whole >= 0 ? &transfers[g->whole] : NULL;
    fmi2Status s;
    if (!whole) gather(transfers, g);
    s = set_values(dst, g->kind, g->vrs, g->n, whole ? whole->values : g->values);
    if (s > fmi2Warning) return failed(f, k, g->fmu, SET_CALL[g->kind], s);
    if (derivatives && g->with_derivatives) {
        if (!whole) gather_derivatives(transfers, g);
        s = dst->set_input_derivatives(dst->component, g->vrs, (size_t)g->n, g->orders,
                                       whole ? whole->derivatives : g->derivatives);
        if (s > fmi2Warning) return failed(f, k, g->fmu, CALL_SET_DERIVATIVES, s);
    }
    return 0;
}

/* One communication point: the reads and writes in the order of `calls`
   (Python's master._calls): call j >= 0 reads transfer j, call -1 - j makes
   write j. Ordered or Jacobi is only that order. */
static int propagate(const CoreFmu *fmus, const CoreTransfer *transfers, const CoreWrite *writes, const int *calls,
                     int n_calls, int derivatives, long k, CoreFailure *f) {
    for (int j = 0; j < n_calls; j++) {
        int c = calls[j];
        if (c >= 0 ? read_outputs(fmus, &transfers[c], derivatives, k, f)
                   : write_inputs(fmus, transfers, &writes[-1 - c], derivatives, k, f))
            return 1;
    }
    return 0;
}

/*
 * Communication points k_begin <= k < k_end of a run of n_steps steps from
 * t0 with step h: at each, propagate, record row k - first_record of `out`
 * (n_columns wide) when k >= first_record, and step every FMU unless k is
 * the last point. Returns 0, or 1 with `failure` filled in.
 */
CORE_API int cosim_run(const CoreFmu *fmus, int n_fmus, const CoreTransfer *transfers, const CoreWrite *writes,
                       const int *calls, int n_calls, const CoreReader *readers, int n_readers, int derivatives,
                       double t0, double h, long n_steps, long first_record, long k_begin, long k_end, double *out,
                       int n_columns, CoreFailure *failure) {
    for (long k = k_begin; k < k_end; k++) {
        double t = t0 + (double)k * h;
        if (propagate(fmus, transfers, writes, calls, n_calls, derivatives, k, failure)) return 1;
        if (k >= first_record) {
            double *row = out + (size_t)(k - first_record) * (size_t)n_columns;
            for (int j = 0; j < n_readers; j++) {
                const CoreReader *r = &readers[j];
                const CoreFmu *src = &fmus[r->fmu];
                fmi2Status s = get_values(src, r->kind, r->vrs, r->n, r->values);
                if (s > fmi2Warning) return failed(failure, k, r->fmu, GET_CALL[r->kind], s);
                if (r->kind == KIND_REAL)
                    for (int i = 0; i < r->n; i++) row[r->columns[i]] = ((const double *)r->values)[i];
                else /* an int is exact as a double */
                    for (int i = 0; i < r->n; i++) row[r->columns[i]] = (double)((const int *)r->values)[i];
            }
        }
        if (k == n_steps) break;
        for (int j = 0; j < n_fmus; j++) {
            fmi2Status s = fmus[j].do_step(fmus[j].component, t, h, fmi2True);
            if (s > fmi2Warning) return failed(failure, k, j, CALL_DO_STEP, s);
        }
    }
    return 0;
}
