/* White-box tests of the controller's static helpers, built by including the generated
 * controller source (-DSMC_CONTROLLER_SOURCE='"<robot>_controller.c"'):
 *   test_law_helpers            sig(x)^beta, sig(x)^(2-beta) over a (beta, x) grid: finite, right
 *                               sign, within a few ulp of long-double powl (0, subnormal, huge x)
 *   test_law_helpers coeffs HZ ZETA TD
 *                               prints the Tustin low-pass coefficients the step uses, so the
 *                               Python tests can compare them with python-control. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The runtime's names first: the controller source defines its shorthands (N, R, real) as
 * macros, which would rename what smc_robot.h builds from them after it. */
#include "smc_robot.h"
#include SMC_CONTROLLER_SOURCE

#ifdef SMC_USE_FLOAT
#define EPS 1.1920929e-07L
#define TINY 1.4e-45L
#else
#define EPS 2.220446049250313e-16L
#define TINY 4.9406564584124654e-324L
#endif

#if SMC_C(HAS_LAW_NSOTSMC)
static int failures = 0;

static void check_one(real x, real beta, real got, long double want, const char *what) {
  long double err;
  if (fabsl(want) > (long double)REAL_MAX) want = copysignl((long double)REAL_MAX, want);
  err = fabsl((long double)got - want);
  if (!is_finite(got) || err > 8 * EPS * fabsl(want) + 2 * TINY ||
      (x != 0 && got != 0 && (got > 0) != (x > 0))) {
    fprintf(stderr, "FAIL %s: x = %.17Lg, beta = %.17Lg: got %.17Lg, want %.17Lg\n", what,
            (long double)x, (long double)beta, (long double)got, want);
    ++failures;
  }
}

static int grid(void) {
  static const double betas[] = {1.0000001, 1.01, 1.2, 1.333, 1.5, 1.7, 1.9, 1.99, 1.9999999};
  static const double mags[] = {0.0, 5e-324, 1e-310, 2.2250738585072014e-308, 1e-300, 1e-200,
                                1.4e-45, 1e-40, 1.1754943508222875e-38, 1e-30, 1e-12, 1e-6,
                                0.3, 1.0, 2.5, 1e6, 1e30, 3.4e38, 1e100, 1e300,
                                1.7976931348623157e308};
  size_t b, m;
  int sgn, count = 0;
  for (b = 0; b < sizeof betas / sizeof betas[0]; ++b) {
    for (m = 0; m < sizeof mags / sizeof mags[0]; ++m) {
      for (sgn = -1; sgn <= 1; sgn += 2) {
        const real beta = (real)betas[b];
        const real x = (real)(sgn * mags[m]);
        const long double ax = fabsl((long double)x);
        real pb, p2b;
        sig_powers(x, beta, &pb, &p2b);
        check_one(x, beta, pb, copysignl(powl(ax, (long double)beta), (long double)x),
                  "sig^beta");
        check_one(x, beta, p2b, copysignl(powl(ax, 2.0L - (long double)beta), (long double)x),
                  "sig^(2-beta)");
        ++count;
      }
    }
    { /* an infinite argument (which the step never passes) still gives finite powers */
      real pb, p2b;
      sig_powers((real)INFINITY, (real)betas[b], &pb, &p2b);
      if (!is_finite(pb) || !is_finite(p2b)) {
        fprintf(stderr, "FAIL: infinite x gave a non-finite power\n");
        ++failures;
      }
    }
  }
  printf("%d (beta, x) pairs checked, %d failures\n", count, failures);
  return failures != 0;
}
#endif

int main(int argc, char **argv) {
  if (argc == 5 && strcmp(argv[1], "coeffs") == 0) {
    SMC(gains) g;
    lowpass_coeffs f;
    int i;
    SMC(default_gains)(&g);
    g.lowpass_hz = (real)atof(argv[2]);
    g.lowpass_zeta = (real)atof(argv[3]);
    g.td = (real)atof(argv[4]);
    lowpass_design(&g, &f);
    for (i = 0; i < 4; ++i) printf("%.17g ", (double)f.a[i]);
    printf("%.17g %.17g %.17g %.17g %.17g\n", (double)f.b[0], (double)f.b[1], (double)f.c[0],
           (double)f.c[1], (double)f.d);
    return 0;
  }
#if SMC_C(HAS_LAW_NSOTSMC)
  return grid();
#else
  printf("no N-SSOTSMC in this controller: no sig powers to check\n");
  return 0;
#endif
}
