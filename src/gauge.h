/* gauge.h - a change of gauge carried by the covariance (gauge.c). */
#ifndef SFM_GAUGE_H
#define SFM_GAUGE_H

#include "sfm_ekf.h"

/* The new gauge fixes the m = 7 coordinates (feature feat[i], component
 * comp[i]: 0, 1 for y0, 2 for lambda; three directions and one depth; or,
 * feat[i] = -1, the current camera's state comp[i], 0-2 T and 3-5 Omega;
 * -2, the projection of the camera's T on the unit vector proj[comp[i]]
 * (comp 0 or 1); -3, the change's own g[comp[i]] held at 0 (comp 6: the
 * scale pinned); the re-anchoring's gauges, anchor.c) at their current
 * values. P becomes
 * the covariance of the state in the world that gauge defines; the values
 * are unchanged. The coordinates that are states get zero rows, columns and
 * process noise; the caller drops or keeps them. Returns 0 (nothing changed)
 * when m is not 7, with the focal state, or when the constraints do not
 * fix the gauge (collinear directions). var_scale (may be NULL): the
 * variance of the change's log scale sigma, the new unit against the old. */
int ekf_gauge_change(sfm_ekf_t *e, const int *feat, const int *comp, int m, const double (*proj)[3],
                     double *var_scale);

#endif
