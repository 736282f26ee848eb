/* libm's cost on the arguments the host chose: each row of libm_args.h is one call of the
 * function it names, run between smc_mark_begin() and smc_mark_end(), so the host times that
 * call's libm entry from QEMU's instruction log as it times the entries inside a step
 * (smcgen.verify.libm_cost). Built in the precision of the step it bounds: the float build
 * calls the float functions, as the generated code does. */
#include <math.h>

#include "libm_args.h" /* LIBM_ROWS; libm_fn[] (LIBM_SIN ...), libm_x[], libm_y[] */
#include "markers.h"

#ifdef SMC_USE_FLOAT
#define SIN sinf
#define COS cosf
#define POW powf
#define EXP expf
#define SQRT sqrtf
#else
#define SIN sin
#define COS cos
#define POW pow
#define EXP exp
#define SQRT sqrt
#endif

volatile libm_real libm_sink; /* keeps every result, so no call is dropped */

/* Called through volatile pointers, so that every row enters the library's function: the
 * compiler can neither inline one (sqrt as an instruction, whose call is only the NaN path)
 * nor fold it, in any build of this file. */
static libm_real (*volatile const unary[])(libm_real) = {
    [LIBM_SIN] = SIN, [LIBM_COS] = COS, [LIBM_EXP] = EXP, [LIBM_SQRT] = SQRT};
static libm_real (*volatile const binary)(libm_real, libm_real) = POW;

int main(void) {
  long k;
  smc_mark_begin(); /* an empty pair first: the markers' own cost */
  smc_mark_end();
  for (k = 0; k < LIBM_ROWS; ++k) {
    const libm_real x = libm_x[k], y = libm_y[k];
    libm_real r;
    smc_mark_begin();
    r = libm_fn[k] == LIBM_POW ? binary(x, y) : unary[libm_fn[k]](x);
    smc_mark_end();
    libm_sink = r;
  }
  return 0;
}
