/* Cortex-M0 startup: the vector table, .data and .bss, and output through semihosting (the
 * debugger's, or QEMU's -semihosting: no UART driver needed to see the controller work). */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

static int semihost(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void put_text(const char *s);
void put_text(const char *s)
{
    (void)semihost(0x04, s); /* SYS_WRITE0 */
}

void Reset_Handler(void);
void Reset_Handler(void)
{
    uint32_t *s = &_sidata, *d = &_sdata;
    while (d < &_edata) {
        *d++ = *s++;
    }
    for (d = &_sbss; d < &_ebss;) {
        *d++ = 0;
    }
    (void)main();
    (void)semihost(0x18, (const void *)(uintptr_t)0x20026u); /* SYS_EXIT: application exit */
    for (;;) {
    }
}

static void Fault_Handler(void)
{
    put_text("fault\n");
    (void)semihost(0x18, (const void *)(uintptr_t)0x20023u);
    for (;;) {
    }
}

typedef void (*vector_t)(void);
/* the initial stack pointer, then the handlers: reset, NMI, hard fault */
__attribute__((section(".isr_vector"), used)) static const vector_t vectors[16] = {
    (vector_t)(uintptr_t)&_estack, Reset_Handler, Fault_Handler, Fault_Handler,
};

/* gcc may call these even in freestanding code (a struct copy or clear); no C library is linked. */
void *memcpy(void *dst, const void *src, unsigned int n);
void *memset(void *dst, int c, unsigned int n);
void *memcpy(void *dst, const void *src, unsigned int n)
{
    unsigned char *d = (unsigned char *)dst;
    const unsigned char *s = (const unsigned char *)src;
    while (n--) {
        *d++ = *s++;
    }
    return dst;
}
void *memset(void *dst, int c, unsigned int n)
{
    unsigned char *d = (unsigned char *)dst;
    while (n--) {
        *d++ = (unsigned char)c;
    }
    return dst;
}
