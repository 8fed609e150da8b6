/* ekf_internal.h - functions shared by ekf.c and subfilter.c only. */
#ifndef SFM_EKF_INTERNAL_H
#define SFM_EKF_INTERNAL_H

#include "sfm_ekf.h"

/* Append a feature; y0var is the 2x2 covariance upper triangle (xx, xy, yy).
 * Returns its index or -1 when the filter is full. */
int ekf_add_feature(sfm_ekf_t *e, uint32_t id, const double y0[2], const double y0var[3],
                    double rho, double rhovar, int fix_y0, int fix_rho, unsigned roles);
/* Give roles back from stand-in j: its frozen states are released with the
 * variances they had when frozen (correlations are lost: conservative). */
void ekf_release_reference(sfm_ekf_t *e, int j, unsigned roles);
/* Run, start and insert subfilters for this frame (after the main update). */
void ekf_subfilters_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int allow_new);

#endif
