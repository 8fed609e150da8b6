/* sequence.c - image sequences for offline replay: plain folders of PGM/PNG,
 * EuRoC ASL and TUM RGB-D folders.
 *
 * Platform code: POSIX stdio / dirent / stat, libpng for PNG (whose error
 * handling needs setjmp/longjmp: isolated in seq_png_guarded, the only
 * function here that calls setjmp), libyaml through sfm_camera_yaml_load.
 * See include/sfm_sequence.h for the formats, the limits and the memory.
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dirent.h>
#include <sys/stat.h>

#include <png.h>

#include "sfm_camera_yaml.h"
#include "sfm_sequence.h"

#if defined(__GNUC__)
#define SEQ_PRINTF(fmt_idx, arg_idx) __attribute__((format(printf, fmt_idx, arg_idx)))
#else
#define SEQ_PRINTF(fmt_idx, arg_idx)
#endif

/* Longest field echoed back in an error message. */
#define SEQ_ECHO_MAX 40
/* Room for <img_dir>/<name>. */
#define SEQ_FULL_PATH (SFM_SEQ_PATH_MAX + 64 + SFM_SEQ_NAME_MAX + 2)
/* Frame rate assumed for a plain folder without times.txt. */
#define SEQ_DEFAULT_FPS 30.0
/* Fields kept when a line is split (EuRoC ground truth has 17). */
#define SEQ_MAX_FIELDS 24

/* ---- error reporting --------------------------------------------------- */

static void seq_one_line(char *s)
{
    for (; *s != '\0'; ++s) {
        if ((unsigned char)*s < 0x20 || (unsigned char)*s == 0x7f) {
            *s = ' ';
        }
    }
}

/* Format "<path>:<line>: <problem>" (or "<path>: <problem>" when line is 0)
 * into err and return st. */
static sfm_status_t seq_fail(sfm_status_t st, char *err, size_t errlen, const char *path,
                             unsigned long line, const char *fmt, ...) SEQ_PRINTF(6, 7);
static sfm_status_t seq_fail(sfm_status_t st, char *err, size_t errlen, const char *path,
                             unsigned long line, const char *fmt, ...)
{
    va_list ap;
    int n;

    if (err == NULL || errlen == 0) {
        return st;
    }
    if (line > 0) {
        n = snprintf(err, errlen, "%s:%lu: ", path, line);
    } else {
        n = snprintf(err, errlen, "%s: ", path);
    }
    if (n >= 0 && (size_t)n < errlen) {
        va_start(ap, fmt);
        (void)vsnprintf(err + n, errlen - (size_t)n, fmt, ap);
        va_end(ap);
    }
    seq_one_line(err);
    return st;
}

/* A field as it may appear in a message: at most SEQ_ECHO_MAX characters. */
static const char *seq_echo(const char *s, char out[SEQ_ECHO_MAX + 4])
{
    size_t n = strlen(s);

    if (n > SEQ_ECHO_MAX) {
        memcpy(out, s, SEQ_ECHO_MAX);
        memcpy(out + SEQ_ECHO_MAX, "...", 4);
    } else {
        memcpy(out, s, n + 1);
    }
    return out;
}

/* ---- files and paths --------------------------------------------------- */

static int seq_is_file(const char *path)
{
    struct stat st;

    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* snprintf into a path buffer; 0 when it does not fit. */
static int seq_join(char *out, size_t cap, const char *a, const char *b)
{
    int n = snprintf(out, cap, "%s/%s", a, b);

    return n >= 0 && (size_t)n < cap;
}

/* ---- text lines -------------------------------------------------------- */

typedef struct {
    FILE *f;
    const char *path;
    unsigned long line;
    char buf[SFM_SEQ_LINE_MAX + 2];
} seq_lines_t;

static int seq_is_blank(char c)
{
    return c == ' ' || c == '\t';
}

/* Next line that is neither blank nor a '#' comment, trimmed, in *text.
 * Returns 1 (a line), 0 (end of file) or a (negative) error status. */
static int seq_next_line(seq_lines_t *L, char **text, char *err, size_t errlen)
{
    for (;;) {
        size_t n = 0;
        int c;
        int any = 0;
        int too_long = 0;
        char *p;
        char *e;

        while ((c = getc(L->f)) != EOF) {
            any = 1;
            if (c == '\n') {
                break;
            }
            if (n < SFM_SEQ_LINE_MAX + 1) {
                L->buf[n++] = (char)c;
            } else {
                too_long = 1;
            }
        }
        if (ferror(L->f)) {
            return seq_fail(SFM_E_IO, err, errlen, L->path, L->line + 1, "read error: %s",
                            strerror(errno));
        }
        if (!any) {
            return 0;
        }
        L->line++;
        if (!too_long && n > 0 && L->buf[n - 1] == '\r') {
            n--;
        }
        if (too_long || n > SFM_SEQ_LINE_MAX) {
            return seq_fail(SFM_E_PARSE, err, errlen, L->path, L->line,
                            "line longer than %d characters", SFM_SEQ_LINE_MAX);
        }
        L->buf[n] = '\0';
        if (strlen(L->buf) != n) {
            return seq_fail(SFM_E_PARSE, err, errlen, L->path, L->line, "NUL byte in line");
        }
        p = L->buf;
        while (seq_is_blank(*p)) {
            p++;
        }
        e = p + strlen(p);
        while (e > p && seq_is_blank(e[-1])) {
            *--e = '\0';
        }
        if (*p == '\0' || *p == '#') {
            continue;
        }
        *text = p;
        return 1;
    }
}

/* Split s in place into fields: at each sep (trimming blanks around the
 * fields), or at runs of blanks when sep is 0. Returns the number of fields
 * (all of them; at most maxf are stored in f). s is already trimmed. */
static int seq_split(char *s, char sep, char **f, int maxf)
{
    int n = 0;

    if (sep == 0) {
        while (*s != '\0') {
            if (n < maxf) {
                f[n] = s;
            }
            n++;
            while (*s != '\0' && !seq_is_blank(*s)) {
                s++;
            }
            while (seq_is_blank(*s)) {
                *s++ = '\0';
            }
        }
        return n;
    }
    for (;;) {
        char *start = s;
        char *end;

        while (seq_is_blank(*start)) {
            start++;
        }
        end = start;
        while (*end != '\0' && *end != sep) {
            end++;
        }
        s = end;
        while (end > start && seq_is_blank(end[-1])) {
            end--;
        }
        if (n < maxf) {
            f[n] = start;
        }
        n++;
        if (*s == '\0') {
            *end = '\0';
            return n;
        }
        *end = '\0';
        s++;
    }
}

/* A finite decimal number filling the whole field. */
static int seq_parse_double(const char *s, double *v)
{
    char *end;
    double x;

    if (*s == '\0') {
        return 0;
    }
    errno = 0;
    x = strtod(s, &end);
    if (*end != '\0' || !isfinite(x) || (errno == ERANGE && fabs(x) > 1.0)) {
        return 0;
    }
    *v = x;
    return 1;
}

/* Nanoseconds: digits only, at most 2^64 - 1; t in seconds. */
static int seq_parse_ns(const char *s, double *t)
{
    unsigned long long v = 0;
    const char *p = s;

    if (*p == '\0') {
        return 0;
    }
    for (; *p != '\0'; ++p) {
        unsigned d;

        if (*p < '0' || *p > '9') {
            return 0;
        }
        d = (unsigned)(*p - '0');
        if (v > (ULLONG_MAX - d) / 10u) {
            return 0;
        }
        v = v * 10u + d;
    }
    /* Whole seconds exactly, then the remainder: one rounding at the sum. */
    *t = (double)(v / 1000000000ull) + (double)(v % 1000000000ull) * 1e-9;
    return 1;
}

/* ---- the frame table --------------------------------------------------- */

static const char *seq_name(const sfm_sequence_t *s, int i)
{
    return s->pool + s->name_off[i];
}

static sfm_status_t seq_add(sfm_sequence_t *s, const char *name, double t, const char *path,
                            unsigned long line, char *err, size_t errlen)
{
    size_t len = strlen(name);
    char e[SEQ_ECHO_MAX + 4];

    if (len == 0) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, line, "empty file name");
    }
    if (len > SFM_SEQ_NAME_MAX) {
        return seq_fail(SFM_E_FULL, err, errlen, path, line,
                        "file name '%s' longer than %d characters", seq_echo(name, e),
                        SFM_SEQ_NAME_MAX);
    }
    if (s->n >= SFM_SEQ_MAX_FRAMES) {
        return seq_fail(SFM_E_FULL, err, errlen, path, line, "more than %d frames",
                        SFM_SEQ_MAX_FRAMES);
    }
    if (len + 1 > sizeof s->pool - s->pool_used) {
        return seq_fail(SFM_E_FULL, err, errlen, path, line,
                        "file names exceed the %zu-byte name pool", sizeof s->pool);
    }
    if (s->n > 0 && !(t > s->t[s->n - 1])) {
        return seq_fail(SFM_E_TIME, err, errlen, path, line,
                        "timestamp %.17g s not after the previous frame's %.17g s", t,
                        s->t[s->n - 1]);
    }
    memcpy(s->pool + s->pool_used, name, len + 1);
    s->name_off[s->n] = (uint32_t)s->pool_used;
    s->t[s->n] = t;
    s->pool_used += len + 1;
    s->n++;
    return SFM_OK;
}

/* Heap sort of the names (strcmp order); no heap memory, no qsort context. */
static int seq_name_less(const sfm_sequence_t *s, uint32_t a, uint32_t b)
{
    return strcmp(s->pool + a, s->pool + b) < 0;
}

static void seq_sift(sfm_sequence_t *s, size_t root, size_t n)
{
    uint32_t *a = s->name_off;

    for (;;) {
        size_t child = 2 * root + 1;
        uint32_t tmp;

        if (child >= n) {
            return;
        }
        if (child + 1 < n && seq_name_less(s, a[child], a[child + 1])) {
            child++;
        }
        if (!seq_name_less(s, a[root], a[child])) {
            return;
        }
        tmp = a[root];
        a[root] = a[child];
        a[child] = tmp;
        root = child;
    }
}

static void seq_sort_names(sfm_sequence_t *s)
{
    size_t n = (size_t)s->n;
    size_t i;

    for (i = n / 2; i-- > 0;) {
        seq_sift(s, i, n);
    }
    for (i = n; i-- > 1;) {
        uint32_t tmp = s->name_off[0];

        s->name_off[0] = s->name_off[i];
        s->name_off[i] = tmp;
        seq_sift(s, 0, i);
    }
}

/* ---- index files ------------------------------------------------------- */

static sfm_status_t seq_open_lines(seq_lines_t *L, const char *path, char *err, size_t errlen)
{
    L->path = path;
    L->line = 0;
    L->f = fopen(path, "rb");
    if (L->f == NULL) {
        return seq_fail(SFM_E_IO, err, errlen, path, 0, "cannot open: %s", strerror(errno));
    }
    return SFM_OK;
}

/* EuRoC mav0/cam0/data.csv: "timestamp_ns,filename". */
static sfm_status_t seq_load_euroc(sfm_sequence_t *s, const char *csv, char *err, size_t errlen)
{
    seq_lines_t L;
    char *text;
    char *f[SEQ_MAX_FIELDS];
    char e[SEQ_ECHO_MAX + 4];
    sfm_status_t st = seq_open_lines(&L, csv, err, errlen);
    int r;

    if (st != SFM_OK) {
        return st;
    }
    while ((r = seq_next_line(&L, &text, err, errlen)) == 1) {
        double t;
        int nf = seq_split(text, ',', f, SEQ_MAX_FIELDS);

        if (nf != 2) {
            st = seq_fail(SFM_E_PARSE, err, errlen, csv, L.line,
                          "expected 'timestamp_ns,filename', got %d fields", nf);
            break;
        }
        if (!seq_parse_ns(f[0], &t)) {
            st = seq_fail(SFM_E_PARSE, err, errlen, csv, L.line,
                          "timestamp: expected an integer of nanoseconds, got '%s'",
                          seq_echo(f[0], e));
            break;
        }
        st = seq_add(s, f[1], t, csv, L.line, err, errlen);
        if (st != SFM_OK) {
            break;
        }
    }
    if (r < 0) {
        st = (sfm_status_t)r;
    }
    (void)fclose(L.f);
    if (st == SFM_OK && s->n == 0) {
        st = seq_fail(SFM_E_PARSE, err, errlen, csv, 0, "no frames");
    }
    return st;
}

/* TUM rgb.txt: "timestamp filename". */
static sfm_status_t seq_load_tum(sfm_sequence_t *s, const char *list, char *err, size_t errlen)
{
    seq_lines_t L;
    char *text;
    char *f[SEQ_MAX_FIELDS];
    char e[SEQ_ECHO_MAX + 4];
    sfm_status_t st = seq_open_lines(&L, list, err, errlen);
    int r;

    if (st != SFM_OK) {
        return st;
    }
    while ((r = seq_next_line(&L, &text, err, errlen)) == 1) {
        double t;
        int nf = seq_split(text, 0, f, SEQ_MAX_FIELDS);

        if (nf != 2) {
            st = seq_fail(SFM_E_PARSE, err, errlen, list, L.line,
                          "expected 'timestamp filename', got %d fields", nf);
            break;
        }
        if (!seq_parse_double(f[0], &t)) {
            st = seq_fail(SFM_E_PARSE, err, errlen, list, L.line,
                          "timestamp: expected a number of seconds, got '%s'", seq_echo(f[0], e));
            break;
        }
        st = seq_add(s, f[1], t, list, L.line, err, errlen);
        if (st != SFM_OK) {
            break;
        }
    }
    if (r < 0) {
        st = (sfm_status_t)r;
    }
    (void)fclose(L.f);
    if (st == SFM_OK && s->n == 0) {
        st = seq_fail(SFM_E_PARSE, err, errlen, list, 0, "no frames");
    }
    return st;
}

static int seq_has_image_ext(const char *name)
{
    size_t n = strlen(name);
    char ext[5];
    size_t i;

    if (n < 5) {
        return 0;
    }
    for (i = 0; i < 4; ++i) {
        char c = name[n - 4 + i];

        ext[i] = (c >= 'A' && c <= 'Z') ? (char)(c - 'A' + 'a') : c;
    }
    ext[4] = '\0';
    return strcmp(ext, ".pgm") == 0 || strcmp(ext, ".png") == 0;
}

/* times.txt: one timestamp a line, as many as frames. */
static sfm_status_t seq_load_times(sfm_sequence_t *s, const char *path, char *err, size_t errlen)
{
    seq_lines_t L;
    char *text;
    char *f[2];
    char e[SEQ_ECHO_MAX + 4];
    sfm_status_t st = seq_open_lines(&L, path, err, errlen);
    long k = 0;
    double prev = 0.0;
    int r;

    if (st != SFM_OK) {
        return st;
    }
    while ((r = seq_next_line(&L, &text, err, errlen)) == 1) {
        double t;
        int nf = seq_split(text, 0, f, 2);

        if (nf != 1) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, L.line,
                          "expected one timestamp, got %d fields", nf);
            break;
        }
        if (!seq_parse_double(f[0], &t)) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, L.line,
                          "expected a number of seconds, got '%s'", seq_echo(f[0], e));
            break;
        }
        if (k > 0 && !(t > prev)) {
            st = seq_fail(SFM_E_TIME, err, errlen, path, L.line,
                          "timestamp %.17g s not after the previous %.17g s", t, prev);
            break;
        }
        if (k < s->n) {
            s->t[k] = t;
        }
        prev = t;
        k++;
    }
    if (r < 0) {
        st = (sfm_status_t)r;
    }
    (void)fclose(L.f);
    if (st == SFM_OK && k != s->n) {
        st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "%ld timestamps for %d images", k,
                      s->n);
    }
    return st;
}

/* Plain folder: the .pgm / .png files, sorted, then times.txt. */
static sfm_status_t seq_load_plain(sfm_sequence_t *s, const char *dir, char *err, size_t errlen)
{
    DIR *d = opendir(dir);
    char full[SEQ_FULL_PATH];
    sfm_status_t st = SFM_OK;
    int i;

    if (d == NULL) {
        return seq_fail(SFM_E_IO, err, errlen, dir, 0, "cannot open folder: %s", strerror(errno));
    }
    for (;;) {
        struct dirent *de;
        struct stat sb;

        errno = 0;
        de = readdir(d);
        if (de == NULL) {
            if (errno != 0) {
                st = seq_fail(SFM_E_IO, err, errlen, dir, 0, "cannot list folder: %s",
                              strerror(errno));
            }
            break;
        }
        if (de->d_name[0] == '.' || !seq_has_image_ext(de->d_name)) {
            continue;
        }
        if (!seq_join(full, sizeof full, dir, de->d_name)) {
            st = seq_fail(SFM_E_FULL, err, errlen, dir, 0, "file name '%s' too long",
                          de->d_name);
            break;
        }
        if (stat(full, &sb) != 0) {
            st = seq_fail(SFM_E_IO, err, errlen, full, 0, "cannot open: %s", strerror(errno));
            break;
        }
        if (!S_ISREG(sb.st_mode)) {
            continue;
        }
        /* Times are set below; seq_add needs increasing ones meanwhile. */
        st = seq_add(s, de->d_name, (double)s->n, dir, 0, err, errlen);
        if (st != SFM_OK) {
            break;
        }
    }
    (void)closedir(d);
    if (st != SFM_OK) {
        return st;
    }
    if (s->n == 0) {
        return seq_fail(SFM_E_PARSE, err, errlen, dir, 0, "no images (.pgm or .png files)");
    }
    seq_sort_names(s);
    if (!seq_join(full, sizeof full, dir, "times.txt")) {
        return seq_fail(SFM_E_ARG, err, errlen, dir, 0, "path too long");
    }
    if (seq_is_file(full)) {
        return seq_load_times(s, full, err, errlen);
    }
    for (i = 0; i < s->n; ++i) {
        s->t[i] = (double)i / SEQ_DEFAULT_FPS;
    }
    return SFM_OK;
}

/* ---- ground truth ------------------------------------------------------ */

/* Read the ground-truth file: check every line (out == NULL) or fill out
 * with the first max poses. *count gets the poses read. */
static sfm_status_t seq_gt_scan(const char *path, int euroc, int first, sfm_pose_stamped_t *out, int max,
                                int *count, char *err, size_t errlen)
{
    seq_lines_t L;
    char *text;
    char *f[SEQ_MAX_FIELDS];
    char e[SEQ_ECHO_MAX + 4];
    sfm_status_t st = seq_open_lines(&L, path, err, errlen);
    int n = 0;
    double prev = 0.0;
    int r = 0;

    *count = 0;
    if (st != SFM_OK) {
        return st;
    }
    while ((out == NULL || n - first < max) && (r = seq_next_line(&L, &text, err, errlen)) == 1) {
        double v[8];
        int nf = seq_split(text, euroc ? ',' : 0, f, SEQ_MAX_FIELDS);
        int k;

        if (euroc ? nf < 8 : nf != 8) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, L.line,
                          euroc ? "expected 'timestamp_ns,p_x,p_y,p_z,q_w,q_x,q_y,q_z', got %d fields"
                                : "expected 't tx ty tz qx qy qz qw', got %d fields",
                          nf);
            break;
        }
        if (euroc ? !seq_parse_ns(f[0], &v[0]) : !seq_parse_double(f[0], &v[0])) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, L.line,
                          "timestamp: expected %s, got '%s'",
                          euroc ? "an integer of nanoseconds" : "a number of seconds",
                          seq_echo(f[0], e));
            break;
        }
        for (k = 1; k < 8; ++k) {
            if (!seq_parse_double(f[k], &v[k])) {
                break;
            }
        }
        if (k < 8) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, L.line,
                          "column %d: expected a number, got '%s'", k + 1, seq_echo(f[k], e));
            break;
        }
        if (n > 0 && !(v[0] > prev)) {
            st = seq_fail(SFM_E_TIME, err, errlen, path, L.line,
                          "timestamp %.17g s not after the previous %.17g s", v[0], prev);
            break;
        }
        if (n == INT_MAX) {
            st = seq_fail(SFM_E_FULL, err, errlen, path, L.line, "too many poses");
            break;
        }
        if (out != NULL && n >= first) {
            sfm_pose_stamped_t *p = &out[n - first];

            p->t = v[0];
            p->p[0] = v[1];
            p->p[1] = v[2];
            p->p[2] = v[3];
            if (euroc) { /* q_w q_x q_y q_z -> qx qy qz qw */
                p->q[0] = v[5];
                p->q[1] = v[6];
                p->q[2] = v[7];
                p->q[3] = v[4];
            } else {
                p->q[0] = v[4];
                p->q[1] = v[5];
                p->q[2] = v[6];
                p->q[3] = v[7];
            }
        }
        prev = v[0];
        n++;
    }
    if (st == SFM_OK && r < 0) {
        st = (sfm_status_t)r;
    }
    (void)fclose(L.f);
    *count = n - first > 0 ? n - first : 0;
    return st;
}

/* ---- PGM --------------------------------------------------------------- */

typedef struct {
    int ascii;          /* P2 */
    long width, height;
    unsigned maxval;
} seq_pgm_t;

/* Skip blanks and '#' comments in a header. Returns the next character. */
static int seq_pgm_skip(FILE *f)
{
    int c = getc(f);

    for (;;) {
        while (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f') {
            c = getc(f);
        }
        if (c != '#') {
            return c;
        }
        while (c != EOF && c != '\n' && c != '\r') {
            c = getc(f);
        }
    }
}

static int seq_pgm_space(int c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/* A header number; *last gets the character after its digits. */
static int seq_pgm_number(FILE *f, long *v, int *last)
{
    int c = seq_pgm_skip(f);
    long x = 0;

    if (c < '0' || c > '9') {
        *last = c;
        return 0;
    }
    while (c >= '0' && c <= '9') {
        if (x > 100000000L) {
            return 0;
        }
        x = x * 10 + (c - '0');
        c = getc(f);
    }
    *v = x;
    *last = c;
    return 1;
}

/* Parse "P5 w h maxval<one blank>" (or P2); f is at the 'P'. */
static sfm_status_t seq_pgm_header(FILE *f, const char *path, seq_pgm_t *h, char *err,
                                   size_t errlen)
{
    int c0 = getc(f);
    int c1 = getc(f);
    long maxval = 0;
    int last = 0;

    if (c0 != 'P' || (c1 != '5' && c1 != '2')) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0, "not a PGM (P2 / P5) or PNG image");
    }
    h->ascii = (c1 == '2');
    if (!seq_pgm_number(f, &h->width, &last) || !seq_pgm_space(last) ||
        !seq_pgm_number(f, &h->height, &last) || !seq_pgm_space(last) ||
        !seq_pgm_number(f, &maxval, &last) || !seq_pgm_space(last)) {
        if (ferror(f)) {
            return seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
        }
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                        last == EOF ? "truncated PGM header" : "corrupt PGM header");
    }
    if (h->width < 1 || h->height < 1) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0, "PGM size %ldx%ld is empty",
                        h->width, h->height);
    }
    if (maxval < 1 || maxval > 65535) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0, "PGM maxval %ld outside 1..65535",
                        maxval);
    }
    h->maxval = (unsigned)maxval;
    return SFM_OK;
}

static uint8_t seq_scale(unsigned v, unsigned maxval)
{
    return (uint8_t)((v * 255u + maxval / 2u) / maxval);
}

/* The pixels after the header, into s->gray (width x height known). */
static sfm_status_t seq_pgm_pixels(sfm_sequence_t *s, FILE *f, const char *path,
                                   const seq_pgm_t *h, char *err, size_t errlen)
{
    size_t w = (size_t)h->width;
    size_t total = w * (size_t)h->height;
    size_t i;

    if (h->ascii) {
        for (i = 0; i < total; ++i) {
            int c = seq_pgm_skip(f);
            unsigned long v = 0;

            if (c == EOF) {
                if (ferror(f)) {
                    return seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s",
                                    strerror(errno));
                }
                return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                "truncated PGM: %zu of %zu samples", i, total);
            }
            if (c < '0' || c > '9') {
                return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                "corrupt PGM: sample %zu is not a number", i);
            }
            while (c >= '0' && c <= '9') {
                if (v <= 65535) {
                    v = v * 10 + (unsigned long)(c - '0');
                }
                c = getc(f);
            }
            if (c != EOF && !seq_pgm_space(c)) {
                return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                "corrupt PGM: sample %zu is not a number", i);
            }
            if (v > h->maxval) {
                return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                "corrupt PGM: sample %zu exceeds maxval %u", i, h->maxval);
            }
            s->gray[i] = h->maxval == 255 ? (uint8_t)v : seq_scale((unsigned)v, h->maxval);
        }
        return SFM_OK;
    }
    if (h->maxval <= 255) {
        size_t got = fread(s->gray, 1, total, f);

        if (got < total) {
            if (ferror(f)) {
                return seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
            }
            return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                            "truncated PGM: %zu of %zu pixel bytes", got, total);
        }
        if (h->maxval != 255) {
            for (i = 0; i < total; ++i) {
                if (s->gray[i] > h->maxval) {
                    return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                    "corrupt PGM: sample %zu exceeds maxval %u", i, h->maxval);
                }
                s->gray[i] = seq_scale(s->gray[i], h->maxval);
            }
        }
        return SFM_OK;
    }
    for (i = 0; i < (size_t)h->height; ++i) {
        size_t got = fread(s->row, 1, 2 * w, f);
        size_t x;

        if (got < 2 * w) {
            if (ferror(f)) {
                return seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
            }
            return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                            "truncated PGM: %zu of %zu pixel bytes", i * 2 * w + got, 2 * total);
        }
        for (x = 0; x < w; ++x) {
            unsigned v = ((unsigned)s->row[2 * x] << 8) | s->row[2 * x + 1];

            if (v > h->maxval) {
                return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                                "corrupt PGM: sample %zu exceeds maxval %u", i * w + x,
                                h->maxval);
            }
            s->gray[i * w + x] = seq_scale(v, h->maxval);
        }
    }
    return SFM_OK;
}

/* ---- PNG --------------------------------------------------------------- */

typedef struct {
    sfm_sequence_t *s;
    png_structp png;
    png_infop info;
    FILE *f;
    int want_w, want_h;
    sfm_status_t st;        /* set by the body on a non-libpng error */
    char msg[160];          /* libpng's or the body's message */
} seq_png_t;

static void seq_png_error(png_structp png, png_const_charp msg)
{
    seq_png_t *c = (seq_png_t *)png_get_error_ptr(png);

    (void)snprintf(c->msg, sizeof c->msg, "%s", msg);
    png_longjmp(png, 1);
}

static void seq_png_warning(png_structp png, png_const_charp msg)
{
    (void)png;
    (void)msg;
}

/* One gray pixel from a decoded row (ch channels of 8 or 16 bits). */
static uint8_t seq_png_gray(const png_byte *p, int ch, int depth)
{
    unsigned r, g, b;

    if (depth == 8) {
        if (ch <= 2) {
            return p[0];
        }
        return (uint8_t)((299u * p[0] + 587u * p[1] + 114u * p[2] + 500u) / 1000u);
    }
    r = ((unsigned)p[0] << 8) | p[1];
    if (ch <= 2) {
        g = r;
    } else {
        g = ((unsigned)p[2] << 8) | p[3];
        b = ((unsigned)p[4] << 8) | p[5];
        g = (299u * r + 587u * g + 114u * b + 500u) / 1000u;
    }
    return (uint8_t)((g * 255u + 32767u) / 65535u);
}

/* Adam7: first row / column and step of each pass. */
static const png_uint_32 seq_a7_row0[7] = { 0, 0, 4, 0, 2, 0, 1 };
static const png_uint_32 seq_a7_col0[7] = { 0, 4, 0, 2, 0, 1, 0 };
static const png_uint_32 seq_a7_drow[7] = { 8, 8, 8, 4, 4, 2, 2 };
static const png_uint_32 seq_a7_dcol[7] = { 8, 8, 4, 4, 2, 2, 1 };

/* Pixels of a pass along one axis of length n. */
static png_uint_32 seq_a7_count(png_uint_32 n, png_uint_32 first, png_uint_32 step)
{
    return n > first ? (n - first + step - 1) / step : 0;
}

/* Everything libpng may longjmp out of, called only by seq_png_guarded. */
static void seq_png_body(seq_png_t *c)
{
    sfm_sequence_t *s = c->s;
    png_uint_32 w, h;
    int depth, color, interlace, ch, passes, pass;
    size_t rowbytes;

    png_init_io(c->png, c->f);
    png_set_sig_bytes(c->png, 8);
    png_read_info(c->png, c->info);
    (void)png_get_IHDR(c->png, c->info, &w, &h, &depth, &color, &interlace, NULL, NULL);
    if (w > SFM_MAX_IMAGE_WIDTH || h > SFM_MAX_IMAGE_HEIGHT || (int)w != c->want_w ||
        (int)h != c->want_h) {
        c->st = SFM_E_PARSE;
        (void)snprintf(c->msg, sizeof c->msg, "size %lux%lu differs from the sequence's %dx%d",
                       (unsigned long)w, (unsigned long)h, c->want_w, c->want_h);
        return;
    }
    if (color == PNG_COLOR_TYPE_PALETTE) {
        png_set_palette_to_rgb(c->png);
    } else if (depth < 8) {
        png_set_expand_gray_1_2_4_to_8(c->png);
    }
    png_read_update_info(c->png, c->info);
    ch = png_get_channels(c->png, c->info);
    depth = png_get_bit_depth(c->png, c->info);
    rowbytes = png_get_rowbytes(c->png, c->info);
    if (ch < 1 || ch > 4 || (depth != 8 && depth != 16) || rowbytes > sizeof s->row) {
        c->st = SFM_E_PARSE;
        (void)snprintf(c->msg, sizeof c->msg, "unsupported PNG layout (%d channels, %d bits)", ch,
                       depth);
        return;
    }
    /* Interlaced images arrive pass by pass as reduced images (no
     * png_set_interlace_handling); each pixel is put at its Adam7 place. */
    passes = interlace == PNG_INTERLACE_ADAM7 ? 7 : 1;
    for (pass = 0; pass < passes; ++pass) {
        png_uint_32 row0 = passes == 1 ? 0 : seq_a7_row0[pass];
        png_uint_32 col0 = passes == 1 ? 0 : seq_a7_col0[pass];
        png_uint_32 drow = passes == 1 ? 1 : seq_a7_drow[pass];
        png_uint_32 dcol = passes == 1 ? 1 : seq_a7_dcol[pass];
        png_uint_32 rows = seq_a7_count(h, row0, drow);
        png_uint_32 cols = seq_a7_count(w, col0, dcol);
        png_uint_32 y, x;
        size_t px = (size_t)ch * (size_t)(depth / 8);

        if (rows == 0 || cols == 0) {
            continue;
        }
        for (y = 0; y < rows; ++y) {
            size_t yy = (size_t)row0 + (size_t)y * drow;
            uint8_t *dst = s->gray + yy * (size_t)w;

            png_read_row(c->png, s->row, NULL);
            for (x = 0; x < cols; ++x) {
                size_t xx = (size_t)col0 + (size_t)x * dcol;

                dst[xx] = seq_png_gray(s->row + x * px, ch, depth);
            }
        }
    }
    png_read_end(c->png, NULL);
}

/* The one setjmp of this file: returns 0, or 1 after a libpng error. Its only
 * local is the unchanging parameter, so nothing is clobbered by longjmp. */
static int seq_png_guarded(seq_png_t *c)
{
    if (setjmp(png_jmpbuf(c->png))) {
        return 1;
    }
    seq_png_body(c);
    return 0;
}

/* libpng allocates a chunk's declared length before reading its data (a
 * 47-byte file declaring a 7 MB tEXt chunk allocates 7 MB): walk the chunk
 * headers first, refusing an ancillary chunk above SEQ_PNG_CHUNK_MAX and
 * any chunk that runs past the end of the file. IDAT is streamed by libpng
 * and only bounded by the file. Returns 0, or 1 with the reason in why. */
#define SEQ_PNG_CHUNK_MAX 65536u
static int seq_png_prescan(FILE *f, const char **why)
{
    long start = ftell(f);
    if (start < 0 || fseek(f, 0, SEEK_END) != 0) { *why = "cannot seek"; return 1; }
    long end = ftell(f);
    if (fseek(f, start, SEEK_SET) != 0 || end < start) { *why = "cannot seek"; return 1; }
    long pos = start;
    for (int guard = 0; guard < 1000000 && pos < end; guard++) {
        unsigned char h[8];
        if (fseek(f, pos, SEEK_SET) != 0 || fread(h, 1, 8, f) != 8) { *why = "truncated chunk header"; return 1; }
        unsigned long len = ((unsigned long)h[0] << 24) | ((unsigned long)h[1] << 16) | ((unsigned long)h[2] << 8) | h[3];
        int idat = !memcmp(h + 4, "IDAT", 4);
        if (len > 0x7fffffffUL || (long)len > end - pos - 12) { *why = "a chunk runs past the end of the file"; return 1; }
        if (!idat && len > SEQ_PNG_CHUNK_MAX) { *why = "an ancillary chunk larger than 64 KiB"; return 1; }
        pos += 12 + (long)len;
        if (!memcmp(h + 4, "IEND", 4)) break;
    }
    if (fseek(f, start, SEEK_SET) != 0) { *why = "cannot seek"; return 1; }
    return 0;
}

/* Decode the PNG in f (its 8 signature bytes already read and checked). */
static sfm_status_t seq_png_decode(sfm_sequence_t *s, FILE *f, const char *path, char *err,
                                   size_t errlen)
{
    seq_png_t c;
    int failed;
    const char *why = NULL;

    if (seq_png_prescan(f, &why)) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0, "corrupt or truncated PNG: %s", why);
    }

    memset(&c, 0, sizeof c);
    c.s = s;
    c.f = f;
    c.want_w = s->width;
    c.want_h = s->height;
    c.st = SFM_OK;
    c.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &c, seq_png_error, seq_png_warning);
    if (c.png == NULL) {
        return seq_fail(SFM_E_IO, err, errlen, path, 0, "cannot create a PNG decoder");
    }
    /* and libpng's own limit, the same (seq_png_prescan) */
    png_set_chunk_malloc_max(c.png, SEQ_PNG_CHUNK_MAX);
    c.info = png_create_info_struct(c.png);
    if (c.info == NULL) {
        png_destroy_read_struct(&c.png, NULL, NULL);
        return seq_fail(SFM_E_IO, err, errlen, path, 0, "cannot create a PNG decoder");
    }
    failed = seq_png_guarded(&c);
    png_destroy_read_struct(&c.png, &c.info, NULL);
    if (failed) {
        if (ferror(f)) {
            return seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
        }
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0, "corrupt or truncated PNG: %s", c.msg);
    }
    if (c.st != SFM_OK) {
        return seq_fail(c.st, err, errlen, path, 0, "%s", c.msg);
    }
    return SFM_OK;
}

static const png_byte seq_png_sig[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };

/* ---- images ------------------------------------------------------------ */

static uint32_t seq_be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static sfm_status_t seq_check_size(long w, long h, const char *path, char *err, size_t errlen)
{
    if (w > SFM_MAX_IMAGE_WIDTH || h > SFM_MAX_IMAGE_HEIGHT) {
        return seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                        "image %ldx%ld larger than the limit %dx%d", w, h, SFM_MAX_IMAGE_WIDTH,
                        SFM_MAX_IMAGE_HEIGHT);
    }
    return SFM_OK;
}

/* Header only: the image's size. */
static sfm_status_t seq_probe(const char *path, int *w, int *h, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    unsigned char b[24];
    sfm_status_t st;
    int c;
    long pw = 0, ph = 0;

    if (f == NULL) {
        return seq_fail(SFM_E_IO, err, errlen, path, 0, "cannot open: %s", strerror(errno));
    }
    c = getc(f);
    if (c == 'P') {
        seq_pgm_t hd;

        memset(&hd, 0, sizeof hd);
        (void)ungetc(c, f);
        st = seq_pgm_header(f, path, &hd, err, errlen);
        pw = hd.width;
        ph = hd.height;
    } else if (c == 0x89) {
        b[0] = (unsigned char)c;
        if (fread(b + 1, 1, sizeof b - 1, f) != sizeof b - 1) {
            st = ferror(f) ? seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s",
                                      strerror(errno))
                           : seq_fail(SFM_E_PARSE, err, errlen, path, 0, "truncated PNG");
        } else if (memcmp(b, seq_png_sig, 8) != 0 || seq_be32(b + 8) != 13 ||
                   memcmp(b + 12, "IHDR", 4) != 0) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "corrupt PNG: bad signature or IHDR");
        } else if (seq_be32(b + 16) == 0 || seq_be32(b + 20) == 0 ||
                   seq_be32(b + 16) > 0x7fffffffu || seq_be32(b + 20) > 0x7fffffffu) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "corrupt PNG: bad image size");
        } else {
            st = SFM_OK;
        }
        pw = (long)seq_be32(b + 16);
        ph = (long)seq_be32(b + 20);
    } else if (c == EOF && ferror(f)) {
        st = seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
    } else {
        st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "not a PGM (P2 / P5) or PNG image");
    }
    (void)fclose(f);
    if (st == SFM_OK) {
        st = seq_check_size(pw, ph, path, err, errlen);
    }
    if (st == SFM_OK) {
        *w = (int)pw;
        *h = (int)ph;
    }
    return st;
}

static sfm_status_t seq_frame_path(const sfm_sequence_t *s, int i, char *full, size_t cap,
                                   char *err, size_t errlen)
{
    if (!seq_join(full, cap, s->img_dir, seq_name(s, i))) {
        return seq_fail(SFM_E_ARG, err, errlen, s->img_dir, 0, "path too long");
    }
    return SFM_OK;
}

/* Decode frame i into s->gray. */
static sfm_status_t seq_decode(sfm_sequence_t *s, const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    sfm_status_t st;
    int c;

    if (f == NULL) {
        return seq_fail(SFM_E_IO, err, errlen, path, 0, "cannot open: %s", strerror(errno));
    }
    c = getc(f);
    if (c == 'P') {
        seq_pgm_t hd;

        (void)ungetc(c, f);
        st = seq_pgm_header(f, path, &hd, err, errlen);
        if (st == SFM_OK && (hd.width != s->width || hd.height != s->height)) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, 0,
                          "size %ldx%ld differs from the sequence's %dx%d", hd.width, hd.height,
                          s->width, s->height);
        }
        if (st == SFM_OK) {
            st = seq_pgm_pixels(s, f, path, &hd, err, errlen);
        }
    } else if (c == 0x89) {
        unsigned char b[8];

        b[0] = (unsigned char)c;
        if (fread(b + 1, 1, 7, f) != 7 || memcmp(b, seq_png_sig, 8) != 0) {
            st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "corrupt PNG: bad signature");
        } else {
            st = seq_png_decode(s, f, path, err, errlen);
        }
    } else if (c == EOF && ferror(f)) {
        st = seq_fail(SFM_E_IO, err, errlen, path, 0, "read error: %s", strerror(errno));
    } else {
        st = seq_fail(SFM_E_PARSE, err, errlen, path, 0, "not a PGM (P2 / P5) or PNG image");
    }
    (void)fclose(f);
    return st;
}

/* ---- public API -------------------------------------------------------- */

static void seq_reset(sfm_sequence_t *s)
{
    s->format = SFM_SEQ_NONE;
    s->n = 0;
    s->width = 0;
    s->height = 0;
    s->have_cam = 0;
    memset(&s->cam, 0, sizeof s->cam);
    s->n_gt = 0;
    s->gt_euroc = 0;
    s->gt_path[0] = '\0';
    s->img_dir[0] = '\0';
    s->pool_used = 0;
}

static sfm_status_t seq_open(sfm_sequence_t *s, const char *path, char *err, size_t errlen)
{
    char root[SFM_SEQ_PATH_MAX + 1];
    char mav0[SFM_SEQ_PATH_MAX + 16];
    char file[SFM_SEQ_PATH_MAX + 64];
    char cam_path[SFM_SEQ_PATH_MAX + 64];
    char full[SEQ_FULL_PATH];
    size_t len = strlen(path);
    struct stat sb;
    sfm_status_t st;
    int i;

    cam_path[0] = '\0';
    if (len == 0 || len > SFM_SEQ_PATH_MAX) {
        return seq_fail(SFM_E_ARG, err, errlen, path, 0, "folder path empty or longer than %d",
                        SFM_SEQ_PATH_MAX);
    }
    memcpy(root, path, len + 1);
    while (len > 1 && root[len - 1] == '/') {
        root[--len] = '\0';
    }
    if (stat(root, &sb) != 0) {
        return seq_fail(SFM_E_IO, err, errlen, root, 0, "cannot open folder: %s", strerror(errno));
    }
    if (!S_ISDIR(sb.st_mode)) {
        return seq_fail(SFM_E_IO, err, errlen, root, 0, "not a folder");
    }

    /* Detect the layout. */
    (void)snprintf(mav0, sizeof mav0, "%s/mav0", root);
    (void)snprintf(file, sizeof file, "%s/cam0/data.csv", mav0);
    if (!seq_is_file(file)) {
        (void)snprintf(mav0, sizeof mav0, "%s", root);
        (void)snprintf(file, sizeof file, "%s/cam0/data.csv", mav0);
    }
    if (seq_is_file(file)) {
        s->format = SFM_SEQ_EUROC;
        (void)snprintf(s->img_dir, sizeof s->img_dir, "%s/cam0/data", mav0);
        (void)snprintf(cam_path, sizeof cam_path, "%s/cam0/sensor.yaml", mav0);
        (void)snprintf(s->gt_path, sizeof s->gt_path, "%s/state_groundtruth_estimate0/data.csv",
                       mav0);
        s->gt_euroc = 1;
        st = seq_load_euroc(s, file, err, errlen);
    } else {
        (void)snprintf(file, sizeof file, "%s/rgb.txt", root);
        (void)snprintf(s->img_dir, sizeof s->img_dir, "%s", root);
        (void)snprintf(cam_path, sizeof cam_path, "%s/camera.yaml", root);
        if (seq_is_file(file)) {
            s->format = SFM_SEQ_TUM;
            (void)snprintf(s->gt_path, sizeof s->gt_path, "%s/groundtruth.txt", root);
            if (!seq_is_file(s->gt_path)) {
                (void)snprintf(s->gt_path, sizeof s->gt_path, "%s/groundtruth.tum", root);
            }
            st = seq_load_tum(s, file, err, errlen);
        } else {
            s->format = SFM_SEQ_PLAIN;
            (void)snprintf(s->gt_path, sizeof s->gt_path, "%s/groundtruth.tum", root);
            if (!seq_is_file(s->gt_path)) {
                (void)snprintf(s->gt_path, sizeof s->gt_path, "%s/groundtruth.txt", root);
            }
            st = seq_load_plain(s, root, err, errlen);
        }
    }
    if (st != SFM_OK) {
        return st;
    }

    /* Every image: present, a PGM / PNG within the limits, one size. */
    for (i = 0; i < s->n; ++i) {
        int w = 0, h = 0;

        st = seq_frame_path(s, i, full, sizeof full, err, errlen);
        if (st == SFM_OK) {
            st = seq_probe(full, &w, &h, err, errlen);
        }
        if (st != SFM_OK) {
            return st;
        }
        if (i == 0) {
            s->width = w;
            s->height = h;
        } else if (w != s->width || h != s->height) {
            char e[SEQ_ECHO_MAX + 4];

            return seq_fail(SFM_E_PARSE, err, errlen, full, 0,
                            "size %dx%d differs from %dx%d of the first image '%s'", w, h,
                            s->width, s->height, seq_echo(seq_name(s, 0), e));
        }
    }

    /* Camera. */
    if (seq_is_file(cam_path)) {
        st = sfm_camera_yaml_load(cam_path, &s->cam, err, errlen);
        if (st != SFM_OK) {
            return st;
        }
        {
            int cw = s->cam.width, ch = s->cam.height;
            double scale = 1.0;
            if (sfm_camera_fit_size(&s->cam, s->width, s->height, &scale) != SFM_OK) {
                return seq_fail(SFM_E_PARSE, err, errlen, cam_path, 0,
                                "the calibration is for %dx%d but the images are %dx%d (not the same aspect "
                                "ratio within %gx: recalibrate at this resolution)", cw, ch, s->width, s->height,
                                SFM_CAMERA_MAX_RESCALE);
            }
            if (scale != 1.0) {
                fprintf(stderr, "sfm: %s: calibration for %dx%d scaled by %g to the images' %dx%d\n", cam_path, cw,
                        ch, scale, s->width, s->height);
            }
        }
        s->have_cam = 1;
    }

    /* Ground truth: checked now, read on request. */
    if (seq_is_file(s->gt_path)) {
        st = seq_gt_scan(s->gt_path, s->gt_euroc, 0, NULL, 0, &s->n_gt, err, errlen);
        if (st != SFM_OK) {
            return st;
        }
    } else {
        s->gt_path[0] = '\0';
    }
    return SFM_OK;
}

sfm_status_t sfm_sequence_open(sfm_sequence_t *s, const char *path, char *err, size_t errlen)
{
    sfm_status_t st;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (s == NULL || path == NULL) {
        if (s != NULL) {
            seq_reset(s);
        }
        return seq_fail(SFM_E_ARG, err, errlen, "sfm_sequence_open", 0, "NULL argument");
    }
    seq_reset(s);
    st = seq_open(s, path, err, errlen);
    if (st != SFM_OK) {
        seq_reset(s);
    } else if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    return st;
}

int sfm_sequence_count(const sfm_sequence_t *s)
{
    return (s != NULL && s->format != SFM_SEQ_NONE) ? s->n : 0;
}

sfm_status_t sfm_sequence_read(sfm_sequence_t *s, int i, sfm_image_t *img, double *t_s,
                               char *err, size_t errlen)
{
    char full[SEQ_FULL_PATH];
    sfm_status_t st;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (s == NULL || img == NULL) {
        return seq_fail(SFM_E_ARG, err, errlen, "sfm_sequence_read", 0, "NULL argument");
    }
    if (s->format == SFM_SEQ_NONE) {
        return seq_fail(SFM_E_STATE, err, errlen, "sfm_sequence_read", 0, "sequence not open");
    }
    if (i < 0 || i >= s->n) {
        return seq_fail(SFM_E_ARG, err, errlen, s->img_dir, 0, "frame %d outside 0..%d", i,
                        s->n - 1);
    }
    st = seq_frame_path(s, i, full, sizeof full, err, errlen);
    if (st == SFM_OK) {
        st = seq_decode(s, full, err, errlen);
    }
    if (st != SFM_OK) {
        return st;
    }
    img->width = s->width;
    img->height = s->height;
    img->stride = s->width;
    img->buf = s->gray;
    if (t_s != NULL) {
        *t_s = s->t[i];
    }
    return SFM_OK;
}

int sfm_sequence_camera(const sfm_sequence_t *s, sfm_camera_t *cam)
{
    if (s == NULL || cam == NULL || s->format == SFM_SEQ_NONE || !s->have_cam) {
        return 0;
    }
    *cam = s->cam;
    return 1;
}

int sfm_sequence_groundtruth(const sfm_sequence_t *s, sfm_pose_stamped_t *out, int max)
{
    return sfm_sequence_groundtruth_from(s, 0, out, max);
}

int sfm_sequence_groundtruth_from(const sfm_sequence_t *s, int first, sfm_pose_stamped_t *out, int max)
{
    int n = 0;

    if (s == NULL || s->format == SFM_SEQ_NONE || s->gt_path[0] == '\0') {
        return 0;
    }
    if (out == NULL) {
        return s->n_gt;
    }
    if (max <= 0) {
        return 0;
    }
    if (first < 0) {
        return -1;
    }
    if (seq_gt_scan(s->gt_path, s->gt_euroc, first, out, max, &n, NULL, 0) != SFM_OK) {
        return -1;
    }
    return n;
}

void sfm_sequence_close(sfm_sequence_t *s)
{
    if (s != NULL) {
        seq_reset(s);
    }
}

sfm_status_t sfm_image_load_file(sfm_sequence_t *s, const char *path, sfm_image_t *img, char *err,
                                 size_t errlen)
{
    sfm_status_t st;
    int w = 0, h = 0;

    if (err != NULL && errlen > 0) {
        err[0] = '\0';
    }
    if (s == NULL || path == NULL || img == NULL) {
        return seq_fail(SFM_E_ARG, err, errlen, "sfm_image_load_file", 0, "NULL argument");
    }
    /* The reader is only storage here: closed first so that no sequence state
     * refers to a buffer that now holds another image. The decoder checks the
     * file against s->width / s->height, so the probed size goes there. */
    seq_reset(s);
    st = seq_probe(path, &w, &h, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    s->width = w;
    s->height = h;
    st = seq_decode(s, path, err, errlen);
    if (st != SFM_OK) {
        return st;
    }
    img->width = w;
    img->height = h;
    img->stride = w;
    img->buf = s->gray;
    return SFM_OK;
}
