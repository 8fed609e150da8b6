/* status.c - human-readable status codes. */
#include "sfm_status.h"

const char *sfm_status_str(sfm_status_t s)
{
    switch (s) {
    case SFM_OK: return "ok";
    case SFM_E_ARG: return "invalid argument";
    case SFM_E_FULL: return "fixed-size table full";
    case SFM_E_NUMERIC: return "numeric failure (non-finite or not positive definite)";
    case SFM_E_STATE: return "call not valid in this state";
    case SFM_E_NOTFOUND: return "not found";
    case SFM_E_TIME: return "timestamps not strictly increasing";
    case SFM_E_PARSE: return "malformed input";
    case SFM_E_IO: return "input/output error";
    }
    return "unknown status";
}
