/* A plain C FMI 3.0 co-simulation master: dlopen an FMU's shared library, instantiate,
 * set inputs, initialize, step, print outputs. No Python involved (fmu_loader.c's FMI 3.0 twin).
 *
 * usage: fmu3_loader LIBRARY INSTANTIATION_TOKEN STEP N_STEPS [r VR VALUE | i VR VALUE]... -- OUTPUT_VR...
 * r sets a Float64, i an Int32; prints one line per step: the time, then the Float64
 * outputs, with 17 significant digits.
 * Exit status: 0 on success, 2 on a usage error, 3 when an FMI call fails. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h" /* the standard's types of the FMI 3.0 functions, for a master */

static void log_message(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)environment;
    fprintf(stderr, "[%s] (status %d): %s\n", category, (int)status, message);
}

static void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (!address) {
        fprintf(stderr, "fmu3_loader: the library does not export %s\n", name);
        exit(3);
    }
    return address;
}

static void check(fmi3Status status, const char *call) {
    if (status > fmi3Warning) {
        fprintf(stderr, "fmu3_loader: %s returned status %d\n", call, (int)status);
        exit(3);
    }
}

/* Sets the inputs of argv[first..] up to "--"; returns the index after "--", or -1. */
static int set_inputs(void *library, fmi3Instance c, int argc, char **argv, int first) {
    int a;
    for (a = first; a < argc; a += 3) {
        fmi3ValueReference vr;
        if (strcmp(argv[a], "--") == 0) return a + 1;
        if (a + 2 >= argc) return -1;
        vr = (fmi3ValueReference)strtoul(argv[a + 1], NULL, 10);
        if (strcmp(argv[a], "r") == 0) {
            fmi3Float64 value = strtod(argv[a + 2], NULL);
            check(((fmi3SetFloat64TYPE *)symbol(library, "fmi3SetFloat64"))(c, &vr, 1, &value, 1), "fmi3SetFloat64");
        } else if (strcmp(argv[a], "i") == 0) {
            fmi3Int32 value = atoi(argv[a + 2]);
            check(((fmi3SetInt32TYPE *)symbol(library, "fmi3SetInt32"))(c, &vr, 1, &value, 1), "fmi3SetInt32");
        } else {
            fprintf(stderr, "fmu3_loader: expected r or i, got %s\n", argv[a]);
            return -1;
        }
    }
    return -1;
}

int main(int argc, char **argv) {
    void *library;
    fmi3Instance c;
    double step, t = 0.0, last = 0.0;
    long n_steps, k;
    int a, first_output, n_outputs;
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3ValueReference outputs[64];
    fmi3Float64 values[64];

    if (argc < 6) {
        fprintf(stderr, "usage: fmu3_loader LIBRARY TOKEN STEP N_STEPS [r VR VALUE | i VR VALUE]... -- OUTPUT_VR...\n");
        return 2;
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "fmu3_loader: %s\n", dlerror());
        return 3;
    }
    step = atof(argv[3]);
    n_steps = atol(argv[4]);
    c = ((fmi3InstantiateCoSimulationTYPE *)symbol(library, "fmi3InstantiateCoSimulation"))(
        "loader", argv[2], "", fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, log_message, NULL);
    if (!c) {
        fprintf(stderr, "fmu3_loader: fmi3InstantiateCoSimulation returned NULL\n");
        return 3;
    }
    check(((fmi3EnterInitializationModeTYPE *)symbol(library, "fmi3EnterInitializationMode"))(c, fmi3False, 0.0, 0.0,
                                                                                              fmi3False, 0.0),
          "fmi3EnterInitializationMode");
    first_output = set_inputs(library, c, argc, argv, 5);
    if (first_output < 0 || argc - first_output < 1 || argc - first_output > 64) return 2;
    n_outputs = argc - first_output;
    for (a = 0; a < n_outputs; a++) outputs[a] = (fmi3ValueReference)strtoul(argv[first_output + a], NULL, 10);
    check(((fmi3ExitInitializationModeTYPE *)symbol(library, "fmi3ExitInitializationMode"))(c),
          "fmi3ExitInitializationMode");
    for (k = 0; k < n_steps; k++) {
        check(((fmi3DoStepTYPE *)symbol(library, "fmi3DoStep"))(c, t, step, fmi3True, &event, &terminate, &early, &last),
              "fmi3DoStep");
        t += step;
        check(((fmi3GetFloat64TYPE *)symbol(library, "fmi3GetFloat64"))(c, outputs, (size_t)n_outputs, values,
                                                                         (size_t)n_outputs),
              "fmi3GetFloat64");
        printf("%.17g", last);
        for (a = 0; a < n_outputs; a++) printf(" %.17g", values[a]);
        printf("\n");
    }
    check(((fmi3TerminateTYPE *)symbol(library, "fmi3Terminate"))(c), "fmi3Terminate");
    ((fmi3FreeInstanceTYPE *)symbol(library, "fmi3FreeInstance"))(c);
    dlclose(library);
    return 0;
}
