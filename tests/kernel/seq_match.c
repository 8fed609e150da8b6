/* seq_match.c - guest program: which source frame is each recorded frame?
 *   seq_match RECDIR SRCDIR N
 * RECDIR is what `sfm run --record` wrote (the frames the filter processed),
 * SRCDIR the sequence vivid_feed played (N frames). vivid's loopback copies
 * bytes exactly, so a recorded frame either equals one source frame or is
 * not a looped frame at all (vivid's own test pattern after the output side
 * stopped). Prints "match I K" per recorded frame (K = -1: none) and
 * "seq_match: R recorded, M matched, U unmatched, D distinct source frames,
 * repeats P, skipped S". */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXF 400

static uint8_t *load(const char *path, long *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    *len = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *p = malloc((size_t)*len + 1);
    if (p && fread(p, 1, (size_t)*len, f) != (size_t)*len) { free(p); p = NULL; }
    fclose(f);
    if (!p) return NULL;
    /* keep the pixels only: headers may differ in whitespace */
    int w = 0, h = 0, mx = 0, off = 0;
    p[*len] = 0;
    if (sscanf((const char *)p, "P5 %d %d %d%n", &w, &h, &mx, &off) != 3 || (long)off + 1 + (long)w * h > *len) {
        free(p);
        return NULL;
    }
    *len = (long)w * h;
    memmove(p, p + off + 1, (size_t)*len);
    return p;
}

int main(int argc, char **argv)
{
    if (argc != 4) { fprintf(stderr, "usage: seq_match RECDIR SRCDIR N\n"); return 2; }
    int n = atoi(argv[3]);
    if (n < 1 || n > MAXF) return 2;
    static uint8_t *src[MAXF];
    static long srclen[MAXF];
    char p[600];
    for (int k = 0; k < n; k++) {
        snprintf(p, sizeof p, "%s/%06d.pgm", argv[2], k);
        if (!(src[k] = load(p, &srclen[k]))) { fprintf(stderr, "seq_match: %s: cannot read\n", p); return 1; }
    }
    static int seen[MAXF];
    int rec = 0, matched = 0, repeats = 0, last = -1, maxk = -1, mink = n;
    for (int i = 0; i < 100000; i++) {
        long len;
        snprintf(p, sizeof p, "%s/%06d.pgm", argv[1], i);
        uint8_t *r = load(p, &len);
        if (!r) break;
        rec++;
        int k = -1;
        /* search near the previous match first: frames mostly advance */
        for (int d = 0; d < n && k < 0; d++) {
            int c1 = (last < 0 ? 0 : last) + d, c2 = (last < 0 ? 0 : last) - d;
            if (c1 < n && srclen[c1] == len && !memcmp(src[c1], r, (size_t)len)) k = c1;
            else if (d && c2 >= 0 && srclen[c2] == len && !memcmp(src[c2], r, (size_t)len)) k = c2;
        }
        printf("match %d %d\n", i, k);
        if (k >= 0) {
            matched++;
            if (k == last) repeats++;
            seen[k] = 1;
            last = k;
            if (k > maxk) maxk = k;
            if (k < mink) mink = k;
        }
        free(r);
    }
    int distinct = 0;
    for (int k = 0; k < n; k++) distinct += seen[k];
    int skipped = maxk >= mink ? (maxk - mink + 1) - distinct : 0;
    printf("seq_match: %d recorded, %d matched, %d unmatched, %d distinct source frames (%d..%d), repeats %d, "
           "skipped %d\n", rec, matched, rec - matched, distinct, mink, maxk, repeats, skipped);
    return 0;
}
