/* sfm_tracks_csv.h - streaming reader of feature-track CSV files (platform
 * layer: stdio; no heap allocation, one FILE* held between open and close).
 *
 * Format. The first line is exactly
 *     frame,t,id,u,v
 * and every following line is one visible feature in one frame:
 *     frame  non-negative decimal integer <= INT_MAX (digits only)
 *     t      time stamp, seconds (finite decimal number)
 *     id     track id, decimal integer 0 .. 2^32-1 (digits only)
 *     u, v   pixel coordinates (finite decimal numbers), origin at the centre
 *            of the top-left pixel, x right, y down
 * Rules, each violation an error:
 *   - exactly 5 comma-separated fields, none empty, no surrounding blanks,
 *     no quoting, nothing after the number ("1.5x" is an error);
 *   - numbers must be finite ("nan", "inf", "1e999" are errors);
 *   - the rows of one frame are contiguous and frame numbers strictly
 *     increase from one group to the next (gaps are allowed);
 *   - all rows of a frame carry the same t (compared as parsed doubles), and
 *     t strictly increases from frame to frame (SFM_E_TIME);
 *   - an id appears at most once per frame;
 *   - a frame has at most max_obs rows (the caller's buffer);
 *   - a line holds at most SFM_TRACKS_LINE_MAX characters, not counting its
 *     line ending; lines end in "\n" or "\r\n" (the last one may have none);
 *   - no NUL bytes; empty lines are accepted only at the end of the file.
 * A UTF-8 byte-order mark before the header is skipped.
 *
 * Error messages (err, when err != NULL and errlen > 0) are one line,
 * "<path>:<line>: <problem>" with a 1-based line number, e.g.
 *     tracks.csv:12: column 'u': expected a number, got 'abc'
 * and err[0] = '\0' on success.
 */
#ifndef SFM_TRACKS_CSV_H
#define SFM_TRACKS_CSV_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sfm_status.h"

/* Longest accepted line, characters, without the line ending. */
#define SFM_TRACKS_LINE_MAX 512
/* Longest path kept for messages (longer paths are truncated in messages). */
#define SFM_TRACKS_PATH_MAX 1024

/* One observation: feature id at pixel (u, v). */
typedef struct {
    uint32_t id;
    double u, v;
} sfm_track_obs_t;

/* Reader state. Treat as opaque; it may live on the stack or be static. */
typedef struct {
    FILE *f;
    char path[SFM_TRACKS_PATH_MAX];
    unsigned long line;          /* lines read so far (the last line's number) */
    unsigned long blank_line;    /* first of a run of empty lines, 0 if none */
    int state;                   /* 0 closed, 1 reading, 2 end of file, 3 failed */
    /* The row read ahead: the first row of the next frame. */
    int have_next;
    int next_frame;
    double next_t;
    sfm_track_obs_t next_obs;
    unsigned long next_line;
    /* The last frame returned. */
    int have_prev;
    int prev_frame;
    double prev_t;
    char buf[SFM_TRACKS_LINE_MAX + 2];
} sfm_tracks_reader_t;

/* Open path and check its header. On success the reader holds the file open
 * until sfm_tracks_close. Returns
 *   SFM_E_ARG    r or path NULL
 *   SFM_E_IO     the file cannot be opened or read
 *   SFM_E_PARSE  the file is empty or the first line is not the header
 * On failure nothing stays open (sfm_tracks_close is still allowed). */
sfm_status_t sfm_tracks_open(sfm_tracks_reader_t *r, const char *path, char *err, size_t errlen);

/* Read the next frame: its number, its time stamp and its observations (in
 * file order) into obs[0 .. *n_obs-1]. A frame is returned once the line
 * after it (the first row of the next frame, or the end of the file) has
 * been read and checked.
 *   SFM_OK with *eof = 0: a frame (*n_obs >= 1).
 *   SFM_OK with *eof = 1: end of file; *n_obs = 0, *frame = -1, *t = 0; later
 *                         calls keep reporting the end.
 *   SFM_E_PARSE  a malformed line, non-increasing frame number, duplicate id,
 *                more than max_obs rows in the frame
 *   SFM_E_TIME   t differs within a frame or does not increase between frames
 *   SFM_E_IO     read error
 *   SFM_E_ARG    NULL pointer or max_obs < 1
 *   SFM_E_STATE  the reader is not open, or an earlier call failed (errors
 *                are final: the reader does not resynchronise)
 * Output arguments other than err are written only on SFM_OK (obs may be
 * partly overwritten on error). */
sfm_status_t sfm_tracks_next_frame(sfm_tracks_reader_t *r, int *frame, double *t,
                                   sfm_track_obs_t *obs, int max_obs, int *n_obs, int *eof,
                                   char *err, size_t errlen);

/* Line number (1-based) of the last line read, 0 before open. */
unsigned long sfm_tracks_line(const sfm_tracks_reader_t *r);

/* Close the file. Safe on a reader that failed to open or is already closed
 * (but r must have been passed to sfm_tracks_open first, or zeroed). */
void sfm_tracks_close(sfm_tracks_reader_t *r);

#endif
