/* render.c - sfm-render: image sequences of a closed, textured room rendered
 * by ray casting, with exact ground truth (see render.h for the frames).
 *
 * Scene (world: x right, y forward, z up, metres)
 *   room      the inside of [-2, 2] x [-1.5, 3.5] x [0, 2.5]: left, right,
 *             front (behind the start pose) and back walls, floor, ceiling
 *   table     a 1.1 x 0.8 x 0.04 m top at z = 0.72..0.76, centred (0.7, 2.0),
 *             yawed 0.15 rad, on four 5 cm legs
 *   box A     0.6 x 0.5 x 0.6 m on the floor at (-0.9, 2.3), yawed -0.4 rad
 *   box B     0.3 x 0.24 x 0.24 m on the table at (0.55, 1.95), yawed 0.5 rad
 *   tag       tag36h11 (id 0 by default) on the back wall, centre
 *             (0.25, 3.5, 1.45), upright, facing the camera, with a white quiet
 *             zone of 2 cells around its black border (drawn from the family's
 *             codes, bit_x, bit_y as libapriltag's apriltag_to_image does)
 *   Every face is a textured Lambertian plane lit by one fixed directional
 *   light (shade = 0.6 + 0.4 max(0, n.l), constant per face), so brightness is
 *   constant along the ground-truth motion.
 * Textures
 *   photo     photographs of visp-images-data (Solvay, Klimt, the cube poster
 *             images), converted to grey, stretched or mirror-tiled per face;
 *             any file that cannot be read is replaced by noise, with a warning
 *   noise     tileable fractal value noise, 8 octaves (periods 256..2 texels,
 *             amplitude ~ period^0.35, contrast mean +- 2.5 sd), one 1024^2 texture per surface group,
 *             deterministic from the seed
 *   Sampling: mip-mapped (2x2 box pyramid), trilinear, with the level chosen
 *   from the sub-pixel footprint on the surface (isotropic: side =
 *   delta * Z / sqrt(|n . d|), delta the sub-pixel size in normalized
 *   coordinates, d = R (x, y, 1)); the tag pattern is box-filtered exactly over
 *   the same footprint.
 * Trajectories (t = S + k / fps seconds, S = --start-time, default 0; the
 *   pose is computed at the frame index f = k + S fps (k in the formulas
 *   below), so a start time S is exactly frame k + S fps of the sequence with
 *   S = 0; C0 = (0, 0, 1.2); the base orientation R0 = Rx(-10 deg) Rb looks
 *   along +y, pitched 10 degrees down, Rb the level camera looking along +y
 *   (camera x, y, z = world x, -z, y); Rz, Rx rotations
 *   about the world z, x axes (Rz(psi) turns the view left by psi); a = optical
 *   axis of R0; N = frames):
 *   forward   p = C0 + 0.35 (1 - cos(2 pi t / 5)) a, R = R0
 *   sideways  p = C0 + 0.35 (1 - cos(2 pi t / 5)) x, R = R0
 *   fixating  rotation by 0.25 (1 - cos(2 pi t / 5)) rad about the vertical
 *             axis through S = C0 + 2 a (camera on a circle, looking at S)
 *   hover     C0 and R0 plus smooth drift: 3 sinusoids per axis (0.05-0.35
 *             Hz, random phases from the seed), about 1.5 cm and 0.6 deg each
 *   figure8   p = (0.8 sin wt, 0.35 sin 2wt, 1.2 + 0.08 sin(wt + 1)), w = 2 pi / 8 s,
 *             yaw -0.25 sin wt, tilted so that the body z axis follows
 *             acceleration + g (a drone)
 *   yaw360    p = (0, 1, 1.2), yaw pi (1 - cos(pi k / (N - 1))): 360 degrees,
 *             starting and ending at rest
 *   orbit-in  th = -pi/2 + 2 pi t / 14 s, p = (0.2 + 1.1 cos th, 1.6 + 1.1 sin th,
 *             1.2), R = Rz(th + pi/2) Rx(-atan(0.4 / 1.1)) Rb: a horizontal circle of
 *             radius 1.1 m around the furniture, looking at P = (0.2, 1.6, 0.8)
 *             (pitched 20 deg down), constant speed 2 pi 1.1 / 14 = 0.494 m/s from
 *             frame 0, starting in front of P looking along +y; one orbit =
 *             14 s = 420 frames at 30 fps (--frames 421 ends where it started)
 *   orbit-out psi = 2 pi t / 20 s, p = (-0.4 sin psi, 0.8 + 0.4 cos psi, 1.2),
 *             R = Rz(psi) R0: a circle of radius 0.4 m around the free centre
 *             (0, 0.8), looking radially outward (10 deg down), constant rate
 *             18 deg/s, 0.126 m/s; one turn = 20 s = 600 frames (--frames 601)
 *   yaw360t   psi = 2 pi k / (N - 1), p = (0.5 sin(2 pi t / 8 s), 1, 1.2),
 *             R = Rz(psi) R0: one turn at a constant rate over frames 0..N-1
 *             while moving +-0.5 m along x, 0.39 m/s at t = 0
 *   arc       s(t) arc length: 14 s periodic, starting at s = -1.5 m with
 *             ds/dt = 0.5 m/s: 6 s at +0.5 m/s to s = 1.5, a 1 s turn with
 *             constant deceleration (to s = 1.625 and back, ds/dt -> -0.5), 6 s
 *             back at -0.5 m/s, a 1 s turn at s = -1.5; phi = s / Rc, Rc = 3 m /
 *             25 deg = 6.875 m, p = (Rc sin phi, 0.9 + Rc (1 - cos phi), 1.2),
 *             R = Rz(phi) Rx(-15 deg) Rb: a 3 m lateral arc across the room
 *             (x -1.49..1.49, y 0.90..1.06; x -1.61..1.61, y up to 1.09 with
 *             the turns) looking at the furniture and the back wall, towards
 *             the arc's centre (0, 7.78), 25 deg of yaw per pass; one pass =
 *             180 frames, there and back = 420 frames
 * Image formation (beyond 90 degrees off the axis: the lens's unit bearings,
 * sfm_camera_unproject_bearing): per sub-pixel ray from a table of sfm_camera_undistort'ed
 *   sub-pixel centres, nearest hit among the room and the (yawed) boxes, s x s
 *   box filter, optional motion blur (the mean of B sub-frames at
 *   k - 1 + j / B, j = 1..B: the last is the ground-truth pose of frame k),
 *   additive Gaussian noise (per-frame generator from the seed), 8-bit clamp.
 */
#include "render.h"
#include "render_target.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <png.h>

#include "sfm_camera.h"
#include "sfm_camera_yaml.h"

#define RPI 3.14159265358979323846
#define R_MAX_LEVELS 16
#define R_NBOX 7
#define R_NSURF (6 + 6 * R_NBOX)
#define R_NGROUP 10
#define R_TAG_QUIET 2
#define R_TAG_MAXD 16
#define R_NOISE_SIZE 1024
#define R_DEFAULT_PHOTO_DIR "/usr/share/visp-images-data/ViSP-images"

static const double k_room_lo[3] = { -2.0, -1.5, 0.0 };
static const double k_room_hi[3] = { 2.0, 3.5, 2.5 };
static const double k_tag_centre[3] = { 0.25, 3.5, 1.45 };
static const double k_tag_black = 0.04, k_tag_white = 0.96;

/* ------------------------------------------------------------------ types */

typedef struct {
    int w, h;
    float *px;
} mip_level_t;

typedef struct {
    int levels;
    int mirror;          /* 1 mirrored repeat (photos), 0 repeat (tileable noise) */
    mip_level_t lv[R_MAX_LEVELS];
    char source[1100];   /* file, or "noise" */
} texture_t;

typedef struct {
    double n[3], eu[3], ev[3];  /* normal (towards the visible side), texture axes */
    double u0, v0;              /* texture origin: s = eu.P - u0, t = ev.P - v0, metres */
    double texel_m;
    int group;                  /* texture index */
    double shade;
    const char *name;
} surface_t;

typedef struct {
    double c[3], h[3], yaw, cy, sy, r2;
    const char *name;
    int group;
} box_t;

struct render_scene {
    render_config_t cfg;
    char photo_dir[512];
    box_t box[R_NBOX];
    surface_t surf[R_NSURF];
    texture_t tex[R_NGROUP];
    int tag_wall;               /* surface id of the back wall */
    double tag_R[9], tag_c[3];  /* tag-to-world */
    double tag_cell;            /* cell edge, m */
    int tag_D;                  /* drawn cells per side (with quiet zone) */
    uint8_t tag_pat[R_TAG_MAXD * R_TAG_MAXD];
    char tag_family[32];
    double C0[3], R0[9], axis[3];
    double hov_a[6][3], hov_f[6][3], hov_ph[6][3];
    int sw, sh;                 /* sub-pixel grid */
    float *ray;                 /* 4 floats per sub-pixel: direction x, y, z (z = 1: the normalized point;
                                   beyond 90 degrees a unit bearing, z <= 0 possible), delta (NaN x when
                                   the pixel has no ray) */
};

/* ------------------------------------------------------------- small math */

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}
static void norm3(double a[3])
{
    double n = sqrt(dot3(a, a));
    if (n > 0) { a[0] /= n; a[1] /= n; a[2] /= n; }
}
static void mat_vec(const double R[9], const double x[3], double y[3])
{
    for (int i = 0; i < 3; i++) y[i] = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2];
}
static void matT_vec(const double R[9], const double x[3], double y[3])
{
    for (int i = 0; i < 3; i++) y[i] = R[i] * x[0] + R[3 + i] * x[1] + R[6 + i] * x[2];
}
static void mat_mul(const double A[9], const double B[9], double C[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
    memcpy(C, T, sizeof T);
}
static void mat_rz(double a, double R[9])
{
    double c = cos(a), s = sin(a);
    double T[9] = { c, -s, 0, s, c, 0, 0, 0, 1 };
    memcpy(R, T, sizeof T);
}
static void mat_rx(double a, double R[9])
{
    double c = cos(a), s = sin(a);
    double T[9] = { 1, 0, 0, 0, c, -s, 0, s, c };
    memcpy(R, T, sizeof T);
}
/* Rodrigues: R = exp([w]x). */
static void mat_exp(const double w[3], double R[9])
{
    double th = sqrt(dot3(w, w)), a, b;
    if (th < 1e-8) { a = 1.0 - th * th / 6.0; b = 0.5 - th * th / 24.0; }
    else { a = sin(th) / th; b = (1.0 - cos(th)) / (th * th); }
    double K[9] = { 0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0 }, K2[9];
    mat_mul(K, K, K2);
    for (int i = 0; i < 9; i++) R[i] = (i % 4 == 0 ? 1.0 : 0.0) + a * K[i] + b * K2[i];
}
/* Rotation matrix -> unit quaternion (x, y, z, w), w >= 0. */
static void mat_to_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8], s, x, y, z, w;
    if (tr > 0) {
        s = sqrt(tr + 1.0) * 2.0;
        w = 0.25 * s; x = (R[7] - R[5]) / s; y = (R[2] - R[6]) / s; z = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        s = sqrt(1.0 + R[0] - R[4] - R[8]) * 2.0;
        w = (R[7] - R[5]) / s; x = 0.25 * s; y = (R[1] + R[3]) / s; z = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        s = sqrt(1.0 + R[4] - R[0] - R[8]) * 2.0;
        w = (R[2] - R[6]) / s; x = (R[1] + R[3]) / s; y = 0.25 * s; z = (R[5] + R[7]) / s;
    } else {
        s = sqrt(1.0 + R[8] - R[0] - R[4]) * 2.0;
        w = (R[3] - R[1]) / s; x = (R[2] + R[6]) / s; y = (R[5] + R[7]) / s; z = 0.25 * s;
    }
    if (w < 0) { x = -x; y = -y; z = -z; w = -w; }
    double n = sqrt(x * x + y * y + z * z + w * w);
    q[0] = x / n; q[1] = y / n; q[2] = z / n; q[3] = w / n;
}

static uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double hash01(uint64_t a, uint64_t b, uint64_t c, uint64_t d)
{
    uint64_t h = mix64(a + 0x9E3779B97F4A7C15ull);
    h = mix64(h ^ (b + 0x632BE59BD9B4E019ull));
    h = mix64(h ^ (c + 0x85157AF5ull));
    h = mix64(h ^ d);
    return (double)(h >> 11) * (1.0 / 9007199254740992.0);
}
typedef struct { uint64_t s; } rng_t;
static uint64_t rng_u64(rng_t *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    return mix64(z);
}
static double rng_uniform(rng_t *r) { return (double)(rng_u64(r) >> 11) * (1.0 / 9007199254740992.0); }

static void set_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (err == NULL || errlen == 0) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

/* --------------------------------------------------------------- config */

void sfm_render_default_config(render_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->cam.width = 640;
    c->cam.height = 480;
    c->cam.fx = 500.0;
    c->cam.fy = 500.0;
    c->cam.cx = 319.5;
    c->cam.cy = 239.5;
    c->traj = RENDER_TRAJ_FORWARD;
    c->frames = 300;
    c->fps = 30.0;
    c->texture = RENDER_TEX_PHOTO;
    c->photo_dir = NULL;
    c->supersample = 3;
    c->noise_sigma = 1.0;
    c->blur = 0;
    c->seed = 1;
    c->tag_size = 0.16;
    c->tag_id = 0;
    c->quiet = 0;
}

static const char *const k_traj_names[] = { "forward",  "sideways",  "fixating", "hover", "figure8",
                                             "yaw360",   "orbit-in",  "orbit-out", "yaw360t", "arc" };
#define R_NTRAJ ((int)(sizeof k_traj_names / sizeof k_traj_names[0]))

int sfm_render_parse_traj(const char *name, render_traj_t *t)
{
    for (int i = 0; i < R_NTRAJ; i++)
        if (name != NULL && strcmp(name, k_traj_names[i]) == 0) {
            *t = (render_traj_t)i;
            return 1;
        }
    return 0;
}

const char *sfm_render_traj_name(render_traj_t t)
{
    int i = (int)t;
    return i >= 0 && i < R_NTRAJ ? k_traj_names[i] : "?";
}

const render_config_t *sfm_render_scene_config(const render_scene_t *sc) { return &sc->cfg; }

/* ------------------------------------------------------------- textures */

static void tex_free(texture_t *t)
{
    for (int l = 0; l < t->levels; l++) free(t->lv[l].px);
    t->levels = 0;
}

/* Level 0 given (owned); builds the 2x2 box pyramid down to a few texels. */
static int tex_build_mips(texture_t *t)
{
    while (t->levels < R_MAX_LEVELS) {
        const mip_level_t *a = &t->lv[t->levels - 1];
        if (a->w <= 2 && a->h <= 2) break;
        mip_level_t b;
        b.w = (a->w + 1) / 2;
        b.h = (a->h + 1) / 2;
        b.px = malloc(sizeof(float) * (size_t)b.w * (size_t)b.h);
        if (b.px == NULL) return -1;
        for (int y = 0; y < b.h; y++) {
            int y0 = 2 * y, y1 = 2 * y + 1 < a->h ? 2 * y + 1 : a->h - 1;
            for (int x = 0; x < b.w; x++) {
                int x0 = 2 * x, x1 = 2 * x + 1 < a->w ? 2 * x + 1 : a->w - 1;
                double s = (double)a->px[(size_t)y0 * (size_t)a->w + (size_t)x0] +
                           (double)a->px[(size_t)y0 * (size_t)a->w + (size_t)x1] +
                           (double)a->px[(size_t)y1 * (size_t)a->w + (size_t)x0] +
                           (double)a->px[(size_t)y1 * (size_t)a->w + (size_t)x1];
                b.px[(size_t)y * (size_t)b.w + (size_t)x] = (float)(0.25 * s);
            }
        }
        t->lv[t->levels++] = b;
    }
    return 0;
}

static double fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

/* Tileable fractal value noise, n x n (n a multiple of 256), in [0, 1]. */
static int tex_noise(texture_t *t, int n, uint64_t seed, int group)
{
    float *px = calloc((size_t)n * (size_t)n, sizeof(float));
    double *lat = malloc(sizeof(double) * (size_t)(n / 2) * (size_t)(n / 2));
    if (px == NULL || lat == NULL) { free(px); free(lat); return -1; }
    for (int o = 0; o < 8; o++) {
        int period = 256 >> o, cells = n / period;
        double amp = pow((double)period / 256.0, 0.35);
        for (int i = 0; i < cells * cells; i++)
            lat[i] = hash01(seed, (uint64_t)group, (uint64_t)o, (uint64_t)i) - 0.5;
        for (int y = 0; y < n; y++) {
            double gy = ((double)y + 0.5) / period;
            int iy = (int)floor(gy);
            double fy = fade(gy - iy);
            int y0 = iy % cells, y1 = (iy + 1) % cells;
            for (int x = 0; x < n; x++) {
                double gx = ((double)x + 0.5) / period;
                int ix = (int)floor(gx);
                double fx = fade(gx - ix);
                int x0 = ix % cells, x1 = (ix + 1) % cells;
                double a = lat[y0 * cells + x0] + fx * (lat[y0 * cells + x1] - lat[y0 * cells + x0]);
                double b = lat[y1 * cells + x0] + fx * (lat[y1 * cells + x1] - lat[y1 * cells + x0]);
                px[(size_t)y * (size_t)n + (size_t)x] += (float)(amp * (a + fy * (b - a)));
            }
        }
    }
    free(lat);
    /* contrast: mean +- 2.5 standard deviations -> [0, 1], clamped */
    size_t np = (size_t)n * (size_t)n;
    double m = 0, v = 0;
    for (size_t i = 0; i < np; i++) m += px[i];
    m /= (double)np;
    for (size_t i = 0; i < np; i++) v += ((double)px[i] - m) * ((double)px[i] - m);
    double sd = sqrt(v / (double)np), sc = sd > 0 ? 1.0 / (5.0 * sd) : 0.0;
    for (size_t i = 0; i < np; i++) {
        double g = 0.5 + ((double)px[i] - m) * sc;
        px[i] = (float)(g < 0 ? 0 : g > 1 ? 1 : g);
    }
    t->levels = 1;
    t->lv[0].w = n;
    t->lv[0].h = n;
    t->lv[0].px = px;
    t->mirror = 0;
    snprintf(t->source, sizeof t->source, "noise (fractal value noise, %dx%d, seed %llu, group %d)", n, n,
             (unsigned long long)seed, group);
    return tex_build_mips(t);
}

/* Binary PGM (P5) or PPM (P6), 8 or 16 bit, to grey in [0, 1]. */
static int read_pnm(const char *path, float **out, int *w, int *h, char *why, size_t whylen)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) { snprintf(why, whylen, "%s", strerror(errno)); return -1; }
    char magic[3] = { 0 };
    long vals[3];
    int nv = 0, c;
    if (fread(magic, 1, 2, f) != 2 || magic[0] != 'P' || (magic[1] != '5' && magic[1] != '6')) {
        snprintf(why, whylen, "not a binary PGM/PPM");
        fclose(f);
        return -1;
    }
    while (nv < 3) {
        c = fgetc(f);
        if (c == EOF) break;
        if (c == '#') { while (c != '\n' && c != EOF) c = fgetc(f); continue; }
        if (c >= '0' && c <= '9') {
            long v = 0;
            while (c >= '0' && c <= '9' && v < 1000000) { v = v * 10 + (c - '0'); c = fgetc(f); }
            vals[nv++] = v;
        }
    }
    /* exactly one whitespace after maxval was consumed by the digit loop */
    if (nv < 3 || vals[0] <= 0 || vals[1] <= 0 || vals[0] > 65536 || vals[1] > 65536 || vals[2] <= 0 ||
        vals[2] > 65535) {
        snprintf(why, whylen, "bad PNM header");
        fclose(f);
        return -1;
    }
    int ch = magic[1] == '6' ? 3 : 1, bps = vals[2] > 255 ? 2 : 1;
    size_t npx = (size_t)vals[0] * (size_t)vals[1], nb = npx * (size_t)ch * (size_t)bps;
    unsigned char *raw = malloc(nb);
    float *px = malloc(sizeof(float) * npx);
    if (raw == NULL || px == NULL || fread(raw, 1, nb, f) != nb) {
        snprintf(why, whylen, raw && px ? "truncated pixel data" : "out of memory");
        free(raw); free(px); fclose(f);
        return -1;
    }
    fclose(f);
    double mx = (double)vals[2];
    for (size_t i = 0; i < npx; i++) {
        double v[3];
        for (int k = 0; k < ch; k++) {
            size_t o = (i * (size_t)ch + (size_t)k) * (size_t)bps;
            v[k] = bps == 2 ? (double)(raw[o] * 256 + raw[o + 1]) : (double)raw[o];
        }
        double g = ch == 3 ? 0.299 * v[0] + 0.587 * v[1] + 0.114 * v[2] : v[0];
        px[i] = (float)(g / mx);
    }
    free(raw);
    *out = px;
    *w = (int)vals[0];
    *h = (int)vals[1];
    return 0;
}

static int read_png_gray(const char *path, float **out, int *w, int *h, char *why, size_t whylen)
{
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&im, path)) {
        snprintf(why, whylen, "%s", im.message);
        return -1;
    }
    im.format = PNG_FORMAT_GRAY;
    size_t npx = (size_t)im.width * (size_t)im.height;
    unsigned char *buf = malloc(npx);
    float *px = malloc(sizeof(float) * npx);
    if (buf == NULL || px == NULL || im.width > 65536 || im.height > 65536) {
        snprintf(why, whylen, "out of memory");
        free(buf); free(px); png_image_free(&im);
        return -1;
    }
    if (!png_image_finish_read(&im, NULL, buf, (png_int_32)im.width, NULL)) {
        snprintf(why, whylen, "%s", im.message);
        free(buf); free(px); png_image_free(&im);
        return -1;
    }
    for (size_t i = 0; i < npx; i++) px[i] = (float)buf[i] / 255.0f;
    free(buf);
    *out = px;
    *w = (int)im.width;
    *h = (int)im.height;
    return 0;
}

static int tex_photo(texture_t *t, const char *path, char *why, size_t whylen)
{
    float *px = NULL;
    int w = 0, h = 0;
    size_t n = strlen(path);
    int r = n > 4 && strcmp(path + n - 4, ".png") == 0 ? read_png_gray(path, &px, &w, &h, why, whylen)
                                                      : read_pnm(path, &px, &w, &h, why, whylen);
    if (r != 0) return -1;
    t->levels = 1;
    t->lv[0].w = w;
    t->lv[0].h = h;
    t->lv[0].px = px;
    t->mirror = 1;
    snprintf(t->source, sizeof t->source, "%s (%dx%d)", path, w, h);
    if (tex_build_mips(t) != 0) { snprintf(why, whylen, "out of memory"); return -1; }
    return 0;
}

static inline int wrap_idx(long i, int n, int mirror)
{
    if (mirror) {
        long p = 2L * n, m = i % p;
        if (m < 0) m += p;
        return (int)(m < n ? m : p - 1 - m);
    }
    long m = i % n;
    if (m < 0) m += n;
    return (int)m;
}

static double tex_bilinear(const mip_level_t *L, double u, double v, int mirror)
{
    double x = u - 0.5, y = v - 0.5;
    if (!(fabs(x) < 1e9)) x = 0;
    if (!(fabs(y) < 1e9)) y = 0;
    double fx0 = floor(x), fy0 = floor(y), ax = x - fx0, ay = y - fy0;
    long ix = (long)fx0, iy = (long)fy0;
    int x0 = wrap_idx(ix, L->w, mirror), x1 = wrap_idx(ix + 1, L->w, mirror);
    int y0 = wrap_idx(iy, L->h, mirror), y1 = wrap_idx(iy + 1, L->h, mirror);
    const float *r0 = L->px + (size_t)y0 * (size_t)L->w, *r1 = L->px + (size_t)y1 * (size_t)L->w;
    double a = (double)r0[x0] + ax * ((double)r0[x1] - (double)r0[x0]);
    double b = (double)r1[x0] + ax * ((double)r1[x1] - (double)r1[x0]);
    return a + ay * (b - a);
}

/* Trilinear sample at level-0 texel coordinates (u, v), footprint fp texels. */
static double tex_sample(const texture_t *t, double u, double v, double fp)
{
    if (!(fp > 1.0)) return tex_bilinear(&t->lv[0], u, v, t->mirror);
    double lod = log2(fp);
    int l0 = (int)floor(lod);
    if (l0 >= t->levels - 1) {
        int l = t->levels - 1;
        return tex_bilinear(&t->lv[l], ldexp(u, -l), ldexp(v, -l), t->mirror);
    }
    double f = lod - l0;
    double a = tex_bilinear(&t->lv[l0], ldexp(u, -l0), ldexp(v, -l0), t->mirror);
    double b = tex_bilinear(&t->lv[l0 + 1], ldexp(u, -(l0 + 1)), ldexp(v, -(l0 + 1)), t->mirror);
    return a + f * (b - a);
}

/* ---------------------------------------------------------------- scene */

typedef struct {
    const char *name, *photo;  /* photo path relative to the photo dir */
    double photo_texel, noise_texel, du, dv;
} group_def_t;

/* Surface groups: 0-5 room faces (left, right, front, back, floor, ceiling),
 * 6 table top, 7 table legs, 8 box A, 9 box B. */
static const group_def_t k_groups[R_NGROUP] = {
    { "left wall", "cube/image.0060.pgm", 0.006, 0.003, 0.0, 0.0 },
    { "right wall", "Klimt/Klimt.pgm", 2.5 / 560.0, 0.003, 0.0, 0.0 },
    { "front wall", "Solvay/Solvay_conference_1927_Version2_1280x881.png", 2.5 / 881.0, 0.003, 0.6, 0.0 },
    { "back wall", "Solvay/Solvay_conference_1927_Version2_2126x1463.png", 4.0 / 2126.0, 0.003, 0.0, 0.125 },
    { "floor", "cube/image.0009.pgm", 0.004, 0.003, 0.0, 0.0 },
    { "ceiling", "cube/image.0036.pgm", 0.005, 0.003, 0.0, 0.0 },
    { "table top", "Solvay/Solvay_conference_1927_Version2_1024x705.png", 1.1 / 1024.0, 0.0015, 0.0, 0.0 },
    { "table legs", "Klimt/Klimt.pgm", 0.001, 0.0015, 0.1, 0.1 },
    { "box A", "cube/image.0020.pgm", 0.002, 0.0015, 0.0, 0.0 },
    { "box B", "Klimt/Klimt.png", 0.0006, 0.0015, 0.0, 0.0 },
};

static void light_dir(double l[3])
{
    l[0] = 0.35; l[1] = -0.45; l[2] = 1.0;
    norm3(l);
}

/* Texture axes from the normal: vertical faces u = right as seen from the
 * front, v = down; horizontal faces u = the given horizontal axis. Then
 * eu x ev = -n for every face (no mirror image). */
static void face_axes(surface_t *s, const double xaxis[3])
{
    static const double zup[3] = { 0, 0, 1 };
    if (fabs(s->n[2]) < 0.5) {
        double mn[3] = { -s->n[0], -s->n[1], -s->n[2] };
        cross3(mn, zup, s->eu);
        norm3(s->eu);
        s->ev[0] = 0; s->ev[1] = 0; s->ev[2] = -1;
    } else {
        memcpy(s->eu, xaxis, sizeof s->eu);
        cross3(s->eu, s->n, s->ev);
    }
}

/* Texture origin: the minimum of eu.P, ev.P over the face corners. */
static void face_origin(surface_t *s, const double corners[][3], int nc)
{
    s->u0 = 1e30;
    s->v0 = 1e30;
    for (int i = 0; i < nc; i++) {
        double a = dot3(s->eu, corners[i]), b = dot3(s->ev, corners[i]);
        if (a < s->u0) s->u0 = a;
        if (b < s->v0) s->v0 = b;
    }
}

static void box_init(box_t *b, const char *name, int group, double cx, double cy, double cz, double hx, double hy,
                     double hz, double yaw)
{
    b->name = name;
    b->group = group;
    b->c[0] = cx; b->c[1] = cy; b->c[2] = cz;
    b->h[0] = hx; b->h[1] = hy; b->h[2] = hz;
    b->yaw = yaw;
    b->cy = cos(yaw);
    b->sy = sin(yaw);
    b->r2 = hx * hx + hy * hy + hz * hz;
}

static void build_geometry(render_scene_t *sc, int photo)
{
    double l[3];
    light_dir(l);
    static const double xw[3] = { 1, 0, 0 };
    /* room faces: 2k (lo side, normal +e_k), 2k+1 (hi side, normal -e_k) */
    for (int k = 0; k < 3; k++)
        for (int side = 0; side < 2; side++) {
            surface_t *s = &sc->surf[2 * k + side];
            memset(s, 0, sizeof *s);
            s->n[k] = side ? -1.0 : 1.0;
            face_axes(s, xw);
            double cs[4][3];
            int nc = 0;
            for (int i = 0; i < 8; i++) {
                double P[3] = { i & 1 ? k_room_hi[0] : k_room_lo[0], i & 2 ? k_room_hi[1] : k_room_lo[1],
                                i & 4 ? k_room_hi[2] : k_room_lo[2] };
                if (P[k] == (side ? k_room_hi[k] : k_room_lo[k])) memcpy(cs[nc++], P, sizeof P);
            }
            face_origin(s, (const double(*)[3])cs, nc);
            s->group = 2 * k + side;
        }
    /* the surface ids: 0 left (x lo), 1 right (x hi), 2 front (y lo), 3 back (y hi), 4 floor, 5 ceiling */
    static const char *const rn[6] = { "left wall", "right wall", "front wall", "back wall", "floor", "ceiling" };
    for (int i = 0; i < 6; i++) sc->surf[i].name = rn[i];

    /* boxes */
    double tyaw = 0.15, tc = cos(tyaw), ts = sin(tyaw);
    box_init(&sc->box[0], "table top", 6, 0.7, 2.0, 0.74, 0.55, 0.40, 0.02, tyaw);
    for (int i = 0; i < 4; i++) {
        double lx = i & 1 ? 0.48 : -0.48, ly = i & 2 ? 0.33 : -0.33;
        static const char *const ln[4] = { "table leg 1", "table leg 2", "table leg 3", "table leg 4" };
        box_init(&sc->box[1 + i], ln[i], 7, 0.7 + tc * lx - ts * ly, 2.0 + ts * lx + tc * ly, 0.36, 0.025, 0.025,
                 0.36, tyaw);
    }
    box_init(&sc->box[5], "box A", 8, -0.9, 2.3, 0.30, 0.30, 0.25, 0.30, -0.4);
    box_init(&sc->box[6], "box B", 9, 0.55, 1.95, 0.88, 0.15, 0.12, 0.12, 0.5);
    for (int b = 0; b < R_NBOX; b++) {
        const box_t *bx = &sc->box[b];
        double xb[3] = { bx->cy, bx->sy, 0 };
        for (int k = 0; k < 3; k++)
            for (int side = 0; side < 2; side++) {
                int id = 6 + 6 * b + 2 * k + side;
                surface_t *s = &sc->surf[id];
                memset(s, 0, sizeof *s);
                double nl[3] = { 0, 0, 0 };
                nl[k] = side ? 1.0 : -1.0;
                s->n[0] = bx->cy * nl[0] - bx->sy * nl[1];
                s->n[1] = bx->sy * nl[0] + bx->cy * nl[1];
                s->n[2] = nl[2];
                face_axes(s, xb);
                double cs[4][3];
                int nc = 0;
                for (int i = 0; i < 8; i++) {
                    double q[3] = { i & 1 ? bx->h[0] : -bx->h[0], i & 2 ? bx->h[1] : -bx->h[1],
                                    i & 4 ? bx->h[2] : -bx->h[2] };
                    if (q[k] != (side ? bx->h[k] : -bx->h[k])) continue;
                    cs[nc][0] = bx->c[0] + bx->cy * q[0] - bx->sy * q[1];
                    cs[nc][1] = bx->c[1] + bx->sy * q[0] + bx->cy * q[1];
                    cs[nc][2] = bx->c[2] + q[2];
                    nc++;
                }
                face_origin(s, (const double(*)[3])cs, nc);
                /* decorrelate the faces of one box */
                s->u0 -= 0.23 * (2 * k + side);
                s->v0 -= 0.17 * (2 * k + side);
                s->group = bx->group;
                s->name = bx->name;
            }
    }
    for (int i = 0; i < R_NSURF; i++) {
        surface_t *s = &sc->surf[i];
        const group_def_t *g = &k_groups[s->group];
        s->texel_m = photo ? g->photo_texel : g->noise_texel;
        s->u0 -= g->du;
        s->v0 -= g->dv;
        double nl = dot3(s->n, l);
        s->shade = 0.6 + 0.4 * (nl > 0 ? nl : 0.0);
    }
    sc->tag_wall = 3;
}

static int build_tag(render_scene_t *sc, char *err, size_t errlen)
{
    apriltag_family_t *tf = tag36h11_create();
    if (tf == NULL) { set_err(err, errlen, "tag36h11_create failed"); return -1; }
    int rc = 0;
    if (sc->cfg.tag_id < 0 || (uint32_t)sc->cfg.tag_id >= tf->ncodes) {
        set_err(err, errlen, "tag id %d outside 0..%u", sc->cfg.tag_id, tf->ncodes - 1);
        rc = -1;
    } else if (tf->reversed_border || tf->width_at_border + 2 * R_TAG_QUIET > R_TAG_MAXD) {
        set_err(err, errlen, "unsupported tag family layout");
        rc = -1;
    } else {
        int wab = tf->width_at_border, q = R_TAG_QUIET, D = wab + 2 * q;
        sc->tag_D = D;
        sc->tag_cell = sc->cfg.tag_size / wab;
        snprintf(sc->tag_family, sizeof sc->tag_family, "%s", tf->name);
        /* white quiet zone, black border ring, data bits (MSB first) white when set */
        for (int y = 0; y < D; y++)
            for (int x = 0; x < D; x++) {
                int inside = x >= q && x < q + wab && y >= q && y < q + wab;
                sc->tag_pat[y * D + x] = inside ? 0 : 1;
            }
        uint64_t code = tf->codes[sc->cfg.tag_id];
        for (uint32_t i = 0; i < tf->nbits; i++) {
            int bx = (int)tf->bit_x[i] + q, by = (int)tf->bit_y[i] + q;
            if (bx < 0 || by < 0 || bx >= D || by >= D) continue;
            sc->tag_pat[by * D + bx] = (code >> (tf->nbits - i - 1)) & 1u ? 1 : 0;
        }
    }
    tag36h11_destroy(tf);
    /* tag frame: x = +x world, y = -z world (down), z = +y world (into the wall) */
    static const double R[9] = { 1, 0, 0, 0, 0, 1, 0, -1, 0 };
    memcpy(sc->tag_R, R, sizeof R);
    memcpy(sc->tag_c, k_tag_centre, sizeof sc->tag_c);
    return rc;
}

static int build_rays(render_scene_t *sc, char *err, size_t errlen)
{
    const sfm_camera_t *cam = &sc->cfg.cam;
    int s = sc->cfg.supersample;
    sc->sw = cam->width * s;
    sc->sh = cam->height * s;
    size_t n = (size_t)sc->sw * (size_t)sc->sh;
    sc->ray = malloc(sizeof(float) * 4 * n);
    if (sc->ray == NULL) { set_err(err, errlen, "out of memory (ray table, %zu sub-pixels)", n); return -1; }
    double *xy = malloc(sizeof(double) * 2 * n);
    if (xy == NULL) { set_err(err, errlen, "out of memory"); return -1; }
    for (int j = 0; j < sc->sh; j++)
        for (int i = 0; i < sc->sw; i++) {
            double u = ((double)i + 0.5) / s - 0.5, v = ((double)j + 0.5) / s - 0.5, x, y;
            size_t k = (size_t)j * (size_t)sc->sw + (size_t)i;
            if (sfm_camera_undistort(cam, u, v, &x, &y) == SFM_OK) {
                xy[2 * k] = x;
                xy[2 * k + 1] = y;
            } else {
                xy[2 * k] = NAN;
                xy[2 * k + 1] = NAN;
            }
        }
    double dflt = 1.0 / (s * sqrt(cam->fx * cam->fy));
    for (int j = 0; j < sc->sh; j++)
        for (int i = 0; i < sc->sw; i++) {
            size_t k = (size_t)j * (size_t)sc->sw + (size_t)i;
            size_t ki = i + 1 < sc->sw ? k + 1 : k - 1, kj = j + 1 < sc->sh ? k + (size_t)sc->sw : k - (size_t)sc->sw;
            double delta = dflt;
            if (sc->sw > 1 && sc->sh > 1) {
                double ax = xy[2 * ki] - xy[2 * k], ay = xy[2 * ki + 1] - xy[2 * k + 1];
                double bx = xy[2 * kj] - xy[2 * k], by = xy[2 * kj + 1] - xy[2 * k + 1];
                double area = fabs(ax * by - ay * bx);
                if (area > 0 && isfinite(area)) delta = sqrt(area);
            }
            sc->ray[4 * k] = (float)xy[2 * k];
            sc->ray[4 * k + 1] = (float)xy[2 * k + 1];
            sc->ray[4 * k + 2] = 1.0f;
            sc->ray[4 * k + 3] = (float)delta;
            /* no normalized point (90 degrees off the axis and beyond, a
             * fisheye over 180 degrees or omni): the lens's unit bearing,
             * its footprint the angle to the next sub-pixel's (the trace's
             * distance is then Euclidean) */
            double b[3], b2[3];
            if (isnan(xy[2 * k]) && sfm_camera_unproject_bearing(cam, ((double)i + 0.5) / s - 0.5,
                                                                 ((double)j + 0.5) / s - 0.5, b) == SFM_OK) {
                double da = dflt;
                if (sfm_camera_unproject_bearing(cam, ((double)i + 1.5) / s - 0.5, ((double)j + 0.5) / s - 0.5, b2) ==
                    SFM_OK) {
                    double dot = b[0] * b2[0] + b[1] * b2[1] + b[2] * b2[2];
                    da = acos(dot > 1.0 ? 1.0 : dot);
                    if (!(da > 0.0)) da = dflt;
                }
                sc->ray[4 * k] = (float)b[0];
                sc->ray[4 * k + 1] = (float)b[1];
                sc->ray[4 * k + 2] = (float)b[2];
                sc->ray[4 * k + 3] = (float)da;
            }
        }
    free(xy);
    return 0;
}

static const double k_Rbase[9] = { 1, 0, 0, 0, 0, 1, 0, -1, 0 }; /* camera x = +x, y = -z, z = +y */

/* R = Rz(psi) Rx(-pitch) Rb: the camera looking at yaw psi (0: along +y,
 * horizontal optical axis (-sin psi, cos psi)), pitched down by `pitch`. */
static void yaw_pitch(double psi, double pitch, double R[9])
{
    double Rx[9], Rz[9], T[9];
    mat_rx(-pitch, Rx);
    mat_mul(Rx, k_Rbase, T);
    mat_rz(psi, Rz);
    mat_mul(Rz, T, R);
}

/* The arc's arc length s(t), metres: period 14 s, s(0) = -1.5, ds/dt(0) = 0.5
 * (see the header comment). C1: velocity continuous, acceleration 0 or +-1 m/s^2. */
static double arc_s(double t)
{
    const double v = 0.5, L = 3.0, Tt = 1.0, Ta = L / v, P = 2.0 * (Ta + Tt);
    double tau = t - P * floor(t / P), u;
    if (tau < Ta) return -0.5 * L + v * tau;
    if (tau < Ta + Tt) { u = tau - Ta; return 0.5 * L + v * u - v / Tt * u * u; }
    if (tau < 2.0 * Ta + Tt) return 0.5 * L - v * (tau - Ta - Tt);
    u = tau - 2.0 * Ta - Tt;
    return -0.5 * L - v * u + v / Tt * u * u;
}

static void build_trajectory(render_scene_t *sc)
{
    double Rp[9];
    mat_rx(-10.0 * RPI / 180.0, Rp);
    mat_mul(Rp, k_Rbase, sc->R0);
    sc->C0[0] = 0.0; sc->C0[1] = 0.0; sc->C0[2] = 1.2;
    sc->axis[0] = sc->R0[2]; sc->axis[1] = sc->R0[5]; sc->axis[2] = sc->R0[8];
    rng_t r = { mix64(sc->cfg.seed * 0x2545F4914F6CDD1Dull + 77) };
    for (int a = 0; a < 6; a++)
        for (int j = 0; j < 3; j++) {
            double amp = a < 3 ? 0.015 : 0.6 * RPI / 180.0;
            sc->hov_a[a][j] = amp * (0.6 + 0.8 * rng_uniform(&r));
            sc->hov_f[a][j] = 0.05 + 0.30 * rng_uniform(&r);
            sc->hov_ph[a][j] = 2.0 * RPI * rng_uniform(&r);
        }
}

void sfm_render_pose_at(const render_scene_t *sc, double f_seq, double R[9], double p[3])
{
    /* the start time shifts the frame index (f = f_seq exactly when it is 0) */
    double f = f_seq + sc->cfg.start_time * sc->cfg.fps;
    double t = f / sc->cfg.fps;
    double ph = 2.0 * RPI * t / 5.0, s = 1.0 - cos(ph);
    memcpy(R, sc->R0, sizeof sc->R0);
    memcpy(p, sc->C0, sizeof sc->C0);
    switch (sc->cfg.traj) {
    case RENDER_TRAJ_FORWARD:
        for (int i = 0; i < 3; i++) p[i] += 0.35 * s * sc->axis[i];
        break;
    case RENDER_TRAJ_SIDEWAYS:
        p[0] += 0.35 * s;
        break;
    case RENDER_TRAJ_FIXATING: {
        double th = 0.25 * s, Rz[9], S[3], d[3], rd[3];
        for (int i = 0; i < 3; i++) S[i] = sc->C0[i] + 2.0 * sc->axis[i];
        mat_rz(th, Rz);
        for (int i = 0; i < 3; i++) d[i] = sc->C0[i] - S[i];
        mat_vec(Rz, d, rd);
        for (int i = 0; i < 3; i++) p[i] = S[i] + rd[i];
        mat_mul(Rz, sc->R0, R);
        break;
    }
    case RENDER_TRAJ_HOVER: {
        double w[3], Rw[9];
        for (int a = 0; a < 6; a++) {
            double v = 0;
            for (int j = 0; j < 3; j++) v += sc->hov_a[a][j] * sin(2.0 * RPI * sc->hov_f[a][j] * t + sc->hov_ph[a][j]);
            if (a < 3) p[a] += v;
            else w[a - 3] = v;
        }
        mat_exp(w, Rw);
        mat_mul(Rw, sc->R0, R);
        break;
    }
    case RENDER_TRAJ_FIGURE8: {
        double om = 2.0 * RPI / 8.0, g = 9.81;
        p[0] = 0.8 * sin(om * t);
        p[1] = 0.35 * sin(2.0 * om * t);
        p[2] = 1.2 + 0.08 * sin(om * t + 1.0);
        double acc[3] = { -0.8 * om * om * sin(om * t), -0.35 * 4.0 * om * om * sin(2.0 * om * t),
                          -0.08 * om * om * sin(om * t + 1.0) + g };
        norm3(acc);
        static const double zu[3] = { 0, 0, 1 };
        double ax[3], Rt[9], Rz[9], Ry[9];
        cross3(zu, acc, ax);
        double sn = sqrt(dot3(ax, ax)), ang = atan2(sn, acc[2]);
        if (sn > 0) for (int i = 0; i < 3; i++) ax[i] *= ang / sn;
        mat_exp(ax, Rt);
        mat_rz(-0.25 * sin(om * t), Rz);
        mat_mul(Rz, sc->R0, Ry);
        mat_mul(Rt, Ry, R);
        break;
    }
    case RENDER_TRAJ_YAW360: {
        int N = sc->cfg.frames;
        double psi = N > 1 ? RPI * (1.0 - cos(RPI * f / (N - 1))) : 0.0, Rz[9];
        p[0] = 0.0; p[1] = 1.0; p[2] = 1.2;
        mat_rz(psi, Rz);
        mat_mul(Rz, sc->R0, R);
        break;
    }
    case RENDER_TRAJ_ORBIT_IN: {
        double th = -0.5 * RPI + 2.0 * RPI * t / 14.0;
        p[0] = 0.2 + 1.1 * cos(th);
        p[1] = 1.6 + 1.1 * sin(th);
        p[2] = 1.2;
        yaw_pitch(th + 0.5 * RPI, atan2(1.2 - 0.8, 1.1), R);
        break;
    }
    case RENDER_TRAJ_ORBIT_OUT: {
        double psi = 2.0 * RPI * t / 20.0, Rz[9];
        p[0] = -0.4 * sin(psi);
        p[1] = 0.8 + 0.4 * cos(psi);
        p[2] = 1.2;
        mat_rz(psi, Rz);
        mat_mul(Rz, sc->R0, R);
        break;
    }
    case RENDER_TRAJ_YAW360T: {
        int N = sc->cfg.frames;
        double psi = N > 1 ? 2.0 * RPI * f / (N - 1) : 0.0, Rz[9];
        p[0] = 0.5 * sin(2.0 * RPI * t / 8.0);
        p[1] = 1.0;
        p[2] = 1.2;
        mat_rz(psi, Rz);
        mat_mul(Rz, sc->R0, R);
        break;
    }
    case RENDER_TRAJ_ARC: {
        double Rc = 3.0 / (25.0 * RPI / 180.0), phi = arc_s(t) / Rc;
        p[0] = Rc * sin(phi);
        p[1] = 0.9 + Rc * (1.0 - cos(phi));
        p[2] = 1.2;
        yaw_pitch(phi, 15.0 * RPI / 180.0, R);
        break;
    }
    }
}

void sfm_render_pose(const render_scene_t *sc, int frame, double R[9], double p[3])
{
    sfm_render_pose_at(sc, (double)frame, R, p);
}

render_scene_t *sfm_render_scene_create(const render_config_t *cfg, char *err, size_t errlen)
{
    if (cfg == NULL) { set_err(err, errlen, "no configuration"); return NULL; }
    const sfm_camera_t *c = &cfg->cam;
    if (c->width < 8 || c->height < 8 || c->width > 8192 || c->height > 8192) {
        set_err(err, errlen, "image size %dx%d outside 8..8192", c->width, c->height);
        return NULL;
    }
    if (!(c->fx > 0) || !(c->fy > 0) || !isfinite(c->fx) || !isfinite(c->fy) || !isfinite(c->cx) ||
        !isfinite(c->cy) || !isfinite(c->k1) || !isfinite(c->k2) || !isfinite(c->p1) || !isfinite(c->p2) ||
        !isfinite(c->k3) || !isfinite(c->k4) || !isfinite(c->xi)) {
        set_err(err, errlen, "camera: focal lengths must be > 0 and every parameter finite");
        return NULL;
    }
    if (sfm_camera_check(c) != SFM_CAMERA_OK) {
        /* what sfm would refuse to read is not rendered */
        set_err(err, errlen, "camera: %s", sfm_camera_fault_str(sfm_camera_check(c)));
        return NULL;
    }
    if (cfg->frames < 1 || cfg->frames > 1000000) { set_err(err, errlen, "frames must be 1..1000000"); return NULL; }
    if (!(cfg->fps > 0) || !isfinite(cfg->fps)) { set_err(err, errlen, "fps must be > 0"); return NULL; }
    if (cfg->supersample < 1 || cfg->supersample > 8) { set_err(err, errlen, "supersample must be 1..8"); return NULL; }
    if (!(cfg->noise_sigma >= 0) || !isfinite(cfg->noise_sigma)) {
        set_err(err, errlen, "noise sigma must be >= 0");
        return NULL;
    }
    if (cfg->blur < 0 || cfg->blur > 64) { set_err(err, errlen, "blur must be 0..64"); return NULL; }
    if (!(cfg->tag_size > 0) || !(cfg->tag_size <= 1.0)) {
        set_err(err, errlen, "tag size must be in (0, 1] m");
        return NULL;
    }
    if ((int)cfg->traj < 0 || (int)cfg->traj >= R_NTRAJ) { set_err(err, errlen, "unknown trajectory"); return NULL; }
    if (!isfinite(cfg->start_time) || fabs(cfg->start_time) > 1e6) {
        set_err(err, errlen, "start time must be finite, -1e6..1e6 s");
        return NULL;
    }
    if (cfg->texture != RENDER_TEX_PHOTO && cfg->texture != RENDER_TEX_NOISE) {
        set_err(err, errlen, "unknown texture");
        return NULL;
    }
    double sub = (double)c->width * c->height * cfg->supersample * cfg->supersample;
    if (sub > 64e6) { set_err(err, errlen, "width x height x supersample^2 over 64 M sub-pixels"); return NULL; }

    render_scene_t *sc = calloc(1, sizeof *sc);
    if (sc == NULL) { set_err(err, errlen, "out of memory"); return NULL; }
    sc->cfg = *cfg;
    snprintf(sc->photo_dir, sizeof sc->photo_dir, "%s", cfg->photo_dir ? cfg->photo_dir : R_DEFAULT_PHOTO_DIR);
    sc->cfg.photo_dir = sc->photo_dir;
    build_geometry(sc, cfg->texture == RENDER_TEX_PHOTO);
    if (build_tag(sc, err, errlen) != 0) { sfm_render_scene_destroy(sc); return NULL; }
    build_trajectory(sc);
    for (int g = 0; g < R_NGROUP; g++) {
        int ok = 0;
        if (cfg->texture == RENDER_TEX_PHOTO) {
            char path[1024], why[256];
            snprintf(path, sizeof path, "%s/%s", sc->photo_dir, k_groups[g].photo);
            if (tex_photo(&sc->tex[g], path, why, sizeof why) == 0) ok = 1;
            else {
                tex_free(&sc->tex[g]);
                if (!cfg->quiet)
                    fprintf(stderr, "sfm-render: warning: %s: cannot read %s (%s); using procedural noise\n",
                            k_groups[g].name, path, why);
            }
        }
        if (!ok) {
            if (tex_noise(&sc->tex[g], R_NOISE_SIZE, cfg->seed, g) != 0) {
                set_err(err, errlen, "out of memory (textures)");
                sfm_render_scene_destroy(sc);
                return NULL;
            }
            if (cfg->texture == RENDER_TEX_PHOTO)
                for (int i = 0; i < R_NSURF; i++)
                    if (sc->surf[i].group == g) sc->surf[i].texel_m = k_groups[g].noise_texel;
        }
    }
    if (build_rays(sc, err, errlen) != 0) { sfm_render_scene_destroy(sc); return NULL; }
    return sc;
}

void sfm_render_scene_destroy(render_scene_t *sc)
{
    if (sc == NULL) return;
    for (int g = 0; g < R_NGROUP; g++) tex_free(&sc->tex[g]);
    free(sc->ray);
    free(sc);
}

/* ------------------------------------------------------------ ray casting */

/* Nearest hit of the ray C + t d, t > 0 (d need not be unit). Returns the
 * surface id, *t_out the parameter. The camera is inside the room. */
static int trace(const render_scene_t *sc, const double C[3], const double d[3], double *t_out)
{
    double best = INFINITY;
    int surf = 0;
    for (int k = 0; k < 3; k++) {
        double t;
        if (d[k] > 0) {
            t = (k_room_hi[k] - C[k]) / d[k];
            if (t < best) { best = t; surf = 2 * k + 1; }
        } else if (d[k] < 0) {
            t = (k_room_lo[k] - C[k]) / d[k];
            if (t < best) { best = t; surf = 2 * k; }
        }
    }
    double dd = dot3(d, d);
    for (int b = 0; b < R_NBOX; b++) {
        const box_t *bx = &sc->box[b];
        double v[3] = { bx->c[0] - C[0], bx->c[1] - C[1], bx->c[2] - C[2] };
        double vd = dot3(v, d), vv = dot3(v, v);
        if (vv - vd * vd / dd > bx->r2) continue;       /* the line misses the bounding sphere */
        if (vd < 0 && vv > bx->r2) continue;            /* behind */
        /* box frame: rotate by -yaw */
        double o[3] = { -(bx->cy * v[0] + bx->sy * v[1]), -(-bx->sy * v[0] + bx->cy * v[1]), -v[2] };
        double ld[3] = { bx->cy * d[0] + bx->sy * d[1], -bx->sy * d[0] + bx->cy * d[1], d[2] };
        double tn = -INFINITY, tf = INFINITY;
        int ax = -1, sg = 0, miss = 0;
        for (int k = 0; k < 3 && !miss; k++) {
            if (ld[k] != 0) {
                double t1 = (-bx->h[k] - o[k]) / ld[k], t2 = (bx->h[k] - o[k]) / ld[k];
                int s1 = 0; /* face entered at t1: the -h side (0) when ld > 0 */
                if (t1 > t2) { double tt = t1; t1 = t2; t2 = tt; s1 = 1; }
                if (t1 > tn) { tn = t1; ax = k; sg = s1; }
                if (t2 < tf) tf = t2;
                if (tn > tf) miss = 1;
            } else if (o[k] < -bx->h[k] || o[k] > bx->h[k]) {
                miss = 1;
            }
        }
        if (miss || ax < 0 || tn > tf || !(tn > 1e-12) || tn >= best) continue;
        best = tn;
        surf = 6 + 6 * b + 2 * ax + sg;
    }
    *t_out = best;
    return surf;
}

/* Tag box filter over a square footprint of side fp (m) centred at tag-frame
 * (x, y): returns the covered fraction, *sum the albedo integral / area. */
static double tag_filter(const render_scene_t *sc, double x, double y, double fp, double *sum)
{
    double cell = sc->tag_cell, D = (double)sc->tag_D;
    double gx = x / cell + 0.5 * D, gy = y / cell + 0.5 * D, h = 0.5 * fp / cell;
    if (h < 1e-9) h = 1e-9;
    *sum = 0;
    if (gx + h <= 0 || gx - h >= D || gy + h <= 0 || gy - h >= D) return 0.0;
    double x0 = gx - h, x1 = gx + h, y0 = gy - h, y1 = gy + h;
    int ix0 = x0 > 0 ? (int)floor(x0) : 0, ix1 = x1 < D ? (int)floor(x1) : sc->tag_D - 1;
    int iy0 = y0 > 0 ? (int)floor(y0) : 0, iy1 = y1 < D ? (int)floor(y1) : sc->tag_D - 1;
    if (ix1 > sc->tag_D - 1) ix1 = sc->tag_D - 1;
    if (iy1 > sc->tag_D - 1) iy1 = sc->tag_D - 1;
    double cov = 0, s = 0;
    for (int iy = iy0; iy <= iy1; iy++) {
        double a = y0 > iy ? y0 : iy, b = y1 < iy + 1 ? y1 : iy + 1, wy = b - a;
        if (wy <= 0) continue;
        for (int ix = ix0; ix <= ix1; ix++) {
            double c = x0 > ix ? x0 : ix, e = x1 < ix + 1 ? x1 : ix + 1, w = (e - c) * wy;
            if (w <= 0) continue;
            cov += w;
            s += w * (sc->tag_pat[iy * sc->tag_D + ix] ? k_tag_white : k_tag_black);
        }
    }
    double area = 4.0 * h * h;
    *sum = s / area;
    double f = cov / area;
    return f > 1.0 ? 1.0 : f;
}

/* Radiance (grey levels) of surface `surf` at P; depth Z along d = R(x, y, 1),
 * delta = sub-pixel size in normalized coordinates. */
static double shade_point(const render_scene_t *sc, int surf, const double P[3], const double d[3], double Z,
                          double delta)
{
    const surface_t *s = &sc->surf[surf];
    double nd = fabs(dot3(s->n, d));
    if (nd < 1e-6) nd = 1e-6;
    double fp = delta * Z / sqrt(nd);
    double albedo = 0, cov = 0, tsum = 0;
    if (surf == sc->tag_wall) {
        double rel[3] = { P[0] - sc->tag_c[0], P[1] - sc->tag_c[1], P[2] - sc->tag_c[2] };
        double tx = sc->tag_R[0] * rel[0] + sc->tag_R[3] * rel[1] + sc->tag_R[6] * rel[2];
        double ty = sc->tag_R[1] * rel[0] + sc->tag_R[4] * rel[1] + sc->tag_R[7] * rel[2];
        cov = tag_filter(sc, tx, ty, fp, &tsum);
    }
    if (cov < 1.0) {
        double su = (dot3(s->eu, P) - s->u0) / s->texel_m, sv = (dot3(s->ev, P) - s->v0) / s->texel_m;
        albedo = 0.08 + 0.84 * tex_sample(&sc->tex[s->group], su, sv, fp / s->texel_m);
    }
    return 255.0 * s->shade * (tsum + (1.0 - cov) * albedo);
}

/* Accumulate the radiance of the (fractional) frame f into acc (+= w * L). */
static void render_pass(const render_scene_t *sc, double f, double weight, double *acc)
{
    double R[9], C[3];
    sfm_render_pose_at(sc, f, R, C);
    int W = sc->cfg.cam.width, H = sc->cfg.cam.height, s = sc->cfg.supersample;
    double ws = weight / (double)(s * s);
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++) {
            double sum = 0;
            for (int j = 0; j < s; j++) {
                const float *rr = sc->ray + 4 * ((size_t)(v * s + j) * (size_t)sc->sw + (size_t)u * (size_t)s);
                for (int i = 0; i < s; i++, rr += 4) {
                    double x = (double)rr[0], y = (double)rr[1], z = (double)rr[2];
                    if (isnan(x)) continue;
                    /* z = 1 for a normalized point: the same products as (x, y, 1) */
                    double d[3];
                    if (z == 1.0) {
                        d[0] = R[0] * x + R[1] * y + R[2];
                        d[1] = R[3] * x + R[4] * y + R[5];
                        d[2] = R[6] * x + R[7] * y + R[8];
                    } else {
                        d[0] = R[0] * x + R[1] * y + R[2] * z;
                        d[1] = R[3] * x + R[4] * y + R[5] * z;
                        d[2] = R[6] * x + R[7] * y + R[8] * z;
                    }
                    double t;
                    int sf = trace(sc, C, d, &t);
                    double P[3] = { C[0] + t * d[0], C[1] + t * d[1], C[2] + t * d[2] };
                    sum += shade_point(sc, sf, P, d, t, (double)rr[3]);
                }
            }
            acc[(size_t)v * (size_t)W + (size_t)u] += ws * sum;
        }
}

int sfm_render_frame_radiance(const render_scene_t *sc, int frame, double *img)
{
    if (sc == NULL || img == NULL) return -1;
    memset(img, 0, sizeof(double) * (size_t)sc->cfg.cam.width * (size_t)sc->cfg.cam.height);
    render_pass(sc, (double)frame, 1.0, img);
    return 0;
}

int sfm_render_frame(const render_scene_t *sc, int frame, uint8_t *img)
{
    if (sc == NULL || img == NULL) return -1;
    size_t n = (size_t)sc->cfg.cam.width * (size_t)sc->cfg.cam.height;
    double *acc = calloc(n, sizeof(double));
    if (acc == NULL) return -1;
    int B = sc->cfg.blur > 1 ? sc->cfg.blur : 1;
    for (int j = 1; j <= B; j++) render_pass(sc, (double)frame - 1.0 + (double)j / B, 1.0 / B, acc);
    rng_t r = { mix64(sc->cfg.seed ^ mix64((uint64_t)(uint32_t)frame * 0xD1B54A32D192ED03ull + 12345)) };
    double sig = sc->cfg.noise_sigma;
    for (size_t i = 0; i < n; i++) {
        double val = acc[i];
        if (sig > 0) {
            double u1 = rng_uniform(&r), u2 = rng_uniform(&r);
            if (u1 < 1e-300) u1 = 1e-300;
            val += sig * sqrt(-2.0 * log(u1)) * cos(2.0 * RPI * u2);
        }
        val = floor(val + 0.5);
        img[i] = (uint8_t)(val < 0 ? 0 : val > 255 ? 255 : val);
    }
    free(acc);
    return 0;
}

int sfm_render_raycast(const render_scene_t *sc, int frame, double u, double v, double X[3])
{
    double x, y, R[9], C[3], t;
    if (sfm_camera_undistort(&sc->cfg.cam, u, v, &x, &y) != SFM_OK) return -1;
    sfm_render_pose(sc, frame, R, C);
    double dc[3] = { x, y, 1.0 }, d[3];
    mat_vec(R, dc, d);
    int sf = trace(sc, C, d, &t);
    for (int i = 0; i < 3; i++) X[i] = C[i] + t * d[i];
    return sf;
}

static int project_pose(const render_scene_t *sc, const double R[9], const double C[3], const double X[3], double *u,
                        double *v)
{
    double rel[3] = { X[0] - C[0], X[1] - C[1], X[2] - C[2] }, Xc[3];
    matT_vec(R, rel, Xc);
    if (!(Xc[2] > 1e-9)) return 0;
    double x = Xc[0] / Xc[2], y = Xc[1] / Xc[2], xr, yr;
    sfm_camera_project(&sc->cfg.cam, x, y, u, v);
    const sfm_camera_t *c = &sc->cfg.cam;
    if (!(*u >= -0.5 && *u <= c->width - 0.5 && *v >= -0.5 && *v <= c->height - 0.5)) return 0;
    /* on the invertible part of the distortion: undistorting gives the point back */
    if (sfm_camera_undistort(c, *u, *v, &xr, &yr) != SFM_OK) return 0;
    if (fabs(xr - x) > 1e-6 * (1.0 + fabs(x)) || fabs(yr - y) > 1e-6 * (1.0 + fabs(y))) return 0;
    return 1;
}

int sfm_render_project(const render_scene_t *sc, int frame, const double X[3], double *u, double *v)
{
    double R[9], C[3];
    sfm_render_pose(sc, frame, R, C);
    return project_pose(sc, R, C, X, u, v);
}

/* 1 when nothing lies between the camera centre C and the surface point X. */
static int unoccluded(const render_scene_t *sc, const double C[3], const double X[3])
{
    double d[3] = { X[0] - C[0], X[1] - C[1], X[2] - C[2] }, t;
    (void)trace(sc, C, d, &t);
    return t >= 1.0 - 1e-9;
}

int sfm_render_flow(const render_scene_t *sc, int frame_a, double ua, double va, int frame_b, double *ub, double *vb)
{
    double X[3], R[9], C[3];
    if (sc == NULL || ub == NULL || vb == NULL) return 0;
    if (sfm_render_raycast(sc, frame_a, ua, va, X) < 0) return 0;
    sfm_render_pose(sc, frame_b, R, C);
    if (!project_pose(sc, R, C, X, ub, vb)) return 0;
    return unoccluded(sc, C, X);
}

/* ------------------------------------------------------------------ tag */

void sfm_render_tag_to_world(const render_scene_t *sc, double T[16])
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) T[4 * i + j] = sc->tag_R[3 * i + j];
        T[4 * i + 3] = sc->tag_c[i];
    }
    T[12] = 0; T[13] = 0; T[14] = 0; T[15] = 1;
}

int sfm_render_tag_in_camera(const render_scene_t *sc, int frame, double R_ct[9], double t_ct[3], double corners[8])
{
    double R[9], C[3], rel[3];
    sfm_render_pose(sc, frame, R, C);
    /* R_ct = R_wc^T R_wt, t_ct = R_wc^T (c_t - C) */
    for (int j = 0; j < 3; j++) {
        double col[3] = { sc->tag_R[j], sc->tag_R[3 + j], sc->tag_R[6 + j] }, out[3];
        matT_vec(R, col, out);
        for (int i = 0; i < 3; i++) R_ct[3 * i + j] = out[i];
    }
    for (int i = 0; i < 3; i++) rel[i] = sc->tag_c[i] - C[i];
    matT_vec(R, rel, t_ct);
    double h = 0.5 * sc->cfg.tag_size;
    const double q[5][2] = { { -h, h }, { h, h }, { h, -h }, { -h, -h }, { 0, 0 } };
    int vis = 1;
    /* faces the camera: the camera is on the -z side of the tag */
    double zt[3] = { sc->tag_R[2], sc->tag_R[5], sc->tag_R[8] };
    if (dot3(zt, rel) <= 0) vis = 0;
    for (int k = 0; k < 5; k++) {
        double Xt[3] = { q[k][0], q[k][1], 0 }, X[3], u = NAN, v = NAN;
        mat_vec(sc->tag_R, Xt, X);
        for (int i = 0; i < 3; i++) X[i] += sc->tag_c[i];
        if (!project_pose(sc, R, C, X, &u, &v) || !unoccluded(sc, C, X)) vis = 0;
        if (corners != NULL && k < 4) {
            corners[2 * k] = u;
            corners[2 * k + 1] = v;
        }
    }
    return vis;
}

int sfm_render_tag_cell(const render_scene_t *sc, double x, double y)
{
    double gx = x / sc->tag_cell + 0.5 * sc->tag_D, gy = y / sc->tag_cell + 0.5 * sc->tag_D;
    if (!(gx >= 0 && gx < sc->tag_D && gy >= 0 && gy < sc->tag_D)) return -1;
    int ix = (int)floor(gx), iy = (int)floor(gy);
    return sc->tag_pat[iy * sc->tag_D + ix] ? 1 : 0;
}

/* --------------------------------------------------------------- output */

static int write_pgm(const char *path, const uint8_t *img, int w, int h)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL) return -1;
    int ok = fprintf(f, "P5\n%d %d\n255\n", w, h) > 0;
    ok = ok && fwrite(img, 1, (size_t)w * (size_t)h, f) == (size_t)w * (size_t)h;
    if (fclose(f) != 0) ok = 0;
    return ok ? 0 : -1;
}

static int write_png(const char *path, const uint8_t *img, int w, int h)
{
    png_image im;
    memset(&im, 0, sizeof im);
    im.version = PNG_IMAGE_VERSION;
    im.width = (png_uint_32)w;
    im.height = (png_uint_32)h;
    im.format = PNG_FORMAT_GRAY;
    int ok = png_image_write_to_file(&im, path, 0, img, (png_int_32)w, NULL);
    png_image_free(&im);
    return ok ? 0 : -1;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void inv_pose(const double R[9], const double p[3], double Ri[9], double pi[3])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) Ri[3 * i + j] = R[3 * j + i];
    mat_vec(Ri, p, pi);
    for (int i = 0; i < 3; i++) pi[i] = -pi[i];
}

static int write_text_files(const render_scene_t *sc, const char *dir, char *err, size_t errlen)
{
    char path[1200];
    const render_config_t *c = &sc->cfg;
    FILE *ft = NULL, *fg = NULL, *f0 = NULL, *fp = NULL, *fs = NULL, *fa = NULL;
    int ok = 1;
#define OPEN(var, name)                                                         \
    do {                                                                        \
        snprintf(path, sizeof path, "%s/%s", dir, name);                        \
        var = fopen(path, "w");                                                 \
        if (var == NULL) {                                                      \
            set_err(err, errlen, "cannot write %s: %s", path, strerror(errno)); \
            ok = 0;                                                             \
        }                                                                       \
    } while (0)
    OPEN(ft, "times.txt");
    if (ok) OPEN(fg, "groundtruth.tum");
    if (ok) OPEN(f0, "groundtruth_cam0.tum");
    if (ok) OPEN(fa, "tag.txt");
    if (ok) OPEN(fp, "tag_poses.txt");
    if (ok) OPEN(fs, "scene.txt");
#undef OPEN
    if (ok) {
        double R0[9], p0[3], R0i[9], p0i[3];
        sfm_render_pose(sc, 0, R0, p0);
        inv_pose(R0, p0, R0i, p0i);
        fprintf(fp, "# camera-from-tag pose per frame, libapriltag convention (estimate_tag_pose):\n"
                    "# X_cam = R_ct X_tag + t_ct; tag frame origin at the tag centre, x right, y down (tag upright,\n"
                    "# seen from the front), z into the tag; camera x right, y down, z forward.\n"
                    "# corners: distorted pixels of tag-frame (-s,s) (s,s) (s,-s) (-s,-s), s = size/2 (libapriltag\n"
                    "# detection order p[0..3]), with (0,0) at the centre of the top-left pixel (camera.yaml);\n"
                    "# libapriltag puts that centre at (0.5,0.5): its det->p are these + 0.5 (and estimate_tag_pose\n"
                    "# wants cx + 0.5, cy + 0.5). visible: 1 when centre and corners are in the image, unoccluded.\n"
                    "# frame t visible tx ty tz qx qy qz qw u0 v0 u1 v1 u2 v2 u3 v3\n");
        for (int k = 0; k < c->frames; k++) {
            double t = k / c->fps, R[9], p[3], q[4], Rr[9], pr[3], Rct[9], tct[3], cn[8];
            sfm_render_pose(sc, k, R, p);
            mat_to_quat(R, q);
            fprintf(ft, "%.6f\n", t);
            fprintf(fg, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, p[0], p[1], p[2], q[0], q[1], q[2], q[3]);
            mat_mul(R0i, R, Rr);
            mat_vec(R0i, p, pr);
            for (int i = 0; i < 3; i++) pr[i] += p0i[i];
            mat_to_quat(Rr, q);
            fprintf(f0, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, pr[0], pr[1], pr[2], q[0], q[1], q[2], q[3]);
            int vis = sfm_render_tag_in_camera(sc, k, Rct, tct, cn);
            mat_to_quat(Rct, q);
            fprintf(fp, "%d %.6f %d %.9f %.9f %.9f %.9f %.9f %.9f %.9f", k, t, vis, tct[0], tct[1], tct[2], q[0], q[1],
                    q[2], q[3]);
            for (int i = 0; i < 8; i++) fprintf(fp, " %.6f", cn[i]);
            fprintf(fp, "\n");
        }
        double T[16];
        sfm_render_tag_to_world(sc, T);
        fprintf(fa, "# AprilTag on the back wall. Tag frame (libapriltag): origin at the tag centre, x right, y down\n"
                    "# (upright, seen from the front), z into the wall. T_world_tag: row-major 4x4, X_world = T X_tag.\n"
                    "# size_m: edge of the black square; a white quiet zone of %d cells surrounds it (cell = size/%d).\n",
                R_TAG_QUIET, sc->tag_D - 2 * R_TAG_QUIET);
        fprintf(fa, "family %s\nid %d\nsize_m %.9g\nT_world_tag", sc->tag_family, c->tag_id, c->tag_size);
        for (int i = 0; i < 16; i++) fprintf(fa, " %.9g", T[i]);
        fprintf(fa, "\n");

        fprintf(fs, "sfm-render scene (world: x right, y forward, z up, metres; floor z = 0)\n");
        fprintf(fs, "room: closed box [%g, %g] x [%g, %g] x [%g, %g] (left, right, front, back walls, floor, ceiling)\n",
                k_room_lo[0], k_room_hi[0], k_room_lo[1], k_room_hi[1], k_room_lo[2], k_room_hi[2]);
        for (int b = 0; b < R_NBOX; b++) {
            const box_t *bx = &sc->box[b];
            fprintf(fs, "%s: box centre (%.3f, %.3f, %.3f), size %.3f x %.3f x %.3f, yaw %.3f rad\n", bx->name,
                    bx->c[0], bx->c[1], bx->c[2], 2 * bx->h[0], 2 * bx->h[1], 2 * bx->h[2], bx->yaw);
        }
        fprintf(fs, "tag: %s id %d, %.4f m, centre (%.3f, %.3f, %.3f) on the back wall, facing -y\n", sc->tag_family,
                c->tag_id, c->tag_size, sc->tag_c[0], sc->tag_c[1], sc->tag_c[2]);
        fprintf(fs, "lighting: Lambertian, directional light, shade 0.6 + 0.4 max(0, n.l) per face\n");
        for (int g = 0; g < R_NGROUP; g++) fprintf(fs, "texture %s: %s\n", k_groups[g].name, sc->tex[g].source);
        fprintf(fs, "trajectory: %s, %d frames at %g Hz (groundtruth.tum: camera-to-world)\n",
                sfm_render_traj_name(c->traj), c->frames, c->fps);
        if (c->start_time != 0.0)
            fprintf(fs, "start time: %.9g s (frame k is the trajectory at t = %.9g + k / %g s; timestamps k / %g)\n",
                    c->start_time, c->start_time, c->fps, c->fps);
        fprintf(fs, "camera: %dx%d fx %.6g fy %.6g cx %.6g cy %.6g k1 %.6g k2 %.6g p1 %.6g p2 %.6g k3 %.6g\n",
                c->cam.width, c->cam.height, c->cam.fx, c->cam.fy, c->cam.cx, c->cam.cy, c->cam.k1, c->cam.k2,
                c->cam.p1, c->cam.p2, c->cam.k3);
        fprintf(fs, "rendering: ray casting, supersample %d (box filter), blur %d sub-frames, noise sigma %g grey "
                    "levels, seed %llu\n",
                c->supersample, c->blur, c->noise_sigma, (unsigned long long)c->seed);
    }
    FILE *all[6] = { ft, fg, f0, fa, fp, fs };
    for (int i = 0; i < 6; i++)
        if (all[i] != NULL) {
            if (ferror(all[i])) ok = 0;
            if (fclose(all[i]) != 0) ok = 0;
        }
    if (!ok && err != NULL && err[0] == '\0') set_err(err, errlen, "cannot write the text files in %s", dir);
    return ok ? 0 : -1;
}

int sfm_render_write_sequence(const render_scene_t *sc, const char *dir, int png, FILE *progress, char *err,
                              size_t errlen)
{
    if (err != NULL && errlen > 0) err[0] = '\0';
    struct stat st;
    /* mkdir -p */
    char part[1024];
    size_t dl = strlen(dir);
    if (dl == 0 || dl >= sizeof part) { set_err(err, errlen, "bad output directory name"); return 4; }
    memcpy(part, dir, dl + 1);
    for (size_t i = 1; i <= dl; i++) {
        if (part[i] != '/' && part[i] != '\0') continue;
        char keep = part[i];
        part[i] = '\0';
        if (mkdir(part, 0777) != 0 && errno != EEXIST) {
            set_err(err, errlen, "cannot create %s: %s", part, strerror(errno));
            return 4;
        }
        part[i] = keep;
    }
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
        set_err(err, errlen, "%s is not a directory", dir);
        return 4;
    }
    char path[1200], yerr[256];
    snprintf(path, sizeof path, "%s/camera.yaml", dir);
    if (sfm_camera_yaml_write(path, &sc->cfg.cam, yerr, sizeof yerr) != SFM_OK) {
        set_err(err, errlen, "%s", yerr);
        return 4;
    }
    if (write_text_files(sc, dir, err, errlen) != 0) return 4;
    const render_config_t *c = &sc->cfg;
    uint8_t *img = malloc((size_t)c->cam.width * (size_t)c->cam.height);
    if (img == NULL) { set_err(err, errlen, "out of memory"); return 1; }
    double t0 = now_s();
    int every = c->frames >= 20 ? c->frames / 20 : 1;
    for (int k = 0; k < c->frames; k++) {
        if (sfm_render_frame(sc, k, img) != 0) { free(img); set_err(err, errlen, "out of memory"); return 1; }
        snprintf(path, sizeof path, "%s/%06d.%s", dir, k, png ? "png" : "pgm");
        int r = png ? write_png(path, img, c->cam.width, c->cam.height)
                    : write_pgm(path, img, c->cam.width, c->cam.height);
        if (r != 0) {
            set_err(err, errlen, "cannot write %s: %s", path, strerror(errno));
            free(img);
            return 4;
        }
        if (progress != NULL && ((k + 1) % every == 0 || k + 1 == c->frames)) {
            double el = now_s() - t0;
            fprintf(progress, "sfm-render: frame %d/%d, %.1f ms/frame\n", k + 1, c->frames, 1e3 * el / (k + 1));
            fflush(progress);
        }
    }
    free(img);
    return 0;
}

/* ----------------------------------------------------------------- main */
#ifndef SFM_RENDER_NO_MAIN

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sfm-render --out DIR [--traj forward|sideways|fixating|hover|figure8|yaw360|orbit-in|orbit-out|\n"
            "                  yaw360t|arc] [--frames N] [--start-time 0]\n"
            "                  [--width 640 --height 480] [--fx 500 --fy 500 --cx 319.5 --cy 239.5]\n"
            "                  [--k1 0 --k2 0 --p1 0 --p2 0 --k3 0] [--lens plumb_bob|equidistant [--k4 0]|omni --xi X]\n"
            "                  [--texture photo|noise] [--photo-dir DIR]\n"
            "                  [--supersample 3] [--noise-sigma 1.0] [--blur 0] [--seed 1] [--tag-size 0.16]\n"
            "                  [--tag-id 0] [--png] [--flow] [--quiet]\n"
            "       sfm-render --out DIR --target target.yaml [--views 40] [lens, --supersample, --noise-sigma, --seed]\n"
            "                  views of a Kalibr AprilTag grid (tools/render_target.c) for `sfm calibrate`:\n"
            "                  DIR/000000.pgm ..., camera.yaml (the true lens), target.yaml, board_poses.txt,\n"
            "                  corners.csv (the true pixel of every tag corner)\n"
            "--cx, --cy default to the image centre ((width-1)/2, (height-1)/2).\n"
            "--start-time S: frame k is the trajectory at t = S + k / 30 s (timestamps stay k / 30).\n"
            "One full turn: orbit-in 420 frames, orbit-out 600, yaw360 and yaw360t frames 0..N-1;\n"
            "arc: 180 frames per 3 m pass (420 there and back). Formulas: tools/render.c.\n"
            "Writes DIR/000000.pgm ... (.png with --png), times.txt (30 Hz), camera.yaml, groundtruth.tum\n"
            "(t tx ty tz qx qy qz qw, camera-to-world), groundtruth_cam0.tum (relative to the first camera),\n"
            "tag.txt, tag_poses.txt (camera-from-tag, libapriltag frame), scene.txt.\n"
            "Ground-truth image motion: sfm_render_flow() in tools/render.h (--flow writes no files).\n"
            "--depth-at F,U,V (instead of --out): prints the scene's depth (camera z, m) under pixel (U, V) of\n"
            "frame F as JSON, with the same scene and lens options as the render.\n"
            "Exit codes: 0 ok, 2 usage, 4 output.\n");
}

static int parse_double(const char *s, double *v)
{
    char *end;
    errno = 0;
    double x = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE || !isfinite(x)) return 0;
    *v = x;
    return 1;
}

static int parse_int(const char *s, int *v)
{
    char *end;
    errno = 0;
    long x = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno == ERANGE || x < -2147483647L || x > 2147483647L) return 0;
    *v = (int)x;
    return 1;
}

int main(int argc, char **argv)
{
    render_config_t c;
    sfm_render_default_config(&c);
    const char *out = NULL;
    int png = 0, flow = 0, have_cx = 0, have_cy = 0, views = 40, depth_frame = -1;
    double depth_u = 0.0, depth_v = 0.0;
    const char *target = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { usage(stdout); return 0; }
        if (!strcmp(a, "--png")) { png = 1; continue; }
        if (!strcmp(a, "--flow")) { flow = 1; continue; }
        if (!strcmp(a, "--quiet")) { c.quiet = 1; continue; }
        if (strncmp(a, "--", 2) != 0 || i + 1 >= argc) {
            fprintf(stderr, "sfm-render: %s: %s\n", a, strncmp(a, "--", 2) ? "unexpected argument" : "missing value");
            usage(stderr);
            return 2;
        }
        const char *v = argv[++i];
        double d = 0;
        int n = 0, ok = 1;
        if (!strcmp(a, "--out")) out = v;
        else if (!strcmp(a, "--depth-at")) {
            char tail;
            ok = sscanf(v, "%d,%lf,%lf%c", &depth_frame, &depth_u, &depth_v, &tail) == 3 && depth_frame >= 0 &&
                 isfinite(depth_u) && isfinite(depth_v);
        }
        else if (!strcmp(a, "--photo-dir")) c.photo_dir = v;
        else if (!strcmp(a, "--target")) target = v;
        else if (!strcmp(a, "--views")) { ok = parse_int(v, &n) && n >= 1 && n <= 10000; views = n; }
        else if (!strcmp(a, "--traj")) ok = sfm_render_parse_traj(v, &c.traj);
        else if (!strcmp(a, "--lens")) {
            if (!strcmp(v, "plumb_bob")) c.cam.model = SFM_LENS_PLUMB_BOB;
            else if (!strcmp(v, "equidistant")) c.cam.model = SFM_LENS_EQUIDISTANT;
            else if (!strcmp(v, "omni")) c.cam.model = SFM_LENS_OMNI;
            else ok = 0;
        } else if (!strcmp(a, "--texture")) {
            if (!strcmp(v, "photo")) c.texture = RENDER_TEX_PHOTO;
            else if (!strcmp(v, "noise")) c.texture = RENDER_TEX_NOISE;
            else ok = 0;
        } else if (!strcmp(a, "--frames")) { ok = parse_int(v, &n) && n >= 1; c.frames = n; }
        else if (!strcmp(a, "--width")) { ok = parse_int(v, &n) && n >= 8 && n <= 8192; c.cam.width = n; }
        else if (!strcmp(a, "--height")) { ok = parse_int(v, &n) && n >= 8 && n <= 8192; c.cam.height = n; }
        else if (!strcmp(a, "--supersample")) { ok = parse_int(v, &n) && n >= 1 && n <= 8; c.supersample = n; }
        else if (!strcmp(a, "--blur")) { ok = parse_int(v, &n) && n >= 0 && n <= 64; c.blur = n; }
        else if (!strcmp(a, "--tag-id")) { ok = parse_int(v, &n) && n >= 0; c.tag_id = n; }
        else if (!strcmp(a, "--seed")) {
            char *end;
            errno = 0;
            unsigned long long s = strtoull(v, &end, 10);
            ok = end != v && *end == '\0' && errno == 0 && v[0] != '-';
            c.seed = (uint64_t)s;
        } else {
            ok = parse_double(v, &d);
            if (!strcmp(a, "--fx")) { c.cam.fx = d; ok = ok && d > 0; }
            else if (!strcmp(a, "--fy")) { c.cam.fy = d; ok = ok && d > 0; }
            else if (!strcmp(a, "--cx")) { c.cam.cx = d; have_cx = 1; }
            else if (!strcmp(a, "--cy")) { c.cam.cy = d; have_cy = 1; }
            else if (!strcmp(a, "--k1")) c.cam.k1 = d;
            else if (!strcmp(a, "--k2")) c.cam.k2 = d;
            else if (!strcmp(a, "--k3")) c.cam.k3 = d;
            else if (!strcmp(a, "--k4")) c.cam.k4 = d;
            else if (!strcmp(a, "--xi")) c.cam.xi = d;
            else if (!strcmp(a, "--p1")) c.cam.p1 = d;
            else if (!strcmp(a, "--p2")) c.cam.p2 = d;
            else if (!strcmp(a, "--noise-sigma")) { c.noise_sigma = d; ok = ok && d >= 0; }
            else if (!strcmp(a, "--tag-size")) { c.tag_size = d; ok = ok && d > 0 && d <= 1.0; }
            else if (!strcmp(a, "--start-time")) { c.start_time = d; ok = ok && fabs(d) <= 1e6; }
            else {
                fprintf(stderr, "sfm-render: unknown option %s\n", a);
                usage(stderr);
                return 2;
            }
        }
        if (!ok) {
            fprintf(stderr, "sfm-render: %s: bad value '%s'\n", a, v);
            return 2;
        }
    }
    /* principal point: the image centre unless given */
    if (!have_cx) c.cam.cx = 0.5 * (c.cam.width - 1);
    if (!have_cy) c.cam.cy = 0.5 * (c.cam.height - 1);
    if (depth_frame >= 0) {
        /* the scene's depth under one pixel: what a consistency test needs to
         * put the filter's positions in metres by the filter's own unit
         * (sfm replay --summary-json's scale_reference), not by a fit */
        if (depth_frame >= c.frames) {
            fprintf(stderr, "sfm-render: --depth-at frame %d: the sequence has %d frames\n", depth_frame, c.frames);
            return 2;
        }
        char derr[512] = "";
        c.quiet = 1;
        render_scene_t *ds = sfm_render_scene_create(&c, derr, sizeof derr);
        if (ds == NULL) {
            fprintf(stderr, "sfm-render: %s\n", derr);
            return 2;
        }
        double X[3], R[9], pc[3];
        int hit = sfm_render_raycast(ds, depth_frame, depth_u, depth_v, X);
        sfm_render_pose(ds, depth_frame, R, pc);
        sfm_render_scene_destroy(ds);
        if (hit < 0) {
            fprintf(stderr, "sfm-render: --depth-at: pixel (%g, %g) cannot be undistorted\n", depth_u, depth_v);
            return 2;
        }
        double z = 0.0;   /* camera z of X: R_wc's third column . (X - p_wc) */
        for (int k = 0; k < 3; k++) z += R[k * 3 + 2] * (X[k] - pc[k]);
        printf("{\"frame\": %d, \"u\": %.4f, \"v\": %.4f, \"depth_m\": %.6f, \"X_world_m\": [%.6f, %.6f, %.6f]}\n",
               depth_frame, depth_u, depth_v, z, X[0], X[1], X[2]);
        return 0;
    }
    if (out == NULL) {
        fprintf(stderr, "sfm-render: missing --out DIR\n");
        usage(stderr);
        return 2;
    }
    if (target != NULL) {
        char terr[512] = "";
        if (sfm_camera_check(&c.cam) != SFM_CAMERA_OK) {
            fprintf(stderr, "sfm-render: the lens is out of range (sfm_camera_check)\n");
            return 2;
        }
        double t0 = now_s();
        int trc = sfm_render_target_write(&c.cam, target, views, c.supersample, c.noise_sigma, c.seed, out,
                                          c.quiet ? NULL : stderr, terr, sizeof terr);
        if (trc != 0) fprintf(stderr, "sfm-render: %s\n", terr);
        else printf("sfm-render: wrote %d views of %s to %s in %.2f s\n", views, target, out, now_s() - t0);
        return trc;
    }
    if (flow && !c.quiet)
        fprintf(stderr, "sfm-render: note: --flow writes no files; ground-truth flow is sfm_render_flow() "
                        "(tools/render.h)\n");
    char err[512] = "";
    double t0 = now_s();
    render_scene_t *sc = sfm_render_scene_create(&c, err, sizeof err);
    if (sc == NULL) {
        fprintf(stderr, "sfm-render: %s\n", err);
        return 2;
    }
    double t1 = now_s();
    int nnoise = 0;
    for (int g = 0; g < R_NGROUP; g++) nnoise += strncmp(sc->tex[g].source, "noise", 5) == 0;
    if (!c.quiet)
        fprintf(stderr, "sfm-render: scene ready in %.2f s (%s, %s textures%s); rendering %d frames %dx%d, "
                        "supersample %d\n",
                t1 - t0, sfm_render_traj_name(c.traj), c.texture == RENDER_TEX_PHOTO ? "photo" : "noise",
                c.texture == RENDER_TEX_PHOTO && nnoise > 0 ? ", some replaced by noise" : "", c.frames,
                c.cam.width, c.cam.height, c.supersample);
    int rc = sfm_render_write_sequence(sc, out, png, c.quiet ? NULL : stderr, err, sizeof err);
    if (rc != 0) fprintf(stderr, "sfm-render: %s\n", err);
    else
        printf("sfm-render: wrote %d frames to %s in %.2f s (%.1f ms/frame)\n", c.frames, out, now_s() - t1,
               1e3 * (now_s() - t1) / c.frames);
    sfm_render_scene_destroy(sc);
    return rc;
}
#endif
