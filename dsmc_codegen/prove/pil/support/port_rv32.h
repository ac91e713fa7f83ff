/* RV32 port (QEMU virt): NS16550 UART at 0x10000000, SiFive test finisher
 * at 0x100000, minstret (exact under -icount shift=0) as time base. */
#ifndef PIL_PORT_H
#define PIL_PORT_H
#include <stdint.h>

#define PIL_ROM
typedef uint32_t PIL_TICK_T;
static inline uint32_t pil_instret(void)
{
    uint32_t v;
    __asm__ volatile(".option push\n\t.option arch, +zicsr\n\t"
                     "csrr %0, minstret\n\t.option pop" : "=r"(v));
    return v;
}
#define PIL_NOW() pil_instret()
#define PIL_DIFF(a, b) ((uint32_t)((b) - (a)))
#define PIL_START() do { } while (0)
#define PIL_OVF() 0

#define PIL_UART ((volatile uint8_t *)0x10000000u)
static void pil_init(void) { }
static void pil_putc(char c)
{
    while (!(PIL_UART[5] & 0x20u)) {}
    PIL_UART[0] = (uint8_t)c;
}
#define pil_flush() do { } while (0)
static void pil_exit(int code)
{
    *(volatile uint32_t *)0x100000u = code == 0 ? 0x5555u
                                      : (((uint32_t)code << 16) | 0x3333u);
    for (;;) {}
}
#endif
