/* fuzz_sequence.c - libFuzzer harness for image sequences and image files
 * (platform/sequence.c): sfm_sequence_open on a folder built from the
 * input, a bounded number of sfm_sequence_read / ground-truth reads, and
 * sfm_image_load_file on the first image.
 *
 * Input: byte 0 picks the layout, the rest is split at FUZZ_SEP ("\n--\n")
 * into sections (a missing or empty section: no such file):
 *   byte 0 bits 0-1: 0 plain folder, 1 EuRoC (<root>/mav0/...), 2 EuRoC
 *                    opened at the mav0 folder itself, 3 TUM (rgb.txt)
 *          bit 2:    pass the folder path with a trailing '/'
 *   section 0  the index: times.txt (plain), mav0/cam0/data.csv (EuRoC),
 *              rgb.txt (TUM)
 *   section 1  the ground truth: groundtruth.tum (plain), groundtruth.txt
 *              (TUM), mav0/state_groundtruth_estimate0/data.csv (EuRoC)
 *   section 2  the camera: camera.yaml (plain, TUM), mav0/cam0/sensor.yaml
 *   sections 3..5  images 0..2, named "<k>.png" when they start with 0x89,
 *              "<k>.pgm" otherwise, in the image folder (the root, or
 *              mav0/cam0/data for EuRoC); the index names them.
 * The folder is one per process (under /dev/shm when it exists), rewritten
 * for every input. Index files naming "..", which would reach files outside
 * it (devices, FIFOs: a hang, not a finding), are skipped.
 *
 * The heap is watched during image decoding (sanitizer malloc hooks): the
 * header promises no allocation after open but libpng's decoder state, "a
 * few tens of KiB", freed in the same decode.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include <sanitizer/allocator_interface.h>

#include "sfm_camera.h"
#include "sfm_config.h"
#include "sfm_sequence.h"

#include "fuzz_camera_ranges.h"

#define FUZZ_SEP "\n--\n"
#define FUZZ_SEP_LEN 4
#define FUZZ_SECTIONS 6
#define FUZZ_IMAGES 3
#define FUZZ_READS 2           /* frames decoded per input: the first and the last */
#define FUZZ_GT 8              /* ground-truth poses read per input */
/* Heap in use above the level at the decode's start, at most: libpng's state
 * ("a few tens of KiB") plus stdio's FILE buffer, generously. */
#define FUZZ_DECODE_HEAP_MAX (1024u * 1024u)

/* ---- heap watch -------------------------------------------------------- */

static volatile int g_watch;
static size_t g_live, g_peak, g_nallocs;

static void on_malloc(const volatile void *p, size_t n)
{
    (void)p;
    if (!g_watch) return;
    g_live += n;
    g_nallocs++;
    if (g_live > g_peak) g_peak = g_live;
}
static void on_free(const volatile void *p)
{
    if (!g_watch || !p) return;
    size_t n = __sanitizer_get_allocated_size(p);
    g_live = g_live >= n ? g_live - n : 0;
}
static void watch_begin(void)
{
    g_live = g_peak = g_nallocs = 0;
    g_watch = 1;
}
static void watch_end(const char *what)
{
    g_watch = 0;
    FUZZ_CHECK(g_peak <= FUZZ_DECODE_HEAP_MAX, "%s: %zu bytes of heap at the peak of one decode (%zu allocations)",
               what, g_peak, g_nallocs);
}

/* ---- the folder -------------------------------------------------------- */

static char g_root[256];
static char g_made[16][512];
static int g_nmade;

static void make_dir(const char *sub)
{
    char p[512];
    snprintf(p, sizeof p, "%s%s", g_root, sub);
    if (mkdir(p, 0700) != 0 && errno != EEXIST) {
        perror(p);
        abort();
    }
}

static void cleanup_files(void)
{
    while (g_nmade > 0) unlink(g_made[--g_nmade]);
}

static void cleanup_all(void)
{
    static const char *const dirs[] = { "/mav0/cam0/data", "/mav0/cam0", "/mav0/state_groundtruth_estimate0", "/mav0",
                                        "" };
    char p[512];
    cleanup_files();
    for (size_t i = 0; i < sizeof dirs / sizeof dirs[0]; i++) {
        snprintf(p, sizeof p, "%s%s", g_root, dirs[i]);
        rmdir(p);
    }
}

static int put(const char *sub, const uint8_t *d, size_t n)
{
    if (g_nmade >= 16) return -1;
    snprintf(g_made[g_nmade], sizeof g_made[0], "%s/%s", g_root, sub);
    if (fuzz_write_file(g_made[g_nmade], d, n) != 0) {
        perror(g_made[g_nmade]);
        abort();
    }
    g_nmade++;
    return 0;
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    struct stat sb;
    const char *base = stat("/dev/shm", &sb) == 0 && S_ISDIR(sb.st_mode) ? "/dev/shm" : "/tmp";
    snprintf(g_root, sizeof g_root, "%s/sfm-fuzz-seq-XXXXXX", base);
    if (!mkdtemp(g_root)) {
        perror("mkdtemp");
        abort();
    }
    make_dir("/mav0");
    make_dir("/mav0/cam0");
    make_dir("/mav0/cam0/data");
    make_dir("/mav0/state_groundtruth_estimate0");
    atexit(cleanup_all);
    __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
    return 0;
}

/* ---- checks ------------------------------------------------------------ */

static void check_camera(const sfm_camera_t *c, int w, int h)
{
    /* fitted to the images' size at open (sfm_camera_fit_size) */
    FUZZ_CHECK(c->width == w && c->height == h, "camera %dx%d, images %dx%d", c->width, c->height, w, h);
    fuzz_check_camera(c, 0);
}

static void check_image(const sfm_sequence_t *s, const sfm_image_t *img, int w, int h)
{
    FUZZ_CHECK(img->width == w && img->height == h, "image %dx%d, expected %dx%d", img->width, img->height, w, h);
    FUZZ_CHECK(img->width >= 1 && img->height >= 1 && img->width <= SFM_MAX_IMAGE_WIDTH &&
                   img->height <= SFM_MAX_IMAGE_HEIGHT,
               "image %dx%d outside 1..%dx%d", img->width, img->height, SFM_MAX_IMAGE_WIDTH, SFM_MAX_IMAGE_HEIGHT);
    FUZZ_CHECK(img->stride == img->width, "stride %d for width %d", img->stride, img->width);
    FUZZ_CHECK(img->buf == s->gray, "the image is not the reader's buffer");
    FUZZ_CHECK((size_t)img->width * (size_t)img->height <= sizeof s->gray, "image larger than the buffer");
    /* touch the last pixel: ASan would flag a view past the buffer */
    volatile uint8_t last = img->buf[(size_t)(img->height - 1) * (size_t)img->stride + (size_t)img->width - 1];
    (void)last;
}

/* check_accepted: a sequence sfm_sequence_open returned SFM_OK for
 * (include/sfm_sequence.h):
 *  - the format the files present select (EuRoC > TUM > plain);
 *  - 1 <= count <= SFM_SEQ_MAX_FRAMES; 1 <= width <= SFM_MAX_IMAGE_WIDTH,
 *    1 <= height <= SFM_MAX_IMAGE_HEIGHT;
 *  - frame timestamps finite and strictly increasing (white box: s->t);
 *    a plain folder without times.txt has t = i / 30;
 *  - names: in the pool, NUL-terminated, 1..SFM_SEQ_NAME_MAX characters;
 *  - the camera (when found) has the images' size and passes fuzz_check_camera
 *    (finite, fx, fy > 0, the SFM_RANGE_* calibration ranges);
 *  - ground truth: the count from open is what a read with out = NULL
 *    gives; poses read are finite, their times strictly increasing, and
 *    min(count, max) of them come back;
 *  - err cleared. Decoding (sfm_sequence_read) may fail (corrupt pixels),
 *    but an OK read gives a view of the reader's buffer of the sequence's
 *    size (check_image) with the frame's timestamp, and the heap stays
 *    within FUZZ_DECODE_HEAP_MAX during the decode. */
static void check_accepted(sfm_sequence_t *s, sfm_sequence_format_t want, int plain_default_times, const char *err)
{
    int n = sfm_sequence_count(s);
    FUZZ_CHECK(err[0] == '\0', "err not cleared: '%s'", err);
    FUZZ_CHECK(s->format == want, "format %d, files say %d", (int)s->format, (int)want);
    FUZZ_CHECK(n >= 1 && n <= SFM_SEQ_MAX_FRAMES && n == s->n, "count %d", n);
    FUZZ_CHECK(s->width >= 1 && s->width <= SFM_MAX_IMAGE_WIDTH && s->height >= 1 && s->height <= SFM_MAX_IMAGE_HEIGHT,
               "size %dx%d", s->width, s->height);
    FUZZ_CHECK(s->pool_used <= sizeof s->pool, "pool_used %zu", s->pool_used);
    for (int i = 0; i < n; i++) {
        FUZZ_FINITE(s->t[i]);
        if (i > 0) FUZZ_CHECK(s->t[i] > s->t[i - 1], "t[%d] = %.17g not after t[%d] = %.17g", i, s->t[i], i - 1, s->t[i - 1]);
        if (plain_default_times) FUZZ_CHECK(s->t[i] == (double)i / 30.0, "t[%d] = %.17g without times.txt", i, s->t[i]);
        FUZZ_CHECK(s->name_off[i] < s->pool_used, "name %d outside the pool", i);
        const char *nm = s->pool + s->name_off[i];
        size_t len = strnlen(nm, s->pool_used - s->name_off[i]);
        FUZZ_CHECK(len >= 1 && len <= SFM_SEQ_NAME_MAX && s->name_off[i] + len < s->pool_used, "name %d length %zu", i,
                   len);
    }
    sfm_camera_t cam;
    if (sfm_sequence_camera(s, &cam)) check_camera(&cam, s->width, s->height);

    /* ground truth */
    int n_gt = sfm_sequence_groundtruth(s, NULL, 0);
    FUZZ_CHECK(n_gt >= 0 && n_gt == s->n_gt, "ground truth count %d (open said %d)", n_gt, s->n_gt);
    if (n_gt > 0) {
        sfm_pose_stamped_t gt[FUZZ_GT];
        int got = sfm_sequence_groundtruth(s, gt, FUZZ_GT);
        int want_n = n_gt < FUZZ_GT ? n_gt : FUZZ_GT;
        FUZZ_CHECK(got == want_n, "ground truth read %d of %d", got, want_n);
        for (int i = 0; i < got; i++) {
            FUZZ_FINITE(gt[i].t);
            for (int c = 0; c < 3; c++) FUZZ_FINITE(gt[i].p[c]);
            for (int c = 0; c < 4; c++) FUZZ_FINITE(gt[i].q[c]);
            if (i > 0) FUZZ_CHECK(gt[i].t > gt[i - 1].t, "ground truth t[%d] %.17g after %.17g", i, gt[i].t, gt[i - 1].t);
        }
        sfm_pose_stamped_t lastp;
        got = sfm_sequence_groundtruth_from(s, n_gt - 1, &lastp, 1);
        FUZZ_CHECK(got == 1, "ground truth from %d: %d poses", n_gt - 1, got);
        FUZZ_FINITE(lastp.t);
        if (n_gt <= FUZZ_GT)
            FUZZ_CHECK(!memcmp(&lastp, &gt[n_gt - 1], sizeof lastp), "windowed ground-truth read differs");
    }

    /* frames: the first and the last */
    for (int r = 0; r < FUZZ_READS && r < n; r++) {
        int i = r == 0 ? 0 : n - 1;
        sfm_image_t img;
        double t = NAN;
        char rerr[256];
        memset(&img, 0, sizeof img);
        watch_begin();
        sfm_status_t st = sfm_sequence_read(s, i, &img, &t, rerr, sizeof rerr);
        watch_end("sfm_sequence_read");
        FUZZ_LOG("sequence: read %d status %d peak heap %zu %s", i, (int)st, g_peak, rerr);
        if (st == SFM_OK) {
            FUZZ_CHECK(rerr[0] == '\0', "read: err not cleared");
            check_image(s, &img, s->width, s->height);
            FUZZ_CHECK(t == s->t[i], "read: t %.17g for frame %d, table %.17g", t, i, s->t[i]);
        } else {
            FUZZ_CHECK(st == SFM_E_PARSE || st == SFM_E_IO, "read: status %d", (int)st);
            fuzz_check_err_line(rerr, sizeof rerr);
        }
        if (n == 1) break;
    }
}

/* ---- the input --------------------------------------------------------- */

static int split(const uint8_t *d, size_t n, const uint8_t *sec[FUZZ_SECTIONS], size_t len[FUZZ_SECTIONS])
{
    int k = 0;
    size_t start = 0;
    for (int i = 0; i < FUZZ_SECTIONS; i++) {
        sec[i] = NULL;
        len[i] = 0;
    }
    while (k < FUZZ_SECTIONS) {
        const uint8_t *hit = start <= n ? memmem(d + start, n - start, FUZZ_SEP, FUZZ_SEP_LEN) : NULL;
        size_t end = hit ? (size_t)(hit - d) : n;
        /* the last section takes the rest (an image may contain the separator) */
        if (k == FUZZ_SECTIONS - 1) end = n;
        sec[k] = d + start;
        len[k] = end - start;
        k++;
        if (end == n) break;
        start = end + FUZZ_SEP_LEN;
    }
    return k;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sfm_sequence_t s;
    const uint8_t *sec[FUZZ_SECTIONS];
    size_t len[FUZZ_SECTIONS];
    char err[512], path[300], name[64], first_img[600] = "";

    if (size < 1) return 0;
    int layout = data[0] & 3, slash = (data[0] >> 2) & 1;
    split(data + 1, size - 1, sec, len);
    if (len[0] && memmem(sec[0], len[0], "..", 2)) return 0; /* would leave the folder */

    cleanup_files();
    const int euroc = layout == 1 || layout == 2, tum = layout == 3;
    const char *img_dir = euroc ? "mav0/cam0/data/" : "";
    int has_index = 0, has_gt = 0;
    if (len[0]) {
        put(euroc ? "mav0/cam0/data.csv" : tum ? "rgb.txt" : "times.txt", sec[0], len[0]);
        has_index = 1;
    }
    if (len[1]) {
        put(euroc ? "mav0/state_groundtruth_estimate0/data.csv" : tum ? "groundtruth.txt" : "groundtruth.tum", sec[1],
            len[1]);
        has_gt = 1;
    }
    if (len[2]) put(euroc ? "mav0/cam0/sensor.yaml" : "camera.yaml", sec[2], len[2]);
    for (int k = 0; k < FUZZ_IMAGES; k++) {
        if (!len[3 + k]) continue;
        snprintf(name, sizeof name, "%s%d.%s", img_dir, k, sec[3 + k][0] == 0x89 ? "png" : "pgm");
        put(name, sec[3 + k], len[3 + k]);
        if (!first_img[0]) snprintf(first_img, sizeof first_img, "%s/%s", g_root, name);
    }
    (void)has_gt;

    sfm_sequence_format_t want = euroc && has_index ? SFM_SEQ_EUROC : tum && has_index ? SFM_SEQ_TUM : SFM_SEQ_PLAIN;
    snprintf(path, sizeof path, "%s%s%s", g_root, layout == 2 ? "/mav0" : "", slash ? "/" : "");
    /* opened at the mav0 folder without a data.csv: a plain folder of mav0 (no images there) */
    sfm_status_t st = sfm_sequence_open(&s, path, err, sizeof err);
    FUZZ_LOG("sequence: open status %d n %d %dx%d cam %d gt %d %s", (int)st, s.n, s.width, s.height, s.have_cam, s.n_gt, err);
    if (st == SFM_OK) {
        int plain_default = want == SFM_SEQ_PLAIN && !(has_index && !tum && !euroc);
        check_accepted(&s, want, plain_default, err);
    } else {
        FUZZ_CHECK(st == SFM_E_PARSE || st == SFM_E_IO || st == SFM_E_TIME || st == SFM_E_FULL || st == SFM_E_ARG,
                   "open: status %d", (int)st);
        FUZZ_CHECK(sfm_sequence_count(&s) == 0, "open failed but count %d", sfm_sequence_count(&s));
        fuzz_check_err_line(err, sizeof err);
        FUZZ_CHECK(err[0] != '\0', "open: no message for status %d", (int)st);
    }
    sfm_sequence_close(&s);
    FUZZ_CHECK(sfm_sequence_count(&s) == 0, "count after close");

    /* the first image alone */
    if (first_img[0]) {
        sfm_image_t img;
        memset(&img, 0, sizeof img);
        watch_begin();
        st = sfm_image_load_file(&s, first_img, &img, err, sizeof err);
        watch_end("sfm_image_load_file");
        FUZZ_LOG("sequence: load_file status %d %dx%d peak heap %zu %s", (int)st, img.width, img.height, g_peak, err);
        if (st == SFM_OK) {
            FUZZ_CHECK(err[0] == '\0', "load: err not cleared");
            check_image(&s, &img, img.width, img.height);
            FUZZ_CHECK(sfm_sequence_count(&s) == 0, "load_file left the sequence open");
        } else {
            FUZZ_CHECK(st == SFM_E_PARSE || st == SFM_E_IO, "load: status %d", (int)st);
            fuzz_check_err_line(err, sizeof err);
        }
    }
    return 0;
}
