/* A plain C FMI 2.0 co-simulation master: dlopen an FMU's shared library, instantiate,
 * set inputs, initialize, step, print outputs. No Python involved.
 *
 * usage: fmu_loader LIBRARY GUID STEP N_STEPS [r VR VALUE | i VR VALUE]... -- OUTPUT_VR...
 * prints one line per step: the time, then the outputs, with 17 significant digits.
 * Exit status: 0 on success, 2 on a usage error, 3 when an FMI call fails. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h" /* the standard's types of the FMI functions, for a master */
#include "stderr_logger.h"    /* logger(): the FMUs' messages to stderr */

static void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (!address) {
        fprintf(stderr, "fmu_loader: the library does not export %s\n", name);
        exit(3);
    }
    return address;
}

static void check(fmi2Status status, const char *call) {
    if (status > fmi2Warning) {
        fprintf(stderr, "fmu_loader: %s returned status %d\n", call, (int)status);
        exit(3);
    }
}

int main(int argc, char **argv) {
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    void *library;
    fmi2Component c;
    double step, t = 0.0;
    long n_steps, k;
    int a, first_output = -1, n_outputs;
    fmi2ValueReference outputs[64];
    fmi2Real values[64];

    if (argc < 6) {
        fprintf(stderr, "usage: fmu_loader LIBRARY GUID STEP N_STEPS [r VR VALUE | i VR VALUE]... -- OUTPUT_VR...\n");
        return 2;
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "fmu_loader: %s\n", dlerror());
        return 3;
    }
    step = atof(argv[3]);
    n_steps = atol(argv[4]);
    c = ((fmi2InstantiateTYPE *)symbol(library, "fmi2Instantiate"))("loader", fmi2CoSimulation, argv[2], "", &callbacks,
                                                             fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmu_loader: fmi2Instantiate returned NULL\n");
        return 3;
    }
    check(((fmi2SetupExperimentTYPE *)symbol(library, "fmi2SetupExperiment"))(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
          "fmi2SetupExperiment");
    check(((fmi2EnterInitializationModeTYPE *)symbol(library, "fmi2EnterInitializationMode"))(c), "fmi2EnterInitializationMode");
    for (a = 5; a < argc; a++) {
        if (strcmp(argv[a], "--") == 0) {
            first_output = a + 1;
            break;
        }
        if (a + 2 >= argc) return 2;
        {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
            if (strcmp(argv[a], "r") == 0) {
                fmi2Real value = strtod(argv[a + 2], NULL);
                check(((fmi2SetRealTYPE *)symbol(library, "fmi2SetReal"))(c, &vr, 1, &value), "fmi2SetReal");
            } else if (strcmp(argv[a], "i") == 0) {
                fmi2Integer value = atoi(argv[a + 2]);
                check(((fmi2SetIntegerTYPE *)symbol(library, "fmi2SetInteger"))(c, &vr, 1, &value), "fmi2SetInteger");
            } else {
                fprintf(stderr, "fmu_loader: expected r or i, got %s\n", argv[a]);
                return 2;
            }
        }
        a += 2;
    }
    if (first_output < 0 || argc - first_output < 1 || argc - first_output > 64) return 2;
    n_outputs = argc - first_output;
    for (a = 0; a < n_outputs; a++) outputs[a] = (fmi2ValueReference)strtoul(argv[first_output + a], NULL, 10);
    check(((fmi2ExitInitializationModeTYPE *)symbol(library, "fmi2ExitInitializationMode"))(c), "fmi2ExitInitializationMode");
    for (k = 0; k < n_steps; k++) {
        check(((fmi2DoStepTYPE *)symbol(library, "fmi2DoStep"))(c, t, step, fmi2True), "fmi2DoStep");
        t += step;
        check(((fmi2GetRealTYPE *)symbol(library, "fmi2GetReal"))(c, outputs, (size_t)n_outputs, values), "fmi2GetReal");
        printf("%.17g", t);
        for (a = 0; a < n_outputs; a++) printf(" %.17g", values[a]);
        printf("\n");
    }
    check(((fmi2TerminateTYPE *)symbol(library, "fmi2Terminate"))(c), "fmi2Terminate");
    ((fmi2FreeInstanceTYPE *)symbol(library, "fmi2FreeInstance"))(c);
    dlclose(library);
    return 0;
}
