/* pump_station: a hand-written FMI 3.0 Co-Simulation FMU for the master's tests.
 *
 * Three pumps in parallel. Pump i (0-based) is driven when i < pumps_running (Int32 input,
 * 0..3) and emergency_stop (Boolean input) is false; a driven pump's flow relaxes to its
 * target with the time constant tau (Float32 parameter), an idle one's to zero:
 *     tau dq_i/dt = target_i - q_i,   target_i = nominal_flow[i] f   (driven), 0 (idle),
 * with f = 1 in mode boost (Enumeration input, item 2) and f = eco_factor in mode eco
 * (item 1). Inputs are held over a communication step of length dt, so the update is exact:
 *     q_i(t + dt) = target_i + (q_i(t) - target_i) exp(-dt / tau).
 * Outputs: flow (Float64 array of 3, m^3/s), total_flow (their sum), pumps_on (UInt8, the
 * pumps driven), steps_taken (UInt64), suction_margin = suction_level - min_suction_level
 * (Float64, m, from the suction level held over the last step).
 *
 * Failure injection for the master's tests: a step that would end after fail_time (s, if
 * >= 0) returns fmi3Error with a log message. A pumps_running outside 0..3 is refused.
 * Event mode is not supported (hasEventMode = false): the FMU is in Step Mode right after
 * fmi3ExitInitializationMode. Every function of the FMI 3.0 API is exported, as the
 * standard requires; those of the other interface types return fmi3Error.
 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TOKEN "{8e2b6c1a-3f47-4d0e-a5b9-71c2d4e6f830}"
#define PUMPS 3
#define MODE_ECO 1
#define MODE_BOOST 2

enum {
    VR_TIME, VR_PUMPS_RUNNING, VR_MODE, VR_EMERGENCY_STOP, VR_SUCTION_LEVEL, VR_FAIL_TIME, VR_NOMINAL_FLOW,
    VR_TIME_CONSTANT, VR_ECO_FACTOR, VR_MIN_SUCTION_LEVEL, VR_FLOW, VR_TOTAL_FLOW, VR_PUMPS_ON, VR_STEPS_TAKEN,
    VR_SUCTION_MARGIN
};

typedef struct {
    fmi3Float64 time;
    fmi3Int32 pumps_running;
    fmi3Int64 mode;
    fmi3Boolean emergency_stop;
    fmi3Float64 suction_level;
    fmi3Float64 fail_time;
    fmi3Float64 nominal_flow[PUMPS];
    fmi3Float32 time_constant;
    fmi3Float64 eco_factor;
    fmi3Float64 min_suction_level;
    fmi3Float64 flow[PUMPS];
    fmi3Float64 total_flow;
    fmi3UInt8 pumps_on;
    fmi3UInt64 steps_taken;
    fmi3Float64 suction_margin;
} StationState;

typedef struct {
    StationState state;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Station;

static void log_message(Station *station, fmi3Status status, const char *category, const char *message) {
    if (station->log) station->log(station->environment, status, category, message);
}

static void set_defaults(StationState *s) {
    static const fmi3Float64 nominal[PUMPS] = {0.01, 0.02, 0.04};
    memset(s, 0, sizeof(*s));
    s->mode = MODE_BOOST;
    s->suction_level = 1.0;
    s->fail_time = -1.0;
    memcpy(s->nominal_flow, nominal, sizeof(nominal));
    s->time_constant = 0.5f;
    s->eco_factor = 0.5;
    s->min_suction_level = 0.2;
}

static int pumps_driven(const StationState *s) { return s->emergency_stop ? 0 : s->pumps_running; }

static void update_outputs(StationState *s) {
    s->total_flow = 0.0;
    for (int i = 0; i < PUMPS; i++) s->total_flow += s->flow[i];
    s->pumps_on = (fmi3UInt8)pumps_driven(s);
    s->suction_margin = s->suction_level - s->min_suction_level;
}

/* ---- creation, initialization, destruction ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    (void)instance; (void)on; (void)n; (void)categories;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean event_mode_used,
                                         fmi3Boolean early_return_allowed, const fmi3ValueReference required[],
                                         size_t n_required, fmi3InstanceEnvironment environment,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    (void)name; (void)resources; (void)visible; (void)logging; (void)early_return_allowed; (void)required;
    (void)n_required; (void)update;
    if (token == NULL || strcmp(token, TOKEN) != 0) {
        if (log) log(environment, fmi3Error, "logStatusError", "pump_station: wrong instantiation token");
        return NULL;
    }
    if (event_mode_used) {
        if (log) log(environment, fmi3Error, "logStatusError", "pump_station: event mode is not supported");
        return NULL;
    }
    Station *station = calloc(1, sizeof(Station));
    if (!station) return NULL;
    station->environment = environment;
    station->log = log;
    set_defaults(&station->state);
    return station;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)environment; (void)log;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clock_update,
                                               fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)environment; (void)log;
    (void)clock_update; (void)lock; (void)unlock;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start_time, fmi3Boolean stop_defined, fmi3Float64 stop_time) {
    (void)tolerance_defined; (void)tolerance; (void)stop_defined; (void)stop_time;
    ((Station *)instance)->state.time = start_time;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    update_outputs(&((Station *)instance)->state);
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { (void)instance; return fmi3Error; }
fmi3Status fmi3Terminate(fmi3Instance instance) { (void)instance; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance instance) {
    set_defaults(&((Station *)instance)->state);
    return fmi3OK;
}

/* ---- getting and setting values: each value reference holds one type ---- */

/* The address and element count of a Float64 variable, or NULL for another vr. */
static fmi3Float64 *float64_of(StationState *s, fmi3ValueReference vr, size_t *count) {
    *count = 1;
    switch (vr) {
    case VR_TIME: return &s->time;
    case VR_SUCTION_LEVEL: return &s->suction_level;
    case VR_FAIL_TIME: return &s->fail_time;
    case VR_NOMINAL_FLOW: *count = PUMPS; return s->nominal_flow;
    case VR_ECO_FACTOR: return &s->eco_factor;
    case VR_MIN_SUCTION_LEVEL: return &s->min_suction_level;
    case VR_FLOW: *count = PUMPS; return s->flow;
    case VR_TOTAL_FLOW: return &s->total_flow;
    case VR_SUCTION_MARGIN: return &s->suction_margin;
    default: return NULL;
    }
}

static int float64_settable(fmi3ValueReference vr) {
    return vr == VR_SUCTION_LEVEL || vr == VR_FAIL_TIME || vr == VR_NOMINAL_FLOW || vr == VR_ECO_FACTOR ||
           vr == VR_MIN_SUCTION_LEVEL;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 values[],
                          size_t n_values) {
    StationState *s = &((Station *)instance)->state;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        size_t count;
        fmi3Float64 *source = float64_of(s, vr[i], &count);
        if (!source || k + count > n_values) return fmi3Error;
        memcpy(values + k, source, count * sizeof(fmi3Float64));
        k += count;
    }
    return k == n_values ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 values[],
                          size_t n_values) {
    StationState *s = &((Station *)instance)->state;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        size_t count;
        fmi3Float64 *target = float64_of(s, vr[i], &count);
        if (!target || !float64_settable(vr[i]) || k + count > n_values) return fmi3Error;
        memcpy(target, values + k, count * sizeof(fmi3Float64));
        k += count;
    }
    update_outputs(s);
    return k == n_values ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float32 values[],
                          size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_TIME_CONSTANT) return fmi3Error;
        values[i] = ((Station *)instance)->state.time_constant;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float32 values[],
                          size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_TIME_CONSTANT || !(values[i] > 0)) return fmi3Error;
        ((Station *)instance)->state.time_constant = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Int32 values[],
                        size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_PUMPS_RUNNING) return fmi3Error;
        values[i] = ((Station *)instance)->state.pumps_running;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Int32 values[],
                        size_t n_values) {
    Station *station = (Station *)instance;
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_PUMPS_RUNNING) return fmi3Error;
        if (values[i] < 0 || values[i] > PUMPS) {
            log_message(station, fmi3Error, "logStatusError", "pump_station: pumps_running must be 0, 1, 2 or 3");
            return fmi3Error;
        }
        station->state.pumps_running = values[i];
    }
    update_outputs(&station->state);
    return fmi3OK;
}

/* Enumerations are got and set as Int64 in FMI 3.0 */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Int64 values[],
                        size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return fmi3Error;
        values[i] = ((Station *)instance)->state.mode;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Int64 values[],
                        size_t n_values) {
    Station *station = (Station *)instance;
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return fmi3Error;
        if (values[i] != MODE_ECO && values[i] != MODE_BOOST) {
            log_message(station, fmi3Error, "logStatusError", "pump_station: mode must be 1 (eco) or 2 (boost)");
            return fmi3Error;
        }
        station->state.mode = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt8 values[],
                        size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_PUMPS_ON) return fmi3Error;
        values[i] = ((Station *)instance)->state.pumps_on;
    }
    return fmi3OK;
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 values[],
                         size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_STEPS_TAKEN) return fmi3Error;
        values[i] = ((Station *)instance)->state.steps_taken;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Boolean values[],
                          size_t n_values) {
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_EMERGENCY_STOP) return fmi3Error;
        values[i] = ((Station *)instance)->state.emergency_stop;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Boolean values[],
                          size_t n_values) {
    StationState *s = &((Station *)instance)->state;
    if (n != n_values) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_EMERGENCY_STOP) return fmi3Error;
        s->emergency_stop = values[i];
    }
    update_outputs(s);
    return fmi3OK;
}

/* the types this FMU has no variables of: any value reference is wrong */
#define NO_VARIABLES_OF(TYPE)                                                                                         \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3##TYPE values[],   \
                             size_t n_values) {                                                                       \
        (void)instance; (void)vr; (void)values; (void)n_values;                                                       \
        return n == 0 ? fmi3OK : fmi3Error;                                                                           \
    }                                                                                                                 \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,                         \
                             const fmi3##TYPE values[], size_t n_values) {                                            \
        (void)instance; (void)vr; (void)values; (void)n_values;                                                       \
        return n == 0 ? fmi3OK : fmi3Error;                                                                           \
    }

NO_VARIABLES_OF(Int8)
NO_VARIABLES_OF(Int16)
NO_VARIABLES_OF(UInt16)
NO_VARIABLES_OF(UInt32)
NO_VARIABLES_OF(String)

/* outputs only: setting them is an error */
fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt8 values[],
                        size_t n_values) {
    (void)instance; (void)vr; (void)values; (void)n_values;
    return n == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 values[],
                         size_t n_values) {
    (void)instance; (void)vr; (void)values; (void)n_values;
    return n == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, size_t sizes[],
                         fmi3Binary values[], size_t n_values) {
    (void)instance; (void)vr; (void)sizes; (void)values; (void)n_values;
    return n == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const size_t sizes[],
                         const fmi3Binary values[], size_t n_values) {
    (void)instance; (void)vr; (void)sizes; (void)values; (void)n_values;
    return n == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Clock values[]) {
    (void)instance; (void)vr; (void)values;
    return n == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Clock values[]) {
    (void)instance; (void)vr; (void)values;
    return n == 0 ? fmi3OK : fmi3Error;
}

/* ---- FMU state ---- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    if (*state == NULL) *state = malloc(sizeof(StationState));
    if (*state == NULL) return fmi3Error;
    memcpy(*state, &((Station *)instance)->state, sizeof(StationState));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    if (state == NULL) return fmi3Error;
    memcpy(&((Station *)instance)->state, state, sizeof(StationState));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    (void)instance;
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    (void)instance; (void)state;
    *size = sizeof(StationState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    (void)instance;
    if (size < sizeof(StationState)) return fmi3Error;
    memcpy(bytes, state, sizeof(StationState));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state) {
    (void)instance;
    if (size != sizeof(StationState)) return fmi3Error;
    if (*state == NULL) *state = malloc(sizeof(StationState));
    if (*state == NULL) return fmi3Error;
    memcpy(*state, bytes, sizeof(StationState));
    return fmi3OK;
}

/* ---- stepping ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 dt, fmi3Boolean no_set_prior,
                      fmi3Boolean *event_handling_needed, fmi3Boolean *terminate, fmi3Boolean *early_return,
                      fmi3Float64 *last_successful_time) {
    (void)no_set_prior;
    Station *station = (Station *)instance;
    StationState *s = &station->state;
    *event_handling_needed = fmi3False;
    *terminate = fmi3False;
    *early_return = fmi3False;
    *last_successful_time = t;
    if (s->fail_time >= 0 && t + dt > s->fail_time + 1e-12) {
        char message[200];
        snprintf(message, sizeof(message), "pump_station: bearing seized in the step from t = %.6g s (fail_time = %.6g s)",
                 t, s->fail_time);
        log_message(station, fmi3Error, "logStatusError", message);
        return fmi3Error;
    }
    fmi3Float64 factor = s->mode == MODE_ECO ? s->eco_factor : 1.0;
    fmi3Float64 decay = exp(-dt / (fmi3Float64)s->time_constant);
    int driven = pumps_driven(s);
    for (int i = 0; i < PUMPS; i++) {
        fmi3Float64 target = i < driven ? s->nominal_flow[i] * factor : 0.0;
        s->flow[i] = target + (s->flow[i] - target) * decay;
    }
    s->time = t + dt;
    s->steps_taken += 1;
    update_outputs(s);
    *last_successful_time = s->time;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t n_values) {
    (void)instance; (void)vr; (void)n; (void)orders; (void)values; (void)n_values;
    return fmi3Error;
}

/* ---- what this FMU does not provide ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)instance; (void)vr; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t element[],
                                       fmi3ValueReference independents[], size_t independent_elements[],
                                       fmi3DependencyKind kinds[], size_t n) {
    (void)instance; (void)dependent; (void)element; (void)independents; (void)independent_elements; (void)kinds;
    (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t n_unknowns,
                                        const fmi3ValueReference knowns[], size_t n_knowns, const fmi3Float64 seed[],
                                        size_t n_seed, fmi3Float64 sensitivity[], size_t n_sensitivity) {
    (void)instance; (void)unknowns; (void)n_unknowns; (void)knowns; (void)n_knowns; (void)seed; (void)n_seed;
    (void)sensitivity; (void)n_sensitivity;
    return fmi3Error;
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t n_unknowns,
                                    const fmi3ValueReference knowns[], size_t n_knowns, const fmi3Float64 seed[],
                                    size_t n_seed, fmi3Float64 sensitivity[], size_t n_sensitivity) {
    (void)instance; (void)unknowns; (void)n_unknowns; (void)knowns; (void)n_knowns; (void)seed; (void)n_seed;
    (void)sensitivity; (void)n_sensitivity;
    return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { (void)instance; return fmi3Error; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)instance; (void)vr; (void)n; (void)intervals; (void)qualifiers;
    return fmi3Error;
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)instance; (void)vr; (void)n; (void)counters; (void)resolutions; (void)qualifiers;
    return fmi3Error;
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[]) {
    (void)instance; (void)vr; (void)n; (void)shifts;
    return fmi3Error;
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)instance; (void)vr; (void)n; (void)counters; (void)resolutions;
    return fmi3Error;
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    (void)instance; (void)vr; (void)n; (void)intervals;
    return fmi3Error;
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)instance; (void)vr; (void)n; (void)counters; (void)resolutions;
    return fmi3Error;
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
    (void)instance; (void)vr; (void)n; (void)shifts;
    return fmi3Error;
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)instance; (void)vr; (void)n; (void)counters; (void)resolutions;
    return fmi3Error;
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discrete_states_need_update,
                                    fmi3Boolean *terminate, fmi3Boolean *nominals_changed,
                                    fmi3Boolean *values_changed, fmi3Boolean *next_event_time_defined,
                                    fmi3Float64 *next_event_time) {
    (void)instance; (void)discrete_states_need_update; (void)terminate; (void)nominals_changed; (void)values_changed;
    (void)next_event_time_defined; (void)next_event_time;
    return fmi3Error;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { (void)instance; return fmi3Error; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean no_set_prior, fmi3Boolean *enter_event_mode,
                                       fmi3Boolean *terminate) {
    (void)instance; (void)no_set_prior; (void)enter_event_mode; (void)terminate;
    return fmi3Error;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)instance; (void)time; return fmi3Error; }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 states[], size_t n) {
    (void)instance; (void)states; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t n) {
    (void)instance; (void)derivatives; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 indicators[], size_t n) {
    (void)instance; (void)indicators; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 states[], size_t n) {
    (void)instance; (void)states; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    (void)instance; (void)nominals; (void)n;
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clock, fmi3Float64 time) {
    (void)instance; (void)clock; (void)time;
    return fmi3Error;
}
