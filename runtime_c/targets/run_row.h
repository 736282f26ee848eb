/* Row k of the recorded run (recorded_run.h) as the controller reads it: the measured
 * position and the reference. Shared by the target programs that replay a run. */
#ifndef SMC_RUN_ROW_H
#define SMC_RUN_ROW_H

static void run_row(int k, smc_real q[SMC_N], smc_reference *ref) {
  const run_real *row = run_data[k % RUN_STEPS]; /* the step's precision */
  int i;
  for (i = 0; i < SMC_N; ++i) {
    q[i] = (smc_real)row[i];
    ref->q[i] = (smc_real)row[SMC_N + i];
    ref->qd[i] = (smc_real)row[2 * SMC_N + i];
    ref->qdd[i] = (smc_real)row[3 * SMC_N + i];
    ref->qddd[i] = (smc_real)row[4 * SMC_N + i];
  }
}

#endif
