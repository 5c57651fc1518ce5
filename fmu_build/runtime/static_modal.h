/* The static modal kernel's data (fmu_build/rom.py, StaticModalROM): a linear structure
 * under its own weight and a movable, uniformly distributed patch load, one modal basis
 * per support.
 * Row-major arrays; the slots are indices in the instance's real or integer values. */
#ifndef COGMECH_STATIC_MODAL_H
#define COGMECH_STATIC_MODAL_H

#include "cogmech_model.h"
#include "sensor_noise.h"

typedef struct {
    int n_supports, n_modes, n_outputs, n_breakpoints;
    const double *omega2;             /* (S, n) rad^2/s^2 */
    const double *output_matrix;      /* (S, m, n) */
    const double *load_breakpoints;   /* (K,) m */
    const double *modal_load_density; /* (S, n, K) 1/m per N */
    const double *self_weight_response; /* (S, m) outputs per m/s^2 of gravity, at the reference modulus */
    double patch_length;              /* m */
    double load_gravity;              /* m/s^2: the patch force is mass * load_gravity */
    double reference_young_modulus;   /* Pa, the modulus the ROM was built with */
    /* real slots */
    int slot_mass_position, slot_mass, slot_young_modulus, slot_gravity, slot_first_output;
    /* integer slots */
    int slot_support;
    cm_sensor_noise noise; /* the outputs' noise (off at its start value) */
} cm_static_modal;

extern const cm_kernel cm_static_modal_kernel;

#endif
