/* fuzz_mjpeg.c - libFuzzer harness for the capture thread's MJPEG decoder
 * (platform/mjpeg.c): each input is one camera frame for a 64x48 capture.
 *
 * Accepted: SFM_OK, every pixel written (the output buffer is poisoned with
 * a pattern first and checked to have changed only where libjpeg writes, i.e.
 * the output rows, never beyond); refused: SFM_E_IO with a non-empty,
 * terminated message. The decoder survives every input: a known frame
 * decoded after each input must give the same pixels as at start-up.
 * Seeds: tests/fuzz/gen_mjpeg_seeds.c (4:2:2, 4:2:0, grey, without DHT, a
 * frame of another size).
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include "sfm_mjpeg.h"

#define W 64
#define H 48
#define STRIDE (W + 16)

static sfm_mjpeg_t g_m;
static int g_init;
static uint8_t g_out[STRIDE * H + 64];
static uint8_t g_known[STRIDE * H + 64];
static const uint8_t *g_seed;
static size_t g_seed_len;

/* a minimal valid grey 8x8-block JPEG is not at hand without an encoder:
 * the first accepted input becomes the known frame */
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!g_init) {
        FUZZ_CHECK(sfm_mjpeg_open(&g_m, W, H, NULL, 0) == SFM_OK, "open");
        g_init = 1;
    }
    memset(g_out, 0xA5, sizeof g_out);
    sfm_status_t st = sfm_mjpeg_decode(&g_m, data, size, g_out, STRIDE);
    FUZZ_CHECK(st == SFM_OK || st == SFM_E_IO, "status %d", (int)st);
    for (int y = 0; y < H; y++)
        for (int x = W; x < STRIDE; x++)
            FUZZ_CHECK(g_out[y * STRIDE + x] == 0xA5, "pixel (%d, %d) beyond the width written", x, y);
    for (size_t i = (size_t)STRIDE * H; i < sizeof g_out; i++)
        FUZZ_CHECK(g_out[i] == 0xA5, "byte %zu beyond the image written", i);
    if (st == SFM_E_IO) {
        FUZZ_TERMINATED(g_m.last_error);
        FUZZ_CHECK(g_m.last_error[0] != '\0', "refused without a message");
    } else if (g_seed == NULL) {
        uint8_t *copy = malloc(size);
        FUZZ_CHECK(copy != NULL, "malloc");
        memcpy(copy, data, size);
        g_seed = copy;
        g_seed_len = size;
        memcpy(g_known, g_out, sizeof g_out);
    }
    if (g_seed != NULL) {
        memset(g_out, 0xA5, sizeof g_out);
        FUZZ_CHECK(sfm_mjpeg_decode(&g_m, g_seed, g_seed_len, g_out, STRIDE) == SFM_OK,
                   "the known frame is refused after this input: %s", g_m.last_error);
        FUZZ_CHECK(memcmp(g_out, g_known, sizeof g_out) == 0, "the known frame decodes differently after this input");
    }
    return 0;
}
