/* The closed loop of simulate/loop.py in C, operation for operation (the same evaluation order,
 * so the two agree to the last bits where libm and numpy do): see smc_sim.h. */
#include "smc_sim.h"

#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846

/* What this library was built from (simulate/c_plant.py's content digest, after a marker the
 * file can be searched for without loading it): checked before and after loading, so a cached
 * library of other code cannot run in its place. */
#ifndef SMC_SIM_BUILD
#error "SMC_SIM_BUILD (the build's content digest) must be defined"
#endif
const char smc_sim_build[] = "smc-sim-build:" SMC_SIM_BUILD;

/* d(t), the human disturbance that loads the plant (once per time point, as the loop does),
 * with sin(w t + p) = sin(w t) cos p + cos(w t) sin p, cos p and sin p from phases_of. */
static void disturbance(const smc_sim_world *w, const double *phases, double t, double *out) {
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
  for (i = 0; i < SMC_N; ++i) out[i] = w->dis_amp[i] * total[i];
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

#define SMC_SIM_STATE (5 * SMC_N) /* the largest state: the arm with its drives */

/* d/dt of a plant's state x under the command tau and the disturbance d against the link. */
typedef void (*derivative_fn)(const smc_sim_world *w, const double *x, const double *tau,
                              const double *d, double *dx);

/* Classical RK4: w->substeps steps of h from t, the command held; the one stepper of both
 * plants, as simulate/rk4.py steps them (operation for operation: the loops agree bit for bit).
 * x holds `size` values, positions first. */
static void rk4(const smc_sim_world *w, const double *phases, derivative_fn f, int size,
                double *x, const double *tau, double t, double h) {
  double k1[SMC_SIM_STATE], k2[SMC_SIM_STATE], k3[SMC_SIM_STATE], k4[SMC_SIM_STATE];
  double x2[SMC_SIM_STATE], x3[SMC_SIM_STATE], x4[SMC_SIM_STATE];
  double d0[SMC_N], dm[SMC_N], d1[SMC_N];
  int s, i;
  for (s = 0; s < w->substeps; ++s) {
    const double ts = t + s * h;
    disturbance(w, phases, ts, d0);
    disturbance(w, phases, ts + 0.5 * h, dm);
    disturbance(w, phases, ts + h, d1);
    f(w, x, tau, d0, k1);
    for (i = 0; i < size; ++i) x2[i] = x[i] + 0.5 * h * k1[i];
    f(w, x2, tau, dm, k2);
    for (i = 0; i < size; ++i) x3[i] = x[i] + 0.5 * h * k2[i];
    f(w, x3, tau, dm, k3);
    for (i = 0; i < size; ++i) x4[i] = x[i] + h * k3[i];
    f(w, x4, tau, d1, k4);
    for (i = 0; i < size; ++i) {
      x[i] = x[i] + (h / 6) * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
  }
}

/* d/dt of x = (q, v): the rigid arm, its effort tau - d before friction. */
static void rigid_derivative(const smc_sim_world *w, const double *x, const double *tau,
                             const double *d, double *dx) {
  double effort[SMC_N];
  int i;
  for (i = 0; i < SMC_N; ++i) effort[i] = tau[i] - d[i];
  acceleration(w, x, x + SMC_N, effort, dx + SMC_N);
  for (i = 0; i < SMC_N; ++i) dx[i] = x[SMC_N + i];
}

static void advance(const smc_sim_world *w, const double *phases, double *q, double *v,
                    const double *tau, double t, double h) {
  double x[2 * SMC_N];
  int i;
  for (i = 0; i < SMC_N; ++i) {
    x[i] = q[i];
    x[SMC_N + i] = v[i];
  }
  rk4(w, phases, rigid_derivative, 2 * SMC_N, x, tau, t, h);
  for (i = 0; i < SMC_N; ++i) {
    q[i] = x[i];
    v[i] = x[SMC_N + i];
  }
}

void smc_sim_advance(const smc_sim_world *w, double *q, double *v, const double *tau, double t,
                     double h) {
  double phases[2 * SMC_SIM_MAX_TERMS * SMC_N];
  if (w->terms < 0 || w->terms > SMC_SIM_MAX_TERMS) return;
  phases_of(w, phases);
  advance(w, phases, q, v, tau, t, h);
}

/* The catalogue's three-segment spring: torque of a windup phi, odd in phi. */
static double spring(const double *p, double phi) {
  const double a = fabs(phi);
  const double phi1 = p[SMC_SIM_T1] / p[SMC_SIM_K1];
  const double phi2 = phi1 + (p[SMC_SIM_T2] - p[SMC_SIM_T1]) / p[SMC_SIM_K2];
  double t;
  if (a <= phi1) {
    t = p[SMC_SIM_K1] * a;
  } else if (a <= phi2) {
    t = p[SMC_SIM_T1] + p[SMC_SIM_K2] * (a - phi1);
  } else {
    t = p[SMC_SIM_T2] + p[SMC_SIM_K3] * (a - phi2);
  }
  return copysign(t, phi);
}

/* The torque across the drive: spring and damping once the lost motion is taken up (the
 * dead-zone model), nothing inside it. */
static double transmitted(const double *p, double phi, double dphi) {
  const double half = 0.5 * p[SMC_SIM_BACKLASH];
  if (half > 0 && !(fabs(phi) > half)) return 0.0;
  return spring(p, phi - fmin(fmax(phi, -half), half)) + p[SMC_SIM_DAMPING] * dphi;
}

/* d/dt of x = (q, v, theta, omega, tau_m) with the command tau and the load against the link. */
static void driven_derivative(const smc_sim_world *w, const double *x, const double *tau,
                              const double *load, double *dx) {
  const double *q = x, *v = x + SMC_N, *th = x + 2 * SMC_N, *om = x + 3 * SMC_N;
  const double *tm = x + 4 * SMC_N;
  const int elastic = (w->drive_flags & SMC_SIM_ELASTIC) != 0;
  double effort[SMC_N], ts[SMC_N], made[SMC_N];
  int i;
  for (i = 0; i < SMC_N; ++i) {
    const double *p = w->drive + i * SMC_SIM_DRIVE_PARAMS;
    const double angle = elastic ? th[i] : q[i];
    double motor;
    if (w->drive_flags & SMC_SIM_CURRENT_LOOP) {
      const double lim = p[SMC_SIM_LIMIT];
      dx[4 * SMC_N + i] = p[SMC_SIM_BANDWIDTH] * (fmin(fmax(tau[i], -lim), lim) - tm[i]);
      motor = tm[i];
    } else {
      dx[4 * SMC_N + i] = 0.0;
      motor = tau[i];
    }
    made[i] = motor * (1.0 + p[SMC_SIM_RIPPLE] * sin(p[SMC_SIM_RIPPLE_WAVENUMBER] * angle)) +
              p[SMC_SIM_COGGING] * sin(p[SMC_SIM_COGGING_WAVENUMBER] * angle);
    if (elastic) {
      ts[i] = transmitted(p, th[i] - q[i], om[i] - v[i]);
      effort[i] = ts[i] - load[i];
    } else {
      effort[i] = made[i] - load[i];
    }
  }
  acceleration(w, q, v, effort, dx + SMC_N);
  for (i = 0; i < SMC_N; ++i) {
    dx[i] = v[i];
    if (elastic) {
      dx[2 * SMC_N + i] = om[i];
      dx[3 * SMC_N + i] = (made[i] - ts[i]) / w->drive[i * SMC_SIM_DRIVE_PARAMS + SMC_SIM_INERTIA];
    } else {
      dx[2 * SMC_N + i] = 0.0;
      dx[3 * SMC_N + i] = 0.0;
    }
  }
}

static void advance_driven(const smc_sim_world *w, const double *phases, double *x,
                           const double *tau, double t, double h) {
  rk4(w, phases, driven_derivative, SMC_SIM_STATE, x, tau, t, h);
}

void smc_sim_advance_driven(const smc_sim_world *w, double *x, const double *tau, double t,
                            double h) {
  double phases[2 * SMC_SIM_MAX_TERMS * SMC_N];
  if (w->drive == NULL || w->terms < 0 || w->terms > SMC_SIM_MAX_TERMS) return;
  phases_of(w, phases);
  advance_driven(w, phases, x, tau, t, h);
}

static void encoder(const smc_sim_world *w, const double *q, const double *z, double *out) {
  int i;
  for (i = 0; i < SMC_N; ++i) {
    const double noisy = q[i] + w->noise_counts * w->resolution[i] * z[i];
    out[i] = nearbyint(noisy / w->resolution[i]) * w->resolution[i];  /* half to even */
  }
}

/* The controller's step at one sample: its row of the reference table (q_d, qd_d, qdd_d,
 * qddd_d) and the measured positions. */
static int control(smc_state *state, const double *r, const double *meas, double *tau) {
  smc_reference ref;
  int i;
  for (i = 0; i < SMC_N; ++i) {
    ref.q[i] = r[i];
    ref.qd[i] = r[SMC_N + i];
    ref.qdd[i] = r[2 * SMC_N + i];
    ref.qddd[i] = r[3 * SMC_N + i];
  }
  return SMC(step)(state, meas, NULL, &ref, tau);
}

/* Row k of the logs every run writes. */
static void log_sample(long k, const double *q, const double *v, const double *meas,
                       const double *tau, double *log_q, double *log_v, double *log_q_meas,
                       double *log_tau) {
  const size_t row = sizeof(double) * SMC_N;
  memcpy(log_q + k * SMC_N, q, row);
  memcpy(log_v + k * SMC_N, v, row);
  memcpy(log_q_meas + k * SMC_N, meas, row);
  memcpy(log_tau + k * SMC_N, tau, row);
}

/* The driven loop: smc_sim_run with w->drive set. */
static int run_driven(const smc_sim_world *w, const double *phases, smc_state *state,
                      const smc_gains *gains, long steps, const double *refs,
                      const double *noise, double *q, double *log_q, double *log_v,
                      double *log_q_meas, double *log_tau, int *log_status, double *log_drive) {
  double x[SMC_SIM_STATE] = {0}, meas[SMC_N], tau[SMC_N], line[SMC_SIM_MAX_DELAY * SMC_N] = {0};
  double applied[SMC_N];
  const double *sensed = (w->drive_flags & SMC_SIM_MOTOR_ENCODER) &&
                         (w->drive_flags & SMC_SIM_ELASTIC) ? x + 2 * SMC_N : x;
  const size_t row = sizeof(double) * SMC_N;
  const double h = w->td / w->substeps;
  double t = 0.0;
  long k;
  int i, status, head = 0;
  memcpy(x, q, row);
  memcpy(x + 2 * SMC_N, q, row);
  encoder(w, sensed, noise, meas);
  status = SMC(init)(state, gains, meas);
  if (status != 0) return status;
  for (k = 0; k < steps; ++k) {
    encoder(w, sensed, noise + (k + 1) * SMC_N, meas);
    log_status[k] = control(state, refs + k * 4 * SMC_N, meas, tau);
    log_sample(k, x, x + SMC_N, meas, tau, log_q, log_v, log_q_meas, log_tau);
    if (log_drive != NULL) memcpy(log_drive + k * 3 * SMC_N, x + 2 * SMC_N, 3 * row);
    if (w->delay > 0) {  /* the oldest command out, this one in */
      memcpy(applied, line + head * SMC_N, row);
      memcpy(line + head * SMC_N, tau, row);
      head = (head + 1) % w->delay;
    } else {
      memcpy(applied, tau, row);
    }
    advance_driven(w, phases, x, applied, t, h);
    for (i = 0; i < SMC_SIM_STATE; ++i) {
      if (!isfinite(x[i])) {
        memcpy(q, x, row);
        return (int)(k + 1);
      }
    }
    t += w->substeps * h;
  }
  memcpy(q, x, row);
  return 0;
}

int smc_sim_run(const smc_sim_world *w, smc_state *state, const smc_gains *gains, long steps,
                const double *refs, const double *noise, double *q, double *log_q, double *log_v,
                double *log_q_meas, double *log_tau, int *log_status, double *log_drive) {
  double v[SMC_N] = {0}, meas[SMC_N], tau[SMC_N];
  const double h = w->td / w->substeps;
  double t = 0.0;
  double phases[2 * SMC_SIM_MAX_TERMS * SMC_N];
  long k;
  int i, status;
  if (w->terms < 0 || w->terms > SMC_SIM_MAX_TERMS || w->substeps < 1 || w->delay < 0 ||
      w->delay > SMC_SIM_MAX_DELAY) {
    return SMC_C(ERR_NULL);
  }
  phases_of(w, phases);
  if (w->drive != NULL) {
    return run_driven(w, phases, state, gains, steps, refs, noise, q, log_q, log_v, log_q_meas,
                      log_tau, log_status, log_drive);
  }
  encoder(w, q, noise, meas);
  status = SMC(init)(state, gains, meas);
  if (status != 0) return status;
  for (k = 0; k < steps; ++k) {
    encoder(w, q, noise + (k + 1) * SMC_N, meas);
    log_status[k] = control(state, refs + k * 4 * SMC_N, meas, tau);
    log_sample(k, q, v, meas, tau, log_q, log_v, log_q_meas, log_tau);
    advance(w, phases, q, v, tau, t, h);
    for (i = 0; i < SMC_N; ++i) {
      if (!isfinite(q[i]) || !isfinite(v[i])) return (int)(k + 1);
    }
    t += w->substeps * h;
  }
  return 0;
}
