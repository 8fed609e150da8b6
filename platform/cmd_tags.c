/* cmd_tags.c - `sfm tags IMAGE --camera CAM.yaml --tag-size M [--family F]
 * [--json]`: AprilTags in one image (PGM or PNG) with their camera-from-tag
 * poses, through platform/tags.c (include/sfm_tags.h has the conventions). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <apriltag/apriltag.h>

#include "cli.h"
#include "sfm_camera_yaml.h"
#include "sfm_sequence.h"
#include "sfm_tags.h"

/* The CLI reports more than SFM_TAGS_MAX (the struct-sized bound the thread
 * API suggests): a still image can hold many tags. */
#define TAGS_CLI_MAX 1024

static sfm_tag_det_t g_dets[TAGS_CLI_MAX];

static void tags_usage(FILE *o)
{
    fprintf(o,
            "usage: sfm tags IMAGE --camera CAM.yaml --tag-size M [options]\n"
            "\n"
            "Detect AprilTags in IMAGE (PGM or PNG; colour becomes gray) and estimate each\n"
            "tag's pose in the camera frame with the calibration's lens model.\n"
            "\n"
            "  --camera CAM.yaml    camera calibration (ROS camera_info or EuRoC sensor.yaml),\n"
            "                       required; its size must be the image's\n"
            "  --tag-size M         edge of the tag's black square, metres, > 0, required\n"
            "  --family NAME        tag36h11 (default), tag36h10, tag25h9, tag16h5,\n"
            "                       tagCircle21h7, tagCircle49h12, tagCustom48h12,\n"
            "                       tagStandard41h12, tagStandard52h13\n"
            "  --decimate F         libapriltag's quad_decimate, >= 1 (default 1: full\n"
            "                       resolution; 2 is the library's own default)\n"
            "  --threads N          detector threads (default 1: deterministic)\n"
            "  --json               one JSON object on standard output:\n"
            "                       {\"image\", \"family\", \"tag_size_m\", \"detections\": [{\"id\",\n"
            "                       \"hamming\", \"margin\", \"corners\": [[x, y] x 4], \"pose\":\n"
            "                       {\"R\": [9, row-major], \"t\": [3, metres]}, \"reprojection_px\"}]}\n"
            "  -h, --help           this text\n"
            "\n"
            "Options also take the form --name=value. Detections are sorted by id.\n"
            "Corners: libapriltag's order (tag-frame (-s,s) (s,s) (s,-s) (-s,-s), s = size/2:\n"
            "bottom-left, bottom-right, top-right, top-left of the upright tag) and pixel\n"
            "convention (the top-left pixel's centre is at (0.5, 0.5); the calibration's\n"
            "is at (0, 0)), as detected in the distorted image. Pose: X_cam = R X_tag + t,\n"
            "tag frame x right, y down, z into the tag. reprojection_px: RMS distance of\n"
            "the detected corners to the pose's corners projected with the lens model.\n"
            "\n"
            "exit status: 0 ok, 1 other failure, 2 usage error, 3 input error (image,\n"
            "camera file, unknown family), 4 output error\n");
}

static int tags_usage_error(const char *fmt, const char *arg)
{
    fprintf(stderr, "sfm tags: ");
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\n");
    tags_usage(stderr);
    return EXIT_USAGE;
}

/* A JSON number that reads back to the same double (the shortest of 15, 16,
 * 17 significant digits that does: 0.053 stays 0.053); null for what JSON
 * cannot hold (NaN, infinities). */
static void json_num(FILE *f, double v)
{
    char b[40];

    if (!isfinite(v)) {
        fputs("null", f);
        return;
    }
    for (int prec = 15; prec <= 17; ++prec) {
        (void)snprintf(b, sizeof b, "%.*g", prec, v + 0.0);
        if (strtod(b, NULL) == v) {
            break;
        }
    }
    fputs(b, f);
}

static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p != '\0'; ++p) {
        if (*p == '"' || *p == '\\') {
            fprintf(f, "\\%c", *p);
        } else if (*p < 0x20) {
            fprintf(f, "\\u%04x", *p);
        } else {
            fputc(*p, f);
        }
    }
    fputc('"', f);
}

static void print_json(FILE *f, const char *image, const sfm_tags_t *t, const sfm_tag_det_t *d, int n)
{
    fputs("{\"image\": ", f);
    json_str(f, image);
    fputs(", \"family\": ", f);
    json_str(f, t->family);
    fputs(", \"tag_size_m\": ", f);
    json_num(f, t->size_m);
    fputs(", \"detections\": [", f);
    for (int i = 0; i < n; ++i) {
        fprintf(f, "%s\n  {\"id\": %d, \"hamming\": %d, \"margin\": ", i ? "," : "", d[i].id, d[i].hamming);
        json_num(f, d[i].margin);
        fputs(", \"corners\": [", f);
        for (int k = 0; k < 4; ++k) {
            fputs(k ? ", [" : "[", f);
            json_num(f, d[i].corners_px[k][0]);
            fputs(", ", f);
            json_num(f, d[i].corners_px[k][1]);
            fputc(']', f);
        }
        fputs("], \"pose\": {\"R\": [", f);
        for (int k = 0; k < 9; ++k) {
            if (k) {
                fputs(", ", f);
            }
            json_num(f, d[i].R_ct[k]);
        }
        fputs("], \"t\": [", f);
        for (int k = 0; k < 3; ++k) {
            if (k) {
                fputs(", ", f);
            }
            json_num(f, d[i].t_ct[k]);
        }
        fputs("]}, \"reprojection_px\": ", f);
        json_num(f, d[i].reproj_px);
        fputc('}', f);
    }
    fputs(n ? "\n]}\n" : "]}\n", f);
}

static void print_table(FILE *f, const char *image, const sfm_tags_t *t, const sfm_tag_det_t *d, int n)
{
    fprintf(f, "%s: %d %s tag%s (%.4g m)\n", image, n, t->family, n == 1 ? "" : "s", t->size_m);
    if (n == 0) {
        return;
    }
    fprintf(f, "%5s %3s %7s %9s %9s %9s %8s %8s  %s\n", "id", "ham", "margin", "x [m]", "y [m]",
            "z [m]", "dist [m]", "reproj", "corners [px] (libapriltag: pixel centres at +0.5)");
    for (int i = 0; i < n; ++i) {
        const double *p = d[i].t_ct;
        fprintf(f, "%5d %3d %7.1f %9.4f %9.4f %9.4f %8.4f %8.3f  (%.2f %.2f) (%.2f %.2f) (%.2f %.2f) (%.2f %.2f)\n",
                d[i].id, d[i].hamming, d[i].margin, p[0] + 0.0, p[1] + 0.0, p[2] + 0.0,
                sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]), d[i].reproj_px, d[i].corners_px[0][0],
                d[i].corners_px[0][1], d[i].corners_px[1][0], d[i].corners_px[1][1],
                d[i].corners_px[2][0], d[i].corners_px[2][1], d[i].corners_px[3][0],
                d[i].corners_px[3][1]);
    }
}

int sfm_cmd_tags(int argc, char **argv)
{
    const char *image = NULL, *cam_path = NULL, *family = "tag36h11";
    double size_m = 0.0, decimate = 1.0, threads_d = 1.0;
    int json = 0, only_pos = 0, have_size = 0, n;
    char err[1024];
    sfm_camera_t cam;
    sfm_image_t img;
    sfm_tags_t tags;
    sfm_sequence_t *seq;
    sfm_status_t st;

    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i], *val = NULL, *eq;
        char name[32];

        if (only_pos || a[0] != '-' || strcmp(a, "-") == 0) {
            if (image != NULL) {
                return tags_usage_error("unexpected argument '%s'", a);
            }
            image = a;
            continue;
        }
        if (strcmp(a, "--") == 0) {
            only_pos = 1;
            continue;
        }
        if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            tags_usage(stdout);
            return EXIT_OK;
        }
        if (strcmp(a, "--json") == 0) {
            json = 1;
            continue;
        }
        eq = strchr(a, '=');
        {
            size_t len = eq != NULL ? (size_t)(eq - a) : strlen(a);
            if (len >= sizeof name) {
                return tags_usage_error("unknown option '%s'", a);
            }
            memcpy(name, a, len);
            name[len] = '\0';
        }
        if (strcmp(name, "--camera") != 0 && strcmp(name, "--tag-size") != 0 &&
            strcmp(name, "--family") != 0 && strcmp(name, "--decimate") != 0 &&
            strcmp(name, "--threads") != 0) {
            return tags_usage_error("unknown option '%s'", a);
        }
        if (eq != NULL) {
            val = eq + 1;
        } else if (i + 1 < argc) {
            val = argv[++i];
        } else {
            return tags_usage_error("option '%s' needs a value", name);
        }
        if (val[0] == '\0') {
            return tags_usage_error("option '%s' needs a non-empty value", name);
        }
        if (strcmp(name, "--camera") == 0) {
            cam_path = val;
        } else if (strcmp(name, "--family") == 0) {
            family = val;
        } else if (strcmp(name, "--tag-size") == 0) {
            if (!cli_parse_pos(val, &size_m)) {
                return tags_usage_error("--tag-size: expected a size in metres > 0, got '%s'", val);
            }
            have_size = 1;
        } else if (strcmp(name, "--decimate") == 0) {
            if (!cli_parse_pos(val, &decimate) || decimate < 1.0 || decimate > 16.0) {
                return tags_usage_error("--decimate: expected a number in 1..16, got '%s'", val);
            }
        } else {
            if (!cli_parse_pos(val, &threads_d) || threads_d != floor(threads_d) || threads_d > 64.0) {
                return tags_usage_error("--threads: expected an integer in 1..64, got '%s'", val);
            }
        }
    }
    if (image == NULL) {
        return tags_usage_error("%s", "missing IMAGE");
    }
    if (cam_path == NULL) {
        return tags_usage_error("%s", "missing --camera CAM.yaml");
    }
    if (!have_size) {
        return tags_usage_error("%s", "missing --tag-size M");
    }

    if (sfm_tags_open(&tags, family, size_m, (int)threads_d, err, sizeof err) != 0) {
        fprintf(stderr, "sfm tags: %s\n", err);
        return EXIT_INPUT;
    }
    ((apriltag_detector_t *)tags.td)->quad_decimate = (float)decimate;
    st = sfm_camera_yaml_load(cam_path, &cam, err, sizeof err);
    if (st != SFM_OK) {
        fprintf(stderr, "sfm tags: %s\n", err[0] != '\0' ? err : sfm_status_str(st));
        sfm_tags_close(&tags);
        return EXIT_INPUT;
    }
    /* The reader is only the decoder's storage (about 6 MiB: not on the stack). */
    seq = malloc(sizeof *seq);
    if (seq == NULL) {
        fprintf(stderr, "sfm tags: out of memory\n");
        sfm_tags_close(&tags);
        return EXIT_OTHER;
    }
    st = sfm_image_load_file(seq, image, &img, err, sizeof err);
    if (st != SFM_OK) {
        fprintf(stderr, "sfm tags: %s\n", err[0] != '\0' ? err : sfm_status_str(st));
        free(seq);
        sfm_tags_close(&tags);
        return EXIT_INPUT;
    }
    if (cam.width != img.width || cam.height != img.height) {
        fprintf(stderr, "sfm tags: %s: the camera is %dx%d, the image %s is %dx%d\n", cam_path,
                cam.width, cam.height, image, img.width, img.height);
        free(seq);
        sfm_tags_close(&tags);
        return EXIT_INPUT;
    }
    n = sfm_tags_detect(&tags, &img, &cam, g_dets, TAGS_CLI_MAX);
    free(seq);
    if (n < 0) {
        fprintf(stderr, "sfm tags: detection failed on %s\n", image);
        sfm_tags_close(&tags);
        return EXIT_OTHER;
    }
    if (n == TAGS_CLI_MAX) {
        fprintf(stderr, "sfm tags: %s: only the first %d detections (by id) are reported\n", image,
                TAGS_CLI_MAX);
    }
    if (json) {
        print_json(stdout, image, &tags, g_dets, n);
    } else {
        print_table(stdout, image, &tags, g_dets, n);
    }
    sfm_tags_close(&tags);
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "sfm tags: cannot write the standard output: %s\n", strerror(errno));
        return EXIT_OUTPUT;
    }
    return EXIT_OK;
}
