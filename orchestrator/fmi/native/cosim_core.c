/*
 * The master loop of orchestrator.fmi.master in C, for FMUs that Python has
 * already instantiated and initialised. Python compiles one communication
 * point into a flat list of FMI calls (orchestrator.fmi.native.plan), each
 * with its arguments and what to report should it fail; this loop makes those
 * calls in that order, the same calls as the Python master, so the results
 * are the same to the last bit, without the interpreter's cost per call.
 */
#include <stddef.h>
#include "fmi2Functions.h"

#if defined(_WIN32)
#define CORE_API __declspec(dllexport)
#else
#define CORE_API __attribute__((visibility("default")))
#endif

/* fmi2Get/Set of every kind, called through one type: they differ only in
   the type the values point to, and the ABIs FMI runs on pass every object
   pointer alike. */
typedef fmi2Status CoreValuesCall(fmi2Component, const fmi2ValueReference *, size_t, void *);
/* fmi2GetRealOutputDerivatives and fmi2SetRealInputDerivatives */
typedef fmi2Status CoreRatesCall(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *, fmi2Real *);

/* How a set's values are put together from the values read: to[j] = *sources[j],
   scaled as factor[j] * value + offset[j] (values) or factor[j] * rate (derivatives). */
enum { GATHER_REALS, GATHER_INTEGERS, GATHER_SCALED_VALUES, GATHER_SCALED_RATES };

typedef struct {
    int how;
    int n;
    const void *const *sources; /* n pointers into the arrays the reads fill */
    void *to;
    const fmi2Real *factor;
    const fmi2Real *offset;
} CoreGather;

/* One FMI call as Python describes it: function(component, vrs, n, values),
   or function(component, vrs, n, orders, values) for a derivatives call; a
   set whose values are not one read's arrays as they are gathers them first. */
typedef struct {
    void (*function)(void);
    fmi2Component component;
    const fmi2ValueReference *vrs;
    size_t n;
    void *values;
    const fmi2Integer *orders; /* NULL: not a derivatives call */
    const CoreGather *gather;  /* NULL: none */
    int fmu;                   /* CoreFailure's fmu and call when it fails */
    int code;
} CoreCall;

/* A call as the loop makes it, every one alike, so that the loop tests
   nothing but its status: function(context, vrs, n, values). */
typedef struct {
    CoreValuesCall *function;
    fmi2Component context;
    const fmi2ValueReference *vrs;
    size_t n;
    void *values;
} CoreOp;

typedef struct {
    fmi2DoStepTYPE *do_step;
    fmi2Component component;
    int code; /* CoreFailure.call; its fmu is its index */
} CoreStep;

/* A recorded value and its column: row[column] = *source. */
typedef struct {
    const fmi2Real *source;
    int column;
} CoreRecordedReal;

typedef struct {
    const fmi2Integer *source; /* fmi2Integer and fmi2Boolean are both int */
    int column;
} CoreRecordedInteger;

/* calls[0 .. n_propagate) pass outputs to inputs; the n_record after them read
   the recorded values, which reals and integers then put into the row. ops
   has room for every call: cosim_run links them into it. */
typedef struct {
    const CoreCall *calls;
    int n_propagate;
    int n_record;
    CoreOp *ops;
    const CoreRecordedReal *reals;
    int n_reals;
    const CoreRecordedInteger *integers;
    int n_integers;
    const CoreStep *steps;
    int n_fmus;
} CorePlan;

/* Where a run stopped when a call failed. */
typedef struct {
    long step;
    int fmu;
    int call;
    int status;
} CoreFailure;

static void gather(const CoreGather *g) {
    const int n = g->n; /* read once: as far as the compiler knows, an int store may change it */
    const void *const *from = g->sources;
    fmi2Real *to = g->to;
    if (g->how == GATHER_REALS)
        for (int i = 0; i < n; i++) to[i] = *(const fmi2Real *)from[i];
    else if (g->how == GATHER_INTEGERS)
        for (int i = 0; i < n; i++) ((fmi2Integer *)g->to)[i] = *(const fmi2Integer *)from[i];
    else if (g->how == GATHER_SCALED_VALUES)
        for (int i = 0; i < n; i++) to[i] = g->factor[i] * *(const fmi2Real *)from[i] + g->offset[i];
    else /* GATHER_SCALED_RATES; no offset: adding 0.0 would turn -0.0 into 0.0 */
        for (int i = 0; i < n; i++) to[i] = g->factor[i] * *(const fmi2Real *)from[i];
}

/* A derivatives call as an op: its context is its CoreCall. */
static fmi2Status make_rates_call(fmi2Component context, const fmi2ValueReference *vrs, size_t n, void *values) {
    const CoreCall *c = context;
    return ((CoreRatesCall *)c->function)(c->component, vrs, n, c->orders, values);
}

/* A set that first gathers its values (or their derivatives), as an op alike. */
static fmi2Status make_gathered_call(fmi2Component context, const fmi2ValueReference *vrs, size_t n, void *values) {
    const CoreCall *c = context;
    gather(c->gather);
    if (c->orders) return make_rates_call(context, vrs, n, values);
    return ((CoreValuesCall *)c->function)(c->component, vrs, n, values);
}

/* The calls as ops: a get or set of values in their own arrays is called directly. */
static void link_ops(const CoreCall *calls, int n, CoreOp *ops) {
    for (int j = 0; j < n; j++) {
        const CoreCall *c = &calls[j];
        if (c->gather)
            ops[j] = (CoreOp){make_gathered_call, (fmi2Component)c, c->vrs, c->n, c->values};
        else if (c->orders)
            ops[j] = (CoreOp){make_rates_call, (fmi2Component)c, c->vrs, c->n, c->values};
        else
            ops[j] = (CoreOp){(CoreValuesCall *)c->function, c->component, c->vrs, c->n, c->values};
    }
}

static int failed(CoreFailure *f, long step, int fmu, int call, fmi2Status status) {
    f->step = step;
    f->fmu = fmu;
    f->call = call;
    f->status = (int)status;
    return 1;
}

/*
 * Communication points k_begin <= k < k_end of a run of n_steps steps from
 * t0 with step h: at each, propagate, record row k - first_record of `out`
 * (n_columns wide) when k >= first_record, and step every FMU unless k is
 * the last point. Returns 0, or 1 with `failure` filled in.
 */
CORE_API int cosim_run(const CorePlan *plan, double t0, double h, long n_steps, long first_record, long k_begin,
                       long k_end, double *out, int n_columns, CoreFailure *failure) {
    CoreOp *const ops = plan->ops;
    const CoreOp *const propagation_end = ops + plan->n_propagate, *const record_end = propagation_end + plan->n_record;
    const CoreStep *const steps_end = plan->steps + plan->n_fmus;
    link_ops(plan->calls, plan->n_propagate + plan->n_record, ops); /* a few ops, once per run of many points */
    for (long k = k_begin; k < k_end; k++) {
        int records = k >= first_record;
        for (const CoreOp *op = ops; op < (records ? record_end : propagation_end); op++) {
            fmi2Status s = op->function(op->context, op->vrs, op->n, op->values);
            if (s > fmi2Warning) return failed(failure, k, plan->calls[op - ops].fmu, plan->calls[op - ops].code, s);
        }
        if (records) {
            double *row = out + (size_t)(k - first_record) * (size_t)n_columns;
            for (int j = 0; j < plan->n_reals; j++) row[plan->reals[j].column] = *plan->reals[j].source;
            for (int j = 0; j < plan->n_integers; j++) /* an int is exact as a double */
                row[plan->integers[j].column] = (double)*plan->integers[j].source;
        }
        if (k == n_steps) break;
        double t = t0 + (double)k * h;
        for (const CoreStep *step = plan->steps; step < steps_end; step++) {
            fmi2Status s = step->do_step(step->component, t, h, fmi2True);
            if (s > fmi2Warning) return failed(failure, k, (int)(step - plan->steps), step->code, s);
        }
    }
    return 0;
}
