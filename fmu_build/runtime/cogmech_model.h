/* The cogmech FMU runtime: what a generated model provides and what an instance holds.
 *
 * A model is data (model_data.c, generated from a ROM): its variable table and the
 * arrays of one of two kernels, static modal (a beam under a movable patch load) or
 * Newmark modal (a frame under harmonic patch loads). The runtime (fmi2_api.c,
 * fmu_state.c) and the kernels (static_modal.c, newmark_modal.c) are written once. */
#ifndef COGMECH_MODEL_H
#define COGMECH_MODEL_H

#include "cogmech_fmi2.h"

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

typedef enum { CM_STATIC_MODAL, CM_NEWMARK_MODAL } cm_kind;

/* Static modal ROM (fmu_build/rom.py, StaticModalROM). Row-major arrays. */
typedef struct {
    int n_supports, n_modes, n_outputs, n_breakpoints;
    const double *omega2;             /* (S, n) rad^2/s^2 */
    const double *output_matrix;      /* (S, m, n) */
    const double *load_breakpoints;   /* (K,) m */
    const double *modal_load_density; /* (S, n, K) 1/m per N */
    double patch_length;              /* m */
    double gravity;                   /* m/s^2 */
    double reference_young_modulus;   /* Pa, the modulus the ROM was built with */
    /* real slots */
    int slot_mass_position, slot_mass, slot_young_modulus, slot_first_output;
    /* integer slots */
    int slot_support;
} cm_static_modal;

/* Newmark modal ROM (fmu_build/rom.py, NewmarkModalROM). Row-major arrays. */
typedef struct {
    int n_modes, n_outputs, n_loads;
    const double *stiffness_columns; /* (n, n) */
    const double *stiffness_beam;    /* (n, n) */
    const double *load_shapes;       /* (p, n) per N */
    const double *output_matrix;     /* (m, n) */
    /* real slots */
    int slot_k_c, slot_k_b, slot_first_load, slot_load_frequency, slot_rayleigh_alpha, slot_rayleigh_beta,
        slot_integration_step, slot_first_output;
} cm_newmark_modal;

typedef struct {
    const char *model_identifier;
    const char *guid;
    cm_kind kind;
    int n_variables;
    const cm_variable *variables;
    int n_reals, n_integers;
    const cm_static_modal *static_modal;   /* set when kind == CM_STATIC_MODAL */
    const cm_newmark_modal *newmark_modal; /* set when kind == CM_NEWMARK_MODAL */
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

/* Everything that evolves: exactly what an FMU state snapshot copies. The values and the
 * kernel's state live right after it in the same block (see cm_instance). */
typedef struct {
    int mode;
    double time;            /* s */
    double start_time;      /* s */
    int stop_time_defined;
    double stop_time;       /* s */
} cm_header;

typedef struct {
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
} cm_instance;

/* Logging and the state machine (fmi2_api.c). `cm_fail` logs an error, puts the
 * instance in the error state (FMI 2.0: after fmi2Error only a reset, a stored FMU state
 * or freeing the instance continue) and returns fmi2Error. `cm_allowed` checks that a
 * function may be called in the current state, and fails otherwise. */
fmi2Status cm_fail(cm_instance *instance, const char *format, ...);
void cm_log_call(cm_instance *instance, const char *format, ...);
int cm_allowed(cm_instance *instance, const char *function, int modes);
/* Brings the outputs up to date after a change (the kernel's refresh). */
fmi2Status cm_refresh(cm_instance *instance);
/* `value` in `buffer` with %.15g, or %.17g when that is needed to read it back exactly. */
const char *cm_number(char *buffer, size_t size, double value);
void *cm_allocate(cm_instance *instance, size_t count, size_t size);
void cm_free(cm_instance *instance, void *pointer);

/* Kernels: sizes, then the hooks the runtime calls. `refresh` brings the outputs up to
 * date after a change of variables in initialization mode or between steps. */
size_t cm_static_modal_state_length(const cm_static_modal *model);
size_t cm_static_modal_workspace_length(const cm_static_modal *model);
void cm_static_modal_prepare(cm_instance *instance);
fmi2Status cm_static_modal_refresh(cm_instance *instance);
fmi2Status cm_static_modal_do_step(cm_instance *instance, double step);

size_t cm_newmark_modal_state_length(const cm_newmark_modal *model);
size_t cm_newmark_modal_workspace_length(const cm_newmark_modal *model);
void cm_newmark_modal_prepare(cm_instance *instance);
void cm_newmark_modal_reset(cm_instance *instance);
fmi2Status cm_newmark_modal_refresh(cm_instance *instance);
fmi2Status cm_newmark_modal_do_step(cm_instance *instance, double step);

#endif
