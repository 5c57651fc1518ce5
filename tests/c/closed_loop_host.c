/* A plain C FMI 2.0 co-simulation host for two FMUs, a structure and a controller, coupled
 * output to input: dlopen both shared libraries, instantiate, set parameters, initialize,
 * then at every communication step
 *     structure.doStep -> structure outputs -> controller inputs -> controller.doStep
 *     -> controller outputs -> structure inputs
 * (Gauss-Seidel, the structure first), and print the time and chosen controller outputs.
 * No Python and nothing of cogmech: the connections come as value references.
 *
 * The host is the sensors' noise model, as cogmech's master is: each sample a sensor
 * connection passes gets zero-mean Gaussian noise of std NOISE x |value| (the master's
 * NOISE x the channel's RMS over the window, for a static structure whose window repeats one
 * value), drawn from NOISE_SEED; NOISE 0 passes the values as they are.
 *
 * usage: closed_loop_host S_LIBRARY S_GUID C_LIBRARY C_GUID STEP N_STEPS NOISE NOISE_SEED
 *            [sr VR VALUE | si VR VALUE | cr VR VALUE | ci VR VALUE]...
 *            -- [y S_OUTPUT_VR C_INPUT_VR | u C_OUTPUT_VR S_INPUT_VR]... -- PRINTED_C_REAL_VR...
 * (s: structure, c: controller; r: Real, i: Integer; y: a sensor connection, u: an action one)
 * Exit status: 0 on success, 2 on a usage error, 3 when an FMI call fails. */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "stderr_logger.h"    /* logger(): the FMUs' messages to stderr */

#define MAX_VARIABLES 64

typedef struct {
    const char *role;
    void *library;
    fmi2Component instance;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
} fmu;

static void *symbol(const fmu *f, const char *name) {
    void *address = dlsym(f->library, name);
    if (!address) {
        fprintf(stderr, "closed_loop_host: the %s library does not export %s\n", f->role, name);
        exit(3);
    }
    return address;
}

static void check(fmi2Status status, const fmu *f, const char *call) {
    if (status > fmi2Warning) {
        fprintf(stderr, "closed_loop_host: %s %s returned status %d\n", f->role, call, (int)status);
        exit(3);
    }
}

static void open_fmu(fmu *f, const char *role, const char *path, const char *guid) {
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    f->role = role;
    f->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->library) {
        fprintf(stderr, "closed_loop_host: %s\n", dlerror());
        exit(3);
    }
    f->set_real = (fmi2SetRealTYPE *)symbol(f, "fmi2SetReal");
    f->set_integer = (fmi2SetIntegerTYPE *)symbol(f, "fmi2SetInteger");
    f->get_real = (fmi2GetRealTYPE *)symbol(f, "fmi2GetReal");
    f->do_step = (fmi2DoStepTYPE *)symbol(f, "fmi2DoStep");
    f->instance = ((fmi2InstantiateTYPE *)symbol(f, "fmi2Instantiate"))(role, fmi2CoSimulation, guid, "", &callbacks,
                                                                        fmi2False, fmi2False);
    if (!f->instance) {
        fprintf(stderr, "closed_loop_host: fmi2Instantiate of the %s returned NULL\n", role);
        exit(3);
    }
    check(((fmi2SetupExperimentTYPE *)symbol(f, "fmi2SetupExperiment"))(f->instance, fmi2False, 0.0, 0.0, fmi2False, 0.0),
          f, "fmi2SetupExperiment");
    check(((fmi2EnterInitializationModeTYPE *)symbol(f, "fmi2EnterInitializationMode"))(f->instance), f,
          "fmi2EnterInitializationMode");
}

/* splitmix64 and Box-Muller: a standard normal number. */
static double gaussian(unsigned long long *state) {
    double u[2];
    int k;
    for (k = 0; k < 2; k++) {
        unsigned long long z = (*state += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        u[k] = ((double)((z ^ (z >> 31)) >> 11) + 0.5) * 0x1.0p-53;
    }
    return sqrt(-2.0 * log(u[0])) * cos(6.283185307179586 * u[1]);
}

/* Copy `n` Real values from `from`'s value references to `to`'s, with relative noise `noise`. */
static void pass(const fmu *from, const fmi2ValueReference *out, const fmu *to, const fmi2ValueReference *in, size_t n,
                 double noise, unsigned long long *rng) {
    fmi2Real values[MAX_VARIABLES];
    size_t k;
    if (n == 0) return;
    check(from->get_real(from->instance, out, n, values), from, "fmi2GetReal");
    if (noise > 0.0)
        for (k = 0; k < n; k++) values[k] += noise * fabs(values[k]) * gaussian(rng);
    check(to->set_real(to->instance, in, n, values), to, "fmi2SetReal");
}

int main(int argc, char **argv) {
    fmu structure, controller;
    fmi2ValueReference y_out[MAX_VARIABLES], y_in[MAX_VARIABLES], u_out[MAX_VARIABLES], u_in[MAX_VARIABLES],
        printed[MAX_VARIABLES];
    fmi2Real values[MAX_VARIABLES];
    size_t n_y = 0, n_u = 0, n_printed = 0;
    double step, noise, t = 0.0;
    unsigned long long rng;
    long n_steps, k;
    int a;

    if (argc < 10) {
        fprintf(stderr, "usage: closed_loop_host S_LIBRARY S_GUID C_LIBRARY C_GUID STEP N_STEPS NOISE NOISE_SEED"
                        " [sr|si|cr|ci VR VALUE]... -- [y S_VR C_VR | u C_VR S_VR]... -- PRINTED_C_VR...\n");
        return 2;
    }
    open_fmu(&structure, "structure", argv[1], argv[2]);
    open_fmu(&controller, "controller", argv[3], argv[4]);
    step = atof(argv[5]);
    n_steps = atol(argv[6]);
    noise = atof(argv[7]);
    rng = strtoull(argv[8], NULL, 10);
    for (a = 9; a < argc && strcmp(argv[a], "--") != 0; a += 3) {
        const fmu *target = argv[a][0] == 's' ? &structure : &controller;
        fmi2ValueReference vr;
        if (a + 2 >= argc || strlen(argv[a]) != 2 || !strchr("sc", argv[a][0]) || !strchr("ri", argv[a][1])) return 2;
        vr = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
        if (argv[a][1] == 'r') {
            fmi2Real value = strtod(argv[a + 2], NULL);
            check(target->set_real(target->instance, &vr, 1, &value), target, "fmi2SetReal");
        } else {
            fmi2Integer value = atoi(argv[a + 2]);
            check(target->set_integer(target->instance, &vr, 1, &value), target, "fmi2SetInteger");
        }
    }
    for (a++; a < argc && strcmp(argv[a], "--") != 0; a += 3) {
        if (a + 2 >= argc || n_y >= MAX_VARIABLES || n_u >= MAX_VARIABLES) return 2;
        if (strcmp(argv[a], "y") == 0) {
            y_out[n_y] = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
            y_in[n_y++] = (fmi2ValueReference)strtoul(argv[a + 2], NULL, 10);
        } else if (strcmp(argv[a], "u") == 0) {
            u_out[n_u] = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
            u_in[n_u++] = (fmi2ValueReference)strtoul(argv[a + 2], NULL, 10);
        } else {
            return 2;
        }
    }
    for (a++; a < argc && n_printed < MAX_VARIABLES; a++) printed[n_printed++] = (fmi2ValueReference)strtoul(argv[a], NULL, 10);
    check(((fmi2ExitInitializationModeTYPE *)symbol(&structure, "fmi2ExitInitializationMode"))(structure.instance),
          &structure, "fmi2ExitInitializationMode");
    check(((fmi2ExitInitializationModeTYPE *)symbol(&controller, "fmi2ExitInitializationMode"))(controller.instance),
          &controller, "fmi2ExitInitializationMode");
    pass(&controller, u_out, &structure, u_in, n_u, 0.0, &rng); /* the controller's initial action */
    for (k = 0; k < n_steps; k++) {
        check(structure.do_step(structure.instance, t, step, fmi2True), &structure, "fmi2DoStep");
        pass(&structure, y_out, &controller, y_in, n_y, noise, &rng);
        check(controller.do_step(controller.instance, t, step, fmi2True), &controller, "fmi2DoStep");
        pass(&controller, u_out, &structure, u_in, n_u, 0.0, &rng);
        t += step;
        if (n_printed) check(controller.get_real(controller.instance, printed, n_printed, values), &controller, "fmi2GetReal");
        printf("%.17g", t);
        for (a = 0; a < (int)n_printed; a++) printf(" %.17g", values[a]);
        printf("\n");
    }
    ((fmi2TerminateTYPE *)symbol(&structure, "fmi2Terminate"))(structure.instance);
    ((fmi2TerminateTYPE *)symbol(&controller, "fmi2Terminate"))(controller.instance);
    ((fmi2FreeInstanceTYPE *)symbol(&structure, "fmi2FreeInstance"))(structure.instance);
    ((fmi2FreeInstanceTYPE *)symbol(&controller, "fmi2FreeInstance"))(controller.instance);
    dlclose(structure.library);
    dlclose(controller.library);
    return 0;
}
