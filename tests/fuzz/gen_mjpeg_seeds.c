/* gen_mjpeg_seeds.c - writes the MJPEG seed corpus (make fuzz-seeds): 64x48
 * frames as cameras send them (4:2:2 YCbCr, 4:2:0, grey, 4:2:2 without its
 * Huffman tables as UVC MJPEG omits them) and one 32x24 frame (another
 * size), encoded by libjpeg from a textured picture. Usage: gen_mjpeg_seeds DIR */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>

static unsigned char pic[64 * 48 * 3];

static unsigned long enc(unsigned char **out, int w, int h, int comps, int hs, int vs)
{
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    unsigned long len = 0;
    *out = NULL;
    jpeg_mem_dest(&c, out, &len);
    c.image_width = (JDIMENSION)w;
    c.image_height = (JDIMENSION)h;
    c.input_components = comps;
    c.in_color_space = comps == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, 75, TRUE);
    if (comps == 3) {
        c.comp_info[0].h_samp_factor = hs;
        c.comp_info[0].v_samp_factor = vs;
    }
    jpeg_start_compress(&c, TRUE);
    unsigned char row[64 * 3];
    while (c.next_scanline < c.image_height) {
        for (int x = 0; x < w; x++)
            for (int k = 0; k < comps; k++)
                row[x * comps + k] = (unsigned char)(((x / 8 + (int)c.next_scanline / 8) % 2) * 120 + x * 2 + k * 9);
        JSAMPROW r = row;
        jpeg_write_scanlines(&c, &r, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    return len;
}

static void put(const char *dir, const char *name, const unsigned char *b, unsigned long n)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "wb");
    if (!f || fwrite(b, 1, n, f) != n || fclose(f) != 0) {
        perror(p);
        exit(1);
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) return 2;
    (void)pic;
    unsigned char *b;
    unsigned long n = enc(&b, 64, 48, 3, 2, 1);
    put(argv[1], "yuv422.jpg", b, n);
    /* without DHT segments (0xFFC4) */
    unsigned char *s = malloc(n);
    unsigned long i = 2, o = 2;
    memcpy(s, b, 2);
    while (i + 4 <= n && b[i] == 0xFF && b[i + 1] != 0xDA) {
        unsigned long seg = 2ul + ((unsigned long)b[i + 2] << 8 | b[i + 3]);
        if (b[i + 1] != 0xC4) { memcpy(s + o, b + i, seg); o += seg; }
        i += seg;
    }
    memcpy(s + o, b + i, n - i);
    put(argv[1], "yuv422_nodht.jpg", s, o + n - i);
    free(s);
    free(b);
    n = enc(&b, 64, 48, 3, 2, 2);
    put(argv[1], "yuv420.jpg", b, n);
    free(b);
    n = enc(&b, 64, 48, 1, 1, 1);
    put(argv[1], "grey.jpg", b, n);
    free(b);
    n = enc(&b, 32, 24, 1, 1, 1);
    put(argv[1], "other_size.jpg", b, n);
    free(b);
    return 0;
}
