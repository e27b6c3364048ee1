/* nhmf.native: the tick's drivers around the generated kernel k_tick.
   Concatenated by nhmf.native._module_source after the #defines of the module being built
   (NQ, NCH, NOUT, ... for the tick); not compiled on its own. */
/* the generated function on in = (q, qdot, y_d, u_d1 (NCH), u_d2 (2), eta, gains) into
   o[0..NOUT): 0, or 2 when an output is not finite or the point is outside the chart */
static int pre_core(const double *in, double *o)
{
    int k, status = 0;
    k_tick(in, o);
    for (k = 0; k < NOUT; k++) if (!isfinite(o[k])) status = 2;
    for (k = 0; k < NCHART; k++) if (!(o[CHART0 + k] > 0.0)) status = 2;
    return status;
}

/* the generated function of a[0..7] = (q, qdot, y_d, u_d1, u_d2, eta, gains, o) into o,
   Pinocchio's q by qmap (see pre), q and qdot copied to qc (2 NQ doubles) when not NULL;
   the status of pre */
static int run_pre(PyObject *const *a, PyObject *qmap, double *qc)
{
#if NA > 0
    /* a mobile manipulator's tick takes the arm's desired motion too: only the closed
       loop (csrc/loop.c) calls it; the per-step tick is the Python reference path */
    (void)a; (void)qmap; (void)qc;
    return 1;
#endif
    Py_buffer b[7];
    const Py_ssize_t lo[7] = {NQ, NQ, NCH, NCH, 2, NCH + 2, NOUT};
    const Py_ssize_t hi[7] = {NQ, NQ, NCH, PY_SSIZE_T_MAX, PY_SSIZE_T_MAX, NCH + 2,
                              PY_SSIZE_T_MAX};
    PyObject *objs[7] = {a[0], a[1], a[2], a[3], a[4], a[6], a[7]};
    int k;
    for (k = 0; k < 7; k++) {
        if (!take1(objs[k], &b[k], lo[k], hi[k], k == 6)) {
            while (k--) PyBuffer_Release(&b[k]);
            return 1;
        }
    }
    double eta = PyFloat_AsDouble(a[5]);
    if (eta == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
        return 1;
    }
    double in[NIN];
    double *o = (double *)b[6].buf;
    memcpy(in, b[0].buf, NQ * sizeof(double));
    memcpy(in + NQ, b[1].buf, NQ * sizeof(double));
    memcpy(in + 2 * NQ, b[2].buf, NCH * sizeof(double));
    memcpy(in + 2 * NQ + NCH, b[3].buf, NCH * sizeof(double));
    memcpy(in + 2 * NQ + 2 * NCH, b[4].buf, 2 * sizeof(double));
    in[2 * NQ + 2 * NCH + 2] = eta;
    memcpy(in + 2 * NQ + 2 * NCH + 3, b[5].buf, (NCH + 2) * sizeof(double));
    int status = pre_core(in, o);
    if (qc != NULL) memcpy(qc, in, 2 * NQ * sizeof(double));
    if (qmap != Py_None) {
        Py_buffer mb;
        const double *q = (const double *)b[0].buf;
        const Py_ssize_t no = b[6].len / 8;
        if (!take1(qmap, &mb, 2, PY_SSIZE_T_MAX, 0)) {
            status = 1;
        } else {
            const double *m = (const double *)mb.buf;
            /* checked as doubles first (NaN fails every comparison), then cast */
            if (!(m[0] >= 0.0 && m[0] <= (double)no && m[1] >= (double)NOUT
                  && m[1] <= (double)no - m[0] && m[0] == floor(m[0]) && m[1] == floor(m[1]))) {
                status = 1;
            } else {
                const Py_ssize_t nq = (Py_ssize_t)m[0], off = (Py_ssize_t)m[1];
                if (mb.len / 8 != 2 + 2 * nq) status = 1;
                for (k = 0; status != 1 && k < nq; k++) {
                    const double kd = m[2 + 2 * k], wd = m[3 + 2 * k];
                    if (!((kd == 0.0 || kd == 1.0 || kd == 2.0) && wd >= 0.0 && wd < NQ
                          && wd == floor(wd))) {
                        status = 1;
                        break;
                    }
                    const Py_ssize_t w = (Py_ssize_t)wd;
                    o[off + k] = kd == 0.0 ? q[w] : (kd == 1.0 ? cos(q[w]) : sin(q[w]));
                }
            }
            PyBuffer_Release(&mb);
        }
    }
    for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
    return status;
}

/* pre(q, qdot, y_d, u_d1, u_d2, eta, gains, o, qmap) -> 0 | 1 (inputs) | 2 (result).
   qmap: None, or (nq, offset, (kind, index) * nq): Pinocchio's q written into
   o[offset:offset + nq], entry i = q[index] (kind 0), cos q[index] (1), sin q[index] (2) */
static PyObject *pre(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 9) { PyErr_SetString(PyExc_TypeError, "pre() takes 9 arguments"); return NULL; }
    return PyLong_FromLong(run_pre(a, a[8], NULL));
}

/* phi of (16) from w (l) and the parameters theta the force uses: beta_hat (adaptive),
   beta0 + phi, or phi */
static void law_theta(const double *wv, Py_ssize_t l, double rho, double eps, int adaptive,
                      int hasb0, const double *beta_hat, const double *beta0, double *phi,
                      double *th)
{
    Py_ssize_t j;
    double nw = 0.0;
    for (j = 0; j < l; j++) nw += wv[j] * wv[j];
    nw = sqrt(nw);
    for (j = 0; j < l; j++) {  /* k_phi: nhmf.controller.robust_term, printed by sympy */
        const double arg[4] = {wv[j], nw, rho, eps};
        if (nw + eps > 0.0) k_phi(arg, phi + j); else phi[j] = 0.0;
    }
    for (j = 0; j < l; j++) th[j] = adaptive ? beta_hat[j] : (hasb0 ? beta0[j] + phi[j] : phi[j]);
}

/* F = Phi1 theta (Fa) + frest - K_e r (K_e: NULL for a scalar gain, already in frest) and
   beta_hat_dot = -Gamma w (Gamma NULL: zeros, the robust law) */
static void law_finish(const double *Fa, const double *fr, const double *Ke, const double *r,
                       const double *Gam, const double *wv, Py_ssize_t l, double *F, double *bhd)
{
    Py_ssize_t i, j, k;
    for (i = 0; i < NQ; i++) F[i] = Fa[i] + fr[i];
    if (Ke != NULL)
        for (i = 0; i < NQ; i++) {
            double acc = 0.0;
            for (k = 0; k < NQ; k++) acc += Ke[i * NQ + k] * r[k];
            F[i] -= acc;
        }
    for (j = 0; j < l; j++) {
        double acc = 0.0;
        if (Gam != NULL) for (k = 0; k < l; k++) acc += Gam[j * l + k] * wv[k];
        bhd[j] = -acc;
    }
}

/* post(Y1, Y2, o, pp, theta) -> 0 | 1; writes F, phi, beta_hat_dot after the kernel's outputs.
   pp = [ncy, c0, l, basis, adaptive, has_beta0, ke_matrix, rho, eps, W1, W2,
         P1 (ncy x l), P2 (ncy x l) | -, beta0 (l) | -, Gamma (l x l) | -, K_e (NQ x NQ) | -] */
static PyObject *post(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 5) { PyErr_SetString(PyExc_TypeError, "post() takes 5 arguments"); return NULL; }
    Py_buffer pb, y1, y2, ob, tb;
    if (!take1(a[3], &pb, 11, PY_SSIZE_T_MAX, 0)) return PyLong_FromLong(1);
    const double *p = (const double *)pb.buf;
    const Py_ssize_t ncy = (Py_ssize_t)p[0], c0 = (Py_ssize_t)p[1], l = (Py_ssize_t)p[2];
    const int basis = p[3] != 0.0, adaptive = p[4] != 0.0, hasb0 = p[5] != 0.0, kem = p[6] != 0.0;
    const double rho = p[7], eps = p[8], wa = p[9], wb = p[10];
    const double *P1 = p + 11, *P2 = P1 + (basis ? ncy * l : 0);
    const double *beta0 = P2 + (basis ? ncy * l : 0);
    const double *Gam = beta0 + (hasb0 ? l : 0);
    const double *Ke = Gam + (adaptive ? l * l : 0);
    const Py_ssize_t need = (Ke - p) + (kem ? NQ * NQ : 0);
    /* the stack arrays below stay small (≤ 4 ncy + 2 l + NQ l doubles, under 0.5 MB);
       larger models take the Python path */
    if (pb.len / 8 != need || l <= 0 || ncy <= 0 || c0 < 0 || (!basis && c0 + l > ncy)
        || ncy > 4096 || l > 4096 || NQ * l > 32768) {
        PyBuffer_Release(&pb);
        return PyLong_FromLong(1);
    }
    if (!take2(a[0], &y1, NQ, ncy)) { PyBuffer_Release(&pb); return PyLong_FromLong(1); }
    if (!take2(a[1], &y2, NQ, ncy)) {
        PyBuffer_Release(&y1); PyBuffer_Release(&pb); return PyLong_FromLong(1);
    }
    if (!take1(a[2], &ob, NOUT + NQ + 2 * l, PY_SSIZE_T_MAX, 1)) {
        PyBuffer_Release(&y2); PyBuffer_Release(&y1); PyBuffer_Release(&pb);
        return PyLong_FromLong(1);
    }
    const double *theta = NULL;
    if (adaptive) {
        if (!take1(a[4], &tb, l, l, 0)) {
            PyBuffer_Release(&ob); PyBuffer_Release(&y2); PyBuffer_Release(&y1);
            PyBuffer_Release(&pb);
            return PyLong_FromLong(1);
        }
        theta = (const double *)tb.buf;
    }
    double *o = (double *)ob.buf;
    const double *r = o + R2UT_0, *fr = o + FREST_0;
    double *F = o + NOUT, *phi = F + NQ, *bhd = phi + l;
    double wv[l], th[l];
    Py_ssize_t i, j, k;
    /* loops are ordered so that no long chain of dependent additions appears (without
       fast-math the compiler keeps every sum's order): sums over the NQ rows run in
       NQ independent accumulators */
    double Fa[NQ];
    for (i = 0; i < NQ; i++) Fa[i] = 0.0;
    if (!basis) {  /* Phi1 = wa Y1[:, c0:c0+l] - wb Y2[:, c0:c0+l], w = Phi1^T r */
        double PhT[NQ * l];  /* Phi1 transposed: column j at PhT + j NQ */
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i) + c0, *a2 = ROW(y2, i) + c0;
            for (j = 0; j < l; j++) {
                const double v = wa * a1[j] - wb * a2[j];
                PhT[j * NQ + i] = v;
                wv[j] += r[i] * v;
            }
        }
        law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
        for (j = 0; j < l; j++) {
            const double *col = PhT + j * NQ, t = th[j];
            for (i = 0; i < NQ; i++) Fa[i] += col[i] * t;
        }
    } else {  /* Phi1 = Y1 P1 - Y2 P2 (weights folded into P), never formed */
        double ya[ncy], yb[ncy], ca[ncy], cb[ncy];
        for (k = 0; k < ncy; k++) ya[k] = yb[k] = 0.0;
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i), *a2 = ROW(y2, i);
            for (k = 0; k < ncy; k++) { ya[k] += r[i] * a1[k]; yb[k] += r[i] * a2[k]; }
        }
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (k = 0; k < ncy; k++) {
            const double *p1 = P1 + k * l, *p2 = P2 + k * l;
            for (j = 0; j < l; j++) wv[j] += p1[j] * ya[k] - p2[j] * yb[k];
        }
        law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
        for (k = 0; k < ncy; k++) {
            const double *p1 = P1 + k * l, *p2 = P2 + k * l;
            double sa = 0.0, sb = 0.0;
            for (j = 0; j < l; j++) { sa += p1[j] * th[j]; sb += p2[j] * th[j]; }
            ca[k] = sa; cb[k] = sb;
        }
        for (i = 0; i < NQ; i++) {
            const double *a1 = ROW(y1, i), *a2 = ROW(y2, i);
            double acc[4] = {0.0, 0.0, 0.0, 0.0};
            for (k = 0; k + 4 <= ncy; k += 4)
                for (j = 0; j < 4; j++) acc[j] += a1[k + j] * ca[k + j] - a2[k + j] * cb[k + j];
            for (; k < ncy; k++) acc[0] += a1[k] * ca[k] - a2[k] * cb[k];
            Fa[i] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        }
    }
    law_finish(Fa, fr, kem ? Ke : NULL, r, adaptive ? Gam : NULL, wv, l, F, bhd);
    if (adaptive) PyBuffer_Release(&tb);
    PyBuffer_Release(&ob); PyBuffer_Release(&y2); PyBuffer_Release(&y1); PyBuffer_Release(&pb);
    return PyLong_FromLong(0);
}


/* the PD baseline's F into o[NOUT..NOUT+NQ) after the kernel's outputs;
   K = (K_p (NQ x NQ), K_d (NQ x NQ)), row-major */
static void pd_core(double *o, const double *K)
{
    /* k_pd: nhmf.baselines.pd_force, printed by sympy; its input (R2, u, z, zdot, K) */
    double in[PP * NQ + 3 * PP + 2 * NQ * NQ];
    memcpy(in, o + R2_0, PP * NQ * sizeof(double));
    memcpy(in + PP * NQ, o + U_0, PP * sizeof(double));
    memcpy(in + PP * NQ + PP, o + Z_0, PP * sizeof(double));
    memcpy(in + PP * NQ + 2 * PP, o + ZD_0, PP * sizeof(double));
    memcpy(in + PP * NQ + 3 * PP, K, 2 * NQ * NQ * sizeof(double));
    k_pd(in, o + NOUT);
}

/* pd(o, K) -> 0 | 1: pd_core on Python buffers */
static PyObject *pd(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 2) { PyErr_SetString(PyExc_TypeError, "pd() takes 2 arguments"); return NULL; }
    Py_buffer ob, kb;
    if (!take1(a[0], &ob, NOUT + NQ, PY_SSIZE_T_MAX, 1)) return PyLong_FromLong(1);
    if (!take1(a[1], &kb, 2 * NQ * NQ, 2 * NQ * NQ, 0)) {
        PyBuffer_Release(&ob);
        return PyLong_FromLong(1);
    }
    pd_core((double *)ob.buf, (const double *)kb.buf);
    PyBuffer_Release(&kb);
    PyBuffer_Release(&ob);
    return PyLong_FromLong(0);
}

/* F, phi and beta_hat_dot (what post writes) from the regressor products by the recursion
   of _TREE, after pre_core filled o (o_len doubles); q, qd: q and qdot; m: a checked tree
   description of nj joints (sl_take); p (np doubles) = [l, basis, adaptive, has_beta0,
   ke_matrix, rho, eps, P (lf x l) | -, beta0 (l) | -, Gamma (l x l) | -, K_e (NQ x NQ) | -],
   lf = 10 (bodies) + nx the width of the full regressor, Phi1 = Phi P (basis = 2: a
   diagonal P, l = lf, given by its diagonal (lf)); theta: beta_hat (l)
   of the adaptive law (else unused); X (NQ x nx, row-major; NULL when nx = 0): columns
   appended to the recursion's (the joint friction's, nhmf.friction).  0, 1 (p or o
   unusable) or 2 (a non-finite result) */
static int tree_core(const double *q, const double *qd, double *o, Py_ssize_t o_len,
                     const double *p, Py_ssize_t np, const double *theta, const double *m,
                     Py_ssize_t nj, const double *X, Py_ssize_t nx)
{
    const Py_ssize_t lt = 10 * (nj + 1 - (Py_ssize_t)m[1]), lf = lt + nx;
    if (np < 7 || !(p[0] >= 1.0 && p[0] <= (double)lf && p[0] == floor(p[0]))) return 1;
    const Py_ssize_t l = (Py_ssize_t)p[0];
    const int basis = p[1] != 0.0, adaptive = p[2] != 0.0, hasb0 = p[3] != 0.0, kem = p[4] != 0.0;
    const int diag = p[1] == 2.0;  /* P diagonal: its lf entries (the same products) */
    const double rho = p[5], eps = p[6];
    const Py_ssize_t oP = 7, ob0 = oP + (basis ? (diag ? lf : lf * l) : 0), oG = ob0 + (hasb0 ? l : 0);
    const Py_ssize_t oK = oG + (adaptive ? l * l : 0), need = oK + (kem ? NQ * NQ : 0);
    if (np != need || ((!basis || diag) && l != lf) || o_len < NOUT + NQ + 2 * l) return 1;
    const double *P = p + oP, *beta0 = p + ob0, *Gam = p + oG, *Ke = p + oK;
    const double *r = o + R2UT_0, *fr = o + FREST_0;
    double *F = o + NOUT, *phi = F + NQ, *bhd = phi + l;
    double vr[NQ], ar[NQ], Fa[NQ];
    Py_ssize_t i, j, k;
    for (i = 0; i < NQ; i++) {  /* v_r and a_r back from the two passes' arguments */
        vr[i] = 0.5 * (o[W1_0 + i] / PHI_VSCALE - o[W2_0 + i]);
        ar[i] = o[A1_0 + i] / PHI_ASCALE;
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lt], wf[lf], wv[l], th[l], thf[lf];
    sl_forward(m, nj, q, qd, vr, ar, Rs, ts, Ys);
    sl_transpose(m, nj, Rs, ts, Ys, r, wf);  /* w = Phi1^T r = P^T (Phi^T r) */
    for (k = 0; k < nx; k++) {
        double acc = 0.0;
        for (i = 0; i < NQ; i++) acc += X[i * nx + k] * r[i];
        wf[lt + k] = acc;
    }
    if (diag) {
        for (j = 0; j < l; j++) wv[j] = P[j] * wf[j];
    } else if (basis) {
        for (j = 0; j < l; j++) wv[j] = 0.0;
        for (k = 0; k < lf; k++)
            for (j = 0; j < l; j++) wv[j] += P[k * l + j] * wf[k];
    } else {
        for (j = 0; j < l; j++) wv[j] = wf[j];
    }
    law_theta(wv, l, rho, eps, adaptive, hasb0, theta, beta0, phi, th);
    if (diag) {
        for (k = 0; k < lf; k++) thf[k] = P[k] * th[k];
    } else if (basis) {
        for (k = 0; k < lf; k++) {
            double s = 0.0;
            for (j = 0; j < l; j++) s += P[k * l + j] * th[j];
            thf[k] = s;
        }
    } else {
        for (j = 0; j < l; j++) thf[j] = th[j];
    }
    sl_apply(m, nj, NQ, Rs, ts, Ys, thf, Fa);  /* Phi1 theta = Phi (P theta) */
    for (i = 0; i < NQ; i++)
        for (k = 0; k < nx; k++) Fa[i] += X[i * nx + k] * thf[lt + k];
    law_finish(Fa, fr, kem ? Ke : NULL, r, adaptive ? Gam : NULL, wv, l, F, bhd);
    /* a non-finite result (e.g. a NaN in beta_hat) goes to the Python path: there, as a
       matrix product, it reaches every entry of F */
    for (i = 0; i < NQ + 2 * l; i++) if (!isfinite(F[i])) return 2;
    return 0;
}

/* tree_core on Python buffers: oa (o), pa (p), ta (theta, read when adaptive), ma (m) */
static int tree_post(const double *q, const double *qd, PyObject *oa, PyObject *pa, PyObject *ta,
                     PyObject *ma)
{
    Py_buffer pb, ob, tb;
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(ma, m, NQ);
    if (nj < 0) return 1;
    if (!take1(pa, &pb, 7, PY_SSIZE_T_MAX, 0)) return 1;
    const double *p = (const double *)pb.buf;
    const Py_ssize_t np = pb.len / 8;
    const Py_ssize_t l = (p[0] >= 1.0 && p[0] <= 4096.0) ? (Py_ssize_t)p[0] : 1;
    if (!take1(oa, &ob, NOUT + NQ + 2, PY_SSIZE_T_MAX, 1)) {
        PyBuffer_Release(&pb); return 1;
    }
    const double *theta = NULL;
    const int adaptive = p[2] != 0.0;
    if (adaptive) {
        if (!take1(ta, &tb, l, l, 0)) {
            PyBuffer_Release(&ob); PyBuffer_Release(&pb); return 1;
        }
        theta = (const double *)tb.buf;
    }
    const int status = tree_core(q, qd, (double *)ob.buf, ob.len / 8, p, np, theta, m, nj, NULL, 0);
    if (adaptive) PyBuffer_Release(&tb);
    PyBuffer_Release(&ob); PyBuffer_Release(&pb);
    return status;
}

/* tick(q, qdot, y_d, u_d1, u_d2, eta, gains, o, pp, theta, mdl) -> 0 | 1 | 2: pre, then
   tree_post: the whole tick in one call, no Pinocchio call */
static PyObject *tick(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 11) { PyErr_SetString(PyExc_TypeError, "tick() takes 11 arguments"); return NULL; }
    double qq[2 * NQ];
    int status = run_pre(a, Py_None, qq);
    if (status == 0) status = tree_post(qq, qq + NQ, a[7], a[8], a[9], a[10]);
    return PyLong_FromLong(status);
}
