/* Behaviour of the generated controller's C API: status codes, first torque, NaN handling,
 * saturation with anti-windup, reentrancy, gains validation, and what a careless caller can do
 * to the state (never initialise it, write gains into it, feed NaN forever). Built for double,
 * float, ASan+UBSan and -Ofast (where isfinite() may be folded away). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "smc_robot.h"

#ifdef SMC_USE_FLOAT
#define TOL 1e-4
#else
#define TOL 1e-10
#endif

static int failures = 0;
#define CHECK(cond, what)                                              \
  do {                                                                 \
    if (!(cond)) {                                                     \
      fprintf(stderr, "FAIL %s:%d: %s\n", __FILE__, __LINE__, what);   \
      ++failures;                                                      \
    }                                                                  \
  } while (0)

static unsigned long rng_state = 12345u;
static double uniform(double lo, double hi) {
  rng_state = rng_state * 1103515245u + 12345u;
  return lo + (hi - lo) * (double)((rng_state >> 8) & 0xFFFFu) / 65535.0;
}

static double rel_err(const smc_real *a, const smc_real *b, int n) {
  double num = 0, den = 0;
  int i;
  for (i = 0; i < n; ++i) {
    num += ((double)a[i] - (double)b[i]) * ((double)a[i] - (double)b[i]);
    den += (double)b[i] * (double)b[i];
  }
  return sqrt(num) / (den > 0 ? sqrt(den) : 1.0);
}

static void rest_reference(smc_reference *ref, const smc_real *q) {
  int i;
  for (i = 0; i < SMC_N; ++i) {
    ref->q[i] = q[i];
    ref->qd[i] = ref->qdd[i] = ref->qddd[i] = 0;
  }
}

static void random_posture(smc_real *q) {
  int i;
  for (i = 0; i < SMC_N; ++i) q[i] = (smc_real)uniform(0.2, 0.9);
}

static void test_first_torque_holds_the_arm(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], G[SMC_N], tau[SMC_N];
  int status;
  SMC(default_gains)(&g);
  random_posture(q);
  status = SMC(init)(&s, &g, q);
  CHECK(status == SMC_C(OK), "init at a reachable posture is OK");
  SMC(G0)(q, G);
  CHECK(rel_err(s.tau, G, SMC_N) < TOL, "torque after init equals G0");
  rest_reference(&ref, q);
  status = SMC(step)(&s, q, NULL, &ref, tau);
  CHECK(status == SMC_C(OK), "step at rest is OK");
  /* At rest on the reference every error is zero, sign(0) = 0 and the torque stays G0. */
  CHECK(rel_err(tau, G, SMC_N) < TOL, "first step at rest keeps the holding torque");
}

static void test_nonfinite_input_leaves_state(void) {
  smc_gains g;
  smc_state s, before;
  smc_reference ref;
  smc_real q[SMC_N], bad[SMC_N], tau[SMC_N];
  int i, status;
  SMC(default_gains)(&g);
  random_posture(q);
  SMC(init)(&s, &g, q);
  rest_reference(&ref, q);
  for (i = 0; i < 5; ++i) SMC(step)(&s, q, NULL, &ref, tau);
  memcpy(&before, &s, sizeof s);
  memcpy(bad, q, sizeof q);
  bad[SMC_N / 2] = (smc_real)NAN;
  status = SMC(step)(&s, bad, NULL, &ref, tau);
  CHECK(status == SMC_C(ERR_NONFINITE), "NaN position is refused");
  CHECK(s.missed == before.missed + 1, "the refused sample is counted");
  before.missed = s.missed;
  CHECK(memcmp(&before, &s, sizeof s) == 0, "otherwise the state is untouched by a NaN sample");
  CHECK(memcmp(tau, s.tau, sizeof tau) == 0, "last valid torque written");
  bad[SMC_N / 2] = (smc_real)INFINITY;
  status = SMC(step)(&s, q, bad, &ref, tau);
  CHECK(status == SMC_C(ERR_NONFINITE), "infinite velocity is refused");
  ref.qddd[0] = (smc_real)NAN;
  status = SMC(step)(&s, q, NULL, &ref, tau);
  CHECK(status == SMC_C(ERR_NONFINITE), "NaN reference is refused");
  before.missed += 2;
  CHECK(memcmp(&before, &s, sizeof s) == 0, "state still untouched but for the count");
  ref.qddd[0] = 0;
  status = SMC(step)(&s, q, NULL, &ref, tau);
  CHECK(status >= 0 && s.missed == 0, "the next valid sample continues and clears the count");
}

static void test_errors(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  memset(&s, 0, sizeof s);
  random_posture(q);
  rest_reference(&ref, q);
  CHECK(SMC(step)(&s, q, NULL, &ref, tau) == SMC_C(ERR_NOT_INITIALIZED), "not initialised");
  CHECK(tau[0] == 0, "zero torque before init");
  SMC(default_gains)(&g);
  CHECK(SMC(init)(NULL, &g, q) == SMC_C(ERR_NULL), "NULL state");
  CHECK(SMC(init)(&s, &g, NULL) == SMC_C(ERR_NULL), "NULL q0");
  CHECK(SMC(step)(&s, q, NULL, &ref, NULL) == SMC_C(ERR_NULL), "NULL torque");
#if SMC_C(HAS_LAW_NSOTSMC)
  g.beta[0] = (smc_real)2.5;
  CHECK(SMC(init)(&s, &g, q) == SMC_C(ERR_BAD_GAINS), "beta outside (1, 2)");
#endif
  SMC(default_gains)(&g);
  g.td = 0;
  CHECK(SMC(init)(&s, &g, q) == SMC_C(ERR_BAD_GAINS), "zero sampling period");
  SMC(default_gains)(&g);
  g.law = 7;
  CHECK(SMC(init)(&s, &g, q) == SMC_C(ERR_BAD_GAINS), "unknown law");
  SMC(default_gains)(&g);
  g.tau_max[1] = (smc_real)NAN;
  CHECK(SMC(init)(&s, &g, q) == SMC_C(ERR_BAD_GAINS), "NaN gain");
  SMC(default_gains)(&g);
  CHECK(SMC(init)(&s, &g, q) >= 0, "valid again");
  g.td = -1;
  CHECK(SMC(set_gains)(&s, &g) == SMC_C(ERR_BAD_GAINS), "set_gains validates");
}

static void test_saturation_antiwindup(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N], M[SMC_N * SMC_N], Mu[SMC_N];
  int i, j, k, status = 0, saturated = 0;
  SMC(default_gains)(&g);
  random_posture(q);
  SMC(init)(&s, &g, q);
  for (i = 0; i < SMC_N; ++i) g.tau_max[i] = (smc_real)0.05;
  CHECK(SMC(set_gains)(&s, &g) == SMC_C(OK), "tighter limits accepted");
  rest_reference(&ref, q);
  ref.q[0] += (smc_real)0.3; /* a large error drives the torque into the limits */
  for (k = 0; k < 50; ++k) {
    status = SMC(step)(&s, q, NULL, &ref, tau);
    saturated |= status == SMC_C(SATURATED);
    for (i = 0; i < SMC_N; ++i) CHECK(fabs((double)tau[i]) <= (double)g.tau_max[i], "within limits");
  }
  CHECK(saturated, "saturation reported");
  SMC(M0)(q, M);
  for (i = 0; i < SMC_N; ++i) {
    double acc = 0;
    for (j = 0; j < SMC_N; ++j) acc += (double)M[i + j * SMC_N] * (double)s.u[j];
    Mu[i] = (smc_real)acc;
  }
  CHECK(rel_err(Mu, s.tau, SMC_N) < 100 * TOL, "U follows the applied torque (anti-windup)");
}

static void drive(smc_state *s, int k, double phase, smc_real *tau) {
  smc_reference ref;
  smc_real q[SMC_N];
  int i;
  for (i = 0; i < SMC_N; ++i) {
    q[i] = (smc_real)(0.5 + 0.01 * sin(phase + 0.01 * k + i));
    ref.q[i] = (smc_real)0.5;
    ref.qd[i] = ref.qdd[i] = ref.qddd[i] = 0;
  }
  SMC(step)(s, q, NULL, &ref, tau);
}

static void test_reentrancy(void) {
  smc_gains g;
  smc_state a, b, a1, b1;
  smc_real q0[SMC_N], ta[SMC_N], tb[SMC_N], ta1[SMC_N], tb1[SMC_N];
  int i, k, same = 1;
  SMC(default_gains)(&g);
  for (i = 0; i < SMC_N; ++i) q0[i] = (smc_real)0.5;
  SMC(init)(&a, &g, q0);
  SMC(init)(&b, &g, q0);
  a1 = a;
  b1 = b;
  for (k = 0; k < 200; ++k) { /* interleaved */
    drive(&a, k, 0.0, ta);
    drive(&b, k, 1.0, tb);
  }
  for (k = 0; k < 200; ++k) drive(&a1, k, 0.0, ta1); /* each alone */
  for (k = 0; k < 200; ++k) drive(&b1, k, 1.0, tb1);
  for (i = 0; i < SMC_N; ++i) same &= ta[i] == ta1[i] && tb[i] == tb1[i];
  CHECK(same, "two interleaved instances give the torques of one each");
  CHECK(memcmp(ta, tb, sizeof ta) != 0, "and the two runs differ");
}

static int all_zero(const smc_real *tau) {
  int i, z = 1;
  for (i = 0; i < SMC_N; ++i) z &= tau[i] == 0;
  return z;
}

static int bounded(const smc_real *tau, const smc_gains *g) {
  int i, ok = 1;
  for (i = 0; i < SMC_N; ++i) ok &= fabs((double)tau[i]) <= (double)g->tau_max[i];
  return ok;
}

/* Stack garbage, zeroed memory and random bytes: never a torque. */
static void test_uninitialised_state_is_refused(void) {
  static const unsigned char patterns[] = {0x00, 0xFF, 0xA5, 0x41, 0x7F};
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  unsigned char *bytes = (unsigned char *)&s;
  size_t i, p;
  random_posture(q);
  rest_reference(&ref, q);
  SMC(default_gains)(&g);
  for (p = 0; p < sizeof patterns + 20; ++p) {
    for (i = 0; i < sizeof s; ++i)
      bytes[i] = p < sizeof patterns ? patterns[p] : (unsigned char)(uniform(0, 255.99));
    tau[0] = 1;
    CHECK(SMC(step)(&s, q, NULL, &ref, tau) == SMC_C(ERR_NOT_INITIALIZED), "garbage state refused");
    CHECK(all_zero(tau), "zero torque from a garbage state");
    CHECK(SMC(reset)(&s, q) == SMC_C(ERR_NOT_INITIALIZED), "reset refuses a garbage state");
    CHECK(SMC(set_gains)(&s, &g) == SMC_C(ERR_NOT_INITIALIZED), "set_gains too");
  }
  CHECK(SMC(init)(&s, &g, q) == SMC_C(OK), "init accepts whatever memory it is given");
}

/* Gains written straight into the state: re-checked by every step, never a torque beyond the
 * drive limits. */
static void test_gains_written_into_the_state(void) {
  smc_gains g, limits;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  int c, status;
  SMC(default_gains)(&limits);
  random_posture(q);
  rest_reference(&ref, q);
  for (c = 0; c < 13; ++c) {
    SMC(default_gains)(&g);
    SMC(init)(&s, &g, q);
    switch (c) {
      case 0: s.gains.tau_max[0] = (smc_real)NAN; break;
      case 1: s.gains.tau_max[1] = -1; break;
      case 2: s.gains.tau_max[2] = limits.tau_max[2] * 2; break; /* above the drive limit */
      case 3: s.gains.tau_max[0] = (smc_real)INFINITY; break;
      case 4: s.gains.td = (smc_real)NAN; break;
      case 5: s.gains.td = -s.gains.td; break;
      case 6: s.gains.estimator = 9; break;
      case 7: s.gains.law = -1; break;
#if SMC_C(HAS_LAW_NSOTSMC)
      case 8: /* a law's gain is re-checked while that law runs (the one that reads it) */
        s.gains.law = SMC_C(LAW_NSOTSMC);
        s.gains.beta[0] = 2;
        break;
#endif
      case 9: s.gains.lowpass_hz = (smc_real)1 / s.gains.td; break; /* above Nyquist */
      case 10: s.gains.max_missed = -1; break;
      case 11: s.gains.tau_max[3 % SMC_N] = (smc_real)NAN; break;
      default: s.gains.lowpass_zeta = 0; break;
    }
    tau[0] = 1;
    status = SMC(step)(&s, q, NULL, &ref, tau);
    CHECK(status == SMC_C(ERR_BAD_GAINS), "gains written into the state are re-checked");
    CHECK(all_zero(tau), "zero torque with invalid gains in the state");
    CHECK(SMC(set_gains)(&s, &g) == SMC_C(OK), "set_gains repairs the state");
    CHECK(SMC(step)(&s, q, NULL, &ref, tau) >= 0, "and the next step runs");
  }
  SMC(default_gains)(&g);
  g.tau_max[0] = limits.tau_max[0] * (smc_real)1.01;
  CHECK(SMC(init)(&s, &g, q) == SMC_C(ERR_BAD_GAINS), "tau_max above the drive limit refused");
}

/* A sensor that stays NaN: the last torque is held max_missed times, then zero, latched. */
static void test_timeout_latches_zero_torque(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], bad[SMC_N], tau[SMC_N];
  int k, status;
  SMC(default_gains)(&g);
  g.max_missed = 3;
  random_posture(q);
  rest_reference(&ref, q);
  SMC(init)(&s, &g, q);
  for (k = 0; k < 5; ++k) SMC(step)(&s, q, NULL, &ref, tau);
  memcpy(bad, q, sizeof q);
  bad[0] = (smc_real)NAN;
  for (k = 0; k < 3; ++k) {
    status = SMC(step)(&s, bad, NULL, &ref, tau);
    CHECK(status == SMC_C(ERR_NONFINITE) && memcmp(tau, s.tau, sizeof tau) == 0,
          "refused samples up to max_missed hold the torque");
  }
  status = SMC(step)(&s, bad, NULL, &ref, tau);
  CHECK(status == SMC_C(ERR_TIMEOUT) && all_zero(tau), "one more: timeout, zero torque");
  status = SMC(step)(&s, q, NULL, &ref, tau);
  CHECK(status == SMC_C(ERR_TIMEOUT) && all_zero(tau), "latched: a valid sample does not clear it");
  CHECK(SMC(reset)(&s, q) >= 0, "reset clears the fault");
  CHECK(SMC(step)(&s, q, NULL, &ref, tau) >= 0, "and the controller runs again");
}

#if SMC_C(HAS_LAW_NSOTSMC)
/* Every legal beta, both estimators, joints at rest for 10 s: with the low-pass estimator the
 * filter states, and so |mu2|, decay through the subnormal range to 0, where a power computed
 * as |x|^2 / |x|^beta once gave 0/0 and froze the robot. Never a refused sample. */
static void test_any_legal_beta_at_rest(void) {
  static const double betas[] = {1.0001, 1.05, 1.2, 1.5, 1.7, 1.9, 1.9999};
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], qk[SMC_N], tau[SMC_N];
  size_t b;
  int est, k, i, refused = 0, unbounded = 0;
  random_posture(q);
  rest_reference(&ref, q);
  for (b = 0; b < sizeof betas / sizeof betas[0]; ++b) {
    for (est = 0; est < 2; ++est) {
      SMC(default_gains)(&g);
      for (i = 0; i < SMC_N; ++i) g.beta[i] = (smc_real)betas[b];
      g.estimator = est;
      SMC(init)(&s, &g, q);
      for (k = 0; k < 20000; ++k) {
        /* one small jump of the measured posture excites the estimator; then rest */
        for (i = 0; i < SMC_N; ++i) qk[i] = q[i] + (k >= 100 ? (smc_real)1e-4 : 0);
        refused += SMC(step)(&s, qk, NULL, &ref, tau) < 0;
        unbounded += !bounded(tau, &g) || !isfinite((double)tau[0]);
      }
    }
  }
  CHECK(refused == 0, "no refused sample at rest for any legal beta");
  CHECK(unbounded == 0, "torques finite and bounded");
}
#endif

/* Every law the controller holds, at rest and then switched to each other one every 50
 * samples: never a refused sample, the torque finite and within its limits throughout, and no
 * jump at a switch (at rest every law's own torque is near G0; `smcgen verify` measures the
 * bumpless bound on a moving arm). */
static void test_every_law_and_every_switch(void) {
  static const int codes[] = SMC_C(LAW_CODES);
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N], prev[SMC_N];
  int a, b, k, i, ok = 1, bounded = 1;
  random_posture(q);
  rest_reference(&ref, q);
  for (a = 0; a < SMC_C(LAWS); ++a) {
    SMC(default_gains)(&g);
    g.law = codes[a];
    CHECK(SMC(init)(&s, &g, q) >= 0, "every law initialises");
    for (k = 0; k < 200; ++k) ok &= SMC(step)(&s, q, NULL, &ref, tau) >= 0;
    for (b = 0; b < SMC_C(LAWS); ++b) {
      memcpy(prev, tau, sizeof prev);
      g.law = codes[b];
      CHECK(SMC(set_gains)(&s, &g) == SMC_C(OK), "a switch to any law is accepted");
      for (k = 0; k < 50; ++k) {
        ok &= SMC(step)(&s, q, NULL, &ref, tau) >= 0;
        for (i = 0; i < SMC_N; ++i)
          ok &= tau[i] == tau[i] && fabs((double)tau[i]) <= (double)g.tau_max[i];
        if (k == 0) /* the switch sample: a step, no jump (1 N m covers any law at rest) */
          for (i = 0; i < SMC_N; ++i) bounded &= fabs((double)(tau[i] - prev[i])) < 1.0;
      }
    }
  }
  CHECK(ok, "every law and every switch: no refused sample, torque finite and limited");
  CHECK(bounded, "the torque moves less than 1 N m at a switch at rest");
}

/* td, cutoff and damping changed at run time: accepted and used (the filter follows). */
static void test_td_changes_at_run_time(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  int k, ok = 1;
  SMC(default_gains)(&g);
  g.estimator = SMC_C(ESTIMATOR_LOWPASS);
  random_posture(q);
  rest_reference(&ref, q);
  SMC(init)(&s, &g, q);
  g.td = (smc_real)1e-3;
  g.lowpass_hz = 40;
  g.lowpass_zeta = (smc_real)0.9;
  CHECK(SMC(set_gains)(&s, &g) == SMC_C(OK), "new td and filter accepted");
  for (k = 0; k < 500; ++k) ok &= SMC(step)(&s, q, NULL, &ref, tau) >= 0;
  CHECK(ok, "steps at the new td");
  g.lowpass_hz = (smc_real)500.1; /* Nyquist at 1 ms is 500 Hz */
  CHECK(SMC(set_gains)(&s, &g) == SMC_C(ERR_BAD_GAINS), "cutoff above Nyquist refused");
}

/* tau may be the buffer of any input: the same torques, status and state as with buffers of
 * their own, on a moving reference, with and without measured velocity, under saturation, and
 * for init/reset from the state's own memory (q0 = s.q_prev, gains = &s.gains). */
static void test_outputs_may_alias_the_inputs(void) {
  smc_gains g;
  smc_state s0, s1;
  smc_reference ref;
  smc_real q[SMC_N], qd[SMC_N], tau[SMC_N], buf[SMC_N], tight[SMC_N];
  int i, k, use_qd, which, st0, st1, same = 1;
  SMC(default_gains)(&g);
  for (i = 0; i < SMC_N; ++i) tight[i] = g.tau_max[i] * (smc_real)0.05;
  for (which = 0; which < 6; ++which) {
    for (use_qd = 0; use_qd < 2; ++use_qd) {
      if (which == 5) for (i = 0; i < SMC_N; ++i) g.tau_max[i] = tight[i]; /* saturating */
      random_posture(q);
      SMC(init)(&s0, &g, q);
      s1 = s0;
      for (k = 0; k < 60; ++k) {
        smc_reference r1;
        smc_real *out;
        for (i = 0; i < SMC_N; ++i) {
          q[i] = (smc_real)(0.5 + 0.2 * sin(0.05 * k + i));
          qd[i] = (smc_real)(0.2 * 20.0 * cos(0.05 * k + i) * 0.05);
          ref.q[i] = (smc_real)(0.4 + 0.1 * sin(0.03 * k));
          ref.qd[i] = (smc_real)(0.003 * cos(0.03 * k));
          ref.qdd[i] = ref.qddd[i] = (smc_real)0.001;
        }
        st0 = SMC(step)(&s0, q, use_qd ? qd : NULL, &ref, tau);
        r1 = ref;
        memcpy(buf, q, sizeof buf);
        if (which == 0 || which == 5) { /* tau == q */
          out = buf;
          st1 = SMC(step)(&s1, buf, use_qd ? qd : NULL, &r1, out);
        } else if (which == 4 && use_qd) { /* tau == qd */
          memcpy(buf, qd, sizeof buf);
          out = buf;
          st1 = SMC(step)(&s1, q, buf, &r1, out);
        } else { /* tau == one of the reference's arrays */
          out = which == 1 ? r1.q : which == 2 ? r1.qd : which == 3 ? r1.qdd : r1.qddd;
          st1 = SMC(step)(&s1, q, use_qd ? qd : NULL, &r1, out);
        }
        same &= st0 == st1 && memcmp(tau, out, sizeof tau) == 0 &&
                memcmp(&s0, &s1, sizeof s0) == 0;
      }
    }
  }
  CHECK(same, "tau aliasing q, qd or an array of ref gives the torques of separate buffers");
  SMC(default_gains)(&g);
  random_posture(q);
  SMC(init)(&s0, &g, q);
  for (k = 0; k < 5; ++k) drive(&s0, k, 0.3, tau);
  s1 = s0;
  st0 = SMC(reset)(&s0, s0.q_prev);
  memcpy(buf, s1.q_prev, sizeof buf);
  st1 = SMC(reset)(&s1, buf);
  CHECK(st0 == st1 && memcmp(&s0, &s1, sizeof s0) == 0, "reset at the state's own q_prev");
  st0 = SMC(set_gains)(&s0, &s0.gains);
  CHECK(st0 == SMC_C(OK) && memcmp(&s0, &s1, sizeof s0) == 0, "set_gains of the state's own");
  st0 = SMC(init)(&s0, &s0.gains, s0.q_prev);
  st1 = SMC(init)(&s1, &g, buf);
  CHECK(st0 == st1 && memcmp(&s0, &s1, sizeof s0) == 0, "init from the state's own gains, q");
}

int main(void) {
  test_outputs_may_alias_the_inputs();
  test_uninitialised_state_is_refused();
  test_gains_written_into_the_state();
  test_timeout_latches_zero_torque();
#if SMC_C(HAS_LAW_NSOTSMC)
  test_any_legal_beta_at_rest();
#endif
  test_every_law_and_every_switch();
  test_td_changes_at_run_time();
  test_first_torque_holds_the_arm();
  test_nonfinite_input_leaves_state();
  test_errors();
  test_saturation_antiwindup();
  test_reentrancy();
  if (failures) {
    fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  printf("all API checks passed\n");
  return 0;
}
