/* anchor.c - re-anchoring: the world frame moves to the current camera.
 *
 * The points of model (2) are X_w = [y0; 1] / lambda in the world frame, a
 * chart that covers only points in front of the world camera and degrades as
 * their rays turn away from its axis; a camera that turns or travels far from
 * the anchor sees points the chart cannot hold (a full turn) or holds badly
 * (new features far from the anchor are nonlinear in their inverse depth, so
 * the insertion rule keeps them waiting). So, when the camera's optical axis
 * is more than anchor_max_angle off the anchor's or its centre more than
 * anchor_max_dist median depths away, the world becomes the current camera
 * as estimated, G: X' = R_a X + T_a with (R_a, T_a) = (exp(Omega^), T) at
 * their estimates. G is a fixed transform (the estimate, not a random
 * variable), so every state maps on its own:
 *   point     u = R_a [y0; 1] + lambda T_a,  y0' = u_xy / u_z,  lambda' = lambda / u_z
 *   camera    Omega' = Log(exp(Omega^) R_a^T) (0),  T' = T - exp(Omega'^) T_a (0)
 *   T0, Omega0 (the output frame's copy) the same way as the camera
 *   V, omega, kappa unchanged (camera-frame quantities)
 * and P' = J P J^T with J block-diagonal (the linearization of each map; the
 * maps are smooth, the first-order transform is what an EKF carries). The
 * output pose R0 R^T, T0 - R0 R^T T is invariant under G, so the output is
 * continuous exactly. The gauge keeps its references (3.2): a reference's
 * fixed coordinates are mapped at their estimates and stay fixed (the
 * saturation of 2.2.1: the part of their new value that came from free
 * states is frozen at its estimate, a bias of the kind 3.2 accepts for a
 * switch). Subfilters and the store of lost features move with the world.
 * Cost O(n^2) (each block of J touches its rows and columns once).
 *
 * With reanchor_carry (the default) the new world is the current camera
 * itself, a random variable: before the fixed map above, the gauge change
 * of gauge.c fixes the camera's (T, Omega) and the depth reference at their
 * values (g = [w, d, sigma] solved for those 7 coordinates), so P' carries
 * the camera's error in the points, the first camera's copy and the
 * subfilters' cameras, and the map then moves an exact camera to exact 0.
 * Without it the camera kept its error after every re-anchoring, and each
 * later T was off by it in the depth column dh/dlambda = D T of (11)
 * (sfm-sim --jacobian-truth measures that column's cost). The values are
 * the same either way; the change's log scale sigma (the new unit against
 * the old) joins the lost scale about the output's origin (lost_w). Cost
 * O(7 n^2) more: 2.0-2.3 M instructions on yaw360t's re-anchoring frames. */
#include <math.h>
#include <string.h>

#include "ekf_internal.h"
#include "gauge.h"
#include "sfm_so3.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

/* J, block-diagonal (sfm_ekf_t.jb): the blocks' state indices idx[0..m-1]
 * (m <= 6) and their m x m Jacobians B (row-major). */
typedef sfm_ekf_jblocks_t jblocks_t;

static void jblocks_add(jblocks_t *J, const int *idx, int m, const double *B)
{
    if (m <= 0 || J->n >= (int)(sizeof J->m / sizeof J->m[0])) return;
    J->m[J->n] = m;
    memcpy(J->idx[J->n], idx, (size_t)m * sizeof(int));
    memcpy(J->B[J->n], B, (size_t)(m * m) * sizeof(double));
    J->n++;
}

/* P <- J P on the blocks' rows (a state in no block keeps its row). Each
 * block's new rows are combinations of its old rows, built in the scratch
 * tmp (6 rows of n) along the rows, which are contiguous. */
static void jblocks_rows(sfm_ekf_t *e, const jblocks_t *J, double *tmp)
{
    const int n = e->n;
    for (int k = 0; k < J->n; k++) {
        const int m = J->m[k];
        const int *idx = J->idx[k];
        const double *B = J->B[k];
        for (int a = 0; a < m; a++) {
            double *t = tmp + (long)a * n;
            const double *ba = B + a * m;
            if (m == 3) {   /* a feature's (y0, lambda): one fused pass */
                const double *r0 = &PIX(e, idx[0], 0), *r1 = &PIX(e, idx[1], 0), *r2 = &PIX(e, idx[2], 0);
                for (int j = 0; j < n; j++) t[j] = ba[0] * r0[j] + ba[1] * r1[j] + ba[2] * r2[j];
                continue;
            }
            const double *r0 = &PIX(e, idx[0], 0);
            for (int j = 0; j < n; j++) t[j] = ba[0] * r0[j];
            for (int b = 1; b + 1 < m; b += 2) {
                const double *rb = &PIX(e, idx[b], 0), *rc = &PIX(e, idx[b + 1], 0);
                for (int j = 0; j < n; j++) t[j] += ba[b] * rb[j] + ba[b + 1] * rc[j];
            }
            if (m % 2 == 0) {
                const double *rl = &PIX(e, idx[m - 1], 0);
                for (int j = 0; j < n; j++) t[j] += ba[m - 1] * rl[j];
            }
        }
        for (int a = 0; a < m; a++) memcpy(&PIX(e, idx[a], 0), tmp + (long)a * n, (size_t)n * sizeof(double));
    }
}

/* P' = J P J^T = J (J P)^T: the rows pass, a transpose, the rows pass
 * again, then exact symmetry (the two sides round differently). */
static void jblocks_apply(sfm_ekf_t *e, const jblocks_t *J)
{
    const int n = e->n;
    double *tmp = e->W;   /* the update's scratch, free here */
    jblocks_rows(e, J, tmp);
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            const double t = PIX(e, i, j);
            PIX(e, i, j) = PIX(e, j, i);
            PIX(e, j, i) = t;
        }
    jblocks_rows(e, J, tmp);
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            const double v = 0.5 * (PIX(e, i, j) + PIX(e, j, i));
            PIX(e, i, j) = PIX(e, j, i) = v;
        }
}

/* Pose (T, Omega) of a camera under G, and the 6x6 Jacobian [T; Omega]. */
static void map_pose(const double Ra[9], const double Ta[3], double T[3], double Om[3], double B[36])
{
    double R[9], Rn[9], Omn[3], Jl_old[9], Jli_new[9], D[9], RT[3], H[9], HJ[9];
    sfm_so3_exp(Om, R);
    sfm_mat3_mul_nt(R, Ra, Rn);
    sfm_so3_log(Rn, Omn);
    sfm_so3_jl(Om, Jl_old);
    sfm_so3_jl_inv(Omn, Jli_new);
    sfm_mat3_mul(Jli_new, Jl_old, D);           /* dOmega'/dOmega */
    sfm_mat3_vec(Rn, Ta, RT);
    sfm_so3_hat(RT, H);
    sfm_mat3_mul(H, Jl_old, HJ);                /* dT'/dOmega = (R' T_a)^ J_l(Omega) */
    memset(B, 0, 36 * sizeof(double));
    for (int i = 0; i < 3; i++) {
        B[i * 6 + i] = 1.0;
        for (int j = 0; j < 3; j++) {
            B[i * 6 + 3 + j] = HJ[i * 3 + j];
            B[(3 + i) * 6 + 3 + j] = D[i * 3 + j];
        }
        T[i] -= RT[i];
        Om[i] = Omn[i];
    }
}

/* A point (y0, lambda) under G and its 3x3 Jacobian; 0 when it would be
 * behind the new world camera. */
static int map_point(const double Ra[9], const double Ta[3], double y0[2], double *lam, double B[9])
{
    double Y[3] = { y0[0], y0[1], 1.0 }, u[3];
    sfm_mat3_vec(Ra, Y, u);
    for (int i = 0; i < 3; i++) u[i] += *lam * Ta[i];
    if (!(u[2] > 1e-9)) return 0;
    double iz = 1.0 / u[2];
    /* du/d(y0, lambda) = [Ra[:, 0:2], Ta] */
    double du[3][3];
    for (int i = 0; i < 3; i++) { du[i][0] = Ra[i * 3]; du[i][1] = Ra[i * 3 + 1]; du[i][2] = Ta[i]; }
    for (int c = 0; c < 3; c++) {
        B[0 * 3 + c] = iz * du[0][c] - u[0] * iz * iz * du[2][c];
        B[1 * 3 + c] = iz * du[1][c] - u[1] * iz * iz * du[2][c];
        B[2 * 3 + c] = -*lam * iz * iz * du[2][c] + (c == 2 ? iz : 0.0);
    }
    y0[0] = u[0] * iz;
    y0[1] = u[1] * iz;
    *lam *= iz;
    return 1;
}

/* reanchor_carry: a gauge that holds the current camera as it is (gauge.c),
 * so that the map below moves an exact camera (it keeps its process noise).
 *   1: the camera's 6 coordinates and the depth reference's inverse depth.
 *      The unit, that reference's depth from the world camera, then steps
 *      by the change's log scale sigma (its variance joins lost_w).
 *   2: the camera's rotation, the two components of T across the
 *      reference's ray, the reference's inverse depth, and sigma pinned at
 *      0: the unit is kept exactly, and the camera's translation along
 *      that ray (the one move that would change the reference's depth)
 *      keeps its error in the camera's row.
 * 0 when the gauge change refused (the focal state, no depth reference):
 * the fixed transform only. Only under the first camera's gauge, where no
 * reference direction is a constant. */
static int carry_camera(sfm_ekf_t *e)
{
    int ref = -1;
    for (int k = 0; k < e->nf && ref < 0; k++)
        if (e->f[k].roles & SFM_ROLE_DEPTH) ref = k;
    if (ref < 0) return 0;
    int feat[7] = { -1, -1, -1, -1, -1, -1, ref }, comp[7] = { 0, 1, 2, 3, 4, 5, 2 };
    double proj[2][3];
    if (e->p.reanchor_carry == 2) {
        /* the reference's ray r in the world, two unit vectors across it,
         * as the camera sees them: T' = T - R d moves along R e for a world
         * move d = e */
        double y0[2], lam, R[9], Qr[9];
        sfm_ekf_feature_y0lambda(e, ref, y0, &lam);
        const double nr = sqrt(y0[0] * y0[0] + y0[1] * y0[1] + 1.0);
        const double r[3] = { y0[0] / nr, y0[1] / nr, 1.0 / nr };
        sfm_tangent_frame(r, Qr);   /* rows 0, 1: across r */
        sfm_so3_exp(e->x + 3, R);
        sfm_mat3_vec(R, Qr, proj[0]);
        sfm_mat3_vec(R, Qr + 3, proj[1]);
        const int f2[7] = { -1, -1, -1, -2, -2, ref, -3 }, c2[7] = { 3, 4, 5, 0, 1, 2, 6 };
        memcpy(feat, f2, sizeof feat);
        memcpy(comp, c2, sizeof comp);
    }
    double q[6];
    memcpy(q, e->q, sizeof q);
    double vs = 0.0;
    if (!ekf_gauge_change(e, feat, comp, 7, (const double (*)[3])proj, &vs)) return 0;
    memcpy(e->q, q, sizeof q);
    if (vs > 0.0) e->lost_w += vs;
    return 1;
}

/* Whether re-anchorings are carried: reanchor_carry on, and the first
 * camera's gauge (the three-direction gauges fix the world by constants of
 * their references, which a moved world would leave wrong). */
int sfm_ekf_reanchor_carried(const sfm_ekf_t *e)
{
    /* depth_free: the unit is the start reference's, not the depth holder's
     * (whose depth is a free state the carry would pin) */
    return e->p.reanchor_carry && e->p.fix_ref_directions == SFM_GAUGE_FIRST_CAMERA && !ekf_depth_free(e);
}

void ekf_reanchor(sfm_ekf_t *e)
{
    if (sfm_ekf_reanchor_carried(e)) (void)carry_camera(e);
    double Ra[9], Ta[3];
    sfm_so3_exp(e->x + 3, Ra);
    memcpy(Ta, e->x, sizeof Ta);
    double kap = e->i_kappa >= 0 ? e->x[e->i_kappa] : 1.0;
    /* a point the new chart cannot hold (behind the new world camera, which
     * a measured point can only be beyond infinity) leaves first (3.1) */
    for (int k = e->nf - 1; k >= 0; k--) {
        double y0[2], lam, B[9];
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        if (!map_point(Ra, Ta, y0, &lam, B)) sfm_ekf_remove_feature(e, k);
    }
    /* J's blocks, and the values (each block's from its own states and
     * Ra, Ta only); P once at the end */
    jblocks_t *const J = &e->jb;
    J->n = 0;
    for (int k = 0; k < e->nf; k++) {
        sfm_feature_t *f = &e->f[k];
        double y0[2], lam, B[9];
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        if (!map_point(Ra, Ta, y0, &lam, B)) continue;   /* removed above */
        /* a stand-in reference's saturated states (3.2: rows and columns of
         * P zero, no process noise) stay saturated: mapped in value only */
        int idx[3], m = 0, rows[3];
        int y_free = f->iy >= 0 && e->q[f->iy] > 0.0, l_free = f->il >= 0 && e->q[f->il] > 0.0;
        if (y_free) { idx[m] = f->iy; rows[m++] = 0; idx[m] = f->iy + 1; rows[m++] = 1; }
        if (l_free) { idx[m] = f->il; rows[m++] = 2; }
        double Bs[9];
        for (int a = 0; a < m; a++)
            for (int b = 0; b < m; b++) Bs[a * m + b] = B[rows[a] * 3 + rows[b]];
        jblocks_add(J, idx, m, Bs);
        if (f->iy >= 0) { e->x[f->iy] = y0[0]; e->x[f->iy + 1] = y0[1]; }
        else if (f->y0_img && e->i_kappa >= 0) { f->y0[0] = y0[0] * kap; f->y0[1] = y0[1] * kap; }
        else { f->y0[0] = y0[0]; f->y0[1] = y0[1]; }
        if (f->il >= 0) e->x[f->il] = lam;
        else f->lambda = lam;
    }
    /* the camera, the output frame's copy and the subfilters' cameras tau
     * held in the state (sub_clone) */
    int idx[6];
    double B[36];
    for (int c = 0; c < 2 + SFM_SUB_CLONES; c++) {
        if (c >= 2 && (e->clone_ix[c - 2] < 0 || e->clone_refs[c - 2] == 0)) continue;   /* dormant: constant */
        int base = c == 0 ? 0 : c == 1 ? e->i_clone : e->clone_ix[c - 2];
        for (int i = 0; i < 6; i++) idx[i] = base + i;
        map_pose(Ra, Ta, e->x + base, e->x + base + 3, B);
        jblocks_add(J, idx, 6, B);
    }
    jblocks_apply(e, J);
    /* subfilters: the pose at tau and its covariance */
    for (int i = 0; i < SFM_MAX_SUBFILTERS; i++) {
        sfm_subfilter_t *s = &e->sub[i];
        if (!s->state) continue;
        double T[3], Om[3], Bm[36], C[36];
        memcpy(T, s->T_tau, sizeof T);
        sfm_so3_log(s->R_tau, Om);
        map_pose(Ra, Ta, T, Om, Bm);
        memcpy(s->T_tau, T, sizeof T);
        sfm_so3_exp(Om, s->R_tau);
        for (int a = 0; a < 6; a++)
            for (int b = 0; b < 6; b++) {
                double v = 0.0;
                for (int c = 0; c < 6; c++)
                    for (int d = 0; d < 6; d++)
                        v += Bm[a * 6 + c] * s->Pm_tau[c * 6 + d] * Bm[b * 6 + d];
                C[a * 6 + b] = v;
            }
        memcpy(s->Pm_tau, C, sizeof C);
    }
    /* the store of lost features (switch-back, 3.2) */
    for (int i = 0; i < SFM_MAX_STORE; i++) {
        sfm_stored_t *st = &e->store[i];
        if (!st->valid) continue;
        double Bp[9];
        if (!map_point(Ra, Ta, st->y0, &st->lambda, Bp)) { st->valid = 0; continue; }
        if (st->y0_var[0] > 0.0) {
            /* its (y0, lambda) covariance, block-diagonal as stored, mapped */
            const double Cs[9] = { st->y0_var[0], st->y0_var[1], 0.0, st->y0_var[1], st->y0_var[2], 0.0,
                                   0.0, 0.0, st->lambda_var };
            double Cm[9];
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) {
                    double v = 0.0;
                    for (int c = 0; c < 3; c++)
                        for (int d = 0; d < 3; d++) v += Bp[a * 3 + c] * Cs[c * 3 + d] * Bp[b * 3 + d];
                    Cm[a * 3 + b] = v;
                }
            st->y0_var[0] = Cm[0]; st->y0_var[1] = 0.5 * (Cm[1] + Cm[3]); st->y0_var[2] = Cm[4];
            st->lambda_var = Cm[8];
        } else {
            st->lambda_var *= Bp[8] * Bp[8];
        }
        if (st->lambda > 0.0) {
            st->X[0] = st->y0[0] / st->lambda;
            st->X[1] = st->y0[1] / st->lambda;
            st->X[2] = 1.0 / st->lambda;
        }
    }
    memcpy(e->anchor_R, Ra, sizeof Ra);
    memcpy(e->anchor_T, Ta, sizeof Ta);
    e->st.reanchors++;
    e->last_anchor_frame = (int)e->st.frames;
}

/* anchor_every_frame's chart: the current camera's, when it holds every
 * feature within anchor_max_angle of its axis, the conditioning the rule
 * below keeps for the anchor. A wide lens sees rays beyond it (up to 100
 * degrees off the axis with a 200-degree fisheye), which that chart would
 * hold badly or, beyond 90 degrees, not at all: the anchor then stays and
 * the rule below decides. */
static int every_frame_chart_ok(const sfm_ekf_t *e)
{
    double R[9];
    sfm_so3_exp(e->x + 3, R);
    const double cmin = cos(e->p.anchor_max_angle);
    for (int k = 0; k < e->nf; k++) {
        double y0[2], lam, Y[3], X[3];
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        Y[0] = y0[0]; Y[1] = y0[1]; Y[2] = 1.0;
        sfm_mat3_vec(R, Y, X);
        for (int i = 0; i < 3; i++) X[i] += lam * e->x[i];
        const double nx = sfm_vec3_norm(X);
        if (!(nx > 0.0) || X[2] < cmin * nx) return 0;
    }
    return 1;
}

int ekf_anchor_maybe(sfm_ekf_t *e)
{
    if (!e->st.initialized || e->nf < 3)
        return 0;
    /* anchor_every_frame: the world is always the current camera (the
     * robocentric chart), whatever the chart's conditioning; only where the
     * re-anchoring is carried (a fixed transform every frame would keep
     * the camera's error and add a map's linearization each time) */
    if (e->p.anchor_every_frame && sfm_ekf_reanchor_carried(e) && (int)e->st.frames > e->last_anchor_frame &&
        every_frame_chart_ok(e)) {
        ekf_reanchor(e);
        return 1;
    }
    if ((int)e->st.frames - e->last_anchor_frame < e->p.anchor_min_frames)
        return 0;
    /* The chart's conditioning: the largest angle between a measured
     * feature's ray from the anchor and the anchor's axis, atan |y0|. The
     * camera's own axis is a proxy for where the next features will be. */
    double R[9], c[3], worst = 0.0;
    sfm_so3_exp(e->x + 3, R);
    double cosang = R[8] > 1.0 ? 1.0 : R[8] < -1.0 ? -1.0 : R[8];
    double axis = acos(cosang);
    sfm_mat3_tvec(R, e->x, c);                   /* -camera centre in the world */
    for (int k = 0; k < e->nf; k++) {
        double y0[2], lam;
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        double a = atan(sqrt(y0[0] * y0[0] + y0[1] * y0[1]));
        if (a > worst) worst = a;
    }
    double med = ekf_median_depth(e);
    if (worst > e->p.anchor_max_angle || axis > e->p.anchor_max_angle ||
        sfm_vec3_norm(c) > e->p.anchor_max_dist * med) {
        ekf_reanchor(e);
        return 1;
    }
    return 0;
}
