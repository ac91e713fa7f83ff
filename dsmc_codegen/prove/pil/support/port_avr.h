/* ATmega328P port: USART0 output, Timer1 at prescaler 1 counts cycles
 * (exact in simavr and on hardware); vectors in flash via __flash. */
#ifndef PIL_PORT_H
#define PIL_PORT_H
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/interrupt.h>

#define PIL_ROM __flash
typedef uint16_t PIL_TICK_T;
#define PIL_NOW() (TCNT1)
#define PIL_DIFF(a, b) ((uint32_t)(uint16_t)((b) - (a)))
#define PIL_START() do { TCNT1 = 0; TIFR1 = (1 << TOV1); } while (0)
#define PIL_OVF() (TIFR1 & (1 << TOV1))

static void pil_init(void)
{
    TCCR1A = 0;
    TCCR1B = (1 << CS10);          /* clk/1 */
    UBRR0 = 0;
    UCSR0A = (1 << U2X0);
    UCSR0B = (1 << TXEN0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
}
/* No polling of UCSR0A: simavr usleep()s on every UART status poll
 * (AVR_UART_FLAG_POLL_SLEEP), which made output ~100x slower.  At 2 Mbaud
 * (U2X, UBRR=0) one frame is 80 cycles, so a fixed 100-cycle delay before
 * each write always finds UDR0 empty (also true on hardware). */
static void pil_putc(char c)
{
    __builtin_avr_delay_cycles(100);
    UDR0 = (uint8_t)c;
}
#define pil_flush() do { } while (0)
static void pil_exit(int code)
{
    (void)code;
    __builtin_avr_delay_cycles(400);      /* let the last frames go out */
    cli();
    sleep_enable();
    sleep_cpu();                    /* simavr: sleep with IRQs off = done */
    for (;;) {}
}
#endif
