/* nhmf.native: nhmf.plants.mujoco's closed loop with MuJoCo's stepping called from C.
   Concatenated by nhmf.native.mujoco_loop_source after the closed loop's sources (the
   tick: k_tick, the recursion tree.c, tick.c; the plant's k_kin; loop.c), compiled
   with MuJoCo's headers (the mujoco wheel's include/ folder) on the include path.
   MuJoCo's functions are called through the addresses the caller passes (read from the
   libmujoco the Python bindings loaded), so the module links against nothing and reads
   the bindings' own mjModel / mjData.

   Nothing here is a law or a new equation: each control step is
   nhmf.plants.mujoco.loop's per-step body in the same order: the state from mjData as
   MujocoPlant.state reads it, the compiled tick (tick.c), R and B from the generated
   k_kin, tau = (R^T B)^-1 R^T F (nhmf.simulate.wheel_torques' square case), the clip at
   the torque limits, V = V1 + 1/2 x^T D x with D x by the recursion (tree.c, its D
   checked against the model's D before use), J of the MuJoCo side (MujocoPlant.J), then
   mj_step sub times, each followed by the contact read-out of
   MujocoPlant.contact_forces, and the updates of eta and beta_hat (clipped to the box).
   With the loop conditions (mjrun's 15th argument, nhmf.conditions), loop.py's sampled
   body instead: the tick every k_c steps on the measured state (the encoders and the
   velocity estimate by loop.c's quant and vel, printed by sympy from
   nhmf.conditions.quantise_angle and velocity_estimate; then the state noise), its tau
   into a ring of the commands in flight, the one arrived applied (zero before the first),
   the held tick's output recorded, eta and beta_hat advanced at the period's end, the
   disturbance held in qfrc_applied over the step (MujocoPlant.apply_force) and the force
   sensor's noise added to the recorded lambda.
   A base with an arm (NA > 0, nhmf.arm: PP = PR = 2 + NA, the plan's arm addresses):
   q_a, q̇_a read from mjData's qpos / qvel at them (MujocoPlant.state), the arm's desired
   rows (q_a,d, q̇_a,d, q̈_a,d: ROWLEN, as loop.c) into the tick, tau = (R^T B)^-1 R^T F
   with R, B block diagonal (nhmf.arm.ArmConstraints: the base's 2 x 2 solve as above, the
   arm's tau_a = (R^T F)_a; a step whose R^T B is not so is left to Python), the arm's
   motors' ctrl after the wheels' (clipped at tau_max: MujocoPlant.arm_limits), the
   disturbance on the arm's dofs too (MujocoPlant.apply_force). */
#include <mujoco/mujoco.h>

#if !defined(mjVERSION_HEADER)
#error "mujoco.h without mjVERSION_HEADER"
#endif
#ifdef mjUSESINGLE
#error "nhmf reads MuJoCo's mjtNum as double"
#endif

typedef void (*mjl_step_fn)(const mjModel *, mjData *);
typedef void (*mjl_force_fn)(const mjModel *, const mjData *, int, mjtNum *);
typedef void (*mjl_quat_fn)(mjtNum *, const mjtNum *);

/* mjversion() -> mjVERSION_HEADER of the headers this module was compiled with */
static PyObject *mjversion(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self; (void)a; (void)na;
    return PyLong_FromLong((long)mjVERSION_HEADER);
}

/* Python's float x % y (the sign of y), as MujocoPlant.state unwraps the yaw */
static double py_mod(double x, double y)
{
    double mod = fmod(x, y);
    if (mod != 0.0) {
        if ((y < 0.0) != (mod < 0.0)) mod += y;
    } else {
        mod = copysign(0.0, y);
    }
    return mod;
}

/* MujocoPlant.contact_forces: lambda along the nrows directions dirs (x, y pairs), the
   total normal force and the wheel contacts of the last step's contacts */
static void mjl_contacts(const mjModel *m, const mjData *d, mjl_force_fn force, int elliptic,
                         int ground, const double *gw, int ngeom, const double *dirs, int nrows,
                         double *rows, double *normal, int *count)
{
    double wf[2][2] = {{0.0, 0.0}, {0.0, 0.0}}, f6[6];
    int i, j;
    *normal = 0.0;
    *count = 0;
    for (i = 0; i < d->ncon; i++) {
        const mjContact *con = d->contact + i;
        double f[3] = {0.0, 0.0, 0.0};
        if (elliptic) {  /* the solver's forces in the contact frame (normal, t1, t2) */
            const int adr = con->efc_address, k = con->dim < 3 ? con->dim : 3;
            if (adr >= 0)
                for (j = 0; j < k; j++) f[j] = d->efc_force[adr + j];
        } else {  /* pyramidal: MuJoCo converts */
            force(m, d, i, f6);
            f[0] = f6[0]; f[1] = f6[1]; f[2] = f6[2];
        }
        const int g1 = con->geom[0], g2 = con->geom[1];
        double sign;
        int other;
        if (g1 == ground) { sign = 1.0; other = g2; }  /* the force on geom2 (the robot) */
        else if (g2 == ground) { sign = -1.0; other = g1; }
        else continue;
        const mjtNum *fr = con->frame;
        const double fx = sign * (f[0] * fr[0] + f[1] * fr[3] + f[2] * fr[6]);
        const double fy = sign * (f[0] * fr[1] + f[1] * fr[4] + f[2] * fr[7]);
        *normal += sign * (f[0] * fr[2] + f[1] * fr[5] + f[2] * fr[8]);
        const int w = (other >= 0 && other < ngeom) ? (int)gw[other] : -1;
        if (w >= 0) {
            wf[w][0] += fx;
            wf[w][1] += fy;
            *count += 1;
        }
    }
    double lat = 0.0;
    for (i = 0; i < 2; i++) lat += wf[i][0] * dirs[0] + wf[i][1] * dirs[1];
    rows[0] = lat;
    for (i = 1; i < nrows; i++) rows[i] = wf[i - 1][0] * dirs[2 * i] + wf[i - 1][1] * dirs[2 * i + 1];
}

/* The plan: mjrun()'s constants, one float vector,
     [dt, sub, adaptive, l, W, free, elliptic, nrows, lateral_sign, pdmode, ngeom, ground,
      ncoord, limited, nu, NA,
      J0 (3 x 5, the MuJoCo side's rows at theta = 0), tau_max (PR), lower (l), upper (l),
      wheel qpos addresses (2), wheel qvel addresses (2), the wheel of each of q's wheel
      coordinates (ncoord), the wheel of each geom (ngeom; -1: none), the arm joints'
      qpos addresses (NA), their qvel addresses (NA)]
   the state (2 + l doubles): eta | theta (the unwrapped yaw of the last read) | beta_hat;
   rec's row k: loop.c's record row (q_d left to the caller); mrec's row k: the slip J q̇
   of the MuJoCo side's full model (3) | the normal force | the wheel contacts. */
#define MJ_HEAD 16

/* The loop conditions' layouts (mjrun's 15th argument, a tuple (splan, sstate, noise,
   dist, force) of float64 vectors; None or absent: the ideal loop):
   splan = k_c | d (plant steps) | slots | Delta [rad] (0: exact) | a | T_c [s] | o_cap |
   noise on | disturbance on | force noise on | the rotational mask (NQ);
   sstate (written, kept between calls) = memory set | q-hat prev (NQ) | v-hat prev (NQ) |
   the ring of tau (PR x slots) | the held tick's output (o_cap);
   noise (last + 1 rows of 2 NQ, or 1 entry when off), dist (rows of NQ), force (rows of
   PM), row k for plant step k. */
#define MJ_SHEAD 10

/* mjrun(state, rows, rec, mrec, k0, count, last, gains, pp, mdl, vmdl, vtheta, plan, ptrs
   [, cond]) -> (done, status, t).  ptrs = (mjModel*, mjData*, mj_step, mj_contactForce,
   mju_quat2Mat) as integers.  Steps k = k0 … k0 + count − 1 (rows[i]: the desired sample
   of step k0 + i); at k = last the step is recorded and MuJoCo not stepped.  done: the
   steps done; status 0: the next step (if done < count) is left to the Python path
   before anything of it happened (a non-finite value, the chart's edge, a singular
   R^T B); 1: MuJoCo's BADQACC warning in step k0 + done, at time t (the run diverged);
   -1: the arguments are not usable. */
static PyObject *mjrun(PyObject *self, PyObject *const *a, Py_ssize_t na)
{
    (void)self;
    if (na != 14 && na != 15) {
        PyErr_SetString(PyExc_TypeError, "mjrun() takes 14 or 15 arguments");
        return NULL;
    }
#define MJ_FAIL() return Py_BuildValue("(lid)", -1L, -1, 0.0)
    const long k0 = PyLong_AsLong(a[4]), count = PyLong_AsLong(a[5]), last = PyLong_AsLong(a[6]);
    if ((k0 == -1 || count == -1 || last == -1) && PyErr_Occurred()) { PyErr_Clear(); MJ_FAIL(); }
    if (k0 < 0 || count < 0 || !PyTuple_Check(a[13]) || PyTuple_GET_SIZE(a[13]) != 5) MJ_FAIL();
    void *ptr[5];
    Py_ssize_t j;
    for (j = 0; j < 5; j++) {
        ptr[j] = PyLong_AsVoidPtr(PyTuple_GET_ITEM(a[13], j));
        if (ptr[j] == NULL) { PyErr_Clear(); MJ_FAIL(); }
    }
    const mjModel *mm = (const mjModel *)ptr[0];
    mjData *dd = (mjData *)ptr[1];
    mjl_step_fn step = (mjl_step_fn)ptr[2];
    mjl_force_fn cforce = (mjl_force_fn)ptr[3];
    mjl_quat_fn quat2mat = (mjl_quat_fn)ptr[4];
    double m[SL_MAXLEN], vm[SL_MAXLEN];
    const Py_ssize_t nj = sl_take(a[9], m, NQ), vnj = sl_take(a[10], vm, NQ);
    if (nj < 0 || vnj < 0) MJ_FAIL();
    const Py_ssize_t vlf = 10 * (vnj + 1 - (Py_ssize_t)vm[1]);
    Py_buffer bl, bs, br, bc, bm, bg, bp, bt;
    if (!take1(a[12], &bl, MJ_HEAD, PY_SSIZE_T_MAX, 0)) MJ_FAIL();
    const double *plan = (const double *)bl.buf;
    const double dt = plan[0], lat_sign = plan[8];
    const long sub = (long)plan[1];
    const int adaptive = plan[2] != 0.0, freebase = plan[5] != 0.0, elliptic = plan[6] != 0.0;
    const int pdmode = plan[9] != 0.0, limited = plan[13] != 0.0;
    const Py_ssize_t l = (Py_ssize_t)plan[3], W = (Py_ssize_t)plan[4], nrows = (Py_ssize_t)plan[7];
    const Py_ssize_t ngeom = (Py_ssize_t)plan[10], ncoord = (Py_ssize_t)plan[12];
    const int ground = (int)plan[11];
    const Py_ssize_t wrec = 3 * NQ + 2 * NCH + 2 * PP + 3 + PR + PM + 2 + l;
    if (!(plan[1] >= 1.0 && plan[1] <= 1e6 && plan[3] >= 0.0 && plan[3] <= 4096.0
          && (adaptive ? l > 0 : l == 0) && W == wrec && PR == 2 + NA && PP == PR
          && nrows == PM && (PM == 1 || PM == 3) && ncoord == NQ - 3 - NA
          && plan[14] == (double)PR && mm->nu == PR && plan[15] == (double)NA
          && ngeom == mm->ngeom && plan[10] >= 0.0 && plan[10] <= 1e6
          && bl.len / 8 == MJ_HEAD + 15 + PR + 2 * l + 4 + ncoord + ngeom + 2 * NA)) {
        PyBuffer_Release(&bl);
        MJ_FAIL();
    }
    const double *J0 = plan + MJ_HEAD, *tmax = J0 + 15, *lo = tmax + PR, *hi = lo + l;
    const double *adr = hi + l, *cidx = adr + 4, *gw = cidx + ncoord, *aadr = gw + ngeom;
    int qadr[2], dadr[2], widx[NQ > 3 ? NQ - 3 : 1], aq[NA > 0 ? NA : 1], ad[NA > 0 ? NA : 1];
    for (j = 0; j < 2; j++) {
        qadr[j] = (int)adr[j];
        dadr[j] = (int)adr[2 + j];
        if (!(qadr[j] >= 0 && qadr[j] < mm->nq && dadr[j] >= 0 && dadr[j] < mm->nv)) {
            PyBuffer_Release(&bl);
            MJ_FAIL();
        }
    }
    for (j = 0; j < NA; j++) {  /* the arm joints' addresses */
        aq[j] = (int)aadr[j];
        ad[j] = (int)aadr[NA + j];
        if (!(aq[j] >= 0 && aq[j] < mm->nq && ad[j] >= 0 && ad[j] < mm->nv)) {
            PyBuffer_Release(&bl);
            MJ_FAIL();
        }
    }
    for (j = 0; j < ncoord; j++) {
        widx[j] = (int)cidx[j];
        if (widx[j] < 0 || widx[j] > 1) { PyBuffer_Release(&bl); MJ_FAIL(); }
    }
    for (j = 0; j < ngeom; j++)
        if (!(gw[j] == -1.0 || gw[j] == 0.0 || gw[j] == 1.0)) { PyBuffer_Release(&bl); MJ_FAIL(); }
    if (freebase ? mm->nq < 7 || mm->nv < 6 : mm->nq < 4 || mm->nv < 4) {
        PyBuffer_Release(&bl);
        MJ_FAIL();
    }
    const Py_ssize_t nst = 2 + l;
    if (!take1(a[0], &bs, nst, nst, 1)) { PyBuffer_Release(&bl); MJ_FAIL(); }
    if (!take2(a[1], &br, count, ROWLEN)) {
        PyBuffer_Release(&bs); PyBuffer_Release(&bl); MJ_FAIL();
    }
    Py_buffer *held[13] = {&bl, &bs, &br, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
    int nheld = 3;
#define MJ_RELEASE() do { while (nheld--) PyBuffer_Release(held[nheld]); } while (0)
    if (PyObject_GetBuffer(a[2], &bc, PyBUF_RECORDS) < 0) { PyErr_Clear(); MJ_RELEASE(); MJ_FAIL(); }
    held[nheld++] = &bc;
    if (bc.ndim != 2 || bc.itemsize != 8 || strcmp(bc.format, "d") != 0 || bc.shape[1] != W
        || bc.strides[1] != 8 || bc.shape[0] < k0 + count || bc.readonly) {
        MJ_RELEASE(); MJ_FAIL();
    }
    if (PyObject_GetBuffer(a[3], &bm, PyBUF_RECORDS) < 0) { PyErr_Clear(); MJ_RELEASE(); MJ_FAIL(); }
    held[nheld++] = &bm;
    if (bm.ndim != 2 || bm.itemsize != 8 || strcmp(bm.format, "d") != 0 || bm.shape[1] != 5
        || bm.strides[1] != 8 || bm.shape[0] < k0 + count || bm.readonly) {
        MJ_RELEASE(); MJ_FAIL();
    }
    if (!take1(a[7], &bg, NG, NG, 0)) { MJ_RELEASE(); MJ_FAIL(); }
    held[nheld++] = &bg;
    if (!take1(a[8], &bp, 7, PY_SSIZE_T_MAX, 0)) { MJ_RELEASE(); MJ_FAIL(); }
    held[nheld++] = &bp;
    if (!take1(a[11], &bt, vlf, vlf, 0)) { MJ_RELEASE(); MJ_FAIL(); }
    held[nheld++] = &bt;
    double *st = (double *)bs.buf;
    const double *gains = (const double *)bg.buf, *pp = (const double *)bp.buf;
    const double *vtheta = (const double *)bt.buf;
    const Py_ssize_t npp = bp.len / 8;
    const Py_ssize_t lp = pdmode ? 0 : ((pp[0] >= 1.0 && pp[0] <= 4096.0) ? (Py_ssize_t)pp[0] : 0);
    if (pdmode ? (npp != 2 * NQ * NQ || adaptive) : (lp == 0 || (adaptive && l != lp))) {
        MJ_RELEASE(); MJ_FAIL();
    }
    const Py_ssize_t o_len = NOUT + NQ + 2 * lp;
    /* the loop conditions (see their layouts above) */
    const int sampled = na == 15 && a[14] != Py_None;
    Py_buffer bsp, bss, bno, bdi, bfo;
    const double *splan = NULL, *noise = NULL, *dist = NULL, *fnoise = NULL, *mask = NULL;
    double *sst = NULL, *mem_q = NULL, *mem_v = NULL, *ring = NULL, *hold = NULL;
    long kc = 1, kdelay = 0, slots = 1;
    double tick_size = 0.0, fgain = 1.0, period = dt;
    if (sampled) {
        if (!PyTuple_Check(a[14]) || PyTuple_GET_SIZE(a[14]) != 5) { MJ_RELEASE(); MJ_FAIL(); }
        if (!take1(PyTuple_GET_ITEM(a[14], 0), &bsp, MJ_SHEAD + NQ, MJ_SHEAD + NQ, 0)) {
            MJ_RELEASE(); MJ_FAIL();
        }
        held[nheld++] = &bsp;
        splan = (const double *)bsp.buf;
        if (!(splan[0] >= 1.0 && splan[0] <= 1e9 && splan[1] >= 0.0 && splan[1] <= 1e12
              && splan[2] >= 2.0 && splan[2] <= 1e6 && splan[6] >= (double)o_len
              && splan[6] <= 1e7 && splan[3] >= 0.0 && isfinite(splan[4]) && splan[5] > 0.0)) {
            MJ_RELEASE(); MJ_FAIL();
        }
        kc = (long)splan[0]; kdelay = (long)splan[1]; slots = (long)splan[2];
        tick_size = splan[3]; fgain = splan[4]; period = splan[5];
        mask = splan + MJ_SHEAD;
        const Py_ssize_t o_cap = (Py_ssize_t)splan[6];
        const Py_ssize_t nss = 1 + 2 * NQ + PR * slots + o_cap;
        if (!take1(PyTuple_GET_ITEM(a[14], 1), &bss, nss, nss, 1)) { MJ_RELEASE(); MJ_FAIL(); }
        held[nheld++] = &bss;
        sst = (double *)bss.buf;
        mem_q = sst + 1; mem_v = mem_q + NQ; ring = mem_v + NQ; hold = ring + PR * slots;
        const Py_ssize_t rows_on = last + 1, widths[3] = {2 * NQ, NQ, PM};
        Py_buffer *bufs[3] = {&bno, &bdi, &bfo};
        const double **ptrs_[3] = {&noise, &dist, &fnoise};
        for (j = 0; j < 3; j++) {
            const int on = splan[7 + j] != 0.0;
            const Py_ssize_t len = on ? rows_on * widths[j] : 1;
            if (!take1(PyTuple_GET_ITEM(a[14], 1 + 1 + j), bufs[j], len, len, 0)) {
                MJ_RELEASE(); MJ_FAIL();
            }
            held[nheld++] = bufs[j];
            *ptrs_[j] = on ? (const double *)bufs[j]->buf : NULL;
        }
        if (!(last >= k0 + count - 1)) { MJ_RELEASE(); MJ_FAIL(); }
    }
    double in[NIN], o_own[o_len > 0 ? o_len : 1], kb[NK];
    double *o = sampled ? hold : o_own;  /* the (held) tick's output */
    double kin_in[NQ + PP];
    long i, done = 0;
    int status = 0;
    double t_bad = 0.0;
    const int bad_warning = mjWARN_BADQACC;
    for (i = 0; i < count; i++) {
        const long k = k0 + i;
        double *eta = st, *theta = st + 1, *bh = st + 2;
        const double *row = (const double *)((const char *)br.buf + i * br.strides[0]);
        double *rec = (double *)((char *)bc.buf + k * bc.strides[0]);
        double *mrec = (double *)((char *)bm.buf + k * bm.strides[0]);
        const mjtNum *qpos = dd->qpos, *qvel = dd->qvel;
        /* MujocoPlant.state: (q, q̇) in nhmf's coordinates, (qf, qdf) of the full model */
        double th, wz, R9[9];
        if (freebase) {
            quat2mat(R9, qpos + 3);
            const double yaw = atan2(R9[3], R9[0]);
            th = *theta + (py_mod(yaw - *theta + M_PI, 2 * M_PI) - M_PI);
            wz = R9[6] * qvel[3] + R9[7] * qvel[4] + R9[8] * qvel[5];
        } else {
            th = qpos[3];
            wz = qvel[3];
        }
        double q[NQ], qdot[NQ], qf[5], qdf[5];
        qf[0] = q[0] = qpos[0]; qf[1] = q[1] = qpos[1]; qf[2] = q[2] = th;
        qdf[0] = qdot[0] = qvel[0]; qdf[1] = qdot[1] = qvel[1]; qdf[2] = qdot[2] = wz;
        for (j = 0; j < 2; j++) { qf[3 + j] = qpos[qadr[j]]; qdf[3 + j] = qvel[dadr[j]]; }
        for (j = 0; j < ncoord; j++) { q[3 + j] = qf[3 + widx[j]]; qdot[3 + j] = qdf[3 + widx[j]]; }
        for (j = 0; j < NA; j++) { q[3 + ncoord + j] = qpos[aq[j]]; qdot[3 + ncoord + j] = qvel[ad[j]]; }
        int bad = 0;
        for (j = 0; j < NQ; j++) if (!isfinite(q[j]) || !isfinite(qdot[j])) bad = 1;
        if (bad) break;
        /* the measured state (nhmf.conditions.measure) at a tick of the sampled loop */
        const int ticking = !sampled || k % kc == 0;
        double qm[NQ], qdm[NQ];
        const double *lq = q, *lqd = qdot;  /* what the tick sees */
        if (sampled && ticking) {
            for (j = 0; j < NQ; j++) qm[j] = (tick_size != 0.0 && mask[j] != 0.0) ? quant(q[j], tick_size) : q[j];
            for (j = 0; j < NQ; j++)
                qdm[j] = (tick_size == 0.0 || sst[0] == 0.0) ? qdot[j]
                                                            : vel(qm[j], mem_q[j], mem_v[j], period, fgain);
            memcpy(mem_q, qm, NQ * sizeof(double));
            memcpy(mem_v, qdm, NQ * sizeof(double));
            sst[0] = 1.0;
            if (noise)
                for (j = 0; j < NQ; j++) {
                    qm[j] += noise[k * 2 * NQ + j];
                    qdm[j] += noise[k * 2 * NQ + NQ + j];
                }
            lq = qm; lqd = qdm;
        }
        double tau[PR];
        Py_ssize_t r, c;
        if (ticking) {
        /* the tick (as loop.c): the generated function, then F (and phi, beta_hat_dot) */
        memcpy(in, lq, NQ * sizeof(double));
        memcpy(in + NQ, lqd, NQ * sizeof(double));
        memcpy(in + 2 * NQ, row, (2 * NCH + 2) * sizeof(double));
        in[2 * NQ + 2 * NCH + 2] = *eta;
        memcpy(in + 2 * NQ + 2 * NCH + 3, gains, NG * sizeof(double));
#if NA > 0  /* the arm's desired motion (q_a,d, its rate, its acceleration: the row's end) */
        memcpy(in + 2 * NQ + 2 * NCH + 3 + NG, row + 2 * NCH + 2, 3 * NA * sizeof(double));
#endif
        if (pre_core(in, o) != 0) break;
        if (pdmode) pd_core(o, pp);
        else if (tree_core(lq, lqd, o, o_len, pp, npp, adaptive ? bh : NULL, m, nj, NULL, 0) != 0) break;
        const double *F = o + NOUT;
        for (j = 0; j < NQ; j++) if (!isfinite(F[j])) bad = 1;
        if (bad) break;
        /* R(q), B(q) from the generated kinematics (v = 0: q̇ is MuJoCo's) */
        memcpy(kin_in, lq, NQ * sizeof(double));
        for (j = 0; j < PP; j++) kin_in[NQ + j] = 0.0;
        k_kin(kin_in, kb);
        const double *R = kb + NQ, *B = kb + KB_B;
#if NA > 0
        {   /* R^T B block diagonal (the base's 2 x 2, the arm's identity): tau_a = (R^T F)_a */
            int blocked = 1;
            for (r = 0; r < PP; r++) {
                for (c = (r < 2 ? 2 : 0); c < PR; c++) {
                    double s = 0.0;
                    for (j = 0; j < NQ; j++) s += R[PP * j + r] * B[PR * j + c];
                    if (s != (r == c ? 1.0 : 0.0)) blocked = 0;
                }
                if (r >= 2) {
                    double s = 0.0;
                    for (j = 0; j < NQ; j++) s += R[PP * j + r] * F[j];
                    tau[r] = s;
                }
            }
            if (!blocked) break;
        }
#endif
        double A[2][2] = {{0.0, 0.0}, {0.0, 0.0}}, b[2] = {0.0, 0.0};
        for (r = 0; r < 2; r++) {
            for (c = 0; c < 2; c++)
                for (j = 0; j < NQ; j++) A[r][c] += R[PP * j + r] * B[PR * j + c];
            for (j = 0; j < NQ; j++) b[r] += R[PP * j + r] * F[j];
        }
        {   /* wheel_torques' square case: tau = A^-1 b when |det A| is clearly nonzero */
            const double aa = A[0][0], ac = A[0][1], ad = A[1][0], ae = A[1][1];
            const double fro = sqrt(aa * aa + ac * ac + ad * ad + ae * ae);
            const double det = aa * ae - ac * ad;
            if (!(fabs(det) > 1e-12 * (fro > 1.0 ? fro : 1.0) * fro) || det == 0.0) break;
            tau[0] = (ae * b[0] - ac * b[1]) / det;
            tau[1] = (aa * b[1] - ad * b[0]) / det;
        }
        if (limited)
            for (j = 0; j < PR; j++) tau[j] = tau[j] < -tmax[j] ? -tmax[j] : (tau[j] > tmax[j] ? tmax[j] : tau[j]);
        for (j = 0; j < PR; j++) if (!isfinite(tau[j])) bad = 1;
        if (bad) break;
        if (sampled) {  /* into the ring of the commands in flight */
            const long slot = (k / kc) % slots;
            for (j = 0; j < PR; j++) ring[PR * slot + j] = tau[j];
        }
        }
        if (sampled) {  /* the command that has arrived (k >= tick + d), else zero */
            const long arrived = k >= kdelay ? (k - kdelay) / kc : -1;
            for (j = 0; j < PR; j++) tau[j] = arrived >= 0 ? ring[PR * (arrived % slots) + j] : 0.0;
        }
        /* V = V1 + 1/2 x^T D x, x = R2 (u - z), with D x = Phi(q, 0, 0, x) theta - G by the
           recursion (two passes, not D's N columns; D itself is checked before use) */
        double V;
        {
            double x[NQ], zero[NQ], Dx[NQ], G[NQ];
            double Rs[9 * vnj], ts[3 * vnj], Ys[6 * vlf];
#if NA > 0
            for (j = 0; j < NQ; j++) {
                double s = 0.0;
                for (c = 0; c < PP; c++) s += o[R2_0 + PP * j + c] * (o[U_0 + c] - o[Z_0 + c]);
                x[j] = s;
                zero[j] = 0.0;
            }
#else
            const double du0 = o[U_0] - o[Z_0], du1 = o[U_0 + 1] - o[Z_0 + 1];
            for (j = 0; j < NQ; j++) {
                x[j] = o[R2_0 + 2 * j] * du0 + o[R2_0 + 2 * j + 1] * du1;
                zero[j] = 0.0;
            }
#endif
            sl_forward(vm, vnj, q, zero, zero, x, Rs, ts, Ys);
            sl_apply(vm, vnj, NQ, Rs, ts, Ys, vtheta, Dx);
            sl_forward(vm, vnj, q, zero, zero, zero, Rs, ts, Ys);
            sl_apply(vm, vnj, NQ, Rs, ts, Ys, vtheta, G);
            double s = 0.0;
            for (j = 0; j < NQ; j++) s += x[j] * (Dx[j] - G[j]);
            V = o[V1_0] + 0.5 * s;
        }
        /* J of the MuJoCo side at qf (MujocoPlant.J), the directions lambda is measured on */
        double J[15], dirs[6], slip[3];
        {
            const double cs = cos(qf[2]), sn = sin(qf[2]);
            memcpy(J, J0, 15 * sizeof(double));
            for (r = 0; r < 3; r++) {
                J[5 * r] = J0[5 * r] * cs - J0[5 * r + 1] * sn;
                J[5 * r + 1] = J0[5 * r] * sn + J0[5 * r + 1] * cs;
            }
            for (c = 0; c < 5; c++) J[c] *= lat_sign;
            for (r = 0; r < nrows; r++) {
                const double n = hypot(J[5 * r], J[5 * r + 1]);
                dirs[2 * r] = J[5 * r] / n;
                dirs[2 * r + 1] = J[5 * r + 1] / n;
            }
            for (r = 0; r < 3; r++) {
                double s = 0.0;
                for (c = 0; c < 5; c++) s += J[5 * r + c] * qdf[c];
                slip[r] = s;
            }
        }
        double lam[3] = {0.0, 0.0, 0.0}, normal = 0.0, lk[3], nk;
        int ncount = 0;
        if (k == last) {  /* the last record: the contacts as they are, the series held */
            mjl_contacts(mm, dd, cforce, elliptic, ground, gw, (int)ngeom, dirs, (int)nrows, lam,
                         &nk, &ncount);
            if (k > 0) {
                const double *prev = (const double *)((const char *)bm.buf + (k - 1) * bm.strides[0]);
                normal = prev[3];
                ncount = (int)prev[4];
            } else {
                normal = 0.0;
                ncount = 0;
            }
        } else {
            long s;
            for (j = 0; j < PR; j++) dd->ctrl[j] = tau[j];
            if (dist) {  /* MujocoPlant.apply_force: d(t_k) on nhmf's q in qfrc_applied */
                const double *f = dist + k * NQ;
                for (j = 0; j < mm->nv; j++) dd->qfrc_applied[j] = 0.0;
                dd->qfrc_applied[0] = f[0];
                dd->qfrc_applied[1] = f[1];
                if (freebase) {
                    double Rd[9];
                    quat2mat(Rd, dd->qpos + 3);
                    for (j = 0; j < 3; j++) dd->qfrc_applied[3 + j] = Rd[6 + j] * f[2];
                } else {
                    dd->qfrc_applied[3] = f[2];
                }
                for (j = 0; j < ncoord; j++) dd->qfrc_applied[dadr[widx[j]]] = f[3 + j];
                for (j = 0; j < NA; j++) dd->qfrc_applied[ad[j]] = f[3 + ncoord + j];
            }
            for (s = 0; s < sub; s++) {
                const double t = dd->time;
                step(mm, dd);
                if (dd->warning[bad_warning].number) { status = 1; t_bad = t; break; }
                mjl_contacts(mm, dd, cforce, elliptic, ground, gw, (int)ngeom, dirs, (int)nrows,
                             lk, &nk, &ncount);
                for (r = 0; r < nrows; r++) lam[r] += lk[r];
                normal += nk;
            }
            if (status) break;
            for (r = 0; r < nrows; r++) lam[r] /= (double)sub;
            normal /= (double)sub;
        }
        if (fnoise)  /* the force sensor's noise */
            for (r = 0; r < PM; r++) lam[r] += fnoise[k * PM + r];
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
            memcpy(p, tau, PR * sizeof(double)); p += PR;
            memcpy(p, lam, PM * sizeof(double)); p += PM;
            *p++ = V;
            *p++ = o[V1_0];
            if (l > 0) memcpy(p, bh, l * sizeof(double));
            memcpy(mrec, slip, 3 * sizeof(double));
            mrec[3] = normal;
            mrec[4] = (double)ncount;
        }
        *theta = th;
        if ((k + 1) % kc == 0) {  /* (every step in the ideal loop) */
            const double h = kc > 1 ? (double)kc * dt : dt;
            *eta += h * o[ETAD_0];
            for (j = 0; j < l; j++) {  /* then projected onto the adaptation box */
                const double bnew = bh[j] + h * o[NOUT + NQ + lp + j];
                bh[j] = bnew < lo[j] ? lo[j] : (bnew > hi[j] ? hi[j] : bnew);
            }
        }
        done = i + 1;
        if (k == last) break;
    }
    MJ_RELEASE();
    return Py_BuildValue("(lid)", done, status, t_bad);
#undef MJ_RELEASE
#undef MJ_FAIL
}
