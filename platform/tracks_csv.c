/* tracks_csv.c - streaming reader of feature-track CSV files.
 *
 * Platform code: stdio only, no heap. See include/sfm_tracks_csv.h for the
 * format and the error conventions.
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sfm_tracks_csv.h"

#if defined(__GNUC__)
#define TC_PRINTF(fmt_idx, arg_idx) __attribute__((format(printf, fmt_idx, arg_idx)))
#else
#define TC_PRINTF(fmt_idx, arg_idx)
#endif

#define TC_HEADER "frame,t,id,u,v"
#define TC_NCOL 5
/* Longest field echoed back in an error message. */
#define TC_ECHO_MAX 40

enum { TC_CLOSED = 0, TC_READING = 1, TC_END = 2, TC_FAILED = 3 };

static const char *const tc_col[TC_NCOL] = { "frame", "t", "id", "u", "v" };

/* ---- error reporting --------------------------------------------------- */

static void tc_one_line(char *s)
{
    for (; *s != '\0'; ++s) {
        if ((unsigned char)*s < 0x20 || (unsigned char)*s == 0x7f) {
            *s = ' ';
        }
    }
}

static void tc_vmsg(char *err, size_t errlen, const char *path, unsigned long line,
                    const char *fmt, va_list ap)
{
    int n;

    if (err == NULL || errlen == 0) {
        return;
    }
    if (line > 0) {
        n = snprintf(err, errlen, "%s:%lu: ", path, line);
    } else {
        n = snprintf(err, errlen, "%s: ", path);
    }
    if (n >= 0 && (size_t)n < errlen) {
        (void)vsnprintf(err + n, errlen - (size_t)n, fmt, ap);
    }
    tc_one_line(err);
}

static void tc_msg(char *err, size_t errlen, const char *path, unsigned long line,
                   const char *fmt, ...) TC_PRINTF(5, 6);
static void tc_msg(char *err, size_t errlen, const char *path, unsigned long line,
                   const char *fmt, ...)
{
    va_list ap;

    va_start(ap, fmt);
    tc_vmsg(err, errlen, path, line, fmt, ap);
    va_end(ap);
}

/* Record the failure in the reader (errors are final) and format err. */
static sfm_status_t tc_fail(sfm_tracks_reader_t *r, sfm_status_t st, unsigned long line,
                            char *err, size_t errlen, const char *fmt, ...) TC_PRINTF(6, 7);
static sfm_status_t tc_fail(sfm_tracks_reader_t *r, sfm_status_t st, unsigned long line,
                            char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;

    va_start(ap, fmt);
    tc_vmsg(err, errlen, r->path, line, fmt, ap);
    va_end(ap);
    r->state = TC_FAILED;
    return st;
}

/* A field as it may appear in a message: at most TC_ECHO_MAX characters. */
static void tc_echo(const char *s, char out[TC_ECHO_MAX + 4])
{
    size_t n = strlen(s);

    if (n > TC_ECHO_MAX) {
        memcpy(out, s, TC_ECHO_MAX);
        memcpy(out + TC_ECHO_MAX, "...", 4);
    } else {
        memcpy(out, s, n + 1);
    }
}

/* ---- lines ------------------------------------------------------------- */

/* Read one line into r->buf without its line ending.
 * Returns 1 (a line), 0 (end of file, nothing read) or an error status. */
static int tc_read_line(sfm_tracks_reader_t *r, size_t *len, char *err, size_t errlen)
{
    size_t n = 0;
    int c;
    int any = 0;

    for (;;) {
        c = getc(r->f);
        if (c == EOF) {
            break;
        }
        if (!any) {
            any = 1;
            r->line++;
        }
        if (c == '\n') {
            break;
        }
        if (c == '\0') {
            return tc_fail(r, SFM_E_PARSE, r->line, err, errlen, "NUL byte in line");
        }
        /* Room for SFM_TRACKS_LINE_MAX characters and a '\r' before '\n'. */
        if (n >= SFM_TRACKS_LINE_MAX + 1) {
            return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                           "line longer than %d characters", SFM_TRACKS_LINE_MAX);
        }
        r->buf[n++] = (char)c;
    }
    if (c == EOF && ferror(r->f)) {
        return tc_fail(r, SFM_E_IO, r->line + (any ? 0u : 1u), err, errlen, "read error: %s",
                       strerror(errno));
    }
    if (!any) {
        return 0;
    }
    if (n > 0 && r->buf[n - 1] == '\r') {
        n--;
    }
    if (n > SFM_TRACKS_LINE_MAX) {
        return tc_fail(r, SFM_E_PARSE, r->line, err, errlen, "line longer than %d characters",
                       SFM_TRACKS_LINE_MAX);
    }
    r->buf[n] = '\0';
    *len = n;
    return 1;
}

/* ---- fields ------------------------------------------------------------ */

/* Unsigned decimal integer, digits only, value <= maxv. */
static sfm_status_t tc_uint(sfm_tracks_reader_t *r, const char *s, int col, unsigned long long maxv,
                            unsigned long long *out, char *err, size_t errlen)
{
    char echo[TC_ECHO_MAX + 4];
    unsigned long long v = 0;
    const char *p;

    for (p = s; *p != '\0'; ++p) {
        if (*p < '0' || *p > '9') {
            tc_echo(s, echo);
            return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                           "column '%s': expected a non-negative integer, got '%s'", tc_col[col],
                           echo);
        }
    }
    for (p = s; *p != '\0'; ++p) {
        unsigned d = (unsigned)(*p - '0');
        if (v > (maxv - d) / 10u) {
            tc_echo(s, echo);
            return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                           "column '%s': %s out of range (0..%llu)", tc_col[col], echo, maxv);
        }
        v = v * 10u + d;
    }
    *out = v;
    return SFM_OK;
}

/* Finite decimal number. */
static sfm_status_t tc_double(sfm_tracks_reader_t *r, const char *s, int col, double *out,
                              char *err, size_t errlen)
{
    char echo[TC_ECHO_MAX + 4];
    char *end = NULL;
    double v;
    int hex = strchr(s, 'x') != NULL || strchr(s, 'X') != NULL;
    unsigned char c0 = (unsigned char)s[0];

    /* strtod skips leading blanks and accepts hexadecimal: refuse both. */
    if (c0 == ' ' || c0 == '\t' || c0 == '\f' || c0 == '\v' || c0 == '\r' || c0 == '\n') {
        hex = 1;
    }
    errno = 0;
    v = hex ? 0.0 : strtod(s, &end);
    if (hex || end == s || *end != '\0') {
        tc_echo(s, echo);
        return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                       "column '%s': expected a number, got '%s'", tc_col[col], echo);
    }
    if (!isfinite(v)) {
        tc_echo(s, echo);
        return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                       "column '%s': non-finite number '%s'", tc_col[col], echo);
    }
    *out = v;
    return SFM_OK;
}

/* Parse r->buf as a data row. */
static sfm_status_t tc_parse_row(sfm_tracks_reader_t *r, int *frame, double *t, sfm_track_obs_t *o,
                                 char *err, size_t errlen)
{
    char *field[TC_NCOL];
    char *p = r->buf;
    int nf = 0;
    int commas = 0;
    unsigned long long iv;
    sfm_status_t st;
    int c;

    for (char *q = r->buf; *q != '\0'; ++q) {
        commas += *q == ',';
    }
    if (commas != TC_NCOL - 1) {
        return tc_fail(r, SFM_E_PARSE, r->line, err, errlen,
                       "expected %d columns (frame,t,id,u,v), got %d", TC_NCOL, commas + 1);
    }
    field[nf++] = p;
    for (; *p != '\0'; ++p) {
        if (*p == ',') {
            *p = '\0';
            field[nf++] = p + 1;
        }
    }
    for (c = 0; c < TC_NCOL; ++c) {
        if (field[c][0] == '\0') {
            return tc_fail(r, SFM_E_PARSE, r->line, err, errlen, "column '%s': empty field",
                           tc_col[c]);
        }
    }
    st = tc_uint(r, field[0], 0, (unsigned long long)INT_MAX, &iv, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    *frame = (int)iv;
    st = tc_double(r, field[1], 1, t, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    st = tc_uint(r, field[2], 2, (unsigned long long)UINT32_MAX, &iv, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    o->id = (uint32_t)iv;
    st = tc_double(r, field[3], 3, &o->u, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    return tc_double(r, field[4], 4, &o->v, err, errlen);
}

/* Read the next data row into r->next_*. Returns 1 (a row), 0 (end of file)
 * or an error status. Empty lines are skipped if only empty lines follow. */
static int tc_next_row(sfm_tracks_reader_t *r, char *err, size_t errlen)
{
    size_t len = 0;
    int rc;
    sfm_status_t st;

    for (;;) {
        rc = tc_read_line(r, &len, err, errlen);
        if (rc <= 0) {
            return rc;
        }
        if (len == 0) {
            if (r->blank_line == 0) {
                r->blank_line = r->line;
            }
            continue;
        }
        if (r->blank_line != 0) {
            return tc_fail(r, SFM_E_PARSE, r->blank_line, err, errlen, "empty line");
        }
        st = tc_parse_row(r, &r->next_frame, &r->next_t, &r->next_obs, err, errlen);
        if (st != SFM_OK) {
            return st;
        }
        r->next_line = r->line;
        return 1;
    }
}

/* ---- API --------------------------------------------------------------- */

sfm_status_t sfm_tracks_open(sfm_tracks_reader_t *r, const char *path, char *err, size_t errlen)
{
    size_t len = 0;
    size_t plen;
    int rc;
    const char *h;
    char echo[TC_ECHO_MAX + 4];

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (r == NULL || path == NULL) {
        if (r != NULL) {
            memset(r, 0, sizeof *r);
        }
        tc_msg(err, errlen, path != NULL ? path : "(null)", 0, "invalid argument");
        return SFM_E_ARG;
    }
    memset(r, 0, sizeof *r);
    plen = strlen(path);
    if (plen >= sizeof r->path) {
        plen = sizeof r->path - 1;
    }
    memcpy(r->path, path, plen);
    r->path[plen] = '\0';

    errno = 0;
    r->f = fopen(path, "rb");
    if (r->f == NULL) {
        tc_msg(err, errlen, r->path, 0, "cannot open: %s", strerror(errno));
        return SFM_E_IO;
    }
    r->state = TC_READING;
    rc = tc_read_line(r, &len, err, errlen);
    if (rc < 0) {
        sfm_tracks_close(r);
        return (sfm_status_t)rc;
    }
    if (rc == 0) {
        tc_msg(err, errlen, r->path, 1, "empty file, expected the header '" TC_HEADER "'");
        sfm_tracks_close(r);
        return SFM_E_PARSE;
    }
    h = r->buf;
    if ((unsigned char)h[0] == 0xEF && (unsigned char)h[1] == 0xBB && (unsigned char)h[2] == 0xBF) {
        h += 3;
    }
    if (strcmp(h, TC_HEADER) != 0) {
        tc_echo(h, echo);
        tc_one_line(echo);
        tc_msg(err, errlen, r->path, 1, "expected the header '" TC_HEADER "', got '%s'", echo);
        sfm_tracks_close(r);
        return SFM_E_PARSE;
    }
    return SFM_OK;
}

sfm_status_t sfm_tracks_next_frame(sfm_tracks_reader_t *r, int *frame, double *t,
                                   sfm_track_obs_t *obs, int max_obs, int *n_obs, int *eof,
                                   char *err, size_t errlen)
{
    int rc;
    int cur;
    double cur_t;
    int n;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (r == NULL || frame == NULL || t == NULL || obs == NULL || n_obs == NULL || eof == NULL ||
        max_obs < 1) {
        tc_msg(err, errlen, r != NULL ? r->path : "(null)", 0, "invalid argument");
        return SFM_E_ARG;
    }
    if (r->state == TC_END) {
        *frame = -1;
        *t = 0.0;
        *n_obs = 0;
        *eof = 1;
        return SFM_OK;
    }
    if (r->state != TC_READING || r->f == NULL) {
        tc_msg(err, errlen, r->path, 0, "%s",
               r->state == TC_FAILED ? "reader stopped after an earlier error" : "reader not open");
        return SFM_E_STATE;
    }

    if (!r->have_next) {
        rc = tc_next_row(r, err, errlen);
        if (rc < 0) {
            return (sfm_status_t)rc;
        }
        if (rc == 0) {
            r->state = TC_END;
            *frame = -1;
            *t = 0.0;
            *n_obs = 0;
            *eof = 1;
            return SFM_OK;
        }
        r->have_next = 1;
    }

    /* The read-ahead row opens this frame. */
    cur = r->next_frame;
    cur_t = r->next_t;
    if (r->have_prev && !(cur_t > r->prev_t)) {
        return tc_fail(r, SFM_E_TIME, r->next_line, err, errlen,
                       "column 't': frame %d has t = %.9g, not after t = %.9g of frame %d", cur,
                       cur_t, r->prev_t, r->prev_frame);
    }
    obs[0] = r->next_obs;
    n = 1;
    r->have_next = 0;

    for (;;) {
        rc = tc_next_row(r, err, errlen);
        if (rc < 0) {
            return (sfm_status_t)rc;
        }
        if (rc == 0) {
            break;
        }
        if (r->next_frame < cur) {
            return tc_fail(r, SFM_E_PARSE, r->next_line, err, errlen,
                           "column 'frame': frame %d after frame %d (rows of a frame must be "
                           "contiguous and frame numbers strictly increasing)",
                           r->next_frame, cur);
        }
        if (r->next_frame > cur) {
            if (!(r->next_t > cur_t)) {
                return tc_fail(r, SFM_E_TIME, r->next_line, err, errlen,
                               "column 't': frame %d has t = %.9g, not after t = %.9g of frame %d",
                               r->next_frame, r->next_t, cur_t, cur);
            }
            r->have_next = 1;
            break;
        }
        if (r->next_t != cur_t) {
            return tc_fail(r, SFM_E_TIME, r->next_line, err, errlen,
                           "column 't': t = %.9g differs from t = %.9g earlier in frame %d",
                           r->next_t, cur_t, cur);
        }
        for (int i = 0; i < n; ++i) {
            if (obs[i].id == r->next_obs.id) {
                return tc_fail(r, SFM_E_PARSE, r->next_line, err, errlen,
                               "column 'id': duplicate id %lu in frame %d",
                               (unsigned long)r->next_obs.id, cur);
            }
        }
        if (n >= max_obs) {
            return tc_fail(r, SFM_E_PARSE, r->next_line, err, errlen,
                           "frame %d has more than %d observations", cur, max_obs);
        }
        obs[n++] = r->next_obs;
    }
    if (rc == 0) {
        r->state = TC_END;
    }
    r->have_prev = 1;
    r->prev_frame = cur;
    r->prev_t = cur_t;
    *frame = cur;
    *t = cur_t;
    *n_obs = n;
    *eof = 0;
    return SFM_OK;
}

unsigned long sfm_tracks_line(const sfm_tracks_reader_t *r)
{
    return r != NULL ? r->line : 0;
}

void sfm_tracks_close(sfm_tracks_reader_t *r)
{
    if (r == NULL) {
        return;
    }
    if (r->f != NULL) {
        (void)fclose(r->f);
        r->f = NULL;
    }
    r->state = TC_CLOSED;
    r->have_next = 0;
}
