/* Minimal Cortex-M startup + semihosting I/O for the PIL harness. */
#include <stdint.h>
#include <stddef.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

static int pil_semi(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static char pil_buf[257];
static unsigned pil_len;

void pil_semi_flush(void)
{
    if (pil_len) {
        pil_buf[pil_len] = 0;
        pil_semi(0x04, pil_buf);          /* SYS_WRITE0 */
        pil_len = 0;
    }
}

void pil_semi_putc(char c)
{
    pil_buf[pil_len++] = c;
    if (pil_len >= sizeof pil_buf - 1) pil_semi_flush();
}

void pil_semi_exit(int code)
{
    pil_semi_flush();
    /* SYS_EXIT, ADP_Stopped_ApplicationExit (0) / RunTimeErrorUnknown */
    pil_semi(0x18, (const void *)(uintptr_t)(code == 0 ? 0x20026u : 0x20023u));
    for (;;) {}
}

void Reset_Handler(void)
{
    uint32_t *s = &_sidata, *d = &_sdata;
    while (d < &_edata) *d++ = *s++;
    for (d = &_sbss; d < &_ebss;) *d++ = 0;
#if defined(__ARM_FP)
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20);   /* CPACR: CP10/CP11 */
    __asm__ volatile("dsb\n\tisb");
#endif
    main();
    pil_semi_exit(0);
}

void Fault_Handler(void)
{
    static const char msg[] = "\nPIL-FAULT;\n";
    pil_semi_flush();
    pil_semi(0x04, msg);
    pil_semi_exit(1);
}

__attribute__((section(".isr_vector"), used))
const void *const pil_vectors[16] = {
    &_estack, (const void *)Reset_Handler,
    (const void *)Fault_Handler, (const void *)Fault_Handler,
    (const void *)Fault_Handler, (const void *)Fault_Handler,
    (const void *)Fault_Handler, 0, 0, 0, 0,
    (const void *)Fault_Handler, (const void *)Fault_Handler, 0,
    (const void *)Fault_Handler, (const void *)Fault_Handler,
};

/* memcpy/memset, which gcc may call even with -ffreestanding, are in freestanding.c. */
