/* Adversarial steps for the worst case on the target: each case sets up a state, then one call
 * runs between smc_mark_begin() and smc_mark_end(), whose addresses the host finds in the ELF; it
 * counts the instructions QEMU executes between them (smcgen.verify.targets.worst_case) and reads
 * each case's name and status from what this program prints. The cases reach every branch the
 * step has: each law of the set, both estimators, measured and estimated velocity, saturation
 * with both signs of the error (the next sample re-anchors) and on a tracking sample (the first
 * to saturate), a start far from the reference
 * (the approach's rate lowered at its anchor), both signs of every switching term, a moving
 * reference (tracking, every derivative non-zero, so every term of every law is evaluated),
 * beta across its legal range and near 2 with a subnormal mu2 (sig_powers's second pow), a
 * switch from every law to every other under both estimators (the blend, U taking over),
 * positions where libm's argument reduction is longest under every estimator and velocity
 * source, and every refusal (NULL, garbage state, corrupted gains, non-finite input at the first
 * and the last element, a law that overflows, the sample that latches ERR_TIMEOUT and one after
 * it). The classes are enumerated, not sampled, and the step's control flow has no other paths
 * (its loops run N times). What libm costs depends on its arguments, not only on the path: the
 * host times each libm entry of each call and bounds it by that function's measured worst
 * (smcgen.verify.libm_cost), so the maximum over the cases is the bound the docs quote.
 *
 * Built with -DSMC_PAINT_STACK (and run without the instruction trace), each measured call also
 * reports its stack: the bytes below the caller's stack pointer are painted before the call and
 * the deepest one it changed is found after, libm's frames included. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "recorded_run.h"
#include "markers.h"
#include "smc_robot.h"
#include "run_row.h"


static const int law_codes[] = SMC_C(LAW_CODES);
static const char *const law_names[] = SMC_C(LAW_NAMES);
#define WARMUP 4

static smc_gains gains;
static smc_state state;
static smc_reference ref;
static smc_real q[SMC_N], qd_meas[SMC_N], tau[SMC_N];

#ifdef SMC_PAINT_STACK
#define PAINT_BYTES 12288UL /* over three times the deepest frame chain gcc reports */
#define PAINT 0xA5U
static long last_stack = -1; /* bytes the last measured call used; -1: not measured */

static unsigned long stack_pointer(void) {
  unsigned long sp;
#if defined(__arm__)
  __asm__ volatile("mov %0, sp" : "=r"(sp));
#elif defined(__riscv)
  __asm__ volatile("mv %0, sp" : "=r"(sp));
#else
  sp = (unsigned long)__builtin_frame_address(0);
#endif
  return sp;
}
#endif

static void report(const char *name, const char *detail, int status) {
#ifdef SMC_PAINT_STACK
  printf("%s%s%s %d %ld\n", name, detail[0] ? ":" : "", detail, status, last_stack);
  last_stack = -1;
#else
  printf("%s%s%s %d\n", name, detail[0] ? ":" : "", detail, status);
#endif
}

/* A step with everything set up, measured. Painted, no function is called between the paint
 * and the step, so nothing but the step (and what it calls) writes below the stack pointer. */
static int measured_step(const smc_real *qd) {
  int status;
#ifdef SMC_PAINT_STACK
  const unsigned long sp = stack_pointer();
  volatile unsigned char *const low = (volatile unsigned char *)(sp - PAINT_BYTES);
  unsigned long k;
  for (k = 0; k < PAINT_BYTES; ++k) low[k] = (unsigned char)PAINT;
#endif
  smc_mark_begin();
  status = SMC(step)(&state, q, qd, &ref, tau);
  smc_mark_end();
#ifdef SMC_PAINT_STACK
  for (k = 0; k < PAINT_BYTES && low[k] == (unsigned char)PAINT; ++k) {}
  last_stack = (long)(PAINT_BYTES - k);
#endif
  return status;
}

/* A reference moving on every joint from rest, 0.3 (1 - cos wt) rad at 0.5 Hz with all its
 * derivatives. The samples here are no closed loop (q is the reference plus the error whatever
 * the torque), so a law winds up and saturates within a few samples; measured at the third,
 * the step tracks (neither saturated nor re-anchored) with every derivative non-zero, so every
 * term of every law is evaluated, sig(mu2)^beta with them. */
#define MOVE_AMPLITUDE 0.3
#define MOVE_RATE (2.0 * 3.14159265358979 * 0.5)
#define MOVING_WARMUP 2
static void move(int k, int i) {
  const double x = MOVE_RATE * (double)k * (double)gains.td;
  const double w = MOVE_RATE, a = MOVE_AMPLITUDE;
  ref.q[i] += (smc_real)(a * (1.0 - cos(x)));
  ref.qd[i] += (smc_real)(a * w * sin(x));
  ref.qdd[i] += (smc_real)(a * w * w * cos(x));
  ref.qddd[i] += (smc_real)(-a * w * w * w * sin(x));
}

/* init at row 0 of the run shifted by `offset` rad (and moving, if asked), then `warmup` steps
 * along it: a running state. limit < 1 scales the torque limits down, so that every joint
 * saturates. beta > 0 sets every joint's beta (a law set with N-SSOTSMC). */
static int running_for(int law, int estimator, int measured, smc_real offset, smc_real error,
                       smc_real limit, int moving, double beta, int warmup) {
  int k, i;
  SMC(default_gains)(&gains);
  gains.law = law;
  gains.estimator = estimator;
  for (i = 0; i < SMC_N; ++i) gains.tau_max[i] *= limit;
#if SMC_C(HAS_LAW_NSOTSMC)
  if (beta > 0) for (i = 0; i < SMC_N; ++i) gains.beta[i] = (smc_real)beta;
#else
  (void)beta;
#endif
  for (k = 0; k <= warmup; ++k) {
    run_row(k, q, &ref);
    for (i = 0; i < SMC_N; ++i) {
      ref.q[i] += offset;
      if (moving) move(k, i);
      q[i] = ref.q[i] + error;
      qd_meas[i] = ref.qd[i];
    }
    if (k == 0 && SMC(init)(&state, &gains, q) < 0) return 0;
    if (k < warmup) (void)SMC(step)(&state, q, measured ? qd_meas : 0, &ref, tau);
  }
  return 1;
}

static int running_at(int law, int estimator, int measured, smc_real offset, smc_real error,
                      smc_real limit, int moving, double beta) {
  return running_for(law, estimator, measured, offset, error, limit, moving, beta,
                     moving ? MOVING_WARMUP : WARMUP);
}

/* At rest where the reference is, then a reference accelerating by a subnormal amount: both
 * estimators see exactly zero velocity and acceleration, so mu2 of (6) is that subnormal and,
 * with beta near 2, |mu2|^(beta-1) falls below REAL_MIN: sig_powers's second pow,
 * |mu2|^(2-beta), runs. */
static int subnormal_mu2(int law, int estimator, int measured, double beta) {
  int k, i;
  if (!running_for(law, estimator, measured, 0, 0, 1, 0, beta, 0)) return 0;
  for (i = 0; i < SMC_N; ++i) {
    ref.qd[i] = ref.qdd[i] = ref.qddd[i] = 0;
    ref.q[i] = q[i];
    qd_meas[i] = 0;
  }
  for (k = 0; k < WARMUP; ++k) (void)SMC(step)(&state, q, measured ? qd_meas : 0, &ref, tau);
  for (i = 0; i < SMC_N; ++i)
    ref.qdd[i] = sizeof(smc_real) == sizeof(float) ? (smc_real)-1e-44f : (smc_real)-1e-320;
  return 1;
}

static int running_limited(int law, int estimator, int measured, smc_real offset, smc_real error,
                           smc_real limit) {
  return running_at(law, estimator, measured, offset, error, limit, 0, 0);
}

/* The drives' limits lowered a thousandfold by set_gains on a tracking state: its next sample
 * is the first to saturate (the approach advancing, U then following the applied torque). */
static int first_saturation(void) {
  int i;
  for (i = 0; i < SMC_N; ++i) gains.tau_max[i] *= (smc_real)1e-3;
  return SMC(set_gains)(&state, &gains) == SMC_C(OK);
}

static int running(int law, int estimator, int measured, smc_real offset, smc_real error) {
  return running_limited(law, estimator, measured, offset, error, 1);
}

static int moving(int law, int estimator, int measured, smc_real error, double beta) {
  return running_at(law, estimator, measured, 0, error, 1, 1, beta);
}

/* The largest offset that keeps every joint of the run's first rows (error included) strictly
 * inside |q| <= 100 rad. */
static smc_real within_100(void) {
  double top = 0;
  int k, i;
  for (k = 0; k <= WARMUP; ++k) {
    run_row(k, q, &ref);
    for (i = 0; i < SMC_N; ++i) {
      if (fabs((double)ref.q[i]) > top) top = fabs((double)ref.q[i]);
      if (fabs((double)q[i]) > top) top = fabs((double)q[i]);
    }
  }
  return (smc_real)(100.0 - 2e-3 - top);
}

static void law_cases(int law, const char *name) {
  static const char *const est[] = {"backward", "lowpass"};
  char detail[64];
  int e, m;
  for (e = 0; e < 2; ++e) {
    for (m = 0; m < 2; ++m) {
      const char *v = m ? "measured" : "estimated";
      snprintf(detail, sizeof detail, "%s,%s,error+", est[e], v);
      if (running(law, e, m, 0, (smc_real)1e-3)) report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,error-", est[e], v);
      if (running(law, e, m, 0, (smc_real)-1e-3)) report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,moving,error+", est[e], v);
      if (moving(law, e, m, (smc_real)1e-3, 0)) report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,moving,error-", est[e], v);
      if (moving(law, e, m, (smc_real)-1e-3, 0)) report(name, detail, measured_step(m ? qd_meas : 0));
#if SMC_C(HAS_LAW_NSOTSMC)
      if (law == SMC_C(LAW_NSOTSMC)) { /* beta near both ends of (1, 2) and off the sqrt path */
        static const double betas[] = {1.01, 1.7, 1.99};
        int b;
        for (b = 0; b < 3; ++b) {
          snprintf(detail, sizeof detail, "%s,%s,moving,beta %g", est[e], v, betas[b]);
          if (moving(law, e, m, (smc_real)1e-3, betas[b]))
            report(name, detail, measured_step(m ? qd_meas : 0));
        }
        snprintf(detail, sizeof detail, "%s,%s,subnormal mu2,beta 1.99", est[e], v);
        if (subnormal_mu2(law, e, m, 1.99)) report(name, detail, measured_step(m ? qd_meas : 0));
        snprintf(detail, sizeof detail, "%s,%s,subnormal mu2,beta 1.99,first saturation", est[e], v);
        if (subnormal_mu2(law, e, m, 1.99) && first_saturation())
          report(name, detail, measured_step(m ? qd_meas : 0));
      }
#endif
      snprintf(detail, sizeof detail, "%s,%s,far start", est[e], v); /* approach rate lowered */
      if (running_for(law, e, m, 0, (smc_real)0.5, 1, 0, 0, 0))
        report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,saturate+", est[e], v);
      if (running_limited(law, e, m, 0, (smc_real)0.5, (smc_real)1e-3))
        report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,first saturation", est[e], v);
      if (running(law, e, m, 0, (smc_real)1e-3) && first_saturation())
        report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,saturate-", est[e], v);
      if (running_limited(law, e, m, 0, (smc_real)-0.5, (smc_real)1e-3))
        report(name, detail, measured_step(m ? qd_meas : 0));
    }
  }
  /* Positions where sin/cos reduce their argument longest (newlib's Payne-Hanek path): the
   * bounds the docs quote (|q| <= 100 rad, the largest finite float) under every estimator and
   * velocity source, the ones between with the backward estimator. */
  for (e = 0; e < 2; ++e) {
    for (m = 0; m < 2; ++m) {
      const char *v = m ? "measured" : "estimated";
      snprintf(detail, sizeof detail, "%s,%s,angle 1e2", est[e], v);
      if (running(law, e, m, within_100(), (smc_real)1e-3))
        report(name, detail, measured_step(m ? qd_meas : 0));
      snprintf(detail, sizeof detail, "%s,%s,angle 3e38", est[e], v);
      if (running(law, e, m, (smc_real)3e38, 0)) report(name, detail, measured_step(m ? qd_meas : 0));
    }
  }
  if (running(law, 0, 0, (smc_real)1e6, (smc_real)1e-3)) report(name, "angle 1e6", measured_step(0));
  if (running(law, 0, 0, (smc_real)1e18, 0)) report(name, "angle 1e18", measured_step(0));
}

int main(void) {
  int l, k, status;
  const int laws = (int)(sizeof law_codes / sizeof law_codes[0]);
  smc_mark_begin();
  smc_mark_end();
  report("calibration", "", 0);
  for (l = 0; l < laws; ++l) law_cases(law_codes[l], law_names[l]);
  /* A switch of law, from every law to every other, on a moving reference under both
   * estimators, tracking and on the first saturated sample: the blend starts (torque laws) or
   * U takes over the applied torque. */
  for (l = 0; l < laws; ++l) {
    int to, e, sat;
    for (to = 0; to < laws; ++to) {
      for (e = 0; e < 4; ++e) {
        char detail[96];
        sat = e / 2;
        if (to == l) continue;
        snprintf(detail, sizeof detail, "%s to %s,%s%s", law_names[l], law_names[to],
                 (e % 2) ? "lowpass" : "backward", sat ? ",saturating" : "");
        if (!moving(law_codes[l], e % 2, 0, (smc_real)1e-3, 0)) continue;
        gains.law = law_codes[to];
        if (sat) {
          if (!first_saturation()) continue;
        } else {
          (void)SMC(set_gains)(&state, &gains);
        }
        report("switch", detail, measured_step(0));
      }
    }
  }
  /* Refusals. */
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  smc_mark_begin();
  status = SMC(step)(&state, q, 0, &ref, 0);
  smc_mark_end();
  report("refuse", "NULL tau", status);
  smc_mark_begin();
  status = SMC(step)(0, q, 0, &ref, tau);
  smc_mark_end();
  report("refuse", "NULL state", status);
  smc_mark_begin();
  status = SMC(step)(&state, 0, 0, &ref, tau);
  smc_mark_end();
  report("refuse", "NULL q", status);
  {
    smc_state garbage;
    memset(&garbage, 0xA5, sizeof garbage);
    smc_mark_begin();
    status = SMC(step)(&garbage, q, 0, &ref, tau);
    smc_mark_end();
    report("refuse", "garbage state", status);
  }
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  state.gains.tau_max[SMC_N - 1] = (smc_real)-1; /* the last gain checked */
  report("refuse", "corrupted gains", measured_step(0));
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  q[0] = (smc_real)NAN;
  report("refuse", "NaN first input", measured_step(0));
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  ref.qddd[SMC_N - 1] = (smc_real)NAN;
  report("refuse", "NaN last input", measured_step(0));
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  for (k = 0; k < SMC_N; ++k) /* C0 qd overflows */
    qd_meas[k] = sizeof(smc_real) == sizeof(float) ? (smc_real)1e30f : (smc_real)1e200;
  report("refuse", "law overflows", measured_step(qd_meas));
  (void)running(law_codes[0], 0, 0, 0, (smc_real)1e-3);
  q[0] = (smc_real)NAN;
  for (k = 0; k < state.gains.max_missed; ++k) (void)SMC(step)(&state, q, 0, &ref, tau);
  report("refuse", "timeout latches", measured_step(0));
  report("refuse", "timeout latched", measured_step(0));
  return 0;
}
