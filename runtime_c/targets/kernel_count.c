/* Calls one M0 + df/dt candidate COUNT_CALLS times and prints nothing: as in count_test.c, the
 * host counts the instructions QEMU executes for two values of COUNT_CALLS, and their
 * difference over the extra calls is one call's cost on the target
 * (smcgen.verify.targets.kernel_instructions). The candidate is smcgen's ctrl_dyn, or a peer
 * that generates code (verify/peers.py) named by PEER_CASADI or PEER_CPPADCG: the same
 * quantities in the same layout, in double. */
#include "smc_robot.h"

#ifndef COUNT_CALLS
#define COUNT_CALLS 1
#endif

#if defined(PEER_CASADI)
int PEER_CASADI(const double** arg, double** res, long long int* iw, double* w, int mem);
#elif defined(PEER_CPPADCG)
void PEER_CPPADCG(const double* x, double* y);
#endif

volatile double sink; /* keeps the outputs observable, so nothing is optimised away */

int main(void) {
  static double x[3 * SMC_N], y[SMC_N * SMC_N + SMC_N];
  int i, k;
  for (i = 0; i < 3 * SMC_N; ++i) x[i] = 0.1 * (i % 7) + 0.05 * (i / 7) - 0.3; /* q, qd, qdd */
  for (k = 0; k < COUNT_CALLS; ++k) {
#if defined(PEER_CASADI)
    const double* arg[3] = {x, x + SMC_N, x + 2 * SMC_N};
    double* res[1] = {y};
    long long int iw[1];
    double w[1];
    (void)PEER_CASADI(arg, res, iw, w, 0);
#elif defined(PEER_CPPADCG)
    PEER_CPPADCG(x, y);
#else
    SMC(ctrl_dyn)(x, x + SMC_N, x + 2 * SMC_N, y);
#endif
    sink = y[SMC_N * SMC_N];
  }
  return 0;
}
