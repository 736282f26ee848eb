/* A fixed-rate control loop as an integrator would write it, against a toy plant so it runs
 * anywhere: the plant is the known model itself (qdd = M0^-1 (tau - C0 qd - G0)), integrated
 * with semi-implicit Euler. On hardware, replace plant_step by the drive I/O and a timer wait.
 * Usage: control_loop [steps]; prints the tracking error over the second half of the run. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "smc_robot.h"

static void plant_step(smc_real q[SMC_N], smc_real qd[SMC_N], const smc_real tau[SMC_N], smc_real dt) {
  smc_real M[SMC_N * SMC_N], f[SMC_N], rhs[SMC_N], qdd[SMC_N];
  int i, j;
  SMC(M0)(q, M);
  SMC(f)(q, qd, f);
  /* qdd = f + M^-1 tau: one Gauss-Jordan solve is enough for an example. */
  for (i = 0; i < SMC_N; ++i) rhs[i] = tau[i];
  for (j = 0; j < SMC_N; ++j) {
    smc_real p = M[j + j * SMC_N];
    int r;
    for (i = 0; i < SMC_N; ++i) M[j + i * SMC_N] /= p;
    rhs[j] /= p;
    for (r = 0; r < SMC_N; ++r) {
      smc_real m;
      if (r == j) continue;
      m = M[r + j * SMC_N];
      for (i = 0; i < SMC_N; ++i) M[r + i * SMC_N] -= m * M[j + i * SMC_N];
      rhs[r] -= m * rhs[j];
    }
  }
  for (i = 0; i < SMC_N; ++i) {
    qdd[i] = f[i] + rhs[i];
    qd[i] += dt * qdd[i];
    q[i] += dt * qd[i];
  }
}

int main(int argc, char **argv) {
  long steps = argc > 1 ? atol(argv[1]) : 4000;
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], qd[SMC_N], tau[SMC_N], q0[SMC_N];
  smc_real worst = 0;
  long k;
  int i, status;
  SMC(default_gains)(&g);
  for (i = 0; i < SMC_N; ++i) {
    q0[i] = (smc_real)0.5;
    q[i] = q0[i];
    qd[i] = 0;
  }
  status = SMC(init)(&s, &g, q);
  if (status < 0) {
    fprintf(stderr, "init failed: %d\n", status);
    return 1;
  }
  for (k = 0; k < steps; ++k) {
    /* Track a slow sinusoid (0.25 Hz, 0.1 rad) about the start posture on every joint; a
     * (1 - cos) ramp keeps the reference at rest at t = 0, smooth up to jerk. */
    const double w = 2 * 3.141592653589793 * 0.25, t = (double)k * (double)g.td;
    for (i = 0; i < SMC_N; ++i) {
      ref.q[i] = q0[i] + (smc_real)(0.1 * (1 - cos(w * t)));
      ref.qd[i] = (smc_real)(0.1 * w * sin(w * t));
      ref.qdd[i] = (smc_real)(0.1 * w * w * cos(w * t));
      ref.qddd[i] = (smc_real)(-0.1 * w * w * w * sin(w * t));
    }
    status = SMC(step)(&s, q, NULL, &ref, tau);
    if (status < 0) {
      fprintf(stderr, "step %ld failed: %d\n", k, status);
      return 1;
    }
    for (i = 0; i < 10; ++i) plant_step(q, qd, tau, g.td / 10);
    for (i = 0; i < SMC_N; ++i) {
      smc_real e = q[i] - ref.q[i];
      if (e < 0) e = -e;
      if (k > steps / 2 && e > worst) worst = e;
    }
  }
  printf("%ld steps, max |q - q_d| over the second half = %.3g rad\n", steps, (double)worst);
  return worst < (smc_real)1e-2 ? 0 : 1;
}
