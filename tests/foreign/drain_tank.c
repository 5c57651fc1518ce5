/* drain_tank: a hand-written FMI 2.0 Co-Simulation FMU for the master's tests.
 *
 * A tank of cross-section `area` (m^2) filled by a pump and drained through a valve:
 *     area dh/dt = q - c s h,   q = inflow if pump_on else 0,   s = valve_setting,
 * with c = valve_coefficient (m^2/s per setting). Inputs are held over a communication
 * step of length dt, so the update is exact:
 *     h(t + dt) = h_eq + (h - h_eq) exp(-c s dt / area),  h_eq = q / (c s)   (s > 0)
 *     h(t + dt) = h + q dt / area                                            (s = 0)
 * Outputs: level h (m), outflow c s h (m^3/s), steps_taken (Integer), overflowing
 * (Boolean, h > overflow_level).
 *
 * Failure injection for the master's tests, through inputs (so that a hidden context can
 * switch a fault on): a step that would end after fail_time (s, if >= 0) fails in the way
 * fault_kind says: 0 returns fmi2Error with a log message, 1 crashes with a segmentation
 * fault, 2 aborts, 3 never returns, 4 returns fmi2Discard, 5 returns fmi2Fatal, 6 floods
 * the log (1000 messages of 64 KiB) and returns fmi2Error; from
 * nan_time (s, if >= 0) on, the level is NaN. Compiled with -DONLY_ONCE_PER_PROCESS, a
 * second live instance in the same process is refused, matching
 * canBeInstantiatedOnlyOncePerProcess="true". Compiled with -DLEAVE_OUT_DO_STEP, the library
 * lacks fmi2DoStep, as a broken export would.
 */

#define _POSIX_C_SOURCE 200809L /* sleep() */

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

enum { VR_INFLOW, VR_LEVEL, VR_OUTFLOW, VR_AREA, VR_VALVE_COEFFICIENT, VR_INITIAL_LEVEL,
       VR_OVERFLOW_LEVEL, VR_FAIL_TIME, VR_NAN_TIME, N_REALS };
enum { VR_VALVE_SETTING, VR_STEPS_TAKEN, VR_FAULT_KIND, N_INTEGERS };
enum { FAULT_ERROR, FAULT_SEGFAULT, FAULT_ABORT, FAULT_HANG, FAULT_DISCARD, FAULT_FATAL, FAULT_FLOOD, N_FAULTS };
enum { VR_PUMP_ON, VR_OVERFLOWING, N_BOOLEANS };

typedef struct {
    fmi2Real time;
    fmi2Real reals[N_REALS];
    fmi2Integer integers[N_INTEGERS];
    fmi2Boolean booleans[N_BOOLEANS];
} TankState;

typedef struct {
    TankState state;
    char instance_name[128];
    fmi2CallbackFunctions callbacks;
} Tank;

static int live_instances = 0;

static void log_message(Tank *tank, fmi2Status status, const char *category, const char *message) {
    if (tank->callbacks.logger) {
        /* pre-formatted and free of '%': importers differ in how they expand varargs */
        tank->callbacks.logger(tank->callbacks.componentEnvironment, tank->instance_name, status, category,
                               message);
    }
}

static void update_outputs(TankState *s) {
    fmi2Real c = s->reals[VR_VALVE_COEFFICIENT];
    s->reals[VR_OUTFLOW] = c * s->integers[VR_VALVE_SETTING] * s->reals[VR_LEVEL];
    s->booleans[VR_OVERFLOWING] = s->reals[VR_LEVEL] > s->reals[VR_OVERFLOW_LEVEL] ? fmi2True : fmi2False;
}

static void set_defaults(TankState *s) {
    memset(s, 0, sizeof(*s));
    s->reals[VR_INFLOW] = 0.0;
    s->reals[VR_AREA] = 0.5;
    s->reals[VR_VALVE_COEFFICIENT] = 0.1;
    s->reals[VR_INITIAL_LEVEL] = 0.0;
    s->reals[VR_OVERFLOW_LEVEL] = 1.0;
    s->reals[VR_FAIL_TIME] = -1.0;
    s->reals[VR_NAN_TIME] = -1.0;
    s->integers[VR_VALVE_SETTING] = 1;
    s->booleans[VR_PUMP_ON] = fmi2True;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)c; (void)on; (void)n; (void)categories;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    if (strcmp(guid, "{5c0f3d2e-7a41-4d8e-9b6a-2f1e0c9d8a71}") != 0) return NULL;
#ifdef ONLY_ONCE_PER_PROCESS
    if (live_instances > 0) {
        if (callbacks && callbacks->logger)
            callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                              "drain_tank: only one instance per process is allowed");
        return NULL;
    }
#endif
    Tank *tank = calloc(1, sizeof(Tank));
    if (!tank) return NULL;
    snprintf(tank->instance_name, sizeof(tank->instance_name), "%s", name ? name : "drain_tank");
    if (callbacks) tank->callbacks = *callbacks;
    set_defaults(&tank->state);
    live_instances++;
    return tank;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) { free(c); live_instances--; }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start_time, fmi2Boolean stop_defined, fmi2Real stop_time) {
    (void)tolerance_defined; (void)tolerance; (void)stop_defined; (void)stop_time;
    ((Tank *)c)->state.time = start_time;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    TankState *s = &((Tank *)c)->state;
    s->reals[VR_LEVEL] = s->reals[VR_INITIAL_LEVEL];
    update_outputs(s);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    set_defaults(&((Tank *)c)->state);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    TankState *s = &((Tank *)c)->state;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS) return fmi2Error;
        value[i] = s->reals[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    TankState *s = &((Tank *)c)->state;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_INTEGERS) return fmi2Error;
        value[i] = s->integers[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    TankState *s = &((Tank *)c)->state;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_BOOLEANS) return fmi2Error;
        value[i] = s->booleans[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    TankState *s = &((Tank *)c)->state;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS || vr[i] == VR_LEVEL || vr[i] == VR_OUTFLOW) return fmi2Error;
        s->reals[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Tank *tank = (Tank *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_FAULT_KIND && value[i] >= 0 && value[i] < N_FAULTS) {
            tank->state.integers[VR_FAULT_KIND] = value[i];
            continue;
        }
        if (vr[i] != VR_VALVE_SETTING) return fmi2Error;
        if (value[i] < 0 || value[i] > 3) {
            log_message(tank, fmi2Error, "logStatusError", "drain_tank: valve_setting must be 0, 1, 2 or 3");
            return fmi2Error;
        }
        tank->state.integers[VR_VALVE_SETTING] = value[i];
    }
    update_outputs(&tank->state);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    TankState *s = &((Tank *)c)->state;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_PUMP_ON) return fmi2Error;
        s->booleans[VR_PUMP_ON] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (*state == NULL) *state = malloc(sizeof(TankState));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, &((Tank *)c)->state, sizeof(TankState));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (state == NULL) return fmi2Error;
    memcpy(&((Tank *)c)->state, state, sizeof(TankState));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(TankState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)c;
    if (size < sizeof(TankState)) return fmi2Error;
    memcpy(bytes, state, sizeof(TankState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)c;
    if (size != sizeof(TankState)) return fmi2Error;
    if (*state == NULL) *state = malloc(sizeof(TankState));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, bytes, sizeof(TankState));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value;
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value;
    return fmi2Error;
}

#ifndef LEAVE_OUT_DO_STEP /* a library without fmi2DoStep, for the master's load check */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real dt, fmi2Boolean no_set_prior) {
    (void)no_set_prior;
    Tank *tank = (Tank *)c;
    TankState *s = &tank->state;
    fmi2Real fail_time = s->reals[VR_FAIL_TIME];
    if (fail_time >= 0 && t + dt > fail_time + 1e-12) {
        char message[200];
        snprintf(message, sizeof(message), "drain_tank: valve jammed in the step from t = %.6g s (fail_time = %.6g s)",
                 t, fail_time);
        switch (s->integers[VR_FAULT_KIND]) {
        case FAULT_SEGFAULT: raise(SIGSEGV); break;
        case FAULT_ABORT: abort();
        case FAULT_HANG: for (;;) sleep(1);
        case FAULT_DISCARD: return fmi2Discard;
        case FAULT_FATAL: return fmi2Fatal;
        case FAULT_FLOOD: {
            static char flood[65536];
            memset(flood, 'x', sizeof(flood) - 1);
            for (int k = 0; k < 1000; k++) log_message(tank, fmi2Warning, "logStatusWarning", flood);
            break;
        }
        default: break;
        }
        log_message(tank, fmi2Error, "logStatusError", message);
        return fmi2Error;
    }
    fmi2Real q = s->booleans[VR_PUMP_ON] ? s->reals[VR_INFLOW] : 0.0;
    fmi2Real conductance = s->reals[VR_VALVE_COEFFICIENT] * s->integers[VR_VALVE_SETTING];
    fmi2Real h = s->reals[VR_LEVEL];
    if (conductance > 0) {
        fmi2Real equilibrium = q / conductance;
        h = equilibrium + (h - equilibrium) * exp(-conductance * dt / s->reals[VR_AREA]);
    } else {
        h = h + q * dt / s->reals[VR_AREA];
    }
    s->time = t + dt;
    fmi2Real nan_time = s->reals[VR_NAN_TIME];
    if (nan_time >= 0 && s->time >= nan_time - 1e-12) h = NAN;
    s->reals[VR_LEVEL] = h;
    s->integers[VR_STEPS_TAKEN] += 1;
    update_outputs(s);
    return fmi2OK;
}
#endif

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Tank *)c)->state.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
