/* Two empty functions whose entries the host finds in the ELF: QEMU's execution log between
 * them is one call's instructions (smcgen.verify.targets.marked_counts). */
#ifndef SMC_MARKERS_H
#define SMC_MARKERS_H

__attribute__((noinline)) void smc_mark_begin(void) { __asm volatile("" ::: "memory"); }
__attribute__((noinline)) void smc_mark_end(void) { __asm volatile("" ::: "memory"); }

#endif
