/* Runs the controller along a recorded run on the target and prints every torque, so the host
 * can compare the target's arithmetic and C library with its own. The run is in recorded_run.h
 * (written by smcgen.verify.targets): RUN_STEPS samples of q (N), then q_d, qd_d, qdd_d, qddd_d. */
#include <stdio.h>

#include "recorded_run.h"
#include "smc_robot.h"
#include "run_row.h"

int main(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  int k, i, status;
  SMC(default_gains)(&g);
  g.law = RUN_LAW;
  for (k = 0; k < RUN_STEPS; ++k) {
    run_row(k, q, &ref);
    if (k == 0 && SMC(init)(&s, &g, q) < 0) return 1;
    status = SMC(step)(&s, q, 0, &ref, tau);
    printf("%d", status);
    for (i = 0; i < SMC_N; ++i) printf(" %.17g", (double)tau[i]);
    printf("\n");
  }
  return 0;
}
