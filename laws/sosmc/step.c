/* Conventional SOSMC: the linear surface rho = mu1 + phi mu2, no TDE. */
static void law_sosmc(const law_in *x, real out[N]) {
  const {{ prefix }}_gains *g = x->g;
  int i;
  for (i = 0; i < N; ++i) {
    const real e = x->q[i] - x->ref->q[i];
    const real de = x->v[i] - x->ref->qd[i];
    const real dde = x->a[i] - x->ref->qdd[i];
    const real mu1 = de + g->lambda[i] * e;
    const real mu2 = dde + g->lambda[i] * de;
    x->rho[i] = mu1 + g->phi[i] * mu2;
    x->dh[i] = R(0.0);
    out[i] = -x->dfdt[i] + x->ref->qddd[i] - g->lambda[i] * dde - mu2 / g->phi[i]
             - g->k[i] * sign_of(x->rho[i]);
  }
}
