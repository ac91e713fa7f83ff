/* The generated q15 ZOH-law step on a Cortex-M0: the same fixed input sequence the Python
 * reference runs (tests/test_examples.py compares the two), printed one output per line. In a
 * real firmware the loop body is the control ISR: read the ADC, step, write the DAC. */
#include <stdint.h>

#include "piezo.h"

void put_text(const char *s);

static void put_int(int32_t v)
{
    char buf[13];
    char *p = buf + sizeof buf - 1;
    uint32_t m = v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
    *p = '\0';
    *--p = '\n';
    do {
        *--p = (char)('0' + (char)(m % 10u));
        m /= 10u;
    } while (m);
    if (v < 0) {
        *--p = '-';
    }
    put_text(p);
}

int main(void)
{
    static piezo_state_t st;
    int32_t n;
    piezo_init(&st, 0, 0);
    for (n = 0; n < 64; n++) {
        /* a set-point step to 10000 LSB at n = 8, with a measured position that lags it */
        const piezo_x_t x_ref = (piezo_x_t)(n >= 8 ? 10000 : 0);
        const piezo_x_t x_meas = (piezo_x_t)(n >= 10 ? (n - 10) * 400 > 10000 ? 10000 : (n - 10) * 400 : 0);
        put_int(piezo_step(&st, x_meas, x_ref));
    }
    return 0;
}
