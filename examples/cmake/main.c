/* A 20 um set-point step through the generated q15 step, on a crude model of the plant: what a
 * firmware's control ISR does each period, with integer I/O (sensor and DAC codes in q15). */
#include <stdint.h>
#include <stdio.h>

#include "piezo.h"

int main(void)
{
    piezo_state_t st;
    double x = 0.0, v = 0.0;                 /* the plant: x'' + b x' + k x = d u */
    const double T = 1e-4, b = 126.8, k = 5.943e6, d = 1.141e8;
    const int16_t target = (int16_t)(20.0 / 64.0 * 32768.0);  /* 20 um of the 64 um full scale */
    int n;

    piezo_init(&st, 0, 0);
    for (n = 0; n < 200; n++) {
        const int16_t x_code = (int16_t)(x / 64.0 * 32768.0);  /* the sensor's code */
        const int16_t u_code = piezo_step(&st, x_code, target);
        const double u = u_code * (10.0 / 32768.0);             /* the DAC's volts */
        int i;
        for (i = 0; i < 100; i++) {          /* the plant over one period, in 100 Euler substeps */
            const double a = d * u - b * v - k * x;
            v += a * T / 100.0;
            x += v * T / 100.0;
        }
        if (n % 20 == 19) {
            printf("t = %4.1f ms  x = %7.3f um  u = %7.4f V\n", (n + 1) * 0.1, x, u);
        }
    }
    return 0;
}
