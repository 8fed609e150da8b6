/* test_mjpeg.c - MJPEG frames through the capture thread's per-buffer path
 * (sfm_capture_push: decode straight into the ring) against libjpeg's own
 * decode, with frames this test encodes (vivid has no MJPEG):
 *   - bit-exact with a plain libjpeg grey decode of the same frame, and
 *     close to the picture that was encoded (quality 90, +-4 grey levels of
 *     pixel noise: mean |error| under 2 grey levels), for 4:2:2 (UVC's usual), 4:2:0 and grey JPEGs, at
 *     320x240 and 640x480;
 *   - frames without Huffman tables (UVC MJPEG omits DHT; the standard
 *     tables apply) give the same pixels, also right after a frame that
 *     defined its own tables (no state crosses frames: found by fuzz_mjpeg);
 *   - no heap call from the first frame on (malloc interposed, 300 frames);
 *   - truncated frames, a marker inside the entropy data, a frame of another
 *     size, non-JPEG bytes, a progressive JPEG and 3000 random byte flips are
 *     refused with a message (or decoded when a flip is harmless), never
 *     published when refused, and never crash;
 *   - the decode time (median, max) is printed; not asserted (noisy host). */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <jpeglib.h>
#include <linux/videodev2.h>

#include "check.h"
#include "sfm_capture.h"
#include "sfm_mjpeg.h"

#include "alloc_count.h"

#define MAXW 640
#define MAXH 480

static uint8_t g_src[MAXW * MAXH], g_ref[MAXW * MAXH];
static unsigned char g_jpg[4][1 << 20];
static unsigned long g_jlen[4];
static unsigned char g_tmp[1 << 20];

static int g_optimize;   /* encode with the frame's own (optimised) Huffman tables */
static uint32_t rng_state = 12345u;
static uint32_t rng(void)
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return rng_state >> 8;
}

/* a textured picture: blobs, edges and fine noise (what a tracker sees) */
static void make_picture(int w, int h, int phase)
{
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double v = 128.0 + 50.0 * sin(0.05 * x + 0.3 * phase) * cos(0.07 * y) +
                       30.0 * ((((x + 3 * phase) / 24) + (y / 24)) % 2 ? 1.0 : -1.0) + (double)(rng() % 9) - 4.0;
            g_src[y * w + x] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
        }
}

/* encode g_src as JPEG: comps 1 (grey) or 3 (YCbCr with h x v luma sampling) */
static unsigned long encode(unsigned char *out, size_t cap, int w, int h, int comps, int hs, int vs, int progressive)
{
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    unsigned char *mem = NULL;
    unsigned long len = 0;
    jpeg_mem_dest(&c, &mem, &len);
    c.image_width = (JDIMENSION)w;
    c.image_height = (JDIMENSION)h;
    c.input_components = comps;
    c.in_color_space = comps == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, 90, TRUE);
    if (comps == 3) {
        c.comp_info[0].h_samp_factor = hs;
        c.comp_info[0].v_samp_factor = vs;
    }
    if (progressive) jpeg_simple_progression(&c);
    c.optimize_coding = g_optimize ? TRUE : FALSE;
    jpeg_start_compress(&c, TRUE);
    static unsigned char row[MAXW * 3];
    while (c.next_scanline < c.image_height) {
        const uint8_t *s = g_src + (size_t)c.next_scanline * (size_t)w;
        for (int x = 0; x < w; x++)
            for (int k = 0; k < comps; k++) row[x * comps + k] = s[x];
        JSAMPROW r = row;
        jpeg_write_scanlines(&c, &r, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    if (len > cap) len = 0;
    else memcpy(out, mem, len);
    free(mem);
    return len;
}

/* libjpeg's own grey decode, its own memory manager */
static int ref_decode(const unsigned char *j, unsigned long len, uint8_t *dst, int w)
{
    struct jpeg_decompress_struct d;
    struct jpeg_error_mgr e;
    d.err = jpeg_std_error(&e);
    jpeg_create_decompress(&d);
    jpeg_mem_src(&d, j, len);
    jpeg_read_header(&d, TRUE);
    d.out_color_space = JCS_GRAYSCALE;
    d.dct_method = JDCT_ISLOW;
    d.do_fancy_upsampling = FALSE;
    jpeg_start_decompress(&d);
    while (d.output_scanline < d.output_height) {
        JSAMPROW r = dst + (size_t)d.output_scanline * (size_t)w;
        jpeg_read_scanlines(&d, &r, 1);
    }
    jpeg_finish_decompress(&d);
    jpeg_destroy_decompress(&d);
    return 0;
}

/* remove every DHT segment (0xFFC4): what UVC cameras send */
static unsigned long strip_dht(const unsigned char *in, unsigned long n, unsigned char *out)
{
    unsigned long i = 2, o = 2;
    memcpy(out, in, 2);
    while (i + 4 <= n && in[i] == 0xFF && in[i + 1] != 0xDA) {
        unsigned long seg = 2ul + ((unsigned long)in[i + 2] << 8 | in[i + 3]);
        if (in[i + 1] != 0xC4) {
            memcpy(out + o, in + i, seg);
            o += seg;
        }
        i += seg;
    }
    memcpy(out + o, in + i, n - i);
    return o + n - i;
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static sfm_capture_t C;

/* push one buffer; returns 1 when a new frame was published */
static int push_take(const unsigned char *buf, size_t len, sfm_image_t *img, double t)
{
    sfm_capture_push(&C, buf, len, t);
    return sfm_capture_latest(&C, img, NULL, NULL) == 1;
}

static void test_size(int w, int h)
{
    CHECK(sfm_capture_open_ring_only_fmt(&C, w, h, V4L2_PIX_FMT_MJPEG) == SFM_OK, "open %dx%d", w, h);
    const char *name[4] = { "4:2:2", "4:2:0", "grey", "4:2:2 without DHT" };
    make_picture(w, h, 0);
    g_jlen[0] = encode(g_jpg[0], sizeof g_jpg[0], w, h, 3, 2, 1, 0);
    g_jlen[1] = encode(g_jpg[1], sizeof g_jpg[1], w, h, 3, 2, 2, 0);
    g_jlen[2] = encode(g_jpg[2], sizeof g_jpg[2], w, h, 1, 1, 1, 0);
    g_jlen[3] = strip_dht(g_jpg[0], g_jlen[0], g_jpg[3]);
    CHECK(g_jlen[3] < g_jlen[0] && g_jlen[0] > 1000, "DHT stripped (%lu of %lu bytes)", g_jlen[3], g_jlen[0]);
    for (int k = 0; k < 4; k++) {
        sfm_image_t img;
        int ok = push_take(g_jpg[k], g_jlen[k], &img, k);
        CHECK(ok, "%dx%d %s: frame published (%s)", w, h, name[k], C.mjpeg.last_error);
        if (!ok) continue;
        ref_decode(g_jpg[k == 3 ? 0 : k], g_jlen[k == 3 ? 0 : k], g_ref, w);
        long diff = 0;
        double err = 0.0;
        for (int i = 0; i < w * h; i++) {
            diff += img.buf[i] != g_ref[i];
            err += fabs((double)img.buf[i] - (double)g_src[i]);
        }
        err /= (double)(w * h);
        printf("test_mjpeg: %dx%d %-18s %6lu bytes: %ld pixels differ from libjpeg's decode, mean |error| %.3f grey levels\n",
               w, h, name[k], g_jlen[k], diff, err);
        CHECK(diff == 0, "%dx%d %s: bit-exact with libjpeg (%ld differ)", w, h, name[k], diff);
        CHECK(err < 2.0, "%dx%d %s: close to the picture (%.3f)", w, h, name[k], err);
        CHECK(isfinite(sfm_capture_decode_ms(&C)) && sfm_capture_decode_ms(&C) >= 0.0, "decode time recorded");
    }

    /* a frame with its own Huffman tables, then one without DHT: the
     * standard tables, not the previous frame's */
    g_optimize = 1;
    unsigned long nopt = encode(g_tmp, sizeof g_tmp, w, h, 3, 2, 1, 0);
    g_optimize = 0;
    sfm_image_t img0;
    CHECK(push_take(g_tmp, nopt, &img0, 10), "optimised-table frame published");
    CHECK(push_take(g_jpg[3], g_jlen[3], &img0, 11), "frame without DHT after it published");
    ref_decode(g_jpg[0], g_jlen[0], g_ref, w);
    CHECK(memcmp(img0.buf, g_ref, (size_t)(w * h)) == 0, "frame without DHT after an optimised one: standard tables");

    /* no heap call from the first frame of a fresh decoder on */
    sfm_capture_stop(&C);
    CHECK(sfm_capture_open_ring_only_fmt(&C, w, h, V4L2_PIX_FMT_MJPEG) == SFM_OK, "reopen");
    static double times[300];
    int published = 0;
    heap_calls = 0;
    armed = 1;
    for (int i = 0; i < 300; i++) {
        int k = i % 4;
        double t0 = now_ms();
        sfm_capture_push(&C, g_jpg[k], g_jlen[k], i);
        times[i] = now_ms() - t0;
        sfm_image_t img;
        published += sfm_capture_latest(&C, &img, NULL, NULL) == 1;
    }
    armed = 0;
    printf("test_mjpeg: %dx%d: %ld heap calls over 300 decodes (%d published); image arena peak %zu of %zu bytes, "
           "permanent %zu of %u\n", w, h, heap_calls, published, C.mjpeg.peak_image_bytes,
           (size_t)SFM_MJPEG_ARENA_IMAGE_BASE + (size_t)SFM_MJPEG_ARENA_IMAGE_PER_COLUMN * (size_t)w,
           C.mjpeg.perm_bytes, SFM_MJPEG_ARENA_PERM_BYTES);
    CHECK(heap_calls == 0, "%dx%d: %ld heap calls in the MJPEG path", w, h, heap_calls);
    CHECK(published == 300, "every frame published (%d)", published);
    CHECK(C.mjpeg.peak_image_bytes * 4 <= SFM_MJPEG_ARENA_IMAGE_BASE + (size_t)SFM_MJPEG_ARENA_IMAGE_PER_COLUMN * (size_t)w,
          "image arena margin 4x (peak %zu)", C.mjpeg.peak_image_bytes);
    CHECK(C.mjpeg.perm_bytes * 4 <= SFM_MJPEG_ARENA_PERM_BYTES, "permanent arena margin 4x (%zu)", C.mjpeg.perm_bytes);
    qsort(times, 300, sizeof times[0], cmp_d);
    printf("test_mjpeg: %dx%d decode into the ring: median %.3f ms, max %.3f ms (this host, not asserted)\n", w, h,
           times[150], times[299]);

    /* refused frames: message, not published, counted */
    sfm_capture_stats_t st0, st1;
    sfm_capture_get_stats(&C, &st0);
    sfm_image_t img;
    unsigned long n = g_jlen[0];
    int refused = 0, cases = 0;
    unsigned long cuts[4] = { 3, 600, n - 3, n / 2 };
    for (int k = 0; k < 4; k++) {
        cases++;
        int pub = push_take(g_jpg[0], cuts[k], &img, 1000 + k);
        refused += !pub;
        CHECK(!pub && C.mjpeg.last_error[0], "truncated at %lu of %lu bytes refused (%s)", cuts[k], n, C.mjpeg.last_error);
    }
    printf("test_mjpeg: truncated frame: \"%s\"\n", C.mjpeg.last_error);
    memcpy(g_tmp, g_jpg[0], n);
    g_tmp[n / 2] = 0xFF;
    g_tmp[n / 2 + 1] = 0xD3;   /* RST3 without a restart interval */
    cases++;
    int pub = push_take(g_tmp, n, &img, 2000);
    refused += !pub;
    CHECK(!pub, "marker inside the entropy data refused");
    printf("test_mjpeg: marker inside the scan: \"%s\"\n", C.mjpeg.last_error);
    /* another size: the other test size's frame */
    int w2 = w == 320 ? 640 : 320, h2 = w == 320 ? 480 : 240;
    make_picture(w2, h2, 1);
    unsigned long n2 = encode(g_tmp, sizeof g_tmp, w2, h2, 1, 1, 1, 0);
    cases++;
    pub = push_take(g_tmp, n2, &img, 2001);
    refused += !pub;
    CHECK(!pub && strstr(C.mjpeg.last_error, "the capture is") != NULL, "frame of another size refused (%s)",
          C.mjpeg.last_error);
    printf("test_mjpeg: another size: \"%s\"\n", C.mjpeg.last_error);
    make_picture(w, h, 0);
    n2 = encode(g_tmp, sizeof g_tmp, w, h, 3, 2, 1, 1);
    cases++;
    pub = push_take(g_tmp, n2, &img, 2002);
    refused += !pub;
    CHECK(!pub && strstr(C.mjpeg.last_error, "progressive") != NULL, "progressive refused (%s)", C.mjpeg.last_error);
    memset(g_tmp, 0x55, 4096);
    cases++;
    pub = push_take(g_tmp, 4096, &img, 2003);
    refused += !pub;
    CHECK(!pub && strstr(C.mjpeg.last_error, "SOI") != NULL, "non-JPEG bytes refused (%s)", C.mjpeg.last_error);
    sfm_capture_get_stats(&C, &st1);
    CHECK(st1.corrupt_frames - st0.corrupt_frames == (uint64_t)refused && refused == cases,
          "refused frames counted (%llu of %d)", (unsigned long long)(st1.corrupt_frames - st0.corrupt_frames), cases);
    CHECK(strstr(st1.last_error, "MJPEG frame dropped") != NULL, "last_error names the drop (%s)", st1.last_error);
    /* the decoder still works after every refusal */
    CHECK(push_take(g_jpg[1], g_jlen[1], &img, 3000), "a good frame after the refused ones");

    /* random byte flips: decoded or refused, never a crash; published
     * frames keep their size */
    int ok = 0, bad = 0;
    for (int i = 0; i < 3000; i++) {
        memcpy(g_tmp, g_jpg[i % 3], g_jlen[i % 3]);
        int flips = 1 + (int)(rng() % 8);
        for (int f = 0; f < flips; f++) g_tmp[rng() % g_jlen[i % 3]] ^= (unsigned char)(1u << (rng() % 8));
        unsigned long len = g_jlen[i % 3] - (rng() % 4 == 0 ? rng() % g_jlen[i % 3] : 0);
        if (push_take(g_tmp, len, &img, 4000 + i)) {
            ok++;
            CHECK(img.width == w && img.height == h, "size");
        } else {
            bad++;
        }
    }
    printf("test_mjpeg: %dx%d: 3000 damaged frames: %d decoded (harmless flips), %d refused\n", w, h, ok, bad);
    CHECK(bad > 1000, "damage is mostly detected (%d refused)", bad);
    CHECK(push_take(g_jpg[0], g_jlen[0], &img, 9000), "a good frame after the damaged ones");
    ref_decode(g_jpg[0], g_jlen[0], g_ref, w);
    CHECK(memcmp(img.buf, g_ref, (size_t)(w * h)) == 0, "and it decodes bit-exact");
    sfm_capture_stop(&C);
}

int main(void)
{
    armed = 1;
    void *volatile probe = malloc(8);
    free(probe);
    armed = 0;
    CHECK(heap_calls == 2, "interposition not effective (%ld)", heap_calls);
    test_size(320, 240);
    test_size(640, 480);
    sfm_mjpeg_t m;
    CHECK(sfm_mjpeg_open(&m, 0, 10, NULL, 0) == SFM_E_ARG, "bad size refused");
    CHECK(sfm_mjpeg_decode(&m, g_jpg[0], g_jlen[0], g_ref, 640) == SFM_E_ARG, "closed decoder refused");
    sfm_mjpeg_close(&m);
    return CHECK_DONE("test_mjpeg");
}
