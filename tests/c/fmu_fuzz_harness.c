/*
 * FMI 2.0 Co-Simulation and Model Exchange fuzz and simulation driver for every FMU of the project,
 * driven by tests/test_fmu_fuzz.py (fuzz mode, built with ASan + UBSan) and
 * tests/test_fmu_valgrind.py (simulate mode, built plain -g -O1, run under
 * valgrind memcheck).
 *
 *   fmu_fuzz_harness fuzz SEED CALLS JOBS DESC...   random legal and illegal call
 *       sequences, CALLS FMI calls per FMU (the last quarter on Model Exchange
 *       instances); each FMU in a forked child, JOBS at a time. Prints one line per FMU, then a total line:
 *         fmu NAME calls=N ok=N warning=N discard=N error=N refusals=N violations=N crashes=0
 *         total fmus=N calls=N ok=N refusals=N violations=N crashes=N
 *       exit status 0 only when every child exited 0 (no violation, no crash).
 *   fmu_fuzz_harness simulate DESC                  one full, valid life cycle of
 *       the FMU (two instances, steps, get/set/serialise state, reset, terminate;
 *       then a Model Exchange instance integrated with explicit Euler),
 *       checking results; prints "simulate NAME calls=N ok" and exits 0.
 *
 * DESC is a description file written by the test from the FMU's modelDescription.xml:
 *   name NAME / guid GUID / lib PATH / maxorder N / interp 0|1 / category NAME
 *   states NX / indicators NZ (Model Exchange: continuous states, event indicators)
 *   var VR KIND CAUSALITY VARIABILITY HASMIN MIN HASMAX MAX START NAME
 * KIND is R, I (Integer and Enumeration), B or S. Nothing here knows any model:
 * the only name the harness relies on is the runtime's convention that a model
 * with states has a Real parameter "integrator_step".
 *
 * Invariants checked while fuzzing (a breach is a "violation", printed with
 * the last calls made):
 *  - a call that the FMI 2.0 state machine does not allow in the current
 *    state returns fmi2Error; afterwards the instance is in the error state and
 *    refuses everything but fmi2Reset, fmi2FreeInstance, the getters and the
 *    FMU state functions;
 *  - every fmi2Error/fmi2Discard return logs a line during the call, naming the
 *    call or a variable; every log message has a declared category, the
 *    instance name, and no unescaped '%';
 *  - argument errors (NULL arrays with n > 0, unknown value references, a
 *    variable that cannot be set, a non-finite input, bad step sizes, a wrong
 *    communication point, truncated/extended/foreign FMU states, wrong GUID,
 *    missing callbacks, empty name) are refused;
 *  - a parameter outside its bounds (or NaN/Inf) makes initialisation fail;
 *  - after a successful step no Real output is handed out NaN or infinite:
 *    reading the outputs gives finite values, or fmi2Error with a log line
 *    saying which one is not a finite number (the FMU refuses it when read);
 *  - a state restored into another instance continues bit-identically;
 *  - every byte the FMU allocated is freed once its instances and states are.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/common_interface_defs.h>
#define HAVE_SANITIZER 1
#else
#define HAVE_SANITIZER 0
#endif

/* ------------------------------------------------------------------ */
/* Description of one FMU.                                             */

enum { C_PARAMETER, C_CALCULATED, C_INPUT, C_OUTPUT, C_LOCAL, C_OTHER };
enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS };

typedef struct {
    unsigned vr;
    char kind; /* R I B S */
    int causality, variability;
    int has_min, has_max;
    double min, max, start;
    char name[96];
} Var;

typedef struct {
    char name[96], guid[128], lib[4096];
    int max_order, interp;
    int n_states, n_indicators; /* Model Exchange: numberOfContinuousStates, numberOfEventIndicators */
    char categories[16][64];
    int n_categories;
    Var *vars;
    int n_vars;
    int step_var; /* index of integrator_step, -1 */
    unsigned max_vr;
    void *dl;
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
    fmi2EnterEventModeTYPE *EnterEventMode;
    fmi2NewDiscreteStatesTYPE *NewDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi2SetTimeTYPE *SetTime;
    fmi2SetContinuousStatesTYPE *SetContinuousStates;
    fmi2GetDerivativesTYPE *GetDerivatives;
    fmi2GetEventIndicatorsTYPE *GetEventIndicators;
    fmi2GetContinuousStatesTYPE *GetContinuousStates;
    fmi2GetNominalsOfContinuousStatesTYPE *GetNominalsOfContinuousStates;
} Fmu;

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmu_fuzz_harness: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(64);
}

static void copy_text(char *dst, size_t size, const char *src) {
    size_t n = strlen(src);
    if (n >= size) n = size - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

static int parse_causality(const char *s) {
    if (!strcmp(s, "parameter")) return C_PARAMETER;
    if (!strcmp(s, "calculatedParameter")) return C_CALCULATED;
    if (!strcmp(s, "input")) return C_INPUT;
    if (!strcmp(s, "output")) return C_OUTPUT;
    if (!strcmp(s, "local")) return C_LOCAL;
    return C_OTHER;
}

static int parse_variability(const char *s) {
    if (!strcmp(s, "constant")) return V_CONSTANT;
    if (!strcmp(s, "fixed")) return V_FIXED;
    if (!strcmp(s, "tunable")) return V_TUNABLE;
    if (!strcmp(s, "discrete")) return V_DISCRETE;
    return V_CONTINUOUS;
}

static void load_description(Fmu *f, const char *path) {
    FILE *in = fopen(path, "r");
    char line[8192];
    int cap = 0;
    if (!in) die("cannot open %s: %s", path, strerror(errno));
    memset(f, 0, sizeof *f);
    f->step_var = -1;
    while (fgets(line, sizeof line, in)) {
        char key[32], a[4096];
        line[strcspn(line, "\n")] = '\0';
        if (sscanf(line, "%31s", key) != 1) continue;
        if (!strcmp(key, "var")) {
            Var v;
            char kind[8], caus[32], variab[32], start[64];
            memset(&v, 0, sizeof v);
            if (sscanf(line, "var %u %7s %31s %31s %d %lf %d %lf %63s %95s", &v.vr, kind, caus, variab, &v.has_min,
                       &v.min, &v.has_max, &v.max, start, v.name) != 10)
                die("%s: bad line '%s'", path, line);
            v.kind = kind[0];
            v.causality = parse_causality(caus);
            v.variability = parse_variability(variab);
            v.start = strcmp(start, "-") ? strtod(start, NULL) : 0.0;
            if (f->n_vars == cap) {
                cap = cap ? 2 * cap : 64;
                f->vars = realloc(f->vars, (size_t)cap * sizeof *f->vars);
                if (!f->vars) die("out of memory");
            }
            if (!strcmp(v.name, "integrator_step") && v.kind == 'R' && v.causality == C_PARAMETER)
                f->step_var = f->n_vars;
            if (v.vr > f->max_vr) f->max_vr = v.vr;
            f->vars[f->n_vars++] = v;
        } else if (sscanf(line, "%*s %4095[^\n]", a) == 1) {
            if (!strcmp(key, "name")) copy_text(f->name, sizeof f->name, a);
            else if (!strcmp(key, "guid")) copy_text(f->guid, sizeof f->guid, a);
            else if (!strcmp(key, "lib")) copy_text(f->lib, sizeof f->lib, a);
            else if (!strcmp(key, "maxorder")) f->max_order = atoi(a);
            else if (!strcmp(key, "interp")) f->interp = atoi(a);
            else if (!strcmp(key, "states")) f->n_states = atoi(a);
            else if (!strcmp(key, "indicators")) f->n_indicators = atoi(a);
            else if (!strcmp(key, "category") && f->n_categories < 16)
                copy_text(f->categories[f->n_categories++], 64, a);
        }
    }
    fclose(in);
    if (!f->name[0] || !f->guid[0] || !f->lib[0] || !f->n_vars) die("%s: incomplete description", path);
}

#define LOAD(sym)                                                                     \
    do {                                                                              \
        *(void **)(&f->sym) = dlsym(f->dl, "fmi2" #sym);                              \
        if (!f->sym) die("%s: fmi2" #sym " is not exported by %s", f->name, f->lib);  \
    } while (0)

static void load_library(Fmu *f) {
    f->dl = dlopen(f->lib, RTLD_NOW | RTLD_LOCAL);
    if (!f->dl) die("dlopen %s: %s", f->lib, dlerror());
    LOAD(GetTypesPlatform); LOAD(GetVersion); LOAD(SetDebugLogging); LOAD(Instantiate); LOAD(FreeInstance);
    LOAD(SetupExperiment); LOAD(EnterInitializationMode); LOAD(ExitInitializationMode); LOAD(Terminate);
    LOAD(Reset); LOAD(GetReal); LOAD(GetInteger); LOAD(GetBoolean); LOAD(GetString); LOAD(SetReal);
    LOAD(SetInteger); LOAD(SetBoolean); LOAD(SetString); LOAD(GetFMUstate); LOAD(SetFMUstate);
    LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize); LOAD(SerializeFMUstate); LOAD(DeSerializeFMUstate);
    LOAD(GetDirectionalDerivative); LOAD(SetRealInputDerivatives); LOAD(GetRealOutputDerivatives);
    LOAD(DoStep); LOAD(CancelStep); LOAD(GetStatus); LOAD(GetRealStatus); LOAD(GetIntegerStatus);
    LOAD(GetBooleanStatus); LOAD(GetStringStatus); LOAD(EnterEventMode); LOAD(NewDiscreteStates);
    LOAD(EnterContinuousTimeMode); LOAD(CompletedIntegratorStep); LOAD(SetTime); LOAD(SetContinuousStates);
    LOAD(GetDerivatives); LOAD(GetEventIndicators); LOAD(GetContinuousStates);
    LOAD(GetNominalsOfContinuousStates);
}

/* ------------------------------------------------------------------ */
/* Random numbers: splitmix64, deterministic from the seed.            */

static uint64_t rng_state;

static uint64_t rnd64(void) {
    uint64_t z = (rng_state += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}
static unsigned rnd(unsigned n) { return n ? (unsigned)(rnd64() % n) : 0; }
static double rnd_unit(void) { return (double)(rnd64() >> 11) * (1.0 / 9007199254740992.0); }
static int chance(unsigned per_mille) { return rnd(1000) < per_mille; }

static uint64_t hash_text(const char *s) {
    uint64_t h = 14695981039346656037ULL;
    for (; *s; s++) h = (h ^ (unsigned char)*s) * 1099511628211ULL;
    return h;
}

/* ------------------------------------------------------------------ */
/* Memory callbacks: counted, capped, and able to fail on demand.       */

#define ALLOC_HEADER 16
#define ALLOC_CAP_ONE ((size_t)1 << 20)   /* one allocation: beyond this, refuse */
#define ALLOC_CAP_LIVE ((size_t)96 << 20) /* everything live at once */

static size_t g_live_bytes, g_live_blocks, g_allocs;
static unsigned g_fail_per_mille; /* per call: chance that an allocation fails */
static int g_alloc_refused;       /* an allocation was refused during the current call */

static void *cb_allocate(size_t n, size_t size) {
    unsigned char *b;
    size_t bytes;
    g_allocs++;
    if (n == 0 || size == 0) { /* the standard allows either answer; give a unique block */
        n = 1;
        size = 1;
    }
    if (n > ALLOC_CAP_ONE / size || n * size > ALLOC_CAP_ONE || g_live_bytes + n * size > ALLOC_CAP_LIVE ||
        (g_fail_per_mille && chance(g_fail_per_mille))) {
        g_alloc_refused = 1;
        return NULL;
    }
    bytes = n * size;
    b = calloc(1, bytes + ALLOC_HEADER);
    if (!b) {
        g_alloc_refused = 1;
        return NULL;
    }
    memcpy(b, &bytes, sizeof bytes);
    g_live_bytes += bytes;
    g_live_blocks++;
    return b + ALLOC_HEADER;
}

static void cb_free(void *p) {
    unsigned char *b;
    size_t bytes;
    if (!p) return;
    b = (unsigned char *)p - ALLOC_HEADER;
    memcpy(&bytes, b, sizeof bytes);
    g_live_bytes -= bytes;
    g_live_blocks--;
    free(b);
}

/* ------------------------------------------------------------------ */
/* Logger: captures what is said during the current call.              */

typedef struct {
    char name[128];
} Env;

static struct {
    int count;
    int errors;  /* messages with status fmi2Error or worse */
    int refusal_logged; /* messages with status >= fmi2Discard */
    char text[8192];
    size_t len;
    const Env *expect_env;
    const char *expect_name;
    const Fmu *fmu;
    int bad; /* a malformed message */
    char bad_reason[256];
} g_log;

static void cb_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                      fmi2String message, ...) {
    size_t n;
    g_log.count++;
    if (status >= fmi2Discard) g_log.refusal_logged++;
    if (status >= fmi2Error) g_log.errors++;
    if (!instance || !category || !message) {
        g_log.bad = 1;
        snprintf(g_log.bad_reason, sizeof g_log.bad_reason, "logger called with a NULL instance name, category or message");
        return;
    }
    if (g_log.expect_env && env != (fmi2ComponentEnvironment)g_log.expect_env && !g_log.bad) {
        g_log.bad = 1;
        snprintf(g_log.bad_reason, sizeof g_log.bad_reason, "logger called with another componentEnvironment");
    }
    if (g_log.expect_name && strcmp(instance, g_log.expect_name) && !g_log.bad) {
        g_log.bad = 1;
        snprintf(g_log.bad_reason, sizeof g_log.bad_reason, "logger called with instance name '%.60s', expected '%.60s'",
                 instance, g_log.expect_name);
    }
    if (g_log.fmu && g_log.fmu->n_categories) {
        int known = 0;
        for (int k = 0; k < g_log.fmu->n_categories; k++) known |= !strcmp(category, g_log.fmu->categories[k]);
        if (!known && !g_log.bad) {
            g_log.bad = 1;
            snprintf(g_log.bad_reason, sizeof g_log.bad_reason, "log category '%.60s' is not declared", category);
        }
    }
    /* The message reaches us as a format: every '%' must be "%%". */
    for (const char *p = message; *p; p++) {
        if (*p == '%') {
            if (p[1] != '%') {
                if (!g_log.bad) {
                    g_log.bad = 1;
                    snprintf(g_log.bad_reason, sizeof g_log.bad_reason, "unescaped '%%' in log message '%.120s'", message);
                }
                break;
            }
            p++;
        }
    }
    n = strlen(message);
    if (g_log.len + n + 2 < sizeof g_log.text) {
        memcpy(g_log.text + g_log.len, message, n);
        g_log.len += n;
        g_log.text[g_log.len++] = '\n';
        g_log.text[g_log.len] = '\0';
    }
}

/* ------------------------------------------------------------------ */
/* The call trace: the last calls, printed with a violation or a crash. */

typedef struct {
    const char *call;
    int inst;
    int status;
    double a, b;
    long n;
    char note[48];
} TraceEntry;

#define TRACE_LEN 48
static TraceEntry g_trace[TRACE_LEN];
static unsigned long g_trace_pos;
static char g_current_fmu_name[128];
static const char *g_current_fmu = g_current_fmu_name;

static void trace_dump(FILE *out) {
    unsigned long first = g_trace_pos > TRACE_LEN ? g_trace_pos - TRACE_LEN : 0;
    fprintf(out, "  last calls on %s (oldest first; inst -1 = no instance):\n", g_current_fmu);
    for (unsigned long k = first; k < g_trace_pos; k++) {
        const TraceEntry *e = &g_trace[k % TRACE_LEN];
        fprintf(out, "   #%lu %s inst=%d a=%.17g b=%.17g n=%ld %s -> %d\n", k, e->call, e->inst, e->a, e->b, e->n,
                e->note, e->status);
    }
}

#if HAVE_SANITIZER
static void on_sanitizer_death(void) { trace_dump(stderr); }
#endif

static TraceEntry *trace_add(const char *call, int inst, double a, double b, long n, const char *note) {
    TraceEntry *e = &g_trace[g_trace_pos++ % TRACE_LEN];
    e->call = call;
    e->inst = inst;
    e->status = -1;
    e->a = a;
    e->b = b;
    e->n = n;
    snprintf(e->note, sizeof e->note, "%s", note ? note : "");
    return e;
}

/* ------------------------------------------------------------------ */
/* Statistics and violations.                                          */

static struct {
    unsigned long calls, ok, warning, discard, error, fatal, pending, null_instance, violations;
    unsigned long steps, twins, restores;
    unsigned long me_calls, me_steps, me_events; /* Model Exchange: calls, completed integrator steps, event updates */
} g_stats;

static void violation(const char *fmt, ...) {
    va_list ap;
    g_stats.violations++;
    if (g_stats.violations > 200) return;
    va_start(ap, fmt);
    fprintf(stderr, "VIOLATION [%s]: ", g_current_fmu);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    if (g_stats.violations > 12) return;
    if (g_log.len) fprintf(stderr, "  log of the last call:\n%s", g_log.text);
    trace_dump(stderr);
}

/* ------------------------------------------------------------------ */
/* Instances and their shadow of the FMI state machine.                */

enum { S_UNKNOWN = 0, S_INST = 1, S_INIT = 2, S_STEP = 4, S_TERM = 8, S_ERR = 16, S_EVENT = 32, S_CT = 64 };
#define S_ANY (S_INST | S_INIT | S_STEP | S_TERM | S_ERR)

/* The standard's table (FMI 2.0, 4.2.4) as this harness reads it; the
   step-failed/canceled states are never entered by these FMUs. */
enum {
    LG_DEBUG = S_ANY,
    LG_SETUP = S_INST,
    LG_ENTER = S_INST,
    LG_EXIT = S_INIT,
    LG_TERMINATE = S_STEP,
    LG_RESET = S_ANY,
    LG_GET = S_INIT | S_STEP | S_TERM | S_ERR,
    LG_SET = S_INST | S_INIT | S_STEP, /* further restricted per variable */
    LG_STATE = S_ANY,
    LG_INPUT_DER = S_INST | S_INIT | S_STEP,
    LG_OUTPUT_DER = S_STEP | S_TERM | S_ERR,
    LG_DO_STEP = S_STEP,
    LG_STATUS = S_STEP | S_TERM,
    LG_NEVER = 0
};

typedef struct {
    int lifecycle;
    int values_known;    /* bad[] below reflects what the instance holds */
    unsigned char *bad;  /* per variable: a value that initialisation must refuse */
    double step;         /* integrator_step as set */
    double time;
    int time_known;
    int stop_defined;
    int stop_known;      /* stop_defined and stop reflect the instance */
    double stop;
} Shadow;

typedef struct {
    const Fmu *fmu;
    int fmu_index;
    fmi2Component c;
    Env env;
    fmi2CallbackFunctions cb;
    Shadow sh;
    int chaos;          /* 1: random arguments often; 0: mostly valid runs */
    unsigned fail_alloc; /* per mille allocation failures during its calls */
    int id;
} Inst;

typedef struct {
    fmi2FMUstate state;
    Inst *owner;
    int fmu_index;
    int known;  /* sh below describes it */
    int empty;  /* a call that was to fill it failed */
    Shadow sh;
} SavedState;

typedef struct {
    unsigned char *bytes;
    size_t size;
    int fmu_index;
    int known;
    Shadow sh;
} Buffer;

#define MAX_INST 4
#define MAX_STATES 24
#define MAX_BUFFERS 12

typedef struct {
    Fmu *fmus;
    int n_fmus;
    int primary;
    Inst *inst[MAX_INST];
    int n_inst;
    Inst *foreign;
    SavedState states[MAX_STATES];
    int n_states;
    Buffer buffers[MAX_BUFFERS];
    int n_buffers;
    int next_id;
    char csv_path[256];
    char empty_path[256];
} Ctx;

static void shadow_init(Shadow *s, const Fmu *f) {
    if (!s->bad) {
        s->bad = calloc((size_t)f->n_vars + 1, 1);
        if (!s->bad) die("out of memory");
    } else
        memset(s->bad, 0, (size_t)f->n_vars + 1);
    s->lifecycle = S_INST;
    s->values_known = 1;
    s->step = f->step_var >= 0 ? f->vars[f->step_var].start : 1e-3;
    s->time = 0.0;
    s->time_known = 1;
    s->stop_defined = 0;
    s->stop_known = 1;
    s->stop = 0.0;
}

static void shadow_copy(Shadow *dst, const Shadow *src, const Fmu *f) {
    unsigned char *keep = dst->bad;
    if (!keep) {
        keep = calloc((size_t)f->n_vars + 1, 1);
        if (!keep) die("out of memory");
    }
    *dst = *src;
    dst->bad = keep;
    memcpy(dst->bad, src->bad, (size_t)f->n_vars + 1);
}

static void shadow_unknown(Shadow *s) {
    s->lifecycle = S_UNKNOWN;
    s->values_known = 0;
    s->time_known = 0;
    s->stop_known = 0;
    s->stop_defined = 0;
}

static int any_bad(const Shadow *s, const Fmu *f) {
    for (int k = 0; k < f->n_vars; k++)
        if (s->bad[k]) return 1;
    return 0;
}

/* ------------------------------------------------------------------ */
/* Around every FMI call.                                              */

static void begin(const Fmu *f, const Inst *in) {
    g_log.count = g_log.errors = g_log.refusal_logged = 0;
    g_log.len = 0;
    g_log.text[0] = '\0';
    g_log.bad = 0;
    g_log.expect_env = in ? &in->env : NULL;
    g_log.expect_name = in ? in->env.name : NULL;
    g_log.fmu = f;
    g_fail_per_mille = in ? in->fail_alloc : 0;
    g_alloc_refused = 0;
}

/* A refusal names the call or one of the model's variables. */
static int log_names(const Fmu *f, const char *call) {
    if (strstr(g_log.text, call)) return 1;
    for (int k = 0; k < f->n_vars; k++) {
        const char *hit = strstr(g_log.text, f->vars[k].name);
        size_t n = strlen(f->vars[k].name);
        for (; hit; hit = strstr(hit + 1, f->vars[k].name)) {
            int left = hit == g_log.text || !(hit[-1] == '_' || (hit[-1] >= 'A' && hit[-1] <= 'Z') ||
                                                (hit[-1] >= 'a' && hit[-1] <= 'z') || (hit[-1] >= '0' && hit[-1] <= '9'));
            char r = hit[n];
            int right = !(r == '_' || (r >= 'A' && r <= 'Z') || (r >= 'a' && r <= 'z') || (r >= '0' && r <= '9'));
            if (left && right) return 1;
        }
    }
    return 0;
}

/* Book-keeping and the checks every call gets. legal: the call is allowed
   in the instance's known state (-1: not known). */
static fmi2Status end(const Fmu *f, Inst *in, const char *call, fmi2Status st, TraceEntry *e) {
    e->status = (int)st;
    g_stats.calls++;
    switch (st) {
    case fmi2OK: g_stats.ok++; break;
    case fmi2Warning: g_stats.warning++; break;
    case fmi2Discard: g_stats.discard++; break;
    case fmi2Error: g_stats.error++; break;
    case fmi2Fatal: g_stats.fatal++; break;
    case fmi2Pending: g_stats.pending++; break;
    default: violation("%s returned %d, not an fmi2Status", call, (int)st); return st;
    }
    if (g_log.bad) violation("%s: %s", call, g_log.bad_reason);
    if (st == fmi2Fatal || st == fmi2Pending) violation("%s returned %s", call, st == fmi2Fatal ? "fmi2Fatal" : "fmi2Pending");
    if (in && (st == fmi2Error || st == fmi2Discard)) {
        if (!g_log.refusal_logged)
            violation("%s returned %s without logging a line", call, st == fmi2Error ? "fmi2Error" : "fmi2Discard");
        else if (!log_names(f, call))
            violation("%s was refused with a log line that names neither the call nor a variable", call);
        if (st == fmi2Error) {
            in->sh.lifecycle = S_ERR;
            in->sh.values_known = 0;
        }
    }
    return st;
}

#define CALL(in, name, note, a, b, n, expr)                                                     \
    ({                                                                                          \
        TraceEntry *e_ = trace_add(name, (in) ? (in)->id : -1, (a), (b), (long)(n), (note));   \
        begin(f, (in));                                                                         \
        fmi2Status st_ = (expr);                                                                \
        end(f, (in), name, st_, e_);                                                            \
    })

/* The call is illegal in the known state: it must be refused. */
static void expect_refused(const Inst *in, const char *call, fmi2Status st, int legal) {
    if (in->sh.lifecycle == S_UNKNOWN) return;
    if (!(in->sh.lifecycle & legal) && st != fmi2Error)
        violation("%s in shadow state %d (not allowed there) returned %d, not fmi2Error", call, in->sh.lifecycle, (int)st);
}

static int legal_now(const Inst *in, int legal) { return in->sh.lifecycle != S_UNKNOWN && (in->sh.lifecycle & legal); }

/* ------------------------------------------------------------------ */
/* Values.                                                             */

static int settable_in(const Var *v, int lifecycle) {
    if (v->causality == C_INPUT) return (lifecycle & (S_INST | S_INIT | S_STEP)) != 0;
    if (v->causality == C_PARAMETER && v->variability != V_CONSTANT) {
        if (v->variability == V_TUNABLE) return (lifecycle & (S_INST | S_INIT | S_STEP)) != 0;
        return (lifecycle & (S_INST | S_INIT)) != 0;
    }
    return 0;
}

static int is_bad(const Fmu *f, int k, double value) {
    const Var *v = &f->vars[k];
    if (v->kind == 'S' || v->kind == 'B') return 0;
    if (!isfinite(value)) return 1;
    if (v->has_min && value < v->min) return 1;
    if (v->has_max && value > v->max) return 1;
    if (k == f->step_var && !(value > 0.0)) return 1;
    return 0;
}

/* A value for a Real: the start, one inside the bounds, or one that is not. */
static double real_value(const Var *v, int chaos) {
    unsigned pick = rnd(1000);
    double lo = v->has_min ? v->min : -1e6, hi = v->has_max ? v->max : 1e6;
    if (pick < (chaos ? 250u : 550u)) return v->start;
    if (pick < (chaos ? 550u : 930u)) {
        if (lo > 0.0 && hi > lo) return lo * pow(hi / lo, rnd_unit()); /* log-uniform */
        if (v->start != 0.0 && chance(500)) return v->start * (0.5 + rnd_unit());
        return lo + (hi - lo) * rnd_unit();
    }
    switch (rnd(16)) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return -fabs(v->start) - 1.0;
    case 4: return 0.0;
    case 5: return -0.0;
    case 6: return 1e300;
    case 7: return -1e300;
    case 8: return DBL_MAX;
    case 9: return 5e-324;
    case 10: return v->has_min ? nextafter(v->min, -INFINITY) : -DBL_MAX;
    case 11: return v->has_max ? nextafter(v->max, INFINITY) : DBL_MAX;
    case 12: return v->has_min ? v->min : -1e30;
    case 13: return v->has_max ? v->max : 1e30;
    case 14: return -1.0;
    default: return (rnd_unit() - 0.5) * pow(10.0, (double)rnd(40) - 20.0);
    }
}

static int int_value(const Var *v, int chaos) {
    unsigned pick = rnd(1000);
    double lo = v->has_min ? v->min : -100, hi = v->has_max ? v->max : 100;
    if (pick < (chaos ? 300u : 600u)) return (int)v->start;
    if (pick < (chaos ? 600u : 950u)) {
        double span = fmin(hi - lo, 1e6);
        return (int)(lo + floor(rnd_unit() * (span + 1.0)));
    }
    switch (rnd(8)) {
    case 0: return INT_MIN;
    case 1: return INT_MAX;
    case 2: return v->has_min && v->min > INT_MIN ? (int)v->min - 1 : -1;
    case 3: return v->has_max && v->max < INT_MAX ? (int)v->max + 1 : 0;
    case 4: return 0;
    case 5: return -1;
    default: return (int)(rnd64() & 0xffffffffu);
    }
}

static char g_long_string[20000];

static const char *string_value(const Ctx *x) {
    switch (rnd(10)) {
    case 0: return "";
    case 1: return NULL; /* the runtime takes NULL as "" */
    case 2: return "%s%n%x%%%d";
    case 3: return g_long_string;
    case 4: return x->csv_path;
    case 5: return x->empty_path;
    case 6: return "/nonexistent/dir/file.csv";
    case 7: return "/tmp";
    case 8: return "profile with spaces and \xc3\xa9 \t tab";
    default: return "x";
    }
}

/* A value reference that is not a variable of the type, or a random one. */
static unsigned bad_vr(const Fmu *f, char kind) {
    for (int tries = 0; tries < 8; tries++) {
        unsigned vr;
        int k = (int)rnd((unsigned)f->n_vars);
        switch (rnd(4)) {
        case 0: vr = f->max_vr + 1 + rnd(5); break;
        case 1: vr = 0xFFFFFFFFu - rnd(3); break;
        case 2: vr = f->vars[k].vr; break; /* may have another type */
        default: vr = rnd(f->max_vr + 2); break;
        }
        {
            int ok = 1;
            for (int j = 0; j < f->n_vars; j++)
                if (f->vars[j].vr == vr && f->vars[j].kind == kind) ok = 0;
            if (ok) return vr;
        }
    }
    return 0xFFFFFFFFu;
}

static int vars_of(const Fmu *f, char kind, int *out, int (*want)(const Var *)) {
    int n = 0;
    for (int k = 0; k < f->n_vars; k++)
        if (f->vars[k].kind == kind && (!want || want(&f->vars[k]))) out[n++] = k;
    return n;
}

static int is_output(const Var *v) { return v->causality == C_OUTPUT; }
static int is_real_input(const Var *v) { return v->causality == C_INPUT && v->kind == 'R'; }

/* ------------------------------------------------------------------ */
/* FMU states and buffers.                                             */

static void free_state_slot(Ctx *x, int k) {
    SavedState *s = &x->states[k];
    const Fmu *f = s->owner->fmu;
    Inst *in = s->owner;
    fmi2FMUstate st = s->state;
    fmi2Status r = CALL(in, "fmi2FreeFMUstate", "", 0, 0, 0, f->FreeFMUstate(in->c, &st));
    if (r != fmi2OK) violation("fmi2FreeFMUstate of a valid state returned %d", (int)r);
    if (st != NULL) violation("fmi2FreeFMUstate left the state pointer non-NULL");
    free(s->sh.bad);
    x->states[k] = x->states[--x->n_states];
    memset(&x->states[x->n_states], 0, sizeof x->states[0]);
}

static void free_states_of(Ctx *x, const Inst *in) {
    for (int k = x->n_states - 1; k >= 0; k--)
        if (x->states[k].owner == in) free_state_slot(x, k);
}

static void add_state(Ctx *x, Inst *owner, fmi2FMUstate st, int known, const Shadow *sh) {
    SavedState *s;
    if (x->n_states == MAX_STATES) free_state_slot(x, (int)rnd(MAX_STATES));
    s = &x->states[x->n_states++];
    memset(s, 0, sizeof *s);
    s->state = st;
    s->owner = owner;
    s->fmu_index = owner->fmu_index;
    s->known = known;
    if (known) shadow_copy(&s->sh, sh, owner->fmu);
}

static void add_buffer(Ctx *x, unsigned char *bytes, size_t size, int fmu_index, int known, const Shadow *sh,
                       const Fmu *f) {
    Buffer *b;
    if (x->n_buffers == MAX_BUFFERS) {
        int k = (int)rnd(MAX_BUFFERS);
        free(x->buffers[k].bytes);
        free(x->buffers[k].sh.bad);
        x->buffers[k] = x->buffers[--x->n_buffers];
        memset(&x->buffers[x->n_buffers], 0, sizeof x->buffers[0]);
    }
    b = &x->buffers[x->n_buffers++];
    memset(b, 0, sizeof *b);
    b->bytes = bytes;
    b->size = size;
    b->fmu_index = fmu_index;
    b->known = known;
    if (known) shadow_copy(&b->sh, sh, f);
}

/* ------------------------------------------------------------------ */
/* Instantiation.                                                      */

static Inst *new_inst(Ctx *x, int fmu_index, int chaos) {
    Inst *in = calloc(1, sizeof *in);
    if (!in) die("out of memory");
    in->fmu = &x->fmus[fmu_index];
    in->fmu_index = fmu_index;
    in->chaos = chaos;
    in->id = x->next_id++;
    snprintf(in->env.name, sizeof in->env.name, "%s_%d", in->fmu->name, in->id);
    in->cb.logger = cb_logger;
    in->cb.allocateMemory = cb_allocate;
    in->cb.freeMemory = cb_free;
    in->cb.stepFinished = NULL;
    in->cb.componentEnvironment = &in->env;
    shadow_init(&in->sh, in->fmu);
    return in;
}

static void drop_inst(Inst *in) {
    free(in->sh.bad);
    free(in);
}

/* Instantiate with good arguments for the interface `type`; NULL if the FMU refused. */
static Inst *instantiate_as(Ctx *x, int fmu_index, int chaos, unsigned fail_alloc, fmi2Type type) {
    const Fmu *f = &x->fmus[fmu_index];
    Inst *in = new_inst(x, fmu_index, chaos);
    fmi2Status st;
    int logging = chaos ? chance(300) : chance(50);
    in->fail_alloc = fail_alloc;
    g_log.expect_name = in->env.name;
    {
        TraceEntry *e = trace_add("fmi2Instantiate", in->id, logging, 0, 0, "valid");
        begin(f, in);
        in->c = f->Instantiate(in->env.name, type, f->guid, chance(500) ? "file:///tmp" : NULL, &in->cb,
                               fmi2False, logging ? fmi2True : fmi2False);
        st = in->c ? fmi2OK : fmi2Error;
        e->status = (int)st;
        g_stats.calls++;
        if (in->c) g_stats.ok++;
        else g_stats.error++;
        if (g_log.bad) violation("fmi2Instantiate: %s", g_log.bad_reason);
    }
    if (!in->c) {
        if (!g_alloc_refused) violation("fmi2Instantiate with valid arguments returned NULL");
        else if (!g_log.refusal_logged) violation("fmi2Instantiate returned NULL (out of memory) without a log line");
        drop_inst(in);
        return NULL;
    }
    return in;
}

static Inst *instantiate(Ctx *x, int fmu_index, int chaos, unsigned fail_alloc) {
    return instantiate_as(x, fmu_index, chaos, fail_alloc, fmi2CoSimulation);
}

/* Instantiate with one wrong argument: must return NULL. */
static void instantiate_wrong(Ctx *x) {
    const Fmu *f = &x->fmus[x->primary];
    Env env;
    fmi2CallbackFunctions cb = {cb_logger, cb_allocate, cb_free, NULL, &env};
    const char *name = "wrong";
    const char *guid = f->guid;
    fmi2Type type = fmi2CoSimulation;
    const fmi2CallbackFunctions *cbp = &cb;
    char other_guid[128];
    int expect_log = 1;
    const char *what;
    snprintf(env.name, sizeof env.name, "wrong");
    snprintf(other_guid, sizeof other_guid, "%s", f->guid);
    switch (rnd(12)) {
    case 0: guid = NULL; what = "NULL GUID"; break;
    case 1: guid = ""; what = "empty GUID"; break;
    case 2: other_guid[1] = other_guid[1] == '0' ? '1' : '0'; guid = other_guid; what = "GUID with one digit changed"; break;
    case 3: guid = x->fmus[(x->primary + 1) % x->n_fmus].guid; what = "GUID of another FMU";
        if (x->n_fmus == 1) { guid = "{00000000-0000-0000-0000-000000000000}"; }
        break;
    case 4: name = NULL; what = "NULL name"; break;
    case 5: name = ""; what = "empty name"; break;
    case 6: type = (fmi2Type)(-1 - (int)rnd(100)); what = "negative type"; break;
    case 7: type = (fmi2Type)(2 + rnd(100)); what = "type out of range"; break;
    case 8: cbp = NULL; what = "NULL callbacks"; expect_log = 0; break;
    case 9: cb.logger = NULL; what = "NULL logger"; expect_log = 0; break;
    case 10: cb.allocateMemory = NULL; what = "NULL allocateMemory"; expect_log = 0; break;
    default: cb.freeMemory = NULL; what = "NULL freeMemory"; expect_log = 0; break;
    }
    if (x->n_fmus > 1 && guid == x->fmus[(x->primary + 1) % x->n_fmus].guid && !strcmp(guid, f->guid)) return;
    {
        TraceEntry *e = trace_add("fmi2Instantiate", -1, 0, 0, 0, what);
        fmi2Component c;
        begin(f, NULL);
        g_log.expect_env = cbp && cbp->logger ? &env : NULL;
        c = f->Instantiate(name, type, guid, NULL, cbp, fmi2False, chance(500) ? fmi2True : fmi2False);
        e->status = c ? 0 : 3;
        g_stats.calls++;
        if (c) {
            g_stats.ok++;
            violation("fmi2Instantiate with %s returned an instance", what);
            f->FreeInstance(c);
            return;
        }
        g_stats.error++;
        if (g_log.bad) violation("fmi2Instantiate (%s): %s", what, g_log.bad_reason);
        if (expect_log && !g_log.refusal_logged) violation("fmi2Instantiate with %s was refused without a log line", what);
        if (expect_log && g_log.refusal_logged && !strstr(g_log.text, "fmi2Instantiate"))
            violation("fmi2Instantiate with %s: the log line does not name the call", what);
    }
}

static void free_inst(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    free_states_of(x, in);
    {
        TraceEntry *e = trace_add("fmi2FreeInstance", in->id, 0, 0, 0, "");
        begin(f, in);
        f->FreeInstance(in->c);
        e->status = 0;
        g_stats.calls++;
        g_stats.ok++;
        if (g_log.bad) violation("fmi2FreeInstance: %s", g_log.bad_reason);
    }
    for (int k = 0; k < x->n_inst; k++)
        if (x->inst[k] == in) x->inst[k] = x->inst[--x->n_inst];
    drop_inst(in);
}

/* ------------------------------------------------------------------ */
/* The calls, each with its expectations.                              */

static void do_setup(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    double start = 0.0, stop = 0.0, tol = 1e-6;
    int stop_defined = 1, valid = 1;
    unsigned pick = rnd(1000);
    (void)x;
    if (pick < (in->chaos ? 500u : 850u)) {
        start = chance(700) ? 0.0 : rnd_unit() * 10.0 - 5.0;
        stop = start + 0.02 + rnd_unit() * 2.0;
    } else if (pick < (in->chaos ? 650u : 950u)) {
        start = chance(500) ? 0.0 : 1e6 * rnd_unit();
        stop_defined = 0;
        stop = rnd_unit();
    } else {
        switch (rnd(8)) {
        case 0: start = NAN; valid = 0; break;
        case 1: start = INFINITY; valid = 0; break;
        case 2: start = -INFINITY; valid = 0; break;
        case 3: stop = -1.0; valid = 0; break;
        case 4: stop = NAN; valid = 0; break;
        case 5: start = 1e300; stop = 1e300; break;
        case 6: stop = INFINITY; break;
        default: start = 1.0; stop = 1.0; tol = NAN; break;
        }
    }
    {
        fmi2Status st = CALL(in, "fmi2SetupExperiment", stop_defined ? "stop" : "nostop", start, stop, 0,
                             f->SetupExperiment(in->c, chance(500), tol, start, stop_defined, stop));
        expect_refused(in, "fmi2SetupExperiment", st, LG_SETUP);
        if (legal_now(in, LG_SETUP) || in->sh.lifecycle == S_UNKNOWN) {
            if (legal_now(in, LG_SETUP) && !valid && st != fmi2Error)
                violation("fmi2SetupExperiment(start=%g, stop=%g) was accepted", start, stop);
            if (legal_now(in, LG_SETUP) && valid && st != fmi2OK)
                violation("fmi2SetupExperiment(start=%g, stop=%g) was refused", start, stop);
            if (st == fmi2OK) {
                in->sh.time = start;
                in->sh.time_known = in->sh.lifecycle != S_UNKNOWN;
                in->sh.stop_defined = stop_defined;
                in->sh.stop_known = in->sh.lifecycle != S_UNKNOWN;
                in->sh.stop = stop;
            }
        }
    }
}

static void do_simple(Ctx *x, Inst *in, int which) {
    const Fmu *f = in->fmu;
    fmi2Status st;
    (void)x;
    switch (which) {
    case 0:
        st = CALL(in, "fmi2EnterInitializationMode", "", 0, 0, 0, f->EnterInitializationMode(in->c));
        expect_refused(in, "fmi2EnterInitializationMode", st, LG_ENTER);
        if (legal_now(in, LG_ENTER) && st != fmi2OK) violation("fmi2EnterInitializationMode was refused");
        if (st == fmi2OK) in->sh.lifecycle = S_INIT;
        break;
    case 1: {
        int legal = legal_now(in, LG_EXIT), known = in->sh.values_known, bad = any_bad(&in->sh, f);
        st = CALL(in, "fmi2ExitInitializationMode", "", 0, 0, 0, f->ExitInitializationMode(in->c));
        expect_refused(in, "fmi2ExitInitializationMode", st, LG_EXIT);
        if (legal && known && bad && st <= fmi2Warning)
            violation("fmi2ExitInitializationMode accepted a parameter or input outside its bounds");
        if (st <= fmi2Warning) in->sh.lifecycle = S_STEP;
        break;
    }
    case 2:
        st = CALL(in, "fmi2Terminate", "", 0, 0, 0, f->Terminate(in->c));
        expect_refused(in, "fmi2Terminate", st, LG_TERMINATE);
        if (legal_now(in, LG_TERMINATE) && st != fmi2OK) violation("fmi2Terminate was refused");
        if (st == fmi2OK) in->sh.lifecycle = S_TERM;
        break;
    case 3:
        st = CALL(in, "fmi2Reset", "", 0, 0, 0, f->Reset(in->c));
        if (st != fmi2OK && !g_alloc_refused) violation("fmi2Reset returned %d", (int)st);
        if (st == fmi2OK) shadow_init(&in->sh, f);
        break;
    case 4: {
        fmi2String cats[3] = {"logStatusError", "logCalls", NULL};
        size_t n = rnd(4);
        const fmi2String *p = chance(200) ? NULL : cats;
        if (!p) n = 0;
        st = CALL(in, "fmi2SetDebugLogging", "", 0, 0, n,
                  f->SetDebugLogging(in->c, chance(200) ? fmi2True : fmi2False, n > 2 ? 2 : n, p));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2OK) violation("fmi2SetDebugLogging returned %d", (int)st);
        break;
    }
    case 5: {
        fmi2Status value = fmi2OK;
        fmi2StatusKind kind = (fmi2StatusKind)rnd(5);
        st = CALL(in, "fmi2GetStatus", "", kind, 0, 0, f->GetStatus(in->c, kind, chance(100) ? NULL : &value));
        expect_refused(in, "fmi2GetStatus", st, LG_STATUS);
        break;
    }
    case 6: {
        fmi2Real value = 0;
        fmi2StatusKind kind = chance(700) ? fmi2LastSuccessfulTime : (fmi2StatusKind)rnd(6);
        int null = chance(50);
        st = CALL(in, "fmi2GetRealStatus", "", kind, 0, 0, f->GetRealStatus(in->c, kind, null ? NULL : &value));
        expect_refused(in, "fmi2GetRealStatus", st, LG_STATUS);
        if (null && st != fmi2Error) violation("fmi2GetRealStatus with a NULL value was accepted");
        if (st == fmi2OK && kind == fmi2LastSuccessfulTime && !null) {
            if (in->sh.time_known && value != in->sh.time)
                violation("fmi2GetRealStatus(LastSuccessfulTime) = %.17g, expected %.17g", value, in->sh.time);
            in->sh.time = value;
            in->sh.time_known = 1;
        }
        break;
    }
    case 7: {
        fmi2Integer value = 0;
        st = CALL(in, "fmi2GetIntegerStatus", "", 0, 0, 0,
                  f->GetIntegerStatus(in->c, (fmi2StatusKind)rnd(5), chance(100) ? NULL : &value));
        expect_refused(in, "fmi2GetIntegerStatus", st, LG_STATUS);
        break;
    }
    case 8: {
        fmi2Boolean value = 0;
        fmi2StatusKind kind = (fmi2StatusKind)rnd(5);
        st = CALL(in, "fmi2GetBooleanStatus", "", kind, 0, 0,
                  f->GetBooleanStatus(in->c, kind, chance(100) ? NULL : &value));
        expect_refused(in, "fmi2GetBooleanStatus", st, LG_STATUS);
        break;
    }
    case 9: {
        fmi2String value = NULL;
        st = CALL(in, "fmi2GetStringStatus", "", 0, 0, 0,
                  f->GetStringStatus(in->c, (fmi2StatusKind)rnd(5), chance(100) ? NULL : &value));
        expect_refused(in, "fmi2GetStringStatus", st, LG_STATUS);
        break;
    }
    case 10:
        st = CALL(in, "fmi2CancelStep", "", 0, 0, 0, f->CancelStep(in->c));
        expect_refused(in, "fmi2CancelStep", st, LG_NEVER);
        break;
    case 11: {
        fmi2ValueReference vu[2] = {0, 1}, vk[2] = {0, 1};
        fmi2Real dvk[2] = {1, 1}, dvu[2];
        st = CALL(in, "fmi2GetDirectionalDerivative", "", 0, 0, 2,
                  f->GetDirectionalDerivative(in->c, chance(500) ? vu : NULL, 2, vk, 2, dvk, dvu));
        expect_refused(in, "fmi2GetDirectionalDerivative", st, LG_NEVER);
        break;
    }
    default: { /* Model Exchange entry points of a Co-Simulation FMU */
        fmi2Real buf[8];
        fmi2EventInfo info;
        fmi2Boolean b1, b2;
        fmi2Real *p = chance(500) ? buf : NULL;
        size_t n = p ? rnd(8) : rnd(1000000);
        const char *name;
        switch (rnd(10)) {
        case 0: name = "fmi2EnterEventMode"; st = CALL(in, name, "", 0, 0, 0, f->EnterEventMode(in->c)); break;
        case 1: name = "fmi2NewDiscreteStates";
            st = CALL(in, name, "", 0, 0, 0, f->NewDiscreteStates(in->c, chance(500) ? &info : NULL)); break;
        case 2: name = "fmi2EnterContinuousTimeMode";
            st = CALL(in, name, "", 0, 0, 0, f->EnterContinuousTimeMode(in->c)); break;
        case 3: name = "fmi2CompletedIntegratorStep";
            st = CALL(in, name, "", 0, 0, 0, f->CompletedIntegratorStep(in->c, fmi2True, &b1, &b2)); break;
        case 4: name = "fmi2SetTime"; st = CALL(in, name, "", 0, 0, 0, f->SetTime(in->c, rnd_unit())); break;
        case 5: name = "fmi2SetContinuousStates";
            st = CALL(in, name, "", 0, 0, n, f->SetContinuousStates(in->c, p, n)); break;
        case 6: name = "fmi2GetDerivatives"; st = CALL(in, name, "", 0, 0, n, f->GetDerivatives(in->c, p, n)); break;
        case 7: name = "fmi2GetEventIndicators";
            st = CALL(in, name, "", 0, 0, n, f->GetEventIndicators(in->c, p, n)); break;
        case 8: name = "fmi2GetContinuousStates";
            st = CALL(in, name, "", 0, 0, n, f->GetContinuousStates(in->c, p, n)); break;
        default: name = "fmi2GetNominalsOfContinuousStates";
            st = CALL(in, name, "", 0, 0, n, f->GetNominalsOfContinuousStates(in->c, p, n)); break;
        }
        expect_refused(in, name, st, LG_NEVER);
        break;
    }
    }
}

/* Set a few variables of one type, sometimes with a wrong value reference. */
static void do_set(Ctx *x, Inst *in, char kind, int prefer_inputs) {
    const Fmu *f = in->fmu;
    int idx[16], cand[512], nc = 0, n, wrong = 0, expect_ok;
    fmi2ValueReference vr[16];
    fmi2Real rv[16];
    fmi2Integer iv[16];
    fmi2Boolean bv[16];
    fmi2String sv[16];
    int lifecycle = in->sh.lifecycle;
    fmi2Status st;
    const char *name = kind == 'R' ? "fmi2SetReal" : kind == 'I' ? "fmi2SetInteger" : kind == 'B' ? "fmi2SetBoolean"
                                                                                                  : "fmi2SetString";
    for (int k = 0; k < f->n_vars && nc < 512; k++) {
        const Var *v = &f->vars[k];
        if (v->kind != kind) continue;
        if (prefer_inputs && v->causality != C_INPUT) continue;
        if (!prefer_inputs && !in->chaos && lifecycle != S_UNKNOWN && !settable_in(v, lifecycle) && !chance(20)) continue;
        cand[nc++] = k;
    }
    if (!nc) return;
    n = 1 + (int)rnd(in->chaos ? 5 : 3);
    if (n > nc && !chance(300)) n = nc;
    expect_ok = lifecycle != S_UNKNOWN && (lifecycle & LG_SET);
    for (int j = 0; j < n; j++) {
        int k = cand[rnd((unsigned)nc)];
        const Var *v = &f->vars[k];
        idx[j] = k;
        vr[j] = v->vr;
        if (in->chaos && chance(40)) { /* a value reference that is not one of this type */
            vr[j] = bad_vr(f, kind);
            idx[j] = -1;
            wrong = 1;
            expect_ok = 0;
            continue;
        }
        if (!settable_in(v, lifecycle)) expect_ok = 0;
        switch (kind) {
        case 'R':
            rv[j] = real_value(v, in->chaos);
            if (v->causality == C_INPUT && !in->chaos && !isfinite(rv[j]) && !chance(100)) rv[j] = v->start;
            if (v->causality == C_INPUT && !isfinite(rv[j])) expect_ok = 0;
            break;
        case 'I': iv[j] = int_value(v, in->chaos); break;
        case 'B': bv[j] = chance(100) ? (fmi2Boolean)(2 + rnd(5)) : (fmi2Boolean)rnd(2); break;
        default: sv[j] = string_value(x); break;
        }
    }
    {
        int null_case = in->chaos ? (int)rnd(40) : 99;
        size_t nn = (size_t)n;
        const fmi2ValueReference *pvr = vr;
        int null_arrays = 0;
        if (null_case == 0) { pvr = NULL; null_arrays = 1; }
        else if (null_case == 1) { pvr = NULL; nn = (size_t)1 << 40; null_arrays = 1; }
        else if (null_case == 2) { nn = 0; pvr = NULL; }
        else if (null_case == 3) { nn = 0; }
        switch (kind) {
        case 'R': st = CALL(in, name, "", n ? rv[0] : 0, wrong, nn,
                            f->SetReal(in->c, pvr, nn, null_case == 4 ? NULL : rv)); break;
        case 'I': st = CALL(in, name, "", n ? iv[0] : 0, wrong, nn,
                            f->SetInteger(in->c, pvr, nn, null_case == 4 ? NULL : iv)); break;
        case 'B': st = CALL(in, name, "", n ? bv[0] : 0, wrong, nn,
                            f->SetBoolean(in->c, pvr, nn, null_case == 4 ? NULL : bv)); break;
        default: st = CALL(in, name, "", 0, wrong, nn, f->SetString(in->c, pvr, nn, null_case == 4 ? NULL : sv)); break;
        }
        if (null_case == 4) null_arrays = 1;
        expect_refused(in, name, st, LG_SET);
        if (nn == 0) {
            if (legal_now(in, LG_SET) && st != fmi2OK) violation("%s with nvr = 0 was refused", name);
            return;
        }
        if (null_arrays) {
            if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error && lifecycle != S_UNKNOWN)
                violation("%s with NULL arrays and nvr = %zu was accepted", name, nn);
            return;
        }
        if (lifecycle != S_UNKNOWN && expect_ok && st != fmi2OK && !(kind == 'S' && g_alloc_refused))
            violation("%s of settable variables with acceptable values was refused", name);
        if (lifecycle != S_UNKNOWN && !expect_ok && st != fmi2Error)
            violation("%s of a variable that cannot take the value (or is not of the type) was accepted", name);
        if (st == fmi2OK) {
            for (int j = 0; j < n; j++) {
                if (idx[j] < 0) continue;
                if (kind == 'R') {
                    in->sh.bad[idx[j]] = (unsigned char)is_bad(f, idx[j], rv[j]);
                    if (idx[j] == f->step_var) in->sh.step = rv[j];
                } else if (kind == 'I')
                    in->sh.bad[idx[j]] = (unsigned char)is_bad(f, idx[j], iv[j]);
            }
        }
    }
}

static void check_no_nan_outputs(Inst *in, const char *after) {
    const Fmu *f = in->fmu;
    int idx[512];
    fmi2ValueReference vr[512];
    fmi2Real v[512];
    int n = vars_of(f, 'R', idx, is_output);
    fmi2Status st;
    if (!n) return;
    for (int k = 0; k < n; k++) vr[k] = f->vars[idx[k]].vr;
    st = CALL(in, "fmi2GetReal", "outputs", 0, 0, n, f->GetReal(in->c, vr, (size_t)n, v));
    if (st == fmi2Error && strstr(g_log.text, "is not a finite number")) return; /* refused where handed out */
    if (st > fmi2Warning) {
        violation("fmi2GetReal of the outputs after a successful %s returned %d", after, (int)st);
        return;
    }
    for (int k = 0; k < n; k++)
        if (!isfinite(v[k])) {
            violation("output '%s' = %g after a successful %s", f->vars[idx[k]].name, v[k], after);
            return;
        }
}

static void do_get(Ctx *x, Inst *in, char kind) {
    const Fmu *f = in->fmu;
    int cand[512], idx[16], nc = 0, n, wrong = 0;
    fmi2ValueReference vr[16];
    fmi2Real rv[16];
    fmi2Integer iv[16];
    fmi2Boolean bv[16];
    fmi2String sv[16];
    int lifecycle = in->sh.lifecycle;
    fmi2Status st;
    const char *name = kind == 'R' ? "fmi2GetReal" : kind == 'I' ? "fmi2GetInteger" : kind == 'B' ? "fmi2GetBoolean"
                                                                                                  : "fmi2GetString";
    (void)x;
    nc = vars_of(f, kind, cand, NULL);
    if (!nc) return;
    n = 1 + (int)rnd(8);
    for (int j = 0; j < n; j++) {
        idx[j] = cand[rnd((unsigned)nc)];
        vr[j] = f->vars[idx[j]].vr;
        if (chance(in->chaos ? 40 : 5)) {
            vr[j] = bad_vr(f, kind);
            idx[j] = -1;
            wrong = 1;
        }
    }
    {
        int null_case = in->chaos ? (int)rnd(40) : 99;
        size_t nn = (size_t)n;
        const fmi2ValueReference *pvr = vr;
        int null_arrays = 0;
        if (null_case == 0) { pvr = NULL; null_arrays = 1; }
        else if (null_case == 1) { pvr = NULL; nn = (size_t)-1; null_arrays = 1; }
        else if (null_case == 2) { nn = 0; pvr = NULL; }
        switch (kind) {
        case 'R': st = CALL(in, name, "", 0, wrong, nn, f->GetReal(in->c, pvr, nn, null_case == 4 ? NULL : rv)); break;
        case 'I': st = CALL(in, name, "", 0, wrong, nn, f->GetInteger(in->c, pvr, nn, null_case == 4 ? NULL : iv)); break;
        case 'B': st = CALL(in, name, "", 0, wrong, nn, f->GetBoolean(in->c, pvr, nn, null_case == 4 ? NULL : bv)); break;
        default: st = CALL(in, name, "", 0, wrong, nn, f->GetString(in->c, pvr, nn, null_case == 4 ? NULL : sv)); break;
        }
        if (null_case == 4) null_arrays = 1;
        expect_refused(in, name, st, LG_GET);
        if (lifecycle == S_UNKNOWN || !(lifecycle & LG_GET) || nn == 0) return;
        if (null_arrays) {
            if (st != fmi2Error) violation("%s with NULL arrays and nvr = %zu was accepted", name, nn);
            return;
        }
        if (wrong && st != fmi2Error) violation("%s of a value reference that is not of the type was accepted", name);
        if (st > fmi2Warning) return;
        for (int j = 0; j < n; j++) {
            const Var *v;
            if (idx[j] < 0) continue;
            v = &f->vars[idx[j]];
            if (kind == 'R' && v->causality == C_OUTPUT && lifecycle != S_ERR && !isfinite(rv[j]))
                violation("%s returned output '%s' = %g with status %d", name, v->name, rv[j], (int)st);
            if (kind == 'B' && bv[j] != fmi2True && bv[j] != fmi2False)
                violation("%s returned %d for '%s', not fmi2True/fmi2False", name, (int)bv[j], v->name);
            if (kind == 'S') {
                if (!sv[j]) violation("%s returned NULL for '%s'", name, v->name);
                else (void)strlen(sv[j]); /* readable up to its end */
            }
        }
        /* An importer may hand a returned string straight back. */
        if (kind == 'S' && in->sh.lifecycle == S_STEP && chance(200)) {
            int k = idx[0];
            if (k >= 0 && sv[0] && settable_in(&f->vars[k], in->sh.lifecycle)) {
                st = CALL(in, "fmi2SetString", "own string", 0, 0, 1, f->SetString(in->c, &vr[0], 1, &sv[0]));
                if (st != fmi2OK && !g_alloc_refused) violation("fmi2SetString of a string just got was refused");
            }
        }
    }
}

static void do_input_derivatives(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    int cand[512], nc = vars_of(f, 'R', cand, is_real_input), n, expect_ok;
    fmi2ValueReference vr[8];
    fmi2Integer order[8];
    fmi2Real value[8];
    fmi2Status st;
    (void)x;
    if (!nc && !in->chaos) return;
    n = 1 + (int)rnd(3);
    expect_ok = legal_now(in, LG_INPUT_DER);
    for (int j = 0; j < n; j++) {
        int k = nc ? cand[rnd((unsigned)nc)] : 0;
        vr[j] = nc ? f->vars[k].vr : bad_vr(f, 'R');
        if (!nc || (nc && f->vars[k].variability != V_CONTINUOUS)) expect_ok = 0;
        order[j] = 1 + (fmi2Integer)rnd(2);
        value[j] = (rnd_unit() - 0.5) * 2.0;
        if (in->chaos && chance(150)) {
            switch (rnd(6)) {
            case 0: order[j] = 0; break;
            case 1: order[j] = 3; break;
            case 2: order[j] = -1; break;
            case 3: value[j] = NAN; break;
            case 4: value[j] = INFINITY; break;
            default: { /* a variable that is not an input */
                int k2 = (int)rnd((unsigned)f->n_vars);
                vr[j] = f->vars[k2].vr;
                if (f->vars[k2].causality == C_INPUT && f->vars[k2].kind == 'R') break;
                break;
            }
            }
            if (order[j] < 1 || order[j] > 2 || !isfinite(value[j])) expect_ok = 0;
        }
        {
            int found = 0;
            for (int k2 = 0; k2 < f->n_vars; k2++)
                if (f->vars[k2].vr == vr[j] && f->vars[k2].kind == 'R' && f->vars[k2].causality == C_INPUT &&
                    f->vars[k2].variability == V_CONTINUOUS)
                    found = 1;
            if (!found) expect_ok = 0;
        }
    }
    if (in->chaos && chance(50)) {
        st = CALL(in, "fmi2SetRealInputDerivatives", "NULL", 0, 0, n,
                  f->SetRealInputDerivatives(in->c, vr, (size_t)n, NULL, value));
        expect_refused(in, "fmi2SetRealInputDerivatives", st, LG_INPUT_DER);
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2SetRealInputDerivatives with NULL order was accepted");
        return;
    }
    st = CALL(in, "fmi2SetRealInputDerivatives", "", value[0], order[0], n,
              f->SetRealInputDerivatives(in->c, vr, (size_t)n, order, value));
    expect_refused(in, "fmi2SetRealInputDerivatives", st, LG_INPUT_DER);
    if (expect_ok && f->interp && st != fmi2OK) violation("fmi2SetRealInputDerivatives with valid arguments was refused");
}

static void do_output_derivatives(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    int cand[512], nc = vars_of(f, 'R', cand, is_output), n;
    fmi2ValueReference vr[8];
    fmi2Integer order[8];
    fmi2Real value[8];
    fmi2Status st;
    int expect_ok;
    (void)x;
    if (!nc) return;
    n = 1 + (int)rnd(3);
    expect_ok = legal_now(in, LG_OUTPUT_DER) && f->max_order >= 1 && in->sh.lifecycle != S_ERR;
    for (int j = 0; j < n; j++) {
        vr[j] = f->vars[cand[rnd((unsigned)nc)]].vr;
        order[j] = f->max_order >= 1 ? 1 + (fmi2Integer)rnd((unsigned)f->max_order) : 1;
        if (in->chaos && chance(200)) {
            order[j] = chance(500) ? 0 : f->max_order + 1 + (fmi2Integer)rnd(3);
            expect_ok = 0;
        }
        if (in->chaos && chance(100)) {
            vr[j] = bad_vr(f, 'R');
            expect_ok = 0;
        }
    }
    st = CALL(in, "fmi2GetRealOutputDerivatives", "", order[0], 0, n,
              f->GetRealOutputDerivatives(in->c, vr, (size_t)n, order, value));
    expect_refused(in, "fmi2GetRealOutputDerivatives", st, LG_OUTPUT_DER);
    if (in->sh.lifecycle == S_STEP && !expect_ok && st != fmi2Error)
        violation("fmi2GetRealOutputDerivatives with a bad order or value reference was accepted");
    if (st <= fmi2Warning)
        for (int j = 0; j < n; j++)
            if (!isfinite(value[j]) && in->sh.lifecycle == S_STEP)
                violation("fmi2GetRealOutputDerivatives returned %g", value[j]);
}

/* A cheap, valid step size: a few internal steps at most. */
static double cheap_step(const Inst *in) {
    double h = in->sh.step > 0.0 && isfinite(in->sh.step) ? in->sh.step : 1e-3;
    if (in->fmu->step_var < 0) h = 1e-3;
    switch (rnd(6)) {
    case 0: return h * 0.5;
    case 1: return h;
    case 2: return h * 2.0;
    case 3: return h * (1.0 + rnd(8));
    case 4: return h * 0.37;
    default: return h * 3.3;
    }
}

static void set_inputs_smoothly(Inst *in, double t) {
    const Fmu *f = in->fmu;
    int cand[512], nc = vars_of(f, 'R', cand, is_real_input);
    fmi2ValueReference vr[512];
    fmi2Real v[512];
    if (!nc) return;
    for (int j = 0; j < nc; j++) {
        const Var *var = &f->vars[cand[j]];
        double scale = var->has_max && var->max < 1e3 ? var->max : 1e-2;
        vr[j] = var->vr;
        v[j] = scale * 0.5 * sin(6.0 * t + j) + (var->has_min ? fmax(var->min, 0.0) : 0.0);
        if (var->has_max && v[j] > var->max) v[j] = var->max;
    }
    (void)CALL(in, "fmi2SetReal", "inputs", v[0], 0, nc, f->SetReal(in->c, vr, (size_t)nc, v));
}

static fmi2Status do_step(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    double tc = in->sh.time, h;
    int valid = 1, known = in->sh.time_known && in->sh.stop_known && in->sh.lifecycle == S_STEP;
    const char *note = "valid";
    fmi2Status st;
    (void)x;
    if (!in->sh.time_known && in->sh.lifecycle & (S_STEP | S_TERM | S_UNKNOWN)) {
        fmi2Real t = 0;
        st = CALL(in, "fmi2GetRealStatus", "time", 0, 0, 0, f->GetRealStatus(in->c, fmi2LastSuccessfulTime, &t));
        if (st == fmi2OK) {
            tc = t;
            in->sh.time = t;
            in->sh.time_known = 1;
        }
        known = in->sh.time_known && in->sh.stop_known && in->sh.lifecycle == S_STEP;
    }
    h = cheap_step(in);
    if (in->sh.stop_defined && known) {
        double left = in->sh.stop - tc;
        if (left <= 0.0) {
            if (!in->chaos || chance(500)) return fmi2OK; /* nothing left to do: the caller terminates */
        } else if (h > left && chance(900))
            h = left;
    }
    if (chance(in->chaos ? 250 : 30)) {
        valid = 0;
        switch (rnd(14)) {
        case 0: h = 0.0; note = "h=0"; break;
        case 1: h = -h; note = "h<0"; break;
        case 2: h = NAN; note = "h=NaN"; break;
        case 3: h = INFINITY; note = "h=inf"; break;
        case 4: h = -INFINITY; note = "h=-inf"; break;
        case 5: h = 1e300; note = "h=1e300"; break;
        case 6: h = DBL_MAX; note = "h=DBL_MAX"; break;
        case 7: h = 1e15 * (1.0 + rnd(1000)); note = "h huge"; break;
        case 8: tc = tc + 1e-3 + fabs(tc) * 1e-6; note = "tc ahead"; break;
        case 9: tc = tc - 1e-3 - fabs(tc) * 1e-6; note = "tc behind"; break;
        case 10: tc = NAN; note = "tc=NaN"; break;
        case 11: tc = INFINITY; note = "tc=inf"; break;
        case 12: tc = tc + fabs(tc) * 1e-13; valid = 1; note = "tc rounded"; break; /* accepted: rounding */
        default: h = 5e-324; valid = 1; note = "h denormal"; break;
        }
    }
    /* Without states any finite step is fine; with states, one that needs
       more than 10^12 internal steps is a mistake to be refused. */
    if (!valid && f->step_var < 0 && isfinite(h) && h > 0.0 && isfinite(tc) && tc == in->sh.time && isfinite(tc + h))
        valid = 1;
    if (known && in->sh.stop_defined && tc + h > in->sh.stop + 1e-9 * fmax(1.0, fabs(in->sh.stop)) && valid) {
        valid = 0;
        note = "past stopTime";
    }
    if (valid && known && !isfinite(tc + h)) valid = 0;
    st = CALL(in, "fmi2DoStep", note, tc, h, 0, f->DoStep(in->c, tc, h, chance(500) ? fmi2True : fmi2False));
    expect_refused(in, "fmi2DoStep", st, LG_DO_STEP);
    if (known && !valid && st != fmi2Error && strcmp(note, "past stopTime") != 0)
        violation("fmi2DoStep(tc=%.17g, h=%.17g) [%s] was accepted", tc, h, note);
    if (known && !valid && !strcmp(note, "past stopTime") && st != fmi2Error && tc + h > in->sh.stop + 1e-6 * fmax(1.0, fabs(in->sh.stop)))
        violation("fmi2DoStep to %.17g past stopTime %.17g was accepted", tc + h, in->sh.stop);
    if (st <= fmi2Warning) {
        in->sh.lifecycle = S_STEP;
        in->sh.time = tc + h;
        in->sh.time_known = isfinite(tc + h) && in->sh.time_known;
        g_stats.steps++;
        check_no_nan_outputs(in, "fmi2DoStep");
    }
    return st;
}

/* ---------------------------------------------------------------- FMU states */

static SavedState *pick_state(Ctx *x, int same_fmu_as, int exclude_other) {
    int cand[MAX_STATES], n = 0;
    for (int k = 0; k < x->n_states; k++)
        if (!exclude_other || x->states[k].fmu_index == same_fmu_as) cand[n++] = k;
    return n ? &x->states[cand[rnd((unsigned)n)]] : NULL;
}

static void do_get_state(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    fmi2FMUstate st_handle = NULL;
    SavedState *reuse = NULL;
    fmi2Status st;
    if (chance(30)) {
        st = CALL(in, "fmi2GetFMUstate", "NULL", 0, 0, 0, f->GetFMUstate(in->c, NULL));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2GetFMUstate(NULL) was accepted");
        return;
    }
    if (x->n_states && chance(300)) { /* overwrite one of ours */
        SavedState *s = pick_state(x, in->fmu_index, 1);
        if (s && s->owner == in) {
            reuse = s;
            st_handle = s->state;
        }
    }
    st = CALL(in, "fmi2GetFMUstate", reuse ? "reuse" : "new", 0, 0, 0, f->GetFMUstate(in->c, &st_handle));
    if (st > fmi2Warning) {
        if (!g_alloc_refused && in->sh.lifecycle != S_UNKNOWN) violation("fmi2GetFMUstate was refused");
        if (reuse) {
            if (st_handle != reuse->state) violation("failed fmi2GetFMUstate changed the state pointer");
            reuse->known = 0;
            reuse->empty = 1;
        } else if (st_handle)
            violation("failed fmi2GetFMUstate returned a state");
        return;
    }
    if (!st_handle) {
        violation("fmi2GetFMUstate returned OK and a NULL state");
        return;
    }
    if (reuse) {
        if (st_handle != reuse->state) violation("fmi2GetFMUstate did not reuse the state it was given");
        reuse->empty = 0;
        reuse->known = in->sh.lifecycle != S_UNKNOWN;
        if (reuse->known) shadow_copy(&reuse->sh, &in->sh, f);
    } else
        add_state(x, in, st_handle, in->sh.lifecycle != S_UNKNOWN, &in->sh);
}

static void do_set_state(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    SavedState *s;
    fmi2Status st;
    if (chance(30)) {
        st = CALL(in, "fmi2SetFMUstate", "NULL", 0, 0, 0, f->SetFMUstate(in->c, NULL));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2SetFMUstate(NULL) was accepted");
        return;
    }
    s = pick_state(x, in->fmu_index, chance(800));
    if (!s) return;
    st = CALL(in, "fmi2SetFMUstate", s->fmu_index == in->fmu_index ? (s->owner == in ? "own" : "other instance")
                                                                   : "other FMU",
              s->known ? s->sh.lifecycle : -1, 0, 0, f->SetFMUstate(in->c, s->state));
    if (s->fmu_index != in->fmu_index) {
        if (st != fmi2Error) violation("fmi2SetFMUstate with a state of another FMU (%s) was accepted",
                                       x->fmus[s->fmu_index].name);
        return;
    }
    if (st <= fmi2Warning) {
        g_stats.restores++;
        if (s->known) shadow_copy(&in->sh, &s->sh, f);
        else shadow_unknown(&in->sh);
    } else if (s->known && !s->empty && !g_alloc_refused)
        violation("fmi2SetFMUstate with a valid state of this FMU was refused");
}

static void do_free_state(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    fmi2Status st;
    if (chance(200)) {
        fmi2FMUstate none = NULL;
        st = CALL(in, "fmi2FreeFMUstate", "NULL", 0, 0, 0, f->FreeFMUstate(in->c, chance(500) ? NULL : &none));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2OK) violation("fmi2FreeFMUstate of NULL returned %d", (int)st);
        return;
    }
    for (int k = 0; k < x->n_states; k++)
        if (x->states[k].owner == in) {
            free_state_slot(x, k);
            return;
        }
}

/* Serialise a state into a new buffer; NULL on refusal. */
static void do_serialize(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    SavedState *s = pick_state(x, in->fmu_index, chance(900));
    size_t size = 0;
    fmi2Status st;
    unsigned char *buf;
    if (!s || chance(20)) {
        st = CALL(in, "fmi2SerializedFMUstateSize", "NULL", 0, 0, 0,
                  f->SerializedFMUstateSize(in->c, s ? s->state : NULL, NULL));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2SerializedFMUstateSize with NULL was accepted");
        return;
    }
    st = CALL(in, "fmi2SerializedFMUstateSize", "", 0, 0, 0, f->SerializedFMUstateSize(in->c, s->state, &size));
    if (st > fmi2Warning) {
        if (in->sh.lifecycle != S_UNKNOWN) violation("fmi2SerializedFMUstateSize of a valid state was refused");
        return;
    }
    if (size > ((size_t)64 << 20)) {
        violation("fmi2SerializedFMUstateSize = %zu", size);
        return;
    }
    buf = malloc(size + 64);
    if (!buf) die("out of memory");
    memset(buf, 0xA5, size + 64);
    if (chance(50) && size > 0) { /* too small a buffer */
        st = CALL(in, "fmi2SerializeFMUstate", "size-1", 0, 0, size - 1,
                  f->SerializeFMUstate(in->c, s->state, (fmi2Byte *)buf, size - 1));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2SerializeFMUstate into a smaller buffer was accepted");
        for (size_t k = size - 1; k < size + 64; k++)
            if (buf[k] != 0xA5) {
                violation("fmi2SerializeFMUstate wrote past the size it was given");
                break;
            }
        free(buf);
        return;
    }
    if (chance(20)) {
        st = CALL(in, "fmi2SerializeFMUstate", "NULL bytes", 0, 0, size,
                  f->SerializeFMUstate(in->c, s->state, NULL, size));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2SerializeFMUstate into NULL was accepted");
        free(buf);
        return;
    }
    st = CALL(in, "fmi2SerializeFMUstate", s->empty ? "empty" : "", 0, 0, size,
              f->SerializeFMUstate(in->c, s->state, (fmi2Byte *)buf, size));
    if (st > fmi2Warning) {
        if (in->sh.lifecycle != S_UNKNOWN && !s->empty) violation("fmi2SerializeFMUstate of a valid state was refused");
        free(buf);
        return;
    }
    for (size_t k = size; k < size + 64; k++)
        if (buf[k] != 0xA5) {
            violation("fmi2SerializeFMUstate wrote past its size");
            break;
        }
    add_buffer(x, buf, size, s->fmu_index, s->known, &s->sh, &x->fmus[s->fmu_index]);
}

/* Deserialise an intact, damaged or random buffer. */
static void do_deserialize(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    Buffer *b = x->n_buffers ? &x->buffers[rnd((unsigned)x->n_buffers)] : NULL;
    unsigned char *bytes;
    size_t size;
    int expect = 0; /* 1: must be accepted, -1: must be refused, 0: either */
    int damaged = 0;
    const char *note;
    fmi2FMUstate handle = NULL;
    SavedState *reuse = NULL;
    fmi2Status st;
    if (!b || chance(100)) {
        size = rnd(4) == 0 ? 0 : 1 + rnd(2000);
        bytes = malloc(size + 1);
        if (!bytes) die("out of memory");
        for (size_t k = 0; k < size; k++) bytes[k] = (unsigned char)rnd64();
        note = "random bytes";
        expect = -1;
    } else {
        size = b->size;
        switch (in->chaos ? rnd(8) : (chance(700) ? 0 : rnd(8))) {
        case 0: note = "intact"; break;
        case 1: note = "truncated"; size = rnd((unsigned)b->size); expect = -1; damaged = 1; break;
        case 2: note = "extended"; size = b->size + 1 + rnd(64); expect = -1; damaged = 1; break;
        case 3: note = "header bit"; damaged = 2; break;
        case 4: note = "payload bit"; damaged = 3; break;
        case 5: note = "payload byte"; damaged = 4; break;
        case 6: note = "header zero"; damaged = 5; expect = -1; break;
        default: note = "payload double"; damaged = 6; break;
        }
        bytes = malloc(size + 1);
        if (!bytes) die("out of memory");
        memcpy(bytes, b->bytes, size < b->size ? size : b->size);
        for (size_t k = b->size; k < size; k++) bytes[k] = (unsigned char)rnd64();
        if (damaged == 2 && size) bytes[rnd((unsigned)(size < 96 ? size : 96))] ^= (unsigned char)(1u << rnd(8));
        if (damaged == 3 && size) bytes[rnd((unsigned)size)] ^= (unsigned char)(1u << rnd(8));
        if (damaged == 4 && size) bytes[rnd((unsigned)size)] = (unsigned char)rnd64();
        if (damaged == 5) memset(bytes, 0, size < 8 ? size : 8);
        if (damaged == 6 && size >= 8) {
            double v;
            static const double nasty[] = {NAN, INFINITY, -INFINITY, 0.0, -1.0, 1e300, -1e300, 5e-324};
            size_t at = 96 + 8 * rnd((unsigned)(size > 104 ? (size - 96) / 8 : 1));
            if (at + 8 > size) at = size - 8;
            v = nasty[rnd(8)];
            memcpy(bytes + at, &v, 8);
        }
        if (!damaged && b->fmu_index != in->fmu_index) expect = -1;
        if (!damaged && b->fmu_index == in->fmu_index && b->known) expect = 1;
        if (b->fmu_index != in->fmu_index) expect = -1;
    }
    if (chance(30)) {
        st = CALL(in, "fmi2DeSerializeFMUstate", "NULL", 0, 0, size,
                  f->DeSerializeFMUstate(in->c, chance(500) ? NULL : (fmi2Byte *)bytes, size, NULL));
        if (in->sh.lifecycle != S_UNKNOWN && st != fmi2Error) violation("fmi2DeSerializeFMUstate with NULL was accepted");
        free(bytes);
        return;
    }
    if (x->n_states && chance(300)) {
        SavedState *s = pick_state(x, in->fmu_index, 1);
        if (s && s->owner == in) {
            reuse = s;
            handle = s->state;
        }
    }
    st = CALL(in, "fmi2DeSerializeFMUstate", note, (double)damaged, b ? b->fmu_index : -1, size,
              f->DeSerializeFMUstate(in->c, (fmi2Byte *)bytes, size, &handle));
    free(bytes);
    if (expect == -1 && st <= fmi2Warning)
        violation("fmi2DeSerializeFMUstate of %s bytes%s was accepted", note,
                  b && b->fmu_index != in->fmu_index ? " of another FMU" : "");
    if (expect == 1 && st > fmi2Warning && !g_alloc_refused)
        violation("fmi2DeSerializeFMUstate of an intact state of this FMU was refused");
    if (st > fmi2Warning) {
        if (reuse) {
            if (handle != reuse->state) violation("failed fmi2DeSerializeFMUstate changed the state pointer");
            reuse->known = 0;
            reuse->empty = 1; /* or still the old bytes: either way not to be relied on */
        } else if (handle)
            violation("failed fmi2DeSerializeFMUstate returned a state");
        return;
    }
    if (!handle) {
        violation("fmi2DeSerializeFMUstate returned OK and a NULL state");
        return;
    }
    if (reuse) {
        reuse->empty = 0;
        reuse->known = expect == 1;
        if (reuse->known) shadow_copy(&reuse->sh, &b->sh, f);
    } else
        add_state(x, in, handle, expect == 1, b ? &b->sh : NULL);
}

/* Restore a state of one instance into another and continue both the same
   way: the results must agree bit for bit. */
static void do_twin(Ctx *x, Inst *a) {
    const Fmu *f = a->fmu;
    Inst *b = NULL;
    fmi2FMUstate sa = NULL, sb = NULL;
    fmi2Status st;
    int idx[512], n = vars_of(f, 'R', idx, is_output);
    fmi2ValueReference vr[512];
    for (int k = 0; k < x->n_inst; k++)
        if (x->inst[k] != a && x->inst[k]->fmu_index == a->fmu_index && !x->inst[k]->fail_alloc) b = x->inst[k];
    if (!b || a->sh.lifecycle != S_STEP || !a->sh.time_known || a->fail_alloc) return;
    for (int k = 0; k < n; k++) vr[k] = f->vars[idx[k]].vr;
    st = CALL(a, "fmi2GetFMUstate", "twin", 0, 0, 0, f->GetFMUstate(a->c, &sa));
    if (st > fmi2Warning) {
        violation("fmi2GetFMUstate for the twin check was refused");
        return;
    }
    if (chance(500)) { /* through the serialised form */
        size_t size = 0;
        unsigned char *buf;
        CALL(a, "fmi2SerializedFMUstateSize", "twin", 0, 0, 0, f->SerializedFMUstateSize(a->c, sa, &size));
        buf = malloc(size ? size : 1);
        if (!buf) die("out of memory");
        CALL(a, "fmi2SerializeFMUstate", "twin", 0, 0, size, f->SerializeFMUstate(a->c, sa, (fmi2Byte *)buf, size));
        st = CALL(b, "fmi2DeSerializeFMUstate", "twin", 0, 0, size, f->DeSerializeFMUstate(b->c, (fmi2Byte *)buf, size, &sb));
        free(buf);
        if (st > fmi2Warning) {
            violation("fmi2DeSerializeFMUstate of a state of another instance was refused");
            CALL(a, "fmi2FreeFMUstate", "twin", 0, 0, 0, f->FreeFMUstate(a->c, &sa));
            return;
        }
        st = CALL(b, "fmi2SetFMUstate", "twin", 0, 0, 0, f->SetFMUstate(b->c, sb));
    } else
        st = CALL(b, "fmi2SetFMUstate", "twin", 0, 0, 0, f->SetFMUstate(b->c, sa));
    if (st > fmi2Warning) violation("fmi2SetFMUstate with the state of another instance was refused");
    else {
        shadow_copy(&b->sh, &a->sh, f);
        /* restore a as well, so both start from the state's bytes */
        CALL(a, "fmi2SetFMUstate", "twin", 0, 0, 0, f->SetFMUstate(a->c, sa));
        g_stats.twins++;
        for (int step = 0; step < 6; step++) {
            double h = cheap_step(a), t = a->sh.time;
            fmi2Real va[512], vb[512];
            fmi2Status ra, rb, ga, gb;
            if (a->sh.stop_defined && t + h > a->sh.stop) break;
            set_inputs_smoothly(a, t);
            set_inputs_smoothly(b, t);
            ra = CALL(a, "fmi2DoStep", "twin", t, h, 0, f->DoStep(a->c, t, h, fmi2True));
            rb = CALL(b, "fmi2DoStep", "twin", t, h, 0, f->DoStep(b->c, t, h, fmi2True));
            if (ra != rb) {
                violation("twin instances: fmi2DoStep returned %d and %d", (int)ra, (int)rb);
                break;
            }
            if (ra > fmi2Warning) break;
            a->sh.time = b->sh.time = t + h;
            if (!n) continue;
            ga = CALL(a, "fmi2GetReal", "twin", 0, 0, n, f->GetReal(a->c, vr, (size_t)n, va));
            gb = CALL(b, "fmi2GetReal", "twin", 0, 0, n, f->GetReal(b->c, vr, (size_t)n, vb));
            if (ga != gb || (ga <= fmi2Warning && memcmp(va, vb, (size_t)n * sizeof va[0]) != 0)) {
                int k = 0;
                while (k < n - 1 && !memcmp(&va[k], &vb[k], sizeof va[0])) k++;
                violation("a state restored into another instance does not continue bit-identically: "
                          "'%s' = %.17g vs %.17g after %d steps", f->vars[idx[k]].name, va[k], vb[k], step + 1);
                break;
            }
        }
    }
    if (sb) CALL(b, "fmi2FreeFMUstate", "twin", 0, 0, 0, f->FreeFMUstate(b->c, &sb));
    CALL(a, "fmi2FreeFMUstate", "twin", 0, 0, 0, f->FreeFMUstate(a->c, &sa));
}

/* Calls on a NULL instance: refused, never a crash. */
static void do_null_instance(Ctx *x) {
    const Fmu *f = &x->fmus[x->primary];
    fmi2Real v = 0;
    fmi2ValueReference vr = 0;
    fmi2FMUstate s = NULL;
    fmi2Status st;
    switch (rnd(8)) {
    case 0: st = CALL((Inst *)NULL, "fmi2DoStep", "NULL c", 0, 0, 0, f->DoStep(NULL, 0.0, 1e-3, fmi2True)); break;
    case 1: st = CALL((Inst *)NULL, "fmi2GetReal", "NULL c", 0, 0, 1, f->GetReal(NULL, &vr, 1, &v)); break;
    case 2: st = CALL((Inst *)NULL, "fmi2SetReal", "NULL c", 0, 0, 1, f->SetReal(NULL, &vr, 1, &v)); break;
    case 3: st = CALL((Inst *)NULL, "fmi2Reset", "NULL c", 0, 0, 0, f->Reset(NULL)); break;
    case 4: st = CALL((Inst *)NULL, "fmi2GetFMUstate", "NULL c", 0, 0, 0, f->GetFMUstate(NULL, &s)); break;
    case 5: st = CALL((Inst *)NULL, "fmi2Terminate", "NULL c", 0, 0, 0, f->Terminate(NULL)); break;
    case 6: {
        TraceEntry *e = trace_add("fmi2FreeInstance", -1, 0, 0, 0, "NULL c");
        f->FreeInstance(NULL);
        e->status = 0;
        g_stats.calls++;
        g_stats.ok++;
        return;
    }
    default: {
        const char *tp, *ver;
        TraceEntry *e = trace_add("fmi2GetTypesPlatform/fmi2GetVersion", -1, 0, 0, 0, "");
        tp = f->GetTypesPlatform();
        ver = f->GetVersion();
        e->status = 0;
        g_stats.calls += 2;
        g_stats.ok += 2;
        if (!tp || strcmp(tp, fmi2TypesPlatform)) violation("fmi2GetTypesPlatform returned '%s'", tp ? tp : "(null)");
        if (!ver || strcmp(ver, fmi2Version)) violation("fmi2GetVersion returned '%s'", ver ? ver : "(null)");
        return;
    }
    }
    g_stats.null_instance++;
    if (st != fmi2Error) violation("a call on a NULL instance returned %d", (int)st);
}

/* A uniformly random call, any state. */
static void do_random_call(Ctx *x, Inst *in) {
    switch (rnd(26)) {
    case 0: do_setup(x, in); break;
    case 1: do_simple(x, in, 0); break;
    case 2: do_simple(x, in, 1); break;
    case 3: do_simple(x, in, 2); break;
    case 4: do_simple(x, in, 3); break;
    case 5: do_simple(x, in, 4); break;
    case 6: do_simple(x, in, 5 + (int)rnd(5)); break;
    case 7: do_simple(x, in, 10 + (int)rnd(3)); break;
    case 8: do_set(x, in, 'R', 0); break;
    case 9: do_set(x, in, 'I', 0); break;
    case 10: do_set(x, in, 'B', 0); break;
    case 11: do_set(x, in, 'S', 0); break;
    case 12: do_get(x, in, 'R'); break;
    case 13: do_get(x, in, 'I'); break;
    case 14: do_get(x, in, 'B'); break;
    case 15: do_get(x, in, 'S'); break;
    case 16: do_get_state(x, in); break;
    case 17: do_set_state(x, in); break;
    case 18: do_free_state(x, in); break;
    case 19: do_serialize(x, in); break;
    case 20: do_deserialize(x, in); break;
    case 21: do_input_derivatives(x, in); break;
    case 22: do_output_derivatives(x, in); break;
    case 23: do_step(x, in); break;
    case 24: do_null_instance(x); break;
    default: instantiate_wrong(x); break;
    }
}

static void state_ops(Ctx *x, Inst *in) {
    switch (rnd(10)) {
    case 0: case 1: do_get_state(x, in); break;
    case 2: case 3: do_set_state(x, in); break;
    case 4: do_free_state(x, in); break;
    case 5: case 6: do_serialize(x, in); break;
    case 7: case 8: do_deserialize(x, in); break;
    default: do_twin(x, in); break;
    }
}

/* One action on one instance, weighted by where its shadow says it is. */
static void act(Ctx *x, Inst *in) {
    unsigned p = rnd(1000);
    if (chance(in->chaos ? 120 : 15)) {
        do_random_call(x, in);
        return;
    }
    switch (in->sh.lifecycle) {
    case S_INST:
        if (p < 250) do_setup(x, in);
        else if (p < 600) do_set(x, in, "RRRRRIIBS"[rnd(9)], 0);
        else if (p < 930) do_simple(x, in, 0);
        else if (p < 960) do_input_derivatives(x, in);
        else state_ops(x, in);
        break;
    case S_INIT:
        if (p < 250) do_set(x, in, "RRRRIBS"[rnd(7)], chance(400));
        else if (p < 400) do_get(x, in, "RRRIBS"[rnd(6)]);
        else if (p < 900) do_simple(x, in, 1);
        else if (p < 950) do_input_derivatives(x, in);
        else state_ops(x, in);
        break;
    case S_STEP:
        if (p < 180) do_set(x, in, 'R', 1);
        else if (p < 240) do_input_derivatives(x, in);
        else if (p < 700) {
            if (in->sh.stop_defined && in->sh.time_known && in->sh.time >= in->sh.stop - 1e-12 && !in->chaos)
                do_simple(x, in, chance(700) ? 2 : 3);
            else
                do_step(x, in);
        } else if (p < 800) do_get(x, in, "RRRRIBS"[rnd(7)]);
        else if (p < 830) do_output_derivatives(x, in);
        else if (p < 850) do_simple(x, in, 5 + (int)rnd(5));
        else if (p < 935) state_ops(x, in);
        else if (p < 945) do_twin(x, in);
        else if (p < 960) do_set(x, in, "RIBS"[rnd(4)], 0);
        else if (p < 980) do_simple(x, in, 2);
        else do_simple(x, in, 3);
        break;
    case S_TERM:
        if (p < 200) do_get(x, in, "RRIBS"[rnd(5)]);
        else if (p < 300) do_output_derivatives(x, in);
        else if (p < 400) state_ops(x, in);
        else if (p < 450) do_simple(x, in, 5 + (int)rnd(5));
        else do_simple(x, in, 3);
        break;
    case S_ERR:
        if (p < 500) do_simple(x, in, 3);
        else if (p < 600) do_get(x, in, "RRIBS"[rnd(5)]);
        else if (p < 750) do_set_state(x, in);
        else if (p < 850) state_ops(x, in);
        else do_random_call(x, in); /* must be refused unless allowed */
        break;
    default: /* unknown */
        if (p < 300) do_step(x, in);
        else if (p < 500) do_simple(x, in, 3);
        else do_random_call(x, in);
        break;
    }
}

/* A state and a buffer of another FMU, to offer where they do not belong. */
static void make_foreign(Ctx *x) {
    int fi;
    Inst *in;
    const Fmu *f;
    fmi2FMUstate s = NULL;
    size_t size = 0;
    if (x->n_fmus < 2) return;
    fi = (x->primary + 1 + (int)rnd((unsigned)(x->n_fmus - 1))) % x->n_fmus;
    in = instantiate(x, fi, 0, 0);
    if (!in) return;
    f = in->fmu;
    g_current_fmu = f->name;
    CALL(in, "fmi2SetupExperiment", "foreign", 0, 1, 0, f->SetupExperiment(in->c, fmi2False, 0, 0.0, fmi2True, 1.0));
    CALL(in, "fmi2EnterInitializationMode", "foreign", 0, 0, 0, f->EnterInitializationMode(in->c));
    if (CALL(in, "fmi2ExitInitializationMode", "foreign", 0, 0, 0, f->ExitInitializationMode(in->c)) == fmi2OK) {
        in->sh.lifecycle = S_STEP;
        CALL(in, "fmi2DoStep", "foreign", 0, 1e-3, 0, f->DoStep(in->c, 0.0, 1e-3, fmi2True));
    }
    if (CALL(in, "fmi2GetFMUstate", "foreign", 0, 0, 0, f->GetFMUstate(in->c, &s)) == fmi2OK) {
        add_state(x, in, s, 0, NULL);
        if (CALL(in, "fmi2SerializedFMUstateSize", "foreign", 0, 0, 0, f->SerializedFMUstateSize(in->c, s, &size)) == fmi2OK) {
            unsigned char *buf = malloc(size ? size : 1);
            if (!buf) die("out of memory");
            if (CALL(in, "fmi2SerializeFMUstate", "foreign", 0, 0, size,
                     f->SerializeFMUstate(in->c, s, (fmi2Byte *)buf, size)) == fmi2OK)
                add_buffer(x, buf, size, fi, 0, NULL, f);
            else
                free(buf);
        }
    }
    x->foreign = in;
    g_current_fmu = x->fmus[x->primary].name;
}

static void write_file(const char *path, const char *text) {
    FILE *out = fopen(path, "w");
    if (!out) die("cannot write %s", path);
    fputs(text, out);
    fclose(out);
}

/* Fuzz one FMU for `budget` calls; returns the exit status of the child. */
/* ------------------------------------------------------------------ */
/* Model Exchange: random legal and illegal calling sequences on       */
/* instances made with fmi2ModelExchange, against the standard's table  */
/* (FMI 2.0, 3.2.3) as this harness reads it.                          */

enum {
    LM_SETUP = S_INST,
    LM_ENTER_INIT = S_INST,
    LM_EXIT_INIT = S_INIT,
    LM_GET = S_INIT | S_EVENT | S_CT | S_TERM | S_ERR,
    LM_SET_INPUT = S_INST | S_INIT | S_EVENT | S_CT, /* a continuous input */
    LM_SET_TIME = S_EVENT | S_CT,
    LM_SET_STATES = S_CT,
    LM_GET_STATES = S_EVENT | S_CT | S_TERM | S_ERR, /* derivatives, indicators, states */
    LM_NOMINALS = S_INST | S_EVENT | S_CT | S_TERM | S_ERR,
    LM_ENTER_EVENT = S_EVENT | S_CT,
    LM_NEW_DISCRETE = S_EVENT,
    LM_ENTER_CT = S_EVENT,
    LM_COMPLETED = S_CT,
    LM_TERMINATE = S_EVENT | S_CT,
    LM_ANY = S_INST | S_INIT | S_EVENT | S_CT | S_TERM | S_ERR
};

/* A legal call with valid arguments must succeed; an illegal one must be refused.
   `before`: the shadow state before the call (end() has moved it to S_ERR on fmi2Error). */
static void me_expect(Inst *in, int before, const char *call, fmi2Status st, int legal, int valid, int next_state) {
    if (before == S_UNKNOWN) return;
    if (!(before & legal) || !valid) {
        if (st != fmi2Error)
            violation("%s (state %d, %s) returned %d, not fmi2Error", call, before,
                      valid ? "not allowed there" : "invalid arguments", (int)st);
        in->sh.lifecycle = S_ERR;
        return;
    }
    if (st > fmi2Warning && g_alloc_refused) { /* out of memory (the allocator's cap): refused, with a line */
        in->sh.lifecycle = S_ERR;
        return;
    }
    if (st > fmi2Warning) {
        violation("%s, legal in state %d with valid arguments, returned %d", call, before, (int)st);
        in->sh.lifecycle = S_UNKNOWN;
        return;
    }
    if (next_state) in->sh.lifecycle = next_state;
}

static int me_finite(const fmi2Real *v, size_t n) {
    for (size_t k = 0; k < n; k++)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* A vector length for an ME call: mostly the model's, sometimes not; the array sometimes NULL. */
static size_t me_length(size_t n, int *valid, int *null_array) {
    size_t len = n;
    *null_array = chance(60) && n > 0;
    if (chance(80)) len = n + 1 + rnd(3);
    else if (chance(40) && n > 0) len = n - 1;
    *valid = len == n && !*null_array;
    return len;
}

static void act_me_few(Ctx *x, Inst *in);

/* Mostly the calls an importer makes next in the instance's state (so that sequences reach
   Continuous-Time Mode and events), the case numbers of me_act. */
static unsigned me_orderly(const Inst *in) {
    static const unsigned instantiated[] = {0, 1, 1, 17}, initialising[] = {2, 2, 16, 17},
                          event[] = {4, 4, 6, 6, 16, 17, 9, 21},
                          continuous[] = {9, 10, 12, 12, 14, 7, 7, 16, 17, 9, 10, 12, 7, 3, 19, 21},
                          finished[] = {20, 20, 15, 16};
#define PICK(a) a[rnd(sizeof a / sizeof a[0])]
    switch (in->sh.lifecycle) {
    case S_INST: return in->sh.stop_defined ? PICK(instantiated) : 0; /* a stop time bounds the road to generate */
    case S_INIT: return PICK(initialising);
    case S_EVENT: return PICK(event);
    case S_CT: return PICK(continuous);
    default: return PICK(finished);
    }
#undef PICK
}

static void me_act(Ctx *x, Inst *in) {
    const Fmu *f = in->fmu;
    fmi2Real buf[64], more[64];
    fmi2Status st;
    int valid = 1, null_array = 0;
    const char *name;
    int before = in->sh.lifecycle;
/* me_expect with the state before this call, then the state before the next one */
#define ME_EXPECT(...) (me_expect(in, before, __VA_ARGS__), before = in->sh.lifecycle)
    switch (in->chaos ? rnd(22) : me_orderly(in)) {
    case 0:
        name = "fmi2SetupExperiment";
        st = CALL(in, name, "", 0, 0, 0, f->SetupExperiment(in->c, fmi2False, 0.0, 0.0, fmi2True, 5.0));
        if (st <= fmi2Warning) in->sh.stop_defined = 1;
        ME_EXPECT(name, st, LM_SETUP, 1, 0);
        break;
    case 1:
        name = "fmi2EnterInitializationMode";
        st = CALL(in, name, "", 0, 0, 0, f->EnterInitializationMode(in->c));
        ME_EXPECT(name, st, LM_ENTER_INIT, 1, S_INIT);
        break;
    case 2:
        name = "fmi2ExitInitializationMode";
        st = CALL(in, name, "", 0, 0, 0, f->ExitInitializationMode(in->c));
        ME_EXPECT(name, st, LM_EXIT_INIT, 1, S_EVENT);
        break;
    case 3:
        name = "fmi2EnterEventMode";
        st = CALL(in, name, "", 0, 0, 0, f->EnterEventMode(in->c));
        ME_EXPECT(name, st, LM_ENTER_EVENT, 1, S_EVENT);
        break;
    case 4: case 5: {
        fmi2EventInfo info;
        int give = !chance(80);
        memset(&info, 0xA5, sizeof info);
        name = "fmi2NewDiscreteStates";
        st = CALL(in, name, give ? "" : "NULL info", 0, 0, 0, f->NewDiscreteStates(in->c, give ? &info : NULL));
        if (st <= fmi2Warning && give) g_stats.me_events++;
        if (st <= fmi2Warning && give &&
            ((unsigned)info.newDiscreteStatesNeeded > 1 || (unsigned)info.terminateSimulation > 1 ||
             (unsigned)info.nominalsOfContinuousStatesChanged > 1 || (unsigned)info.valuesOfContinuousStatesChanged > 1 ||
             (unsigned)info.nextEventTimeDefined > 1 || (info.nextEventTimeDefined && !isfinite(info.nextEventTime))))
            violation("fmi2NewDiscreteStates filled fmi2EventInfo with values that are not fmi2Boolean or a finite time");
        ME_EXPECT(name, st, LM_NEW_DISCRETE, give, 0);
        break;
    }
    case 6:
        name = "fmi2EnterContinuousTimeMode";
        st = CALL(in, name, "", 0, 0, 0, f->EnterContinuousTimeMode(in->c));
        ME_EXPECT(name, st, LM_ENTER_CT, 1, S_CT);
        break;
    case 7: case 8: {
        fmi2Boolean enter = 7, term = 7;
        int give = !chance(80);
        name = "fmi2CompletedIntegratorStep";
        st = CALL(in, name, give ? "" : "NULL flags", 0, 0, 0,
                  f->CompletedIntegratorStep(in->c, fmi2True, give || chance(500) ? &enter : NULL, give ? &term : NULL));
        if (st <= fmi2Warning && give) g_stats.me_steps++;
        if (st <= fmi2Warning && give && ((unsigned)enter > 1 || (unsigned)term > 1))
            violation("fmi2CompletedIntegratorStep returned flags that are not fmi2Boolean");
        ME_EXPECT(name, st, LM_COMPLETED, give, 0);
        break;
    }
    case 9: {
        double t = chance(60) ? (chance(500) ? NAN : INFINITY) : in->sh.time + 1e-3 * rnd_unit();
        name = "fmi2SetTime";
        st = CALL(in, name, "", t, 0, 0, f->SetTime(in->c, t));
        if (st <= fmi2Warning) in->sh.time = t;
        ME_EXPECT(name, st, LM_SET_TIME, isfinite(t), 0);
        break;
    }
    case 10: case 11: { /* states: read, move a little, write back (sometimes wrong) */
        size_t nx = (size_t)f->n_states, n;
        int bad_value = chance(50) && nx > 0;
        if (in->sh.lifecycle & LM_GET_STATES) {
            st = CALL(in, "fmi2GetContinuousStates", "", 0, 0, nx, f->GetContinuousStates(in->c, buf, nx));
            ME_EXPECT("fmi2GetContinuousStates", st, LM_GET_STATES, 1, 0);
        } else {
            for (size_t k = 0; k < nx; k++) buf[k] = 0.0;
        }
        for (size_t k = 0; k < nx; k++) buf[k] += 1e-4 * (rnd_unit() - 0.5);
        if (bad_value) buf[rnd((unsigned)nx)] = chance(500) ? NAN : -INFINITY;
        n = me_length(nx, &valid, &null_array);
        name = "fmi2SetContinuousStates";
        st = CALL(in, name, "", 0, 0, n, f->SetContinuousStates(in->c, null_array ? NULL : buf, n));
        ME_EXPECT(name, st, LM_SET_STATES, valid && !bad_value, 0);
        break;
    }
    case 12: case 13: {
        size_t nx = (size_t)f->n_states, n = me_length(nx, &valid, &null_array);
        name = "fmi2GetDerivatives";
        st = CALL(in, name, "", 0, 0, n, f->GetDerivatives(in->c, null_array ? NULL : buf, n));
        if (st <= fmi2Warning && valid && !me_finite(buf, nx)) violation("fmi2GetDerivatives returned a non-finite value");
        ME_EXPECT(name, st, LM_GET_STATES, valid, 0);
        break;
    }
    case 14: {
        size_t nz = (size_t)f->n_indicators, n = me_length(nz, &valid, &null_array);
        name = "fmi2GetEventIndicators";
        st = CALL(in, name, "", 0, 0, n, f->GetEventIndicators(in->c, null_array ? NULL : buf, n));
        if (st <= fmi2Warning && valid && !me_finite(buf, nz)) violation("fmi2GetEventIndicators returned a non-finite value");
        ME_EXPECT(name, st, LM_GET_STATES, valid, 0);
        break;
    }
    case 15: {
        size_t nx = (size_t)f->n_states, n = me_length(nx, &valid, &null_array);
        int nominals = chance(500);
        name = nominals ? "fmi2GetNominalsOfContinuousStates" : "fmi2GetContinuousStates";
        st = CALL(in, name, "", 0, 0, n, nominals ? f->GetNominalsOfContinuousStates(in->c, null_array ? NULL : buf, n)
                                                  : f->GetContinuousStates(in->c, null_array ? NULL : buf, n));
        if (st <= fmi2Warning && valid && nominals)
            for (size_t k = 0; k < nx; k++)
                if (!(buf[k] > 0.0) || !isfinite(buf[k])) violation("fmi2GetNominalsOfContinuousStates: %g", buf[k]);
        ME_EXPECT(name, st, nominals ? LM_NOMINALS : LM_GET_STATES, valid, 0);
        break;
    }
    case 16: { /* every Real output, finite once running */
        int idx[512], n = vars_of(f, 'R', idx, is_output);
        fmi2ValueReference vr[512];
        for (int k = 0; k < n; k++) vr[k] = f->vars[idx[k]].vr;
        name = "fmi2GetReal";
        st = CALL(in, name, "outputs", 0, 0, n, f->GetReal(in->c, vr, (size_t)n, more));
        if (st <= fmi2Warning && (in->sh.lifecycle & (S_EVENT | S_CT)) && !me_finite(more, (size_t)n))
            violation("fmi2GetReal in Model Exchange returned a non-finite output");
        /* an output may fail to compute only in the error state, where getters are not checked */
        if (in->sh.lifecycle != S_ERR) ME_EXPECT(name, st, LM_GET, 1, 0);
        break;
    }
    case 17: { /* the continuous Real inputs, small values */
        int idx[512], n = vars_of(f, 'R', idx, is_real_input);
        fmi2ValueReference vr[512];
        for (int k = 0; k < n && k < 64; k++) {
            vr[k] = f->vars[idx[k]].vr;
            more[k] = 1e-2 * sin(7.0 * in->sh.time + k) + (f->vars[idx[k]].has_min ? fmax(f->vars[idx[k]].min, 0.0) : 0.0);
        }
        if (n > 64) n = 64;
        name = "fmi2SetReal";
        st = CALL(in, name, "inputs", 0, 0, n, f->SetReal(in->c, vr, (size_t)n, more));
        ME_EXPECT(name, st, LM_SET_INPUT, 1, 0);
        break;
    }
    case 18: { /* Co-Simulation functions on a Model Exchange instance */
        fmi2Real v = 0.0, d = 1.0;
        fmi2Integer order = 1;
        int idx[512], n = vars_of(f, 'R', idx, is_real_input);
        fmi2ValueReference vr = n ? f->vars[idx[0]].vr : 0;
        switch (rnd(4)) {
        case 0: name = "fmi2DoStep"; st = CALL(in, name, "", 0, 1e-3, 0, f->DoStep(in->c, in->sh.time, 1e-3, fmi2True)); break;
        case 1: name = "fmi2SetRealInputDerivatives";
            st = CALL(in, name, "", 0, 0, 1, f->SetRealInputDerivatives(in->c, &vr, 1, &order, &d)); break;
        case 2: name = "fmi2GetRealOutputDerivatives";
            st = CALL(in, name, "", 0, 0, 1, f->GetRealOutputDerivatives(in->c, &vr, 1, &order, &v)); break;
        default: name = "fmi2GetRealStatus"; st = CALL(in, name, "", 0, 0, 0, f->GetRealStatus(in->c, fmi2LastSuccessfulTime, &v)); break;
        }
        ME_EXPECT(name, st, LM_ANY, 0, 0);
        break;
    }
    case 19:
        name = "fmi2Terminate";
        st = CALL(in, name, "", 0, 0, 0, f->Terminate(in->c));
        ME_EXPECT(name, st, LM_TERMINATE, 1, S_TERM);
        break;
    case 20:
        name = "fmi2Reset";
        st = CALL(in, name, "", 0, 0, 0, f->Reset(in->c));
        ME_EXPECT(name, st, LM_ANY, 1, S_INST);
        in->sh.time = 0.0;
        in->sh.stop_defined = 0;
        break;
    default: { /* the FMU state: save, restore (the lifecycle comes back with it), free */
        fmi2FMUstate saved = NULL;
        int lifecycle = before;
        double t = in->sh.time;
        st = CALL(in, "fmi2GetFMUstate", "", 0, 0, 0, f->GetFMUstate(in->c, &saved));
        ME_EXPECT("fmi2GetFMUstate", st, LM_ANY, 1, 0);
        if (st > fmi2Warning) break;
        if (chance(500)) act_me_few(x, in);
        before = in->sh.lifecycle;
        st = CALL(in, "fmi2SetFMUstate", "", 0, 0, 0, f->SetFMUstate(in->c, saved));
        ME_EXPECT("fmi2SetFMUstate", st, LM_ANY, 1, lifecycle);
        in->sh.time = t;
        st = CALL(in, "fmi2FreeFMUstate", "", 0, 0, 0, f->FreeFMUstate(in->c, &saved));
        ME_EXPECT("fmi2FreeFMUstate", st, LM_ANY, 1, 0);
        g_stats.restores++;
        break;
    }
    }
}
#undef ME_EXPECT

/* A few calls between saving and restoring a state (they may save and restore one of their own). */
static void act_me_few(Ctx *x, Inst *in) {
    for (int k = 0; k < 4; k++) me_act(x, in);
}

/* Model Exchange calls on instances of the primary FMU, a few at a time alive. */
static void fuzz_model_exchange(Ctx *x, unsigned long budget) {
    const Fmu *f = &x->fmus[x->primary];
    Inst *me[2] = {NULL, NULL};
    unsigned long start = g_stats.calls, stop = g_stats.calls + budget;
    while (g_stats.calls < stop) {
        int k = (int)rnd(2);
        if (!me[k]) {
            me[k] = instantiate_as(x, x->primary, chance(300), 0, fmi2ModelExchange);
            if (me[k]) me[k]->sh.lifecycle = S_INST;
            continue;
        }
        if (chance(me[k]->chaos ? 6 : 1)) {
            f->FreeInstance(me[k]->c);
            g_stats.calls++;
            g_stats.ok++;
            drop_inst(me[k]);
            me[k] = NULL;
            continue;
        }
        me_act(x, me[k]);
    }
    for (int k = 0; k < 2; k++)
        if (me[k]) {
            f->FreeInstance(me[k]->c);
            g_stats.calls++;
            g_stats.ok++;
            drop_inst(me[k]);
        }
    g_stats.me_calls = g_stats.calls - start;
}

static int fuzz_one(Fmu *fmus, int n_fmus, int primary, uint64_t seed, unsigned long budget) {
    Ctx x;
    const Fmu *f = &fmus[primary];
    memset(&x, 0, sizeof x);
    x.fmus = fmus;
    x.n_fmus = n_fmus;
    x.primary = primary;
    rng_state = seed ^ hash_text(f->name);
    g_current_fmu = f->name;
    memset(&g_stats, 0, sizeof g_stats);
    {
        const char *dir = getenv("TMPDIR") && getenv("TMPDIR")[0] ? getenv("TMPDIR") : "/tmp";
        snprintf(x.csv_path, sizeof x.csv_path, "%.180s/fmu_fuzz_%d_profile.csv", dir, (int)getpid());
        snprintf(x.empty_path, sizeof x.empty_path, "%.180s/fmu_fuzz_%d_empty.csv", dir, (int)getpid());
    }
    {
        char text[4096];
        size_t len = 0;
        for (int k = 0; k <= 100 && len < sizeof text - 64; k++)
            len += (size_t)snprintf(text + len, sizeof text - len, "%g,%g\n", 5.0 * k, 0.01 * sin(0.7 * k));
        write_file(x.csv_path, text);
        write_file(x.empty_path, "");
    }
    memset(g_long_string, 'a', sizeof g_long_string - 1);
    g_long_string[sizeof g_long_string - 1] = '\0';
    for (size_t k = 100; k < sizeof g_long_string - 1; k += 97) g_long_string[k] = '%';
    make_foreign(&x);
    while (g_stats.calls < budget - budget / 4) { /* the last quarter: Model Exchange */
        Inst *in;
        if (x.n_inst == 0 || (x.n_inst < 3 && chance(8))) {
            int chaos = chance(450);
            unsigned fail = chance(60) ? 20 + rnd(200) : 0;
            Inst *made = instantiate(&x, primary, chaos, fail);
            if (made) x.inst[x.n_inst++] = made;
            continue;
        }
        if (chance(4)) {
            instantiate_wrong(&x);
            continue;
        }
        if (chance(3)) {
            do_null_instance(&x);
            continue;
        }
        in = x.inst[rnd((unsigned)x.n_inst)];
        if (chance(in->chaos ? 6 : 3)) {
            free_inst(&x, in);
            continue;
        }
        act(&x, in);
    }
    while (x.n_inst) free_inst(&x, x.inst[0]);
    fuzz_model_exchange(&x, g_stats.calls < budget ? budget - g_stats.calls : 0);
    if (x.foreign) {
        Inst *fo = x.foreign;
        g_current_fmu = fo->fmu->name;
        free_states_of(&x, fo);
        fo->fmu->FreeInstance(fo->c);
        g_stats.calls++;
        g_stats.ok++;
        drop_inst(fo);
        g_current_fmu = f->name;
    }
    for (int k = 0; k < x.n_buffers; k++) {
        free(x.buffers[k].bytes);
        free(x.buffers[k].sh.bad);
    }
    if (x.n_states) violation("%d FMU states left over by the harness", x.n_states);
    if (g_live_blocks || g_live_bytes)
        violation("%zu blocks (%zu bytes) allocated through allocateMemory were never freed", g_live_blocks, g_live_bytes);
    remove(x.csv_path);
    remove(x.empty_path);
    printf("fmu %s calls=%lu ok=%lu warning=%lu discard=%lu error=%lu refusals=%lu steps=%lu restores=%lu twins=%lu "
           "me_calls=%lu me_steps=%lu me_events=%lu allocs=%zu violations=%lu crashes=0\n",
           f->name, g_stats.calls, g_stats.ok, g_stats.warning, g_stats.discard, g_stats.error,
           g_stats.discard + g_stats.error, g_stats.steps, g_stats.restores, g_stats.twins, g_stats.me_calls,
           g_stats.me_steps, g_stats.me_events, g_allocs, g_stats.violations);
    fflush(stdout);
    return g_stats.violations ? 1 : 0;
}

static int fuzz_main(int argc, char **argv) {
    uint64_t seed;
    unsigned long budget;
    int jobs, n_fmus = argc - 4, running = 0, next = 0, crashes = 0, failed = 0;
    Fmu *fmus;
    pid_t *pids;
    int (*pipes)[2];
    char **lines;
    unsigned long tot_calls = 0, tot_ok = 0, tot_ref = 0, tot_viol = 0;
    if (argc < 5) die("usage: fuzz SEED CALLS_PER_FMU JOBS DESC...");
    seed = strtoull(argv[1], NULL, 10);
    budget = strtoul(argv[2], NULL, 10);
    jobs = atoi(argv[3]);
    if (jobs < 1) jobs = 1;
    fmus = calloc((size_t)n_fmus, sizeof *fmus);
    pids = calloc((size_t)n_fmus, sizeof *pids);
    pipes = calloc((size_t)n_fmus, sizeof *pipes);
    lines = calloc((size_t)n_fmus, sizeof *lines);
    if (!fmus || !pids || !pipes || !lines) die("out of memory");
    for (int k = 0; k < n_fmus; k++) load_description(&fmus[k], argv[4 + k]);
    /* Each FMU in a child: a crash or a sanitizer report ends only that child. */
    while (next < n_fmus || running) {
        if (next < n_fmus && running < jobs) {
            int k = next++;
            if (pipe(pipes[k]) != 0) die("pipe: %s", strerror(errno));
            fflush(stdout);
            fflush(stderr);
            pids[k] = fork();
            if (pids[k] < 0) die("fork: %s", strerror(errno));
            if (pids[k] == 0) {
                int rc;
                close(pipes[k][0]);
                if (dup2(pipes[k][1], STDOUT_FILENO) < 0) _exit(70);
                for (int j = 0; j < n_fmus; j++) load_library(&fmus[j]);
                for (int j = 0; j < n_fmus; j++) free(lines[j]);
                rc = fuzz_one(fmus, n_fmus, k, seed, budget);
                g_current_fmu = "exit";
                for (int j = 0; j < n_fmus; j++) free(fmus[j].vars);
                free(fmus); free(pids); free(pipes); free(lines);
                exit(rc);
            }
            close(pipes[k][1]);
            running++;
            continue;
        }
        {
            int status;
            pid_t done = wait(&status);
            int k;
            if (done < 0) die("wait: %s", strerror(errno));
            for (k = 0; k < n_fmus && pids[k] != done; k++) {}
            if (k == n_fmus) continue;
            running--;
            {
                char buf[2048];
                ssize_t got = read(pipes[k][0], buf, sizeof buf - 1);
                buf[got > 0 ? got : 0] = '\0';
                close(pipes[k][0]);
                lines[k] = strdup(buf);
            }
            if (WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) > 1)) {
                crashes++;
                failed = 1;
                fprintf(stderr, "CRASH [%s]: the fuzzing child %s %d\n", fmus[k].name,
                        WIFSIGNALED(status) ? "died of signal" : "exited with status",
                        WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status));
                free(lines[k]);
                lines[k] = NULL;
            } else if (WEXITSTATUS(status) != 0)
                failed = 1;
        }
    }
    for (int k = 0; k < n_fmus; k++) {
        unsigned long c = 0, o = 0, r = 0, v = 0;
        const char *p;
        if (!lines[k]) {
            printf("fmu %s calls=? crashes=1\n", fmus[k].name);
            continue;
        }
        fputs(lines[k], stdout);
        if ((p = strstr(lines[k], "calls="))) c = strtoul(p + 6, NULL, 10);
        if ((p = strstr(lines[k], " ok="))) o = strtoul(p + 4, NULL, 10);
        if ((p = strstr(lines[k], "refusals="))) r = strtoul(p + 9, NULL, 10);
        if ((p = strstr(lines[k], "violations="))) v = strtoul(p + 11, NULL, 10);
        tot_calls += c;
        tot_ok += o;
        tot_ref += r;
        tot_viol += v;
        free(lines[k]);
    }
    printf("total fmus=%d calls=%lu ok=%lu refusals=%lu violations=%lu crashes=%d\n", n_fmus, tot_calls, tot_ok,
           tot_ref, tot_viol, crashes);
    for (int k = 0; k < n_fmus; k++) free(fmus[k].vars);
    free(fmus); free(pids); free(pipes); free(lines);
    return failed ? 1 : 0;
}

/* ------------------------------------------------------------------ */
/* simulate: one full, valid life cycle, for valgrind.                 */

static int sim_failures;

static fmi2Status sim_check(const char *what, fmi2Status st, fmi2Status want) {
    g_stats.calls++;
    if (st != want) {
        fprintf(stderr, "simulate [%s]: %s returned %d, expected %d\n%s", g_current_fmu, what, (int)st, (int)want,
                g_log.text);
        sim_failures++;
    }
    return st;
}

#define SIM(what, expr, want) (begin(f, in), sim_check(what, (expr), (want)))

static void sim_run(const Fmu *f, Inst *in, int steps, double h, double t0, double *rows, int n_out,
                    const fmi2ValueReference *out_vr) {
    int in_idx[512], n_in = vars_of(f, 'R', in_idx, is_real_input);
    for (int k = 0; k < steps; k++) {
        double t = t0 + k * h;
        fmi2ValueReference vr[512];
        fmi2Real v[512];
        for (int j = 0; j < n_in; j++) {
            const Var *var = &f->vars[in_idx[j]];
            vr[j] = var->vr;
            v[j] = 1e-2 * sin(7.0 * t + j) + (var->has_min ? fmax(var->min, 0.0) : 0.0);
            if (var->has_max && v[j] > var->max) v[j] = var->max;
        }
        if (n_in) SIM("fmi2SetReal", f->SetReal(in->c, vr, (size_t)n_in, v), fmi2OK);
        if (n_in && f->interp) {
            fmi2Integer order = 1;
            fmi2Real d = 7e-2 * cos(7.0 * t);
            if (f->vars[in_idx[0]].variability == V_CONTINUOUS)
                SIM("fmi2SetRealInputDerivatives", f->SetRealInputDerivatives(in->c, vr, 1, &order, &d), fmi2OK);
        }
        SIM("fmi2DoStep", f->DoStep(in->c, t, h, fmi2True), fmi2OK);
        if (n_out) SIM("fmi2GetReal", f->GetReal(in->c, out_vr, (size_t)n_out, rows + (size_t)k * n_out), fmi2OK);
    }
}

static void sim_init(const Fmu *f, Inst *in, double stop) {
    SIM("fmi2SetupExperiment", f->SetupExperiment(in->c, fmi2False, 0.0, 0.0, fmi2True, stop), fmi2OK);
    /* every parameter set to its start value, as an importer does */
    for (int k = 0; k < f->n_vars; k++) {
        const Var *v = &f->vars[k];
        fmi2ValueReference vr = v->vr;
        if (v->causality != C_PARAMETER || v->variability == V_CONSTANT) continue;
        if (v->kind == 'R') {
            fmi2Real r = v->start;
            SIM("fmi2SetReal", f->SetReal(in->c, &vr, 1, &r), fmi2OK);
        } else if (v->kind == 'I') {
            fmi2Integer i = (fmi2Integer)v->start;
            SIM("fmi2SetInteger", f->SetInteger(in->c, &vr, 1, &i), fmi2OK);
        } else if (v->kind == 'B') {
            fmi2Boolean b = v->start != 0.0;
            SIM("fmi2SetBoolean", f->SetBoolean(in->c, &vr, 1, &b), fmi2OK);
        }
    }
    SIM("fmi2EnterInitializationMode", f->EnterInitializationMode(in->c), fmi2OK);
    SIM("fmi2ExitInitializationMode", f->ExitInitializationMode(in->c), fmi2OK);
}

/* One Model Exchange life cycle, integrated with explicit Euler as the simplest importer would:
   states, derivatives, event indicators, step and time events, a saved state restored, and a
   wrong call (nx + 1) refused with fmi2Error. */
static void sim_model_exchange(const Fmu *f, Ctx *x, int n_out, const fmi2ValueReference *out_vr, double stop) {
    Inst *in = instantiate_as(x, 0, 0, 0, fmi2ModelExchange);
    int in_idx[512], n_in = vars_of(f, 'R', in_idx, is_real_input);
    size_t nx = (size_t)f->n_states, nz = (size_t)f->n_indicators;
    fmi2Real xs[64], dx[64], z[64], out[512];
    fmi2EventInfo info;
    fmi2FMUstate saved = NULL;
    double h = 1e-4;
    if (!in) die("%s: fmi2Instantiate (Model Exchange) failed", f->name);
    if (nx > 64 || nz > 64) die("%s: more than 64 states or event indicators", f->name);
    sim_init(f, in, stop);
    SIM("fmi2NewDiscreteStates", f->NewDiscreteStates(in->c, &info), fmi2OK);
    SIM("fmi2EnterContinuousTimeMode", f->EnterContinuousTimeMode(in->c), fmi2OK);
    SIM("fmi2GetNominalsOfContinuousStates", f->GetNominalsOfContinuousStates(in->c, xs, nx), fmi2OK);
    for (int k = 1; k <= 1000; k++) {
        double t = k * h;
        fmi2Boolean enter = fmi2False, terminate = fmi2False;
        fmi2ValueReference vr[512];
        fmi2Real v[512];
        SIM("fmi2GetContinuousStates", f->GetContinuousStates(in->c, xs, nx), fmi2OK);
        SIM("fmi2GetDerivatives", f->GetDerivatives(in->c, dx, nx), fmi2OK);
        for (size_t j = 0; j < nx; j++) xs[j] += h * dx[j];
        SIM("fmi2SetTime", f->SetTime(in->c, t), fmi2OK);
        SIM("fmi2SetContinuousStates", f->SetContinuousStates(in->c, xs, nx), fmi2OK);
        for (int j = 0; j < n_in; j++) {
            const Var *var = &f->vars[in_idx[j]];
            vr[j] = var->vr;
            v[j] = 1e-2 * sin(7.0 * t + j) + (var->has_min ? fmax(var->min, 0.0) : 0.0);
        }
        if (n_in) SIM("fmi2SetReal", f->SetReal(in->c, vr, (size_t)n_in, v), fmi2OK);
        SIM("fmi2GetEventIndicators", f->GetEventIndicators(in->c, z, nz), fmi2OK);
        SIM("fmi2CompletedIntegratorStep", f->CompletedIntegratorStep(in->c, fmi2True, &enter, &terminate), fmi2OK);
        if (enter || (info.nextEventTimeDefined && t >= info.nextEventTime)) {
            SIM("fmi2EnterEventMode", f->EnterEventMode(in->c), fmi2OK);
            SIM("fmi2NewDiscreteStates", f->NewDiscreteStates(in->c, &info), fmi2OK);
            SIM("fmi2EnterContinuousTimeMode", f->EnterContinuousTimeMode(in->c), fmi2OK);
        }
        if (k == 500) SIM("fmi2GetFMUstate", f->GetFMUstate(in->c, &saved), fmi2OK);
        if (n_out) {
            SIM("fmi2GetReal", f->GetReal(in->c, out_vr, (size_t)n_out, out), fmi2OK);
            for (int j = 0; j < n_out; j++)
                if (!isfinite(out[j])) {
                    fprintf(stderr, "simulate [%s]: Model Exchange output %d is %g\n", f->name, j, out[j]);
                    sim_failures++;
                    break;
                }
        }
    }
    SIM("fmi2SetFMUstate", f->SetFMUstate(in->c, saved), fmi2OK);
    SIM("fmi2GetDerivatives (restored)", f->GetDerivatives(in->c, dx, nx), fmi2OK);
    SIM("fmi2FreeFMUstate", f->FreeFMUstate(in->c, &saved), fmi2OK);
    SIM("fmi2Terminate", f->Terminate(in->c), fmi2OK);
    SIM("fmi2GetDerivatives (nx + 1)", f->GetDerivatives(in->c, dx, nx + 1), fmi2Error);
    f->FreeInstance(in->c);
    g_stats.calls++;
    drop_inst(in);
}

static int simulate_main(int argc, char **argv) {
    Fmu fmu;
    const Fmu *f = &fmu;
    Inst *in, *other;
    Ctx x;
    int idx[512], n_out, steps = 300, more = 50;
    fmi2ValueReference out_vr[512];
    double *ref, *again, h = 2e-3, stop = 2.0;
    fmi2FMUstate s = NULL, s2 = NULL;
    size_t size = 0;
    unsigned char *blob;
    if (argc != 2) die("usage: simulate DESC");
    load_description(&fmu, argv[1]);
    load_library(&fmu);
    g_current_fmu = fmu.name;
    memset(&x, 0, sizeof x);
    x.fmus = &fmu;
    x.n_fmus = 1;
    n_out = vars_of(f, 'R', idx, is_output);
    for (int k = 0; k < n_out; k++) out_vr[k] = f->vars[idx[k]].vr;
    ref = calloc((size_t)(steps + more) * (size_t)(n_out ? n_out : 1), sizeof *ref);
    again = calloc((size_t)(steps + more) * (size_t)(n_out ? n_out : 1), sizeof *again);
    if (!ref || !again) die("out of memory");

    in = instantiate(&x, 0, 0, 0);
    other = instantiate(&x, 0, 0, 0);
    if (!in || !other) die("%s: fmi2Instantiate failed", fmu.name);
    sim_init(f, in, stop);
    sim_init(f, other, stop);
    sim_run(f, in, steps, h, 0.0, ref, n_out, out_vr);
    for (int k = 0; k < n_out * steps; k++)
        if (!isfinite(ref[k])) {
            fprintf(stderr, "simulate [%s]: output %s is %g\n", fmu.name, f->vars[idx[k % n_out]].name, ref[k]);
            sim_failures++;
            break;
        }
    /* the other getters */
    {
        int ci[512], n;
        fmi2ValueReference vr[512];
        fmi2Integer iv[512];
        fmi2Boolean bv[512];
        fmi2String sv[512];
        if ((n = vars_of(f, 'I', ci, NULL))) {
            for (int k = 0; k < n; k++) vr[k] = f->vars[ci[k]].vr;
            SIM("fmi2GetInteger", f->GetInteger(in->c, vr, (size_t)n, iv), fmi2OK);
        }
        if ((n = vars_of(f, 'B', ci, NULL))) {
            for (int k = 0; k < n; k++) vr[k] = f->vars[ci[k]].vr;
            SIM("fmi2GetBoolean", f->GetBoolean(in->c, vr, (size_t)n, bv), fmi2OK);
        }
        if ((n = vars_of(f, 'S', ci, NULL))) {
            for (int k = 0; k < n; k++) vr[k] = f->vars[ci[k]].vr;
            SIM("fmi2GetString", f->GetString(in->c, vr, (size_t)n, sv), fmi2OK);
        }
        if (f->max_order >= 1 && n_out) {
            fmi2Integer order = 1;
            fmi2Real d;
            SIM("fmi2GetRealOutputDerivatives", f->GetRealOutputDerivatives(in->c, out_vr, 1, &order, &d), fmi2OK);
        }
    }
    /* state: save, run on, restore, run again: identical */
    SIM("fmi2GetFMUstate", f->GetFMUstate(in->c, &s), fmi2OK);
    sim_run(f, in, more, h, steps * h, ref + (size_t)steps * n_out, n_out, out_vr);
    SIM("fmi2GetFMUstate (reuse)", f->GetFMUstate(in->c, &s), fmi2OK); /* overwrite in place */
    SIM("fmi2SerializedFMUstateSize", f->SerializedFMUstateSize(in->c, s, &size), fmi2OK);
    blob = malloc(size ? size : 1);
    if (!blob) die("out of memory");
    SIM("fmi2SerializeFMUstate", f->SerializeFMUstate(in->c, s, (fmi2Byte *)blob, size), fmi2OK);
    SIM("fmi2DeSerializeFMUstate", f->DeSerializeFMUstate(other->c, (fmi2Byte *)blob, size, &s2), fmi2OK);
    SIM("fmi2DeSerializeFMUstate (reuse)", f->DeSerializeFMUstate(other->c, (fmi2Byte *)blob, size, &s2), fmi2OK);
    free(blob);
    SIM("fmi2FreeFMUstate", f->FreeFMUstate(in->c, &s), fmi2OK);
    /* rerun from a saved state on the other instance: identical rows */
    SIM("fmi2Reset", f->Reset(other->c), fmi2OK);
    sim_init(f, other, stop);
    SIM("fmi2GetFMUstate", f->GetFMUstate(other->c, &s), fmi2OK);
    sim_run(f, other, steps, h, 0.0, again, n_out, out_vr);
    if (n_out && memcmp(ref, again, (size_t)steps * n_out * sizeof *ref)) {
        fprintf(stderr, "simulate [%s]: a second instance gives other results\n", fmu.name);
        sim_failures++;
    }
    SIM("fmi2SetFMUstate", f->SetFMUstate(other->c, s), fmi2OK);
    sim_run(f, other, 10, h, 0.0, again, n_out, out_vr);
    if (n_out && memcmp(ref, again, (size_t)10 * n_out * sizeof *ref)) {
        fprintf(stderr, "simulate [%s]: restoring a state does not continue identically\n", fmu.name);
        sim_failures++;
    }
    /* a deserialised state, set, continues like the original */
    SIM("fmi2SetFMUstate (deserialised)", f->SetFMUstate(other->c, s2), fmi2OK);
    sim_run(f, other, more, h, (steps + more) * h, again, n_out, out_vr);
    /* refusals on the way log and are survived */
    {
        fmi2ValueReference bad = 0xFFFFFFF0u;
        fmi2Real r = 0;
        SIM("fmi2GetReal (bad vr)", f->GetReal(in->c, &bad, 1, &r), fmi2Error);
        SIM("fmi2Reset", f->Reset(in->c), fmi2OK);
        SIM("fmi2DoStep (instantiated)", f->DoStep(in->c, 0.0, h, fmi2True), fmi2Error);
        SIM("fmi2Reset", f->Reset(in->c), fmi2OK);
    }
    /* reset, initialise again: the same results as the first run */
    sim_init(f, in, stop);
    sim_run(f, in, steps, h, 0.0, again, n_out, out_vr);
    if (n_out && memcmp(ref, again, (size_t)steps * n_out * sizeof *ref)) {
        fprintf(stderr, "simulate [%s]: after fmi2Reset the results differ\n", fmu.name);
        sim_failures++;
    }
    SIM("fmi2Terminate", f->Terminate(in->c), fmi2OK);
    SIM("fmi2Terminate", f->Terminate(other->c), fmi2OK);
    SIM("fmi2FreeFMUstate", f->FreeFMUstate(other->c, &s), fmi2OK);
    SIM("fmi2FreeFMUstate", f->FreeFMUstate(other->c, &s2), fmi2OK);
    f->FreeInstance(in->c);
    f->FreeInstance(other->c);
    g_stats.calls += 2;
    drop_inst(in);
    drop_inst(other);
    sim_model_exchange(f, &x, n_out, out_vr, stop);
    if (g_live_blocks) {
        fprintf(stderr, "simulate [%s]: %zu blocks left allocated through allocateMemory\n", fmu.name, g_live_blocks);
        sim_failures++;
    }
    free(ref);
    free(again);
    free(fmu.vars);
    printf("simulate %s calls=%lu failures=%d\n", fmu.name, g_stats.calls, sim_failures);
    g_current_fmu = "exit";
    return sim_failures ? 1 : 0;
}

int main(int argc, char **argv) {
#if HAVE_SANITIZER
    __sanitizer_set_death_callback(on_sanitizer_death);
#endif
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc >= 2 && !strcmp(argv[1], "fuzz")) return fuzz_main(argc - 1, argv + 1);
    if (argc >= 2 && !strcmp(argv[1], "simulate")) return simulate_main(argc - 1, argv + 1);
    die("usage: fmu_fuzz_harness fuzz SEED CALLS_PER_FMU JOBS DESC... | simulate DESC");
    return 64;
}
