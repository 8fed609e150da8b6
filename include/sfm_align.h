/* sfm_align.h - similarity alignment of two point sets (Horn's closed form
 * with unit quaternions; the same optimum as Umeyama's), for the absolute
 * trajectory error after alignment and the tag check. */
#ifndef SFM_ALIGN_H
#define SFM_ALIGN_H

/* Find s, R (3x3 row-major), t minimizing sum |b_i - (s R a_i + t)|^2.
 * with_scale = 0 fixes s = 1 (SE(3) alignment). Returns 0, or -1 when n < 3
 * or the points are degenerate. */
int sfm_align_sim3(const double (*a)[3], const double (*b)[3], int n, int with_scale, double *s, double R[9],
                   double t[3]);
/* RMSE of b_i against s R a_i + t. */
double sfm_align_rmse(const double (*a)[3], const double (*b)[3], int n, double s, const double R[9],
                      const double t[3]);

#endif
