/* STM8S208 port for sdcc + ucsim (sstm8): output through the ucsim
 * simulator interface (simif, enabled with -I if=rom[0x7fff],out=FILE),
 * TIM1 at prescaler 1 on fMASTER = fCPU = 16 MHz HSI counts cycles
 * (PIL_TIM1_PSC = p - 1 divides by p, for steps beyond 65535 cycles). */
#ifndef PIL_PORT_H
#define PIL_PORT_H
#include <stdint.h>

#define PIL_ROM
#define PIL_SIF     (*(volatile uint8_t *)0x7fffu)
#define CLK_CKDIVR  (*(volatile uint8_t *)0x50C6u)
#define TIM1_CR1    (*(volatile uint8_t *)0x5250u)
#define TIM1_SR1    (*(volatile uint8_t *)0x5255u)
#define TIM1_EGR    (*(volatile uint8_t *)0x5257u)
#define TIM1_CNTRH  (*(volatile uint8_t *)0x525Eu)
#define TIM1_CNTRL  (*(volatile uint8_t *)0x525Fu)
#define TIM1_PSCRH  (*(volatile uint8_t *)0x5260u)
#define TIM1_PSCRL  (*(volatile uint8_t *)0x5261u)
#define TIM1_ARRH   (*(volatile uint8_t *)0x5262u)
#define TIM1_ARRL   (*(volatile uint8_t *)0x5263u)

typedef uint16_t PIL_TICK_T;
/* Latch with two `mov longmem,longmem` so both reads are the same code
 * whatever sdcc's register allocation does around them. */
static volatile uint8_t pil_h0, pil_l0, pil_h1, pil_l1;
#define PIL_T0(t) do { pil_h0 = TIM1_CNTRH; pil_l0 = TIM1_CNTRL; (void)(t); } while (0)
#define PIL_T1(t) do { pil_h1 = TIM1_CNTRH; pil_l1 = TIM1_CNTRL; (void)(t); } while (0)
#define PIL_DIFF(a, b) ((uint32_t)(uint16_t)(                   \
        (uint16_t)(((uint16_t)pil_h1 << 8) | pil_l1) -           \
        (uint16_t)(((uint16_t)pil_h0 << 8) | pil_l0)))
/* UG re-initialises the counter (ucsim ignores writes to CNTR), then
 * clear the UIF it raised; UIF after the call = real wrap. */
#define PIL_START() do { TIM1_EGR = 1; TIM1_SR1 = 0; } while (0)
#define PIL_OVF() (TIM1_SR1 & 1u)

static void pil_init(void)
{
    CLK_CKDIVR = 0;             /* HSI 16 MHz, CPU = master clock */
#ifndef PIL_TIM1_PSC
#define PIL_TIM1_PSC 0u
#endif
    TIM1_PSCRH = (uint8_t)((PIL_TIM1_PSC) >> 8);
    TIM1_PSCRL = (uint8_t)((PIL_TIM1_PSC) & 0xffu);
    TIM1_ARRH = 0xff;
    TIM1_ARRL = 0xff;
    TIM1_CR1 = 1;               /* CEN */
}
static void pil_putc(char c)
{
    PIL_SIF = 'w';
    PIL_SIF = (uint8_t)c;
}
#define pil_flush() do { } while (0)
static void pil_exit(int code)
{
    (void)code;
    PIL_SIF = 's';
    for (;;) {}
}
#endif
