/* Teach mode: G0 + viscous and smooth-Coulomb friction compensation, damping above a speed. */
static void law_teach(const law_in *x, real out[N]) {
  const {{ prefix }}_gains *g = x->g;
  real grav[N];
  int i;
  {{ prefix }}_G0(x->q, grav);
  for (i = 0; i < N; ++i) {
    const real v = x->v[i];
    const real over = {{ U }}_FABS(v) - g->speed_limit[i];
    real t = grav[i] + g->viscous[i] * v
             + g->coulomb[i] * v / {{ U }}_SQRT(v * v + g->coulomb_speed[i] * g->coulomb_speed[i]);
    if (over > R(0.0)) { t -= g->limit_damping[i] * over * sign_of(v); }
    out[i] = t;
    x->rho[i] = R(0.0);
    x->dh[i] = R(0.0);
  }
}
