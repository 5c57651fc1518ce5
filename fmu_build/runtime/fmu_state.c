/* FMU state: get, set, free, serialize and deserialize (FMI 2.0, section 2.1.8).
 *
 * Everything that evolves in an instance (FMI state, time, variable values, the kernel's
 * u, v, a) lives in one contiguous block, so a snapshot is a copy of that block and
 * restoring it reproduces a trajectory bit for bit. Derived data (factorised matrices)
 * is rebuilt from the restored values when needed.
 *
 * Serialized form (native byte order; a state moves between instances of the same FMU
 * on the same platform):
 *     8 bytes  "CGMSTAT1"
 *     40 bytes GUID of the FMU, zero padded
 *     8 bytes  block size in bytes (uint64)
 *     block */
#include <stdint.h>
#include <string.h>

#include "cogmech_model.h"

#define CM_SNAPSHOT_MAGIC 0x434d5354u /* "CMST" */
#define CM_SERIAL_MAGIC "CGMSTAT1"
#define CM_SERIAL_GUID_BYTES 40
#define CM_SERIAL_HEADER_BYTES (8 + CM_SERIAL_GUID_BYTES + 8)
#define CM_KNOWN_STATES                                                                                 \
    (CM_INSTANTIATED | CM_INITIALIZATION_MODE | CM_STEP_COMPLETE | CM_STEP_FAILED | CM_STEP_CANCELED | \
     CM_TERMINATED | CM_ERROR)

typedef struct {
    unsigned int magic;
    const cm_model *model;
    size_t size;
    double bytes[1]; /* the block, `size` bytes, double-aligned */
} cm_snapshot;

static cm_snapshot *new_snapshot(cm_instance *instance) {
    size_t doubles = (instance->block_size + sizeof(double) - 1) / sizeof(double);
    cm_snapshot *snapshot = (cm_snapshot *)cm_allocate(instance, 1, sizeof(cm_snapshot) + doubles * sizeof(double));
    if (!snapshot) return NULL;
    snapshot->magic = CM_SNAPSHOT_MAGIC;
    snapshot->model = instance->model;
    snapshot->size = instance->block_size;
    return snapshot;
}

/* Whether `state` is a snapshot of an instance of this FMU; logs and fails otherwise. */
static int valid_snapshot(cm_instance *instance, cm_call call, const cm_snapshot *snapshot) {
    if (!snapshot) {
        cm_fail(instance, "%s: FMUstate is NULL", cm_call_name(call));
        return 0;
    }
    if (snapshot->magic != CM_SNAPSHOT_MAGIC || snapshot->model != instance->model ||
        snapshot->size != instance->block_size) {
        cm_fail(instance, "%s: FMUstate was not made by fmi2GetFMUstate of FMU '%s'", cm_call_name(call),
                instance->model->model_identifier);
        return 0;
    }
    return 1;
}

/* The snapshot a get or deserialize writes into: the master's own (`*FMUstate`, which must
 * be one of this FMU's) or a new one; NULL after logging the error otherwise. */
static cm_snapshot *snapshot_to_fill(cm_instance *instance, cm_call call, fmi2FMUstate *FMUstate) {
    cm_snapshot *snapshot = (cm_snapshot *)*FMUstate;
    if (snapshot) return valid_snapshot(instance, call, snapshot) ? snapshot : NULL;
    snapshot = new_snapshot(instance);
    if (!snapshot) cm_fail(instance, "%s: out of memory", cm_call_name(call));
    return snapshot;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    cm_instance *instance = cm_begin(c, CM_GET_FMU_STATE);
    cm_snapshot *snapshot;
    if (!instance) return fmi2Error;
    if (!FMUstate) return cm_fail(instance, "fmi2GetFMUstate: FMUstate is NULL");
    snapshot = snapshot_to_fill(instance, CM_GET_FMU_STATE, FMUstate);
    if (!snapshot) return fmi2Error;
    memcpy(snapshot->bytes, instance->block, instance->block_size);
    *FMUstate = snapshot;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    cm_instance *instance = cm_begin(c, CM_SET_FMU_STATE);
    cm_snapshot *snapshot = (cm_snapshot *)FMUstate;
    if (!instance) return fmi2Error;
    if (!valid_snapshot(instance, CM_SET_FMU_STATE, snapshot)) return fmi2Error;
    memcpy(instance->block, snapshot->bytes, instance->block_size);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    cm_instance *instance = cm_begin(c, CM_FREE_FMU_STATE);
    if (!instance) return fmi2Error;
    if (!FMUstate) return cm_fail(instance, "fmi2FreeFMUstate: FMUstate is NULL");
    if (!*FMUstate) return fmi2OK;
    if (!valid_snapshot(instance, CM_FREE_FMU_STATE, (cm_snapshot *)*FMUstate)) return fmi2Error;
    ((cm_snapshot *)*FMUstate)->magic = 0;
    cm_free(instance, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    cm_instance *instance = cm_begin(c, CM_SERIALIZED_FMU_STATE_SIZE);
    if (!instance) return fmi2Error;
    if (!valid_snapshot(instance, CM_SERIALIZED_FMU_STATE_SIZE, (cm_snapshot *)FMUstate)) return fmi2Error;
    if (!size) return cm_fail(instance, "fmi2SerializedFMUstateSize: size is NULL");
    *size = CM_SERIAL_HEADER_BYTES + instance->block_size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    cm_instance *instance = cm_begin(c, CM_SERIALIZE_FMU_STATE);
    cm_snapshot *snapshot = (cm_snapshot *)FMUstate;
    char guid[CM_SERIAL_GUID_BYTES];
    uint64_t block_size;
    if (!instance) return fmi2Error;
    if (!valid_snapshot(instance, CM_SERIALIZE_FMU_STATE, snapshot)) return fmi2Error;
    if (!serializedState) return cm_fail(instance, "fmi2SerializeFMUstate: serializedState is NULL");
    if (size < CM_SERIAL_HEADER_BYTES + snapshot->size)
        return cm_fail(instance, "fmi2SerializeFMUstate: buffer of %lu bytes is smaller than the %lu bytes needed",
                       (unsigned long)size, (unsigned long)(CM_SERIAL_HEADER_BYTES + snapshot->size));
    memset(guid, 0, sizeof guid);
    strncpy(guid, instance->model->guid, sizeof guid - 1);
    block_size = (uint64_t)snapshot->size;
    memcpy(serializedState, CM_SERIAL_MAGIC, 8);
    memcpy(serializedState + 8, guid, CM_SERIAL_GUID_BYTES);
    memcpy(serializedState + 8 + CM_SERIAL_GUID_BYTES, &block_size, 8);
    memcpy(serializedState + CM_SERIAL_HEADER_BYTES, snapshot->bytes, snapshot->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    cm_instance *instance = cm_begin(c, CM_DESERIALIZE_FMU_STATE);
    char guid[CM_SERIAL_GUID_BYTES];
    uint64_t block_size;
    cm_snapshot *snapshot;
    cm_header header;
    if (!instance) return fmi2Error;
    if (!serializedState || !FMUstate)
        return cm_fail(instance, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
    if (size < CM_SERIAL_HEADER_BYTES || memcmp(serializedState, CM_SERIAL_MAGIC, 8) != 0)
        return cm_fail(instance, "fmi2DeSerializeFMUstate: the bytes are not a serialized cogmech FMU state");
    memcpy(guid, serializedState + 8, CM_SERIAL_GUID_BYTES);
    guid[CM_SERIAL_GUID_BYTES - 1] = '\0';
    if (strcmp(guid, instance->model->guid) != 0)
        return cm_fail(instance, "fmi2DeSerializeFMUstate: the state is of the FMU with GUID %s, not of '%s' (GUID %s)",
                       guid, instance->model->model_identifier, instance->model->guid);
    memcpy(&block_size, serializedState + 8 + CM_SERIAL_GUID_BYTES, 8);
    if (block_size != (uint64_t)instance->block_size || size != CM_SERIAL_HEADER_BYTES + instance->block_size)
        return cm_fail(instance, "fmi2DeSerializeFMUstate: %lu bytes given, %lu expected", (unsigned long)size,
                       (unsigned long)(CM_SERIAL_HEADER_BYTES + instance->block_size));
    memcpy(&header, serializedState + CM_SERIAL_HEADER_BYTES, sizeof header);
    if (!(header.mode & CM_KNOWN_STATES) || (header.mode & (header.mode - 1)))
        return cm_fail(instance, "fmi2DeSerializeFMUstate: the state holds an unknown FMI state %d", header.mode);
    snapshot = snapshot_to_fill(instance, CM_DESERIALIZE_FMU_STATE, FMUstate);
    if (!snapshot) return fmi2Error;
    memcpy(snapshot->bytes, serializedState + CM_SERIAL_HEADER_BYTES, instance->block_size);
    *FMUstate = snapshot;
    return fmi2OK;
}
