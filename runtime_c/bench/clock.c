/* The core clock under load, measured rather than read from /proc/cpuinfo (a VM reports its
 * nominal clock, not the boost it runs at): 128 dependent integer adds per iteration, one cycle
 * of latency each, so adds per second is cycles per second. Best of five rounds; x86-64 only.
 * Prints GHz (and the sum, so the loop is not optimised away). */
#include <stdio.h>
#include <time.h>
#define ADD4 "add %1, %0\n\t" "add %1, %0\n\t" "add %1, %0\n\t" "add %1, %0\n\t"
#define ADD32 ADD4 ADD4 ADD4 ADD4 ADD4 ADD4 ADD4 ADD4
int main(void) {
  unsigned long x = 0, y = 1, i, n = 20000000UL;
  struct timespec a, b;
  double best = 1e30;
  int r;
  for (r = 0; r < 5; ++r) {
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < n; ++i) __asm__ volatile(ADD32 ADD32 ADD32 ADD32 : "+r"(x) : "r"(y));
    clock_gettime(CLOCK_MONOTONIC, &b);
    double t = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    if (t < best) best = t;
  }
  printf("%.4f %lu\n", 128.0 * n / best / 1e9, x);
  return 0;
}
