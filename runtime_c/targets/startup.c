/* Minimal start-up for the MPS2 Cortex-M boards QEMU emulates (AN500: Cortex-M7, AN386:
 * Cortex-M4): a vector table at address 0, the FPU switched on, then newlib's crt0 (with
 * semihosting, rdimon) which clears .bss, calls main and reports the exit code to the host. */
extern void _start(void);
extern unsigned long __stack_top;

void reset_handler(void);
void fault_handler(void);

void reset_handler(void) {
  /* CPACR: full access to coprocessors 10 and 11 (the FPU) before any floating-point code. */
  *(volatile unsigned long *)0xE000ED88UL |= (0xFUL << 20);
  __asm volatile("dsb\n\tisb");
  _start();
  for (;;) {
  }
}

void fault_handler(void) {
  for (;;) {
  }
}

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top), reset_handler, fault_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0, fault_handler,
    fault_handler};
