/* Runs COUNT_STEPS controller steps along a recorded run and prints nothing: the host counts
 * the instructions QEMU executes for two values of COUNT_STEPS, and their difference over the
 * extra steps is what one step costs on the target (smcgen.verify.targets.step_instructions). */
#include "recorded_run.h"
#include "smc_robot.h"
#include "run_row.h"

#ifndef COUNT_STEPS
#define COUNT_STEPS 1
#endif

volatile smc_real sink; /* keeps the torques observable, so nothing is optimised away */

int main(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  int k;
  SMC(default_gains)(&g);
  g.law = RUN_LAW;
  for (k = 0; k < COUNT_STEPS; ++k) {
    run_row(k, q, &ref);
    if (k == 0 && SMC(init)(&s, &g, q) < 0) return 1;
    (void)SMC(step)(&s, q, 0, &ref, tau);
    sink = tau[0];
  }
  return 0;
}
