/* The FMI 3.0 Co-Simulation API of every cogmech FMU, over the same runtime as FMI 2.0.
 *
 * The life cycle, the state machine, variable access and FMU state are fmi2_api.c,
 * state_machine.c, variable_access.c and fmu_state.c; each FMI 3.0 function checks what
 * only FMI 3.0 has (the variable's FMI 3.0 type, nValues) and calls its FMI 2.0
 * counterpart, so both versions compute the same bits. The binary exports the fmi3*
 * functions only (the build links with a version script). FMI 3.0 has no memory
 * callbacks: an instance uses calloc/free. The runtime's messages name the FMI 2.0
 * function; the logger below renames it to the FMI 3.0 one the host called. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cogmech_model.h"
#include "fmi3Functions.h"
#include "fmi3_types.h"

/* The host's logger and environment: the FMI 2.0 component environment of the instance. */
typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment environment;
    const char *call; /* the FMI 3.0 function in progress when its FMI 2.0 name is ambiguous */
} fmi3_host;

/* FMI 2.0 name -> FMI 3.0 name of the functions whose names differ by more than the prefix. */
static const char *const renamed[][2] = {
    {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
    {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2GetReal", "fmi3GetFloat64"},
    {"fmi2SetReal", "fmi3SetFloat64"},
    {"fmi2GetInteger", "fmi3GetInt32"},
    {"fmi2SetInteger", "fmi3SetInt32"},
    {"fmi2GetFMUstate", "fmi3GetFMUState"},
    {"fmi2SetFMUstate", "fmi3SetFMUState"},
    {"fmi2FreeFMUstate", "fmi3FreeFMUState"},
    {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
    {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"},
    {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
};

/* `message` with its leading FMI 2.0 function name replaced by the FMI 3.0 one. */
static void rename_call(const fmi3_host *host, const char *message, char *out, size_t size) {
    size_t length = strcspn(message, ": ");
    const char *name = NULL;
    size_t k;
    if (strncmp(message, "fmi2", 4) != 0) {
        snprintf(out, size, "%s", message);
        return;
    }
    for (k = 0; k < sizeof renamed / sizeof renamed[0]; k++)
        if (strlen(renamed[k][0]) == length && strncmp(message, renamed[k][0], length) == 0) name = renamed[k][1];
    if (host->call && (strncmp(message, "fmi2GetInteger", length) == 0 || strncmp(message, "fmi2SetInteger", length) == 0))
        name = host->call;
    if (name) snprintf(out, size, "%s%s", name, message + length);
    else snprintf(out, size, "fmi3%s", message + 4);
}

static void forward_log(fmi2ComponentEnvironment environment, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    const fmi3_host *host = (const fmi3_host *)environment;
    char text[2048], renamed_text[2048];
    va_list args;
    (void)instanceName; /* FMI 3.0's logger has no instance name: the environment identifies it */
    if (!host || !host->log_message) return;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    rename_call(host, text, renamed_text, sizeof renamed_text);
    host->log_message(host->environment, (fmi3Status)status, category, renamed_text);
}

static fmi3_host *host_of(fmi3Instance instance) { return (fmi3_host *)((cm_instance *)instance)->environment; }

/* ---- common functions ------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return (fmi3Status)fmi2SetDebugLogging(instance, loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    fmi2CallbackFunctions functions;
    fmi3_host *host = (fmi3_host *)calloc(1, sizeof(fmi3_host));
    cm_instance *instance;
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate; /* no intermediate updates: a step returns whole */
    if (!host) return NULL;
    host->log_message = logMessage;
    host->environment = instanceEnvironment;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: the FMU has no event mode (hasEventMode=\"false\")");
        free(host);
        return NULL;
    }
    memset(&functions, 0, sizeof functions);
    functions.logger = forward_log;
    functions.allocateMemory = calloc;
    functions.freeMemory = free;
    functions.componentEnvironment = host;
    instance = (cm_instance *)fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, resourcePath,
                                              &functions, visible, loggingOn);
    if (!instance) free(host);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: the FMU supports only Co-Simulation");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: the FMU supports only Co-Simulation");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    fmi3_host *host;
    if (!instance) return;
    host = host_of(instance);
    fmi2FreeInstance(instance);
    free(host);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    fmi2Status status = fmi2SetupExperiment(instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (status != fmi2OK) return (fmi3Status)status;
    return (fmi3Status)fmi2EnterInitializationMode(instance);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)fmi2ExitInitializationMode(instance);
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)fmi2Terminate(instance); }

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)fmi2Reset(instance); }

/* A function the FMU does not provide (its modelDescription says so): fails with the reason. */
static fmi3Status not_provided(fmi3Instance instance, const char *name, const char *reason) {
    if (!instance) return fmi3Error;
    return (fmi3Status)cm_fail((cm_instance *)instance, "%s: %s", name, reason);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterEventMode", "the FMU has no event mode (hasEventMode=\"false\")");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

/* ---- variable access -------------------------------------------------------------- */

/* Whether every value reference names a variable of FMI 3.0 type `type` and there is one
 * value per reference (all variables are scalars); fails naming the function otherwise. */
static int typed_request(fmi3Instance instance, const char *name, const fmi3ValueReference vr[], size_t nvr,
                         const void *values, size_t nValues, cm_fmi3_type type, const char *type_name) {
    cm_instance *c = (cm_instance *)instance;
    size_t k;
    if (!c) return 0;
    if (nvr > 0 && (!vr || !values)) {
        cm_fail(c, "%s: valueReferences or values is NULL", name);
        return 0;
    }
    if (nValues != nvr) {
        cm_fail(c, "%s: %lu values for %lu value references (every variable is a scalar)", name,
                (unsigned long)nValues, (unsigned long)nvr);
        return 0;
    }
    for (k = 0; k < nvr; k++)
        if (vr[k] >= (fmi3ValueReference)c->model->n_variables || cm_fmi3_types[vr[k]] != type) {
            cm_fail(c, "%s: FMU '%s' has no %s variable with value reference %u", name, c->model->model_identifier,
                    type_name, vr[k]);
            return 0;
        }
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    if (!typed_request(instance, "fmi3GetFloat64", vr, nvr, values, nValues, CM3_FLOAT64, "Float64")) return fmi3Error;
    return (fmi3Status)fmi2GetReal(instance, vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    if (!typed_request(instance, "fmi3SetFloat64", vr, nvr, values, nValues, CM3_FLOAT64, "Float64")) return fmi3Error;
    return (fmi3Status)fmi2SetReal(instance, vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    if (!typed_request(instance, "fmi3GetInt32", vr, nvr, values, nValues, CM3_INT32, "Int32")) return fmi3Error;
    return (fmi3Status)fmi2GetInteger(instance, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    if (!typed_request(instance, "fmi3SetInt32", vr, nvr, values, nValues, CM3_INT32, "Int32")) return fmi3Error;
    return (fmi3Status)fmi2SetInteger(instance, vr, nvr, (const fmi2Integer *)values);
}

/* Booleans and Enumerations are the runtime's integers: read one at a time, converted. */
static fmi3Status get_integers(fmi3Instance instance, const char *name, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Int64 out[]) {
    fmi3_host *host = host_of(instance);
    fmi2Status status = fmi2OK;
    size_t k;
    host->call = name;
    for (k = 0; k < nvr && status == fmi2OK; k++) {
        fmi2Integer value = 0;
        status = fmi2GetInteger(instance, &vr[k], 1, &value);
        out[k] = value;
    }
    host->call = NULL;
    return (fmi3Status)status;
}

/* Sets the integers `in` (converted from Booleans or Enumerations) in one call, so that a
 * rejected value changes nothing. */
static fmi3Status set_integers(fmi3Instance instance, const char *name, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Int64 in[]) {
    fmi3_host *host = host_of(instance);
    fmi2Integer *values = (fmi2Integer *)calloc(nvr + 1, sizeof(fmi2Integer));
    fmi2Status status;
    size_t k;
    if (!values) return (fmi3Status)cm_fail((cm_instance *)instance, "%s: out of memory", name);
    for (k = 0; k < nvr; k++) {
        if (in[k] < -2147483647 - 1 || in[k] > 2147483647) {
            free(values);
            return (fmi3Status)cm_fail((cm_instance *)instance, "%s: %s = %lld is outside its range", name,
                                       ((cm_instance *)instance)->model->variables[vr[k]].name, (long long)in[k]);
        }
        values[k] = (fmi2Integer)in[k];
    }
    host->call = name;
    status = fmi2SetInteger(instance, vr, nvr, values);
    host->call = NULL;
    free(values);
    return (fmi3Status)status;
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues) {
    if (!typed_request(instance, "fmi3GetInt64", vr, nvr, values, nValues, CM3_ENUMERATION, "Enumeration"))
        return fmi3Error;
    return get_integers(instance, "fmi3GetInt64", vr, nvr, values);
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues) {
    if (!typed_request(instance, "fmi3SetInt64", vr, nvr, values, nValues, CM3_ENUMERATION, "Enumeration"))
        return fmi3Error;
    return set_integers(instance, "fmi3SetInt64", vr, nvr, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    fmi3Int64 *integers;
    fmi3Status status;
    size_t k;
    if (!typed_request(instance, "fmi3GetBoolean", vr, nvr, values, nValues, CM3_BOOLEAN, "Boolean")) return fmi3Error;
    integers = (fmi3Int64 *)calloc(nvr + 1, sizeof(fmi3Int64));
    if (!integers) return (fmi3Status)cm_fail((cm_instance *)instance, "fmi3GetBoolean: out of memory");
    status = get_integers(instance, "fmi3GetBoolean", vr, nvr, integers);
    for (k = 0; k < nvr && status == fmi3OK; k++) values[k] = integers[k] != 0;
    free(integers);
    return status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    fmi3Int64 *integers;
    fmi3Status status;
    size_t k;
    if (!typed_request(instance, "fmi3SetBoolean", vr, nvr, values, nValues, CM3_BOOLEAN, "Boolean")) return fmi3Error;
    integers = (fmi3Int64 *)calloc(nvr + 1, sizeof(fmi3Int64));
    if (!integers) return (fmi3Status)cm_fail((cm_instance *)instance, "fmi3SetBoolean: out of memory");
    for (k = 0; k < nvr; k++) integers[k] = values[k] ? 1 : 0;
    status = set_integers(instance, "fmi3SetBoolean", vr, nvr, integers);
    free(integers);
    return status;
}

/* The types the models have no variables of: only empty requests succeed. */
static fmi3Status no_variables(fmi3Instance instance, const char *name, size_t nvr) {
    cm_instance *c = (cm_instance *)instance;
    if (!c) return fmi3Error;
    if (nvr > 0) return (fmi3Status)cm_fail(c, "%s: FMU '%s' has no variables of this type", name, c->model->model_identifier);
    return fmi3OK;
}

#define CM_NO_GET(NAME, T)                                                                                     \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], size_t n) { \
        (void)vr, (void)values, (void)n;                                                                        \
        return no_variables(instance, #NAME, nvr);                                                             \
    }
#define CM_NO_SET(NAME, T)                                                                                           \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t n) { \
        (void)vr, (void)values, (void)n;                                                                              \
        return no_variables(instance, #NAME, nvr);                                                                   \
    }
CM_NO_GET(fmi3GetFloat32, fmi3Float32)
CM_NO_GET(fmi3GetInt8, fmi3Int8)
CM_NO_GET(fmi3GetUInt8, fmi3UInt8)
CM_NO_GET(fmi3GetInt16, fmi3Int16)
CM_NO_GET(fmi3GetUInt16, fmi3UInt16)
CM_NO_GET(fmi3GetUInt32, fmi3UInt32)
CM_NO_GET(fmi3GetUInt64, fmi3UInt64)
CM_NO_GET(fmi3GetString, fmi3String)
CM_NO_SET(fmi3SetFloat32, fmi3Float32)
CM_NO_SET(fmi3SetInt8, fmi3Int8)
CM_NO_SET(fmi3SetUInt8, fmi3UInt8)
CM_NO_SET(fmi3SetInt16, fmi3Int16)
CM_NO_SET(fmi3SetUInt16, fmi3UInt16)
CM_NO_SET(fmi3SetUInt32, fmi3UInt32)
CM_NO_SET(fmi3SetUInt64, fmi3UInt64)
CM_NO_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return no_variables(instance, "fmi3GetBinary", nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return no_variables(instance, "fmi3SetBinary", nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)values;
    return no_variables(instance, "fmi3GetClock", nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)values;
    return no_variables(instance, "fmi3SetClock", nvr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies", "not provided (dependencies are not declared)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies", "not provided (dependencies are not declared)");
}

/* ---- FMU state (fmu_state.c) ------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2GetFMUstate(instance, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)fmi2SetFMUstate(instance, (fmi2FMUstate)FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2FreeFMUstate(instance, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return (fmi3Status)fmi2SerializedFMUstateSize(instance, (fmi2FMUstate)FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)fmi2SerializeFMUstate(instance, (fmi2FMUstate)FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2DeSerializeFMUstate(instance, (const fmi2Byte *)serializedState, size,
                                               (fmi2FMUstate *)FMUState);
}

/* ---- derivatives and clocks: not provided ------------------------------------------ */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative", "not provided (providesDirectionalDerivatives=\"false\")");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative", "not provided (providesAdjointDerivatives=\"false\")");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return not_provided(instance, "fmi3GetOutputDerivatives", "not provided (maxOutputDerivativeOrder=\"0\")");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)intervals, (void)qualifiers;
    return no_variables(instance, "fmi3GetIntervalDecimal", nvr);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)counters, (void)resolutions, (void)qualifiers;
    return no_variables(instance, "fmi3GetIntervalFraction", nvr);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)shifts;
    return no_variables(instance, "fmi3GetShiftDecimal", nvr);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    return no_variables(instance, "fmi3GetShiftFraction", nvr);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)intervals;
    return no_variables(instance, "fmi3SetIntervalDecimal", nvr);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    return no_variables(instance, "fmi3SetIntervalFraction", nvr);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)shifts;
    return no_variables(instance, "fmi3SetShiftDecimal", nvr);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)counters, (void)resolutions;
    return no_variables(instance, "fmi3SetShiftFraction", nvr);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return not_provided(instance, "fmi3EvaluateDiscreteStates", "the FMU has no clocks");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return not_provided(instance, "fmi3UpdateDiscreteStates", "the FMU has no event mode (hasEventMode=\"false\")");
}

/* ---- co-simulation ---------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterStepMode", "the FMU has no event mode (hasEventMode=\"false\")");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi2Status status;
    if (!instance) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return (fmi3Status)cm_fail((cm_instance *)instance,
                                   "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn or "
                                   "lastSuccessfulTime is NULL");
    status = fmi2DoStep(instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = ((cm_instance *)instance)->header->time;
    return (fmi3Status)status;
}

/* ---- Model Exchange and Scheduled Execution: not provided (hosts load every function) -- */

#define CM_NO_ME(NAME) not_provided(instance, NAME, "the FMU supports only Co-Simulation")

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return CM_NO_ME("fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return CM_NO_ME("fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return CM_NO_ME("fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return CM_NO_ME("fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives, (void)nContinuousStates;
    return CM_NO_ME("fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators, (void)nEventIndicators;
    return CM_NO_ME("fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return CM_NO_ME("fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals, (void)nContinuousStates;
    return CM_NO_ME("fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return CM_NO_ME("fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return CM_NO_ME("fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return CM_NO_ME("fmi3ActivateModelPartition");
}
