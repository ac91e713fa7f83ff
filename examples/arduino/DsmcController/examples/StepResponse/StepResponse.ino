// A position loop at 250 Hz: the 10-bit ADC on A0 reads the stage, the controller steps, and the
// 8-bit PWM on pin 6 (filtered and amplified to +-10 V) drives it. Integer I/O throughout.
#include <dsmc.h>

static dsmc_state_t controller;
static unsigned long last_us;
static const int16_t set_point = 10240;  // 20 um of the 64 um full scale

void setup()
{
    pinMode(6, OUTPUT);
    dsmc_init(&controller, 0, 0);
    last_us = micros();
}

void loop()
{
    if (micros() - last_us < 4000UL) {
        return;
    }
    last_us += 4000UL;
    const uint16_t code = (uint16_t)analogRead(A0);
    const dsmc_u_t u = dsmc_step(&controller, dsmc_x_from_adc(code), set_point);
    analogWrite(6, (int)dsmc_u_to_dac(u));
}
