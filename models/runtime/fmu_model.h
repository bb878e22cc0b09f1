/*
 * The contract between the generic FMI 2.0 layer (fmu_runtime.c and its
 * parts: Co-Simulation and Model Exchange) and one model. A model supplies its physics as a few hooks;
 * its variable table is generated from the model's variables.toml (variables.h),
 * so nothing about a variable is written twice by hand.
 *
 * Everything here has internal linkage: each FMU is built as one translation
 * unit (fmu.c includes the model and the runtime), so the binary exports the
 * fmi2 functions and nothing else, also when rebuilt from its sources.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include <stddef.h>
#include <stdint.h>
#include "fmi2Functions.h"

#define FMU_MAX_INPUT_DERIVATIVE_ORDER 2

typedef enum { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN, FMU_STRING } FmuType;
typedef enum { FMU_PARAMETER, FMU_CALCULATED_PARAMETER, FMU_INPUT, FMU_OUTPUT, FMU_LOCAL } FmuCausality;
typedef enum { FMU_CONSTANT, FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS } FmuVariability;

typedef struct {
    const char *name;
    fmi2ValueReference vr;
    FmuType type;
    int slot;                 /* index into the instance array of its type */
    FmuCausality causality;
    FmuVariability variability;
    double start;             /* Real, Integer, Boolean start value */
    const char *start_string; /* String start value */
    int has_min, has_max;
    double min, max;
    /* An input: its bit, set in FmuInstance.inputs_changed when its value changes. An output:
       the bits of the inputs it depends on (its declared `depends`); a local or calculated
       parameter: every bit. The outputs stay current for a variable none of whose bits changed. */
    uint64_t inputs;
} FmuVariable;

/* What the value calls (fmi2Get/Set*, the input and output derivatives) check of one value
   reference, packed: the model's FMU_ACCESS, indexed by value reference, generated with the
   variable table. flags 0: no variable. */
typedef struct {
    uint32_t flags;           /* FMU_ACCESS_* */
    int slot;                 /* FmuVariable.slot */
    uint64_t inputs;          /* FmuVariable.inputs */
} FmuAccess;
#define FMU_ACCESS_TYPE(type) (1u << (type)) /* the variable's type: one bit */
enum {
    FMU_ACCESS_COMPUTED = 1u << 4,  /* not a parameter or an input: read once the outputs are current */
    FMU_ACCESS_OUTPUT = 1u << 5,
    FMU_ACCESS_NO_INPUTS = 1u << 6, /* an output of no input (the state_outputs hook's, when there is one) */
    FMU_ACCESS_STATE = 1u << 7,     /* a generated state or derivative variable */
    FMU_ACCESS_RESULT = 1u << 8,    /* a computed Real refused when not finite (fmu_is_result) */
    FMU_ACCESS_CONTINUOUS_INPUT = 1u << 9
};

/* A computed Real that a Real parameter bounds: after each communication step
   |value| <= that parameter's value, else the step fails (the response
   diverges). Declared with `limit` in variables.toml. */
typedef struct {
    int variable;             /* index in variables of the bounded Real */
    int parameter;            /* index in variables of the parameter bounding it */
} FmuLimit;

/* The instance lifecycle of FMI 2.0 (one bit each, for masks): StepComplete and
   StepFailed are Co-Simulation's, EventMode and ContinuousTimeMode Model Exchange's. */
typedef enum {
    FMU_INSTANTIATED = 1 << 0,
    FMU_INITIALIZATION_MODE = 1 << 1,
    FMU_STEP_COMPLETE = 1 << 2,
    FMU_STEP_FAILED = 1 << 3,
    FMU_TERMINATED = 1 << 4,
    FMU_ERROR = 1 << 5,
    FMU_FATAL = 1 << 6,
    FMU_EVENT_MODE = 1 << 7,
    FMU_CONTINUOUS_TIME_MODE = 1 << 8
} FmuLifecycle;
/* Initialised and running: the values of parameters and inputs have been checked. */
#define FMU_RUNNING (FMU_STEP_COMPLETE | FMU_EVENT_MODE | FMU_CONTINUOUS_TIME_MODE)

typedef struct FmuInstance FmuInstance;

/* FmuInstance.outputs_stale when only the state_outputs hook's outputs are current. */
#define FMU_STATE_OUTPUTS_ONLY 2

/* A communication step of at most this many internal steps keeps their offsets from its start. */
#define FMU_CACHED_SUBSTEPS 16

/* The physics of one model, defined in its model.c as `static const FmuHooks
   model_hooks`. The runtime calls the hooks by that name, not through a
   pointer: the FMU is one translation unit with model.c before the runtime,
   so the compiler sees them and inlines the derivatives into the RK4 stages. */
typedef struct FmuHooks {
    /* Build what derives from parameters only (e.g. a generated road). Called when
       leaving initialisation and after a state restore with other parameters. */
    fmi2Status (*prepare)(FmuInstance *m);
    /* Release what prepare built. */
    void (*release)(FmuInstance *m);
    /* Set initial continuous and discrete states from parameters and inputs. */
    fmi2Status (*start)(FmuInstance *m);
    /* dx = f(t, x) with inputs read through fmu_input(m, slot, t). x holds the states and
       after them the discrete memory (FMU_MEMORY(x)): read it there, not through m->discrete. */
    void (*derivatives)(FmuInstance *m, double t, const double *x, double *dx);
    /* Write every output (and calculated variable) at time t from states x, and the output
       derivatives the model offers (max_output_derivative_order) with fmu_set_output_derivative. */
    fmi2Status (*outputs)(FmuInstance *m, double t, const double *x);
    /* Optional: write, as outputs does, every output that depends on no input
       (an empty `depends`) and every one that carries a `limit`, and nothing
       else. A step then computes only these for its limit check, and reading
       one of the first kind needs nothing more until time or states change. */
    void (*state_outputs)(FmuInstance *m, double t, const double *x);
    /* Optional: discrete updates at the start of each internal step, at time t
       (valve logic that reacts to the inputs set at the communication point).
       Model Exchange runs it at each event (fmi2NewDiscreteStates), and on a
       scratch copy after each integrator step, to ask for a step event when it
       would change something. It must give the same result when run twice at
       the same time with the same inputs. It updates the discrete memory in
       FMU_MEMORY(x), not through m->discrete: in a step the integrator holds
       both in a local array, which the compiler knows no parameter is in, and
       writes them back once. */
    fmi2Status (*before_substep)(FmuInstance *m, double t, double *x);
    /* Optional (Model Exchange): the time of the next discrete change that
       before_substep would make with unchanged inputs (a time event), or
       HUGE_VAL when none is due. */
    double (*next_event_time)(const FmuInstance *m);
    /* Optional (Model Exchange): the model's n_event_indicators at time t and
       states x; a sign change is a state event. */
    void (*event_indicators)(FmuInstance *m, double t, const double *x, double *z);
    /* Optional, with `may_rest` in variables.toml: whether the states from
       FMU_N_MOVING_STATES on rest for the current parameters (their derivatives
       are +0.0 whatever the states and inputs), so that a step integrates the
       others only. */
    int (*states_rest)(const FmuInstance *m);
} FmuHooks;

typedef struct {
    const char *identifier;
    const char *guid;
    const FmuVariable *variables;
    size_t n_variables;
    const int *vr_index;      /* value reference -> index in variables, -1 for holes */
    const FmuAccess *access;  /* value reference -> what the value calls check */
    size_t n_vr;
    size_t n_real, n_integer, n_boolean, n_string;
    size_t n_states;          /* continuous states integrated by the runtime */
    size_t n_discrete;        /* model memory that belongs to the FMU state */
    int integrator_step_slot; /* Real slot of the integrator step, -1 when n_states == 0 */
    const int *state_slots;   /* Real slot of each state's variable and of its derivative's; */
    const int *derivative_slots; /* NULL when n_states == 0 */
    size_t n_event_indicators;
    int max_output_derivative_order;
    const FmuLimit *limits;   /* checked after every step; NULL when n_limits == 0 */
    size_t n_limits;
    const int *results;       /* Real slot of each computed Real (output, local, calculated */
    size_t n_results;         /* parameter) but the generated state and derivative variables */
    const int *continuous_inputs; /* Real slot of each continuous input: the only ones with derivatives */
    size_t n_continuous_inputs;
} FmuModel;

struct FmuInstance {
    fmi2Type interface;       /* fmi2CoSimulation or fmi2ModelExchange, from fmi2Instantiate */
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    FmuLifecycle state;

    double start_time, time, stop_time;
    int stop_time_defined;

    double *r;                /* Real variables by slot */
    int *i;                   /* Integer and Enumeration variables by slot */
    int *b;                   /* Boolean variables by slot */
    char **s;                 /* String variables by slot */
    double *x;                /* continuous states */
    double *discrete;         /* model memory saved with the FMU state: x + n_states (FMU_MEMORY(x)) */
    double *input_derivatives;/* [slot][order-1] for Real inputs */
    double *output_derivatives;/* [slot][order-1] for Real outputs, with them (NULL: none offered) */
    int second_order_inputs;  /* an input's second derivative is other than +0.0 (else fmu_input skips it) */
    double *work;             /* n_states: the derivatives fmu_expose_states fills the variables from */
    double *trial;            /* n_discrete + n_states: a trial discrete update (Model Exchange step events) */

    int outputs_stale;        /* time, states or parameters changed since outputs were computed
                                 (FMU_STATE_OUTPUTS_ONLY: but for the state_outputs hook's) */
    uint64_t inputs_changed;  /* the bits (FmuVariable.inputs) of the inputs changed since then */
    int states_unexposed;     /* the state and derivative variables lag the outputs: filled when read */
    void *model_data;         /* what prepare built; not part of the FMU state */
    /* The internal steps of the last communication step h (integrator step `step`) and
       offsets[k] = h k / substeps: the same for every step of that size, so not divided
       again (substeps 0: none yet). A cache, not part of the FMU state. */
    double cached_h, cached_step;
    size_t cached_substeps;
    double offsets[FMU_CACHED_SUBSTEPS + 1];
    int prepared;
    uint64_t prepared_for;    /* hash of the parameter values prepare saw */
};

/* The discrete memory in a state array the derivatives and before_substep hooks are given:
   after the states. */
#define FMU_MEMORY(x) ((x) + FMU_N_STATES)

/* Services the runtime offers to models (unused ones must not warn). */
#if defined(__GNUC__)
#define FMU_SERVICE static __attribute__((unused))
#else
#define FMU_SERVICE static
#endif
FMU_SERVICE double fmu_input(const FmuInstance *m, int slot, double t);
FMU_SERVICE void fmu_set_output_derivative(FmuInstance *m, int slot, int order, double value);
FMU_SERVICE void fmu_log(FmuInstance *m, fmi2Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
FMU_SERVICE void *fmu_calloc(FmuInstance *m, size_t n, size_t size);
FMU_SERVICE void fmu_free(FmuInstance *m, void *p);

#endif
