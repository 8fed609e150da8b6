/* test_tracks_csv.c - unit test for platform/tracks_csv.c (the streaming
 * reader of frame,t,id,u,v track files). Writes its inputs under a mkdtemp
 * directory and removes them afterwards. TEST_VERBOSE=1 prints every error
 * message. */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "sfm_tracks_csv.h"

#include "testfs.h"


#define MAXOBS 16

/* Read a whole file; expect it to fail with status st at the given line
 * after `frames_ok` frames were delivered, with problem in the message. */
static void expect_error_n(const char *name, const char *data, size_t len, int max_obs,
                           sfm_status_t st, unsigned long line, int frames_ok, const char *problem)
{
    char err[512];
    char prefix[256];
    sfm_tracks_reader_t r;
    sfm_track_obs_t obs[MAXOBS];
    const char *path = write_file_n(name, data, len);
    sfm_status_t got;
    int frames = 0, frame, n, eof = 0;
    double t;

    got = sfm_tracks_open(&r, path, err, sizeof err);
    while (got == SFM_OK) {
        got = sfm_tracks_next_frame(&r, &frame, &t, obs, max_obs, &n, &eof, err, sizeof err);
        if (got != SFM_OK || eof) {
            break;
        }
        frames++;
    }
    snprintf(prefix, sizeof prefix, "%s:%lu: ", path, line);
    CHECK(got == st, "case %s: status %d, want %d (%s)", name, (int)got, (int)st, err);
    CHECK(strncmp(err, prefix, strlen(prefix)) == 0, "case %s: message '%s' lacks prefix '%s'",
          name, err, prefix);
    CHECK(problem == NULL || strstr(err, problem) != NULL, "case %s: message '%s' lacks '%s'",
          name, err, problem);
    CHECK(strchr(err, '\n') == NULL, "case %s: message has a newline", name);
    CHECK(frames == frames_ok, "case %s: %d frames before the error, want %d", name, frames,
          frames_ok);
    if (got != SFM_OK && !eof && r.f != NULL) {
        /* errors are final */
        char err2[256];
        sfm_status_t again =
            sfm_tracks_next_frame(&r, &frame, &t, obs, max_obs, &n, &eof, err2, sizeof err2);
        CHECK(again == SFM_E_STATE, "case %s: call after error gave %d", name, (int)again);
    }
    if (getenv("TEST_VERBOSE") != NULL) {
        printf("  %-22s %s\n", name, err);
    }
    sfm_tracks_close(&r);
    sfm_tracks_close(&r); /* idempotent */
}

static void expect_error(const char *name, const char *content, sfm_status_t st,
                         unsigned long line, int frames_ok, const char *problem)
{
    expect_error_n(name, content, strlen(content), MAXOBS, st, line, frames_ok, problem);
}

/* ---- valid files -------------------------------------------------------- */

static const char VALID[] =
    "frame,t,id,u,v\n"              /* 1 */
    "0,0.000000,0,293.775141,325.708983\n"  /* 2 */
    "0,0.000000,7,244.5,235.25\n"           /* 3 */
    "0,0.000000,4294967295,-0.5,1e2\n"      /* 4 */
    "1,0.033333,7,245.125,236\n"            /* 5 */
    "3,0.1,0,1.5,-2.75\n"                   /* 6 */
    "3,0.1,7,3,4\n";                        /* 7 */

static int frame_is(const sfm_track_obs_t *o, int n, int want_n, const uint32_t *ids,
                    const double *u, const double *v)
{
    if (n != want_n) {
        return 0;
    }
    for (int i = 0; i < n; ++i) {
        if (o[i].id != ids[i] || o[i].u != u[i] || o[i].v != v[i]) {
            return 0;
        }
    }
    return 1;
}

static void check_valid(const char *path, const char *what)
{
    char err[512];
    sfm_tracks_reader_t r;
    sfm_track_obs_t obs[MAXOBS];
    int frame = -7, n = -7, eof = -7;
    double t = -7.0;
    sfm_status_t st;
    static const uint32_t ids0[] = { 0u, 7u, 4294967295u };
    static const double u0[] = { 293.775141, 244.5, -0.5 };
    static const double v0[] = { 325.708983, 235.25, 100.0 };
    static const uint32_t ids1[] = { 7u };
    static const double u1[] = { 245.125 };
    static const double v1[] = { 236.0 };
    static const uint32_t ids3[] = { 0u, 7u };
    static const double u3[] = { 1.5, 3.0 };
    static const double v3[] = { -2.75, 4.0 };

    st = sfm_tracks_open(&r, path, err, sizeof err);
    CHECK(st == SFM_OK && err[0] == '\0', "%s: open: %d %s", what, (int)st, err);
    if (st != SFM_OK) {
        return;
    }
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, MAXOBS, &n, &eof, err, sizeof err);
    CHECK(st == SFM_OK && !eof && frame == 0 && t == 0.0, "%s: frame 0: %d %s", what, (int)st,
          err);
    CHECK(frame_is(obs, n, 3, ids0, u0, v0), "%s: frame 0 contents (n=%d)", what, n);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, MAXOBS, &n, &eof, err, sizeof err);
    CHECK(st == SFM_OK && !eof && frame == 1 && t == 0.033333, "%s: frame 1: %d %s", what,
          (int)st, err);
    CHECK(frame_is(obs, n, 1, ids1, u1, v1), "%s: frame 1 contents (n=%d)", what, n);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, MAXOBS, &n, &eof, err, sizeof err);
    CHECK(st == SFM_OK && !eof && frame == 3 && t == 0.1, "%s: frame 3: %d %s", what, (int)st,
          err);
    CHECK(frame_is(obs, n, 2, ids3, u3, v3), "%s: frame 3 contents (n=%d)", what, n);
    for (int k = 0; k < 2; ++k) {
        frame = -7;
        n = -7;
        eof = 0;
        st = sfm_tracks_next_frame(&r, &frame, &t, obs, MAXOBS, &n, &eof, err, sizeof err);
        CHECK(st == SFM_OK && eof == 1 && n == 0 && frame == -1, "%s: eof %d: st %d eof %d n %d",
              what, k, (int)st, eof, n);
    }
    sfm_tracks_close(&r);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, MAXOBS, &n, &eof, err, sizeof err);
    CHECK(st == SFM_E_STATE, "%s: read after close gave %d", what, (int)st);
}

static void test_valid(void)
{
    char crlf[sizeof VALID * 2];
    size_t j = 0;

    check_valid(write_file("valid.csv", VALID), "valid.csv");

    /* \r\n line endings, no final line ending */
    for (size_t i = 0; VALID[i] != '\0'; ++i) {
        if (VALID[i] == '\n') {
            crlf[j++] = '\r';
        }
        crlf[j++] = VALID[i];
    }
    crlf[j - 2] = '\0'; /* drop the last \r\n */
    check_valid(write_file("crlf.csv", crlf), "crlf.csv");

    /* empty lines at the very end, and a byte-order mark */
    {
        char buf[sizeof VALID + 16];
        snprintf(buf, sizeof buf, "\xEF\xBB\xBF%s\n\r\n\n", VALID);
        check_valid(write_file("trailing_blank.csv", buf), "trailing_blank.csv");
    }
}

static void test_header_only(void)
{
    char err[256];
    sfm_tracks_reader_t r;
    sfm_track_obs_t obs[4];
    int frame, n, eof = 0;
    double t;
    const char *path = write_file("header_only.csv", "frame,t,id,u,v\r\n");
    sfm_status_t st = sfm_tracks_open(&r, path, err, sizeof err);

    CHECK(st == SFM_OK, "header only: open %d %s", (int)st, err);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, 4, &n, &eof, err, sizeof err);
    CHECK(st == SFM_OK && eof == 1 && n == 0, "header only: st %d eof %d", (int)st, eof);
    CHECK(sfm_tracks_line(&r) == 1, "header only: line %lu", sfm_tracks_line(&r));
    sfm_tracks_close(&r);
}

/* Line length: SFM_TRACKS_LINE_MAX characters are fine (with \n or \r\n),
 * one more is an error. Leading zeros pad the frame number. */
static void test_line_length(void)
{
    char buf[2 * SFM_TRACKS_LINE_MAX + 64];
    char row[SFM_TRACKS_LINE_MAX + 8];
    const char *tail = ",0.5,3,1,2";
    size_t tl = strlen(tail);

    for (int extra = 0; extra <= 1; ++extra) {
        for (int cr = 0; cr <= 1; ++cr) {
            size_t total = (size_t)SFM_TRACKS_LINE_MAX + (size_t)extra;
            size_t zeros = total - tl;
            char name[64];
            memset(row, '0', zeros);
            memcpy(row + zeros, tail, tl + 1);
            snprintf(buf, sizeof buf, "frame,t,id,u,v\n%s%s", row, cr ? "\r\n" : "\n");
            snprintf(name, sizeof name, "len%d_cr%d.csv", extra, cr);
            if (extra == 0) {
                char err[256];
                sfm_tracks_reader_t r;
                sfm_track_obs_t obs[4];
                int frame = -1, n = 0, eof = 1;
                double t = 0.0;
                const char *path = write_file(name, buf);
                sfm_status_t st = sfm_tracks_open(&r, path, err, sizeof err);
                if (st == SFM_OK) {
                    st = sfm_tracks_next_frame(&r, &frame, &t, obs, 4, &n, &eof, err, sizeof err);
                }
                CHECK(st == SFM_OK && !eof && frame == 0 && n == 1 && obs[0].id == 3u && t == 0.5,
                      "%s: st %d eof %d frame %d n %d: %s", name, (int)st, eof, frame, n, err);
                sfm_tracks_close(&r);
            } else {
                expect_error(name, buf, SFM_E_PARSE, 2, 0, "line longer than");
            }
        }
    }
}

static void test_errors(void)
{
    char err[256];
    sfm_tracks_reader_t r;
    sfm_status_t st;
    char path[200];

    /* the file itself */
    snprintf(path, sizeof path, "%s/does_not_exist.csv", g_dir);
    st = sfm_tracks_open(&r, path, err, sizeof err);
    CHECK(st == SFM_E_IO && strncmp(err, path, strlen(path)) == 0 && strstr(err, "cannot open"),
          "missing file: %d %s", (int)st, err);
    sfm_tracks_close(&r);
    st = sfm_tracks_open(NULL, path, err, sizeof err);
    CHECK(st == SFM_E_ARG, "NULL reader: %d", (int)st);
    st = sfm_tracks_open(&r, NULL, err, sizeof err);
    CHECK(st == SFM_E_ARG, "NULL path: %d", (int)st);

    expect_error("empty.csv", "", SFM_E_PARSE, 1, 0, "empty file");
    expect_error("bad_header.csv", "frame,t,id,x,y\n0,0,1,2,3\n", SFM_E_PARSE, 1, 0,
                 "expected the header 'frame,t,id,u,v', got 'frame,t,id,x,y'");
    expect_error("header_space.csv", "frame, t,id,u,v\n", SFM_E_PARSE, 1, 0, "header");

    /* fields */
    expect_error("bad_u.csv", "frame,t,id,u,v\n0,0,1,2,3\n0,0,2,abc,3\n", SFM_E_PARSE, 3, 0,
                 "column 'u': expected a number, got 'abc'");
    expect_error("bad_v_garbage.csv", "frame,t,id,u,v\n0,0,1,2,3.5x\n", SFM_E_PARSE, 2, 0,
                 "column 'v': expected a number, got '3.5x'");
    expect_error("bad_t.csv", "frame,t,id,u,v\n0,zero,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 't': expected a number");
    expect_error("space.csv", "frame,t,id,u,v\n0,0,1, 2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'u': expected a number, got ' 2'");
    expect_error("trailing_space.csv", "frame,t,id,u,v\n0,0,1,2,3 \n", SFM_E_PARSE, 2, 0,
                 "column 'v'");
    expect_error("hex.csv", "frame,t,id,u,v\n0,0,1,0x10,3\n", SFM_E_PARSE, 2, 0, "column 'u'");
    expect_error("nan.csv", "frame,t,id,u,v\n0,0,1,nan,3\n", SFM_E_PARSE, 2, 0,
                 "column 'u': non-finite");
    expect_error("inf.csv", "frame,t,id,u,v\n0,0,1,2,-inf\n", SFM_E_PARSE, 2, 0,
                 "column 'v': non-finite");
    expect_error("huge.csv", "frame,t,id,u,v\n0,1e999,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 't': non-finite");
    expect_error("few_cols.csv", "frame,t,id,u,v\n0,0,1,2,3\n0,0,2,3\n", SFM_E_PARSE, 3, 0,
                 "expected 5 columns");
    expect_error("many_cols.csv", "frame,t,id,u,v\n0,0,1,2,3,4\n", SFM_E_PARSE, 2, 0,
                 "got 6");
    expect_error("empty_field.csv", "frame,t,id,u,v\n0,0,,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'id': empty field");
    expect_error("empty_last.csv", "frame,t,id,u,v\n0,0,1,2,\n", SFM_E_PARSE, 2, 0,
                 "column 'v': empty field");
    expect_error("neg_frame.csv", "frame,t,id,u,v\n-1,0,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'frame': expected a non-negative integer, got '-1'");
    expect_error("frac_frame.csv", "frame,t,id,u,v\n1.0,0,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'frame'");
    expect_error("big_frame.csv", "frame,t,id,u,v\n2147483648,0,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'frame': 2147483648 out of range");
    expect_error("big_id.csv", "frame,t,id,u,v\n0,0,1,2,3\n0,0,4294967296,2,3\n", SFM_E_PARSE, 3,
                 0, "column 'id': 4294967296 out of range");
    expect_error("neg_id.csv", "frame,t,id,u,v\n0,0,-3,2,3\n", SFM_E_PARSE, 2, 0,
                 "column 'id': expected a non-negative integer");
    expect_error("blank_middle.csv", "frame,t,id,u,v\n0,0,1,2,3\n\n1,1,1,2,3\n", SFM_E_PARSE, 3,
                 0, "empty line");
    expect_error("blank_after_header.csv", "frame,t,id,u,v\n\r\n0,0,1,2,3\n", SFM_E_PARSE, 2, 0,
                 "empty line");
    {
        static const char nul[] = "frame,t,id,u,v\n0,0,1,2,3\n0,0,2\0,2,3\n";
        expect_error_n("nul.csv", nul, sizeof nul - 1, MAXOBS, SFM_E_PARSE, 3, 0, "NUL");
    }

    /* frame structure */
    expect_error("frame_back.csv",
                 "frame,t,id,u,v\n0,0,1,2,3\n1,1,1,2,3\n1,1,2,2,3\n0,2,1,2,3\n", SFM_E_PARSE, 5,
                 1, "frame 0 after frame 1");
    expect_error("noncontiguous.csv",
                 "frame,t,id,u,v\n0,0,1,2,3\n1,1,1,2,3\n0,0,2,2,3\n", SFM_E_PARSE, 4, 1,
                 "contiguous");
    expect_error("dup_id.csv", "frame,t,id,u,v\n0,0,1,2,3\n1,1,5,2,3\n1,1,6,2,3\n1,1,5,4,4\n",
                 SFM_E_PARSE, 5, 1, "duplicate id 5 in frame 1");
    expect_error_n("too_many.csv", "frame,t,id,u,v\n0,0,1,2,3\n0,0,2,2,3\n0,0,3,2,3\n",
                   strlen("frame,t,id,u,v\n0,0,1,2,3\n0,0,2,2,3\n0,0,3,2,3\n"), 2, SFM_E_PARSE, 4,
                   0, "more than 2 observations");

    /* time */
    expect_error("t_within.csv", "frame,t,id,u,v\n0,0,1,2,3\n1,0.5,1,2,3\n1,0.6,2,2,3\n",
                 SFM_E_TIME, 4, 1, "column 't'");
    expect_error("t_equal.csv", "frame,t,id,u,v\n0,0.5,1,2,3\n1,0.5,1,2,3\n", SFM_E_TIME, 3, 0,
                 "not after");
    expect_error("t_back.csv",
                 "frame,t,id,u,v\n0,0,1,2,3\n1,1,1,2,3\n2,2,1,2,3\n3,1.5,1,2,3\n", SFM_E_TIME, 5,
                 2, "frame 3 has t = 1.5, not after t = 2 of frame 2");
}

static void test_args(void)
{
    char err[256];
    sfm_tracks_reader_t r;
    sfm_track_obs_t obs[2];
    int frame, n, eof;
    double t;
    const char *path = write_file("args.csv", "frame,t,id,u,v\n0,0,1,2,3\n");
    sfm_status_t st = sfm_tracks_open(&r, path, NULL, 0); /* no message buffer */

    CHECK(st == SFM_OK, "open without err buffer: %d", (int)st);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, 0, &n, &eof, err, sizeof err);
    CHECK(st == SFM_E_ARG, "max_obs 0: %d", (int)st);
    st = sfm_tracks_next_frame(&r, &frame, &t, NULL, 2, &n, &eof, err, sizeof err);
    CHECK(st == SFM_E_ARG, "NULL obs: %d", (int)st);
    st = sfm_tracks_next_frame(&r, &frame, &t, obs, 2, &n, &eof, NULL, 0);
    CHECK(st == SFM_OK && !eof && n == 1, "read without err buffer: %d", (int)st);
    sfm_tracks_close(&r);

    /* a truncated message stays NUL-terminated */
    {
        char small[8];
        const char *bad = write_file("small_err.csv", "frame,t,id,u,v\n0,0,1,x,3\n");
        memset(small, 'z', sizeof small);
        st = sfm_tracks_open(&r, bad, small, sizeof small);
        if (st == SFM_OK) {
            st = sfm_tracks_next_frame(&r, &frame, &t, obs, 2, &n, &eof, small, sizeof small);
        }
        CHECK(st == SFM_E_PARSE && memchr(small, '\0', sizeof small) != NULL,
              "small err buffer: %d", (int)st);
        sfm_tracks_close(&r);
    }
}

int main(void)
{
    testfs_open("test_tracks_csv");
    test_valid();
    test_header_only();
    test_line_length();
    test_errors();
    test_args();
    CHECK(testfs_close() == 0, "scratch folder not removed");
    return CHECK_DONE("test_tracks_csv");
}
