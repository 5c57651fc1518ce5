/* Logging through the master's logger callback, by category: logStatusError (errors,
 * on unless the master turns it off) and logCalls (a trace of the calls, when logging
 * is on). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "cogmech_model.h"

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

void cm_log_error(cm_instance *instance, const char *format, va_list args) {
    if (instance->log_errors) emit(instance, fmi2Error, "logStatusError", format, args);
}

void cm_log_call(cm_instance *instance, const char *format, ...) {
    va_list args;
    if (!instance->logging_on || !instance->log_calls) return;
    va_start(args, format);
    emit(instance, fmi2OK, "logCalls", format, args);
    va_end(args);
}

const char *cm_number(char *buffer, size_t size, double value) {
    snprintf(buffer, size, "%.15g", value);
    if (strtod(buffer, NULL) != value) snprintf(buffer, size, "%.17g", value);
    return buffer;
}
