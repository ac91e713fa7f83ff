/* The few Arduino calls the example sketches make, for building them here as the Arduino AVR
 * core would (arduino-cli cannot download the core on the CI machines). Not the Arduino API. */
#ifndef ARDUINO_STUB_H
#define ARDUINO_STUB_H
#include <stdint.h>
#define OUTPUT 1
#define A0 14
void pinMode(uint8_t pin, uint8_t mode);
unsigned long micros(void);
int analogRead(uint8_t pin);
void analogWrite(uint8_t pin, int value);
void setup(void);
void loop(void);
#endif
