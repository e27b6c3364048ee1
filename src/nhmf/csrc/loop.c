/* nhmf.native: the closed loop of nhmf.simulate, many steps per call.
   Concatenated by nhmf.native.loop_source after the tick's sources (prelude.h, the
   #defines of the tick, k_law, k_tick, tree.c, tick.c), the plant's generated functions
   (k_kin, k_dyn, k_wdyn when PR > 0, k_advance) and the plant's #defines:
     PM   m, the constraint rows            PR   r, the wheel actuators (0: generalized)
     NK   the length of k_kin's output: N (2 + PP + m) + N r (B from KB_B on)
   and the tick's PP (p, the inputs: 2, or 2 + NA for a base with NA arm joints), NG (the
   gains), ROWLEN (a desired row: 2 NCH + 2, then the arm's q_a,d, q̇_a,d, q̈_a,d)
     NFRIC  defined when the loop has joint friction: then k_fric (nhmf.friction's
            regressor, printed) is there too, and the plan ends with its constants
   Nothing here is a law: every equation is one of the generated functions (the tick's
   k_tick and the recursion's products, the plant's k_kin / k_dyn / k_wdyn / k_advance)
   or Pinocchio's rigid-body dynamics (D, h by the recursion of tree.c, checked against
   Pinocchio's crba and nonLinearEffects before the loop is used); this file only calls
   them in the order of one step of nhmf.simulate.simulate (semi-implicit Euler, or
   classical Runge–Kutta's four evaluations). */

/* D (N x N, row-major) and h = C(q, qdot) qdot + G of the plant: the recursion's
   Phi(q, qd, v_r, a_r) theta = D a_r + C(q, qd) v_r + G, for (v_r, a_r) = (qd, 0), (0, 0)
   and (0, e_i) */
#if NA > 0
/* D (N x N) of the plant column by column, for a base with an arm (NA > 0): D e_i is the
   joint force of the unit acceleration of coordinate i at rest and without gravity,
     a_j = X_j a_p + S_j (e_i)_j,   f_j = I_j a_j,   f_p += X_j^* f_j,   (D e_i)_j = S_j^T f_j,
   with the joints' (R, t) of sl_forward (Rs, ts) and I_j the spatial inertia of theta's
   body j (its columns: sl_inertia's Y of the unit accelerations, times theta_j): the
   inertia part of the recursion, without the n + 1 whole passes of the generic plant_dh */
static void plant_D(const double *m, Py_ssize_t nj, const double *Rs, const double *ts,
                    const double *theta, double *D)
{
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    double I6[nj][36], a[nj][6], f[nj][6];
    int moving[nj];  /* a_j != 0: joint j is coordinate i's or a descendant of it */
    Py_ssize_t i, j;
    int r, k;
    for (j = 0; j < nj; j++) {  /* I_j (6 x 6, column k = I_j e_k; zero: no parameters) */
        for (k = 0; k < 36; k++) I6[j][k] = 0.0;
        if (j + 1 < j0) continue;
        const double *th = theta + 10 * (j + 1 - j0);
        for (k = 0; k < 6; k++) {
            double e[6] = {0, 0, 0, 0, 0, 0}, Y[60];
            e[k] = 1.0;
            memset(Y, 0, sizeof Y);
            sl_inertia(e, 1.0, Y);
            for (r = 0; r < 6; r++) {
                double acc = 0.0;
                int c;
                for (c = 0; c < 10; c++) acc += Y[10 * r + c] * th[c];
                I6[j][6 * r + k] = acc;
            }
        }
    }
    for (i = 0; i < NQ; i++) {
        for (j = 0; j < nj; j++) {
            const double *J = m + SL_HEAD + j * SL_JOINT;
            const Py_ssize_t par = (Py_ssize_t)J[0];
            moving[j] = (Py_ssize_t)J[2] == i || (par > 0 && moving[par - 1]);
            if (!moving[j]) {  /* at rest: no acceleration, no force of its own */
                for (r = 0; r < 6; r++) f[j][r] = 0.0;
                continue;
            }
            if (par == 0 || !moving[par - 1]) for (r = 0; r < 6; r++) a[j][r] = 0.0;
            else sl_inv(Rs + 9 * j, ts + 3 * j, a[par - 1], a[j]);
            if ((Py_ssize_t)J[2] == i)
                for (r = 0; r < 3; r++) a[j][J[1] == 0.0 ? 3 + r : r] += J[3 + r];
            for (r = 0; r < 6; r++) {
                double acc = 0.0;
                for (k = 0; k < 6; k++) acc += I6[j][6 * r + k] * a[j][k];
                f[j][r] = acc;
            }
        }
        for (j = 0; j < NQ; j++) D[j * NQ + i] = 0.0;
        for (j = nj - 1; j >= 0; j--) {  /* towards the root, as sl_apply */
            const double *J = m + SL_HEAD + j * SL_JOINT, *ax = J + 3;
            const double *fj = f[j] + (J[1] == 0.0 ? 3 : 0);
            D[(Py_ssize_t)J[2] * NQ + i] += ax[0] * fj[0] + ax[1] * fj[1] + ax[2] * fj[2];
            const Py_ssize_t par = (Py_ssize_t)J[0];
            if (par > 0) sl_to_parent(Rs + 9 * j, ts + 3 * j, f[j], f[par - 1]);
        }
    }
}
#endif

static void plant_dh(const double *m, Py_ssize_t nj, const double *q, const double *qd,
                     const double *theta, double *D, double *h)
{
    const Py_ssize_t lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
#if NA > 0
    {  /* h by one pass, D by plant_D on that pass's transforms */
        double Rs[9 * nj], ts[3 * nj], Ys[6 * lf], zero[NQ];
        Py_ssize_t i, j;
        for (i = 0; i < NQ; i++) zero[i] = 0.0;
        sl_forward(m, nj, q, qd, qd, zero, Rs, ts, Ys);
        sl_apply(m, nj, NQ, Rs, ts, Ys, theta, h);
        plant_D(m, nj, Rs, ts, theta, D);
        for (i = 0; i < NQ; i++)  /* symmetric to round-off; made exactly so */
            for (j = 0; j < i; j++) D[i * NQ + j] = D[j * NQ + i] = 0.5 * (D[i * NQ + j] + D[j * NQ + i]);
        return;
    }
#endif
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf], zero[NQ], e[NQ], G[NQ], col[NQ];
    Py_ssize_t i, j;
    for (i = 0; i < NQ; i++) zero[i] = e[i] = 0.0;
    sl_forward(m, nj, q, qd, qd, zero, Rs, ts, Ys);
    sl_apply(m, nj, NQ, Rs, ts, Ys, theta, h);
    sl_forward(m, nj, q, zero, zero, zero, Rs, ts, Ys);
    sl_apply(m, nj, NQ, Rs, ts, Ys, theta, G);
    for (i = 0; i < NQ; i++) {
        e[i] = 1.0;
        sl_forward(m, nj, q, zero, zero, e, Rs, ts, Ys);
        sl_apply(m, nj, NQ, Rs, ts, Ys, theta, col);
        e[i] = 0.0;
        for (j = 0; j < NQ; j++) D[j * NQ + i] = col[j] - G[j];
    }
    for (i = 0; i < NQ; i++)  /* symmetric to round-off; made exactly so, as Pinocchio's */
        for (j = 0; j < i; j++) D[i * NQ + j] = D[j * NQ + i] = 0.5 * (D[i * NQ + j] + D[j * NQ + i]);
}

/* dh(q, qdot, mdl, theta, out) -> 0 | 1: out = (D (N x N), h (N)) of the plant described
   by mdl (tree.c) with parameters theta (what the loop uses; tested against Pinocchio) */
static PyObject *dh(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 5) { PyErr_SetString(PyExc_TypeError, "dh() takes 5 arguments"); return NULL; }
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[2], m, NQ);
    if (nj < 0) return PyLong_FromLong(1);
    const Py_ssize_t lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    Py_buffer b[4];
    PyObject *objs[4] = {a[0], a[1], a[3], a[4]};
    const Py_ssize_t sizes[4] = {NQ, NQ, lf, NQ * NQ + NQ};
    int k;
    for (k = 0; k < 4; k++) {
        if (!take1(objs[k], &b[k], sizes[k], sizes[k], k == 3)) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double *out = (double *)b[3].buf;
    plant_dh(m, nj, b[0].buf, b[1].buf, b[2].buf, out, out + NQ * NQ);
    for (k = 0; k < 4; k++) PyBuffer_Release(&b[k]);
    return PyLong_FromLong(0);
}

/* The plan: run()'s constants, one float vector,
     [dt, omega, wheels, sensor, adaptive, l, W, pdmode,
      consts (wheels: tau_max (PR); else lambda_d (PM), K (I + K)^-1 (PM x PM)),
      (I + K) lambda_d (PM), K (PM x PM), lower (l), upper (l), theta_plant (lfp),
      with NFRIC: law_friction, eps_law, plant_friction, eps_plant, [b; f]_plant (2 NFR)]
   and the record row (W doubles) of step k:
     q (N) | q_d (N, left to the caller) | qdot (N) | y (NCH) | y_d (NCH) | u (PP) |
     u_d (2) | z (PP) | eta | tau (PR, or F: N) | lambda (PM) | V | V1 | beta_hat (l)
   The state (N + PP + 1 + PM + l doubles): q (N) | v (PP) | eta | lambda_f (PM) |
   beta_hat (l). */
#define PLAN_HEAD 8
/* the most constants a plant step takes: tau_max (PR) or lambda_d, K (I + K)^-1 */
#define NCMAX (PR > PM + PM * PM ? PR : PM + PM * PM)
#ifdef NFRIC
/* NFR: the wheels' columns of B the friction acts through (the first NFR of each row:
   PR, or a base with an arm's own r, nhmf.arm.WheelColumns) */
#define PLAN_FRIC (4 + 2 * NFR)
/* Phi_F (NQ x 2 NFR, row-major) of nhmf.friction at the kinematics kb (its B), qdot, v_r */
static void fric_cols(const double *kb, const double *qdot, const double *vr, double eps,
                      double *X)
{
    double fin[NQ * NFR + 2 * NQ + 1];
    Py_ssize_t i;
    for (i = 0; i < NQ; i++) memcpy(fin + i * NFR, kb + KB_B + i * PR, NFR * sizeof(double));
    memcpy(fin + NQ * NFR, qdot, NQ * sizeof(double));
    memcpy(fin + NQ * NFR + NQ, vr, NQ * sizeof(double));
    fin[NQ * NFR + 2 * NQ] = eps;
    k_fric(fin, X);
}
#ifdef NFIMP
/* K (NQ x NQ, row-major) of nhmf.friction's lagged damper (JointFriction.damper) at the
   kinematics kb (its B) and qdot, with the plant's [b; f] (2 NFR) and eps: k_damp */
static void damp_matrix(const double *kb, const double *qdot, const double *bf, double eps,
                        double *K)
{
    double fin[NQ * NFR + NQ + 2 * NFR + 1];
    Py_ssize_t i;
    for (i = 0; i < NQ; i++) memcpy(fin + i * NFR, kb + KB_B + i * PR, NFR * sizeof(double));
    memcpy(fin + NQ * NFR, qdot, NQ * sizeof(double));
    memcpy(fin + NQ * NFR + NQ, bf, 2 * NFR * sizeof(double));
    fin[NQ * NFR + NQ + 2 * NFR] = eps;
    k_damp(fin, K);
}
#endif
#else
#define PLAN_FRIC 0
#endif

/* the force sensor's filter omega (lambda - lambda_f) and the adaptation box, one entry:
   k_sensor and k_box, printed by sympy from nhmf.controller.sensor_rate and box */
static double sensor_rate(double lam, double lamf, double omega)
{
    const double in[3] = {lam, lamf, omega};
    double out;
    k_sensor(in, &out);
    return out;
}

static double box(double b, double lo, double hi)
{
    const double in[3] = {b, lo, hi};
    double out;
    k_box(in, &out);
    return out;
}

/* nhmf.conditions' encoder reading of one angle and its velocity estimate: k_quant and
   k_vel, printed by sympy from nhmf.conditions.quantise_angle and velocity_estimate */
static double quant(double x, double delta)
{
    const double in[2] = {x, delta};
    double out;
    k_quant(in, &out);
    return out;
}

static double vel(double qm, double qp, double vp, double period, double a)
{
    const double in[5] = {qm, qp, vp, period, a};
    double out;
    k_vel(in, &out);
    return out;
}

/* what one evaluation of the closed loop reads (run()'s checked arguments) */
typedef struct {
    const double *m, *mp, *thp, *gains, *pp, *IKl, *Kl;
    Py_ssize_t nj, njp, npp, o_len, lp, ntau, nconst;
    int wheels, sensor, adaptive, pdmode;
    double *consts;  /* the plant step's constants (with the sensor loop: per evaluation) */
    const double *fr;  /* NFRIC: the plan's friction constants (else NULL) */
    int tfric, pfric;  /* NFRIC: friction in the law's columns, in the plant */
    double dt;  /* NFIMP: the step h of the plant's lagged damper h K */
} Loop;

/* The plant's generated constrained dynamics (k_wdyn or k_dyn) at the kinematics kb,
   D, h and the tick's outputs o, into dout (as loop_eval_at) */
static void loop_dyn(const Loop *c, const double *kb, const double *D, const double *h,
                     const double *o, double *dout)
{
    double din[(PP + 1) * NQ + PM * NQ + NQ * NQ + 2 * NQ + (PR > 0 ? NQ * PR : 0) + NCMAX + PP * NQ + 2 * PP];
    double *p = din;
    memcpy(p, kb + NQ, ((PP + 1) * NQ + PM * NQ) * sizeof(double)); p += (PP + 1) * NQ + PM * NQ;
    memcpy(p, D, NQ * NQ * sizeof(double)); p += NQ * NQ;
    memcpy(p, h, NQ * sizeof(double)); p += NQ;
    memcpy(p, o + NOUT, NQ * sizeof(double)); p += NQ;
    if (c->wheels) {
        memcpy(p, kb + KB_B, NQ * PR * sizeof(double)); p += NQ * PR;
    }
    memcpy(p, c->consts, c->nconst * sizeof(double)); p += c->nconst;
    memcpy(p, o + R2_0, PP * NQ * sizeof(double)); p += PP * NQ;
    memcpy(p, o + U_0, PP * sizeof(double)); p += PP;
    memcpy(p, o + Z_0, PP * sizeof(double));
#if PR > 0
    if (c->wheels) k_wdyn(din, dout); else
#endif
    k_dyn(din, dout);
}

/* One evaluation of nhmf.simulate.simulate's evaluate() at the state x (layout above)
   and the desired sample row: the plant's k_kin into kb (NK; q̇ = kb[0..N)), the tick
   into o (o_len), the constrained dynamics into dout (v̇ (PP) | τ or F (ntau) | λ (PM) |
   ½ xᵀDx).  0, or 1 where the Python path must take the step (a non-finite value, a
   point outside the chart). */
static int loop_eval_at(Loop *c, const double *x, const double *row, double *kb, double *o,
                        double *dout, const double *tq, const double *tqd);

static int loop_eval(Loop *c, const double *x, const double *row, double *kb, double *o,
                     double *dout)
{
    return loop_eval_at(c, x, row, kb, o, dout, NULL, NULL);
}

/* loop_eval with the tick evaluated at (tq, tqd) instead of the state's (q, q̇) (NULL:
   the state's): the controller on the measured state of nhmf.conditions (its friction
   columns too, with B at tq), the plant at the true one. */
static int loop_eval_at(Loop *c, const double *x, const double *row, double *kb, double *o,
                        double *dout, const double *tq, const double *tqd)
{
    const double *q = x, *v = x + NQ, *lamf = x + NQ + PP + 1, *bh = lamf + PM;
    const double eta = x[NQ + PP];
    double in[NIN], D[NQ * NQ], h[NQ];
    Py_ssize_t j;
    {
        double kin_in[NQ + PP];
        memcpy(kin_in, q, NQ * sizeof(double));
        memcpy(kin_in + NQ, v, PP * sizeof(double));
        k_kin(kin_in, kb);
    }
    for (j = 0; j < NK; j++) if (!isfinite(kb[j])) return 1;
    const double *qdot = kb;
    const double *lq = tq ? tq : q, *lqd = tqd ? tqd : qdot;  /* what the tick sees */
    /* the tick: the generated function, then F, phi, beta_hat_dot by the recursion */
    memcpy(in, lq, NQ * sizeof(double));
    memcpy(in + NQ, lqd, NQ * sizeof(double));
    memcpy(in + 2 * NQ, row, (2 * NCH + 2) * sizeof(double));
    in[2 * NQ + 2 * NCH + 2] = eta;
    memcpy(in + 2 * NQ + 2 * NCH + 3, c->gains, NG * sizeof(double));
#if NA > 0  /* the arm's desired motion (q_a,d, its rate, its acceleration: the row's end) */
    memcpy(in + 2 * NQ + 2 * NCH + 3 + NG, row + 2 * NCH + 2, 3 * NA * sizeof(double));
#endif
    if (pre_core(in, o) != 0) return 1;
#ifdef NFRIC
    double X[NQ * 2 * NFR];
    if (c->tfric && !c->pdmode) {  /* the law's friction columns, at v_r as tree_core has it */
        double vr[NQ], kbm[NK];
        const double *fk = kb;  /* B at the q the tick sees */
        if (tq) {
            double kin_m[NQ + PP];
            memcpy(kin_m, tq, NQ * sizeof(double));
            for (j = 0; j < PP; j++) kin_m[NQ + j] = 0.0;
            k_kin(kin_m, kbm);
            fk = kbm;
        }
        for (j = 0; j < NQ; j++) vr[j] = 0.5 * (o[W1_0 + j] / PHI_VSCALE - o[W2_0 + j]);
        fric_cols(fk, lqd, vr, c->fr[1], X);
    }
    if (c->pdmode) pd_core(o, c->pp);
    else if (tree_core(lq, lqd, o, c->o_len, c->pp, c->npp, c->adaptive ? bh : NULL, c->m, c->nj,
                       c->tfric ? X : NULL, c->tfric ? 2 * NFR : 0) != 0)
        return 1;
#else
    if (c->pdmode) pd_core(o, c->pp);
    else if (tree_core(lq, lqd, o, c->o_len, c->pp, c->npp, c->adaptive ? bh : NULL, c->m, c->nj,
                       NULL, 0) != 0)
        return 1;
#endif
    for (j = NOUT; j < NOUT + NQ; j++) if (!isfinite(o[j])) return 1;
    /* the plant: D, h, then the generated constrained dynamics */
    plant_dh(c->mp, c->njp, q, qdot, c->thp, D, h);
#ifdef NFRIC
    if (c->pfric) {  /* h += F(q, qdot) = Phi_F(q, qdot, qdot) [b; f] */
        fric_cols(kb, qdot, qdot, c->fr[3], X);
        for (j = 0; j < NQ; j++) {
            double acc = 0.0;
            Py_ssize_t i;
            for (i = 0; i < 2 * NFR; i++) acc += X[j * 2 * NFR + i] * c->fr[4 + i];
            h[j] += acc;
        }
    }
#endif
    if (c->sensor && !c->wheels) {  /* lambda_c = (I + K) lambda_d - K lambda_f, exactly */
        for (j = 0; j < PM; j++) {
            double acc = c->IKl[j];
            Py_ssize_t i;
            for (i = 0; i < PM; i++) acc -= c->Kl[j * PM + i] * lamf[i];
            c->consts[j] = acc;
        }
        for (j = PM; j < PM + PM * PM; j++) c->consts[j] = 0.0;
    }
#ifdef NFIMP
    if (c->pfric) {
        /* nhmf.simulate's implicit step of the lagged damper h K (nhmf.friction, "Stiff
           joints"): R^T (D + hK) R vdot = R^T (F - h - D Rdot v), then lambda and V of
           D qddot + h + hK qddot.  The generated dynamics takes the first as D' = D + hK,
           h' = h - hK Rdot v (R^T D' Rdot v cancels the added hK Rdot v), its vdot; the
           second as D, h + hK qddot (whose own vdot is the same fixed point) */
        const double *rdv = kb + NQ + NQ * PP, *R = kb + NQ;
        double K[NQ * NQ], D1[NQ * NQ], h1[NQ], qdd[NQ], vd[PP];
        Py_ssize_t i;
        damp_matrix(kb, qdot, c->fr + 4, c->fr[3], K);
        for (j = 0; j < NQ * NQ; j++) {
            K[j] *= c->dt;
            D1[j] = D[j] + K[j];
        }
        for (j = 0; j < NQ; j++) {
            double acc = 0.0;
            for (i = 0; i < NQ; i++) acc += K[j * NQ + i] * rdv[i];
            h1[j] = h[j] - acc;
        }
        loop_dyn(c, kb, D1, h1, o, dout);
        for (j = 0; j < PP; j++) if (!isfinite(dout[j])) return 1;
        memcpy(vd, dout, PP * sizeof(double));
        for (j = 0; j < NQ; j++) {
            double acc = rdv[j];
            for (i = 0; i < PP; i++) acc += R[j * PP + i] * vd[i];
            qdd[j] = acc;
        }
        for (j = 0; j < NQ; j++) {
            double acc = 0.0;
            for (i = 0; i < NQ; i++) acc += K[j * NQ + i] * qdd[i];
            h1[j] = h[j] + acc;
        }
        loop_dyn(c, kb, D, h1, o, dout);
        memcpy(dout, vd, PP * sizeof(double));
    } else
#endif
    loop_dyn(c, kb, D, h, o, dout);
    for (j = 0; j < PP + c->ntau + PM + 1; j++) if (!isfinite(dout[j])) return 1;
    return 0;
}

/* the derivative of the state x (layout above) after loop_eval: q̇ (N) | v̇ (PP) | η̇ |
   λ̇_f (PM: ω (λ − λ_f) with the sensor loop, else 0) | β̂̇ (l) */
static void loop_rate(const Loop *c, double omega, Py_ssize_t l, const double *x,
                      const double *kb, const double *o, const double *dout, double *dx)
{
    const double *lamf = x + NQ + PP + 1, *lam = dout + PP + c->ntau;
    Py_ssize_t j;
    memcpy(dx, kb, NQ * sizeof(double));
    memcpy(dx + NQ, dout, PP * sizeof(double));
    dx[NQ + PP] = o[ETAD_0];
    for (j = 0; j < PM; j++) dx[NQ + PP + 1 + j] = c->sensor ? sensor_rate(lam[j], lamf[j], omega) : 0.0;
    for (j = 0; j < l; j++) dx[NQ + PP + 1 + PM + j] = o[NOUT + NQ + c->lp + j];
}

/* run(state, rows, rec, k0, count, last, gains, pp, mdl, pmdl, plan[, stages]) -> steps done.
   pp: the robust law's constants (tree_core), or the PD baseline's (K_p, K_d) in pdmode.
   Steps k = k0 … k0 + count − 1 of the loop: rows[i] = (y_d (NCH), u_d1 … (NCH),
   u_d2, its derivative) of step k0 + i; rec a (rows, W) array whose row k receives step
   k's record; at k = last the step is recorded and not advanced.  Without stages (or
   None) each step is semi-implicit Euler; with stages, a (count, 2, ROWLEN) array of
   the samples at t_k + dt/2 and t_k + dt, classical Runge–Kutta (four evaluations, as
   nhmf.simulate's per-step path: the record of the first, β̂ projected after the step).
   Returns the number of steps done: fewer than count when step k0 + done needs the
   Python path (a non-finite value, a point outside the chart, an argument this function
   does not take: then nothing is returned for it and the state is that of its start);
   -1: the arguments are not usable at all. */
static PyObject *run(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 11 && na != 12 && na != 17) {
        PyErr_SetString(PyExc_TypeError, "run() takes 11, 12 or 17 arguments");
        return NULL;
    }
    const long k0 = PyLong_AsLong(a[3]), last = PyLong_AsLong(a[5]);
    long count = PyLong_AsLong(a[4]);
    if ((k0 == -1 || count == -1 || last == -1) && PyErr_Occurred()) {
        PyErr_Clear();
        return PyLong_FromLong(-1);
    }
    double m[SL_MAXLEN], mp[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[8], m, NQ), njp = sl_take(a[9], mp, NQ);
    if (nj < 0 || njp < 0 || k0 < 0 || count < 0) return PyLong_FromLong(-1);
    const Py_ssize_t lfp = 10 * (njp + 1 - (Py_ssize_t)mp[1]);
    Py_buffer bs, br, bc, bg, bp, bl, bt;
    const int rk4 = na >= 12 && a[11] != Py_None;
    const int sampled = na == 17;
    if (sampled && rk4) return PyLong_FromLong(-1);
    if (!take1(a[10], &bl, PLAN_HEAD, PY_SSIZE_T_MAX, 0)) return PyLong_FromLong(-1);
    const double *plan = (const double *)bl.buf;
    const double dt = plan[0], omega = plan[1];  /* [s], [rad/s] */
    const int wheels = plan[2] != 0.0, sensor = plan[3] != 0.0, adaptive = plan[4] != 0.0;
    const int pdmode = plan[7] != 0.0;
    const Py_ssize_t l = (Py_ssize_t)plan[5], W = (Py_ssize_t)plan[6];
    const Py_ssize_t ntau = wheels ? PR : NQ, nconst = wheels ? PR : PM + PM * PM;
    const Py_ssize_t wrec = 3 * NQ + 2 * NCH + 3 + 2 * PP + ntau + PM + 2 + l;
    if (!(plan[5] >= 0.0 && plan[5] <= 4096.0 && (adaptive ? l > 0 : l == 0) && W == wrec
          && bl.len / 8 == PLAN_HEAD + nconst + PM + PM * PM + 2 * l + lfp + PLAN_FRIC
          && (!wheels || PR > 0))) {
        PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    const double *consts0 = plan + PLAN_HEAD, *IKl = consts0 + nconst, *Kl = IKl + PM;
    const double *lo = Kl + PM * PM, *hi = lo + l, *thp = hi + l;
#ifdef NFRIC
    const double *fr = thp + lfp;
    const int tfric = fr[0] != 0.0, pfric = fr[2] != 0.0;
#else
    const double *fr = NULL;
    const int tfric = 0, pfric = 0;
#endif
    const Py_ssize_t nst = NQ + PP + 1 + PM + l;
    if (!take1(a[0], &bs, nst, nst, 1)) { PyBuffer_Release(&bl); return PyLong_FromLong(-1); }
    if (!take2(a[1], &br, count, ROWLEN)) {
        PyBuffer_Release(&bs); PyBuffer_Release(&bl); return PyLong_FromLong(-1);
    }
    if (PyObject_GetBuffer(a[2], &bc, PyBUF_RECORDS) < 0) {
        PyErr_Clear();
        PyBuffer_Release(&br); PyBuffer_Release(&bs); PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    if (bc.ndim != 2 || bc.itemsize != 8 || strcmp(bc.format, "d") != 0 || bc.shape[1] != W
        || bc.strides[1] != 8 || bc.shape[0] < k0 + count || bc.readonly) {
        PyBuffer_Release(&bc); PyBuffer_Release(&br); PyBuffer_Release(&bs);
        PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    if (!take1(a[6], &bg, NG, NG, 0)) {
        PyBuffer_Release(&bc); PyBuffer_Release(&br); PyBuffer_Release(&bs);
        PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    if (!take1(a[7], &bp, 7, PY_SSIZE_T_MAX, 0)) {
        PyBuffer_Release(&bg); PyBuffer_Release(&bc); PyBuffer_Release(&br);
        PyBuffer_Release(&bs); PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    /* the Runge–Kutta samples: C-contiguous (count, 2, ROWLEN) */
    if (rk4 && !takeN(a[11], &bt, count * 2 * ROWLEN, 0)) {
        PyBuffer_Release(&bp); PyBuffer_Release(&bg); PyBuffer_Release(&bc);
        PyBuffer_Release(&br); PyBuffer_Release(&bs); PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    double *st = (double *)bs.buf;
    const double *gains = (const double *)bg.buf, *pp = (const double *)bp.buf;
    const Py_ssize_t npp = bp.len / 8;
    /* the force: pdmode, the PD baseline (pp = its gains K_p, K_d); else the robust law
       (pp: tree_core's constants, which it checks itself: phi and beta_hat_dot have lp
       entries each, and the adaptive law's beta_hat is the state's, l = lp) */
    const Py_ssize_t lp = pdmode ? 0 : ((pp[0] >= 1.0 && pp[0] <= 4096.0) ? (Py_ssize_t)pp[0] : 0);
    if (pdmode ? (npp != 2 * NQ * NQ || adaptive) : (lp == 0 || (adaptive && l != lp))) {
        if (rk4) PyBuffer_Release(&bt);
        PyBuffer_Release(&bp); PyBuffer_Release(&bg); PyBuffer_Release(&bc);
        PyBuffer_Release(&br); PyBuffer_Release(&bs); PyBuffer_Release(&bl);
        return PyLong_FromLong(-1);
    }
    const Py_ssize_t o_len = NOUT + NQ + 2 * lp;
    long i, done = 0;
    Py_ssize_t j;
    double o[o_len > 0 ? o_len : 1], kb[NK], consts[NCMAX];
    double dout[PP + NQ + PM + 1], ain[NQ + PP * NQ + 2 * PP + 1], aout[NQ + PP];
    /* Runge–Kutta: the stage state, the four rates, the stage's own outputs */
    double xs[nst], k1[nst], k2[nst], k3[nst], k4[nst];
    double os[o_len > 0 ? o_len : 1], kbs[NK], douts[PP + NQ + PM + 1];
    Loop c = {m, mp, thp, gains, pp, IKl, Kl, nj, njp, npp, o_len, lp, ntau, nconst,
              wheels, sensor, adaptive, pdmode, consts, fr, tfric, pfric, dt};
    for (j = 0; j < nconst; j++) consts[j] = consts0[j];
    /* nhmf.conditions' sampled loop: cplan = [k_c, d, slots, delta, a, T_c, mask (N)],
       cstate (written) = [have, eta_rate, q_prev (N), v_prev (N), beta_rate (l),
       y (NCH), u (PP), z (PP), V1, R2 (PP N), ring (slots x ntau)], and the draws (rows
       k = 0 ... last; None: off): state noise (2N), force noise (PM), disturbance (N) */
    Py_buffer bcp, bcs, bns, bnf, bdi;
    int has_ns = 0, has_nf = 0, has_di = 0;
    const double *cp = NULL;
    double *cs = NULL;
    Py_ssize_t kc = 1, dly = 0, slots = 0;
    if (sampled) {
        int ok = take1(a[12], &bcp, 6 + NQ, 6 + NQ, 0);
        if (ok) {
            cp = (const double *)bcp.buf;
            kc = (Py_ssize_t)cp[0]; dly = (Py_ssize_t)cp[1]; slots = (Py_ssize_t)cp[2];
            const Py_ssize_t ncs = 2 + 2 * NQ + l + NCH + 2 * PP + 1 + PP * NQ + slots * ntau;
            ok = kc >= 1 && dly >= 0 && slots == dly / kc + 2 && !(adaptive && l == 0);
            if (ok && !take1(a[13], &bcs, ncs, ncs, 1)) ok = 0;
            if (ok) {
                cs = (double *)bcs.buf;
                /* has_*: the buffer is held */
                if (a[14] != Py_None) { has_ns = take2(a[14], &bns, last + 1, 2 * NQ); ok = has_ns; }
                if (ok && a[15] != Py_None) { has_nf = take2(a[15], &bnf, last + 1, PM); ok = has_nf; }
                if (ok && a[16] != Py_None) { has_di = take2(a[16], &bdi, last + 1, NQ); ok = has_di; }
                if (!ok) {
                    if (has_ns) PyBuffer_Release(&bns);
                    if (has_nf) PyBuffer_Release(&bnf);
                    PyBuffer_Release(&bcs);
                }
            }
            if (!ok) PyBuffer_Release(&bcp);
        }
        if (!ok || k0 + count > last + 1) {
            if (ok) {
                if (has_ns) PyBuffer_Release(&bns);
                if (has_nf) PyBuffer_Release(&bnf);
                if (has_di) PyBuffer_Release(&bdi);
                PyBuffer_Release(&bcs); PyBuffer_Release(&bcp);
            }
            PyBuffer_Release(&bp); PyBuffer_Release(&bg); PyBuffer_Release(&bc);
            PyBuffer_Release(&br); PyBuffer_Release(&bs); PyBuffer_Release(&bl);
            return PyLong_FromLong(-1);
        }
    }
    for (i = 0; i < count && sampled; i++) {
        const long k = k0 + i;
        double *q = st, *v = st + NQ, *eta = st + NQ + PP, *lamf = eta + 1, *bh = lamf + PM;
        const double *row = (const double *)((const char *)br.buf + i * br.strides[0]);
        double *rec = (double *)((char *)bc.buf + k * bc.strides[0]);
        double *qprev = cs + 2, *vprev = qprev + NQ, *brate = vprev + NQ, *cy = brate + l;
        double *cu = cy + NCH, *cz = cu + PP, *cV1 = cz + PP, *cR2 = cV1 + 1, *ring = cR2 + PP * NQ;
        const double *mask = cp + 6, delta = cp[3], fa = cp[4], period = cp[5];
        const double *nf = has_nf ? ROW(bnf, k) : NULL;
        if (k % kc == 0) {  /* a tick: the command from what the sensors say */
            double tq[NQ], tqd[NQ];
            {
                double kin_in[NQ + PP];
                memcpy(kin_in, q, NQ * sizeof(double));
                memcpy(kin_in + NQ, v, PP * sizeof(double));
                k_kin(kin_in, kb);  /* the true q̇ */
            }
            for (j = 0; j < NQ; j++) {
                tq[j] = (delta != 0.0 && mask[j] != 0.0) ? quant(q[j], delta) : q[j];
                tqd[j] = (delta == 0.0 || cs[0] == 0.0)
                             ? kb[j] : vel(tq[j], qprev[j], vprev[j], period, fa);
            }
            if (!isfinite(tq[0] + tqd[0])) break;
            memcpy(qprev, tq, NQ * sizeof(double));
            memcpy(vprev, tqd, NQ * sizeof(double));
            cs[0] = 1.0;
            if (has_ns) {
                const double *ns = ROW(bns, k);
                for (j = 0; j < NQ; j++) { tq[j] += ns[j]; tqd[j] += ns[NQ + j]; }
            }
            if (nf && !sensor && !wheels) {  /* lambda_c = lambda_d - K(I+K)^-1 (lambda_free + n) */
                for (j = 0; j < PM; j++) {
                    double acc = consts0[j];
                    Py_ssize_t u;
                    for (u = 0; u < PM; u++) acc -= consts0[PM + j * PM + u] * nf[u];
                    consts[j] = acc;
                }
            }
            const int bad = loop_eval_at(&c, st, row, kb, o, dout, tq, tqd);
            for (j = 0; j < nconst; j++) consts[j] = consts0[j];
            if (bad) break;
            memcpy(ring + ((k / kc) % slots) * ntau, dout + PP, ntau * sizeof(double));
            cs[1] = o[ETAD_0];
            for (j = 0; j < l; j++) brate[j] = o[NOUT + NQ + lp + j];
            memcpy(cy, o + Y_0, NCH * sizeof(double));
            memcpy(cu, o + U_0, PP * sizeof(double)); memcpy(cz, o + Z_0, PP * sizeof(double));
            *cV1 = o[V1_0];
            memcpy(cR2, o + R2_0, PP * NQ * sizeof(double));
        } else {
            double kin_in[NQ + PP];
            memcpy(kin_in, q, NQ * sizeof(double));
            memcpy(kin_in + NQ, v, PP * sizeof(double));
            k_kin(kin_in, kb);
        }
        /* the plant under the newest command that has arrived (none yet: zero) */
        double held[NQ], F[NQ], D[NQ * NQ], h[NQ];
        double din[(PP + 1) * NQ + PM * NQ + NQ * NQ + 2 * NQ + PM + PM * PM + PP * NQ + 2 * PP];
        for (j = 0; j < NK; j++) if (!isfinite(kb[j])) break;
        if (j < NK) break;
        if (k >= dly) memcpy(held, ring + (((k - dly) / kc) % slots) * ntau, ntau * sizeof(double));
        else for (j = 0; j < ntau; j++) held[j] = 0.0;
        for (j = 0; j < NQ; j++) {
            double acc = 0.0;
            Py_ssize_t u;
            if (wheels) for (u = 0; u < PR; u++) acc += kb[KB_B + j * PR + u] * held[u];
            else acc = held[j];
            F[j] = has_di ? acc + ROW(bdi, k)[j] : acc;
        }
        plant_dh(c.mp, c.njp, q, kb, c.thp, D, h);
#ifdef NFRIC
        if (c.pfric) {  /* h += F(q, qdot) = Phi_F(q, qdot, qdot) [b; f], as loop_eval */
            double Xp[NQ * 2 * NFR];
            fric_cols(kb, kb, kb, c.fr[3], Xp);
            for (j = 0; j < NQ; j++) {
                double acc = 0.0;
                Py_ssize_t u;
                for (u = 0; u < 2 * NFR; u++) acc += Xp[j * 2 * NFR + u] * c.fr[4 + u];
                h[j] += acc;
            }
        }
#endif
        {
            double *p = din;
            memcpy(p, kb + NQ, ((PP + 1) * NQ + PM * NQ) * sizeof(double)); p += (PP + 1) * NQ + PM * NQ;
            memcpy(p, D, NQ * NQ * sizeof(double)); p += NQ * NQ;
            memcpy(p, h, NQ * sizeof(double)); p += NQ;
            memcpy(p, F, NQ * sizeof(double)); p += NQ;
            for (j = 0; j < PM + PM * PM; j++) *p++ = 0.0;  /* lambda_c = 0: F as it is */
            memcpy(p, cR2, PP * NQ * sizeof(double)); p += PP * NQ;
            memcpy(p, cu, PP * sizeof(double)); p += PP;
            memcpy(p, cz, PP * sizeof(double));
        }
        k_dyn(din, dout);  /* v̇ (2) | F (N) | λ (PM) | ½ xᵀDx */
        for (j = 0; j < PP + NQ + PM + 1; j++) if (!isfinite(dout[j])) break;
        if (j < PP + NQ + PM + 1) break;
        const double *vdot = dout, *lam = dout + PP + NQ;
        {
            double *p = rec;
            memcpy(p, q, NQ * sizeof(double)); p += 2 * NQ;
            memcpy(p, kb, NQ * sizeof(double)); p += NQ;
            memcpy(p, cy, NCH * sizeof(double)); p += NCH;
            memcpy(p, row, NCH * sizeof(double)); p += NCH;
            memcpy(p, cu, PP * sizeof(double)); p += PP;
            p[0] = row[NCH]; p[1] = row[2 * NCH]; p += 2;
            memcpy(p, cz, PP * sizeof(double)); p += PP;
            *p++ = *eta;
            memcpy(p, held, ntau * sizeof(double)); p += ntau;
            memcpy(p, lam, PM * sizeof(double)); p += PM;
            *p++ = *cV1 + dout[PP + NQ + PM];
            *p++ = *cV1;
            if (l > 0) memcpy(p, bh, l * sizeof(double));
        }
        if (k == last) { done = i + 1; break; }
        double aux_new[PM + (l > 0 ? l : 1)];
        memcpy(ain, q, NQ * sizeof(double));
        memcpy(ain + NQ, kb + NQ, PP * NQ * sizeof(double));
        memcpy(ain + NQ + PP * NQ, v, PP * sizeof(double));
        memcpy(ain + NQ + PP * NQ + PP, vdot, PP * sizeof(double));
        ain[NQ + PP * NQ + 2 * PP] = dt;
        k_advance(ain, aout);
        double eta_new = *eta, total = 0.0;
        for (j = 0; j < PM; j++)
            aux_new[j] = sensor ? lamf[j] + dt * sensor_rate(nf ? lam[j] + nf[j] : lam[j], lamf[j], omega)
                                : lamf[j];
        for (j = 0; j < l; j++) aux_new[PM + j] = bh[j];
        if ((k + 1) % kc == 0) {  /* the end of a controller period: its states advance */
            eta_new = *eta + period * cs[1];
            for (j = 0; j < l; j++) aux_new[PM + j] = box(bh[j] + period * brate[j], lo[j], hi[j]);
        }
        total = eta_new;
        for (j = 0; j < PM + l; j++) total += aux_new[j];
        for (j = 0; j < NQ + PP; j++) total += aout[j];
        for (j = 0; j < ntau; j++) total += held[j];
        if (!isfinite(total)) break;
        memcpy(q, aout, NQ * sizeof(double));
        memcpy(v, aout + NQ, PP * sizeof(double));
        *eta = eta_new;
        memcpy(lamf, aux_new, (PM + l) * sizeof(double));
        done = i + 1;
    }
    if (sampled) {
        if (has_ns) PyBuffer_Release(&bns);
        if (has_nf) PyBuffer_Release(&bnf);
        if (has_di) PyBuffer_Release(&bdi);
        PyBuffer_Release(&bcs); PyBuffer_Release(&bcp);
        count = 0;  /* (the loop below has nothing to do) */
    }
    for (i = 0; i < count; i++) {
        const long k = k0 + i;
        double *q = st, *v = st + NQ, *eta = st + NQ + PP, *lamf = eta + 1, *bh = lamf + PM;
        const double *row = (const double *)((const char *)br.buf + i * br.strides[0]);
        double *rec = (double *)((char *)bc.buf + k * bc.strides[0]);
        if (loop_eval(&c, st, row, kb, o, dout) != 0) break;
        const double *qdot = kb, *vdot = dout, *tau = dout + PP, *lam = dout + PP + ntau;
        /* the record of step k (q_d is the caller's) */
        {
            double *p = rec;
            memcpy(p, q, NQ * sizeof(double)); p += 2 * NQ;
            memcpy(p, qdot, NQ * sizeof(double)); p += NQ;
            memcpy(p, o + Y_0, NCH * sizeof(double)); p += NCH;
            memcpy(p, row, NCH * sizeof(double)); p += NCH;
            memcpy(p, o + U_0, PP * sizeof(double)); p += PP;
            p[0] = row[NCH]; p[1] = row[2 * NCH]; p += 2;
            memcpy(p, o + Z_0, PP * sizeof(double)); p += PP;
            *p++ = *eta;
            memcpy(p, tau, ntau * sizeof(double)); p += ntau;
            memcpy(p, lam, PM * sizeof(double)); p += PM;
            *p++ = o[V1_0] + dout[PP + ntau + PM];
            *p++ = o[V1_0];
            if (l > 0) memcpy(p, bh, l * sizeof(double));
        }
        if (k == last) { done = i + 1; break; }
        double aux_new[PM + (l > 0 ? l : 1)];
        double total;
        if (rk4) {
            /* k1 at the step's start; k2, k3 at t + dt/2; k4 at t + dt (as _rk_stage) */
            const double *half = (const double *)bt.buf + i * 2 * ROWLEN;
            const double *full = half + ROWLEN;
            const double *samples[3] = {half, half, full};
            double *ks[4] = {k1, k2, k3, k4};
            const double cs[3] = {0.5, 0.5, 1.0};
            int bad = 0, s;
            loop_rate(&c, omega, l, st, kb, o, dout, k1);
            for (s = 0; s < 3 && !bad; s++) {
                const double h = cs[s] * dt;
                for (j = 0; j < nst; j++) xs[j] = st[j] + h * ks[s][j];
                if (loop_eval(&c, xs, samples[s], kbs, os, douts) != 0) bad = 1;
                else loop_rate(&c, omega, l, xs, kbs, os, douts, ks[s + 1]);
            }
            if (bad) break;
            total = 0.0;
            for (j = 0; j < nst; j++) {
                xs[j] = st[j] + dt * ((k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]) / 6);
                total += xs[j];
            }
            for (j = 0; j < l; j++)  /* β̂ projected onto the adaptation box */
                xs[NQ + PP + 1 + PM + j] = box(xs[NQ + PP + 1 + PM + j], lo[j], hi[j]);
            for (j = 0; j < ntau + PM; j++) total += tau[j];
            if (!isfinite(total)) break;
            memcpy(st, xs, nst * sizeof(double));
            done = i + 1;
            continue;
        }
        /* the semi-implicit step: the generated advance, then eta, lambda_f, beta_hat */
        memcpy(ain, q, NQ * sizeof(double));
        memcpy(ain + NQ, kb + NQ, PP * NQ * sizeof(double));
        memcpy(ain + NQ + PP * NQ, v, PP * sizeof(double));
        memcpy(ain + NQ + PP * NQ + PP, vdot, PP * sizeof(double));
        ain[NQ + PP * NQ + 2 * PP] = dt;
        k_advance(ain, aout);
        double eta_new = *eta + dt * o[ETAD_0];
        total = eta_new;
        for (j = 0; j < PM; j++) {
            aux_new[j] = sensor ? lamf[j] + dt * sensor_rate(lam[j], lamf[j], omega) : lamf[j];
            total += aux_new[j];
        }
        for (j = 0; j < l; j++) {  /* then projected onto the adaptation box */
            const double b = bh[j] + dt * o[NOUT + NQ + lp + j];
            total += b;
            aux_new[PM + j] = box(b, lo[j], hi[j]);
        }
        for (j = 0; j < NQ + PP; j++) total += aout[j];
        for (j = 0; j < ntau + PM; j++) total += tau[j];
        if (!isfinite(total)) break;
        memcpy(q, aout, NQ * sizeof(double));
        memcpy(v, aout + NQ, PP * sizeof(double));
        *eta = eta_new;
        memcpy(lamf, aux_new, (PM + l) * sizeof(double));
        done = i + 1;
    }
    if (rk4) PyBuffer_Release(&bt);
    PyBuffer_Release(&bp); PyBuffer_Release(&bg); PyBuffer_Release(&bc); PyBuffer_Release(&br);
    PyBuffer_Release(&bs); PyBuffer_Release(&bl);
    return PyLong_FromLong(done);
}
