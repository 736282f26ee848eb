/* Processor-in-the-loop firmware: the controller runs on the target (under QEMU) and the plant
 * on the host, one sample per period. The host writes one line per request into the FIFO
 * PIL_IN and reads the answer from PIL_OUT (semihosting file I/O, which blocks QEMU until the
 * host has written, so target and plant stay in lockstep):
 *   i q0[N]                          -> status            (init)
 *   s q[N] q_d[N] qd_d[N] qdd_d[N] qddd_d[N] -> status tau[N]   (step, velocity estimated)
 *   x                                -> the program ends
 * Numbers travel as %.17g text, so every double arrives exactly; the float build rounds them
 * once, as the host's float build does. Each step runs between smc_mark_begin/end, so the host
 * can count its instructions from QEMU's execution log (smcgen.verify.pil). */
#include <stdio.h>
#include <stdlib.h>

#include "markers.h"
#include "smc_robot.h"


static char line[64 * 5 * SMC_N];

static const char *numbers(const char *p, smc_real *out, int count) {
  int i;
  for (i = 0; i < count; ++i) {
    char *end;
    out[i] = (smc_real)strtod(p, &end);
    p = end;
  }
  return p;
}

int main(void) {
  smc_gains g;
  smc_state s;
  smc_reference ref;
  smc_real q[SMC_N], tau[SMC_N];
  FILE *in = fopen(PIL_IN, "r");
  FILE *out = fopen(PIL_OUT, "w");
  int i, status;
  if (!in || !out) return 2;
  smc_mark_begin(); /* an empty pair first: the markers' own cost, subtracted by the host */
  smc_mark_end();
  SMC(default_gains)(&g);
  g.law = PIL_LAW;
  while (fgets(line, sizeof line, in)) {
    const char *p = line + 1;
    if (line[0] == 'x') break;
    if (line[0] == 'i') {
      (void)numbers(p, q, SMC_N);
      fprintf(out, "%d\n", SMC(init)(&s, &g, q));
    } else if (line[0] == 's') {
      p = numbers(p, q, SMC_N);
      p = numbers(p, ref.q, SMC_N);
      p = numbers(p, ref.qd, SMC_N);
      p = numbers(p, ref.qdd, SMC_N);
      (void)numbers(p, ref.qddd, SMC_N);
      smc_mark_begin();
      status = SMC(step)(&s, q, 0, &ref, tau);
      smc_mark_end();
      fprintf(out, "%d", status);
      for (i = 0; i < SMC_N; ++i) fprintf(out, " %.17g", (double)tau[i]);
      fprintf(out, "\n");
    } else {
      fprintf(out, "? %c\n", line[0]);
    }
    fflush(out);
  }
  fclose(out);
  return 0;
}
