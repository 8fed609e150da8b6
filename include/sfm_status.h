/* sfm_status.h - status codes returned by every fallible core function.
 * The core never exits, never longjmps: it returns one of these. */
#ifndef SFM_STATUS_H
#define SFM_STATUS_H

typedef enum {
    SFM_OK = 0,
    SFM_E_ARG = -1,        /* invalid argument (NULL, out of range) */
    SFM_E_FULL = -2,       /* a fixed-size table is full */
    SFM_E_NUMERIC = -3,    /* non-finite value or a matrix not positive definite */
    SFM_E_STATE = -4,      /* call not valid in the current state */
    SFM_E_NOTFOUND = -5,   /* id not present */
    SFM_E_TIME = -6,       /* timestamps not strictly increasing */
    SFM_E_PARSE = -7,      /* malformed input (platform parsers) */
    SFM_E_IO = -8          /* file or device error (platform only) */
} sfm_status_t;

const char *sfm_status_str(sfm_status_t s);

#endif
