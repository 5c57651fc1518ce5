/* The cogmech FMU runtime: what a generated model provides and what an instance holds.
 *
 * A model is data (model_data.c, generated from a ROM): its variable table, a kernel
 * (the table of functions that compute one kind of ROM) and that kernel's arrays. The
 * runtime (fmi2_api.c, state_machine.c, variable_access.c, fmu_state.c) and the kernels
 * (static_modal.c, newmark_modal.c) are written once. Types and signatures of the FMI
 * calls are the standard's own headers (fmi2Functions.h). */
#ifndef COGMECH_MODEL_H
#define COGMECH_MODEL_H

#include <stdarg.h>

#include "fmi2Functions.h"

typedef enum { CM_REAL, CM_INTEGER } cm_type;
typedef enum { CM_PARAMETER, CM_INPUT, CM_OUTPUT, CM_LOCAL } cm_causality;
typedef enum { CM_CONSTANT, CM_FIXED, CM_TUNABLE, CM_DISCRETE, CM_CONTINUOUS } cm_variability;

/* One model variable; its value reference is its index in the table. */
typedef struct {
    const char *name;
    cm_type type;
    cm_causality causality;
    cm_variability variability;
    int slot;        /* index in the instance's real or integer values */
    double start;    /* start value (integers are stored exactly as doubles) */
    int has_min;
    double min;
    int has_max;
    double max;
} cm_variable;

typedef struct cm_instance cm_instance;

/* What one kind of ROM computes, as the runtime calls it. `data` is the model's
 * kernel_data (the kernel's own struct: static_modal.h, newmark_modal.h). */
typedef struct {
    size_t (*state_length)(const void *data);     /* doubles that evolve: part of an FMU state */
    size_t (*workspace_length)(const void *data); /* doubles derived from model and state, never serialized */
    size_t (*pivot_length)(const void *data);     /* ints of the workspace */
    void (*prepare)(cm_instance *instance);       /* once, after allocation: data derived from the model */
    void (*reset)(cm_instance *instance);         /* after the start values are loaded */
    /* brings the outputs up to date after a change of variables in initialization mode or between steps */
    fmi2Status (*refresh)(cm_instance *instance);
    fmi2Status (*do_step)(cm_instance *instance, double step);
} cm_kernel;

typedef struct {
    const char *model_identifier;
    const char *guid;
    int n_variables;
    const cm_variable *variables;
    int n_reals, n_integers;
    const cm_kernel *kernel;
    const void *kernel_data;
} cm_model;

extern const cm_model cm_model_definition; /* generated: model_data.c */

/* The FMI 2.0 Co-Simulation states (standard, section 4.2.4). */
typedef enum {
    CM_INSTANTIATED = 1 << 0,
    CM_INITIALIZATION_MODE = 1 << 1,
    CM_STEP_COMPLETE = 1 << 2,
    CM_STEP_FAILED = 1 << 3,
    CM_STEP_CANCELED = 1 << 4,
    CM_TERMINATED = 1 << 5,
    CM_ERROR = 1 << 6
} cm_mode;

/* Every FMI function that takes an instance; state_machine.c says in which states each
 * one is allowed. */
typedef enum {
    CM_SET_DEBUG_LOGGING,
    CM_FREE_INSTANCE,
    CM_SETUP_EXPERIMENT,
    CM_ENTER_INITIALIZATION_MODE,
    CM_EXIT_INITIALIZATION_MODE,
    CM_TERMINATE,
    CM_RESET,
    CM_GET_REAL,
    CM_GET_INTEGER,
    CM_GET_BOOLEAN,
    CM_GET_STRING,
    CM_SET_REAL,
    CM_SET_INTEGER,
    CM_SET_BOOLEAN,
    CM_SET_STRING,
    CM_GET_FMU_STATE,
    CM_SET_FMU_STATE,
    CM_FREE_FMU_STATE,
    CM_SERIALIZED_FMU_STATE_SIZE,
    CM_SERIALIZE_FMU_STATE,
    CM_DESERIALIZE_FMU_STATE,
    CM_GET_DIRECTIONAL_DERIVATIVE,
    CM_SET_REAL_INPUT_DERIVATIVES,
    CM_GET_REAL_OUTPUT_DERIVATIVES,
    CM_DO_STEP,
    CM_CANCEL_STEP,
    CM_GET_STATUS,
    CM_GET_REAL_STATUS,
    CM_GET_INTEGER_STATUS,
    CM_GET_BOOLEAN_STATUS,
    CM_GET_STRING_STATUS,
    CM_CALL_COUNT
} cm_call;

/* Everything that evolves: exactly what an FMU state snapshot copies. The values and the
 * kernel's state live right after it in the same block (see cm_instance). */
typedef struct {
    int mode;
    double time;            /* s */
    double start_time;      /* s */
    int stop_time_defined;
    double stop_time;       /* s */
} cm_header;

struct cm_instance {
    const cm_model *model;
    char *instance_name;
    /* the master's callbacks, copied: its struct need not outlive fmi2Instantiate */
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate_memory;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment environment;
    int logging_on;
    int log_calls;          /* category logCalls enabled */
    int log_errors;         /* category logStatusError enabled */
    /* the state block: header, reals, integers, kernel state, contiguous */
    size_t block_size;
    unsigned char *block;
    cm_header *header;
    double *reals;
    int *integers;
    double *kernel_state;
    size_t kernel_state_length;
    /* kernel workspace: derived from the model and the state, never serialized */
    double *workspace;
    size_t workspace_length;
    int *pivots;
};

/* The state machine (state_machine.c). Every FMI function that takes an instance begins
 * with `cm_begin`: NULL when the component is NULL or the call is not allowed in the
 * current state (logged), and the function then returns fmi2Error. `cm_fail` logs an
 * error, puts the instance in the error state (FMI 2.0: after fmi2Error only a reset, a
 * stored FMU state or freeing the instance continue) and returns fmi2Error. */
cm_instance *cm_begin(fmi2Component component, cm_call call);
const char *cm_call_name(cm_call call);
fmi2Status cm_fail(cm_instance *instance, const char *format, ...);

/* Logging (logging.c). `cm_log_error` passes a message to the logger under
 * logStatusError when that category is on; `cm_log_call` under logCalls when logging is on. */
void cm_log_error(cm_instance *instance, const char *format, va_list args);
void cm_log_call(cm_instance *instance, const char *format, ...);
/* `value` in `buffer` with %.15g, or %.17g when that is needed to read it back exactly. */
const char *cm_number(char *buffer, size_t size, double value);

/* Instance memory and the kernel (fmi2_api.c). */
void *cm_allocate(cm_instance *instance, size_t count, size_t size);
void cm_free(cm_instance *instance, void *pointer);
/* Brings the outputs up to date after a change (the kernel's refresh). */
fmi2Status cm_refresh(cm_instance *instance);

#endif
