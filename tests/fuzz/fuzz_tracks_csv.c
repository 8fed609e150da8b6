/* fuzz_tracks_csv.c - libFuzzer harness for the feature-track CSV reader
 * (platform/tracks_csv.c): sfm_tracks_open, sfm_tracks_next_frame until the
 * end or an error, sfm_tracks_close.
 *
 * The input is the CSV file (a per-process memfd). The first input byte
 * also picks max_obs (the caller's buffer, 1..FUZZ_MAX_OBS) so that the
 * "more than max_obs rows" path is reached with small inputs; the byte is
 * still part of the file (a seed starts with "frame,...": 'f' = 102).
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include <limits.h>

#include "sfm_config.h"
#include "sfm_tracks_csv.h"

#define FUZZ_MAX_OBS 256
/* Frames read per input at most: the input is bounded by -max_len anyway,
 * this only keeps one execution short if the reader ever loops. */
#define FUZZ_MAX_FRAMES 100000

typedef struct {
    int have_prev;
    int prev_frame;
    double prev_t;
    unsigned long prev_line;
} track_state_t;

/* check_accepted: one frame sfm_tracks_next_frame returned SFM_OK with
 * eof = 0 for (include/sfm_tracks_csv.h):
 *  - 1 <= n_obs <= max_obs;
 *  - frame in 0..INT_MAX, strictly greater than the previous frame's;
 *  - t finite and strictly greater than the previous frame's t (so the
 *    timestamps of consecutive frames never decrease);
 *  - every u, v finite; ids unique within the frame;
 *  - the line counter never goes backwards; err cleared.
 * And for the end (eof = 1): n_obs = 0, frame = -1, t = 0, and it stays
 * reported on later calls (checked in the loop). */
static void check_accepted(track_state_t *st, int frame, double t, const sfm_track_obs_t *obs, int n_obs, int max_obs,
                           unsigned long line, const char *err)
{
    FUZZ_CHECK(err[0] == '\0', "err not cleared on success: '%s'", err);
    FUZZ_CHECK(n_obs >= 1 && n_obs <= max_obs, "n_obs %d (max_obs %d)", n_obs, max_obs);
    FUZZ_CHECK(frame >= 0, "frame %d", frame);
    FUZZ_FINITE(t);
    for (int i = 0; i < n_obs; i++) {
        FUZZ_FINITE(obs[i].u);
        FUZZ_FINITE(obs[i].v);
        for (int j = 0; j < i; j++)
            FUZZ_CHECK(obs[i].id != obs[j].id, "duplicate id %lu in frame %d", (unsigned long)obs[i].id, frame);
    }
    if (st->have_prev) {
        FUZZ_CHECK(frame > st->prev_frame, "frame %d after frame %d", frame, st->prev_frame);
        FUZZ_CHECK(t > st->prev_t, "t %.17g of frame %d not after t %.17g of frame %d", t, frame, st->prev_t,
                   st->prev_frame);
        FUZZ_CHECK(line >= st->prev_line, "line counter went back: %lu after %lu", line, st->prev_line);
    }
    st->have_prev = 1;
    st->prev_frame = frame;
    st->prev_t = t;
    st->prev_line = line;
}

static fuzz_memfile_t g_file;

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    fuzz_memfile_open(&g_file, "tracks.csv");
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static sfm_tracks_reader_t r;
    static sfm_track_obs_t obs[FUZZ_MAX_OBS + 1];
    char err[256];
    track_state_t st = { 0, 0, 0.0, 0 };
    int max_obs = size > 0 ? 1 + data[0] % FUZZ_MAX_OBS : FUZZ_MAX_OBS;

    fuzz_memfile_write(&g_file, data, size);
    sfm_status_t s = sfm_tracks_open(&r, g_file.path, err, sizeof err);
    FUZZ_LOG("tracks_csv: open status %d %s", (int)s, err);
    if (s != SFM_OK) {
        FUZZ_CHECK(s == SFM_E_PARSE || s == SFM_E_IO, "open: unexpected status %d", (int)s);
        FUZZ_CHECK(r.f == NULL, "open failed but the file stays open");
        fuzz_check_err_line(err, sizeof err);
        sfm_tracks_close(&r); /* allowed after a failed open */
        return 0;
    }
    FUZZ_CHECK(err[0] == '\0', "open: err not cleared: '%s'", err);
    for (int k = 0; k < FUZZ_MAX_FRAMES; k++) {
        int frame = -2, n = -2, eof = -2;
        double t = -2.0;
        /* a guard element past max_obs: the reader must not write it */
        obs[max_obs].id = 0xDEADBEEFu;
        s = sfm_tracks_next_frame(&r, &frame, &t, obs, max_obs, &n, &eof, err, sizeof err);
        FUZZ_CHECK(obs[max_obs].id == 0xDEADBEEFu, "wrote past max_obs = %d", max_obs);
        FUZZ_LOG("tracks_csv: frame call %d: status %d eof %d n %d %s", k, (int)s, eof, n, s ? err : "");
        if (s != SFM_OK) {
            FUZZ_CHECK(s == SFM_E_PARSE || s == SFM_E_TIME || s == SFM_E_IO, "next_frame: unexpected status %d",
                       (int)s);
            fuzz_check_err_line(err, sizeof err);
            FUZZ_CHECK(err[0] != '\0', "no message for status %d", (int)s);
            /* errors are final */
            s = sfm_tracks_next_frame(&r, &frame, &t, obs, max_obs, &n, &eof, err, sizeof err);
            FUZZ_CHECK(s == SFM_E_STATE, "after an error: status %d, not SFM_E_STATE", (int)s);
            break;
        }
        if (eof) {
            FUZZ_CHECK(eof == 1 && n == 0 && frame == -1 && t == 0.0, "end: eof %d n %d frame %d t %g", eof, n, frame,
                       t);
            s = sfm_tracks_next_frame(&r, &frame, &t, obs, max_obs, &n, &eof, err, sizeof err);
            FUZZ_CHECK(s == SFM_OK && eof == 1 && n == 0 && frame == -1, "end not reported again: status %d eof %d",
                       (int)s, eof);
            break;
        }
        FUZZ_CHECK(eof == 0, "eof %d", eof);
        check_accepted(&st, frame, t, obs, n, max_obs, sfm_tracks_line(&r), err);
    }
    sfm_tracks_close(&r);
    FUZZ_CHECK(r.f == NULL, "file open after close");
    return 0;
}
