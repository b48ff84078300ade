/*
 * The FMI 3.0 twin of fmu_driver.c: a small FMI 3.0 co-simulation importer in C, used by
 * python-tests/test_platforms.py to run the FMI 3.0 entry points of lario's shipped binaries
 * where Python cannot reach them (the Linux library inside a Debian 11 userland, the Windows DLL
 * under Wine). It runs the same three experiments as fmu_driver.c and prints the same lines, so
 * its output can be compared with the FMI 2.0 driver's line for line:
 *
 *   fmu3_driver LIBRARY RESERVOIR_RESOURCES CONTROLLER_RESOURCES RESERVOIR_TOKEN CONTROLLER_TOKEN
 *               HOURS R_RELEASE_DECISION R_INFLOW R_LEVEL R_STORAGE R_RELEASE R_INFLOW_MEAN
 *               R_INFLOW_FROM_TABLE C_LEVEL C_INFLOW C_RELEASE_DECISION C_SCENARIO_COUNT
 *
 * The resources are native paths of the two FMUs' resources/ folders (FMI 3.0's resourcePath);
 * the value references are the FMI 3.0 ones (unique over all types), read from the FMUs'
 * modelDescription.xml by the test, so that a renumbering cannot pass unnoticed. Exit status 0
 * when every call returned fmi3OK or fmi3Warning.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define DRIVER_NAME "fmu3_driver"
#include "driver_common.h"

/* The FMI 3.0 types this driver needs, as the standard's fmi3FunctionTypes.h defines them. */
typedef void *instance_t;
typedef uint32_t vr_t;
typedef int status_t; /* 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal */
typedef void (*log_message_f)(void *, status_t, const char *, const char *);
typedef void (*intermediate_update_f)(void *, double, bool, bool, bool, bool, bool *, double *);

typedef instance_t (*instantiate_f)(const char *, const char *, const char *, bool, bool, bool, bool,
                                    const vr_t *, size_t, void *, log_message_f,
                                    intermediate_update_f);
typedef status_t (*enter_init_f)(instance_t, bool, double, double, bool, double);
typedef status_t (*mode_f)(instance_t);
typedef void (*free_f)(instance_t);
typedef status_t (*get_float64_f)(instance_t, const vr_t *, size_t, double *, size_t);
typedef status_t (*set_float64_f)(instance_t, const vr_t *, size_t, const double *, size_t);
typedef status_t (*set_int32_f)(instance_t, const vr_t *, size_t, const int32_t *, size_t);
typedef status_t (*set_boolean_f)(instance_t, const vr_t *, size_t, const bool *, size_t);
typedef status_t (*step_f)(instance_t, double, double, bool, bool *, bool *, bool *, double *);

static struct {
    instantiate_f instantiate;
    enter_init_f enter_init;
    mode_f exit_init, terminate;
    free_f free_instance;
    get_float64_f get_float64;
    set_float64_f set_float64;
    set_int32_f set_int32;
    set_boolean_f set_boolean;
    step_f do_step;
} fmi;

static void log_message(void *env, status_t status, const char *category, const char *message) {
    (void)env;
    if (status == 0) return;
    fprintf(stderr, "[%s] (status %d): %s\n", category ? category : "", status,
            message ? message : "");
}

static void check(status_t status, const char *what) {
    if (status > 1) {
        fprintf(stderr, "fmu3_driver: %s returned status %d\n", what, status);
        exit(2);
    }
}

static instance_t start(const char *name, const char *token, const char *resources) {
    instance_t c = fmi.instantiate(name, token, resources, false, false, false, false, NULL, 0,
                                   NULL, log_message, NULL);
    if (!c) {
        fprintf(stderr, "fmu3_driver: fmi3InstantiateCoSimulation of %s failed\n", name);
        exit(2);
    }
    return c;
}

static void enter_init(instance_t c, double stop) {
    check(fmi.enter_init(c, false, 0.0, 0.0, true, stop), "fmi3EnterInitializationMode");
}

static double get(instance_t c, vr_t vr) {
    double value = 0.0;
    check(fmi.get_float64(c, &vr, 1, &value, 1), "fmi3GetFloat64");
    return value;
}

static void set(instance_t c, vr_t vr, double value) {
    check(fmi.set_float64(c, &vr, 1, &value, 1), "fmi3SetFloat64");
}

/* The Reservoir takes its inflow from its table by default; this driver gives it the input. */
static void inflow_from_input(instance_t lake, vr_t inflow_from_table) {
    bool off = false;
    check(fmi.set_boolean(lake, &inflow_from_table, 1, &off, 1), "fmi3SetBoolean");
}

static void step(instance_t c, double t, double h, const char *what) {
    bool event = false, terminate = false, early = false;
    double last = 0.0;
    check(fmi.do_step(c, t, h, true, &event, &terminate, &early, &last), what);
}

int main(int argc, char **argv) {
    if (argc != 18) {
        fprintf(stderr, "usage: fmu3_driver LIBRARY RESERVOIR_RESOURCES CONTROLLER_RESOURCES "
                        "RESERVOIR_TOKEN CONTROLLER_TOKEN HOURS and 11 value references (see "
                        "the source)\n");
        return 2;
    }
    const char *lake_resources = argv[2], *mpc_resources = argv[3];
    const char *lake_token = argv[4], *mpc_token = argv[5];
    const int hours = atoi(argv[6]);
    const vr_t r_release_decision = (vr_t)strtoul(argv[7], NULL, 10);
    const vr_t r_inflow = (vr_t)strtoul(argv[8], NULL, 10);
    const vr_t r_level = (vr_t)strtoul(argv[9], NULL, 10);
    const vr_t r_storage = (vr_t)strtoul(argv[10], NULL, 10);
    const vr_t r_release = (vr_t)strtoul(argv[11], NULL, 10);
    const vr_t r_inflow_mean = (vr_t)strtoul(argv[12], NULL, 10);
    const vr_t r_inflow_from_table = (vr_t)strtoul(argv[13], NULL, 10);
    const vr_t c_level = (vr_t)strtoul(argv[14], NULL, 10);
    const vr_t c_inflow = (vr_t)strtoul(argv[15], NULL, 10);
    const vr_t c_release_decision = (vr_t)strtoul(argv[16], NULL, 10);
    const vr_t c_scenario_count = (vr_t)strtoul(argv[17], NULL, 10);
    library_t lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "fmu3_driver: cannot load %s\n", argv[1]);
        return 2;
    }
    fmi.instantiate = (instantiate_f)need(lib, "fmi3InstantiateCoSimulation");
    fmi.enter_init = (enter_init_f)need(lib, "fmi3EnterInitializationMode");
    fmi.exit_init = (mode_f)need(lib, "fmi3ExitInitializationMode");
    fmi.terminate = (mode_f)need(lib, "fmi3Terminate");
    fmi.free_instance = (free_f)need(lib, "fmi3FreeInstance");
    fmi.get_float64 = (get_float64_f)need(lib, "fmi3GetFloat64");
    fmi.set_float64 = (set_float64_f)need(lib, "fmi3SetFloat64");
    fmi.set_int32 = (set_int32_f)need(lib, "fmi3SetInt32");
    fmi.set_boolean = (set_boolean_f)need(lib, "fmi3SetBoolean");
    fmi.do_step = (step_f)need(lib, "fmi3DoStep");
    const double hour = 3600.0;

    /* 1. The Reservoir alone. */
    instance_t lake = start("lake", lake_token, lake_resources);
    inflow_from_input(lake, r_inflow_from_table);
    enter_init(lake, (hours + 24) * hour);
    check(fmi.exit_init(lake), "fmi3ExitInitializationMode");
    for (int k = 0; k <= hours; k++) {
        double h = k < hours ? hour : 24 * hour;
        set(lake, r_release_decision, 40.0 + (k * 37) % 100 + 0.1 * k);
        set(lake, r_inflow, 60.0 + (k * 13) % 50 + 0.01 * k);
        step(lake, k * hour, h, "fmi3DoStep (Reservoir)");
        printf("reservoir %d %.17g %.17g %.17g %.17g\n", k, get(lake, r_level),
               get(lake, r_storage), get(lake, r_release), get(lake, r_inflow_mean));
    }
    check(fmi.terminate(lake), "fmi3Terminate");
    fmi.free_instance(lake);

    /* 2. The controller driving the Reservoir, controller first. */
    lake = start("lake", lake_token, lake_resources);
    inflow_from_input(lake, r_inflow_from_table);
    instance_t mpc = start("mpc", mpc_token, mpc_resources);
    int32_t k_scenarios = 20;
    check(fmi.set_int32(mpc, &c_scenario_count, 1, &k_scenarios, 1), "fmi3SetInt32");
    enter_init(lake, (hours + 2) * hour);
    enter_init(mpc, (hours + 2) * hour);
    set(lake, r_inflow, 40.8);
    set(mpc, c_level, get(lake, r_level));
    set(mpc, c_inflow, get(lake, r_inflow_mean));
    check(fmi.exit_init(lake), "fmi3ExitInitializationMode");
    check(fmi.exit_init(mpc), "fmi3ExitInitializationMode");
    printf("first_plan %.17g\n", get(mpc, c_release_decision));
    for (int k = 0; k < hours; k++) {
        set(mpc, c_level, get(lake, r_level));
        set(mpc, c_inflow, get(lake, r_inflow_mean));
        step(mpc, k * hour, hour, "fmi3DoStep (ScenarioMPC)");
        double u = get(mpc, c_release_decision);
        set(lake, r_release_decision, u);
        set(lake, r_inflow, 40.8 + 0.5 * k);
        step(lake, k * hour, hour, "fmi3DoStep (Reservoir)");
        printf("loop %d %.17g %.17g\n", k, u, get(lake, r_level));
    }
    /* 3. Two control periods in one doStep. */
    step(mpc, hours * hour, 2 * hour, "fmi3DoStep (ScenarioMPC, 7200 s)");
    printf("double_step %.17g\n", get(mpc, c_release_decision));
    check(fmi.terminate(mpc), "fmi3Terminate");
    check(fmi.terminate(lake), "fmi3Terminate");
    fmi.free_instance(mpc);
    fmi.free_instance(lake);
    return 0;
}
