/* start.c - starting the filter (paper 3.3, "Initialization", redesigned)
 * and starting it again after a divergence.
 *
 * The paper's initial condition (7) is the first frame with rho = 1 and
 * V = omega = 0. Here the filter waits for parallax instead: the first frame
 * with enough measurements becomes the anchor a; at every later frame k the
 * tracks seen in both give a rotation-only fit and its residual parallax,
 * and once that parallax can give the median point an inverse depth to
 * init_rel_sigma, twoview.c solves the two-view problem (its own RANSAC and
 * bundle adjustment) and the filter starts at k with that solution and its
 * joint covariance as xi(k|k), P(k|k): the world is camera a, the state is
 * the camera at k (T, Omega), the velocities from the resection of k-1, and
 * every inlier's (y0, lambda). A camera moving at frame 0 therefore starts
 * with its velocity, and the relief of the structure is settled by two-view
 * geometry rather than by a prior and a 30-frame transient. When no such
 * frame comes within init_max_frames (pure rotation, a hovering camera),
 * the filter starts with the rotation-only fit and the paper's prior on the
 * depths, which inverse depth makes harmless: rotation stays observable and
 * depths converge once there is parallax.
 *
 * Across a divergence (ekf.c's health checks) the output must not jump
 * without the consumer knowing, and the scale must not restart blindly:
 * every healthy frame leaves its measurements, its pose and the depths of
 * its features (output units) here; after a reset the last healthy frame
 * becomes the anchor, its pose the new world's place in the output frame,
 * and the new filter's scale is fixed so that the features both filters know
 * keep their depths (median ratio; the median scene depth when none
 * survives). The pose is held, with quality 0, until the new start, which
 * counts in st.starts (the reset counter sent to the autopilot).
 *
 * Every step is bounded: matching is O(N M) over one frame's measurements,
 * the two-view solve has fixed iteration counts; nothing is replayed. */
#include <math.h>
#include <string.h>

#include "ekf_internal.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"

#define LD SFM_STATE_MAX
#define PIX(e, i, j) ((e)->P[(long)(i) * LD + (j)])

static double mvar(const sfm_ekf_t *e, const sfm_meas_t *m)
{
    return m->var > 0.0 ? m->var : e->p.meas_var;
}

/* The camera of frame `frame` in the output frame, extrapolated from the
 * last healthy frame with its velocity (identity before any). */
static void predicted_pose(const sfm_ekf_t *e, int frame, double R[9], double p[3])
{
    const sfm_ekf_start_t *S = &e->start;
    if (!(e->st.starts > 0)) {
        memset(R, 0, 9 * sizeof(double));
        R[0] = R[4] = R[8] = 1.0;
        memset(p, 0, 3 * sizeof(double));
        return;
    }
    double dt = (double)(frame - S->last_good_frame), w[3], Rw[9];
    for (int i = 0; i < 3; i++) w[i] = S->w_out[i] * dt;
    sfm_so3_exp(w, Rw);
    sfm_mat3_mul(Rw, S->last_good_R, R);
    for (int i = 0; i < 3; i++) p[i] = S->last_good_p[i] + S->v_out[i] * dt;
}

static int find_id(const sfm_meas_t *m, int n, uint32_t id)
{
    for (int i = 0; i < n; i++)
        if (m[i].id == id) return i;
    return -1;
}

static void set_anchor(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int frame, const double R[9], const double p[3])
{
    sfm_ekf_start_t *S = &e->start;
    S->cmp_phase = 0;
    S->have_anchor = nm >= e->p.min_init_features && nm >= 8;
    if (!S->have_anchor) return;
    memcpy(S->anchor, m, (size_t)nm * sizeof *m);
    S->n_anchor = nm;
    S->anchor_frame = frame;
    memcpy(S->R_oa, R, sizeof S->R_oa);
    memcpy(S->p_oa, p, sizeof S->p_oa);
    S->n_kf = 0;
    S->kf_step = 1;
}

/* Keep frame `frame` among the keyframes when it falls on the spacing;
 * a full set keeps every other one and doubles the spacing. */
static void keep_keyframe(sfm_ekf_t *e, const sfm_meas_t *m, int nm, int frame)
{
    sfm_ekf_start_t *S = &e->start;
    int d = frame - S->anchor_frame;
    if (d <= 0 || d % S->kf_step != 0) return;
    if (S->n_kf == SFM_START_KEYFRAMES) {
        for (int i = 0; i < SFM_START_KEYFRAMES / 2; i++) {
            memcpy(S->kf[i], S->kf[2 * i + 1], (size_t)S->kf_n[2 * i + 1] * sizeof(sfm_meas_t));
            S->kf_n[i] = S->kf_n[2 * i + 1];
            S->kf_frame[i] = S->kf_frame[2 * i + 1];
        }
        S->n_kf = SFM_START_KEYFRAMES / 2;
        S->kf_step *= 2;
        if (d % S->kf_step != 0) return;
    }
    memcpy(S->kf[S->n_kf], m, (size_t)nm * sizeof *m);
    S->kf_n[S->n_kf] = nm;
    S->kf_frame[S->n_kf] = frame;
    S->n_kf++;
}

/* The keyframes as views of the pairs (the frame being solved excluded). */
static int build_views(sfm_ekf_t *e, int np)
{
    sfm_ekf_start_t *S = &e->start;
    const double kap = e->p.kappa_init;
    int nv = 0;
    for (int v = 0; v < S->n_kf; v++) {
        sfm_tv_view_t *w = &S->views[nv];
        int seen = 0;
        for (int i = 0; i < np; i++) {
            int j = find_id(S->kf[v], S->kf_n[v], S->anchor[S->pair_meas[i]].id);
            w->seen[i] = j >= 0;
            if (j >= 0) { w->z[i][0] = S->kf[v][j].x / kap; w->z[i][1] = S->kf[v][j].y / kap; seen++; }
        }
        if (seen >= 8) nv++;
    }
    return nv;
}

/* Covariance of two start points: the window bundle adjustment's when
 * it ran this frame, else the two-view solve's. */
static void start_cov_pp(const sfm_ekf_start_t *S, int i, int j, double C[9])
{
    if (S->mv_active) sfm_startba_cov_pp(&S->mv, i, j, C);
    else sfm_twoview_cov_pp(&S->tv, i, j, C);
}

/* A window solution's camera k and points into the two-view solution's
 * place (tv): pair i an inlier where act[i] and its inverse depth is
 * positive. */
static void tv_take(sfm_twoview_t *tv, const sfm_startba_sol_t *s, const int *act, int np)
{
    memcpy(tv->T, s->T[0], sizeof tv->T);
    memcpy(tv->Omega, s->Om[0], sizeof tv->Omega);
    tv->n_inliers = 0;
    for (int i = 0; i < np; i++) {
        tv->inlier[i] = act[i] && s->lam[i] > 0.0;
        if (!tv->inlier[i]) continue;
        tv->n_inliers++;
        tv->y0[i][0] = s->y0[i][0];
        tv->y0[i][1] = s->y0[i][1];
        tv->lambda[i] = s->lam[i];
    }
}

/* The window bundle adjustment (startba.c) of the two-view solution: the
 * anchor's inlier points and the poses of frame k, of frame k-1 (the
 * velocities) and of up to SFM_STARTBA_CAMS - 2 keyframes spread over the
 * window, so the start holds the window's frames, not two. Its result
 * replaces the two-view one in S->tv (pose of k and its covariance, each
 * point's regression on it, the previous frame's pose) and S->mv_active
 * says so; the points' covariance is S->mv's. At most init_window_systems
 * systems. */
static void start_window(sfm_ekf_t *e, int np, int frame, int tv_frame)
{
    sfm_ekf_start_t *S = &e->start;
    sfm_twoview_t *tv = &S->tv;
    S->mv_active = 0;
    if (e->p.init_window_systems <= 0 || np > SFM_MAX_FEATURES || !tv->ok) return;
    const int a0 = S->anchor_frame;
    /* the views: frame k-1 (unless it is the anchor, whose pose is the
     * world), then at most SFM_STARTBA_CAMS - 2 keyframes other than k-1,
     * spread evenly over the window (the relief is in the spread) */
    int nv = 0, prev_view = -1;
    const int use_prev = S->prev_frame == frame - 1 && a0 != frame - 1;
    int kfl[SFM_START_KEYFRAMES], nk = 0, pick[SFM_START_KEYFRAMES], npick = 0;
    for (int q = 0; q < S->n_kf; q++)
        if (S->kf_frame[q] != frame - 1 && S->kf_frame[q] < frame) kfl[nk++] = q;
    const int kmax = SFM_STARTBA_CAMS - 2;
    for (int q = 0; q < nk && q < kmax; q++)   /* nk > kmax: indices 0 .. nk-1 in kmax even steps, distinct */
        pick[npick++] = kfl[nk <= kmax ? q : (int)(((long)q * (nk - 1)) / (kmax - 1))];
    for (int src = use_prev ? -1 : 0; src < npick && nv < SFM_STARTBA_CAMS - 1; src++) {
        const int kq = src < 0 ? 0 : pick[src];
        const sfm_meas_t *m = src < 0 ? S->prev : S->kf[kq];
        const int nm = src < 0 ? S->n_prev : S->kf_n[kq];
        const int f = src < 0 ? frame - 1 : S->kf_frame[kq];
        sfm_tv_view_t *w = &S->mv_views[nv];
        int seen = 0;
        for (int i = 0; i < np; i++) {
            int j = find_id(m, nm, S->anchor[S->pair_meas[i]].id);
            w->seen[i] = (unsigned char)(j >= 0 && tv->inlier[i]);
            if (j >= 0) { w->z[i][0] = m[j].x / e->p.kappa_init; w->z[i][1] = m[j].y / e->p.kappa_init; seen += tv->inlier[i] != 0; }
        }
        if (seen < 8) continue;
        if (src < 0) prev_view = nv;
        S->mv_view_frame[nv++] = f;
    }
    /* The starting point: the two-view solution, a view's pose the
     * two-view motion interpolated; every camera is then resected on those
     * points. Not the last frame's adjustment (a warm start): early in the
     * window, with little parallax, it can sit in the mirrored relief and a
     * warm start keeps it there (the paper's sideways scene: 0.39 rad off at
     * frame 59, residuals 1.6 sigmas; warm only from adjustments whose depths
     * were known to init_rel_sigma, one forward trial in 10 still ended 17.7
     * mm off with a position NEES of 4643). The two-view solve has its own
     * RANSAC and relief check each frame; from it, 5-7 systems. */
    sfm_startba_sol_t *in = &S->mv_init;
    const int ref = tv->ref;
    int act[SFM_MAX_FEATURES];
    for (int i = 0; i < np; i++) {
        act[i] = tv->inlier[i] && tv->lambda[i] > 0.0;
        in->y0[i][0] = tv->y0[i][0]; in->y0[i][1] = tv->y0[i][1]; in->lam[i] = tv->lambda[i];
    }
    if (!act[ref]) return;
    /* tv is the solution of frame tv_frame (this one or the last): every
     * camera's starting pose on the anchor-to-tv_frame motion, scaled by
     * its time (each is resected next) */
    for (int v = -1; v < nv; v++) {
        const double u = (double)((v < 0 ? frame : S->mv_view_frame[v]) - a0) / (double)(tv_frame - a0);
        for (int q = 0; q < 3; q++) { in->T[v + 1][q] = u * tv->T[q]; in->Om[v + 1][q] = u * tv->Omega[q]; }
    }
    sfm_tv_params_t tp;
    sfm_twoview_default_params(&tp);
    tp.lambda_prior = tv->lambda_prior_used;
    tp.lambda_prior_rel = tv->lambda_prior_rel_used;
    sfm_startba_t *b = &S->mv;
    if (sfm_startba_solve(b, S->pairs, np, act, ref, S->mv_views, nv, in, &tp, e->p.init_window_systems) != SFM_OK)
        return;
    /* the problem, for start_compare next frame */
    memcpy(S->cmp_pairs, S->pairs, (size_t)np * sizeof S->pairs[0]);
    memcpy(S->cmp_act, act, (size_t)np * sizeof act[0]);
    S->cmp_np = np;
    S->cmp_nv = nv;
    S->cmp_ref = ref;
    S->cmp_tp = tp;
    /* a solution that does not explain the window is not used. One that
     * has not converged within the bound still is (it is nearer the
     * window's optimum than the two-view solution it started from: on the
     * paper's forward scene, falling back to the two-view solution took the
     * position NEES from 8.5 to 249), but no start is taken on it before
     * the window is over (ekf_start_step) */
    if (!(b->rms_sigma < 2.0)) return;
    double C0[36], L0[36];
    if (!sfm_startba_cam_cov(b, 0, C0)) return;
    memcpy(L0, C0, sizeof L0);
    if (sfm_chol(L0, 6, 6) != SFM_OK) return;   /* the regressions below need it */
    tv_take(tv, &b->s, act, np);
    memcpy(tv->Sinv, C0, sizeof tv->Sinv);
    for (int i = 0; i < np; i++)
        if (tv->inlier[i]) sfm_startba_regression(b, 0, i, tv->B[i]);
    tv->lambda_rel_sigma_q75 = b->lambda_rel_sigma_q75;
    if (prev_view >= 0) {
        memcpy(tv->Tp, b->s.T[prev_view + 1], sizeof tv->Tp);
        memcpy(tv->Omegap, b->s.Om[prev_view + 1], sizeof tv->Omegap);
        sfm_startba_cam_cov(b, prev_view + 1, tv->Cp_prev);
        tv->has_prev = 1;
    } else if (use_prev) {
        /* k-1 had too few of these points to be a view: the two-view
         * resection of it is on another structure, not this one's */
        tv->has_prev = 0;
    }
    S->mv_active = 1;
}

/* The second job of an unsettled late start: the window problem that
 * start_window adjusted last frame (S->cmp_*, its views still in
 * S->mv_views, its result in S->mv and tv) adjusted again from the paper's
 * own initial condition (7): every point at the reference's depth, every
 * camera where the anchor was, turned as the solution has it. Two minima of
 * one cost: the lower is the solution (into tv, for the next frame's
 * adjustment, which starts), and their difference the relief's evidence
 * over the window, where the solve's was over fixed structures. On
 * yaw360t (a wall approached while turning) the solve's basin was 11.7
 * squared sigmas above the one (7) reaches on seed 6: 0.018 rad off in
 * pitch against 0.010. Its own frame: both adjustments in one were 18.9 M
 * instructions on sideways against the stage's 16 M (tools/frame_insn.py). */
static void start_compare(sfm_ekf_t *e)
{
    sfm_ekf_start_t *S = &e->start;
    sfm_twoview_t *tv = &S->tv;
    const int np = S->cmp_np, nv = S->cmp_nv, ref = S->cmp_ref;
    const sfm_startba_sol_t *in = &S->mv_init;
    sfm_startba_sol_t *ia = &S->mv_init_alt;
    memcpy(ia, in, sizeof *ia);
    for (int i = 0; i < np; i++) {
        ia->y0[i][0] = S->cmp_pairs[i].za[0];
        ia->y0[i][1] = S->cmp_pairs[i].za[1];
        ia->lam[i] = in->lam[ref];
    }
    for (int v = 0; v <= nv; v++)
        for (int q = 0; q < 3; q++) ia->T[v][q] = 0.0;
    sfm_startba_t *ba = &S->mv_alt, *b = &S->mv;
    if (sfm_startba_solve(ba, S->cmp_pairs, np, S->cmp_act, ref, S->mv_views, nv, ia, &S->cmp_tp,
                          e->p.init_window_systems) != SFM_OK || !(ba->rms_sigma < 2.0))
        return;
    const double ev = ba->cost - b->cost;
    e->st.start_compares++;
    if (sfm_so3_apart(ba->s.Om[0], b->s.Om[0]) > 1e-3) S->evidence = fabs(ev);
    if (!(ev < 0.0)) return;
    e->st.start_compare_wins++;
    tv_take(tv, &ba->s, S->cmp_act, np);
}

/* The last frame's solution (S->tv, on the pairs of S->ba_pair_meas)
 * onto this frame's pairs: a track lost since is dropped, one not in that
 * solve is not an inlier. Pairs are in anchor order in both, so one merge.
 * 0 when the solution's scale reference was lost. */
static int remap_solution(sfm_ekf_start_t *S, int np)
{
    sfm_twoview_t *tv = &S->tv;
    if (tv->ref < 0 || tv->ref >= S->ba_np) return 0;
    const int ref_a = S->ba_pair_meas[tv->ref];
    double y0[SFM_MAX_FRAME_MEAS][2], lam[SFM_MAX_FRAME_MEAS];
    int inl[SFM_MAX_FRAME_MEAS], ref = -1, j = 0;
    for (int i = 0; i < np; i++) {
        const int a = S->pair_meas[i];
        while (j < S->ba_np && S->ba_pair_meas[j] < a) j++;
        const int hit = j < S->ba_np && S->ba_pair_meas[j] == a;
        inl[i] = hit && tv->inlier[j];
        lam[i] = hit ? tv->lambda[j] : 0.0;
        y0[i][0] = hit ? tv->y0[j][0] : 0.0;
        y0[i][1] = hit ? tv->y0[j][1] : 0.0;
        if (a == ref_a) ref = i;
    }
    if (ref < 0 || !inl[ref]) return 0;
    tv->n = np;
    tv->ref = ref;
    tv->n_inliers = 0;
    for (int i = 0; i < np; i++) {
        tv->inlier[i] = inl[i];
        tv->lambda[i] = lam[i];
        tv->y0[i][0] = y0[i][0];
        tv->y0[i][1] = y0[i][1];
        tv->n_inliers += inl[i] != 0;
    }
    return 1;
}

/* This solve's solution, by anchor measurement: the next solve's warm
 * start (sfm_tv_params_t.warm). */
static void save_warm(sfm_ekf_start_t *S, int np)
{
    const sfm_twoview_t *tv = &S->tv;
    for (int a = 0; a < S->n_anchor; a++) S->warm_have[a] = 0;
    for (int i = 0; i < np; i++) {
        const int a = S->pair_meas[i];
        S->warm_have[a] = (unsigned char)(tv->inlier[i] != 0);
        S->warm_y0[a][0] = tv->y0[i][0];
        S->warm_y0[a][1] = tv->y0[i][1];
        S->warm_lam[a] = tv->lambda[i];
    }
    memcpy(S->warm_T, tv->T, sizeof S->warm_T);
    memcpy(S->warm_Om, tv->Omega, sizeof S->warm_Om);
    S->warm_valid = 1;
    S->warm_anchor_frame = S->anchor_frame;
}

static double tri_area(const double a[2], const double b[2], const double c[2])
{
    return fabs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
}

/* Motion block, focal state and output-frame copy of a new filter. */
static void start_motion(sfm_ekf_t *e, const double T[3], const double Om[3], const double V[3],
                         const double w[3], const double PTO[36], const double pV[3], const double pw[3])
{
    const sfm_ekf_params_t *p = &e->p;
    ekf_clear_filter(e);
    if (p->estimate_focal) {
        e->i_kappa = SFM_MOTION_DIM;
        e->x[e->i_kappa] = p->kappa_init;
        PIX(e, e->i_kappa, e->i_kappa) = p->p0_kappa;
        e->q[e->i_kappa] = p->q_kappa;
        e->n = SFM_MOTION_DIM + 1;
    }
    for (int i = 0; i < 3; i++) {
        e->x[i] = T[i];
        e->x[3 + i] = Om[i];
        e->x[6 + i] = V[i];
        e->x[9 + i] = w[i];
        PIX(e, 6 + i, 6 + i) = pV[i];
        PIX(e, 9 + i, 9 + i) = pw[i];
        e->q[i] = p->q_T;
        e->q[3 + i] = p->q_Omega;
        e->q[6 + i] = p->q_V;
        e->q[9 + i] = p->q_omega;
    }
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++)
            PIX(e, a, b) = PTO[a * 6 + b];
    /* output-frame copy of the anchor camera: the world itself, exactly */
    e->i_clone = e->n;
    e->n += 6;
}

/* The first three features hold the gauge's references: the scale (the
 * given one) and two more spanning the widest triangle with it
 * (Proposition 4 wants three non-collinear directions). */
static int order_features(const sfm_ekf_t *e, const int *cand, int nc, int ref, int *order)
{
    const sfm_ekf_start_t *S = &e->start;
    int no = 0, r2 = -1, r3 = -1;
    double best = -1.0;
    const double *z0 = S->pairs[ref].za;
    for (int c = 0; c < nc; c++) {
        const double *z = S->pairs[cand[c]].za;
        double d = (z[0] - z0[0]) * (z[0] - z0[0]) + (z[1] - z0[1]) * (z[1] - z0[1]);
        if (cand[c] != ref && d > best) { best = d; r2 = cand[c]; }
    }
    best = -1.0;
    for (int c = 0; c < nc; c++) {
        if (cand[c] == ref || cand[c] == r2 || r2 < 0) continue;
        double a = tri_area(z0, S->pairs[r2].za, S->pairs[cand[c]].za);
        if (a > best) { best = a; r3 = cand[c]; }
    }
    if (r2 < 0 || r3 < 0 || best < 1e-6) return 0;
    order[no++] = ref; order[no++] = r2; order[no++] = r3;
    for (int c = 0; c < nc && no < e->p.max_features; c++)
        if (cand[c] != ref && cand[c] != r2 && cand[c] != r3) order[no++] = cand[c];
    return no;
}

/* Features of a new filter from pairs `order` (y0 and lambda per pair, with
 * variances); the first is the depth reference. Returns the count added. */
static int start_features(sfm_ekf_t *e, const int *order, int no, const double (*y0)[2],
                          const double *lam, const double *y0v, const double *lamv)
{
    const sfm_ekf_params_t *p = &e->p;
    sfm_ekf_start_t *S = &e->start;
    const int lit = p->fix_ref_directions == SFM_GAUGE_FIRST_MEASUREMENT;
    for (int t = 0; t < no; t++) {
        int i = order[t];
        const sfm_meas_t *mm = &e->start.anchor[S->pair_meas[i]];
        double yv[3] = { y0v[i], 0.0, y0v[i] };
        unsigned roles = !lit ? (t == 0 ? SFM_ROLE_DEPTH : 0u)
                         : t == 0 ? (SFM_ROLE_DIR | SFM_ROLE_DEPTH) : t < 3 ? SFM_ROLE_DIR : 0u;
        int fix_y0 = (lit && t < 3) || p->subminimal;
        int k = ekf_add_feature(e, mm->id, y0[i], yv, lam[i], lamv[i], fix_y0, t == 0, roles);
        if (k < 0) return t;
        if (fix_y0 && p->estimate_focal) {
            e->f[k].y0_img = 1;
            e->f[k].y0[0] = mm->x;
            e->f[k].y0[1] = mm->y;
        }
        if (t < 3) e->orig_ref[t] = mm->id;
    }
    return no;
}

/* With the focal length in the state (2.2): y0 = z0 / kappa, so the initial
 * y0 share kappa's uncertainty, correlated with it and with each other
 * (first-order, Gauss' formula); without this the first frame would pin
 * kappa. A rank-one term added to the start's covariance once it is
 * complete (the two-view start writes its joint feature blocks after
 * start_features: added before, the term was overwritten and its cross
 * terms with kappa left P indefinite, and every two-view start with the
 * focal state reset on its first update). So the focal state now starts
 * like the rest, from the two-view geometry at the nominal focal, kappa's
 * prior then correcting it; it had been sent to the paper's start (7)
 * instead, which drove the focal away: `sfm-sim --motion general --frames
 * 800 --points 40 --trials 10 --estimate-focal --focal-error 0.2`, 36.3 ->
 * 2.2 % off at the end (fixating 73.7 -> 3.4 %; from the true focal 24.5
 * -> 0.33 %, structure 40.5 -> 0.87 mm, position NEES 8395 -> 2.0). */
static void start_focal_coupling(sfm_ekf_t *e)
{
    const sfm_ekf_params_t *p = &e->p;
    if (!p->estimate_focal || e->i_kappa < 0) return;
    int ik = e->i_kappa, idx[SFM_STATE_MAX], ni = 0;
    double g[SFM_STATE_MAX];
    for (int k = 0; k < e->nf; k++)
        if (e->f[k].iy >= 0)
            for (int c = 0; c < 2; c++) {
                idx[ni] = e->f[k].iy + c;
                g[ni] = -e->x[e->f[k].iy + c] / p->kappa_init;
                ni++;
            }
    for (int a = 0; a < ni; a++) {
        PIX(e, idx[a], ik) = PIX(e, ik, idx[a]) = g[a] * p->p0_kappa;
        for (int b = 0; b < ni; b++)
            PIX(e, idx[a], idx[b]) += g[a] * g[b] * p->p0_kappa;
    }
}

/* The spread of log x over n values (1.4826 MAD: robust, as the medians
 * it goes with), x sorted and positive. */
static double log_spread(const double *x, int n)
{
    if (n < 2) return INFINITY;
    double med = log(x[n / 2]), d[SFM_MAX_FEATURES];
    int m = n < SFM_MAX_FEATURES ? n : SFM_MAX_FEATURES;
    for (int i = 0; i < m; i++) d[i] = fabs(log(x[i]) - med);
    sfm_sort(d, m);
    return 1.4826 * d[m / 2];
}

/* Output units per unit of the new filter: the features both filters know
 * keep their depth in the anchor camera; else the median scene depth. *w:
 * its relative variance (the median's, (pi / 2) sigma^2 / n, sigma the
 * ratios' log spread; two medians of different points: both spreads),
 * which the covariance sent carries from then on. */
static double carried_scale(const sfm_ekf_t *e, const int *order, int no, const double *lam, int rotation_only,
                            double *w)
{
    const sfm_ekf_start_t *S = &e->start;
    *w = 0.0;
    if (!(e->st.starts > 0) || !S->have_snap) return 1.0;
    double r[SFM_MAX_FEATURES], dn[SFM_MAX_FEATURES];
    int nr = 0, nd = 0;
    for (int t = 0; t < no; t++) {
        double l = lam[order[t]];
        if (!(l > 0.0)) continue;
        dn[nd++] = 1.0 / l;
        if (rotation_only || S->snap_frame != S->anchor_frame) continue;
        uint32_t id = S->anchor[S->pair_meas[order[t]]].id;
        for (int j = 0; j < S->n_snap; j++)
            if (S->snap_id[j] == id && S->snap_depth[j] > 0.0) { r[nr++] = S->snap_depth[j] * l; break; }
    }
    if (nr >= 3) {
        sfm_sort(r, nr);
        const double sg = log_spread(r, nr);
        *w = 1.5707963267948966 * sg * sg / nr;
        return r[nr / 2];
    }
    double ds[SFM_MAX_FEATURES];
    for (int j = 0; j < S->n_snap; j++) ds[j] = S->snap_depth[j];
    sfm_sort(ds, S->n_snap);
    sfm_sort(dn, nd);
    if (S->n_snap > 1 && nd > 1 && ds[S->n_snap / 2] > 0.0) {
        const double sa = log_spread(ds, S->n_snap), sb = log_spread(dn, nd);
        *w = sa * sa + sb * sb;
        return ds[S->n_snap / 2] / dn[nd / 2];
    }
    *w = 1.0;   /* nothing to carry the scale by: as unknown as the scale itself */
    return S->snap_scale > 0.0 ? S->snap_scale : 1.0;
}

static void finish_start(sfm_ekf_t *e, int kind, double s_o, double w_s)
{
    sfm_ekf_start_t *S = &e->start;
    memcpy(e->R_o, S->R_oa, sizeof e->R_o);
    memcpy(e->p_o, S->p_oa, sizeof e->p_o);
    e->s_o = s_o;
    if (e->st.starts > 0 && S->have_snap) {
        /* a restart: the anchor's pose as sent, with its covariance then,
         * and the scale carried, with the old filter's lost scale */
        memcpy(e->carry_C, S->last_good_C, sizeof e->carry_C);
        memcpy(e->carry_p, S->p_oa, sizeof e->carry_p);
        /* an anchor after the last healthy frame was extrapolated from it at
         * constant velocity (predicted_pose): over k frames the model's
         * velocity random walk (q_V, q_omega a frame) moves it by a variance
         * of q sum_1^k j^2 (q_V in the old filter's units, snap_scale output
         * units each) */
        const double k = (double)(S->anchor_frame - S->last_good_frame);
        if (k > 0.0) {
            const double sk = k * (k + 1.0) * (2.0 * k + 1.0) / 6.0, so2 = S->snap_scale * S->snap_scale;
            for (int i = 0; i < 3; i++) {
                e->carry_C[i * 7] += e->p.q_V * so2 * sk;
                e->carry_C[(3 + i) * 7] += e->p.q_omega * sk;
            }
        }
        e->carry_on = 1;
        e->lost_w = S->snap_lost_w + w_s;
        for (int i = 0; i < 3; i++) {
            e->lost_p[i] = S->snap_lost_p[i] + w_s * S->p_oa[i];
            for (int j = 0; j < 3; j++) e->lost_pp[i * 3 + j] = S->snap_lost_pp[i * 3 + j] + w_s * S->p_oa[i] * S->p_oa[j];
        }
    }
    e->st.initialized = 1;
    e->st.last_reset_frame = (int)e->st.frames;
    if (e->st.starts == 0)
        for (int k = 0; k < e->nf; k++) {
            if (!(e->f[k].roles & SFM_ROLE_DEPTH)) continue;
            for (int j = 0; j < S->n_anchor; j++)
                if (S->anchor[j].id == e->f[k].id && !S->anchor[j].wide) {
                    e->st.scale_ref_frame = S->anchor_frame;
                    e->st.scale_ref_id = e->f[k].id;
                    e->st.scale_ref_x = S->anchor[j].x;
                    e->st.scale_ref_y = S->anchor[j].y;
                    break;
                }
            break;
        }
    e->st.starts++;
    e->st.start_kind = kind;
    e->st.start_frames = (int)e->st.frames - S->anchor_frame;
    e->st.start_scale = s_o;
    e->dirs_fixed = 0;
    e->last_anchor_frame = (int)e->st.frames;
    S->have_anchor = 0;
}

static int start_twoview(sfm_ekf_t *e, int np)
{
    sfm_ekf_start_t *S = &e->start;
    const sfm_twoview_t *tv = &S->tv;
    int cand[SFM_MAX_FRAME_MEAS], nc = 0, order[SFM_MAX_FEATURES];
    for (int i = 0; i < np; i++)
        if (tv->inlier[i] && (i == tv->ref || tv->lambda[i] > 0.0)) cand[nc++] = i;
    int no = order_features(e, cand, nc, tv->ref, order);
    if (no < e->p.min_init_features) return 0;
    if (S->mv_active && !S->mv.cov_ready) sfm_startba_cov_prepare(&S->mv);
    double V[3] = { 0, 0, 0 }, w[3] = { 0, 0, 0 }, pV[3], pw[3];
    for (int i = 0; i < 3; i++) {
        /* two poses given the same structure: their difference's variance is
         * at most the sum; the paper's W (p0) keeps it from being zero */
        double sT = tv->Sinv[i * 7], sO = tv->Sinv[(3 + i) * 7];
        pV[i] = e->p.p0_V + sT + (tv->has_prev ? tv->Cp_prev[i * 7] : sT);
        pw[i] = e->p.p0_omega + sO + (tv->has_prev ? tv->Cp_prev[(3 + i) * 7] : sO);
    }
    if (tv->has_prev) {
        double Rk[9], Rp[9], Rr[9], wT[3];
        sfm_so3_exp(tv->Omega, Rk);
        sfm_so3_exp(tv->Omegap, Rp);
        sfm_mat3_mul_nt(Rk, Rp, Rr);
        sfm_so3_log(Rr, w);
        sfm_mat3_vec(Rr, tv->Tp, wT);
        for (int i = 0; i < 3; i++) V[i] = tv->T[i] - wT[i];   /* T(k) = exp(w^) T(k-1) + V */
    }
    start_motion(e, tv->T, tv->Omega, V, w, tv->Sinv, pV, pw);
    double y0v[SFM_MAX_FRAME_MEAS], lamv[SFM_MAX_FRAME_MEAS];
    for (int t = 0; t < no; t++) {
        double C[9];
        start_cov_pp(S, order[t], order[t], C);
        y0v[order[t]] = C[0];
        lamv[order[t]] = C[8];
    }
    int added = start_features(e, order, no, tv->y0, tv->lambda, y0v, lamv);
    /* the joint covariance: feature blocks and their correlation with the pose */
    for (int a = 0; a < added; a++) {
        const sfm_feature_t *fa = &e->f[a];
        int ra[3] = { fa->iy, fa->iy >= 0 ? fa->iy + 1 : -1, fa->il };
        double Cp[18];
        sfm_twoview_cov_pose_p(tv, order[a], Cp);
        for (int u = 0; u < 3; u++) {
            if (ra[u] < 0) continue;
            for (int r = 0; r < 6; r++) PIX(e, r, ra[u]) = PIX(e, ra[u], r) = Cp[r * 3 + u];
        }
        for (int b = 0; b <= a; b++) {
            const sfm_feature_t *fb = &e->f[b];
            int rb[3] = { fb->iy, fb->iy >= 0 ? fb->iy + 1 : -1, fb->il };
            double C[9];
            start_cov_pp(S, order[a], order[b], C);
            for (int u = 0; u < 3; u++)
                for (int v = 0; v < 3; v++) {
                    if (ra[u] < 0 || rb[v] < 0) continue;
                    PIX(e, ra[u], rb[v]) = PIX(e, rb[v], ra[u]) = C[u * 3 + v];
                }
        }
    }
    start_focal_coupling(e);
    double w_s;
    const double s_c = carried_scale(e, order, added, tv->lambda, 0, &w_s);
    finish_start(e, 1, s_c, w_s);
    return 1;
}

/* No parallax within the window: the rotation-only fit, the camera centre
 * where it was, the paper's prior (7) on the depths. */
static int start_rotation(sfm_ekf_t *e, int np, const double Rk[9])
{
    sfm_ekf_start_t *S = &e->start;
    const sfm_ekf_params_t *p = &e->p;
    int cand[SFM_MAX_FRAME_MEAS], order[SFM_MAX_FEATURES];
    int ref = -1;
    for (int i = 0; i < np; i++) {
        cand[i] = i;
        if (S->pair_meas[i] == 0) ref = i;   /* the anchor's first measurement holds the scale */
    }
    if (ref < 0) ref = 0;
    int no = order_features(e, cand, np, ref, order);
    if (no < p->min_init_features) return 0;
    /* rotation of the previous frame, for omega */
    sfm_tv_pair_t *pr = S->pairs;
    double Rp[9], Rr[9], Om[3], w[3], zero[3] = { 0, 0, 0 };
    for (int i = 0; i < np; i++) {
        double t0 = pr[i].zk[0], t1 = pr[i].zk[1];
        pr[i].zk[0] = pr[i].zp[0]; pr[i].zk[1] = pr[i].zp[1];
        pr[i].zp[0] = t0; pr[i].zp[1] = t1;
    }
    sfm_twoview_parallax(pr, np, Rp);
    for (int i = 0; i < np; i++) {
        double t0 = pr[i].zk[0], t1 = pr[i].zk[1];
        pr[i].zk[0] = pr[i].zp[0]; pr[i].zk[1] = pr[i].zp[1];
        pr[i].zp[0] = t0; pr[i].zp[1] = t1;
    }
    sfm_mat3_mul_nt(Rk, Rp, Rr);
    sfm_so3_log(Rr, w);
    sfm_so3_log(Rk, Om);
    double PTO[36] = { 0 }, pV[3], pw[3];
    double sig2 = p->meas_var;
    /* a translation too small to show as parallax: at most init_rel_sigma's
     * parallax threshold times the typical depth */
    const double tmax = sqrt(2.0 * sig2) / p->init_rel_sigma * p->rho_init;
    for (int i = 0; i < 3; i++) {
        PTO[i * 7] = tmax * tmax;
        pV[i] = p->p0_V;
        pw[i] = p->p0_omega;
    }
    /* The rotation fit's own covariance, the inverse of its information
     * sum_i J_i^T J_i / (2 var_i): J_i the rotational flow of pair i at its
     * image in camera k (du = -u v dth_x + (1 + u^2) dth_y - v dth_z, dv =
     * -(1 + v^2) dth_x + u v dth_y + u dth_z), the residual the difference
     * of two measurements. About the optical axis a point at radius r moves
     * r dth_z only, so the roll's information is sum r_i^2 / (2 sigma^2)
     * against about n / (2 sigma^2) for the tilts; 2 sigma^2 / n on all
     * three (before 2026-12-25) made the hover's start claim its roll too
     * well: its error 2.4 sigmas RMS over 10 trials, 1.7 with this. Into
     * Omega's coordinates by J_l(Omega)^-1. */
    {
        double I3[9] = { 0 }, Ci[9], Ji[9], JC[9], CO[9];
        for (int i = 0; i < np; i++) {
            const double u = pr[i].zk[0], v = pr[i].zk[1], iv = 0.5 / pr[i].var;
            const double j0[3] = { -u * v, 1.0 + u * u, -v }, j1[3] = { -(1.0 + v * v), u * v, u };
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 3; b++) I3[a * 3 + b] += (j0[a] * j0[b] + j1[a] * j1[b]) * iv;
        }
        if (!sfm_mat3_inv(I3, Ci))
            for (int a = 0; a < 9; a++) Ci[a] = a % 4 == 0 ? 2.0 * sig2 / np : 0.0;
        sfm_so3_jl_inv(Om, Ji);
        sfm_mat3_mul(Ji, Ci, JC);
        sfm_mat3_mul_nt(JC, Ji, CO);
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) PTO[(3 + a) * 6 + 3 + b] = 0.5 * (CO[a * 3 + b] + CO[b * 3 + a]);
    }
    /* The fit took the rotation that best explains the tracks; a lateral
     * translation delta_T it cannot see (the bas-relief ambiguity) is in it
     * as the rotation delta_theta = (delta_T x e_z) / rho that moves the
     * image the same way, rho the typical depth. So the camera's errors are
     * tied: [delta_T; delta_Omega] = [I; B] delta_T + rotation noise with
     * B = -J_l(Omega)^-1 e_z^ / rho. Without the tie the rotation's sigma is
     * that of the noise alone, 2 sigma^2 / n: on sfm-sim's hover, which
     * translates 4.7 cm at 2.3 m in the window and starts here, the start's
     * rotation was 0.018 rad off with a sigma of 0.0002 and the first
     * camera's position NEES stayed in the thousands.
     * rho is not known, though: it is the scene's typical depth in units of
     * the reference point's, and the reference is one point whose inverse
     * depth the paper's prior gives a relative variance p0_rho about it
     * (the depths below start with the same). With B = B_0 (1 + eps), eps
     * of variance p0_rho and independent of delta_T, the rotation takes
     * B_0 P_TT B_0^T (1 + p0_rho) and the cross term stays B_0 P_TT. With
     * the tie exact (before 2026-12-25) a scene whose typical depth was not
     * the reference's had its rotation error off the tie, where only the
     * noise's sigma was left: make nees' hover at 5.49 (3.92 with the
     * factor); sfm-sim --motion hover --trials 1 --seed 1..20, mean 4.94
     * (3.53), 3 of 20 over 7, the worst 16.6 (2, 10.4). */
    {
        double Ji[9], ez[9] = { 0, -1, 0, 1, 0, 0, 0, 0, 0 }, B[9];
        sfm_so3_jl_inv(Om, Ji);
        sfm_mat3_mul(Ji, ez, B);
        for (int i = 0; i < 9; i++) B[i] *= -1.0 / p->rho_init;
        const double t2 = tmax * tmax;
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                double bb = 0.0;
                for (int c = 0; c < 3; c++) bb += B[a * 3 + c] * B[b * 3 + c];
                PTO[(3 + a) * 6 + b] = PTO[b * 6 + 3 + a] = B[a * 3 + b] * t2;   /* P_theta,T = B P_TT */
                PTO[(3 + a) * 6 + 3 + b] += bb * t2 * (1.0 + p->p0_rho);
            }
    }
    start_motion(e, zero, Om, zero, w, PTO, pV, pw);
    double y0[SFM_MAX_FRAME_MEAS][2], lam[SFM_MAX_FRAME_MEAS], y0v[SFM_MAX_FRAME_MEAS], lamv[SFM_MAX_FRAME_MEAS];
    for (int t = 0; t < no; t++) {
        int i = order[t];
        const double kap = p->kappa_init;
        y0[i][0] = pr[i].za[0];
        y0[i][1] = pr[i].za[1];
        y0v[i] = pr[i].var;
        lam[i] = t == 0 ? 1.0 / p->ref_depth : 1.0 / p->rho_init;
        lamv[i] = p->p0_rho * lam[i] * lam[i];
        (void)kap;
    }
    int added = start_features(e, order, no, y0, lam, y0v, lamv);
    start_focal_coupling(e);
    double w_s;
    const double s_c = carried_scale(e, order, added, lam, 1, &w_s);
    finish_start(e, 2, s_c, w_s);
    return 1;
}

/* Camera k's projection of an anchor-frame point (y0, lambda) under the
 * additive pose (T, Om); 0 behind the camera. */
static int start_project(const double T[3], const double Om[3], const double y0[2], double lam, double h[2])
{
    double R[9], y[3] = { y0[0], y0[1], 1.0 }, X[3];
    sfm_so3_exp(Om, R);
    sfm_mat3_vec(R, y, X);
    for (int k = 0; k < 3; k++) X[k] += lam * T[k];
    if (!(X[2] > 1e-9)) return 0;
    h[0] = X[0] / X[2];
    h[1] = X[1] / X[2];
    return 1;
}

/* The insertion rule's criterion (sub_linearity, subfilter.c) for the
 * start (init_linearity, the same bound by default): the filter's update
 * linearizes h at the start (11), so the start must be where h is linear
 * over its own uncertainty. Along each principal
 * direction of the two-view pose covariance, at +-2 sigma, with every
 * point moved as the covariance ties it to the pose (dp_i = -B_i dpose,
 * its regression on the pose), the second-order part of each inlier's
 * projection in camera k in measurement sigmas; RMS over the inliers, the
 * worst direction. On the paper's forward scene the relief-rotation
 * direction stays nonlinear for frames after the depths pass
 * init_rel_sigma (2.3 sigmas at frame 15, below 0.3 from frame 41 on one
 * trial): a start there left the filter at 0.03 rad with a sigma of 0.001
 * forty frames later, an inconsistency no later update undid. */
static double start_nonlinearity(const sfm_ekf_start_t *S, const sfm_twoview_t *tv, int np)
{
    double A[36], w[6], V[36];
    memcpy(A, tv->Sinv, sizeof A);
    if (sfm_sym_eig(A, 6, 6, w, V) != SFM_OK)
        return INFINITY;
    double worst = 0.0;
    for (int j = 0; j < 6; j++) {
        if (!(w[j] > 0.0))
            continue;
        double dp[6], Tp[3], Tm[3], Op[3], Om[3];
        for (int r = 0; r < 6; r++) dp[r] = 2.0 * sqrt(w[j]) * V[r * 6 + j];
        for (int k = 0; k < 3; k++) {
            Tp[k] = tv->T[k] + dp[k]; Tm[k] = tv->T[k] - dp[k];
            Op[k] = tv->Omega[k] + dp[3 + k]; Om[k] = tv->Omega[k] - dp[3 + k];
        }
        double sum = 0.0;
        int cnt = 0;
        for (int i = 0; i < np; i++) {
            if (!tv->inlier[i]) continue;
            double dx[3] = { 0, 0, 0 };
            for (int a = 0; a < 3; a++)
                for (int b = 0; b < 6; b++) dx[a] -= tv->B[i][a * 6 + b] * dp[b];
            if (i == tv->ref) dx[2] = 0.0;     /* the scale gauge */
            const double yp[2] = { tv->y0[i][0] + dx[0], tv->y0[i][1] + dx[1] };
            const double ym[2] = { tv->y0[i][0] - dx[0], tv->y0[i][1] - dx[1] };
            double h0[2], hp[2], hm[2];
            if (!start_project(tv->T, tv->Omega, tv->y0[i], tv->lambda[i], h0) ||
                !start_project(Tp, Op, yp, tv->lambda[i] + dx[2], hp) ||
                !start_project(Tm, Om, ym, tv->lambda[i] - dx[2], hm))
                return INFINITY;
            const double d0 = 0.5 * (hp[0] + hm[0]) - h0[0], d1 = 0.5 * (hp[1] + hm[1]) - h0[1];
            sum += (d0 * d0 + d1 * d1) / S->pairs[i].var;
            cnt++;
        }
        const double rms = cnt > 0 ? sqrt(sum / cnt) : INFINITY;
        if (rms > worst)
            worst = rms;
    }
    return worst;
}

void ekf_start_step(sfm_ekf_t *e, const sfm_meas_t *m, int nm)
{
    sfm_ekf_start_t *S = &e->start;
    const sfm_ekf_params_t *p = &e->p;
    const int frame = (int)e->st.frames;
    const int need = p->min_init_features > 8 ? p->min_init_features : 8;
    if (!S->have_anchor) {
        double R[9], pp[3];
        predicted_pose(e, frame, R, pp);
        set_anchor(e, m, nm, frame, R, pp);
        goto keep_prev;
    }
    {
        /* the tracks seen in the anchor and now (and in the previous frame) */
        const double kap = p->kappa_init;
        int np = 0;
        /* at most max_features pairs (the anchor's first, the front end's
         * strongest): the filter holds no more, and the solve's cost is
         * linear in them (its bound per frame) */
        for (int i = 0; i < S->n_anchor && np < p->max_features; i++) {
            int j = find_id(m, nm, S->anchor[i].id);
            if (j < 0) continue;
            sfm_tv_pair_t *q = &S->pairs[np];
            q->za[0] = S->anchor[i].x / kap; q->za[1] = S->anchor[i].y / kap;
            q->zk[0] = m[j].x / kap; q->zk[1] = m[j].y / kap;
            int k = S->prev_frame == frame - 1 ? find_id(S->prev, S->n_prev, S->anchor[i].id) : -1;
            q->has_p = 1;
            q->zp[0] = k >= 0 ? S->prev[k].x / kap : q->za[0];
            q->zp[1] = k >= 0 ? S->prev[k].y / kap : q->za[1];
            if (k < 0 && S->anchor_frame != frame - 1) q->has_p = 0;
            q->var = mvar(e, &m[j]) / (kap * kap);
            S->pair_meas[np] = i;
            np++;
        }
        if (np < need) {
            /* too few tracks survive since the anchor: start over here */
            double R[9], pp[3];
            predicted_pose(e, frame, R, pp);
            set_anchor(e, m, nm, frame, R, pp);
            goto keep_prev;
        }
        double Rk[9], vs[SFM_MAX_FRAME_MEAS];
        double par = sfm_twoview_parallax(S->pairs, np, Rk);
        for (int i = 0; i < np; i++) vs[i] = S->pairs[i].var;
        sfm_sort(vs, np);
        /* Triangulating a point over parallax theta with noise sigma at each
         * end gives sigma(lambda) / lambda ~ sqrt(2) sigma / theta. The
         * parallax left after the rotation-only fit understates theta (a
         * lateral translation is mostly absorbed as rotation, the bas-relief
         * ambiguity), so this only decides when a solve is worth trying: at
         * a quarter of what init_rel_sigma would need. Whether the start is
         * taken is decided by the solution's own covariance below. */
        double par_min = 0.25 * sqrt(2.0 * vs[np / 2]) / p->init_rel_sigma;

        /* Each waiting frame does one bounded job: the two-view solve with
         * its relief evidence (sfm_twoview_solve, sfm_twoview_views), or,
         * on the frame after a solve whose relief the data settled, the
         * window adjustment of that solution (start_window), which decides
         * the start. Both in one frame were 17-34 M instructions on make
         * eval's point scenes against the stage's 16 M budget; one job a
         * frame is 10.6-16.1 M (tools/frame_insn.py, docs/PERFORMANCE.md).
         * The start comes at most a frame later. */
        int hold = 0;   /* an adjustment is due next frame: no fallback now */
        const int n0 = S->n_anchor < p->max_features ? S->n_anchor : p->max_features;
        /* Waiting for linearity pays while the anchor keeps its tracks;
         * once half of them are gone, the geometry is lost faster than
         * parallax is gained (the 320x240 wide-lens render: 53 pairs at
         * frame 4, 24 at frame 20, the nonlinearity rising from 0.5 to
         * 1.8 as they went): the window is over then too. */
        const int late = frame - S->anchor_frame >= p->init_max_frames || 2 * np < n0;
        const int window = p->init_window_systems > 0;
        /* this frame's job is an adjustment (ba_turn) */
        const int turn = window && S->ba_turn == frame && frame > 0 && S->ba_anchor == S->anchor_frame;
        if (turn && S->cmp_phase == 1) {
            /* an unsettled late start's second job (start_compare) */
            S->ba_turn = frame + 1;
            S->cmp_phase = 2;
            e->st.start_adjustments++;
            start_compare(e);
            hold = 1;
        } else if (turn) {
            S->ba_turn = 0;
            sfm_twoview_t *tv = &S->tv;
            S->mv_active = 0;
            e->st.start_adjustments++;
            /* after start_compare the solution is the one adjusted two
             * frames ago (the jobs run on consecutive frames) */
            const int compared = S->cmp_phase == 2;
            S->cmp_phase = 0;
            if (remap_solution(S, np)) start_window(e, np, frame, compared ? frame - 2 : frame - 1);
            if (S->mv_active && !compared && late && p->init_compare && !(S->evidence > p->init_min_evidence)) {
                /* unsettled: start_compare next frame, on this adjustment
                 * (now in tv, on these pairs) */
                S->cmp_phase = 1;
                S->ba_turn = frame + 1;
                S->ba_np = np;
                memcpy(S->ba_pair_meas, S->pair_meas, (size_t)np * sizeof S->pair_meas[0]);
                hold = 1;
            } else if (S->mv_active) {
                save_warm(S, np);
                /* when the window is over, a solution that fits is a better
                 * start than none: the filter carries the depths'
                 * uncertainty (inverse depth keeps it linear) and refines
                 * them. An adjustment that has not converged within its
                 * bound is not a start before that (it still is nearer the
                 * window's optimum than the two-view solution: on the
                 * paper's forward scene, starting from the two-view solution
                 * instead took the position NEES from 8.5 to 249) */
                S->nonlinearity = start_nonlinearity(S, tv, np);
                if (((tv->lambda_rel_sigma_q75 <= p->init_rel_sigma && S->nonlinearity <= p->init_linearity &&
                      S->mv.converged) || late) &&
                    start_twoview(e, np))
                    return;
            }
            if (late && S->cmp_phase != 1) {
                /* no start from the adjustment: the next solve is a start
                 * as it is (or, if it fits none, the fallback below) */
                S->ba_failed_anchor = S->anchor_frame + 1;
                hold = 1;
            }
        } else if (par >= par_min) {
            int ref = 0;
            for (int i = 0; i < np; i++) if (S->pair_meas[i] == 0) { ref = i; break; }
            sfm_tv_params_t tp;
            sfm_twoview_default_params(&tp);
            tp.ransac_iters = p->init_ransac_iters;
            tp.ba_iters = p->init_ba_iters;
            tp.gate_chi2 = p->gate_chi2 > 0.0 ? p->gate_chi2 : 13.82;
            tp.lambda_prior = 1.0 / p->rho_init;
            tp.lambda_prior_rel = sqrt(p->p0_rho);
            tp.ref_lambda = 1.0 / p->ref_depth;
            tp.seed = (uint64_t)frame;
            if (S->warm_valid && S->warm_anchor_frame == S->anchor_frame) {
                memcpy(S->warm_sol.T, S->warm_T, sizeof S->warm_T);
                memcpy(S->warm_sol.Om, S->warm_Om, sizeof S->warm_Om);
                for (int i = 0; i < np; i++) {
                    const int a = S->pair_meas[i];
                    S->warm_ok[i] = S->warm_have[a];
                    S->warm_sol.y0[i][0] = S->warm_y0[a][0];
                    S->warm_sol.y0[i][1] = S->warm_y0[a][1];
                    S->warm_sol.lam[i] = S->warm_lam[a];
                }
                tp.warm = &S->warm_sol;
                tp.warm_ok = S->warm_ok;
            }
            /* one RANSAC family a frame (bounded cost), the first solve too:
             * all three at once made it the start's costliest frame (13.7-16.1
             * M instructions on make eval's point scenes, 10.1-13.8 M with one;
             * the same start on every scene but one, a frame earlier there) */
            tp.family = frame % 3;
            sfm_twoview_t *tv = &S->tv;
            e->st.start_solves++;
            sfm_status_t solve_st = sfm_twoview_solve(S->pairs, np, ref, &tp, tv);
            /* the relief must be settled by the data: weighed over the
             * keyframes, the mirrored alternative 1000 times less likely
             * (2 ln 1000 = 13.8 squared sigmas) */
            double ev = 0.0;
            if (solve_st == SFM_OK) {
                tp.lambda_prior = tv->lambda_prior_used;
                tp.lambda_prior_rel = tv->lambda_prior_rel_used;
                solve_st = sfm_twoview_views(S->pairs, np, &tp, tv, S->views, build_views(e, np), &ev);
            }
            S->mv_active = 0;
            S->evidence = ev;
            S->warm_valid = 0;
            if (solve_st == SFM_OK && tv->ok) save_warm(S, np);
            /* and it must explain the tracks: a solution that calls a fifth
             * of them outliers has found a wrong motion, not bad tracks */
            int fits = solve_st == SFM_OK && tv->n_inliers >= need && 5 * tv->n_inliers >= 4 * np && tv->rms_sigma < 2.0;
            if (fits && window && (ev > p->init_min_evidence || late) && S->ba_failed_anchor != S->anchor_frame + 1) {
                /* the adjustment, next frame, decides */
                S->ba_turn = frame + 1;
                S->ba_anchor = S->anchor_frame;
                S->cmp_phase = 0;
                S->ba_np = np;
                memcpy(S->ba_pair_meas, S->pair_meas, (size_t)np * sizeof S->pair_meas[0]);
                hold = 1;
            } else {
                S->nonlinearity = fits ? start_nonlinearity(S, tv, np) : INFINITY;
                if (fits && ((tv->lambda_rel_sigma_q75 <= p->init_rel_sigma && ev > p->init_min_evidence &&
                              S->nonlinearity <= p->init_linearity) || late) &&
                    start_twoview(e, np))
                    return;
            }
        }
        /* the window is over and no two-view solution fits: a camera that has
         * not translated (rotation-only start); one that has, but whose tracks
         * give no consistent motion, starts over from here */
        if (!hold && frame - S->anchor_frame >= p->init_max_frames) {
            if (par < par_min && start_rotation(e, np, Rk))
                return;
            double R[9], pp[3];
            predicted_pose(e, frame, R, pp);
            set_anchor(e, m, nm, frame, R, pp);
            goto keep_prev;
        }
    }
    keep_keyframe(e, m, nm, frame);
keep_prev:
    memcpy(S->prev, m, (size_t)nm * sizeof *m);
    S->n_prev = nm;
    S->prev_frame = frame;
}

void ekf_start_note_frame(sfm_ekf_t *e, const sfm_meas_t *m, int nm, const double Rwc[9], const double pwc[3])
{
    sfm_ekf_start_t *S = &e->start;
    const int frame = (int)e->st.frames;
    memcpy(S->prev, m, (size_t)nm * sizeof *m);
    S->n_prev = nm;
    S->prev_frame = frame;
    /* depths of the features in this camera, output units */
    double R[9];
    sfm_so3_exp(e->x + 3, R);
    int n = 0;
    for (int k = 0; k < e->nf; k++) {
        double y0[2], lam;
        sfm_ekf_feature_y0lambda(e, k, y0, &lam);
        if (!(lam > 0.0)) continue;
        double z = (R[6] * y0[0] + R[7] * y0[1] + R[8]) / lam + e->x[2];
        if (!(z > 0.0)) continue;
        S->snap_id[n] = e->f[k].id;
        S->snap_depth[n] = e->s_o * z;
        n++;
    }
    S->n_snap = n;
    S->snap_frame = frame;
    S->snap_scale = e->s_o;
    S->have_snap = n > 0;
    /* not across a start: the pose may jump there (and the counter says so) */
    if (S->last_good_frame > 0 && frame > S->last_good_frame && frame != e->st.last_reset_frame) {
        double dt = (double)(frame - S->last_good_frame), Rr[9], w[3];
        sfm_mat3_mul_nt(Rwc, S->last_good_R, Rr);
        sfm_so3_log(Rr, w);
        for (int i = 0; i < 3; i++) {
            S->v_out[i] = (pwc[i] - S->last_good_p[i]) / dt;
            S->w_out[i] = w[i] / dt;
        }
    }
    memcpy(S->last_good_R, Rwc, sizeof S->last_good_R);
    memcpy(S->last_good_p, pwc, sizeof S->last_good_p);
    S->last_good_frame = frame;
    sfm_ekf_pose_cov(e, S->last_good_C);
    S->snap_lost_w = e->lost_w;
    memcpy(S->snap_lost_p, e->lost_p, sizeof S->snap_lost_p);
    memcpy(S->snap_lost_pp, e->lost_pp, sizeof S->snap_lost_pp);
}

void ekf_start_after_reset(sfm_ekf_t *e)
{
    sfm_ekf_start_t *S = &e->start;
    S->have_anchor = 0;
    /* the last healthy frame is the new world, at its emitted pose */
    if (S->prev_frame == S->last_good_frame && S->last_good_frame == (int)e->st.frames - 1)
        set_anchor(e, S->prev, S->n_prev, S->prev_frame, S->last_good_R, S->last_good_p);
}
