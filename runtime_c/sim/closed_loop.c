/* The closed loop of simulate/loop.py in C, operation for operation (the same evaluation order,
 * so the two agree to the last bits where libm and numpy do): see smc_sim.h. */
#include "smc_sim.h"

#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846

/* tau - d(t): the human disturbance loads the plant (once per time point, as the loop does),
 * with sin(w t + p) = sin(w t) cos p + cos(w t) sin p, cos p and sin p from smc_sim_phases. */
static void loaded(const smc_sim_world *w, const double *phases, const double *tau, double t,
                   double *out) {
  double total[SMC_N] = {0};
  int i, k;
  for (k = 0; k < w->terms; ++k) {
    const double x = 2 * PI * w->dis_freq[k] * t;
    const double s = sin(x), c = cos(x);
    const double *cp = phases + 2 * k * SMC_N, *sp = cp + SMC_N;
    for (i = 0; i < SMC_N; ++i) {
      total[i] = total[i] + w->dis_weight[k] * (s * cp[i] + c * sp[i]);
    }
  }
  for (i = 0; i < SMC_N; ++i) out[i] = tau[i] - w->dis_amp[i] * total[i];
}

/* cos and sin of every disturbance phase: terms x (cos[SMC_N], sin[SMC_N]). */
static void phases_of(const smc_sim_world *w, double *out) {
  int i, k;
  for (k = 0; k < w->terms; ++k) {
    for (i = 0; i < SMC_N; ++i) {
      out[2 * k * SMC_N + i] = cos(w->dis_phase[k * SMC_N + i]);
      out[(2 * k + 1) * SMC_N + i] = sin(w->dis_phase[k * SMC_N + i]);
    }
  }
}

static void acceleration(const smc_sim_world *w, const double *q, const double *v,
                         const double *effort, double *a) {
  double u[SMC_N];
  int i;
  for (i = 0; i < SMC_N; ++i) {
    u[i] = effort[i] - (w->viscous[i] * v[i] + w->coulomb[i] * tanh(v[i] / w->smoothing));
  }
  SMC(plant)(q, v, u, w->theta, a);
}

static void advance(const smc_sim_world *w, const double *phases, double *q, double *v,
                    const double *tau, double t, double h) {
  double a1[SMC_N], a2[SMC_N], a3[SMC_N], a4[SMC_N], e0[SMC_N], em[SMC_N], e1[SMC_N];
  double q2[SMC_N], v2[SMC_N], q3[SMC_N], v3[SMC_N], q4[SMC_N], v4[SMC_N];
  int s, i;
  for (s = 0; s < w->substeps; ++s) {
    const double ts = t + s * h;
    loaded(w, phases, tau, ts, e0);
    loaded(w, phases, tau, ts + 0.5 * h, em);
    loaded(w, phases, tau, ts + h, e1);
    acceleration(w, q, v, e0, a1);
    for (i = 0; i < SMC_N; ++i) {
      q2[i] = q[i] + 0.5 * h * v[i];
      v2[i] = v[i] + 0.5 * h * a1[i];
    }
    acceleration(w, q2, v2, em, a2);
    for (i = 0; i < SMC_N; ++i) {
      q3[i] = q[i] + 0.5 * h * v2[i];
      v3[i] = v[i] + 0.5 * h * a2[i];
    }
    acceleration(w, q3, v3, em, a3);
    for (i = 0; i < SMC_N; ++i) {
      q4[i] = q[i] + h * v3[i];
      v4[i] = v[i] + h * a3[i];
    }
    acceleration(w, q4, v4, e1, a4);
    for (i = 0; i < SMC_N; ++i) {
      q[i] = q[i] + (h / 6) * (v[i] + 2 * v2[i] + 2 * v3[i] + v4[i]);
      v[i] = v[i] + (h / 6) * (a1[i] + 2 * a2[i] + 2 * a3[i] + a4[i]);
    }
  }
}

void smc_sim_advance(const smc_sim_world *w, double *q, double *v, const double *tau, double t,
                     double h) {
  double phases[2 * SMC_SIM_MAX_TERMS * SMC_N];
  if (w->terms < 0 || w->terms > SMC_SIM_MAX_TERMS) return;
  phases_of(w, phases);
  advance(w, phases, q, v, tau, t, h);
}

static void encoder(const smc_sim_world *w, const double *q, const double *z, double *out) {
  int i;
  for (i = 0; i < SMC_N; ++i) {
    const double noisy = q[i] + w->noise_counts * w->resolution[i] * z[i];
    out[i] = nearbyint(noisy / w->resolution[i]) * w->resolution[i];  /* half to even */
  }
}

int smc_sim_run(const smc_sim_world *w, smc_state *state, const smc_gains *gains, long steps,
                const double *refs, const double *noise, double *q, double *log_q, double *log_v,
                double *log_q_meas, double *log_tau, int *log_status) {
  double v[SMC_N] = {0}, meas[SMC_N], tau[SMC_N];
  smc_reference ref;
  const size_t row = sizeof(double) * SMC_N;
  const double h = w->td / w->substeps;
  double t = 0.0;
  double phases[2 * SMC_SIM_MAX_TERMS * SMC_N];
  long k;
  int i, status;
  if (w->terms < 0 || w->terms > SMC_SIM_MAX_TERMS || w->substeps < 1) return SMC_C(ERR_NULL);
  phases_of(w, phases);
  encoder(w, q, noise, meas);
  status = SMC(init)(state, gains, meas);
  if (status != 0) return status;
  for (k = 0; k < steps; ++k) {
    const double *r = refs + k * 4 * SMC_N;
    encoder(w, q, noise + (k + 1) * SMC_N, meas);
    for (i = 0; i < SMC_N; ++i) {
      ref.q[i] = r[i];
      ref.qd[i] = r[SMC_N + i];
      ref.qdd[i] = r[2 * SMC_N + i];
      ref.qddd[i] = r[3 * SMC_N + i];
    }
    log_status[k] = SMC(step)(state, meas, NULL, &ref, tau);
    memcpy(log_q + k * SMC_N, q, row);
    memcpy(log_v + k * SMC_N, v, row);
    memcpy(log_q_meas + k * SMC_N, meas, row);
    memcpy(log_tau + k * SMC_N, tau, row);
    advance(w, phases, q, v, tau, t, h);
    for (i = 0; i < SMC_N; ++i) {
      if (!isfinite(q[i]) || !isfinite(v[i])) return (int)(k + 1);
    }
    t += w->substeps * h;
  }
  return 0;
}
