/* ATmega328P firmware: Timer1 interrupts every 4 ms; its handler reads the ADC (the position
 * sensor), steps the generated controller and writes the PWM duty (the DAC), all in integers.
 * The set point is fixed here (a real firmware takes it from a host link). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#include "dsmc.h"

static dsmc_state_t controller;
static volatile int16_t set_point; /* input LSB: 20 um of the 64 um full scale */

ISR(TIMER1_COMPA_vect)
{
    const uint16_t code = ADC;                 /* the conversion started at the last tick */
    const dsmc_u_t u = dsmc_step(&controller, dsmc_x_from_adc(code), set_point);
    OCR0A = (uint8_t)dsmc_u_to_dac(u);         /* 8-bit PWM duty, offset binary */
    ADCSRA |= (uint8_t)(1u << ADSC);           /* start the next conversion */
}

int main(void)
{
    set_point = (int16_t)10240;
    dsmc_init(&controller, 0, 0);
    ADMUX = (uint8_t)(1u << REFS0);                                       /* AVcc reference, ADC0 */
    ADCSRA = (uint8_t)((1u << ADEN) | (1u << ADPS2) | (1u << ADPS1) | (1u << ADPS0)); /* /128 */
    DDRD |= (uint8_t)(1u << DDD6);                                        /* OC0A */
    TCCR0A = (uint8_t)((1u << COM0A1) | (1u << WGM01) | (1u << WGM00));   /* fast PWM */
    TCCR0B = (uint8_t)(1u << CS00);
    OCR1A = (uint16_t)(16000000UL / 64u / 250u - 1u);                      /* 250 Hz with /64 */
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS11) | (1u << CS10));
    TIMSK1 = (uint8_t)(1u << OCIE1A);
    sei();
    for (;;) {
    }
}
