/* Runs COUNT_STEPS controller steps along a recorded run and prints nothing: the host counts
 * the instructions QEMU executes for two values of COUNT_STEPS, and their difference over the
 * extra steps is what one step costs on the target (smcgen.verify.cortexm.step_instructions). */
#include "recorded_run.h"
#include "smc_robot.h"

#ifndef COUNT_STEPS
#define COUNT_STEPS 1
#endif

volatile smc_real sink; /* keeps the torques observable, so nothing is optimised away */

int main(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  int k, i;
  SMC(default_gains)(&g);
  g.law = RUN_LAW;
  for (k = 0; k < COUNT_STEPS; ++k) {
    const double *row = run_data[k % RUN_STEPS];
    for (i = 0; i < SMC_N; ++i) {
      q[i] = (smc_real)row[i];
      ref.q[i] = (smc_real)row[SMC_N + i];
      ref.qd[i] = (smc_real)row[2 * SMC_N + i];
      ref.qdd[i] = (smc_real)row[3 * SMC_N + i];
      ref.qddd[i] = (smc_real)row[4 * SMC_N + i];
    }
    if (k == 0 && SMC(init)(&s, &g, q) < 0) return 1;
    (void)SMC(step)(&s, q, 0, &ref, tau);
    sink = tau[0];
  }
  return 0;
}
