/* subfilter.c - new features (paper 3.1 and 3.3): one three-state filter per
 * feature on model (3), run with (13) and a Riccati update like (9), and
 * inserted into the main filter through (4) once the main filter's
 * measurement is linear over the new state's uncertainty. By default
 * (sub_clone) the pose of camera tau, the first sighting's, is a state: a
 * copy taken when the subfilter starts, shared by the subfilters of that
 * frame, which the main filter keeps correcting; the subfilter reads camera
 * tau from it, counts the motion between tau and now as P has it in its
 * measurement noise, and (4) is applied at camera tau with the state
 * augmented exactly through the copy. Without it (sub_clone 0) camera tau is
 * the estimate of its frame and (4) is applied at the current camera
 * (sub_insert_now).
 *
 * Subfilter state s = [y_tau (2), lambda_tau]: the point in the camera frame
 * at its first sighting tau is X_tau = [y_tau; 1] / lambda_tau (inverse depth,
 * 1 / reference units). In inverse depth the subfilter needs no triangulation
 * to start (3.1 suggests one): it starts from the paper's prior on the depth
 * (12), and a point without parallax keeps a wide but finite state.
 *
 * A wide ray (sfm_meas_t.wide, a fisheye's rim) has no normalized point: its
 * subfilter holds y_tau in the tangent frame Q_tau of its first bearing
 * (X_tau = Q_tau^T [y_tau; 1] / lambda_tau, y_tau = 0 at the start), each
 * wide measurement is taken in its own bearing's tangent frame, and the
 * insertion goes through the current camera's tangent frame of the point
 * when the point is SFM_WIDE_RAY_DEG or more off the axis. Below that every
 * formula is the normalized one, bit for bit. */
#include <math.h>
#include <string.h>

#include "ekf_internal.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

/* The current camera's [T; Omega] the subfilters condition on: the
 * estimate, or the diagnostic truth (sfm_ekf_t.sub_truth). */
static const double *sub_pose(const sfm_ekf_t *e)
{
    return e->sub_truth_valid ? e->sub_truth : e->x;
}

static double kappa_of(const sfm_ekf_t *e)
{
    return e->i_kappa >= 0 ? e->x[e->i_kappa] : 1.0;
}

/* World point of a subfilter, scaled by lambda_tau: u = R_tau^T ([y;1] -
 * lambda_tau T_tau) (so X_w = u / lambda_tau, (4)), and the camera-t point
 * scaled the same way, X_t = R(t) u + lambda_tau T(t) (model (3)). */
static void sub_point(const sfm_ekf_t *e, const sfm_subfilter_t *s, const double st[3], double Xt[3],
                      double u[3])
{
    double Y[3];
    sfm_tangent_ray(s->wide_tau ? s->Q_tau : NULL, st, Y);
    double d[3] = { Y[0] - st[2] * s->T_tau[0], Y[1] - st[2] * s->T_tau[1], Y[2] - st[2] * s->T_tau[2] };
    double R[9];
    sfm_mat3_tvec(s->R_tau, d, u);
    sfm_so3_exp(sub_pose(e) + 3, R);
    sfm_mat3_vec(R, u, Xt);
    for (int i = 0; i < 3; i++) Xt[i] += st[2] * sub_pose(e)[i];
}

/* dX_t/ds of sub_point (independent of s itself): with M = R(t) R_tau^T,
 * dX/dy = M[:, 0:2] (M Q_tau^T[:, 0:2] for a wide first sighting),
 * dX/dlambda = T(t) - M T_tau; R = R(t) for the caller. */
static void sub_dX(const sfm_ekf_t *e, const sfm_subfilter_t *s, double R[9], double dX[3][3])
{
    double M[9], MT[3], MQ[9];
    sfm_so3_exp(sub_pose(e) + 3, R);
    sfm_mat3_mul_nt(R, s->R_tau, M);
    sfm_mat3_vec(M, s->T_tau, MT);
    const double *My = M;
    if (s->wide_tau) {
        sfm_mat3_mul_nt(M, s->Q_tau, MQ);
        My = MQ;
    }
    for (int i = 0; i < 3; i++) {
        dX[i][0] = My[i * 3];
        dX[i][1] = My[i * 3 + 1];
        dX[i][2] = sub_pose(e)[i] - MT[i];
    }
}

/* sub_clone: this frame's slot, taken on first use by the exact
 * augmentation [x; x_c] with x_c = [T; Omega] (P_cc = P_pp, P_c. = P_p.,
 * no process noise: camera tau does not move); -1 when no slot is free or
 * the state is full (the track then waits for a later frame). */
static int clone_get(sfm_ekf_t *e)
{
    const int fr = (int)e->st.frames;
    int dormant = -1, freec = -1;
    for (int c = 0; c < SFM_SUB_CLONES; c++) {
        if (e->clone_ix[c] >= 0 && e->clone_frame[c] == fr) return c;
        if (e->clone_ix[c] >= 0 && e->clone_refs[c] == 0 && dormant < 0) dormant = c;
        if (e->clone_ix[c] < 0 && freec < 0) freec = c;
    }
    int c = dormant, n = e->n, ix;
    if (c >= 0) {
        ix = e->clone_ix[c];             /* reused in place: no compaction */
    } else {
        if (freec < 0 || n + 6 > SFM_STATE_MAX) return -1;
        c = freec;
        ix = n;
        e->n = n + 6;
        e->clone_ix[c] = ix;
    }
    n = e->n;
    for (int a = 0; a < 6; a++) {
        e->x[ix + a] = e->x[a];
        e->q[ix + a] = 0.0;
        for (int j = 0; j < n; j++) PIX(e, ix + a, j) = PIX(e, j, ix + a) = PIX(e, a, j);
    }
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++) PIX(e, ix + a, ix + b) = PIX(e, a, b);
    e->clone_frame[c] = fr;
    e->clone_refs[c] = 0;
    return c;
}

/* A subfilter ends. Its slot's last user leaves the copy dormant: its rows
 * and columns of P zero (a constant, which no update moves and no map
 * needs), its six states kept for the next frame that takes a slot, since
 * taking them out would compact P, O(n^2), in the subfilter stage. */
static void sub_end(sfm_ekf_t *e, sfm_subfilter_t *s)
{
    s->state = 0;
    const int c = s->clone;
    s->clone = -1;
    if (c < 0 || --e->clone_refs[c] > 0) return;
    const int ix = e->clone_ix[c];
    for (int a = 0; a < 6; a++)
        for (int j = 0; j < e->n; j++) PIX(e, ix + a, j) = PIX(e, j, ix + a) = 0.0;
    e->clone_frame[c] = -1;
}

/* Camera tau from its copy in the state, as now estimated. */
static void clone_tau(const sfm_ekf_t *e, sfm_subfilter_t *s)
{
    const int ix = e->clone_ix[s->clone];
    memcpy(s->T_tau, e->x + ix, sizeof s->T_tau);
    sfm_so3_exp(e->x + ix + 3, s->R_tau);
}

/* (12): y_tau = the measurement, lambda_tau from the paper's prior M.
 * 0 when sub_clone has no slot for this frame. */
static int sub_start(sfm_ekf_t *e, sfm_subfilter_t *s, const sfm_meas_t *mm, double lam0)
{
    double kap = kappa_of(e);
    int clone = -1;
    /* (the diagnostic truth, sfm_ekf_t.sub_truth, is the whole motion: no copy then) */
    if (e->p.sub_clone && !e->p.subminimal && !e->sub_truth_valid && e->p.fix_ref_directions == SFM_GAUGE_FIRST_CAMERA) {
        clone = clone_get(e);
        if (clone < 0) return 0;
        e->clone_refs[clone]++;
    }
    memset(s, 0, sizeof *s);
    s->clone = clone;
    s->id = mm->id;
    s->state = 2;
    s->meas = -1;
    s->s[0] = mm->wide ? 0.0 : mm->x / kap;
    s->s[1] = mm->wide ? 0.0 : mm->y / kap;
    s->s[2] = lam0;
    s->wide_tau = mm->wide != 0;
    if (s->wide_tau) sfm_tangent_frame(mm->b, s->Q_tau);
    double rv = mm->var > 0.0 ? mm->var : e->p.meas_var;
    s->P[0] = s->P[4] = e->p.subminimal ? 0.0 : rv / (kap * kap);
    s->P[8] = e->p.p0_rho * lam0 * lam0;
    s->kappa_tau = kap;
    double R[9];
    sfm_so3_exp(sub_pose(e) + 3, R);
    memcpy(s->R_tau, R, sizeof R);
    memcpy(s->T_tau, sub_pose(e), 3 * sizeof(double));
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            s->Pm_tau[i * 6 + j] = PIX(e, i, j);
    return 1;
}

/* (13) prediction and the Riccati update of model (3) for one subfilter. */
static int sub_update(sfm_ekf_t *e, sfm_subfilter_t *s, const sfm_meas_t *mm, double rv)
{
    const int ny = e->p.subminimal ? 0 : 2;   /* subminimal: y_tau fixed */
    s->P[0] += e->p.q_y0 * (ny > 0);
    s->P[4] += e->p.q_y0 * (ny > 0);
    s->P[8] += e->p.q_rho * s->s[2] * s->s[2];
    double Xt[3], u[3];
    sub_point(e, s, s->s, Xt, u);
    /* a wide measurement: h = pi(Q X) in its bearing's tangent frame, dpi/dX Q */
    double Qm[9], Xq[3], z[2] = { mm->x, mm->y };
    const double *Xm = Xt;
    if (mm->wide) {
        sfm_tangent_frame(mm->b, Qm);
        sfm_mat3_vec(Qm, Xt, Xq);
        Xm = Xq;
        z[0] = z[1] = 0.0;
    }
    if (!(Xm[2] > 1e-6))
        return 0;
    double kap = kappa_of(e), iz = 1.0 / Xm[2];
    double h[2] = { kap * Xm[0] * iz, kap * Xm[1] * iz };
    double D[6] = { kap * iz, 0, -kap * iz * Xm[0] * iz, 0, kap * iz, -kap * iz * Xm[1] * iz };
    if (mm->wide) {
        double Dq[6];
        sfm_mat23_mul3(D, Qm, Dq);
        memcpy(D, Dq, sizeof D);
    }
    double R[9], dX[3][3];
    sub_dX(e, s, R, dX);
    double H[2][3];
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < 3; c++)
            H[r][c] = (c < ny || c == 2) ?
                D[r * 3] * dX[0][c] + D[r * 3 + 1] * dX[1][c] + D[r * 3 + 2] * dX[2][c] : 0.0;
    /* The subfilter treats the main filter's motion as known (model (3));
     * its uncertainty is added to the measurement noise so that the
     * subfilter's variance is honest. dX/dT = lambda I, dX/dOmega =
     * -(R u)^ J_l(Omega). */
    double Jm[2][6], Hh[9], Jl[9], A[9], RU[3];
    sfm_mat3_vec(R, u, RU);
    sfm_so3_hat(RU, Hh);
    sfm_so3_jl(e->x + 3, Jl);
    sfm_mat3_mul(Hh, Jl, A);
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < 3; c++) {
            Jm[r][c] = s->s[2] * D[r * 3 + c];
            Jm[r][3 + c] = -(D[r * 3] * A[c] + D[r * 3 + 1] * A[3 + c] + D[r * 3 + 2] * A[6 + c]);
        }
    /* With camera tau in the state (sub_clone) what the measurement depends
     * on is the motion between the two cameras: [J_t J_c] P_[t,c] [J_t J_c]^T,
     * with dX/dT_c = -lambda M and dX/dOmega_c = M v^ J_l(Omega_c),
     * v = [y; 1] - lambda T_c (M = R(t) R_tau^T) */
    double J12[2][12];
    int nj = 6, ix[12];
    for (int a = 0; a < 6; a++) ix[a] = a;
    for (int r = 0; r < 2; r++)
        for (int a = 0; a < 6; a++) J12[r][a] = Jm[r][a];
    if (s->clone >= 0) {
        const int ic = e->clone_ix[s->clone];
        double Y[3], v[3], vh[9], Jlc[9], M[9], Mv[9], MvJ[9];
        sfm_tangent_ray(s->wide_tau ? s->Q_tau : NULL, s->s, Y);
        for (int i = 0; i < 3; i++) v[i] = Y[i] - s->s[2] * s->T_tau[i];
        sfm_so3_hat(v, vh);
        sfm_so3_jl(e->x + ic + 3, Jlc);
        sfm_mat3_mul_nt(R, s->R_tau, M);
        sfm_mat3_mul(M, vh, Mv);
        sfm_mat3_mul(Mv, Jlc, MvJ);
        for (int r = 0; r < 2; r++)
            for (int c = 0; c < 3; c++) {
                J12[r][6 + c] = -s->s[2] * (D[r * 3] * M[c] + D[r * 3 + 1] * M[3 + c] + D[r * 3 + 2] * M[6 + c]);
                J12[r][9 + c] = D[r * 3] * MvJ[c] + D[r * 3 + 1] * MvJ[3 + c] + D[r * 3 + 2] * MvJ[6 + c];
            }
        for (int a = 0; a < 6; a++) ix[6 + a] = ic + a;
        nj = 12;
    }
    double S[4] = { rv, 0, 0, rv };
    for (int r = 0; r < 2; r++)
        for (int q = 0; q < 2; q++) {
            double v = 0.0;
            for (int a = 0; a < nj; a++)
                for (int b = 0; b < nj; b++)
                    v += e->sub_truth_valid ? 0.0 : J12[r][a] * PIX(e, ix[a], ix[b]) * J12[q][b];
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    v += H[r][a] * s->P[a * 3 + b] * H[q][b];
            S[r * 2 + q] += v;
        }
    double det = S[0] * S[3] - S[1] * S[2];
    if (!(det > 0.0))
        return 0;
    double Si[4] = { S[3] / det, -S[1] / det, -S[2] / det, S[0] / det };
    double rr[2] = { z[0] - h[0], z[1] - h[1] };
    double d2 = rr[0] * (Si[0] * rr[0] + Si[1] * rr[1]) + rr[1] * (Si[2] * rr[0] + Si[3] * rr[1]);
    if (e->p.gate_chi2 > 0.0 && !(d2 <= e->p.gate_chi2))
        return 0;
    /* L = P H^T S^-1 (3x2), Joseph form as in (9) */
    double PH[3][2], L[3][2];
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 2; r++)
            PH[a][r] = s->P[a * 3] * H[r][0] + s->P[a * 3 + 1] * H[r][1] + s->P[a * 3 + 2] * H[r][2];
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 2; r++)
            L[a][r] = PH[a][0] * Si[0 * 2 + r] + PH[a][1] * Si[1 * 2 + r];
    for (int a = 0; a < 3; a++)
        s->s[a] += L[a][0] * rr[0] + L[a][1] * rr[1];
    double G[9], GP[9], Pn[9];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            G[a * 3 + b] = (a == b) - (L[a][0] * H[0][b] + L[a][1] * H[1][b]);
    sfm_mat3_mul(G, s->P, GP);
    sfm_mat3_mul_nt(GP, G, Pn);
    /* the noise the gain saw includes the motion's: S - H P H^T */
    double Rn[4] = { S[0], S[1], S[2], S[3] };
    for (int r = 0; r < 2; r++)
        for (int q = 0; q < 2; q++)
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++)
                    Rn[r * 2 + q] -= H[r][a] * s->P[a * 3 + b] * H[q][b];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            for (int r = 0; r < 2; r++)
                for (int q = 0; q < 2; q++)
                    Pn[a * 3 + b] += L[a][r] * Rn[r * 2 + q] * L[b][q];
    for (int a = 0; a < 3; a++)
        for (int b = a; b < 3; b++) {
            double v = 0.5 * (Pn[a * 3 + b] + Pn[b * 3 + a]);
            s->P[a * 3 + b] = s->P[b * 3 + a] = v;
        }
    s->updates++;
    return isfinite(s->s[2]) && s->P[8] > 0.0;
}

/* (4) in inverse depth: the world direction and inverse depth of a
 * subfilter, y0 = u_xy / u_z, lambda = lambda_tau / u_z with u from
 * sub_point, and their covariance C (3x3) by Gauss' formula from the
 * subfilter's P and the covariance of the pose at tau (paper 3.1). Returns
 * 0 when the point is not in front of the world (anchor) camera. */
/* (4) in inverse depth for a camera (R, T) = exp(Om^), T and a point in it
 * given as yl = (y, lambda_c), X_c = [y; 1] / lambda_c: its world direction
 * and inverse depth, y0 = u_xy / u_z, lambda = lambda_c / u_z with
 * u = R^T ([y; 1] - lambda_c T), and B = d(y0, lambda)/d[y (2), lambda_c,
 * T (3), Omega (3)]. Returns 0 when the point is not in front of the world
 * (anchor) camera. */
static int world_of(const double R[9], const double T[3], const double Om[3], const double yl[3], const double *Qc,
                    double y0[2], double *lam, double B[3][9])
{
    const double l = yl[2];
    /* the camera-frame ray [y; 1] (Qc^T [y; 1] when yl is in a tangent frame Qc) */
    double Y[3];
    sfm_tangent_ray(Qc, yl, Y);
    double v[3] = { Y[0] - l * T[0], Y[1] - l * T[1], Y[2] - l * T[2] }, u[3];
    sfm_mat3_tvec(R, v, u);
    if (!(u[2] > 1e-6))
        return 0;
    const double iz = 1.0 / u[2];
    y0[0] = u[0] * iz;
    y0[1] = u[1] * iz;
    *lam = l * iz;
    /* du/d[y, lambda_c, T, Omega]; du/dOmega = R^T v^ J_l(Omega) */
    double J[3][9], Jl[9], vh[9], A[9], RtA[9];
    sfm_so3_jl(Om, Jl);
    sfm_so3_hat(v, vh);
    sfm_mat3_mul(vh, Jl, A);
    sfm_mat3_mul_tn(R, A, RtA);
    for (int i = 0; i < 3; i++) {
        if (Qc) {
            J[i][0] = R[i] * Qc[0] + R[3 + i] * Qc[1] + R[6 + i] * Qc[2];
            J[i][1] = R[i] * Qc[3] + R[3 + i] * Qc[4] + R[6 + i] * Qc[5];
        } else {
            J[i][0] = R[0 * 3 + i];
            J[i][1] = R[1 * 3 + i];
        }
        J[i][2] = -(R[0 * 3 + i] * T[0] + R[1 * 3 + i] * T[1] + R[2 * 3 + i] * T[2]);
        for (int j = 0; j < 3; j++) {
            J[i][3 + j] = -l * R[j * 3 + i];
            J[i][6 + j] = RtA[i * 3 + j];
        }
    }
    for (int c = 0; c < 9; c++) {
        B[0][c] = iz * J[0][c] - u[0] * iz * iz * J[2][c];
        B[1][c] = iz * J[1][c] - u[1] * iz * iz * J[2][c];
        B[2][c] = -l * iz * iz * J[2][c] + (c == 2 ? iz : 0.0);
    }
    return isfinite(*lam);
}

/* C = B Cs B^T (3x9 by 9x9), symmetrized. */
static void gauss3(const double B[3][9], const double Cs[9][9], double C[9])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double acc = 0.0;
            for (int a = 0; a < 9; a++) {
                if (B[i][a] == 0.0) continue;
                double r = 0.0;
                for (int b = 0; b < 9; b++) r += Cs[a][b] * B[j][b];
                acc += B[i][a] * r;
            }
            C[i * 3 + j] = acc;
        }
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++) C[i * 3 + j] = C[j * 3 + i] = 0.5 * (C[i * 3 + j] + C[j * 3 + i]);
}

/* The paper's (4): the world point from the subfilter's state at tau and the
 * pose at tau, C by Gauss' formula from the subfilter's P and the covariance
 * of the pose at tau (paper 3.1), uncorrelated with the current state. */
int ekf_sub_world(const sfm_ekf_t *e, const sfm_subfilter_t *s, double y0[2], double *lam, double C[9])
{
    (void)e;
    double Om[3], B[3][9], Cs[9][9];
    sfm_so3_log(s->R_tau, Om);
    if (!world_of(s->R_tau, s->T_tau, Om, s->s, s->wide_tau ? s->Q_tau : NULL, y0, lam, B))
        return 0;
    memset(Cs, 0, sizeof Cs);
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            Cs[a][b] = s->P[a * 3 + b];
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++)
            Cs[3 + a][3 + b] = s->Pm_tau[a * 6 + b];
    gauss3(B, Cs, C);
    return 1;
}

/* The same point through the current camera: the subfilter's state moved to
 * camera t by model (3), (y_t, lambda_t), then (4) with the current pose.
 * The mean is ekf_sub_world's (the subfilter was fitted with these poses); what
 * differs is the covariance: the point is now a function of the current
 * state's (T, Omega) and of (y_t, lambda_t), whose errors (the latest
 * measurements and the depth along the ray) the main filter has not seen.
 * So Cc = B_s C_t B_s^T is the point's covariance given the current pose
 * (what the next measurement's linearity depends on: a pose error moves
 * the point with the camera) and Bx = d(y0, lambda)/d(T, Omega) gives the
 * exact linear augmentation of the state, cross-covariance Bx P[0:6, :],
 * instead of a block uncorrelated with the pose that it came from.
 * A point SFM_WIDE_RAY_DEG or more off the current camera's axis is taken in
 * the tangent frame of its predicted ray (*wide = 1, that frame in Qn, when
 * the caller asks), (y_t, lambda_t) then being that frame's. */
/* The subfilter's point at the current camera, X_t (scaled by lambda_tau),
 * in the frame the main filter will measure it in: the tangent frame Qn of
 * its predicted ray when that is SFM_WIDE_RAY_DEG or more off the axis
 * (*wide = 1). 0 when it is not in front of that frame. */
static int sub_now_frame(const sfm_ekf_t *e, const sfm_subfilter_t *s, double Xt[3], double Qn[9], int *wide)
{
    double u[3];
    sub_point(e, s, s->s, Xt, u);
    const double nX = sfm_vec3_norm(Xt);
    *wide = Xt[2] < nX * cos(SFM_WIDE_RAY_DEG * 3.14159265358979323846 / 180.0);
    if (*wide) {
        const double bt[3] = { Xt[0] / nX, Xt[1] / nX, Xt[2] / nX };
        double Xw[3];
        sfm_tangent_frame(bt, Qn);
        sfm_mat3_vec(Qn, Xt, Xw);
        memcpy(Xt, Xw, sizeof Xw);
    }
    return Xt[2] > 1e-6;
}

int ekf_sub_world_now(const sfm_ekf_t *e, const sfm_subfilter_t *s, double y0[2], double *lam, double Cc[9],
                      double Bx[3][6], double Qn_out[9], int *wide_out)
{
    double Xt[3], Qn[9];
    int wide;
    const int front = sub_now_frame(e, s, Xt, Qn, &wide);
    if (wide_out) *wide_out = wide;
    if (Qn_out && wide) memcpy(Qn_out, Qn, sizeof Qn);
    if (!front)
        return 0;
    const double izt = 1.0 / Xt[2];
    double yl[3] = { Xt[0] * izt, Xt[1] * izt, s->s[2] * izt };
    /* d(y_t, lambda_t)/ds: dX_t/ds (sub_dX), then the projection and
     * lambda_t = lambda_tau / Z_t (in the tangent frame: dX'/ds = Qn dX/ds) */
    double R[9], dX[3][3], G[3][3];
    sub_dX(e, s, R, dX);
    if (wide) {
        double dq[3][3];
        for (int i = 0; i < 3; i++)
            for (int c = 0; c < 3; c++) dq[i][c] = Qn[i * 3] * dX[0][c] + Qn[i * 3 + 1] * dX[1][c] + Qn[i * 3 + 2] * dX[2][c];
        memcpy(dX, dq, sizeof dX);
    }
    for (int c = 0; c < 3; c++) {
        G[0][c] = izt * dX[0][c] - Xt[0] * izt * izt * dX[2][c];
        G[1][c] = izt * dX[1][c] - Xt[1] * izt * izt * dX[2][c];
        G[2][c] = -s->s[2] * izt * izt * dX[2][c] + (c == 2 ? izt : 0.0);
    }
    double Ct[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double acc = 0.0;
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) acc += G[i][a] * s->P[a * 3 + b] * G[j][b];
            Ct[i * 3 + j] = acc;
        }
    double B[3][9], Cs[9][9];
    sfm_so3_exp(e->x + 3, R);   /* the point enters through the estimate */
    if (!world_of(R, e->x, e->x + 3, yl, wide ? Qn : NULL, y0, lam, B))
        return 0;
    memset(Cs, 0, sizeof Cs);
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            Cs[a][b] = 0.5 * (Ct[a * 3 + b] + Ct[b * 3 + a]);
    gauss3(B, Cs, Cc);
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 6; c++) Bx[i][c] = B[i][3 + c];
    return 1;
}

/* sub_clone: (4) at camera tau, whose pose is the state copy at ix: the
 * world point g_tau^-1(X_tau(s)) with Cc = B_s P_s B_s^T (the subfilter's
 * own error, given camera tau) and Bx = d(y0, lambda)/d(T_tau, Omega_tau),
 * so the augmentation through the copy is exact to first order. Clin adds
 * camera tau's uncertainty given the current camera, Bx P_c|t Bx^T: the
 * point's spread as the next measurement sees it (for the insertion rule). */
static int sub_world_clone(const sfm_ekf_t *e, const sfm_subfilter_t *s, double y0[2], double *lam, double Cc[9],
                           double Bx[3][6], double Clin[9])
{
    const int ix = e->clone_ix[s->clone];
    double R[9], B[3][9], Cs[9][9];
    sfm_so3_exp(e->x + ix + 3, R);
    if (!world_of(R, e->x + ix, e->x + ix + 3, s->s, s->wide_tau ? s->Q_tau : NULL, y0, lam, B))
        return 0;
    memset(Cs, 0, sizeof Cs);
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) Cs[a][b] = s->P[a * 3 + b];
    gauss3(B, Cs, Cc);
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 6; c++) Bx[i][c] = B[i][3 + c];
    /* P_c|t = P_cc - P_ct P_tt^-1 P_tc */
    double L[36], X[36], Pct[36];
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++) { L[a * 6 + b] = PIX(e, a, b); Pct[a * 6 + b] = PIX(e, ix + a, b); }
    if (sfm_chol(L, 6, 6) != SFM_OK) return 0;
    for (int a = 0; a < 6; a++) {       /* X[:, a] = P_tt^-1 P_tc[:, a], P_tc = P_ct^T */
        double r[6];
        for (int b = 0; b < 6; b++) r[b] = Pct[a * 6 + b];
        sfm_chol_solve(L, 6, 6, r);
        for (int b = 0; b < 6; b++) X[b * 6 + a] = r[b];
    }
    double Pcg[36];
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++) {
            double v = PIX(e, ix + a, ix + b);
            for (int k = 0; k < 6; k++) v -= Pct[a * 6 + k] * X[k * 6 + b];
            Pcg[a * 6 + b] = v;
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double v = Cc[i * 3 + j];
            for (int a = 0; a < 6; a++)
                for (int b = 0; b < 6; b++) v += Bx[i][a] * 0.5 * (Pcg[a * 6 + b] + Pcg[b * 6 + a]) * Bx[j][b];
            Clin[i * 3 + j] = v;
        }
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++) Clin[i * 3 + j] = Clin[j * 3 + i] = 0.5 * (Clin[i * 3 + j] + Clin[j * 3 + i]);
    return 1;
}

/* The main filter's measurement of a point (y0, lambda) at the current
 * camera, h = kappa pi(R [y0; 1] + lambda T). */
static int main_h(const sfm_ekf_t *e, const double R[9], const double x[3], const double *Q, double h[2])
{
    double Y[3] = { x[0], x[1], 1.0 }, X[3];
    sfm_mat3_vec(R, Y, X);
    for (int i = 0; i < 3; i++) X[i] += x[2] * e->x[i];
    if (Q) {   /* in the tangent frame it will be measured in */
        double Xq[3];
        sfm_mat3_vec(Q, X, Xq);
        memcpy(X, Xq, sizeof X);
    }
    if (!(X[2] > 1e-6)) return 0;
    double kap = kappa_of(e);
    h[0] = kap * X[0] / X[2];
    h[1] = kap * X[1] / X[2];
    return 1;
}

/* The insertion rule: the largest second-order term of h along the
 * principal axes of C at +-2 sigma, (h(x + d) + h(x - d) - 2 h(x)) / 2,
 * in measurement standard deviations. The linearization (11) is the
 * filter's one approximation; below 1 its error is below the noise. */
static double nonlinearity(const sfm_ekf_t *e, const double y0[2], double lam, const double C[9], double rv,
                           const double *Q)
{
    double A[9], w[3], V[9], R[9], x0[3] = { y0[0], y0[1], lam }, h0[2];
    memcpy(A, C, sizeof A);
    if (sfm_sym_eig(A, 3, 3, w, V) != SFM_OK) return INFINITY;
    sfm_so3_exp(e->x + 3, R);
    if (!main_h(e, R, x0, Q, h0)) return INFINITY;
    double worst = 0.0;
    for (int j = 0; j < 3; j++) {
        double sd = w[j] > 0.0 ? 2.0 * sqrt(w[j]) : 0.0, xp[3], xm[3], hp[2], hm[2];
        for (int i = 0; i < 3; i++) { xp[i] = x0[i] + sd * V[i * 3 + j]; xm[i] = x0[i] - sd * V[i * 3 + j]; }
        if (!main_h(e, R, xp, Q, hp) || !main_h(e, R, xm, Q, hm)) return INFINITY;
        double d0 = 0.5 * (hp[0] + hm[0]) - h0[0], d1 = 0.5 * (hp[1] + hm[1]) - h0[1];
        double d = sqrt((d0 * d0 + d1 * d1) / rv);
        if (d > worst) worst = d;
    }
    return worst;
}

static int sub_insert(sfm_ekf_t *e, const sfm_subfilter_t *s, const double y0[2], double lam, const double C[9])
{
    double yv[3] = { C[0], C[1], C[4] };
    int sub = e->p.subminimal;
    int k = ekf_add_feature(e, s->id, y0, yv, lam, C[8], sub, 0, 0u);
    if (k < 0)
        return 0;
    /* y0-lambda cross covariance of the new block */
    const sfm_feature_t *f = &e->f[k];
    if (f->iy >= 0) {
        PIX(e, f->iy, f->il) = PIX(e, f->il, f->iy) = C[2];
        PIX(e, f->iy + 1, f->il) = PIX(e, f->il, f->iy + 1) = C[5];
        /* keep the 3x3 block positive definite despite rounding */
        double B[9], Lc[9];
        memcpy(B, C, sizeof B);
        memcpy(Lc, B, sizeof Lc);
        if (sfm_chol(Lc, 3, 3) != SFM_OK) {
            PIX(e, f->iy, f->il) = PIX(e, f->il, f->iy) = 0.0;
            PIX(e, f->iy + 1, f->il) = PIX(e, f->il, f->iy + 1) = 0.0;
        }
    }
    e->st.inserted++;
    return 1;
}

/* Insertion through the current camera (ekf_sub_world_now): the exact linear
 * augmentation [x; f] = [x; g(T, Omega, y_t, lambda_t)] with (y_t, lambda_t)
 * independent of x, so P stays positive semi-definite by construction:
 * P_ff = Cc + Bx P_mm Bx^T, P_fx = Bx P_m. (the pose rows, from state
 * index base: 0 for the current camera, a clone's for camera tau). */
static int sub_insert_now(sfm_ekf_t *e, const sfm_subfilter_t *s, const double y0[2], double lam, const double Cc[9],
                          const double Bx[3][6], int base)
{
    const int n0 = e->n;
    double Pfx[3][SFM_STATE_MAX];
    for (int a = 0; a < 3; a++)
        for (int j = 0; j < n0; j++) {
            double acc = 0.0;
            for (int b = 0; b < 6; b++) acc += Bx[a][b] * PIX(e, base + b, j);
            Pfx[a][j] = acc;
        }
    double Pff[9];
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++) {
            double acc = Cc[a * 3 + c];
            for (int b = 0; b < 6; b++) acc += Pfx[a][base + b] * Bx[c][b];
            Pff[a * 3 + c] = acc;
        }
    for (int a = 0; a < 3; a++)
        for (int c = a + 1; c < 3; c++) Pff[a * 3 + c] = Pff[c * 3 + a] = 0.5 * (Pff[a * 3 + c] + Pff[c * 3 + a]);
    double yv[3] = { Pff[0], Pff[1], Pff[4] };
    int k = ekf_add_feature(e, s->id, y0, yv, lam, Pff[8], 0, 0, 0u);
    if (k < 0)
        return 0;
    const sfm_feature_t *f = &e->f[k];
    const int idx[3] = { f->iy, f->iy + 1, f->il };
    for (int a = 0; a < 3; a++) {
        for (int c = 0; c < 3; c++) PIX(e, idx[a], idx[c]) = Pff[a * 3 + c];
        for (int j = 0; j < n0; j++) PIX(e, idx[a], j) = PIX(e, j, idx[a]) = Pfx[a][j];
    }
    e->st.inserted++;
    return 1;
}

static int sub_find(const sfm_ekf_t *e, uint32_t id)
{
    for (int i = 0; i < e->p.max_subfilters; i++)
        if (e->sub[i].state && e->sub[i].id == id)
            return i;
    return -1;
}

/* Former reference seen again under its id (3.2): switch back. */
static int try_switch_back(sfm_ekf_t *e, const sfm_meas_t *mm)
{
    const sfm_stored_t *st = NULL;
    for (int i = 0; i < SFM_MAX_STORE; i++)
        if (e->store[i].valid && e->store[i].roles && !e->store[i].gated && e->store[i].id == mm->id) {
            st = &e->store[i];
            break;
        }
    if (!st || e->nf >= e->p.max_features)
        return 0;
    /* Its roles are held by stand-ins now: release them. */
    unsigned roles = st->roles;
    for (int j = 0; j < e->nf; j++)
        if (e->f[j].roles & roles)
            ekf_release_reference(e, j, e->f[j].roles & roles);
    /* It comes back holding its old roles: its direction fixed, and its depth
     * fixed only if it held the scale. Under the first camera's gauge
     * (ekf_depth_free) only what was fixed when it was lost is fixed again:
     * the start's reference depth (lambda_var 0); a stand-in comes back with
     * the variances it had (their correlations lost: the entry's estimate
     * is older than the state's). */
    double yv[3] = { 0, 0, 0 };
    int fix_y = 1, fix_lam = (roles & SFM_ROLE_DEPTH) != 0;
    if (ekf_depth_free(e)) {
        fix_lam = fix_lam && st->lambda_var == 0.0;
        if (!(roles & SFM_ROLE_DIR) && st->y0_var[0] > 0.0 && st->y0_var[2] > 0.0) {
            fix_y = 0;
            memcpy(yv, st->y0_var, sizeof yv);
        }
    }
    double lv = st->lambda_var > 0.0 ? st->lambda_var : e->p.p0_rho * st->lambda * st->lambda;
    int k = ekf_add_feature(e, st->id, st->y0, yv, st->lambda, lv, fix_y, fix_lam, roles);
    if (k < 0)
        return 0;
    e->f[k].meas = -1;
    e->st.switch_backs++;
    /* The entry served; a later loss stores it again. */
    for (int i = 0; i < SFM_MAX_STORE; i++)
        if (e->store[i].valid && e->store[i].id == mm->id)
            e->store[i].valid = 0;
    return 1;
}

void ekf_subfilters_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int allow_new)
{
    /* Running subfilters: update, insert, or drop. */
    for (int i = 0; i < e->p.max_subfilters; i++) {
        sfm_subfilter_t *s = &e->sub[i];
        if (!s->state) continue;
        s->meas = -1;
        for (int j = 0; j < nm; j++)
            if (!e->meas_used[j] && m[j].id == s->id) { s->meas = j; break; }
        if (s->meas < 0) { sub_end(e, s); continue; }     /* lost in probation */
        e->meas_used[s->meas] = 1;
        s->frames++;
        const sfm_meas_t *mm = &m[s->meas];
        double rv = mm->var > 0.0 ? mm->var : e->p.meas_var;
        if (s->clone >= 0) clone_tau(e, s);
        /* The subfilter takes one frame's variance, not noise_adapt's
         * (1 + rho) / (1 - rho): its depth comes from the track's motion,
         * which a track's constant offset (the renders' tracker error,
         * lag-1 0.7-0.98) leaves alone. With that factor (39 on the renders)
         * the AR(1) arc went 4.1 -> 3.5 NEES, 26.2 -> 24.0 mm, but make
         * eval's orbit-inward render 0.50 -> 0.71 % ATE and its figure
         * eight 0.07 -> 0.16 % (2026-12-24). */
        if (!sub_update(e, s, mm, rv)) { sub_end(e, s); continue; }
        if (s->updates >= e->p.sub_min_frames && e->nf < e->p.max_features) {
            double y0[2], lam, C[9], Bx[3][6];
            if (s->clone >= 0) {
                double Qn[9], Xn[3], Clin[9];
                int wide = 0;
                if (sub_now_frame(e, s, Xn, Qn, &wide) && sub_world_clone(e, s, y0, &lam, C, Bx, Clin) &&
                    nonlinearity(e, y0, lam, Clin, rv, wide ? Qn : NULL) <= e->p.sub_linearity) {
                    sub_insert_now(e, s, y0, lam, C, Bx, e->clone_ix[s->clone]);
                    sub_end(e, s);
                    continue;
                }
            } else if (e->p.sub_insert_now && !e->p.subminimal) {
                double Qn[9];
                int wide = 0;
                if (ekf_sub_world_now(e, s, y0, &lam, C, Bx, Qn, &wide) &&
                    nonlinearity(e, y0, lam, C, rv, wide ? Qn : NULL) <= e->p.sub_linearity) {
                    sub_insert_now(e, s, y0, lam, C, Bx, 0);
                    sub_end(e, s);
                    continue;
                }
            } else if (!mm->wide && ekf_sub_world(e, s, y0, &lam, C) && nonlinearity(e, y0, lam, C, rv, NULL) <= e->p.sub_linearity) {
                sub_insert(e, s, y0, lam, C);
                sub_end(e, s);
                continue;
            }
        }
        if (s->frames > e->p.sub_max_frames)
            sub_end(e, s);
    }
    /* New ids: a former reference is switched back, others get a subfilter. */
    double lam0 = 0.0;
    for (int j = 0; j < nm; j++) {
        if (e->meas_used[j]) continue;
        if (sfm_ekf_find(e, m[j].id) >= 0 || sub_find(e, m[j].id) >= 0) continue;
        if (try_switch_back(e, &m[j])) { e->meas_used[j] = 1; continue; }
        if (!allow_new) continue;
        if (lam0 == 0.0) lam0 = 1.0 / ekf_median_depth(e);
        for (int i = 0; i < e->p.max_subfilters; i++)
            if (!e->sub[i].state) {
                if (sub_start(e, &e->sub[i], &m[j], lam0)) e->meas_used[j] = 1;
                break;
            }
    }
}
