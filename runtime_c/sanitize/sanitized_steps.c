/* Every law of the generated controller stepped under AddressSanitizer and UndefinedBehavior-
 * Sanitizer (smcgen verify builds it with -fsanitize=address,undefined and no recovery, so an
 * out-of-bounds read in a law's C, a local's or a struct member's that no compiler warns of,
 * ends the run with the sanitizer's report). Deterministic: an LCG draws the start postures
 * within the limits, the measured velocities and the law switches; the reference is a smooth
 * motion about the start. Each torque must be finite and within the drive limits.
 * Usage: sanitized_steps [RUNS [STEPS]] (default 24 runs of 400 steps). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "smc_robot.h"

static const double q_min[SMC_N] = SMC_Q_MIN;
static const double q_max[SMC_N] = SMC_Q_MAX;
static uint64_t lcg = 0x9E3779B97F4A7C15ULL;

static double uniform(void) { /* [0, 1) */
  lcg = lcg * 6364136223846793005ULL + 1442695040888963407ULL;
  return (double)(lcg >> 11) / 9007199254740992.0;
}

int main(int argc, char **argv) {
  static const int codes[] = SMC_C(LAW_CODES);
  const int runs = argc > 1 ? atoi(argv[1]) : 24, steps = argc > 2 ? atoi(argv[2]) : 400;
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], qd[SMC_N], q0[SMC_N], tau[SMC_N];
  int r, k, i;
  for (r = 0; r < runs; ++r) {
    SMC(default_gains)(&g);
    g.law = codes[r % SMC_C(LAWS)];
    g.estimator = (r / SMC_C(LAWS)) & 1;
    for (i = 0; i < SMC_N; ++i)
      q0[i] = (smc_real)(q_min[i] + (q_max[i] - q_min[i]) * (0.1 + 0.8 * uniform()));
    if (SMC(init)(&s, &g, q0) != 0) {
      fprintf(stderr, "run %d: init refused a posture within the limits\n", r);
      return 3;
    }
    for (k = 0; k < steps; ++k) {
      const double t = k * (double)g.td;
      if (uniform() < 0.02) { /* a switch to another law, as a supervisor would */
        g.law = codes[(int)(uniform() * SMC_C(LAWS)) % SMC_C(LAWS)];
        if (SMC(set_gains)(&s, &g) != SMC_C(OK)) {
          fprintf(stderr, "run %d, step %d: set_gains refused valid gains\n", r, k);
          return 3;
        }
      }
      for (i = 0; i < SMC_N; ++i) {
        const double w = 2.0 + i;
        ref.q[i] = (smc_real)(q0[i] + 0.1 * sin(w * t));
        ref.qd[i] = (smc_real)(0.1 * w * cos(w * t));
        ref.qdd[i] = (smc_real)(-0.1 * w * w * sin(w * t));
        ref.qddd[i] = (smc_real)(-0.1 * w * w * w * cos(w * t));
        q[i] = ref.q[i] + (smc_real)(0.01 * (uniform() - 0.5));
        qd[i] = ref.qd[i] + (smc_real)(0.1 * (uniform() - 0.5));
      }
      (void)SMC(step)(&s, q, (r & 2) ? qd : NULL, &ref, tau);
      for (i = 0; i < SMC_N; ++i)
        if (!isfinite((double)tau[i]) || fabs((double)tau[i]) > (double)g.tau_max[i]) {
          fprintf(stderr, "run %d, step %d: tau[%d] = %g outside the drive limit\n", r, k, i,
                  (double)tau[i]);
          return 4;
        }
    }
  }
  printf("%d runs x %d steps, every law, under ASan + UBSan: clean\n", runs, steps);
  return 0;
}
