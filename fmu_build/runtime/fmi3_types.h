/* The FMI 3.0 type of each model variable, for fmi3_api.c.
 *
 * The runtime stores a variable as a real or an integer (cogmech_model.h); FMI 3.0 declares
 * some integers as Booleans or Enumerations (the controller's switches). The generated
 * fmi3_types.c holds one entry per variable, in value-reference order; the FMI 2.0 FMUs
 * have no such table. */
#ifndef COGMECH_FMI3_TYPES_H
#define COGMECH_FMI3_TYPES_H

typedef enum { CM3_FLOAT64, CM3_INT32, CM3_BOOLEAN, CM3_ENUMERATION } cm_fmi3_type;

extern const unsigned char cm_fmi3_types[]; /* generated: fmi3_types.c, one cm_fmi3_type per variable */

#endif
