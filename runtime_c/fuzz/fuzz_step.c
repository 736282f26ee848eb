/* libFuzzer target for the generated controller and kernels (clang -fsanitize=fuzzer,address,
 * undefined). The input is read as raw doubles, so NaN, infinities, subnormals and huge values
 * all occur. The first bytes choose the law, the estimator, measured velocities, a legal beta
 * per joint in (1, 2) and a small max_missed, so the timeout is reached too. Built also with
 * -Ofast (SMC_FUZZ_FAST_MATH), where the library's NaN checks must still hold. Properties,
 * checked on every input:
 *   - every torque written is finite and within the limits, whatever the input;
 *   - a non-finite input gives ERR_NONFINITE and the last valid torque, or ERR_TIMEOUT and zero
 *     torque once more than max_missed samples in a row were refused;
 *   - finite positions within the limits give finite kernel outputs. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "smc_robot.h"

static const double q_min[SMC_N] = SMC_FUZZ_Q_MIN;
static const double q_max[SMC_N] = SMC_FUZZ_Q_MAX;

static size_t take(const uint8_t **data, size_t *size, double *out, size_t count) {
  size_t i, got = 0;
  for (i = 0; i < count; ++i) {
    if (*size >= sizeof(double)) {
      memcpy(&out[i], *data, sizeof(double));
      *data += sizeof(double);
      *size -= sizeof(double);
      ++got;
    } else {
      out[i] = 0.0;
    }
  }
  return got;
}

/* On the bits, like the library: isfinite() may be folded away under -Ofast. */
static int finite_one(double x) {
  uint64_t b;
  memcpy(&b, &x, sizeof b);
  return (b & 0x7FF0000000000000ULL) != 0x7FF0000000000000ULL;
}

static int finite_all(const double *x, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!finite_one(x[i])) return 0;
  return 1;
}

static void check_torque(const smc_gains *g, const double *tau) {
  int i;
  for (i = 0; i < SMC_N; ++i)
    if (!finite_one(tau[i]) || fabs(tau[i]) > g->tau_max[i]) abort();
}

/* Room for the largest output of the folder's kernels (SMC_KERNELS). */
#define SMC_KERNEL(name, inputs, size) double name[size];
typedef union { SMC_KERNELS } kernel_out;
#undef SMC_KERNEL

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static const int codes[] = SMC_C(LAW_CODES); /* every law the controller holds */
  smc_gains g;
  smc_state s;
  smc_reference ref;
  double q[SMC_N], qd[SMC_N], tau[SMC_N], before[SMC_N], out[sizeof(kernel_out) / sizeof(double)];
  int i, k, status;
  uint8_t mode;
  if (size < 1) return 0;
  mode = data[0];
  ++data;
  --size;
  SMC(default_gains)(&g);
  g.law = codes[((mode & 1) | ((mode >> 5) << 1)) % SMC_C(LAWS)];
  g.estimator = (mode >> 1) & 1;
  g.max_missed = (mode >> 3) & 3;
#if SMC_C(HAS_LAW_NSOTSMC)
  for (i = 0; i < SMC_N; ++i) { /* beta in (1, 2): 1 + (b + 1) / 257 */
    uint8_t b = size > (size_t)(SMC_N + i) ? data[SMC_N + i] : 128;
    g.beta[i] = 1.0 + (b + 1.0) / 257.0;
  }
#endif
  /* Start at a posture inside the limits, scaled by the input's first bytes. */
  for (i = 0; i < SMC_N; ++i) {
    uint8_t b = size > (size_t)i ? data[i] : 128;
    q[i] = q_min[i] + (q_max[i] - q_min[i]) * (b / 255.0);
  }
  if (SMC(init)(&s, &g, q) < 0) abort(); /* a posture within the limits must initialise */
  check_torque(&g, s.tau);
  for (k = 0; k < 12 && size > 0; ++k) {
    take(&data, &size, q, SMC_N);
    take(&data, &size, qd, SMC_N);
    take(&data, &size, ref.q, SMC_N);
    take(&data, &size, ref.qd, SMC_N);
    take(&data, &size, ref.qdd, SMC_N);
    take(&data, &size, ref.qddd, SMC_N);
    if (size > 0) { /* a byte with its low bit set switches the law before this sample */
      uint8_t sw = data[0];
      ++data;
      --size;
      if (sw & 1) {
        g.law = codes[(sw >> 1) % SMC_C(LAWS)];
        if (SMC(set_gains)(&s, &g) != SMC_C(OK)) abort(); /* valid gains, initialised state */
      }
    }
    memcpy(before, s.tau, sizeof before);
    status = SMC(step)(&s, q, (mode & 4) ? qd : NULL, &ref, tau);
    check_torque(&g, tau);
    if (status == SMC_C(ERR_TIMEOUT)) {
      for (i = 0; i < SMC_N; ++i)
        if (tau[i] != 0.0) abort();
    } else if (!finite_all(q, SMC_N) || ((mode & 4) && !finite_all(qd, SMC_N)) ||
               !finite_all(ref.q, SMC_N) || !finite_all(ref.qd, SMC_N) ||
               !finite_all(ref.qdd, SMC_N) || !finite_all(ref.qddd, SMC_N)) {
      if (status != SMC_C(ERR_NONFINITE) || memcmp(tau, before, sizeof tau) != 0) abort();
    } else if (status < 0 && (status != SMC_C(ERR_NUMERIC) ||
                              memcmp(tau, before, sizeof tau) != 0)) {
      abort(); /* finite input: only a numeric refusal, holding the torque */
    }
    /* Kernels at a posture clamped into the limits must be finite. */
    for (i = 0; i < SMC_N; ++i) {
      double x = finite_one(q[i]) ? q[i] : 0.0;
      q[i] = x < q_min[i] ? q_min[i] : (x > q_max[i] ? q_max[i] : x);
      qd[i] = finite_one(qd[i]) && fabs(qd[i]) < 10.0 ? qd[i] : 1.0;
    }
    /* Every kernel the folder holds (the header's list), at qdd = qd. */
#define SMC_KERNEL(name, inputs, size)                  \
    SMC(name)(SMC_ARGS_##inputs(q, qd, qd), out);       \
    if (!finite_all(out, size)) abort();
    SMC_KERNELS
#undef SMC_KERNEL
  }
  return 0;
}
