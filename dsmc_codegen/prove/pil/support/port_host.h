/* Host (x86-64 etc.) port: stdout, time base = TSC where available
 * (not deterministic; for symmetry only). */
#ifndef PIL_PORT_H
#define PIL_PORT_H
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define PIL_ROM
typedef uint64_t PIL_TICK_T;
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#define PIL_NOW() __rdtsc()
#else
#define PIL_NOW() ((uint64_t)0)
#endif
#define PIL_DIFF(a, b) ((uint32_t)((b) - (a)))
#define PIL_START() do { } while (0)
#define PIL_OVF() 0
static void pil_init(void) { }
#define pil_putc(c) putchar(c)
#define pil_flush() fflush(stdout)
#define pil_exit(c) exit(c)
#endif
