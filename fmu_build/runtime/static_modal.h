/* The static modal kernel's data (fmu_build/rom.py, StaticModalROM): a linear structure
 * under a movable, uniformly distributed patch load, one modal basis per support.
 * Row-major arrays; the slots are indices in the instance's real or integer values. */
#ifndef COGMECH_STATIC_MODAL_H
#define COGMECH_STATIC_MODAL_H

#include "cogmech_model.h"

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

extern const cm_kernel cm_static_modal_kernel;

#endif
