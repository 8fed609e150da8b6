/* sfm_config.h - every compile-time limit of sfm-ekf lives here (Lua/stb style).
 *
 * The estimator, the front end and the runtime size all their arrays from these
 * numbers; nothing in src/ allocates. Change a limit here and rebuild.
 */
#ifndef SFM_CONFIG_H
#define SFM_CONFIG_H

/* ---- main filter (paper, model (2)) ---------------------------------- */
/* Features held in the main filter at once (N in the paper). */
#ifndef SFM_MAX_FEATURES
#define SFM_MAX_FEATURES 64
#endif
/* New-feature subfilters (model (3)) running at once. */
#ifndef SFM_MAX_SUBFILTERS
#define SFM_MAX_SUBFILTERS 64
#endif
/* Motion block: T(3) Omega(3) V(3) omega(3) and the optional focal state. */
#define SFM_MOTION_DIM 12
#define SFM_FOCAL_DIM 1
/* Copy of T, Omega at the first frame, kept only to express the output in
 * the first camera's frame (never measured, no effect on the estimate). */
#define SFM_CLONE_DIM 6
/* Largest state: motion, focal, and 3 states per feature (y0 x,y and rho).
 * The minimal realization uses 3N+5 of them (features 1-3 have no y0 state,
 * feature 1 no rho); the spare rows keep the layout simple after switches. */
/* Poses of subfilters' first frames held in the state (estimator.sub_clone,
 * on by default): at most this many frames at once, 6 states each. */
#ifndef SFM_SUB_CLONES
#define SFM_SUB_CLONES 8
#endif
#define SFM_STATE_MAX (SFM_MOTION_DIM + SFM_FOCAL_DIM + SFM_CLONE_DIM + 3 * SFM_MAX_FEATURES + 6 * SFM_SUB_CLONES)
/* Largest measurement vector: two normalized coordinates per feature. */
#define SFM_MEAS_MAX (2 * SFM_MAX_FEATURES)
/* A ray this far off the optical axis (degrees) or farther is measured as a
 * unit bearing in its tangent plane (sfm_meas_t.wide), not in normalized
 * coordinates: those grow as tan theta (5.7 at 80 degrees, none at 90), and
 * so do their noise and the curvature of the projection the filter
 * linearizes. Below it the normalized plane is kept, bit for bit as before. */
#define SFM_WIDE_RAY_DEG 80.0
/* Measurements one frame may carry (tracked plus new candidates). */
#define SFM_MAX_FRAME_MEAS (SFM_MAX_FEATURES + SFM_MAX_SUBFILTERS + 64)
/* Bounded store of last estimates of lost features (section 3.1). Oldest
 * entries are overwritten first. */
#define SFM_MAX_STORE 512
/* The filter's health check (src/ekf.c, state_healthy): P's Cholesky on a
 * copy taken every SFM_HEALTH_FRAMES frames, spread over the next frames at
 * about SFM_HEALTH_WORK multiply-adds each (n^3 / 6 in all: 2.7 M at n =
 * 253, so 11 frames of the 30), instead of one frame of 5.5 M instructions
 * more. */
#define SFM_HEALTH_FRAMES 30
#define SFM_HEALTH_WORK 2.5e5
/* Frames a feature's image velocity is averaged over (ref_lifetime: the
 * stand-in's expected stay in view). */
#define SFM_REF_VEL_FRAMES 8
/* The longest stay in view ref_lifetime credits (frames): a feature that
 * does not move in the image is not promised forever. */
#define SFM_REF_STAY_MAX 1000.0
/* Longest wait for parallax at a start (frames): sfm_ekf_params_t's
 * init_max_frames must be below it. Nothing is buffered per frame (the start
 * keeps the anchor and the previous frame only); the bound is the promise
 * that a camera that never translates still gets a rotation-only start. */
#define SFM_INIT_FRAMES 64
/* Frames kept between the anchor and the start to weigh the relief
 * ambiguity (start.c); spaced evenly, the spacing doubling as the wait
 * grows. */
#define SFM_START_KEYFRAMES 8
/* Cameras of the start's window bundle adjustment (startba.c): the current
 * frame, the previous one (the velocities) and up to this minus 2 of the
 * keyframes, spread over the window. Its reduced camera system is 6 x this
 * square, and its cost per system grows with this squared. */
#define SFM_STARTBA_CAMS 6
#if SFM_STARTBA_CAMS < 4
#error "SFM_STARTBA_CAMS: the current frame, the previous one and at least two keyframes"
#endif
/* Features per block of the update (9)-(10): the block's 2B measurements
 * are one batch update, the blocks follow one another (the same estimate as
 * one batch, exact arithmetic). The covariance then passes through the
 * cache once a block instead of once a feature, and the Joseph downdate is
 * one rank-4B product (register-blocked) instead of B rank-4 ones. */
#ifndef SFM_EKF_BLOCK
#define SFM_EKF_BLOCK 16
#endif
/* Columns per chunk of the update's forward substitution Y = C^-1 G: the
 * block's 2 SFM_EKF_BLOCK rows of a chunk (32 x 64 doubles, 16 KB) stay in
 * a 32 KB first-level data cache while every row is solved. */
#define SFM_EKF_CHUNK 64
/* Frames of innovation statistics kept for divergence detection. */
#define SFM_NIS_WINDOW 30

/* ---- front end (images, corners, KLT) --------------------------------- */
/* Largest image the front end accepts (8-bit gray). */
#define SFM_MAX_IMAGE_WIDTH 1280
#define SFM_MAX_IMAGE_HEIGHT 800
/* Pyramid levels, level 0 included. */
#define SFM_MAX_PYR_LEVELS 5
/* Largest KLT window side (odd), pixels. */
#define SFM_KLT_MAX_WIN 31
/* Largest first-sighting template side (odd, sfm_patch.h), pixels. */
#define SFM_PATCH_MAX_WIN 21
/* Tracks the front end follows at once (main filter plus subfilters). */
#define SFM_MAX_TRACKS (SFM_MAX_FEATURES + SFM_MAX_SUBFILTERS)
/* Corner candidates kept before selection. */
#define SFM_MAX_CORNER_CANDIDATES 4096
/* Cells of the selection grid (spread over the image, paper 3.3). */
#define SFM_MAX_GRID_CELLS 256

/* ---- timing budget (ms per frame, wall clock) -----------------------------
 * Reported by `sfm replay` on exit and checked by `make bench` on the machine
 * that runs it (wall clock: preemption shows up in the max). The loop runs
 * at 30 Hz: the whole frame must fit in 33.3 ms with room for the OS. What
 * binds on every machine is the instruction budget below; its meaning on a
 * Raspberry Pi is docs/PERFORMANCE.md's cost model (`make costmodel`). */
#define SFM_BUDGET_MS_PYRAMID 0.5
#define SFM_BUDGET_MS_TRACK 1.5
#define SFM_BUDGET_MS_DETECT 1.0
#define SFM_BUDGET_MS_PREDICT 0.1
#define SFM_BUDGET_MS_UPDATE 1.5
#define SFM_BUDGET_MS_SUBFILTERS 0.5
#define SFM_BUDGET_MS_FRONTEND 2.0
#define SFM_BUDGET_MS_FILTER 2.0
#define SFM_BUDGET_MS_FRAME 5.0
#define SFM_BUDGET_MS_SEND 0.2     /* encode and hand to the transport */
/* frame in hand (capture ring / file) to the last MAVLink byte written */
#define SFM_BUDGET_MS_LATENCY 6.0
/* MJPEG to grey (libjpeg-turbo, platform/mjpeg.c) in the capture thread,
 * which runs on its own core beside the frame: it bounds the camera's
 * rate, not the frame's 5 ms. Measured 0.69 ms median, 0.85 ms max at
 * 640x480 on the x86-64 host (build/tests/test_mjpeg); 4 ms leaves 5x for a
 * slower board's core. */
#define SFM_BUDGET_MS_DECODE 4.0
/* ---- instruction budget (instructions per frame, worst frame) -----------
 * Unlike time, an instruction count is the same on every run of the same
 * build: `make budget` (tools/budget.py, also run by `make test`) counts
 * every stage of every frame with callgrind, 300 frames of a rendered
 * 640x480 orbit (0.5 m/s, 26 deg/s, features turning over) with 64
 * features, the lens covered at frames 194-199 (a reset and a restart), and
 * fails when a stage's worst frame exceeds its budget by more than 10 %.
 * The budgets are the worst frames measured on 2026-12-18 (gcc 12, x86-64,
 * -O3 core), rounded up: a guard against new work, not a target. What they
 * mean on a Raspberry Pi is in docs/PERFORMANCE.md (the cost model: the
 * arm64 build's counts under qemu and an assumed IPC). The worst frame is the first one of the blackout: the
 * KLT runs every track to max_iter at every level, its bound by
 * construction (tracks x levels x max_iter x window). */
#define SFM_BUDGET_INSN_PYRAMID 1.3e6
#define SFM_BUDGET_INSN_TRACK 3.8e7
#define SFM_BUDGET_INSN_DETECT 6.2e6
#define SFM_BUDGET_INSN_FRONTEND 4.4e7
#define SFM_BUDGET_INSN_PREDICT 3.7e4
#define SFM_BUDGET_INSN_UPDATE 1.1e7
/* subfilters: 2.6e5 until 2026-12-24; the subfilters' cameras tau in the
 * state (estimator.sub_clone) added the motion's covariance to every
 * subfilter update (a 12 x 12 form) and the insertion's conditional: worst
 * frame 425 905 (378 029 since), rounded up */
#define SFM_BUDGET_INSN_SUBFILTERS 4.7e5
#define SFM_BUDGET_INSN_FILTER 1.6e7
#define SFM_BUDGET_INSN_FRAME 5.0e7
#define SFM_BUDGET_INSN_SEND 6.2e4
/* Stage times, two records per stage (sfm_timing.h):
 * - the last SFM_TIMING_RING frames raw, with their frame index: exact
 *   median, p99 and max and the frame that produced them (the whole run
 *   while it has at most this many frames; 12 bytes a frame a stage);
 * - log-spaced bins over the whole run, SFM_HISTO_PER_DECADE to a decade
 *   from 1 us to 100 s: a bin spans a factor 10^(1/230) = 1.0101, so a
 *   quantile reported at its bin's geometric middle is within 0.51 % of
 *   the exact one however long the run. */
#define SFM_TIMING_RING 16384
#define SFM_HISTO_PER_DECADE 230
#define SFM_HISTO_DECADES 8
#define SFM_HISTO_BINS (SFM_HISTO_PER_DECADE * SFM_HISTO_DECADES + 1)

/* ---- simulator ------------------------------------------------------- */
#define SFM_SIM_MAX_POINTS 4096

/* ---- documented ranges of a calibration (sfm_camera_check) ----------- */
/* Size a calibration file may state (it may be scaled to the images by up
 * to SFM_CAMERA_MAX_RESCALE either way, sfm_camera_fit_size). */
#define SFM_RANGE_CAM_SIZE_MIN 1
#define SFM_RANGE_CAM_SIZE_MAX 16384
#define SFM_CAMERA_MAX_RESCALE 16.0
/* Relative difference of the two sides' scale factors a resize may have
 * (1280x720 -> 854x480 differs by 0.08 %); more is a crop. */
#define SFM_CAMERA_ASPECT_TOL 0.01
/* Field of view across the image width, degrees: fx within
 * [W / (2 tan(max/2)), W / (2 tan(min/2))]; a pinhole cannot reach 180. */
#define SFM_RANGE_FOV_MIN_DEG 1.0
#define SFM_RANGE_FOV_MAX_DEG 170.0
/* fy / fx: square pixels are 1; anamorphic sensors stay well inside. */
#define SFM_RANGE_ASPECT_MIN 0.5
#define SFM_RANGE_ASPECT_MAX 2.0
/* Principal point, as fractions of the size from the top-left corner. */
#define SFM_RANGE_CENTRE_MIN (-0.5)
#define SFM_RANGE_CENTRE_MAX 1.5
/* |k1|, |k2|, |k3| and |p1|, |p2| (normalized coordinates). Beyond them the
 * polynomial describes no lens; within them the radial map must also be
 * monotonic out to the nearest image edge (sfm_camera_check). */
#define SFM_RANGE_RADIAL_MAX 1000.0
#define SFM_RANGE_TANGENTIAL_MAX 1.0
/* Kalibr omni's xi (0: a plain pinhole; catadioptric and wide lenses
 * calibrate to 0.5-2) */
#define SFM_RANGE_OMNI_XI_MAX 3.0
/* A rotation in a configuration: |R^T R - I| (max element) and |det R - 1|
 * within this (four significant digits typed by hand), then projected to
 * the nearest rotation. */
#define SFM_RANGE_ROTATION_TOL 1e-4
/* Lever arm p_bc, each component, metres (a drone's camera is on it). */
#define SFM_RANGE_LEVER_ARM_MAX 10.0

#endif /* SFM_CONFIG_H */
