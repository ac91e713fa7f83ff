// The stub core: main() as the Arduino core's (setup once, loop for ever), the calls on the
// ATmega328P's registers, enough to link and size the sketch (not to run it on hardware).
#include <avr/io.h>
#include "Arduino.h"

static unsigned long ticks;
void pinMode(uint8_t pin, uint8_t mode) { if (mode) DDRD |= (uint8_t)(1u << (pin & 7u)); }
unsigned long micros(void) { return ticks += 64UL; }
int analogRead(uint8_t pin)
{
    ADMUX = (uint8_t)((1u << REFS0) | (pin & 7u));
    ADCSRA = (uint8_t)((1u << ADEN) | (1u << ADSC) | 7u);
    while (ADCSRA & (1u << ADSC)) {
    }
    return (int)ADC;
}
void analogWrite(uint8_t pin, int value) { (void)pin; OCR0A = (uint8_t)value; }
int main(void)
{
    setup();
    for (;;) {
        loop();
    }
}
