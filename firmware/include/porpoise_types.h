/*
 * Types shared by the firmware's modules: the status of an init.
 */
#ifndef PORPOISE_TYPES_H
#define PORPOISE_TYPES_H

#include <stdint.h>

/* Result of an init: anything but PORPOISE_OK leaves the instance refusing to run. */
typedef enum {
    PORPOISE_OK = 0,
    PORPOISE_E_NULL = 1,       /* a NULL pointer was passed */
    PORPOISE_E_CAL_FORMAT = 2, /* the calibration's layout version is not this code's */
    PORPOISE_E_CAL_CRC = 3,    /* its CRC-32 does not match its tables */
    PORPOISE_E_CAL_RANGE = 4,  /* a format or limit outside what the step relies on */
    PORPOISE_E_LIMITS = 5,     /* a supervisor limit below 1 or beyond its type */
    PORPOISE_E_SCHED = 6       /* a schedule's grid or tables do not interpolate */
} porpoise_status_t;

#endif /* PORPOISE_TYPES_H */
