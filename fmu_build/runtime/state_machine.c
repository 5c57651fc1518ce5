/* The FMI 2.0 Co-Simulation state machine: in which states each FMI function may be
 * called (standard, section 4.2.4), the check every function begins with, and the
 * transition to the error state that every failure takes. */
#include <stdarg.h>

#include "cogmech_model.h"

#define ANY_STATE                                                                                       \
    (CM_INSTANTIATED | CM_INITIALIZATION_MODE | CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | \
     CM_TERMINATED | CM_ERROR)
#define GET_VALUE_STATES \
    (CM_INITIALIZATION_MODE | CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | CM_TERMINATED | CM_ERROR)
#define SET_VALUE_STATES (CM_INSTANTIATED | CM_INITIALIZATION_MODE | CM_STEP_COMPLETE)
#define STATUS_STATES (CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | CM_TERMINATED)

typedef struct {
    const char *name;
    int states; /* a mask of cm_mode */
} call_rule;

/* The functions that are not provided (directional derivatives, input and output
 * derivatives, canceling a step) are allowed everywhere: they fail with their own reason. */
static const call_rule rules[CM_CALL_COUNT] = {
    [CM_SET_DEBUG_LOGGING] = {"fmi2SetDebugLogging", ANY_STATE},
    [CM_FREE_INSTANCE] = {"fmi2FreeInstance", ANY_STATE},
    [CM_SETUP_EXPERIMENT] = {"fmi2SetupExperiment", CM_INSTANTIATED},
    [CM_ENTER_INITIALIZATION_MODE] = {"fmi2EnterInitializationMode", CM_INSTANTIATED},
    [CM_EXIT_INITIALIZATION_MODE] = {"fmi2ExitInitializationMode", CM_INITIALIZATION_MODE},
    [CM_TERMINATE] = {"fmi2Terminate", CM_STEP_COMPLETE | CM_STEP_FAILED},
    [CM_RESET] = {"fmi2Reset", ANY_STATE},
    [CM_GET_REAL] = {"fmi2GetReal", GET_VALUE_STATES},
    [CM_GET_INTEGER] = {"fmi2GetInteger", GET_VALUE_STATES},
    [CM_GET_BOOLEAN] = {"fmi2GetBoolean", GET_VALUE_STATES},
    [CM_GET_STRING] = {"fmi2GetString", GET_VALUE_STATES},
    [CM_SET_REAL] = {"fmi2SetReal", SET_VALUE_STATES},
    [CM_SET_INTEGER] = {"fmi2SetInteger", SET_VALUE_STATES},
    [CM_SET_BOOLEAN] = {"fmi2SetBoolean", SET_VALUE_STATES},
    [CM_SET_STRING] = {"fmi2SetString", SET_VALUE_STATES},
    [CM_GET_FMU_STATE] = {"fmi2GetFMUstate", ANY_STATE},
    [CM_SET_FMU_STATE] = {"fmi2SetFMUstate", ANY_STATE},
    [CM_FREE_FMU_STATE] = {"fmi2FreeFMUstate", ANY_STATE},
    [CM_SERIALIZED_FMU_STATE_SIZE] = {"fmi2SerializedFMUstateSize", ANY_STATE},
    [CM_SERIALIZE_FMU_STATE] = {"fmi2SerializeFMUstate", ANY_STATE},
    [CM_DESERIALIZE_FMU_STATE] = {"fmi2DeSerializeFMUstate", ANY_STATE},
    [CM_GET_DIRECTIONAL_DERIVATIVE] = {"fmi2GetDirectionalDerivative", ANY_STATE},
    [CM_SET_REAL_INPUT_DERIVATIVES] = {"fmi2SetRealInputDerivatives", ANY_STATE},
    [CM_GET_REAL_OUTPUT_DERIVATIVES] = {"fmi2GetRealOutputDerivatives", ANY_STATE},
    [CM_DO_STEP] = {"fmi2DoStep", CM_STEP_COMPLETE},
    [CM_CANCEL_STEP] = {"fmi2CancelStep", ANY_STATE},
    [CM_GET_STATUS] = {"fmi2GetStatus", STATUS_STATES},
    [CM_GET_REAL_STATUS] = {"fmi2GetRealStatus", STATUS_STATES},
    [CM_GET_INTEGER_STATUS] = {"fmi2GetIntegerStatus", STATUS_STATES},
    [CM_GET_BOOLEAN_STATUS] = {"fmi2GetBooleanStatus", STATUS_STATES},
    [CM_GET_STRING_STATUS] = {"fmi2GetStringStatus", STATUS_STATES},
};

static const char *state_name(int mode) {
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

const char *cm_call_name(cm_call call) { return rules[call].name; }

cm_instance *cm_begin(fmi2Component component, cm_call call) {
    cm_instance *instance = (cm_instance *)component;
    if (!instance) return NULL;
    if (instance->header->mode & rules[call].states) return instance;
    cm_fail(instance, "%s: not allowed in the state '%s' of FMU '%s'", rules[call].name,
            state_name(instance->header->mode), instance->model->model_identifier);
    return NULL;
}

fmi2Status cm_fail(cm_instance *instance, const char *format, ...) {
    va_list args;
    va_start(args, format);
    cm_log_error(instance, format, args);
    va_end(args);
    instance->header->mode = CM_ERROR;
    return fmi2Error;
}
