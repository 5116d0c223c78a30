/*
 * Self-test program for the simavr harness (not the Betty firmware): proves the pty and
 * the virtual servo plumbing on their own.
 *
 *   built without RELAY (sim_echo.elf):  every byte received on USART1 is sent back.
 *   built with RELAY=1 (sim_relay.elf):  USART1 bytes go out on the Dynamixel bus (USART0,
 *       1 Mbps, PE2 = transmit enable, PE3 = receive enable) and bus bytes come back on
 *       USART1, so a PC program talks Dynamixel to the virtual servos through the pty.
 *
 * Both run Timer1 compare A at 1 kHz with a naked ISR that does what a context switch must
 * at least do (full save of r0-r31, SREG and RAMPZ, SP out to RAM and back, full restore,
 * reti) without choosing a task: its cost measured by the harness's switch trace is the
 * floor a real kernel's switch is compared with.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#define PC_BAUD 57600UL
#define BUS_BAUD 1000000UL
#define PC_UBRR ((F_CPU / 16UL / PC_BAUD) - 1UL)
#define BUS_UBRR ((F_CPU / 16UL / BUS_BAUD) - 1UL)
#define TICK_HZ 1000UL
#define TIMER1_PRESCALE 8UL
#define TICK_OCR ((F_CPU / TIMER1_PRESCALE / TICK_HZ) - 1UL)
#define RING_SIZE 64u /* power of two */
#define RING_MASK (RING_SIZE - 1u)
#define DIR_TX_PIN PE2
#define DIR_RX_PIN PE3

typedef struct {
	volatile uint8_t data[RING_SIZE];
	volatile uint8_t head, tail; /* free-running; ISR writes head, main loop tail */
} ring_t;

static ring_t pc_rx;
#if RELAY
static ring_t bus_rx;
#endif
volatile uint16_t selftest_saved_sp;

/* Producer side (an ISR): drop the byte when full. */
static void ring_put(ring_t *r, uint8_t b)
{
	if ((uint8_t)(r->head - r->tail) < RING_SIZE) {
		r->data[r->head & RING_MASK] = b;
		r->head++;
	}
}

/* Consumer side (main loop): -1 when empty. */
static int ring_get(ring_t *r)
{
	if (r->head == r->tail)
		return -1;
	uint8_t b = r->data[r->tail & RING_MASK];
	r->tail++;
	return b;
}

ISR(USART1_RX_vect)
{
	ring_put(&pc_rx, UDR1);
}

#if RELAY
ISR(USART0_RX_vect)
{
	ring_put(&bus_rx, UDR0);
}
#endif

/* The floor of a context switch: save everything, SP to RAM and back, restore. */
ISR(TIMER1_COMPA_vect, ISR_NAKED)
{
	__asm__ volatile(
		"push r0\n\t"
		"in r0, __SREG__\n\t"
		"push r0\n\t"
		"in r0, %[rampz]\n\t"
		"push r0\n\t"
		"push r1\n\t" "push r2\n\t" "push r3\n\t" "push r4\n\t" "push r5\n\t"
		"push r6\n\t" "push r7\n\t" "push r8\n\t" "push r9\n\t" "push r10\n\t"
		"push r11\n\t" "push r12\n\t" "push r13\n\t" "push r14\n\t" "push r15\n\t"
		"push r16\n\t" "push r17\n\t" "push r18\n\t" "push r19\n\t" "push r20\n\t"
		"push r21\n\t" "push r22\n\t" "push r23\n\t" "push r24\n\t" "push r25\n\t"
		"push r26\n\t" "push r27\n\t" "push r28\n\t" "push r29\n\t" "push r30\n\t"
		"push r31\n\t"
		"in r28, __SP_L__\n\t"
		"in r29, __SP_H__\n\t"
		"sts selftest_saved_sp, r28\n\t"
		"sts selftest_saved_sp+1, r29\n\t"
		"lds r28, selftest_saved_sp\n\t"
		"lds r29, selftest_saved_sp+1\n\t"
		"out __SP_H__, r29\n\t"
		"out __SP_L__, r28\n\t"
		"pop r31\n\t" "pop r30\n\t" "pop r29\n\t" "pop r28\n\t" "pop r27\n\t"
		"pop r26\n\t" "pop r25\n\t" "pop r24\n\t" "pop r23\n\t" "pop r22\n\t"
		"pop r21\n\t" "pop r20\n\t" "pop r19\n\t" "pop r18\n\t" "pop r17\n\t"
		"pop r16\n\t" "pop r15\n\t" "pop r14\n\t" "pop r13\n\t" "pop r12\n\t"
		"pop r11\n\t" "pop r10\n\t" "pop r9\n\t" "pop r8\n\t" "pop r7\n\t"
		"pop r6\n\t" "pop r5\n\t" "pop r4\n\t" "pop r3\n\t" "pop r2\n\t"
		"pop r1\n\t"
		"pop r0\n\t"
		"out %[rampz], r0\n\t"
		"pop r0\n\t"
		"out __SREG__, r0\n\t"
		"pop r0\n\t"
		"reti\n\t"
		:
		: [rampz] "I"(_SFR_IO_ADDR(RAMPZ)));
}

static void pc_send(uint8_t b)
{
	while (!(UCSR1A & (1 << UDRE1)))
		;
	UDR1 = b;
}

#if RELAY
/* Half duplex: drive the bus for one byte, then hand it back to the receiver. */
static void bus_send(uint8_t b)
{
	PORTE = (uint8_t)((PORTE & ~(1 << DIR_RX_PIN)) | (1 << DIR_TX_PIN));
	UCSR0A = (1 << TXC0); /* clear a stale transmit-complete flag */
	UDR0 = b;
	while (!(UCSR0A & (1 << TXC0)))
		;
	PORTE = (uint8_t)((PORTE & ~(1 << DIR_TX_PIN)) | (1 << DIR_RX_PIN));
}
#endif

int main(void)
{
	UBRR1H = (uint8_t)(PC_UBRR >> 8);
	UBRR1L = (uint8_t)PC_UBRR;
	UCSR1C = (1 << UCSZ11) | (1 << UCSZ10);
	UCSR1B = (1 << RXEN1) | (1 << TXEN1) | (1 << RXCIE1);
#if RELAY
	DDRE |= (1 << DIR_TX_PIN) | (1 << DIR_RX_PIN);
	PORTE |= (1 << DIR_RX_PIN);
	UBRR0H = (uint8_t)(BUS_UBRR >> 8);
	UBRR0L = (uint8_t)BUS_UBRR;
	UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
	UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
#endif
	TCCR1B = (1 << WGM12) | (1 << CS11); /* CTC, clk/8 */
	OCR1A = TICK_OCR;
	TIMSK = (1 << OCIE1A);
	sei();
	for (;;) {
		int b = ring_get(&pc_rx);
		if (b >= 0) {
#if RELAY
			bus_send((uint8_t)b);
#else
			pc_send((uint8_t)b);
#endif
		}
#if RELAY
		b = ring_get(&bus_rx);
		if (b >= 0)
			pc_send((uint8_t)b);
#endif
	}
}
