/* The fmi2CallbackLogger the test masters give their FMUs: every message to stderr. */
#ifndef COGMECH_TESTS_STDERR_LOGGER_H
#define COGMECH_TESTS_STDERR_LOGGER_H

#include <stdarg.h>
#include <stdio.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)environment;
    fprintf(stderr, "[%s] %s (status %d): ", category, instance, (int)status);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

#endif
