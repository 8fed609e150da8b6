/* sfm_mjpeg.h - Motion-JPEG frames to 8-bit grey with libjpeg-turbo (Linux
 * platform layer; link -ljpeg). One decoder per thread (the capture thread
 * owns one).
 *
 * Why libjpeg-turbo's libjpeg API (Debian libjpeg62-turbo-dev) and not its
 * TurboJPEG API (libturbojpeg0-dev): both are the same library and the same
 * SIMD decoder, but every decode through either allocates and frees its
 * per-image working memory (the JPOOL_IMAGE pool: Huffman tables, the
 * coefficient and sample row buffers) with malloc, and only the libjpeg API
 * lets the caller own that memory. Its memory manager is a table of function
 * pointers in the decompressor (struct jpeg_memory_mgr, jpeglib.h); after
 * jpeg_create_decompress sfm_mjpeg_open points them at two bump arenas
 * allocated once at open (a "permanent" one for the tables a frame defines,
 * an image one for its buffers, both reset for every frame), so a decode
 * makes no heap call (tests/unit/test_mjpeg.c counts them). No state crosses
 * frames: a frame without Huffman tables gets the standard ones, never the
 * tables of the frame before (libjpeg keeps them across images otherwise).
 *
 * Output: the luma (JCS_GRAYSCALE from YCbCr or grey JPEGs; libjpeg then
 * skips the chroma IDCT and upsampling), the accurate integer IDCT
 * (JDCT_ISLOW, bit-exact between libjpeg-turbo's C and SIMD paths: the same
 * frame gives the same pixels on x86 and arm64). Baseline and extended
 * sequential JPEG with one scan, what UVC cameras send; progressive or
 * multi-scan JPEG (which needs whole-image coefficient buffers) is refused
 * with a message. Huffman tables absent from the stream (most UVC MJPEG
 * frames omit DHT) are libjpeg's standard ones, as the UVC payload format
 * specifies.
 *
 * A frame whose size is not the expected one, a truncated frame (libjpeg
 * would pad it with grey and warn), corrupt entropy data (a warning too) or
 * any libjpeg error makes sfm_mjpeg_decode return an error with libjpeg's
 * message: a damaged frame is dropped, never handed to the tracker.
 */
#ifndef SFM_MJPEG_H
#define SFM_MJPEG_H

#include <stddef.h>
#include <stdint.h>

#include "sfm_status.h"

/* Arena sizes. The permanent pool holds the tables a frame defines or the
 * standard Huffman tables (measured 1.7 kB); the image pool one frame's
 * decoder modules and row buffers: 19.6 kB at 320x240 and 26.8 kB at
 * 640x480 for 4:2:2, 4:2:0 and grey JPEG (build/tests/test_mjpeg prints the
 * peaks and checks a 4x margin). The image arena grows with the width
 * (row buffers are a few MCU rows tall), with room for 4:4:4 and unusual
 * sampling factors; a frame that needs more is refused with a message. */
#define SFM_MJPEG_ARENA_PERM_BYTES (64u * 1024u)
#define SFM_MJPEG_ARENA_IMAGE_BASE (128u * 1024u)
#define SFM_MJPEG_ARENA_IMAGE_PER_COLUMN 256u

typedef struct {
    int width, height;        /* the frame size every decode must have, pixels */
    void *impl;               /* decoder state and arenas (allocated at open) */
    uint64_t decoded, failed; /* frames decoded, frames refused */
    size_t peak_image_bytes;  /* most image-arena memory one frame used */
    size_t perm_bytes;        /* permanent-arena memory in use */
    char last_error[200];     /* libjpeg's message for the last refused frame */
} sfm_mjpeg_t;

/* Allocate the decoder and its arenas for width x height frames (1..8192).
 * SFM_OK, or SFM_E_ARG / SFM_E_FULL with a message in err (err may be NULL). */
sfm_status_t sfm_mjpeg_open(sfm_mjpeg_t *m, int width, int height, char *err, size_t errlen);
/* Decode one JPEG of len bytes into dst (width x height grey, rows stride
 * bytes apart, stride >= width). No heap call. SFM_OK; SFM_E_ARG (NULL,
 * closed, stride); SFM_E_IO when the frame is refused (wrong size,
 * truncated, corrupt, progressive, out of arena): the message is in
 * m->last_error and dst may hold part of the frame. */
sfm_status_t sfm_mjpeg_decode(sfm_mjpeg_t *m, const uint8_t *jpg, size_t len, uint8_t *dst, int stride);
/* Free everything. Safe on a zeroed or closed decoder. */
void sfm_mjpeg_close(sfm_mjpeg_t *m);

#endif
