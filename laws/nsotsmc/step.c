/* sig(x)^beta and sig(x)^(2 - beta), sig(x)^p = |x|^p sign(x), from one power c = |x|^(beta-1):
 * |x|^beta = |x| c and |x|^(2-beta) = |x| / c. c >= |x| for |x| < 1 and c <= |x| above, so c
 * never underflows to 0 or overflows: both results are finite for every x (the first saturates
 * at REAL_MAX) and within a few ulp, 0, subnormal and huge x included. Where c itself is
 * subnormal (|x| near the bottom of the range) it has lost digits, and the second power is
 * taken directly. One sqrt at beta = 1.5, the paper's value. */
static void sig_powers(real x, real beta, real *p_beta, real *p_2mbeta) {
  const real ax = {{ U }}_FABS(x);
  real c, a, b;
  if (!(ax > R(0.0))) { /* 0 (and NaN, which the step refuses as ERR_NUMERIC) */
    *p_beta = x;
    *p_2mbeta = x;
    return;
  }
  if (ax > REAL_MAX) {
    a = REAL_MAX;
    b = REAL_MAX;
  } else if (beta == R(1.5)) {
    c = {{ U }}_SQRT(ax);
    a = ax * c;
    b = c;
  } else {
    c = {{ U }}_POW(ax, beta - R(1.0));
    a = ax * c;
    b = c >= REAL_MIN ? ax / c : {{ U }}_POW(ax, R(2.0) - beta);
  }
  if (a > REAL_MAX) { a = REAL_MAX; }
  *p_beta = {{ U }}_COPYSIGN(a, x);
  *p_2mbeta = {{ U }}_COPYSIGN(b, x);
}

/* N-SSOTSMC + TDE: dU of (16) on the surface (9). */
static void law_nsotsmc(const law_in *x, real out[N]) {
  const {{ prefix }}_gains *g = x->g;
  int i;
  for (i = 0; i < N; ++i) {
    const real e = x->q[i] - x->ref->q[i];
    const real de = x->v[i] - x->ref->qd[i];
    const real dde = x->a[i] - x->ref->qdd[i];
    const real mu1 = de + g->lambda[i] * e;                       /* (5) */
    const real mu2 = dde + g->lambda[i] * de;                     /* (6) */
    real pb, p2b;
    sig_powers(mu2, g->beta[i], &pb, &p2b);
    x->rho[i] = mu1 + g->phi[i] * pb;                             /* (9) */
    out[i] = -x->dfdt[i] - x->dh[i] + x->ref->qddd[i] - g->lambda[i] * dde
             - p2b / (g->beta[i] * g->phi[i]) - g->k[i] * sign_of(x->rho[i]);  /* (16) */
  }
}
