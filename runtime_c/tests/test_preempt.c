/* A step preempting set_gains, as the control ISR preempts the main loop: the main loop
 * alternates two gain sets with set_gains while a POSIX interval timer runs step in its signal
 * handler. Each step must return ERR_BUSY (holding the last torque, the sample counted) or
 * the torque one of the two complete gain sets gives from the same state: never a mixture.
 * The same loop writing the gains without set_gains (a plain byte copy, as an assignment is)
 * must show mixtures, so the check can fail. */
#define _XOPEN_SOURCE 700
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/time.h>

#include "smc_robot.h"

static smc_state s;
static smc_gains a, b;
static smc_real q[SMC_N], tau[SMC_N];
static smc_reference ref;
static volatile sig_atomic_t ticks, busy, pure, torn, busy_wrong;

/* Runs `candidate` on a copy of `before` whose gains are complete: the torque it gives. */
static int step_with(const smc_state *before, const smc_gains *g, smc_real out[SMC_N]) {
  smc_state c = *before;
  c.gains = *g;
  c.magic = SMC_C(MAGIC);
  return SMC(step)(&c, q, 0, &ref, out);
}

static void on_tick(int sig) {
  smc_state before = s;
  smc_real ta[SMC_N], tb[SMC_N];
  int status, sa, sb;
  (void)sig;
  ++ticks;
  status = SMC(step)(&s, q, 0, &ref, tau);
  if (status == SMC_C(ERR_BUSY)) {
    ++busy;
    if (memcmp(tau, before.tau, sizeof tau) != 0 || s.missed != before.missed + 1UL) ++busy_wrong;
    return;
  }
  sa = step_with(&before, &a, ta);
  sb = step_with(&before, &b, tb);
  if ((status == sa && memcmp(tau, ta, sizeof tau) == 0) ||
      (status == sb && memcmp(tau, tb, sizeof tau) == 0)) {
    ++pure;
  } else {
    ++torn;
  }
  if (status == SMC_C(ERR_TIMEOUT)) (void)SMC(reset)(&s, q);
}

/* A plain copy, byte by byte, with nothing marking the state meanwhile. */
static void naive_set(const smc_gains *g) {
  volatile unsigned char *to = (volatile unsigned char *)&s.gains;
  const unsigned char *from = (const unsigned char *)g;
  size_t k;
  for (k = 0; k < sizeof s.gains; ++k) to[k] = from[k];
}

static void spin(unsigned n) {
  volatile unsigned k;
  for (k = 0; k < n; ++k) {}
}

/* Until both kinds of tick were seen often enough (or 40000 ticks, a few seconds). */
static void run(int use_set_gains) {
  struct itimerval every = {{0, 100}, {0, 100}}, off = {{0, 0}, {0, 0}};
  unsigned k = 0;
  ticks = busy = pure = torn = busy_wrong = 0;
  (void)SMC(init)(&s, &a, q);
  setitimer(ITIMER_REAL, &every, 0);
  while (ticks < 40000 && !(pure > 200 && (use_set_gains ? busy > 200 : torn > 20))) {
    const smc_gains *g = (k++ & 1U) ? &b : &a;
    if (use_set_gains) {
      if (SMC(set_gains)(&s, g) != SMC_C(OK)) ++busy_wrong;
    } else {
      naive_set(g);
    }
    spin(500U + (k * 7919U) % 1500U);
  }
  setitimer(ITIMER_REAL, &off, 0);
}

int main(void) {
  struct sigaction act;
  smc_reference r0;
  int i, failures = 0;
  memset(&act, 0, sizeof act);
  act.sa_handler = on_tick;
  sigemptyset(&act.sa_mask);
  sigaction(SIGALRM, &act, 0);
  SMC(default_gains)(&a);
  b = a;
  /* One field early in the struct and one late: a copy torn between them is a mixture. */
  for (i = 0; i < SMC_N; ++i) {
#if SMC_C(HAS_LAW_NSOTSMC)
    b.lambda[i] *= (smc_real)1.25;
#endif
    b.tau_max[i] *= (smc_real)0.75;
  }
  b.approach_rate *= (smc_real)0.5;
  memset(&r0, 0, sizeof r0);
  for (i = 0; i < SMC_N; ++i) {
    r0.q[i] = (smc_real)(0.1 * (i + 1));
    q[i] = r0.q[i] + (smc_real)1e-2; /* an error, so every changed gain acts */
  }
  ref = r0;

  run(1);
  printf("set_gains: %d ticks, %d busy, %d pure, %d torn\n", (int)ticks, (int)busy, (int)pure,
         (int)torn);
  if (torn != 0 || busy_wrong != 0 || busy == 0 || pure == 0) {
    fprintf(stderr, "FAIL: a step preempting set_gains saw a mixture or a wrong hold\n");
    ++failures;
  }
  run(0);
  printf("plain copy: %d ticks, %d pure, %d torn\n", (int)ticks, (int)pure, (int)torn);
  if (torn == 0) {
    fprintf(stderr, "FAIL: the plain copy showed no mixture: the check cannot fail\n");
    ++failures;
  }
  return failures ? 1 : 0;
}
