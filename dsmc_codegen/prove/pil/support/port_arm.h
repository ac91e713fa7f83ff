/* Cortex-M port (QEMU microbit / mps2-an386): semihosting output,
 * SysTick (24-bit, core clock) as the time base.  Under
 * `-icount shift=N,align=off,sleep=off` SysTick advances exactly with the
 * retired-instruction count; the host converts ticks to instructions. */
#ifndef PIL_PORT_H
#define PIL_PORT_H
#include <stdint.h>

#define PIL_ROM
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
typedef uint32_t PIL_TICK_T;
#define PIL_NOW() (SYST_CVR)
#define PIL_DIFF(a, b) (((a) - (b)) & 0x00FFFFFFu)   /* down-counter */
#define PIL_START() do { } while (0)
#define PIL_OVF() 0

void pil_semi_flush(void);
void pil_semi_putc(char c);
void pil_semi_exit(int code);

static void pil_init(void)
{
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u;                  /* enable, processor clock, no IRQ */
}
#define pil_putc(c) pil_semi_putc(c)
#define pil_flush() pil_semi_flush()
#define pil_exit(c) pil_semi_exit(c)
#endif
