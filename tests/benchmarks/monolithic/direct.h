/*
 * Direct access to one model compiled from its FMU sources (fmu.c), for the
 * monolithic benchmark loop: the runtime's own integrator and the model's
 * physics, with the fmi2 entry points renamed (so three models link into one
 * program) and never called. This is the cost of the physics alone.
 */
#define DIRECT_CAT2(a, b) a##b
#define DIRECT_CAT(a, b) DIRECT_CAT2(a, b)
#include "fmi2Functions.h"
#undef fmi2FullName
#define fmi2FullName(name) DIRECT_CAT(DIRECT_PREFIX, name)
#include "fmu.c"

static void direct_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                          fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

/* An instance in initialisation mode, parameters at their start values but
   for the slots the caller sets; direct_start leaves initialisation as
   fmi2ExitInitializationMode does. */
static FmuInstance *direct_new(void) {
    fmi2CallbackFunctions cb = {direct_logger, calloc, free, NULL, NULL};
    FmuInstance *m = fmu_instantiate("direct", fmi2CoSimulation, fmu_the_model()->guid, &cb, fmi2False);
    m->state = FMU_INITIALIZATION_MODE;
    return m;
}

static int direct_start(FmuInstance *m) {
    if (fmu_initial_values(m, "direct_start") > fmi2Warning) return 1;
    m->state = FMU_STEP_COMPLETE;
    return 0;
}
