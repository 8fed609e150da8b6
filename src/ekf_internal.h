/* ekf_internal.h - functions shared inside the filter: the state table
 * (ekf_state.c, which calls only gauge.c, a leaf: gauge.h) and the stages
 * ekf.c runs (start.c, anchor.c, subfilter.c, which use only the state
 * table). */
#ifndef SFM_EKF_INTERNAL_H
#define SFM_EKF_INTERNAL_H

#include "sfm_ekf.h"

/* Median depth of the features in the current camera (reference units). */
double ekf_median_depth(const sfm_ekf_t *e);
/* Empty filter: motion block only, nothing initialized. */
void ekf_clear_filter(sfm_ekf_t *e);
/* Remove the nd state indices in drop (any order) from x and P. */
void ekf_drop_states(sfm_ekf_t *e, const int *drop, int nd);
/* Append a feature; y0var is the 2x2 covariance upper triangle (xx, xy, yy),
 * lambda its inverse depth (world) with variance lamvar.
 * Returns its index or -1 when the filter is full. */
int ekf_add_feature(sfm_ekf_t *e, uint32_t id, const double y0[2], const double y0var[3],
                    double lambda, double lamvar, int fix_y0, int fix_lambda, unsigned roles);
/* start.c: one frame while not initialized (may start the filter); what a
 * healthy frame leaves for a later restart; the restart after a divergence. */
void ekf_start_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm);
void ekf_start_note_frame(sfm_ekf_t *e, const sfm_meas_t *m, int nm, const double Rwc[9], const double pwc[3]);
void ekf_start_after_reset(sfm_ekf_t *e);
/* anchor.c: move the world to the current camera when the chart degenerates. */
int ekf_anchor_maybe(sfm_ekf_t *e);
void ekf_reanchor(sfm_ekf_t *e);
/* Give roles back from stand-in j: its frozen states are released with the
 * variances they had when frozen (correlations are lost: conservative). */
void ekf_release_reference(sfm_ekf_t *e, int j, unsigned roles);
int ekf_depth_free(const sfm_ekf_t *e);
/* Run, start and insert subfilters for this frame (after the main update). */
/* A subfilter's world point (y0, lambda) for insertion (subfilter.c):
 * through the camera at tau with covariance C (the paper's (4)), or through
 * the current camera with the covariance Cc given the current pose and
 * Bx = d(y0, lambda)/d(T, Omega). Return 0 when the point is not in front of
 * the world camera. Exposed for tests/unit/test_jacobians.c. */
int ekf_sub_world(const sfm_ekf_t *e, const sfm_subfilter_t *s, double y0[2], double *lam, double C[9]);
int ekf_sub_world_now(const sfm_ekf_t *e, const sfm_subfilter_t *s, double y0[2], double *lam, double Cc[9],
                      double Bx[3][6], double Qn[9], int *wide);
void ekf_subfilters_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int allow_new);

#endif
