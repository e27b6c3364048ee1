/* nhmf.native: the O(n) Slotine-Li regressor products (tree recursion).
   Concatenated by nhmf.native._module_source after the #defines of the module being built
   (NQ, NCH, NOUT, ... for the tick); not compiled on its own. */
/* ------------------------------------------------------------------ the Slotine-Li regressor
   by recursion (one pass over the joints, O(n)): for the q, qdot, v_r, a_r of eq. (3)
     u_j = X_j u_p + S_j qdot_j,   w_j = X_j w_p + S_j v_r_j,
     a_j = X_j a_p + S_j a_r_j + (u_j x S_j v_r_j + w_j x S_j qdot_j) / 2,   a_0 = -g,
     Y_j beta_j = I_j a_j + (u_j x* I_j w_j + w_j x* I_j u_j) / 2          (6 x 10),
   the symmetric bilinear form of the Newton-Euler velocity terms, i.e. the Christoffel
   C(q, qdot) v_r (its diagonal is Pinocchio's rnea(q, v, 0) - g), so that
     (Phi^T r)_j = Y_j^T z_j,  z_j = X_j z_p + S_j r_j,
     Phi theta = the joint projections of the forces Y_j theta_j summed towards the root.
   Motions and forces are (linear, angular) in each joint's frame, as Pinocchio's; beta_j
   is Pinocchio's [m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (inertia at the origin).
   mdl = [nj, j0, nv, gravity (linear 3, angular 3),
          per joint j = 1..nj: parent, kind (0 revolute, 1 prismatic), coordinate index,
                               axis (3), placement rotation (9, row-major), translation (3)]
   Bodies j >= j0 carry parameters (columns 10 (j - j0) ...). */
#define SL_HEAD 9
#define SL_JOINT 18
#define SL_MAXJ 64  /* nhmf.native.MAX_TREE_JOINTS */
#define SL_MAXLEN (SL_HEAD + SL_MAXJ * SL_JOINT)

/* nj when m (len doubles) describes a tree of nj joints with nv = nj coordinates (nv < 0:
   whatever m says), else -1.  Callers check a private copy (sl_take), so that no output
   buffer can alias the indices read after the check. */
static Py_ssize_t sl_check(const double *m, Py_ssize_t len, Py_ssize_t nv)
{
    if (len < SL_HEAD || len > SL_MAXLEN) return -1;
    Py_ssize_t k;
    for (k = 0; k < len; k++) if (!isfinite(m[k])) return -1;
    const double nj = m[0], j0 = m[1];
    if (nv < 0) nv = (Py_ssize_t)nj;
    if (!(nj >= 1.0 && nj <= SL_MAXJ && nj == floor(nj) && j0 >= 1.0 && j0 <= nj
          && j0 == floor(j0) && m[2] == nj && m[2] == (double)nv))
        return -1;
    const Py_ssize_t n = (Py_ssize_t)nj;
    if (len != SL_HEAD + n * SL_JOINT) return -1;
    for (k = 0; k < n; k++) {
        const double *J = m + SL_HEAD + k * SL_JOINT;
        if (!(J[0] >= 0.0 && J[0] <= (double)k && J[0] == floor(J[0])
              && (J[1] == 0.0 || J[1] == 1.0)
              && J[2] >= 0.0 && J[2] < (double)nv && J[2] == floor(J[2])))
            return -1;
    }
    return n;
}

/* the description in o (a 1-D float64 buffer) copied to mc (SL_MAXLEN doubles) and
   checked there: nj, or -1 */
static Py_ssize_t sl_take(PyObject *o, double *mc, Py_ssize_t nv)
{
    Py_buffer mb;
    if (!take1(o, &mb, SL_HEAD, SL_MAXLEN, 0)) return -1;
    const Py_ssize_t len = mb.len / 8;
    memcpy(mc, mb.buf, len * sizeof(double));
    PyBuffer_Release(&mb);
    return sl_check(mc, len, nv);
}

static inline void sl_cross(const double *a, const double *b, double *c)
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* child motion of a parent motion x (6) through (R, t): (R^T (x_v - t x x_w), R^T x_w) */
static inline void sl_inv(const double *R, const double *t, const double *x, double *y)
{
    double c[3], d[3];
    sl_cross(t, x + 3, c);
    d[0] = x[0] - c[0]; d[1] = x[1] - c[1]; d[2] = x[2] - c[2];
    int i;
    for (i = 0; i < 3; i++) {
        y[i] = R[i] * d[0] + R[3 + i] * d[1] + R[6 + i] * d[2];
        y[3 + i] = R[i] * x[3] + R[3 + i] * x[4] + R[6 + i] * x[5];
    }
}

/* a joint's force f (6: linear, angular, in its frame) added to its parent's fp, in the
   parent's frame: (R f_v, R f_w + t x R f_v) for the joint's placement (R, t) */
static inline void sl_to_parent(const double *R, const double *t, const double *f, double *fp)
{
    double fl[3], fa[3], c[3];
    int i;
    for (i = 0; i < 3; i++) {
        fl[i] = R[3 * i] * f[0] + R[3 * i + 1] * f[1] + R[3 * i + 2] * f[2];
        fa[i] = R[3 * i] * f[3] + R[3 * i + 1] * f[4] + R[3 * i + 2] * f[5];
    }
    sl_cross(t, fl, c);
    for (i = 0; i < 3; i++) { fp[i] += fl[i]; fp[3 + i] += fa[i] + c[i]; }
}

/* the 6 x 10 matrix (row-major) of beta -> I y, added times s into Y */
static void sl_inertia(const double *y, double s, double *Y)
{
    const double *v = y, *w = y + 3;
    /* m */
    Y[0] += s * v[0]; Y[10] += s * v[1]; Y[20] += s * v[2];
    /* h = m c: linear w x h, angular h x v */
    Y[1] += 0.0;           Y[11] += s * w[2];  Y[21] -= s * w[1];   /* e_x */
    Y[2] -= s * w[2];      Y[12] += 0.0;       Y[22] += s * w[0];   /* e_y */
    Y[3] += s * w[1];      Y[13] -= s * w[0];  Y[23] += 0.0;        /* e_z */
    Y[31] += 0.0;          Y[41] -= s * v[2];  Y[51] += s * v[1];
    Y[32] += s * v[2];     Y[42] += 0.0;       Y[52] -= s * v[0];
    Y[33] -= s * v[1];     Y[43] += s * v[0];  Y[53] += 0.0;
    /* I = (xx, xy, yy, xz, yz, zz): angular I w */
    Y[34] += s * w[0];
    Y[35] += s * w[1]; Y[45] += s * w[0];
    Y[46] += s * w[1];
    Y[37] += s * w[2]; Y[57] += s * w[0];
    Y[48] += s * w[2]; Y[58] += s * w[1];
    Y[59] += s * w[2];
}

/* the 6 x 10 matrix of beta -> x x* (I y), added times s into Y */
static void sl_bias(const double *x, const double *y, double s, double *Y)
{
    double F[60];
    memset(F, 0, sizeof F);
    sl_inertia(y, 1.0, F);
    const double *xv = x, *xw = x + 3;
    int k;
    for (k = 0; k < 10; k++) {
        const double fl[3] = {F[k], F[10 + k], F[20 + k]}, fa[3] = {F[30 + k], F[40 + k], F[50 + k]};
        double a[3], b[3], c[3];
        sl_cross(xw, fl, a);
        sl_cross(xv, fl, b);
        sl_cross(xw, fa, c);
        Y[k] += s * a[0]; Y[10 + k] += s * a[1]; Y[20 + k] += s * a[2];
        Y[30 + k] += s * (b[0] + c[0]); Y[40 + k] += s * (b[1] + c[1]); Y[50 + k] += s * (b[2] + c[2]);
    }
}

/* forward pass: each joint's (R, t) in its parent and, for bodies j >= j0, Y_j (6 x 10) */
static void sl_forward(const double *m, Py_ssize_t nj, const double *q, const double *qd,
                       const double *vr, const double *ar, double *Rs, double *ts, double *Ys)
{
    double u[nj][6], w[nj][6], acc[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i;
    for (j = 0; j < nj; j++) {
        const double *J = m + SL_HEAD + j * SL_JOINT, *ax = J + 3, *P = J + 6, *pt = J + 15;
        const Py_ssize_t par = (Py_ssize_t)J[0], c = (Py_ssize_t)J[2];
        double *R = Rs + 9 * j, *t = ts + 3 * j;
        const double x = q[c];
        if (J[1] == 0.0) {  /* revolute about ax: R = P exp([ax] x), t = pt */
            const double cs = cos(x), sn = sin(x), v = 1.0 - cs;
            const double E[9] = {
                cs + v * ax[0] * ax[0], v * ax[0] * ax[1] - sn * ax[2], v * ax[0] * ax[2] + sn * ax[1],
                v * ax[0] * ax[1] + sn * ax[2], cs + v * ax[1] * ax[1], v * ax[1] * ax[2] - sn * ax[0],
                v * ax[0] * ax[2] - sn * ax[1], v * ax[1] * ax[2] + sn * ax[0], cs + v * ax[2] * ax[2]};
            int r, k;
            for (r = 0; r < 3; r++)
                for (k = 0; k < 3; k++)
                    R[3 * r + k] = P[3 * r] * E[k] + P[3 * r + 1] * E[3 + k] + P[3 * r + 2] * E[6 + k];
            for (r = 0; r < 3; r++) t[r] = pt[r];
        } else {  /* prismatic along ax: R = P, t = pt + P ax x */
            int r;
            for (r = 0; r < 9; r++) R[r] = P[r];
            for (r = 0; r < 3; r++)
                t[r] = pt[r] + (P[3 * r] * ax[0] + P[3 * r + 1] * ax[1] + P[3 * r + 2] * ax[2]) * x;
        }
        double S[6] = {0, 0, 0, 0, 0, 0};
        for (i = 0; i < 3; i++) S[J[1] == 0.0 ? 3 + i : i] = ax[i];
        if (par == 0) {
            for (i = 0; i < 6; i++) u[j][i] = w[j][i] = 0.0;
            const double g[6] = {-m[3], -m[4], -m[5], -m[6], -m[7], -m[8]};
            sl_inv(R, t, g, acc[j]);
        } else {
            sl_inv(R, t, u[par - 1], u[j]);
            sl_inv(R, t, w[par - 1], w[j]);
            sl_inv(R, t, acc[par - 1], acc[j]);
        }
        for (i = 0; i < 6; i++) {
            u[j][i] += S[i] * qd[c];
            w[j][i] += S[i] * vr[c];
            acc[j][i] += S[i] * ar[c];
        }
        /* (u x S vr + w x S qd) / 2: motion cross (a_w x b_v + a_v x b_w, a_w x b_w) */
        double sv[6], sq[6], c1[3], c2[3];
        for (i = 0; i < 6; i++) { sv[i] = S[i] * vr[c]; sq[i] = S[i] * qd[c]; }
        sl_cross(u[j] + 3, sv, c1); sl_cross(u[j], sv + 3, c2);
        for (i = 0; i < 3; i++) acc[j][i] += 0.5 * (c1[i] + c2[i]);
        sl_cross(w[j] + 3, sq, c1); sl_cross(w[j], sq + 3, c2);
        for (i = 0; i < 3; i++) acc[j][i] += 0.5 * (c1[i] + c2[i]);
        sl_cross(u[j] + 3, sv + 3, c1); sl_cross(w[j] + 3, sq + 3, c2);
        for (i = 0; i < 3; i++) acc[j][3 + i] += 0.5 * (c1[i] + c2[i]);
        if (j + 1 >= j0) {
            double *Y = Ys + 60 * (j + 1 - j0);
            memset(Y, 0, 60 * sizeof(double));
            sl_inertia(acc[j], 1.0, Y);
            sl_bias(u[j], w[j], 0.5, Y);
            sl_bias(w[j], u[j], 0.5, Y);
        }
    }
}

/* (Phi^T r) (10 (nj - j0 + 1)) */
static void sl_transpose(const double *m, Py_ssize_t nj, const double *Rs, const double *ts,
                         const double *Ys, const double *r, double *out)
{
    double z[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i, k;
    for (j = 0; j < nj; j++) {
        const double *J = m + SL_HEAD + j * SL_JOINT;
        const Py_ssize_t par = (Py_ssize_t)J[0];
        const double rc = r[(Py_ssize_t)J[2]];
        if (par == 0) for (i = 0; i < 6; i++) z[j][i] = 0.0;
        else sl_inv(Rs + 9 * j, ts + 3 * j, z[par - 1], z[j]);
        for (i = 0; i < 3; i++) z[j][J[1] == 0.0 ? 3 + i : i] += J[3 + i] * rc;
        if (j + 1 >= j0) {
            const double *Y = Ys + 60 * (j + 1 - j0);
            double *o = out + 10 * (j + 1 - j0);
            for (k = 0; k < 10; k++) {
                double s = 0.0;
                for (i = 0; i < 6; i++) s += Y[10 * i + k] * z[j][i];
                o[k] = s;
            }
        }
    }
}

/* Phi theta (nv): theta holds 10 (nj - j0 + 1) parameters */
static void sl_apply(const double *m, Py_ssize_t nj, Py_ssize_t nv, const double *Rs,
                     const double *ts, const double *Ys, const double *theta, double *tau)
{
    double f[nj][6];
    const Py_ssize_t j0 = (Py_ssize_t)m[1];
    Py_ssize_t j;
    int i, k;
    for (j = 0; j < nv; j++) tau[j] = 0.0;
    for (j = 0; j < nj; j++) {
        for (i = 0; i < 6; i++) f[j][i] = 0.0;
        if (j + 1 >= j0) {
            const double *Y = Ys + 60 * (j + 1 - j0), *th = theta + 10 * (j + 1 - j0);
            for (i = 0; i < 6; i++) {
                double s = 0.0;
                for (k = 0; k < 10; k++) s += Y[10 * i + k] * th[k];
                f[j][i] = s;
            }
        }
    }
    for (j = nj - 1; j >= 0; j--) {
        const double *J = m + SL_HEAD + j * SL_JOINT, *ax = J + 3;
        const double *fj = f[j] + (J[1] == 0.0 ? 3 : 0);
        tau[(Py_ssize_t)J[2]] += ax[0] * fj[0] + ax[1] * fj[1] + ax[2] * fj[2];
        const Py_ssize_t par = (Py_ssize_t)J[0];
        if (par > 0) sl_to_parent(Rs + 9 * j, ts + 3 * j, f[j], f[par - 1]);
    }
}

/* products(q, qdot, v_r, a_r, r, theta, mdl, out) -> 0 | 1:
   out = (Phi^T r (10 nb), Phi theta (nv)), q the world coordinates (angles, not cos/sin) */
static PyObject *products(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 8) { PyErr_SetString(PyExc_TypeError, "products() takes 8 arguments"); return NULL; }
    Py_buffer b[7];
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[6], m, -1);
    if (nj < 0) return PyLong_FromLong(1);
    const Py_ssize_t nv = nj, lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    const Py_ssize_t sizes[7] = {nv, nv, nv, nv, nv, lf, lf + nv};
    PyObject *objs[7] = {a[0], a[1], a[2], a[3], a[4], a[5], a[7]};
    int k;
    for (k = 0; k < 7; k++) {
        if (!take1(objs[k], &b[k], sizes[k], sizes[k], k == 6)) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf];
    double *out = (double *)b[6].buf;
    sl_forward(m, nj, b[0].buf, b[1].buf, b[2].buf, b[3].buf, Rs, ts, Ys);
    sl_transpose(m, nj, Rs, ts, Ys, b[4].buf, out);
    sl_apply(m, nj, nv, Rs, ts, Ys, b[5].buf, out + lf);
    for (k = 0; k < 7; k++) PyBuffer_Release(&b[k]);
    return PyLong_FromLong(0);
}

/* regressor(q, qdot, v_r, a_r, mdl, out) -> 0 | 1: out = Phi (nv x 10 nb, row-major) */
static PyObject *regressor(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 6) { PyErr_SetString(PyExc_TypeError, "regressor() takes 6 arguments"); return NULL; }
    Py_buffer b[5];
    double m[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[4], m, -1);
    if (nj < 0) return PyLong_FromLong(1);
    const Py_ssize_t nv = nj, lf = 10 * (nj + 1 - (Py_ssize_t)m[1]);
    int k;
    for (k = 0; k < 5; k++) {
        const int ok = k < 4 ? take1(a[k], &b[k], nv, nv, 0) : takeN(a[5], &b[k], nv * lf, 1);
        if (!ok) {
            while (k--) PyBuffer_Release(&b[k]);
            return PyLong_FromLong(1);
        }
    }
    double Rs[9 * nj], ts[3 * nj], Ys[6 * lf], e[nv];
    double *out = (double *)b[4].buf;
    sl_forward(m, nj, b[0].buf, b[1].buf, b[2].buf, b[3].buf, Rs, ts, Ys);
    Py_ssize_t i;
    for (i = 0; i < nv; i++) e[i] = 0.0;
    for (i = 0; i < nv; i++) {  /* row i = (Phi^T e_i)^T */
        e[i] = 1.0;
        sl_transpose(m, nj, Rs, ts, Ys, e, out + i * lf);
        e[i] = 0.0;
    }
    for (k = 0; k < 5; k++) PyBuffer_Release(&b[k]);
    return PyLong_FromLong(0);
}
