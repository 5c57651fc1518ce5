/* The FMI 2.0 Co-Simulation API of every cogmech FMU: instance life cycle, the state
 * machine, logging and stepping. Variable access is in variable_access.c, FMU state
 * snapshots in fmu_state.c, model specifics in the generated model data and the kernels. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "cogmech_model.h"

#define CM_ANY_LIVE_MODE                                                                                \
    (CM_INSTANTIATED | CM_INITIALIZATION_MODE | CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | \
     CM_TERMINATED | CM_ERROR)
#define CM_STATUS_MODES (CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | CM_TERMINATED)

/* Relative tolerance when comparing the master's communication point with the FMU's time. */
#define CM_TIME_TOLERANCE 1e-9

static const char *mode_name(int mode) {
    switch (mode) {
    case CM_INSTANTIATED: return "instantiated";
    case CM_INITIALIZATION_MODE: return "initialization mode";
    case CM_STEP_COMPLETE: return "step complete";
    case CM_STEP_FAILED: return "step failed";
    case CM_STEP_CANCELED: return "step canceled";
    case CM_TERMINATED: return "terminated";
    case CM_ERROR: return "error";
    default: return "unknown";
    }
}

/* ---- logging ---------------------------------------------------------------------- */

static void emit(cm_instance *instance, fmi2Status status, const char *category, const char *format, va_list args) {
    char message[1024], escaped[2048];
    size_t i, j = 0;
    if (!instance || !instance->logger) return;
    vsnprintf(message, sizeof message, format, args);
    /* the logger treats the message as a printf format: double every '%' */
    for (i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        escaped[j++] = message[i];
        if (message[i] == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    instance->logger(instance->environment, instance->instance_name, status, category, escaped);
}

fmi2Status cm_fail(cm_instance *instance, const char *format, ...) {
    va_list args;
    if (instance->log_errors) {
        va_start(args, format);
        emit(instance, fmi2Error, "logStatusError", format, args);
        va_end(args);
    }
    instance->header->mode = CM_ERROR;
    return fmi2Error;
}

void cm_log_call(cm_instance *instance, const char *format, ...) {
    va_list args;
    if (!instance->logging_on || !instance->log_calls) return;
    va_start(args, format);
    emit(instance, fmi2OK, "logCalls", format, args);
    va_end(args);
}

int cm_allowed(cm_instance *instance, const char *function, int modes) {
    if (instance->header->mode & modes) return 1;
    cm_fail(instance, "%s: not allowed in the state '%s' of FMU '%s'", function, mode_name(instance->header->mode),
            instance->model->model_identifier);
    return 0;
}

void *cm_allocate(cm_instance *instance, size_t count, size_t size) {
    return instance->allocate_memory(count, size);
}

void cm_free(cm_instance *instance, void *pointer) {
    if (pointer) instance->free_memory(pointer);
}

/* ---- kernels ---------------------------------------------------------------------- */

fmi2Status cm_refresh(cm_instance *instance) {
    if (instance->model->kind == CM_STATIC_MODAL) return cm_static_modal_refresh(instance);
    return cm_newmark_modal_refresh(instance);
}

static void load_start_values(cm_instance *instance) {
    const cm_model *model = instance->model;
    int k;
    for (k = 0; k < model->n_variables; k++) {
        const cm_variable *v = &model->variables[k];
        if (v->type == CM_REAL) instance->reals[v->slot] = v->start;
        else instance->integers[v->slot] = (int)v->start;
    }
    memset(instance->kernel_state, 0, instance->kernel_state_length * sizeof(double));
    instance->header->time = 0.0;
    instance->header->start_time = 0.0;
    instance->header->stop_time_defined = 0;
    instance->header->stop_time = 0.0;
    if (model->kind == CM_NEWMARK_MODAL) cm_newmark_modal_reset(instance);
}

static void copy_callbacks(cm_instance *instance, const fmi2CallbackFunctions *functions) {
    instance->logger = functions->logger;
    instance->allocate_memory = functions->allocateMemory;
    instance->free_memory = functions->freeMemory;
    instance->environment = functions->componentEnvironment;
}

/* ---- common functions ------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    cm_instance *instance = (cm_instance *)c;
    size_t k;
    int calls = 0, errors = 0;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2SetDebugLogging", CM_ANY_LIVE_MODE)) return fmi2Error;
    if (nCategories > 0 && !categories) return cm_fail(instance, "fmi2SetDebugLogging: categories is NULL");
    for (k = 0; k < nCategories; k++) {
        if (categories[k] && strcmp(categories[k], "logCalls") == 0) calls = 1;
        else if (categories[k] && strcmp(categories[k], "logStatusError") == 0) errors = 1;
        else
            return cm_fail(instance, "fmi2SetDebugLogging: unknown log category '%s' (known: logCalls, logStatusError)",
                           categories[k] ? categories[k] : "(null)");
    }
    instance->logging_on = loggingOn ? 1 : 0;
    /* no categories named: all of them */
    instance->log_calls = nCategories == 0 ? 1 : calls;
    instance->log_errors = nCategories == 0 || !loggingOn ? 1 : errors;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    const cm_model *model = &cm_model_definition;
    cm_instance probe, *instance;
    cm_header probe_header;
    size_t header_bytes, real_bytes, state_bytes, integer_bytes;
    (void)fmuResourceLocation; /* the model needs no resources */
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    /* a stand-in instance, so that errors before allocation can be logged */
    memset(&probe, 0, sizeof probe);
    memset(&probe_header, 0, sizeof probe_header);
    probe.model = model;
    copy_callbacks(&probe, functions);
    probe.instance_name = (char *)(instanceName ? instanceName : "(null)");
    probe.header = &probe_header;
    probe.log_errors = 1;
    if (!instanceName) {
        cm_fail(&probe, "fmi2Instantiate: instanceName is NULL");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        cm_fail(&probe, "fmi2Instantiate: FMU '%s' supports only Co-Simulation (fmuType %d requested)",
                model->model_identifier, (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, model->guid) != 0) {
        cm_fail(&probe, "fmi2Instantiate: GUID '%s' does not match the GUID '%s' of FMU '%s'",
                fmuGUID ? fmuGUID : "(null)", model->guid, model->model_identifier);
        return NULL;
    }
    instance = (cm_instance *)functions->allocateMemory(1, sizeof(cm_instance));
    if (!instance) return NULL;
    memset(instance, 0, sizeof *instance);
    instance->model = model;
    copy_callbacks(instance, functions);
    instance->logging_on = loggingOn ? 1 : 0;
    instance->log_calls = 1;
    instance->log_errors = 1;
    instance->instance_name = (char *)cm_allocate(instance, strlen(instanceName) + 1, 1);
    if (model->kind == CM_STATIC_MODAL) {
        instance->kernel_state_length = cm_static_modal_state_length(model->static_modal);
        instance->workspace_length = cm_static_modal_workspace_length(model->static_modal);
    } else {
        instance->kernel_state_length = cm_newmark_modal_state_length(model->newmark_modal);
        instance->workspace_length = cm_newmark_modal_workspace_length(model->newmark_modal);
    }
    /* block layout: header | reals | kernel state | integers, doubles kept aligned */
    header_bytes = (sizeof(cm_header) + sizeof(double) - 1) / sizeof(double) * sizeof(double);
    real_bytes = (size_t)model->n_reals * sizeof(double);
    state_bytes = instance->kernel_state_length * sizeof(double);
    integer_bytes = (size_t)model->n_integers * sizeof(int);
    instance->block_size = header_bytes + real_bytes + state_bytes + integer_bytes;
    instance->block = (unsigned char *)cm_allocate(instance, instance->block_size, 1);
    instance->workspace = (double *)cm_allocate(instance, instance->workspace_length + 1, sizeof(double));
    instance->pivots = (int *)cm_allocate(instance, model->kind == CM_NEWMARK_MODAL ? model->newmark_modal->n_modes + 1 : 1,
                                          sizeof(int));
    if (!instance->instance_name || !instance->block || !instance->workspace || !instance->pivots) {
        cm_fail(&probe, "fmi2Instantiate: out of memory for FMU '%s'", model->model_identifier);
        cm_free(instance, instance->instance_name);
        cm_free(instance, instance->block);
        cm_free(instance, instance->workspace);
        cm_free(instance, instance->pivots);
        functions->freeMemory(instance);
        return NULL;
    }
    strcpy(instance->instance_name, instanceName);
    memset(instance->block, 0, instance->block_size);
    instance->header = (cm_header *)instance->block;
    instance->reals = (double *)(instance->block + header_bytes);
    instance->kernel_state = (double *)(instance->block + header_bytes + real_bytes);
    instance->integers = (int *)(instance->block + header_bytes + real_bytes + state_bytes);
    if (model->kind == CM_STATIC_MODAL) cm_static_modal_prepare(instance);
    else cm_newmark_modal_prepare(instance);
    load_start_values(instance);
    instance->header->mode = CM_INSTANTIATED;
    cm_log_call(instance, "fmi2Instantiate: FMU '%s', GUID %s", model->model_identifier, model->guid);
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    fmi2CallbackFreeMemory free_memory;
    if (!instance) return;
    cm_log_call(instance, "fmi2FreeInstance");
    free_memory = instance->free_memory;
    cm_free(instance, instance->instance_name);
    cm_free(instance, instance->block);
    cm_free(instance, instance->workspace);
    cm_free(instance, instance->pivots);
    free_memory(instance);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    cm_instance *instance = (cm_instance *)c;
    (void)toleranceDefined; /* fixed-step kernels: no error control */
    (void)tolerance;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2SetupExperiment", CM_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) return cm_fail(instance, "fmi2SetupExperiment: startTime %g s is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return cm_fail(instance, "fmi2SetupExperiment: stopTime %g s is before startTime %g s", stopTime, startTime);
    instance->header->start_time = startTime;
    instance->header->time = startTime;
    instance->header->stop_time_defined = stopTimeDefined ? 1 : 0;
    instance->header->stop_time = stopTime;
    cm_log_call(instance, "fmi2SetupExperiment: startTime %g s", startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2EnterInitializationMode", CM_INSTANTIATED)) return fmi2Error;
    instance->header->mode = CM_INITIALIZATION_MODE;
    cm_log_call(instance, "fmi2EnterInitializationMode");
    return cm_refresh(instance);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    fmi2Status status;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2ExitInitializationMode", CM_INITIALIZATION_MODE)) return fmi2Error;
    status = cm_refresh(instance);
    if (status != fmi2OK) return status;
    instance->header->mode = CM_STEP_COMPLETE;
    cm_log_call(instance, "fmi2ExitInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2Terminate", CM_STEP_COMPLETE | CM_STEP_FAILED)) return fmi2Error;
    instance->header->mode = CM_TERMINATED;
    cm_log_call(instance, "fmi2Terminate");
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2Reset", CM_ANY_LIVE_MODE)) return fmi2Error;
    load_start_values(instance);
    instance->header->mode = CM_INSTANTIATED;
    cm_log_call(instance, "fmi2Reset");
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    cm_instance *instance = (cm_instance *)c;
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    if (!instance) return fmi2Error;
    return cm_fail(instance, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=\"false\")");
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    cm_instance *instance = (cm_instance *)c;
    (void)vr, (void)nvr, (void)order, (void)value;
    if (!instance) return fmi2Error;
    return cm_fail(instance, "fmi2SetRealInputDerivatives: inputs are held constant over a step "
                             "(canInterpolateInputs=\"false\")");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    cm_instance *instance = (cm_instance *)c;
    (void)vr, (void)nvr, (void)order, (void)value;
    if (!instance) return fmi2Error;
    return cm_fail(instance, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=\"0\")");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    cm_instance *instance = (cm_instance *)c;
    cm_header *header;
    double tolerance;
    char a[32], b[32];
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint; /* nothing is kept for rollback but the FMU state itself */
    if (!instance) return fmi2Error;
    if (!cm_allowed(instance, "fmi2DoStep", CM_STEP_COMPLETE)) return fmi2Error;
    header = instance->header;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize))
        return cm_fail(instance, "fmi2DoStep: communicationStepSize %g s must be positive", communicationStepSize);
    tolerance = CM_TIME_TOLERANCE * fmax(1.0, fabs(header->time));
    if (fabs(currentCommunicationPoint - header->time) > tolerance)
        return cm_fail(instance, "fmi2DoStep: currentCommunicationPoint %s s differs from the FMU time %s s",
                       cm_number(a, sizeof a, currentCommunicationPoint), cm_number(b, sizeof b, header->time));
    if (header->stop_time_defined && header->time + communicationStepSize > header->stop_time + tolerance)
        return cm_fail(instance, "fmi2DoStep: the step to %s s passes the stop time %s s",
                       cm_number(a, sizeof a, header->time + communicationStepSize),
                       cm_number(b, sizeof b, header->stop_time));
    cm_log_call(instance, "fmi2DoStep: t = %.17g s, h = %.17g s", header->time, communicationStepSize);
    if (instance->model->kind == CM_STATIC_MODAL) status = cm_static_modal_do_step(instance, communicationStepSize);
    else status = cm_newmark_modal_do_step(instance, communicationStepSize);
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    cm_instance *instance = (cm_instance *)c;
    if (!instance) return fmi2Error;
    return cm_fail(instance, "fmi2CancelStep: no step is in progress (fmi2DoStep is synchronous)");
}

static int status_request(cm_instance *instance, const char *function, const void *value) {
    if (!instance) return 0;
    if (!cm_allowed(instance, function, CM_STATUS_MODES)) return 0;
    if (!value) {
        cm_fail(instance, "%s: value is NULL", function);
        return 0;
    }
    return 1;
}

static fmi2Status wrong_kind(cm_instance *instance, const char *function, fmi2StatusKind s) {
    return cm_fail(instance, "%s: status kind %d is not available through this function", function, (int)s);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    cm_instance *instance = (cm_instance *)c;
    if (!status_request(instance, "fmi2GetStatus", value)) return fmi2Error;
    if (s != fmi2DoStepStatus) return wrong_kind(instance, "fmi2GetStatus", s);
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    cm_instance *instance = (cm_instance *)c;
    if (!status_request(instance, "fmi2GetRealStatus", value)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return wrong_kind(instance, "fmi2GetRealStatus", s);
    *value = instance->header->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    cm_instance *instance = (cm_instance *)c;
    if (!status_request(instance, "fmi2GetIntegerStatus", value)) return fmi2Error;
    return wrong_kind(instance, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    cm_instance *instance = (cm_instance *)c;
    if (!status_request(instance, "fmi2GetBooleanStatus", value)) return fmi2Error;
    if (s != fmi2Terminated) return wrong_kind(instance, "fmi2GetBooleanStatus", s);
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    cm_instance *instance = (cm_instance *)c;
    if (!status_request(instance, "fmi2GetStringStatus", value)) return fmi2Error;
    if (s != fmi2PendingStatus) return wrong_kind(instance, "fmi2GetStringStatus", s);
    *value = "";
    return fmi2OK;
}
