/* camera_yaml.c - load / write camera calibration YAML files with libyaml.
 *
 * Platform code: uses stdio and libyaml's document API (yaml_parser_load),
 * which allocates. See include/sfm_camera_yaml.h for the accepted formats.
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <yaml.h>

#include "sfm_camera_yaml.h"
#include "sfm_config.h"
#include "sfm_so3.h"

#if defined(__GNUC__)
#define CY_PRINTF(fmt_idx, arg_idx) __attribute__((format(printf, fmt_idx, arg_idx)))
#else
#define CY_PRINTF(fmt_idx, arg_idx)
#endif

/* Longest scalar echoed back in an error message. */
#define CY_ECHO_MAX 40

typedef struct {
    const char *path;
    char *err;
    size_t errlen;
    yaml_document_t *doc;
} cy_ctx_t;

/* ---- error reporting --------------------------------------------------- */

/* Replace control characters so the message stays on one line. */
static void cy_one_line(char *s)
{
    for (; *s != '\0'; ++s) {
        if ((unsigned char)*s < 0x20 || (unsigned char)*s == 0x7f) {
            *s = ' ';
        }
    }
}

static void cy_msg(char *err, size_t errlen, const char *path, size_t line,
                   const char *fmt, va_list ap)
{
    int n;

    if (err == NULL || errlen == 0) {
        return;
    }
    if (line > 0) {
        n = snprintf(err, errlen, "%s:%zu: ", path, line);
    } else {
        n = snprintf(err, errlen, "%s: ", path);
    }
    if (n >= 0 && (size_t)n < errlen) {
        (void)vsnprintf(err + n, errlen - (size_t)n, fmt, ap);
    }
    cy_one_line(err);
}

static void cy_err_at(char *err, size_t errlen, const char *path, size_t line,
                      const char *fmt, ...) CY_PRINTF(5, 6);
static void cy_err_at(char *err, size_t errlen, const char *path, size_t line,
                      const char *fmt, ...)
{
    va_list ap;

    va_start(ap, fmt);
    cy_msg(err, errlen, path, line, fmt, ap);
    va_end(ap);
}

/* Error at a node's start line (1-based); returns SFM_E_PARSE. */
static sfm_status_t cy_fail(const cy_ctx_t *C, const yaml_node_t *n,
                            const char *fmt, ...) CY_PRINTF(3, 4);
static sfm_status_t cy_fail(const cy_ctx_t *C, const yaml_node_t *n,
                            const char *fmt, ...)
{
    va_list ap;
    size_t line = (n != NULL) ? n->start_mark.line + 1 : 0;

    va_start(ap, fmt);
    cy_msg(C->err, C->errlen, C->path, line, fmt, ap);
    va_end(ap);
    return SFM_E_PARSE;
}

/* A short printable copy of a scalar for messages. */
static const char *cy_echo(const yaml_node_t *n, char buf[CY_ECHO_MAX + 4])
{
    size_t len;

    if (n == NULL || n->type != YAML_SCALAR_NODE) {
        buf[0] = '\0';
        return buf;
    }
    len = n->data.scalar.length;
    if (len > CY_ECHO_MAX) {
        memcpy(buf, n->data.scalar.value, CY_ECHO_MAX);
        memcpy(buf + CY_ECHO_MAX, "...", 4);
    } else {
        memcpy(buf, n->data.scalar.value, len);
        buf[len] = '\0';
    }
    cy_one_line(buf);
    return buf;
}

/* "a mapping", "a sequence", "string 'abc'", "nothing" - for messages. */
static const char *cy_kind(const yaml_node_t *n, char buf[CY_ECHO_MAX + 32])
{
    char e[CY_ECHO_MAX + 4];

    if (n == NULL) {
        return "nothing";
    }
    switch (n->type) {
    case YAML_MAPPING_NODE:
        return "a mapping";
    case YAML_SEQUENCE_NODE:
        return "a sequence";
    case YAML_SCALAR_NODE:
        if (n->data.scalar.length == 0 && n->data.scalar.style == YAML_PLAIN_SCALAR_STYLE) {
            return "nothing";
        }
        (void)snprintf(buf, CY_ECHO_MAX + 32, "%s'%s'",
                       n->data.scalar.style == YAML_PLAIN_SCALAR_STYLE ? "" : "quoted string ",
                       cy_echo(n, e));
        return buf;
    case YAML_NO_NODE:
    default:
        return "nothing";
    }
}

/* ---- node access ------------------------------------------------------- */

static int cy_scalar_is(const yaml_node_t *n, const char *s)
{
    size_t len = strlen(s);

    return n != NULL && n->type == YAML_SCALAR_NODE && n->data.scalar.length == len &&
           memcmp(n->data.scalar.value, s, len) == 0;
}

static size_t cy_map_size(const yaml_node_t *map)
{
    return (size_t)(map->data.mapping.pairs.top - map->data.mapping.pairs.start);
}

static size_t cy_seq_size(const yaml_node_t *seq)
{
    return (size_t)(seq->data.sequence.items.top - seq->data.sequence.items.start);
}

/* Value of key in map (NULL if absent); *key_out gets the key node. */
static yaml_node_t *cy_map_get(const cy_ctx_t *C, const yaml_node_t *map, const char *key,
                               yaml_node_t **key_out)
{
    size_t i;
    size_t n = cy_map_size(map);

    for (i = 0; i < n; ++i) {
        const yaml_node_pair_t *p = &map->data.mapping.pairs.start[i];
        yaml_node_t *k = yaml_document_get_node(C->doc, p->key);

        if (cy_scalar_is(k, key)) {
            if (key_out != NULL) {
                *key_out = k;
            }
            return yaml_document_get_node(C->doc, p->value);
        }
    }
    if (key_out != NULL) {
        *key_out = NULL;
    }
    return NULL;
}

/* Every key must be a scalar, appear once, and (when allowed != NULL) be one
 * of the NULL-terminated list. prefix names the mapping in messages. */
static sfm_status_t cy_check_keys(const cy_ctx_t *C, const yaml_node_t *map,
                                  const char *prefix, const char *const *allowed)
{
    size_t i;
    size_t j;
    size_t n = cy_map_size(map);
    char e[CY_ECHO_MAX + 4];
    char kb[CY_ECHO_MAX + 32];

    for (i = 0; i < n; ++i) {
        const yaml_node_t *k = yaml_document_get_node(C->doc, map->data.mapping.pairs.start[i].key);

        if (k == NULL || k->type != YAML_SCALAR_NODE) {
            return cy_fail(C, k, "%s%skey must be a plain string, got %s", prefix,
                           prefix[0] != '\0' ? ": " : "", cy_kind(k, kb));
        }
        for (j = 0; j < i; ++j) {
            const yaml_node_t *k2 =
                yaml_document_get_node(C->doc, map->data.mapping.pairs.start[j].key);

            if (k2 != NULL && k2->type == YAML_SCALAR_NODE &&
                k2->data.scalar.length == k->data.scalar.length &&
                memcmp(k2->data.scalar.value, k->data.scalar.value, k->data.scalar.length) == 0) {
                return cy_fail(C, k, "%s%s%s: duplicate key (first on line %zu)", prefix,
                               prefix[0] != '\0' ? "." : "", cy_echo(k, e),
                               k2->start_mark.line + 1);
            }
        }
        if (allowed != NULL) {
            size_t a;
            int found = 0;

            for (a = 0; allowed[a] != NULL; ++a) {
                if (cy_scalar_is(k, allowed[a])) {
                    found = 1;
                    break;
                }
            }
            if (!found) {
                return cy_fail(C, k, "%s%s%s: unknown key", prefix,
                               prefix[0] != '\0' ? "." : "", cy_echo(k, e));
            }
        }
    }
    return SFM_OK;
}

/* Plain decimal number: [+-]? (d+ (. d*)? | . d+) ([eE] [+-]? d+)? */
static int cy_is_decimal(const char *s, size_t len, int integer_only)
{
    size_t i = 0;
    size_t digits = 0;

    if (i < len && (s[i] == '+' || s[i] == '-')) {
        ++i;
    }
    while (i < len && s[i] >= '0' && s[i] <= '9') {
        ++i;
        ++digits;
    }
    if (integer_only) {
        return digits > 0 && i == len;
    }
    if (i < len && s[i] == '.') {
        ++i;
        while (i < len && s[i] >= '0' && s[i] <= '9') {
            ++i;
            ++digits;
        }
    }
    if (digits == 0) {
        return 0;
    }
    if (i < len && (s[i] == 'e' || s[i] == 'E')) {
        size_t ed = 0;

        ++i;
        if (i < len && (s[i] == '+' || s[i] == '-')) {
            ++i;
        }
        while (i < len && s[i] >= '0' && s[i] <= '9') {
            ++i;
            ++ed;
        }
        if (ed == 0) {
            return 0;
        }
    }
    return i == len;
}

static sfm_status_t cy_number(const cy_ctx_t *C, const yaml_node_t *n, const char *name,
                              double *out)
{
    char kb[CY_ECHO_MAX + 32];
    const char *s;
    char *end;
    double d;

    if (n == NULL || n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE ||
        !cy_is_decimal((const char *)n->data.scalar.value, n->data.scalar.length, 0)) {
        return cy_fail(C, n, "%s: expected a number, got %s", name, cy_kind(n, kb));
    }
    s = (const char *)n->data.scalar.value; /* libyaml NUL-terminates scalars */
    errno = 0;
    d = strtod(s, &end);
    if (end != s + n->data.scalar.length || !isfinite(d)) {
        return cy_fail(C, n, "%s: number %s out of range", name, cy_kind(n, kb));
    }
    *out = d;
    return SFM_OK;
}

/* An integer >= min_v (min_v is 0 or 1). */
static sfm_status_t cy_int(const cy_ctx_t *C, const yaml_node_t *n, const char *name, long min_v,
                           int *out)
{
    char kb[CY_ECHO_MAX + 32];
    const char *what = (min_v > 0) ? "a positive integer" : "a non-negative integer";
    const char *s;
    char *end;
    long v;

    if (n == NULL || n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE ||
        !cy_is_decimal((const char *)n->data.scalar.value, n->data.scalar.length, 1)) {
        return cy_fail(C, n, "%s: expected %s, got %s", name, what, cy_kind(n, kb));
    }
    s = (const char *)n->data.scalar.value;
    errno = 0;
    v = strtol(s, &end, 10);
    if (errno != 0 || end != s + n->data.scalar.length || v < min_v || v > INT_MAX) {
        return cy_fail(C, n, "%s: expected %s, got %s", name, what, cy_kind(n, kb));
    }
    *out = (int)v;
    return SFM_OK;
}

static sfm_status_t cy_pos_int(const cy_ctx_t *C, const yaml_node_t *n, const char *name,
                               int *out)
{
    return cy_int(C, n, name, 1, out);
}

/* A sequence of between min_n and max_n numbers. */
static sfm_status_t cy_numbers(const cy_ctx_t *C, const yaml_node_t *n, const char *name,
                               double *out, size_t min_n, size_t max_n, size_t *count)
{
    char kb[CY_ECHO_MAX + 32];
    char ename[96];
    size_t i;
    size_t cnt;

    if (n == NULL || n->type != YAML_SEQUENCE_NODE) {
        if (min_n == max_n) {
            return cy_fail(C, n, "%s: expected a sequence of %zu numbers, got %s", name, min_n,
                           cy_kind(n, kb));
        }
        return cy_fail(C, n, "%s: expected a sequence of %zu to %zu numbers, got %s", name,
                       min_n, max_n, cy_kind(n, kb));
    }
    cnt = cy_seq_size(n);
    if (cnt < min_n || cnt > max_n) {
        if (min_n == max_n) {
            return cy_fail(C, n, "%s: expected %zu numbers, got %zu", name, min_n, cnt);
        }
        if (max_n == min_n + 1) {
            return cy_fail(C, n, "%s: expected %zu or %zu numbers, got %zu", name, min_n, max_n,
                           cnt);
        }
        return cy_fail(C, n, "%s: expected %zu to %zu numbers, got %zu", name, min_n, max_n, cnt);
    }
    for (i = 0; i < cnt; ++i) {
        const yaml_node_t *it = yaml_document_get_node(C->doc, n->data.sequence.items.start[i]);
        sfm_status_t st;

        (void)snprintf(ename, sizeof ename, "%s[%zu]", name, i);
        st = cy_number(C, it, ename, &out[i]);
        if (st != SFM_OK) {
            return st;
        }
    }
    *count = cnt;
    return SFM_OK;
}

/* A sequence of exactly cnt positive integers. */
static sfm_status_t cy_pos_ints(const cy_ctx_t *C, const yaml_node_t *n, const char *name,
                                int *out, size_t cnt)
{
    char kb[CY_ECHO_MAX + 32];
    char ename[96];
    size_t i;

    if (n == NULL || n->type != YAML_SEQUENCE_NODE) {
        return cy_fail(C, n, "%s: expected a sequence of %zu integers, got %s", name, cnt,
                       cy_kind(n, kb));
    }
    if (cy_seq_size(n) != cnt) {
        return cy_fail(C, n, "%s: expected %zu integers, got %zu", name, cnt, cy_seq_size(n));
    }
    for (i = 0; i < cnt; ++i) {
        const yaml_node_t *it = yaml_document_get_node(C->doc, n->data.sequence.items.start[i]);
        sfm_status_t st;

        (void)snprintf(ename, sizeof ename, "%s[%zu]", name, i);
        st = cy_pos_int(C, it, ename, &out[i]);
        if (st != SFM_OK) {
            return st;
        }
    }
    return SFM_OK;
}

static sfm_status_t cy_string(const cy_ctx_t *C, const yaml_node_t *n, const char *name)
{
    char kb[CY_ECHO_MAX + 32];

    if (n == NULL || n->type != YAML_SCALAR_NODE) {
        return cy_fail(C, n, "%s: expected a string, got %s", name, cy_kind(n, kb));
    }
    return SFM_OK;
}

/* Missing required key: reported at the line of the parent (where_line is
 * the 1-based line of the parent key, or of the mapping itself). */
static sfm_status_t cy_missing(const cy_ctx_t *C, size_t where_line, const char *prefix,
                               const char *key)
{
    cy_err_at(C->err, C->errlen, C->path, where_line, "%s%s%s: missing required key", prefix,
              prefix[0] != '\0' ? "." : "", key);
    return SFM_E_PARSE;
}

static yaml_node_t *cy_require(const cy_ctx_t *C, const yaml_node_t *map, size_t where_line,
                               const char *prefix, const char *key, sfm_status_t *st)
{
    yaml_node_t *v = cy_map_get(C, map, key, NULL);

    if (v == NULL) {
        *st = cy_missing(C, where_line, prefix, key);
    } else {
        *st = SFM_OK;
    }
    return v;
}

/* resolution [w, h] and intrinsics [fu, fv, cu, cv] (EuRoC, Kalibr). */
static void cam_set_pinhole(sfm_camera_t *cam, const int res[2], const double in[4])
{
    cam->width = res[0];
    cam->height = res[1];
    cam->fx = in[0];
    cam->fy = in[1];
    cam->cx = in[2];
    cam->cy = in[3];
}

/* Four coefficients: radtan's k1 k2 p1 p2 (k3 = 0), or equidistant's k1..k4. */
static void cam_set_dist4(sfm_camera_t *cam, int equidistant, const double d[4])
{
    cam->model = equidistant ? SFM_LENS_EQUIDISTANT : SFM_LENS_PLUMB_BOB;
    cam->k1 = d[0];
    cam->k2 = d[1];
    if (equidistant) {
        cam->k3 = d[2];
        cam->k4 = d[3];
        cam->p1 = cam->p2 = 0.0;
    } else {
        cam->p1 = d[2];
        cam->p2 = d[3];
        cam->k3 = cam->k4 = 0.0;
    }
}

/* ---- ROS camera_info --------------------------------------------------- */

/* A {rows, cols, data} matrix mapping; data holds between min_n and max_n
 * numbers; rows / cols are optional but must match when present (want_rows
 * and want_cols of 0 mean "rows * cols must equal the count"). */
static sfm_status_t cy_ros_matrix(const cy_ctx_t *C, const yaml_node_t *m, const yaml_node_t *key,
                                  const char *name, size_t want_rows, size_t want_cols,
                                  double *out, size_t min_n, size_t max_n, size_t *count,
                                  const yaml_node_t **data_node)
{
    static const char *const keys[] = {"rows", "cols", "data", NULL};
    char kb[CY_ECHO_MAX + 32];
    char sub[96];
    sfm_status_t st;
    const yaml_node_t *rn;
    const yaml_node_t *cn;
    const yaml_node_t *dn;
    int rows = 0;
    int cols = 0;

    if (m == NULL || m->type != YAML_MAPPING_NODE) {
        return cy_fail(C, m, "%s: expected a mapping {rows, cols, data}, got %s", name,
                       cy_kind(m, kb));
    }
    st = cy_check_keys(C, m, name, keys);
    if (st != SFM_OK) {
        return st;
    }
    dn = cy_require(C, m, key->start_mark.line + 1, name, "data", &st);
    if (st != SFM_OK) {
        return st;
    }
    (void)snprintf(sub, sizeof sub, "%s.data", name);
    st = cy_numbers(C, dn, sub, out, min_n, max_n, count);
    if (st != SFM_OK) {
        return st;
    }
    rn = cy_map_get(C, m, "rows", NULL);
    cn = cy_map_get(C, m, "cols", NULL);
    if (rn != NULL) {
        (void)snprintf(sub, sizeof sub, "%s.rows", name);
        st = cy_int(C, rn, sub, 0, &rows);
        if (st != SFM_OK) {
            return st;
        }
        if (want_rows != 0 && (size_t)rows != want_rows) {
            return cy_fail(C, rn, "%s: expected %zu, got %d", sub, want_rows, rows);
        }
    }
    if (cn != NULL) {
        (void)snprintf(sub, sizeof sub, "%s.cols", name);
        st = cy_int(C, cn, sub, 0, &cols);
        if (st != SFM_OK) {
            return st;
        }
        if (want_cols != 0 && (size_t)cols != want_cols) {
            return cy_fail(C, cn, "%s: expected %zu, got %d", sub, want_cols, cols);
        }
    }
    if (rn != NULL && cn != NULL && (size_t)rows * (size_t)cols != *count) {
        return cy_fail(C, dn, "%s.data: rows * cols = %d * %d does not match %zu numbers", name,
                       rows, cols, *count);
    }
    *data_node = dn;
    return SFM_OK;
}

static sfm_status_t cy_load_ros(const cy_ctx_t *C, const yaml_node_t *root, sfm_camera_t *cam)
{
    static const char *const keys[] = {
        "image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
        "distortion_coefficients", "rectification_matrix", "projection_matrix", NULL};
    const size_t root_line = root->start_mark.line + 1;
    char kb[CY_ECHO_MAX + 32];
    sfm_status_t st;
    const yaml_node_t *n;
    yaml_node_t *key;
    const yaml_node_t *dn;
    const yaml_node_t *model;
    double k[9];
    double dist[5];
    size_t cnt;
    int plumb_bob;

    st = cy_check_keys(C, root, "", keys);
    if (st != SFM_OK) {
        return st;
    }

    n = cy_require(C, root, root_line, "", "image_width", &st);
    if (st == SFM_OK) {
        st = cy_pos_int(C, n, "image_width", &cam->width);
    }
    if (st != SFM_OK) {
        return st;
    }
    n = cy_require(C, root, root_line, "", "image_height", &st);
    if (st == SFM_OK) {
        st = cy_pos_int(C, n, "image_height", &cam->height);
    }
    if (st != SFM_OK) {
        return st;
    }
    n = cy_map_get(C, root, "camera_name", NULL);
    if (n != NULL) {
        st = cy_string(C, n, "camera_name");
        if (st != SFM_OK) {
            return st;
        }
    }

    /* camera_matrix */
    n = cy_map_get(C, root, "camera_matrix", &key);
    if (n == NULL) {
        return cy_missing(C, root_line, "", "camera_matrix");
    }
    st = cy_ros_matrix(C, n, key, "camera_matrix", 3, 3, k, 9, 9, &cnt, &dn);
    if (st != SFM_OK) {
        return st;
    }
    if (!(k[0] > 0.0) || !(k[4] > 0.0)) {
        return cy_fail(C, dn, "camera_matrix.data: focal lengths must be positive, got fx=%g fy=%g",
                       k[0], k[4]);
    }
    if (k[1] != 0.0) {
        return cy_fail(C, dn, "camera_matrix.data: nonzero skew %g is not supported", k[1]);
    }
    if (k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0) {
        return cy_fail(C, dn,
                       "camera_matrix.data: expected [fx, 0, cx, 0, fy, cy, 0, 0, 1], got "
                       "[.., .., .., %g, .., .., %g, %g, %g]",
                       k[3], k[6], k[7], k[8]);
    }
    cam->fx = k[0];
    cam->cx = k[2];
    cam->fy = k[4];
    cam->cy = k[5];

    /* distortion */
    model = cy_map_get(C, root, "distortion_model", NULL);
    if (model == NULL) {
        plumb_bob = 0;
    } else if (model->type != YAML_SCALAR_NODE) {
        return cy_fail(C, model, "distortion_model: expected a string, got %s", cy_kind(model, kb));
    } else if (cy_scalar_is(model, "plumb_bob")) {
        plumb_bob = 1;
    } else if (cy_scalar_is(model, "equidistant")) {
        plumb_bob = 2;   /* ROS's fisheye: D = [k1, k2, k3, k4] */
    } else if (cy_scalar_is(model, "none")) {
        plumb_bob = 0;
    } else {
        return cy_fail(C, model, "distortion_model: unknown model %s (expected plumb_bob, equidistant or none)",
                       cy_kind(model, kb));
    }
    memset(dist, 0, sizeof dist);
    n = cy_map_get(C, root, "distortion_coefficients", &key);
    if (plumb_bob == 2) {
        if (n == NULL) {
            return cy_missing(C, model->start_mark.line + 1, "", "distortion_coefficients");
        }
        st = cy_ros_matrix(C, n, key, "distortion_coefficients", 1, 0, dist, 4, 4, &cnt, &dn);
        if (st != SFM_OK) {
            return st;
        }
        cam->model = SFM_LENS_EQUIDISTANT;
        cam->k1 = dist[0];
        cam->k2 = dist[1];
        cam->k3 = dist[2];
        cam->k4 = dist[3];
        cam->p1 = cam->p2 = 0.0;
        return SFM_OK;
    } else if (plumb_bob) {
        if (n == NULL) {
            return cy_missing(C, model->start_mark.line + 1, "", "distortion_coefficients");
        }
        st = cy_ros_matrix(C, n, key, "distortion_coefficients", 1, 0, dist, 4, 5, &cnt, &dn);
        if (st != SFM_OK) {
            return st;
        }
    } else if (n != NULL) {
        size_t i;

        st = cy_ros_matrix(C, n, key, "distortion_coefficients", 0, 0, dist, 0, 5, &cnt, &dn);
        if (st != SFM_OK) {
            return st;
        }
        for (i = 0; i < cnt; ++i) {
            if (dist[i] != 0.0) {
                return cy_fail(C, dn,
                               "distortion_coefficients.data: nonzero coefficients need "
                               "distortion_model: plumb_bob");
            }
        }
    }
    cam->k1 = dist[0];
    cam->k2 = dist[1];
    cam->p1 = dist[2];
    cam->p2 = dist[3];
    cam->k3 = dist[4];
    /* rectification_matrix, projection_matrix: accepted and ignored. */
    return SFM_OK;
}

/* ---- EuRoC sensor.yaml ------------------------------------------------- */

static sfm_status_t cy_load_euroc(const cy_ctx_t *C, const yaml_node_t *root, sfm_camera_t *cam)
{
    const size_t root_line = root->start_mark.line + 1;
    char kb[CY_ECHO_MAX + 32];
    sfm_status_t st;
    const yaml_node_t *n;
    const yaml_node_t *model;
    int res[2];
    double in[4];
    double dist[4];
    size_t cnt;

    st = cy_check_keys(C, root, "", NULL); /* scalar keys, no duplicates */
    if (st != SFM_OK) {
        return st;
    }
    n = cy_map_get(C, root, "sensor_type", NULL);
    if (n != NULL && !cy_scalar_is(n, "camera")) {
        return cy_fail(C, n, "sensor_type: expected camera, got %s", cy_kind(n, kb));
    }
    n = cy_map_get(C, root, "camera_model", NULL);
    if (n != NULL && !cy_scalar_is(n, "pinhole")) {
        return cy_fail(C, n, "camera_model: unsupported model %s (expected pinhole)", cy_kind(n, kb));
    }

    n = cy_require(C, root, root_line, "", "resolution", &st);
    if (st == SFM_OK) {
        st = cy_pos_ints(C, n, "resolution", res, 2);
    }
    if (st != SFM_OK) {
        return st;
    }

    n = cy_require(C, root, root_line, "", "intrinsics", &st);
    if (st == SFM_OK) {
        st = cy_numbers(C, n, "intrinsics", in, 4, 4, &cnt);
    }
    if (st != SFM_OK) {
        return st;
    }
    if (!(in[0] > 0.0) || !(in[1] > 0.0)) {
        return cy_fail(C, n, "intrinsics: focal lengths must be positive, got fu=%g fv=%g",
                       in[0], in[1]);
    }

    model = cy_require(C, root, root_line, "", "distortion_model", &st);
    if (st != SFM_OK) {
        return st;
    }
    const int equi = cy_scalar_is(model, "equidistant");
    if (!equi && !cy_scalar_is(model, "radial-tangential") && !cy_scalar_is(model, "radtan")) {
        return cy_fail(C, model, "distortion_model: unknown model %s (expected radial-tangential or equidistant)",
                       cy_kind(model, kb));
    }
    n = cy_require(C, root, root_line, "", "distortion_coefficients", &st);
    if (st == SFM_OK) {
        st = cy_numbers(C, n, "distortion_coefficients", dist, 4, 4, &cnt);
    }
    if (st != SFM_OK) {
        return st;
    }

    cam_set_pinhole(cam, res, in);
    cam_set_dist4(cam, equi, dist);
    return SFM_OK;
}

/* ---- OpenCV FileStorage (calibration.cpp's output) ---------------------- */

/* An !!opencv-matrix {rows, cols, dt, data}: dt must be a floating type
 * (d or f), rows * cols the count. */
static sfm_status_t cy_cv_matrix(const cy_ctx_t *C, const yaml_node_t *m, const yaml_node_t *key, const char *name,
                                 double *out, size_t min_n, size_t max_n, size_t *count, const yaml_node_t **data_node)
{
    static const char *const keys[] = {"rows", "cols", "dt", "data", NULL};
    char kb[CY_ECHO_MAX + 32];
    char sub[96];
    sfm_status_t st;
    int rows = 0, cols = 0;

    if (m == NULL || m->type != YAML_MAPPING_NODE) {
        return cy_fail(C, m, "%s: expected an !!opencv-matrix {rows, cols, dt, data}, got %s", name, cy_kind(m, kb));
    }
    st = cy_check_keys(C, m, name, keys);
    if (st != SFM_OK) return st;
    const yaml_node_t *dt = cy_map_get(C, m, "dt", NULL);
    if (dt != NULL && !cy_scalar_is(dt, "d") && !cy_scalar_is(dt, "f")) {
        return cy_fail(C, dt, "%s.dt: expected d or f (floating point), got %s", name, cy_kind(dt, kb));
    }
    const yaml_node_t *rn = cy_require(C, m, key->start_mark.line + 1, name, "rows", &st);
    if (st == SFM_OK) { (void)snprintf(sub, sizeof sub, "%s.rows", name); st = cy_int(C, rn, sub, 1, &rows); }
    if (st != SFM_OK) return st;
    const yaml_node_t *cn = cy_require(C, m, key->start_mark.line + 1, name, "cols", &st);
    if (st == SFM_OK) { (void)snprintf(sub, sizeof sub, "%s.cols", name); st = cy_int(C, cn, sub, 1, &cols); }
    if (st != SFM_OK) return st;
    const yaml_node_t *dn = cy_require(C, m, key->start_mark.line + 1, name, "data", &st);
    if (st != SFM_OK) return st;
    (void)snprintf(sub, sizeof sub, "%s.data", name);
    st = cy_numbers(C, dn, sub, out, min_n, max_n, count);
    if (st != SFM_OK) return st;
    if ((size_t)rows * (size_t)cols != *count) {
        return cy_fail(C, dn, "%s.data: rows * cols = %d * %d does not match %zu numbers", name, rows, cols, *count);
    }
    *data_node = dn;
    return SFM_OK;
}

static int cy_is_cv_matrix(const cy_ctx_t *C, const yaml_node_t *n)
{
    if (n == NULL || n->type != YAML_MAPPING_NODE) return 0;
    if (n->tag != NULL && strstr((const char *)n->tag, "opencv-matrix") != NULL) return 1;
    return cy_map_get(C, n, "dt", NULL) != NULL;
}

static sfm_status_t cy_load_opencv(const cy_ctx_t *C, const yaml_node_t *root, sfm_camera_t *cam)
{
    const size_t root_line = root->start_mark.line + 1;
    sfm_status_t st;
    const yaml_node_t *n, *dn;
    yaml_node_t *key;
    double k[9], dist[14];
    size_t cnt;

    /* the sample writes calibration_time, nframes, board_*, flags,
     * avg_reprojection_error, per-view errors, extrinsics and image points
     * beside these: every other key is accepted and ignored */
    st = cy_check_keys(C, root, "", NULL);
    if (st != SFM_OK) return st;
    n = cy_require(C, root, root_line, "", "image_width", &st);
    if (st == SFM_OK) st = cy_pos_int(C, n, "image_width", &cam->width);
    if (st != SFM_OK) return st;
    n = cy_require(C, root, root_line, "", "image_height", &st);
    if (st == SFM_OK) st = cy_pos_int(C, n, "image_height", &cam->height);
    if (st != SFM_OK) return st;
    n = cy_map_get(C, root, "camera_matrix", &key);
    if (n == NULL) return cy_missing(C, root_line, "", "camera_matrix");
    st = cy_cv_matrix(C, n, key, "camera_matrix", k, 9, 9, &cnt, &dn);
    if (st != SFM_OK) return st;
    if (k[1] != 0.0) return cy_fail(C, dn, "camera_matrix.data: nonzero skew %g is not supported", k[1]);
    if (k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0) {
        return cy_fail(C, dn, "camera_matrix.data: expected [fx, 0, cx, 0, fy, cy, 0, 0, 1]");
    }
    cam->fx = k[0];
    cam->cx = k[2];
    cam->fy = k[4];
    cam->cy = k[5];
    memset(dist, 0, sizeof dist);
    n = cy_map_get(C, root, "distortion_coefficients", &key);
    if (n != NULL) {
        /* OpenCV's order k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]: the
         * rational and thin-prism terms are not in this lens model, so they
         * must be zero */
        st = cy_cv_matrix(C, n, key, "distortion_coefficients", dist, 4, 14, &cnt, &dn);
        if (st != SFM_OK) return st;
        if (cnt != 4 && cnt != 5 && cnt != 8 && cnt != 12 && cnt != 14) {
            return cy_fail(C, dn, "distortion_coefficients.data: expected 4, 5, 8, 12 or 14 numbers, got %zu", cnt);
        }
        for (size_t i = 5; i < cnt; i++) {
            if (dist[i] != 0.0) {
                return cy_fail(C, dn, "distortion_coefficients.data[%zu]: %g: OpenCV's rational / thin-prism terms "
                               "(k4..k6, s1..s4, tx, ty) are not supported; calibrate without CALIB_RATIONAL_MODEL",
                               i, dist[i]);
            }
        }
    }
    cam->k1 = dist[0];
    cam->k2 = dist[1];
    cam->p1 = dist[2];
    cam->p2 = dist[3];
    cam->k3 = dist[4];
    return SFM_OK;
}

/* ---- Kalibr camchain.yaml (cam0) ----------------------------------------- */

/* cam0's T_cam_imu: four rows of four numbers, a rigid transform (rotation
 * within SFM_RANGE_ROTATION_TOL, last row 0 0 0 1), X_cam = R X_imu + t. */
static sfm_status_t cy_kalibr_T(const cy_ctx_t *C, const yaml_node_t *n, double T[16])
{
    char kb[CY_ECHO_MAX + 32];
    char name[32];
    size_t cnt;

    if (n == NULL || n->type != YAML_SEQUENCE_NODE || cy_seq_size(n) != 4) {
        return cy_fail(C, n, "cam0.T_cam_imu: expected 4 rows of 4 numbers, got %s", cy_kind(n, kb));
    }
    for (size_t r = 0; r < 4; r++) {
        const yaml_node_t *row = yaml_document_get_node(C->doc, n->data.sequence.items.start[r]);
        (void)snprintf(name, sizeof name, "cam0.T_cam_imu[%zu]", r);
        sfm_status_t st = cy_numbers(C, row, name, T + 4 * r, 4, 4, &cnt);
        if (st != SFM_OK) return st;
    }
    if (T[12] != 0.0 || T[13] != 0.0 || T[14] != 0.0 || T[15] != 1.0) {
        return cy_fail(C, n, "cam0.T_cam_imu: the last row must be [0, 0, 0, 1]");
    }
    const double R[9] = { T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10] };
    double det;
    double e = sfm_so3_orth_error(R, &det);
    if (!(e <= SFM_RANGE_ROTATION_TOL) || !(fabs(det - 1.0) <= SFM_RANGE_ROTATION_TOL)) {
        return cy_fail(C, n, "cam0.T_cam_imu: the rotation is not one (max |R^T R - I| = %.3g, det = %.6g)", e, det);
    }
    return SFM_OK;
}

static sfm_status_t cy_load_kalibr(const cy_ctx_t *C, const yaml_node_t *root, sfm_camera_t *cam,
                                   sfm_camera_extrinsics_t *ext)
{
    char kb[CY_ECHO_MAX + 32];
    sfm_status_t st;
    yaml_node_t *key;
    const yaml_node_t *c0 = cy_map_get(C, root, "cam0", &key);
    int res[2];
    double in[5], dist[4] = {0, 0, 0, 0};
    size_t cnt;

    st = cy_check_keys(C, root, "", NULL);
    if (st != SFM_OK) return st;
    if (c0 == NULL || c0->type != YAML_MAPPING_NODE) {
        return cy_fail(C, c0, "cam0: expected a mapping (Kalibr camchain.yaml), got %s", cy_kind(c0, kb));
    }
    const size_t line = key->start_mark.line + 1;
    static const char *const keys[] = {"camera_model", "intrinsics", "distortion_model", "distortion_coeffs",
                                       "resolution", "T_cam_imu", "cam_overlaps", "rostopic", "timeshift_cam_imu",
                                       "T_cn_cnm1", NULL};
    st = cy_check_keys(C, c0, "cam0", keys);
    if (st != SFM_OK) return st;
    const yaml_node_t *n = cy_require(C, c0, line, "cam0", "camera_model", &st);
    if (st != SFM_OK) return st;
    /* omni (unified): intrinsics [xi, fu, fv, pu, pv] (Kalibr's order) */
    const int omni = cy_scalar_is(n, "omni");
    if (!cy_scalar_is(n, "pinhole") && !omni) {
        return cy_fail(C, n, "cam0.camera_model: %s is not supported yet (pinhole or omni; ds, eucm: "
                       "issue 13)", cy_kind(n, kb));
    }
    n = cy_require(C, c0, line, "cam0", "intrinsics", &st);
    if (st == SFM_OK) st = cy_numbers(C, n, "cam0.intrinsics", in, omni ? 5 : 4, omni ? 5 : 4, &cnt);
    if (st != SFM_OK) return st;
    double xi = 0.0;
    if (omni) {
        xi = in[0];
        for (int i = 0; i < 4; i++) in[i] = in[i + 1];
    }
    n = cy_require(C, c0, line, "cam0", "resolution", &st);
    if (st == SFM_OK) st = cy_pos_ints(C, n, "cam0.resolution", res, 2);
    if (st != SFM_OK) return st;
    const yaml_node_t *model = cy_require(C, c0, line, "cam0", "distortion_model", &st);
    if (st != SFM_OK) return st;
    const int equi = cy_scalar_is(model, "equidistant");
    if (omni && equi) {
        return cy_fail(C, model, "cam0.distortion_model: equidistant with camera_model omni is not a Kalibr model "
                       "(omni takes radtan or none)");
    }
    if (cy_scalar_is(model, "radtan") || equi) {
        n = cy_require(C, c0, line, "cam0", "distortion_coeffs", &st);
        if (st == SFM_OK) st = cy_numbers(C, n, "cam0.distortion_coeffs", dist, 4, 4, &cnt);
        if (st != SFM_OK) return st;
    } else if (!cy_scalar_is(model, "none")) {
        return cy_fail(C, model, "cam0.distortion_model: %s is not supported yet (radtan, equidistant or none; "
                       "fov: issue 13)", cy_kind(model, kb));
    }
    yaml_node_t *tkey = NULL;
    n = cy_map_get(C, c0, "T_cam_imu", &tkey);
    if (ext != NULL) memset(ext, 0, sizeof *ext);
    if (n != NULL) {
        /* checked whether or not the caller wants it: a bad file is bad */
        double T[16];
        st = cy_kalibr_T(C, n, T);
        if (st != SFM_OK) return st;
        if (ext != NULL) {
            /* X_body = R_bc X_cam + p_bc with the IMU's frame as the body's:
             * R_bc = R^T, p_bc = -R^T t */
            for (int i = 0; i < 3; i++) {
                ext->p_bc[i] = 0.0;
                for (int j = 0; j < 3; j++) ext->R_bc[3 * i + j] = T[4 * j + i];
            }
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) ext->p_bc[i] -= T[4 * j + i] * T[4 * j + 3];
            ext->valid = 1;
            ext->line = tkey != NULL ? tkey->start_mark.line + 1 : 0;
        }
    }
    cam_set_pinhole(cam, res, in);
    cam_set_dist4(cam, equi, dist);
    if (omni) {
        cam->model = SFM_LENS_OMNI;
        cam->xi = xi;
    }
    return SFM_OK;
}

/* ---- entry points ------------------------------------------------------ */

static sfm_status_t cy_parser_error(const cy_ctx_t *C, const yaml_parser_t *p, FILE *f)
{
    const char *problem = (p->problem != NULL) ? p->problem : "unknown error";

    switch (p->error) {
    case YAML_MEMORY_ERROR:
        cy_err_at(C->err, C->errlen, C->path, 0, "out of memory while parsing");
        return SFM_E_IO;
    case YAML_READER_ERROR:
        if (ferror(f)) {
            cy_err_at(C->err, C->errlen, C->path, 0, "read error: %s", problem);
            return SFM_E_IO;
        }
        cy_err_at(C->err, C->errlen, C->path, p->mark.line + 1,
                  "invalid input: %s at byte offset %zu", problem, p->problem_offset);
        return SFM_E_PARSE;
    case YAML_SCANNER_ERROR:
    case YAML_PARSER_ERROR:
    case YAML_COMPOSER_ERROR:
    case YAML_NO_ERROR:
    case YAML_WRITER_ERROR:
    case YAML_EMITTER_ERROR:
    default:
        if (p->context != NULL) {
            cy_err_at(C->err, C->errlen, C->path, p->problem_mark.line + 1,
                      "YAML syntax error: %s (%s on line %zu)", problem, p->context,
                      p->context_mark.line + 1);
        } else {
            cy_err_at(C->err, C->errlen, C->path, p->problem_mark.line + 1,
                      "YAML syntax error: %s", problem);
        }
        return SFM_E_PARSE;
    }
}

/* The whole file, read once: OpenCV's FileStorage starts with "%YAML:1.0",
 * which is no YAML directive (libyaml stops at it), so that line becomes a
 * comment, keeping every line number. A calibration is a few kB. */
#define CY_FILE_MAX (1 << 20)
static unsigned char g_cy_buf[CY_FILE_MAX + 1];

sfm_status_t sfm_camera_yaml_load(const char *path, sfm_camera_t *cam, char *err, size_t errlen)
{
    return sfm_camera_yaml_load_ext(path, cam, NULL, err, errlen);
}

sfm_status_t sfm_camera_yaml_load_ext(const char *path, sfm_camera_t *cam, sfm_camera_extrinsics_t *ext, char *err,
                                      size_t errlen)
{
    cy_ctx_t C;
    yaml_parser_t parser;
    yaml_document_t doc;
    yaml_document_t extra;
    yaml_node_t *root;
    sfm_camera_t tmp;
    sfm_status_t st;
    FILE *f;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (path == NULL || cam == NULL) {
        if (err != NULL && errlen > 0) {
            (void)snprintf(err, errlen, "sfm_camera_yaml_load: NULL %s", path == NULL ? "path" : "cam");
        }
        return SFM_E_ARG;
    }
    C.path = path;
    C.err = err;
    C.errlen = errlen;
    C.doc = &doc;

    f = fopen(path, "rb");
    if (f == NULL) {
        int e = errno;

        cy_err_at(err, errlen, path, 0, "cannot open: %s", strerror(e));
        return SFM_E_IO;
    }
    if (!yaml_parser_initialize(&parser)) {
        (void)fclose(f);
        cy_err_at(err, errlen, path, 0, "cannot initialise the YAML parser");
        return SFM_E_IO;
    }
    {
        size_t n = fread(g_cy_buf, 1, CY_FILE_MAX + 1, f);
        if (ferror(f)) {
            int e = errno;
            yaml_parser_delete(&parser);
            (void)fclose(f);
            cy_err_at(err, errlen, path, 0, "read error: %s", strerror(e));
            return SFM_E_IO;
        }
        if (n > CY_FILE_MAX) {
            yaml_parser_delete(&parser);
            (void)fclose(f);
            cy_err_at(err, errlen, path, 0, "larger than %d bytes: not a calibration file", CY_FILE_MAX);
            return SFM_E_PARSE;
        }
        g_cy_buf[n] = 0;
        if (n >= 6 && memcmp(g_cy_buf, "%YAML:", 6) == 0) {
            g_cy_buf[0] = '#';
        }
        yaml_parser_set_input_string(&parser, g_cy_buf, n);
    }

    if (!yaml_parser_load(&parser, &doc)) {
        st = cy_parser_error(&C, &parser, f);
        yaml_parser_delete(&parser);
        (void)fclose(f);
        return st;
    }

    memset(&tmp, 0, sizeof tmp);
    root = yaml_document_get_root_node(&doc);
    if (root == NULL) {
        cy_err_at(err, errlen, path, 1, "empty file: expected a camera_info or sensor.yaml mapping");
        st = SFM_E_PARSE;
    } else if (root->type != YAML_MAPPING_NODE) {
        char kb[CY_ECHO_MAX + 32];

        st = cy_fail(&C, root, "expected a mapping at the top level, got %s", cy_kind(root, kb));
    } else {
        /* EuRoC sensor.yaml is recognised by its keys; everything else is
         * treated as ROS camera_info (strict keys). */
        const int euroc = cy_map_get(&C, root, "intrinsics", NULL) != NULL ||
                          cy_map_get(&C, root, "resolution", NULL) != NULL ||
                          cy_map_get(&C, root, "sensor_type", NULL) != NULL;
        const int ros = cy_map_get(&C, root, "camera_matrix", NULL) != NULL ||
                        cy_map_get(&C, root, "image_width", NULL) != NULL ||
                        cy_map_get(&C, root, "image_height", NULL) != NULL;
        const int kalibr = cy_map_get(&C, root, "cam0", NULL) != NULL;
        const int opencv = cy_is_cv_matrix(&C, cy_map_get(&C, root, "camera_matrix", NULL)) ||
                           cy_is_cv_matrix(&C, cy_map_get(&C, root, "distortion_coefficients", NULL));

        if (ext != NULL) {
            memset(ext, 0, sizeof *ext);
        }
        if (kalibr) {
            st = cy_load_kalibr(&C, root, &tmp, ext);
        } else if (opencv) {
            st = cy_load_opencv(&C, root, &tmp);
        } else if (euroc && ros) {
            st = cy_fail(&C, root,
                         "mixes ROS camera_info keys (camera_matrix, image_width) and EuRoC "
                         "sensor.yaml keys (intrinsics, resolution, sensor_type)");
        } else if (euroc) {
            st = cy_load_euroc(&C, root, &tmp);
        } else {
            st = cy_load_ros(&C, root, &tmp);
        }
        if (st == SFM_OK) {
            /* every value in its documented range, named by the key that
             * holds it in this format */
            sfm_camera_fault_t fault = sfm_camera_check(&tmp);
            if (fault != SFM_CAMERA_OK) {
                const char *key = "?";
                switch (fault) {
                case SFM_CAMERA_BAD_SIZE: key = kalibr || euroc ? "resolution" : "image_width"; break;
                case SFM_CAMERA_BAD_FOCAL:
                case SFM_CAMERA_BAD_ASPECT:
                case SFM_CAMERA_BAD_CENTRE: key = kalibr || euroc ? "intrinsics" : "camera_matrix"; break;
                default: key = kalibr ? "distortion_coeffs" : "distortion_coefficients"; break;
                }
                yaml_node_t *kn = NULL;
                (void)cy_map_get(&C, kalibr ? cy_map_get(&C, root, "cam0", NULL) : root, key, &kn);
                cy_err_at(err, errlen, path, kn != NULL ? kn->start_mark.line + 1 : 0,
                          "%s: %s (fx=%g fy=%g cx=%g cy=%g k1=%g k2=%g p1=%g p2=%g k3=%g, %dx%d)", key,
                          sfm_camera_fault_str(fault), tmp.fx, tmp.fy, tmp.cx, tmp.cy, tmp.k1, tmp.k2, tmp.p1,
                          tmp.p2, tmp.k3, tmp.width, tmp.height);
                st = SFM_E_PARSE;
            }
        }
    }
    yaml_document_delete(&doc);

    /* A second document would be silently ignored otherwise. */
    if (st == SFM_OK) {
        C.doc = &extra;
        if (!yaml_parser_load(&parser, &extra)) {
            st = cy_parser_error(&C, &parser, f);
        } else {
            const yaml_node_t *r2 = yaml_document_get_root_node(&extra);

            if (r2 != NULL) {
                st = cy_fail(&C, r2, "unexpected second YAML document");
            }
            yaml_document_delete(&extra);
        }
    }
    yaml_parser_delete(&parser);
    (void)fclose(f);

    if (st == SFM_OK) {
        *cam = tmp;
        if (err != NULL && errlen > 0) {
            err[0] = '\0';
        }
    }
    return st;
}

sfm_status_t sfm_camera_yaml_write(const char *path, const sfm_camera_t *cam, char *err, size_t errlen)
{
    FILE *f;
    int ok;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (path == NULL || cam == NULL) {
        if (err != NULL && errlen > 0) {
            (void)snprintf(err, errlen, "sfm_camera_yaml_write: NULL %s", path == NULL ? "path" : "cam");
        }
        return SFM_E_ARG;
    }
    if (cam->width <= 0 || cam->height <= 0) {
        cy_err_at(err, errlen, path, 0, "invalid camera: image size %dx%d", cam->width, cam->height);
        return SFM_E_ARG;
    }
    if (sfm_camera_check(cam) != SFM_CAMERA_OK) {
        /* what the loader would refuse is never written */
        cy_err_at(err, errlen, path, 0, "invalid camera: %s", sfm_camera_fault_str(sfm_camera_check(cam)));
        return SFM_E_ARG;
    }

    if (cam->model == SFM_LENS_OMNI && cam->k3 != 0.0) {
        cy_err_at(err, errlen, path, 0, "invalid camera: omni with k3 = %g (Kalibr's radtan has 4 coefficients)", cam->k3);
        return SFM_E_ARG;
    }

    f = fopen(path, "w");
    if (f == NULL) {
        int e = errno;

        cy_err_at(err, errlen, path, 0, "cannot open for writing: %s", strerror(e));
        return SFM_E_IO;
    }
    if (cam->model == SFM_LENS_OMNI) {
        /* ROS camera_info has no omni model: Kalibr's camchain.yaml, which
         * the loader reads back (cam0 only, no T_cam_imu) */
        ok = fprintf(f,
                     "cam0:\n"
                     "  camera_model: omni\n"
                     "  intrinsics: [%.17g, %.17g, %.17g, %.17g, %.17g]\n"
                     "  distortion_model: radtan\n"
                     "  distortion_coeffs: [%.17g, %.17g, %.17g, %.17g]\n"
                     "  resolution: [%d, %d]\n",
                     cam->xi, cam->fx, cam->fy, cam->cx, cam->cy, cam->k1, cam->k2, cam->p1, cam->p2, cam->width,
                     cam->height) > 0;
    } else {
        const int equi = cam->model == SFM_LENS_EQUIDISTANT;
        char dist[160];
        if (equi) {
            (void)snprintf(dist, sizeof dist, "  cols: 4\n  data: [%.17g, %.17g, %.17g, %.17g]\n", cam->k1, cam->k2,
                           cam->k3, cam->k4);
        } else {
            (void)snprintf(dist, sizeof dist, "  cols: 5\n  data: [%.17g, %.17g, %.17g, %.17g, %.17g]\n", cam->k1,
                           cam->k2, cam->p1, cam->p2, cam->k3);
        }
        ok = fprintf(f,
                     "image_width: %d\n"
                     "image_height: %d\n"
                     "camera_name: sfm_camera\n"
                     "camera_matrix:\n"
                     "  rows: 3\n"
                     "  cols: 3\n"
                     "  data: [%.17g, 0, %.17g, 0, %.17g, %.17g, 0, 0, 1]\n"
                     "distortion_model: %s\n"
                     "distortion_coefficients:\n"
                     "  rows: 1\n"
                     "%s"
                     "rectification_matrix:\n"
                     "  rows: 3\n"
                     "  cols: 3\n"
                     "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
                     "projection_matrix:\n"
                     "  rows: 3\n"
                     "  cols: 4\n"
                     "  data: [%.17g, 0, %.17g, 0, 0, %.17g, %.17g, 0, 0, 0, 1, 0]\n",
                     cam->width, cam->height, cam->fx, cam->cx, cam->fy, cam->cy, equi ? "equidistant" : "plumb_bob",
                     dist, cam->fx, cam->cx, cam->fy, cam->cy) > 0;
    }
    if (ferror(f)) {
        ok = 0;
    }
    if (fclose(f) != 0) {
        ok = 0;
    }
    if (!ok) {
        cy_err_at(err, errlen, path, 0, "write error");
        return SFM_E_IO;
    }
    return SFM_OK;
}
