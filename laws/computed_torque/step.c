/* Computed torque: M0 (qdd_d - 2 zeta wn de - wn^2 e) + C0(q, v) v + G0(q). M0 is the shared
 * step's when it has one (a sliding-mode law in the set), else this law's own call. */
static void law_computed_torque(const law_in *x, real out[N]) {
  const {{ prefix }}_gains *g = x->g;
  real Mq[N * N], cmd[N], h[N], grav[N];
  const real *M = x->M;
  int i, j;
  if (M == NULL) {
    {{ prefix }}_M0(x->q, Mq);
    M = Mq;
  }
  {{ prefix }}_C0qd(x->q, x->v, h);
  {{ prefix }}_G0(x->q, grav);
  for (i = 0; i < N; ++i) {
    const real e = x->q[i] - x->ref->q[i];
    const real de = x->v[i] - x->ref->qd[i];
    cmd[i] = x->ref->qdd[i] - R(2.0) * g->zeta[i] * g->wn[i] * de - g->wn[i] * g->wn[i] * e;
  }
  for (i = 0; i < N; ++i) {
    real t = h[i] + grav[i];
    for (j = 0; j < N; ++j) { t += M[i + j * N] * cmd[j]; }
    out[i] = t;
    x->rho[i] = R(0.0);
    x->dh[i] = R(0.0);
  }
}
