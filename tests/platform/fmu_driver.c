/*
 * A small FMI 2.0 co-simulation importer in C, used by python-tests/test_platforms.py to run
 * lario's shipped binaries where Python cannot reach them: the Linux library inside a Debian 11
 * userland, the Windows DLL under Wine. The same source builds for both (dlopen or
 * LoadLibrary), and both builds print the same lines, so their outputs can be compared.
 *
 *   fmu_driver LIBRARY RESERVOIR_RESOURCES CONTROLLER_RESOURCES RESERVOIR_GUID CONTROLLER_GUID HOURS
 *
 * with the two FMUs' resources/ folders as file: URIs. It runs, from one library (both models
 * live in it; the GUID picks the model):
 * 1. the Reservoir alone (inflow_from_table = false: the inflow from the input) for HOURS
 *    hourly steps with a fixed release and inflow pattern, then
 *    one 86400 s step (24 sub-steps), printing "reservoir k level storage release inflow";
 * 2. the ScenarioMPC controller (scenario strategy, K = 20) driving the Reservoir, controller
 *    first, for HOURS hours, printing the first plan read after initialization
 *    ("first_plan u") and then "loop k decision level";
 * 3. a controller step of two control periods (7200 s), printing "double_step u".
 * Values are printed with 17 significant digits, so equal lines mean equal doubles.
 * Exit status 0 when every call returned fmi2OK or fmi2Warning.
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DRIVER_NAME "fmu_driver"
#include "driver_common.h"

/* The FMI 2.0 types this driver needs, as the standard defines them. */
typedef void *component_t;
typedef unsigned int vr_t;
typedef int status_t; /* 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal */
typedef struct {
    void (*logger)(void *, const char *, status_t, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free_memory)(void *);
    void (*step_finished)(void *, status_t);
    void *environment;
} callbacks_t;

typedef component_t (*instantiate_f)(const char *, int, const char *, const char *,
                                     const callbacks_t *, int, int);
typedef status_t (*setup_f)(component_t, int, double, double, int, double);
typedef status_t (*mode_f)(component_t);
typedef void (*free_f)(component_t);
typedef status_t (*real_f)(component_t, const vr_t *, size_t, double *);
typedef status_t (*set_real_f)(component_t, const vr_t *, size_t, const double *);
typedef status_t (*set_integer_f)(component_t, const vr_t *, size_t, const int *);
typedef status_t (*set_boolean_f)(component_t, const vr_t *, size_t, const int *);
typedef status_t (*step_f)(component_t, double, double, int);

static struct {
    instantiate_f instantiate;
    setup_f setup;
    mode_f enter_init, exit_init, terminate;
    free_f free_instance;
    real_f get_real;
    set_real_f set_real;
    set_integer_f set_integer;
    set_boolean_f set_boolean;
    step_f do_step;
} fmi;

static void logger(void *env, const char *name, status_t status, const char *category,
                   const char *message, ...) {
    va_list args;
    (void)env;
    if (status == 0) return;
    fprintf(stderr, "[%s] %s (status %d): ", name ? name : "?", category ? category : "", status);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

static int failures = 0;

static void check(status_t status, const char *what) {
    if (status > 1) {
        fprintf(stderr, "fmu_driver: %s returned status %d\n", what, status);
        failures++;
        exit(2);
    }
}

/* Value references, as in modelDescription/Reservoir.xml and ScenarioMPC.xml. */
enum { R_RELEASE_DECISION = 0, R_INFLOW = 1, R_LEVEL = 2, R_STORAGE = 3, R_RELEASE = 4,
       R_INFLOW_MEAN = 5 };
/* The Reservoir's Boolean inflow_from_table. */
enum { R_INFLOW_FROM_TABLE = 3 };
enum { C_LEVEL = 0, C_INFLOW = 1, C_RELEASE_DECISION = 10, C_SCENARIO_COUNT = 2 };

static component_t start(const char *name, const char *guid, const char *uri,
                         const callbacks_t *cb, double stop) {
    component_t c = fmi.instantiate(name, 1, guid, uri, cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmu_driver: fmi2Instantiate of %s failed\n", name);
        exit(2);
    }
    check(fmi.setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    return c;
}

static double get(component_t c, vr_t vr) {
    double value = 0.0;
    check(fmi.get_real(c, &vr, 1, &value), "fmi2GetReal");
    return value;
}

static void set(component_t c, vr_t vr, double value) {
    check(fmi.set_real(c, &vr, 1, &value), "fmi2SetReal");
}

/* The Reservoir takes its inflow from its table by default; this driver gives it the input. */
static void inflow_from_input(component_t lake) {
    vr_t vr = R_INFLOW_FROM_TABLE;
    int off = 0;
    check(fmi.set_boolean(lake, &vr, 1, &off), "fmi2SetBoolean");
}

int main(int argc, char **argv) {
    if (argc != 7) {
        fprintf(stderr, "usage: fmu_driver LIBRARY RESERVOIR_RESOURCES CONTROLLER_RESOURCES "
                        "RESERVOIR_GUID CONTROLLER_GUID HOURS\n");
        return 2;
    }
    const char *lake_uri = argv[2], *mpc_uri = argv[3];
    const char *lake_guid = argv[4], *mpc_guid = argv[5];
    const int hours = atoi(argv[6]);
    library_t lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "fmu_driver: cannot load %s\n", argv[1]);
        return 2;
    }
    fmi.instantiate = (instantiate_f)need(lib, "fmi2Instantiate");
    fmi.setup = (setup_f)need(lib, "fmi2SetupExperiment");
    fmi.enter_init = (mode_f)need(lib, "fmi2EnterInitializationMode");
    fmi.exit_init = (mode_f)need(lib, "fmi2ExitInitializationMode");
    fmi.terminate = (mode_f)need(lib, "fmi2Terminate");
    fmi.free_instance = (free_f)need(lib, "fmi2FreeInstance");
    fmi.get_real = (real_f)need(lib, "fmi2GetReal");
    fmi.set_real = (set_real_f)need(lib, "fmi2SetReal");
    fmi.set_integer = (set_integer_f)need(lib, "fmi2SetInteger");
    fmi.set_boolean = (set_boolean_f)need(lib, "fmi2SetBoolean");
    fmi.do_step = (step_f)need(lib, "fmi2DoStep");
    callbacks_t cb = {logger, allocate, free, NULL, NULL};
    const double hour = 3600.0;

    /* 1. The Reservoir alone. */
    component_t lake = start("lake", lake_guid, lake_uri, &cb, (hours + 24) * hour);
    inflow_from_input(lake);
    check(fmi.enter_init(lake), "fmi2EnterInitializationMode");
    check(fmi.exit_init(lake), "fmi2ExitInitializationMode");
    for (int k = 0; k <= hours; k++) {
        double h = k < hours ? hour : 24 * hour;
        set(lake, R_RELEASE_DECISION, 40.0 + (k * 37) % 100 + 0.1 * k);
        set(lake, R_INFLOW, 60.0 + (k * 13) % 50 + 0.01 * k);
        check(fmi.do_step(lake, k * hour, h, 1), "fmi2DoStep (Reservoir)");
        printf("reservoir %d %.17g %.17g %.17g %.17g\n", k, get(lake, R_LEVEL),
               get(lake, R_STORAGE), get(lake, R_RELEASE), get(lake, R_INFLOW_MEAN));
    }
    check(fmi.terminate(lake), "fmi2Terminate");
    fmi.free_instance(lake);

    /* 2. The controller driving the Reservoir, controller first. */
    lake = start("lake", lake_guid, lake_uri, &cb, (hours + 2) * hour);
    inflow_from_input(lake);
    component_t mpc = start("mpc", mpc_guid, mpc_uri, &cb, (hours + 2) * hour);
    vr_t k_vr = C_SCENARIO_COUNT;
    int k_scenarios = 20;
    check(fmi.set_integer(mpc, &k_vr, 1, &k_scenarios), "fmi2SetInteger");
    check(fmi.enter_init(lake), "fmi2EnterInitializationMode");
    check(fmi.enter_init(mpc), "fmi2EnterInitializationMode");
    set(lake, R_INFLOW, 40.8);
    set(mpc, C_LEVEL, get(lake, R_LEVEL));
    set(mpc, C_INFLOW, get(lake, R_INFLOW_MEAN));
    check(fmi.exit_init(lake), "fmi2ExitInitializationMode");
    check(fmi.exit_init(mpc), "fmi2ExitInitializationMode");
    printf("first_plan %.17g\n", get(mpc, C_RELEASE_DECISION));
    for (int k = 0; k < hours; k++) {
        set(mpc, C_LEVEL, get(lake, R_LEVEL));
        set(mpc, C_INFLOW, get(lake, R_INFLOW_MEAN));
        check(fmi.do_step(mpc, k * hour, hour, 1), "fmi2DoStep (ScenarioMPC)");
        double u = get(mpc, C_RELEASE_DECISION);
        set(lake, R_RELEASE_DECISION, u);
        set(lake, R_INFLOW, 40.8 + 0.5 * k);
        check(fmi.do_step(lake, k * hour, hour, 1), "fmi2DoStep (Reservoir)");
        printf("loop %d %.17g %.17g\n", k, u, get(lake, R_LEVEL));
    }
    /* 3. Two control periods in one doStep. */
    check(fmi.do_step(mpc, hours * hour, 2 * hour, 1), "fmi2DoStep (ScenarioMPC, 7200 s)");
    printf("double_step %.17g\n", get(mpc, C_RELEASE_DECISION));
    check(fmi.terminate(mpc), "fmi2Terminate");
    check(fmi.terminate(lake), "fmi2Terminate");
    fmi.free_instance(mpc);
    fmi.free_instance(lake);
    return failures ? 1 : 0;
}
