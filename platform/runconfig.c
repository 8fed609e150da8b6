/* runconfig.c - YAML run configuration, see sfm_runconfig.h. */
#include "sfm_runconfig.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <yaml.h>

void sfm_runconfig_default(sfm_runconfig_t *c)
{
    memset(c, 0, sizeof *c);
    sfm_ekf_default_params(&c->ekf);
    sfm_frontend_default_params(&c->fe);
    c->sigma_px = 0.5;
}

static int to_number(const char *s, double *v)
{
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && *end == 0 && errno == 0 && isfinite(*v);
}

static int set_frontend(sfm_runconfig_t *c, const char *k, double v)
{
    int iv = (int)v;
    int is_int = v == floor(v) && fabs(v) < 1e6;
#define INT_KEY(name, field) if (!strcmp(k, name)) { if (!is_int) return -1; field = iv; return 1; }
#define DBL_KEY(name, field) if (!strcmp(k, name)) { field = v; return 1; }
    INT_KEY("features", c->fe.target)
    INT_KEY("redetect_below", c->fe.redetect_below)
    DBL_KEY("sigma_px", c->sigma_px)
    DBL_KEY("min_sigma_px", c->fe.min_sigma_px)
    INT_KEY("klt_win", c->fe.klt.win)
    INT_KEY("klt_levels", c->fe.klt.levels)
    INT_KEY("klt_max_iter", c->fe.klt.max_iter)
    DBL_KEY("klt_eps", c->fe.klt.eps)
    DBL_KEY("klt_max_residual", c->fe.klt.max_residual)
    DBL_KEY("klt_fb_threshold", c->fe.klt.fb_threshold)
    DBL_KEY("corner_quality", c->fe.corners.quality)
    INT_KEY("corner_min_distance", c->fe.corners.min_distance)
#undef INT_KEY
#undef DBL_KEY
    return 0;
}

sfm_status_t sfm_runconfig_load(const char *path, sfm_runconfig_t *c, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return SFM_E_IO;
    }
    yaml_parser_t yp;
    yaml_document_t doc;
    yaml_parser_initialize(&yp);
    yaml_parser_set_input_file(&yp, f);
    if (!yaml_parser_load(&yp, &doc)) {
        snprintf(err, errlen, "%s:%lu: YAML error: %s", path, (unsigned long)yp.problem_mark.line + 1,
                 yp.problem ? yp.problem : "syntax");
        yaml_parser_delete(&yp);
        fclose(f);
        return SFM_E_PARSE;
    }
    sfm_status_t rc = SFM_OK;
    yaml_node_t *root = yaml_document_get_root_node(&doc);
    if (!root) {
        snprintf(err, errlen, "%s: empty configuration", path);
        rc = SFM_E_PARSE;
    } else if (root->type != YAML_MAPPING_NODE) {
        snprintf(err, errlen, "%s:%lu: expected a mapping of sections", path, (unsigned long)root->start_mark.line + 1);
        rc = SFM_E_PARSE;
    }
    for (yaml_node_pair_t *sp = rc == SFM_OK ? root->data.mapping.pairs.start : NULL;
         sp && sp < root->data.mapping.pairs.top && rc == SFM_OK; sp++) {
        yaml_node_t *sk = yaml_document_get_node(&doc, sp->key), *sv = yaml_document_get_node(&doc, sp->value);
        const char *sec = sk && sk->type == YAML_SCALAR_NODE ? (const char *)sk->data.scalar.value : "?";
        int is_est = !strcmp(sec, "estimator"), is_fe = !strcmp(sec, "frontend");
        if (!is_est && !is_fe) {
            snprintf(err, errlen, "%s:%lu: unknown section '%s' (estimator, frontend)", path,
                     (unsigned long)sk->start_mark.line + 1, sec);
            rc = SFM_E_PARSE;
            break;
        }
        if (!sv || sv->type != YAML_MAPPING_NODE) {
            snprintf(err, errlen, "%s:%lu: %s: expected a mapping", path, (unsigned long)sk->start_mark.line + 1, sec);
            rc = SFM_E_PARSE;
            break;
        }
        for (yaml_node_pair_t *kp = sv->data.mapping.pairs.start; kp < sv->data.mapping.pairs.top; kp++) {
            yaml_node_t *kk = yaml_document_get_node(&doc, kp->key), *kv = yaml_document_get_node(&doc, kp->value);
            const char *key = kk && kk->type == YAML_SCALAR_NODE ? (const char *)kk->data.scalar.value : "?";
            unsigned long line = kk ? (unsigned long)kk->start_mark.line + 1 : 0;
            double v;
            if (!kv || kv->type != YAML_SCALAR_NODE || !to_number((const char *)kv->data.scalar.value, &v)) {
                snprintf(err, errlen, "%s:%lu: %s.%s: expected a number", path, line, sec, key);
                rc = SFM_E_PARSE;
                break;
            }
            int ok;
            if (is_est) {
                sfm_status_t s = sfm_ekf_params_set(&c->ekf, key, v);
                ok = s == SFM_OK ? 1 : s == SFM_E_NOTFOUND ? 0 : -1;
            } else {
                ok = set_frontend(c, key, v);
            }
            if (ok == 0) {
                snprintf(err, errlen, "%s:%lu: unknown key %s.%s", path, line, sec, key);
                rc = SFM_E_PARSE;
                break;
            }
            if (ok < 0) {
                snprintf(err, errlen, "%s:%lu: %s.%s: expected an integer", path, line, sec, key);
                rc = SFM_E_PARSE;
                break;
            }
        }
    }
    if (rc == SFM_OK && sfm_ekf_params_check(&c->ekf) != SFM_OK) {
        snprintf(err, errlen, "%s: estimator: a value is out of range (see include/sfm_ekf.h)", path);
        rc = SFM_E_PARSE;
    }
    if (rc == SFM_OK && !(c->sigma_px > 0.0)) {
        snprintf(err, errlen, "%s: frontend.sigma_px must be positive", path);
        rc = SFM_E_PARSE;
    }
    yaml_document_delete(&doc);
    yaml_parser_delete(&yp);
    fclose(f);
    return rc;
}
