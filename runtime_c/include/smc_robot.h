/* Robot-independent names for one generated robot, chosen at compile time:
 *   -DSMC_ROBOT=ets_marse -DSMC_ROBOT_UPPER=ETS_MARSE -DSMC_HEADER='"ets_marse.h"'
 * The runtime's programs and tests are written once against these names. */
#ifndef SMC_ROBOT_H
#define SMC_ROBOT_H

#include SMC_HEADER

#define SMC_CAT_(a, b) a##_##b
#define SMC_CAT(a, b) SMC_CAT_(a, b)
#define SMC(name) SMC_CAT(SMC_ROBOT, name)
#define SMC_C(name) SMC_CAT(SMC_ROBOT_UPPER, name)

#define SMC_N SMC_C(N)
/* The folder's kernels: define SMC_KERNEL(name, inputs, out_size), then expand SMC_KERNELS; the
 * inputs' token (Q, Q_QD, Q_QD_QDD) picks the arguments, SMC_ARGS_<inputs>(q, qd, qdd). */
#define SMC_KERNELS SMC_KERNELS_(SMC_ROBOT_UPPER)
#define SMC_KERNELS_(upper) SMC_KERNELS__(upper) /* not SMC_C, so that SMC() works inside */
#define SMC_KERNELS__(upper) upper##_KERNELS
#define SMC_ARGS_Q(q, qd, qdd) q
#define SMC_ARGS_Q_QD(q, qd, qdd) q, qd
#define SMC_ARGS_Q_QD_QDD(q, qd, qdd) q, qd, qdd
typedef SMC(real) smc_real;
typedef SMC(gains) smc_gains;
typedef SMC(state) smc_state;
typedef SMC(reference) smc_reference;

#endif
