/* mjpeg.c - Motion-JPEG to grey with libjpeg-turbo, no heap per frame (see
 * sfm_mjpeg.h for why the libjpeg API and how its memory manager is owned).
 *
 * libjpeg reports errors through error_exit, which must not return: the
 * decoder longjmps back into sfm_mjpeg_decode (the platform layer's only
 * setjmp; the portable core has none), aborts the frame and returns a status.
 * No state crosses frames: the tables a frame defines are forgotten before
 * the next one (sfm_mjpeg_decode). */
#include "sfm_mjpeg.h"

#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>

#define ARENA_ALIGN 64u   /* libjpeg-turbo's SIMD row accesses need 32 */

typedef struct {
    unsigned char *base;
    size_t size, used, peak;
} arena_t;

typedef struct {
    struct jpeg_error_mgr pub;
    jmp_buf jb;
} err_mgr_t;

typedef struct {
    struct jpeg_decompress_struct d;   /* first: libjpeg's cinfo */
    err_mgr_t err;
    arena_t perm, image;
    void (*lib_self_destruct)(j_common_ptr);
    struct jpeg_source_mgr src;        /* the frame in memory (ours: nothing allocated) */
    char msg[JMSG_LENGTH_MAX + 80];    /* the first warning or our own reason */
    int nwarn, have_msg, created;
    unsigned char *arena_mem;
} impl_t;

static impl_t *impl_of(j_common_ptr ci) { return (impl_t *)ci->client_data; }

static void set_msg(impl_t *I, const char *s)
{
    if (I->have_msg) return;
    snprintf(I->msg, sizeof I->msg, "%s", s);
    I->have_msg = 1;
}

static void fail_now(j_common_ptr ci, const char *why)
{
    set_msg(impl_of(ci), why);
    (*ci->err->error_exit)(ci);
}

/* ---- error manager ---- */

static void on_error_exit(j_common_ptr ci)
{
    impl_t *I = impl_of(ci);
    if (!I->have_msg) {
        char b[JMSG_LENGTH_MAX];
        (*ci->err->format_message)(ci, b);
        set_msg(I, b);
    }
    longjmp(I->err.jb, 1);
}

/* level < 0: a warning, i.e. damaged data libjpeg would conceal (a truncated
 * frame padded with grey, corrupt entropy data): the frame is refused. */
static void on_emit_message(j_common_ptr ci, int level)
{
    if (level >= 0) return;   /* trace messages */
    impl_t *I = impl_of(ci);
    ci->err->num_warnings++;
    if (I->nwarn++ == 0) {
        char b[JMSG_LENGTH_MAX];
        (*ci->err->format_message)(ci, b);
        set_msg(I, b);
    }
}

static void on_output_message(j_common_ptr ci) { (void)ci; }

/* ---- memory manager on two arenas ---- */

static void *arena_take(j_common_ptr ci, int pool_id, size_t n)
{
    impl_t *I = impl_of(ci);
    arena_t *a = pool_id == JPOOL_PERMANENT ? &I->perm : pool_id == JPOOL_IMAGE ? &I->image : NULL;
    if (a == NULL) fail_now(ci, "libjpeg asked for an unknown memory pool");
    size_t r = (n + ARENA_ALIGN - 1u) & ~(size_t)(ARENA_ALIGN - 1u);
    if (r < n || r > a->size - a->used) {
        char b[160];
        snprintf(b, sizeof b, "JPEG frame needs more than the %s arena's %zu bytes (sfm_mjpeg.h)",
                 a == &I->perm ? "permanent" : "image", a->size);
        fail_now(ci, b);
    }
    void *p = a->base + a->used;
    a->used += r;
    if (a->used > a->peak) a->peak = a->used;
    return p;
}

static void *mm_alloc_small(j_common_ptr ci, int pool_id, size_t n) { return arena_take(ci, pool_id, n); }
static void *mm_alloc_large(j_common_ptr ci, int pool_id, size_t n) { return arena_take(ci, pool_id, n); }

static JSAMPARRAY mm_alloc_sarray(j_common_ptr ci, int pool_id, JDIMENSION per_row, JDIMENSION rows)
{
    size_t rb = ((size_t)per_row * sizeof(JSAMPLE) + ARENA_ALIGN - 1u) & ~(size_t)(ARENA_ALIGN - 1u);
    JSAMPARRAY a = arena_take(ci, pool_id, (size_t)rows * sizeof(JSAMPROW));
    unsigned char *data = arena_take(ci, pool_id, rb * (size_t)rows);
    for (JDIMENSION i = 0; i < rows; i++) a[i] = (JSAMPROW)(data + (size_t)i * rb);
    return a;
}

static JBLOCKARRAY mm_alloc_barray(j_common_ptr ci, int pool_id, JDIMENSION per_row, JDIMENSION rows)
{
    size_t rb = (size_t)per_row * sizeof(JBLOCK);
    JBLOCKARRAY a = arena_take(ci, pool_id, (size_t)rows * sizeof(JBLOCKROW));
    unsigned char *data = arena_take(ci, pool_id, rb * (size_t)rows);
    for (JDIMENSION i = 0; i < rows; i++) a[i] = (JBLOCKROW)(void *)(data + (size_t)i * rb);
    return a;
}

/* Whole-image buffers are what progressive and multi-scan JPEG need; UVC
 * cameras send one interleaved scan. */
static jvirt_sarray_ptr mm_request_virt_sarray(j_common_ptr ci, int pool_id, boolean pre_zero, JDIMENSION per_row,
                                               JDIMENSION rows, JDIMENSION maxaccess)
{
    (void)pool_id; (void)pre_zero; (void)per_row; (void)rows; (void)maxaccess;
    fail_now(ci, "progressive or multi-scan JPEG is not supported (camera MJPEG is baseline, one scan)");
    return NULL;
}

static jvirt_barray_ptr mm_request_virt_barray(j_common_ptr ci, int pool_id, boolean pre_zero, JDIMENSION per_row,
                                               JDIMENSION rows, JDIMENSION maxaccess)
{
    (void)pool_id; (void)pre_zero; (void)per_row; (void)rows; (void)maxaccess;
    fail_now(ci, "progressive or multi-scan JPEG is not supported (camera MJPEG is baseline, one scan)");
    return NULL;
}

static void mm_realize_virt_arrays(j_common_ptr ci) { (void)ci; }   /* none requested */

static JSAMPARRAY mm_access_virt_sarray(j_common_ptr ci, jvirt_sarray_ptr p, JDIMENSION s, JDIMENSION n, boolean w)
{
    (void)p; (void)s; (void)n; (void)w;
    fail_now(ci, "libjpeg accessed a whole-image buffer that was never allocated");
    return NULL;
}

static JBLOCKARRAY mm_access_virt_barray(j_common_ptr ci, jvirt_barray_ptr p, JDIMENSION s, JDIMENSION n, boolean w)
{
    (void)p; (void)s; (void)n; (void)w;
    fail_now(ci, "libjpeg accessed a whole-image buffer that was never allocated");
    return NULL;
}

static void mm_free_pool(j_common_ptr ci, int pool_id)
{
    impl_t *I = impl_of(ci);
    I->image.used = 0;
    if (pool_id == JPOOL_PERMANENT) I->perm.used = 0;
}

static void mm_self_destruct(j_common_ptr ci)
{
    impl_t *I = impl_of(ci);
    I->image.used = I->perm.used = 0;
    /* libjpeg's own manager frees what jpeg_create_decompress allocated
     * before the switch, and itself */
    (*I->lib_self_destruct)(ci);
}

/* ---- source: the whole frame in memory ---- */

static const JOCTET k_eoi[2] = { 0xFF, JPEG_EOI };

static void src_init(j_decompress_ptr d) { (void)d; }
static void src_term(j_decompress_ptr d) { (void)d; }

/* The frame ended before its EOI marker: a truncated frame. libjpeg is fed
 * an EOI (and would pad the picture with grey); the frame is refused. */
static boolean src_fill(j_decompress_ptr d)
{
    impl_t *I = impl_of((j_common_ptr)d);
    set_msg(I, "truncated JPEG frame (data ends before the EOI marker)");
    I->nwarn++;
    d->src->next_input_byte = k_eoi;
    d->src->bytes_in_buffer = 2;
    return TRUE;
}

static void src_skip(j_decompress_ptr d, long n)
{
    struct jpeg_source_mgr *s = d->src;
    if (n <= 0) return;
    if ((size_t)n > s->bytes_in_buffer) {
        s->bytes_in_buffer = 0;
        src_fill(d);
        return;
    }
    s->next_input_byte += n;
    s->bytes_in_buffer -= (size_t)n;
}

/* ---- API ---- */

static void set_err(char *err, size_t errlen, const char *s)
{
    if (err != NULL && errlen > 0) snprintf(err, errlen, "%s", s);
}

sfm_status_t sfm_mjpeg_open(sfm_mjpeg_t *m, int width, int height, char *err, size_t errlen)
{
    if (err != NULL && errlen > 0) err[0] = '\0';
    if (m == NULL) return SFM_E_ARG;
    memset(m, 0, sizeof *m);
    if (width <= 0 || height <= 0 || width > 8192 || height > 8192) {
        set_err(err, errlen, "mjpeg: frame size out of range 1..8192");
        return SFM_E_ARG;
    }
    impl_t *I = calloc(1, sizeof *I);
    size_t img = SFM_MJPEG_ARENA_IMAGE_BASE + (size_t)SFM_MJPEG_ARENA_IMAGE_PER_COLUMN * (size_t)width;
    unsigned char *mem = I ? aligned_alloc(ARENA_ALIGN, SFM_MJPEG_ARENA_PERM_BYTES + img) : NULL;
    if (I == NULL || mem == NULL) {
        free(I);
        set_err(err, errlen, "mjpeg: cannot allocate the decoder arenas");
        return SFM_E_FULL;
    }
    /* touch the arenas now: no page fault on the first frames */
    memset(mem, 0, SFM_MJPEG_ARENA_PERM_BYTES + img);
    I->arena_mem = mem;
    I->perm = (arena_t){ mem, SFM_MJPEG_ARENA_PERM_BYTES, 0, 0 };
    I->image = (arena_t){ mem + SFM_MJPEG_ARENA_PERM_BYTES, img, 0, 0 };
    I->d.err = jpeg_std_error(&I->err.pub);
    I->err.pub.error_exit = on_error_exit;
    I->err.pub.emit_message = on_emit_message;
    I->err.pub.output_message = on_output_message;
    I->d.client_data = I;
    I->src.init_source = src_init;
    I->src.fill_input_buffer = src_fill;
    I->src.skip_input_data = src_skip;
    I->src.resync_to_restart = jpeg_resync_to_restart;
    I->src.term_source = src_term;
    if (setjmp(I->err.jb)) {   /* jpeg_create_decompress failed (no memory) */
        set_err(err, errlen, I->msg);
        free(mem);
        free(I);
        return SFM_E_FULL;
    }
    jpeg_create_decompress(&I->d);
    I->created = 1;
    struct jpeg_memory_mgr *mm = I->d.mem;
    I->lib_self_destruct = mm->self_destruct;
    mm->alloc_small = mm_alloc_small;
    mm->alloc_large = mm_alloc_large;
    mm->alloc_sarray = mm_alloc_sarray;
    mm->alloc_barray = mm_alloc_barray;
    mm->request_virt_sarray = mm_request_virt_sarray;
    mm->request_virt_barray = mm_request_virt_barray;
    mm->realize_virt_arrays = mm_realize_virt_arrays;
    mm->access_virt_sarray = mm_access_virt_sarray;
    mm->access_virt_barray = mm_access_virt_barray;
    mm->free_pool = mm_free_pool;
    mm->self_destruct = mm_self_destruct;
    m->width = width;
    m->height = height;
    m->impl = I;
    return SFM_OK;
}

static sfm_status_t refuse(sfm_mjpeg_t *m, impl_t *I)
{
    snprintf(m->last_error, sizeof m->last_error, "%.190s", I->have_msg ? I->msg : "JPEG frame refused");
    m->failed++;
    return SFM_E_IO;
}

sfm_status_t sfm_mjpeg_decode(sfm_mjpeg_t *m, const uint8_t *jpg, size_t len, uint8_t *dst, int stride)
{
    if (m == NULL || m->impl == NULL || jpg == NULL || dst == NULL || stride < m->width) return SFM_E_ARG;
    impl_t *I = m->impl;
    struct jpeg_decompress_struct *d = &I->d;
    I->nwarn = 0;
    I->have_msg = 0;
    I->err.pub.num_warnings = 0;
    if (len < 4 || jpg[0] != 0xFF || jpg[1] != 0xD8) {
        set_msg(I, len < 4 ? "JPEG frame shorter than 4 bytes" : "not a JPEG frame (no SOI marker)");
        return refuse(m, I);
    }
    if (setjmp(I->err.jb)) {
        jpeg_abort_decompress(d);
        return refuse(m, I);
    }
    /* Every frame stands alone. libjpeg keeps quantisation and Huffman tables
     * across images (for abbreviated streams), so a frame without DHT would
     * decode with whatever a previous frame, damaged or not, defined (the
     * fuzzer found it). Forget them: a frame without DHT gets the standard
     * tables (jinit_huff_decoder installs them when absent), one without DQT
     * is refused. They live in the permanent arena, reset with them. */
    for (int i = 0; i < NUM_QUANT_TBLS; i++) d->quant_tbl_ptrs[i] = NULL;
    for (int i = 0; i < NUM_HUFF_TBLS; i++) d->dc_huff_tbl_ptrs[i] = d->ac_huff_tbl_ptrs[i] = NULL;
    I->perm.used = 0;
    I->src.next_input_byte = jpg;
    I->src.bytes_in_buffer = len;
    d->src = &I->src;
    if (jpeg_read_header(d, TRUE) != JPEG_HEADER_OK) fail_now((j_common_ptr)d, "JPEG stream without an image");
    if (d->image_width != (JDIMENSION)m->width || d->image_height != (JDIMENSION)m->height) {
        char b[120];
        snprintf(b, sizeof b, "JPEG frame is %ux%u, the capture is %dx%d", (unsigned)d->image_width,
                 (unsigned)d->image_height, m->width, m->height);
        fail_now((j_common_ptr)d, b);
    }
    if (d->progressive_mode) fail_now((j_common_ptr)d, "progressive JPEG is not supported (camera MJPEG is baseline)");
    d->out_color_space = JCS_GRAYSCALE;
    d->dct_method = JDCT_ISLOW;
    d->do_fancy_upsampling = FALSE;
    d->buffered_image = FALSE;
    d->raw_data_out = FALSE;
    d->scale_num = d->scale_denom = 1;
    jpeg_start_decompress(d);
    if (d->output_width != (JDIMENSION)m->width || d->output_height != (JDIMENSION)m->height ||
        d->output_components != 1)
        fail_now((j_common_ptr)d, "libjpeg's output is not the frame's size in grey");
    /* bounded: each call returns at least one row or raises an error (a
     * suspending source is not used: the whole frame is in memory) */
    for (int guard = 0; d->output_scanline < d->output_height && guard <= m->height; guard++) {
        JSAMPROW rows[16];
        JDIMENSION n = d->output_height - d->output_scanline;
        if (n > 16) n = 16;
        for (JDIMENSION k = 0; k < n; k++) rows[k] = dst + (size_t)(d->output_scanline + k) * (size_t)stride;
        if (jpeg_read_scanlines(d, rows, n) == 0) fail_now((j_common_ptr)d, "libjpeg returned no row");
    }
    if (d->output_scanline < d->output_height) fail_now((j_common_ptr)d, "JPEG frame ended early");
    size_t used = I->image.peak;
    jpeg_finish_decompress(d);
    if (used > m->peak_image_bytes) m->peak_image_bytes = used;
    m->perm_bytes = I->perm.used;
    if (I->nwarn > 0) return refuse(m, I);   /* truncated or corrupt: concealed by libjpeg, refused here */
    m->decoded++;
    return SFM_OK;
}

void sfm_mjpeg_close(sfm_mjpeg_t *m)
{
    if (m == NULL || m->impl == NULL) return;
    impl_t *I = m->impl;
    if (I->created) jpeg_destroy_decompress(&I->d);
    free(I->arena_mem);
    free(I);
    m->impl = NULL;
}
