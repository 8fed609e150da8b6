/* target.c - Kalibr aprilgrid target.yaml and its board geometry (see
 * sfm_target.h). */
#include "sfm_target.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <yaml.h>

static sfm_status_t fail(char *err, size_t errlen, sfm_status_t st, const char *path, unsigned long line,
                         const char *key, const char *why)
{
    if (err != NULL && errlen > 0) {
        if (key != NULL) snprintf(err, errlen, "%s:%lu: %s: %s", path, line, key, why);
        else snprintf(err, errlen, "%s:%lu: %s", path, line, why);
    }
    return st;
}

static int scalar_num(const yaml_node_t *v, double *out)
{
    if (v == NULL || v->type != YAML_SCALAR_NODE || v->data.scalar.length == 0 || v->data.scalar.length > 60)
        return 0;
    char b[64];
    memcpy(b, v->data.scalar.value, v->data.scalar.length);
    b[v->data.scalar.length] = '\0';
    char *end;
    errno = 0;
    double d = strtod(b, &end);
    if (end == b || *end != '\0' || errno == ERANGE || !isfinite(d)) return 0;
    *out = d;
    return 1;
}

sfm_status_t sfm_target_load(const char *path, sfm_target_t *t, char *err, size_t errlen)
{
    if (err != NULL && errlen > 0) err[0] = '\0';
    if (path == NULL || t == NULL) return SFM_E_ARG;
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        if (err != NULL && errlen > 0) snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return SFM_E_IO;
    }
    yaml_parser_t yp;
    yaml_document_t doc;
    yaml_parser_initialize(&yp);
    yaml_parser_set_input_file(&yp, f);
    if (!yaml_parser_load(&yp, &doc)) {
        char why[160];
        snprintf(why, sizeof why, "YAML syntax error: %s", yp.problem ? yp.problem : "?");
        sfm_status_t st = fail(err, errlen, SFM_E_PARSE, path, (unsigned long)yp.problem_mark.line + 1, NULL, why);
        yaml_parser_delete(&yp);
        fclose(f);
        return st;
    }
    sfm_target_t r = { 0, 0, 0.0, 0.0, 0 };
    int have_type = 0, have_cols = 0, have_rows = 0, have_size = 0, have_spacing = 0;
    sfm_status_t st = SFM_OK;
    yaml_node_t *root = yaml_document_get_root_node(&doc);
    if (root == NULL || root->type != YAML_MAPPING_NODE) {
        st = fail(err, errlen, SFM_E_PARSE, path, root ? (unsigned long)root->start_mark.line + 1 : 1, NULL,
                  "expected a mapping (Kalibr target.yaml: target_type, tagCols, tagRows, tagSize, tagSpacing)");
        goto done;
    }
    for (yaml_node_pair_t *p = root->data.mapping.pairs.start; p < root->data.mapping.pairs.top; p++) {
        yaml_node_t *k = yaml_document_get_node(&doc, p->key), *v = yaml_document_get_node(&doc, p->value);
        unsigned long line = k ? (unsigned long)k->start_mark.line + 1 : 0;
        if (k == NULL || k->type != YAML_SCALAR_NODE) {
            st = fail(err, errlen, SFM_E_PARSE, path, line, NULL, "keys must be scalars");
            goto done;
        }
        const char *key = (const char *)k->data.scalar.value;
        double d = 0.0;
        if (!strcmp(key, "target_type")) {
            if (v == NULL || v->type != YAML_SCALAR_NODE || strcmp((const char *)v->data.scalar.value, "aprilgrid")) {
                st = fail(err, errlen, SFM_E_PARSE, path, line, key,
                          "only 'aprilgrid' is read (Kalibr's checkerboard and circlegrid are not)");
                goto done;
            }
            have_type = 1;
            continue;
        }
        if (!strcmp(key, "tagCols") || !strcmp(key, "tagRows") || !strcmp(key, "codeOffset")) {
            int lo = strcmp(key, "codeOffset") ? 1 : 0, hi = strcmp(key, "codeOffset") ? SFM_TARGET_MAX_SIDE : 586;
            if (!scalar_num(v, &d) || d != floor(d) || d < lo || d > hi) {
                char why[80];
                snprintf(why, sizeof why, "must be an integer in [%d, %d]", lo, hi);
                st = fail(err, errlen, SFM_E_PARSE, path, line, key, why);
                goto done;
            }
            if (!strcmp(key, "tagCols")) { r.cols = (int)d; have_cols = 1; }
            else if (!strcmp(key, "tagRows")) { r.rows = (int)d; have_rows = 1; }
            else r.code_offset = (int)d;
            continue;
        }
        if (!strcmp(key, "tagSize")) {
            if (!scalar_num(v, &d) || !(d >= 1e-3 && d <= 2.0)) {
                st = fail(err, errlen, SFM_E_PARSE, path, line, key, "must be a number in [0.001, 2] metres");
                goto done;
            }
            r.size_m = d;
            have_size = 1;
            continue;
        }
        if (!strcmp(key, "tagSpacing")) {
            if (!scalar_num(v, &d) || !(d >= 0.05 && d <= 2.0)) {
                st = fail(err, errlen, SFM_E_PARSE, path, line, key,
                          "must be a number in [0.05, 2] (the gap between tags over tagSize)");
                goto done;
            }
            r.spacing = d;
            have_spacing = 1;
            continue;
        }
        st = fail(err, errlen, SFM_E_PARSE, path, line, key,
                  "unknown key (known: target_type, tagCols, tagRows, tagSize, tagSpacing, codeOffset)");
        goto done;
    }
    {
        const char *missing = !have_type ? "target_type" : !have_cols ? "tagCols" : !have_rows ? "tagRows"
                            : !have_size ? "tagSize" : !have_spacing ? "tagSpacing" : NULL;
        if (missing != NULL) {
            st = fail(err, errlen, SFM_E_PARSE, path, 1, missing, "missing");
            goto done;
        }
        if (r.code_offset + r.cols * r.rows > 587) {
            st = fail(err, errlen, SFM_E_PARSE, path, 1, "codeOffset",
                      "codeOffset + tagCols * tagRows exceeds tag36h11's 587 ids");
            goto done;
        }
    }
    *t = r;
done:
    yaml_document_delete(&doc);
    yaml_parser_delete(&yp);
    fclose(f);
    return st;
}

int sfm_target_corner(const sfm_target_t *t, int id, int k, double xyz[3])
{
    if (t == NULL || xyz == NULL || k < 0 || k > 3) return -1;
    int i = id - t->code_offset;
    if (i < 0 || i >= t->cols * t->rows) return -1;
    double s = t->size_m, p = s * (1.0 + t->spacing);
    double x0 = (double)(i % t->cols) * p, y0 = (double)(i / t->cols) * p;
    xyz[0] = x0 + (k == 1 || k == 2 ? s : 0.0);
    xyz[1] = y0 + (k >= 2 ? s : 0.0);
    xyz[2] = 0.0;
    return 0;
}

void sfm_target_extent(const sfm_target_t *t, double *w, double *h)
{
    double s = t->size_m, p = s * (1.0 + t->spacing);
    *w = (double)(t->cols - 1) * p + s;
    *h = (double)(t->rows - 1) * p + s;
}
