/* smc_replay: run the controller over a recorded CSV stream of samples and references.
 *
 * Input (stdin), one sample per line, comma-separated, a header line first:
 *   q[N], qd_ref[N]... precisely: q_0..q_{N-1}, q_d_0.., qd_d_0.., qdd_d_0.., qddd_d_0..  (5N)
 *   optionally followed by N measured velocities (6N columns): then they are used.
 * The first line initialises the controller at rest at its q. Output (stdout):
 *   status,tau_0..tau_{N-1} per input line.
 * Options: --law nsotsmc|sosmc, --estimator backward|lowpass. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "smc_robot.h"

#define MAX_COLS (6 * SMC_N)

static int parse_line(char *line, double *vals) {
  int count = 0;
  char *p = line;
  while (*p && *p != '\n' && *p != '\r') {
    char *end;
    double v;
    if (count >= MAX_COLS) return -1;
    v = strtod(p, &end);
    if (end == p) return -1;
    vals[count++] = v;
    p = end;
    while (*p == ' ') ++p;
    if (*p == ',') ++p;
  }
  return count;
}

int main(int argc, char **argv) {
  static char line[65536];
  double vals[MAX_COLS];
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], qd[SMC_N], tau[SMC_N];
  long lineno = 1;
  int i, a, first = 1;
  SMC(default_gains)(&g);
  for (a = 1; a + 1 < argc; a += 2) {
    if (!strcmp(argv[a], "--law")) {
      static const char *const names[] = SMC_C(LAW_NAMES);
      static const int codes[] = SMC_C(LAW_CODES);
      int l, found = 0;
      for (l = 0; l < SMC_C(LAWS); ++l)
        if (!strcmp(argv[a + 1], names[l])) {
          g.law = codes[l];
          found = 1;
        }
      if (!found) {
        fprintf(stderr, "smc_replay: --law %s: not a law of this controller\n", argv[a + 1]);
        return 2;
      }
    } else if (!strcmp(argv[a], "--estimator")) {
      g.estimator = !strcmp(argv[a + 1], "backward") ? SMC_C(ESTIMATOR_BACKWARD)
                                                     : SMC_C(ESTIMATOR_LOWPASS);
    } else {
      fprintf(stderr, "smc_replay: unknown option %s\n", argv[a]);
      return 2;
    }
  }
  if (!fgets(line, sizeof line, stdin)) {
    fprintf(stderr, "smc_replay: empty input\n");
    return 2;
  }
  printf("status");
  for (i = 0; i < SMC_N; ++i) printf(",tau_%d", i);
  printf("\n");
  while (fgets(line, sizeof line, stdin)) {
    int n = parse_line(line, vals), status;
    ++lineno;
    if (n != 5 * SMC_N && n != 6 * SMC_N) {
      fprintf(stderr, "smc_replay: line %ld: expected %d or %d numbers, got %d\n", lineno,
              5 * SMC_N, 6 * SMC_N, n);
      return 2;
    }
    for (i = 0; i < SMC_N; ++i) {
      q[i] = (smc_real)vals[i];
      ref.q[i] = (smc_real)vals[SMC_N + i];
      ref.qd[i] = (smc_real)vals[2 * SMC_N + i];
      ref.qdd[i] = (smc_real)vals[3 * SMC_N + i];
      ref.qddd[i] = (smc_real)vals[4 * SMC_N + i];
      if (n == 6 * SMC_N) qd[i] = (smc_real)vals[5 * SMC_N + i];
    }
    if (first) {
      status = SMC(init)(&s, &g, q);
      if (status < 0) {
        fprintf(stderr, "smc_replay: init failed with status %d\n", status);
        return 1;
      }
      first = 0;
    }
    status = SMC(step)(&s, q, n == 6 * SMC_N ? qd : NULL, &ref, tau);
    printf("%d", status);
    for (i = 0; i < SMC_N; ++i) printf(",%.17g", (double)tau[i]);
    printf("\n");
  }
  return 0;
}
