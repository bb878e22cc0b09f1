/*
 * The FMI 2.0 layer (Co-Simulation and Model Exchange), written once for every model.
 *
 * Included last into each FMU's single translation unit (fmu.c), after the
 * model's variable table and physics, so that nothing but the fmi2 functions
 * has external linkage. It keeps no global state: every instance is
 * independent. Its parts are included here, each after the ones it uses.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"

/* A hot path the compiler must inline, so that its constant arguments fold. */
#if defined(__GNUC__)
#define FMU_INLINE inline __attribute__((always_inline))
#else
#define FMU_INLINE inline
#endif

/* A refusal's path, kept out of line: the hot paths that branch to it stay small. */
#if defined(__GNUC__)
#define FMU_OUT_OF_LINE __attribute__((noinline))
#else
#define FMU_OUT_OF_LINE
#endif

/* The one model of this translation unit (fmu.c defines it before including the runtime). An
   instance holds no pointer to it: what the runtime reads of it are constants, which the
   compiler folds in the hot paths, where a pointer would be loaded on every call. */
static const FmuModel *fmu_the_model(void);

#include "fmu_services.c"     /* log lines, failures, memory: the importer's callbacks */
#include "fmu_variables.c"    /* lookup, start values, who may set what, bounds, a value in or out */
#include "fmu_derived_data.c" /* what prepare builds, once per set of parameter values */
#include "fmu_evaluation.c"   /* inputs inside a step, outputs on demand, initial values */
#include "fmu_instance.c"     /* the calling-sequence table, instantiation, reset, release */
#include "fmu_integrator.c"   /* one communication step: RK4, divergence checks */
#include "fmu_events.c"       /* Model Exchange: events, the state vector in and out */
#include "fmu_state.c"        /* the FMU state as a byte image */
#include "fmu_api.c"          /* the fmi2 entry points */
