/*
 * port_avr: the ATmega128 (CM-2+) side of port.h: USART0 Dynamixel bus with its direction
 * pins, USART1 PC link, Timer1 tick, Timer3 time base, LED, first task contexts.
 * The context switch itself is in switch.S.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stddef.h>

#include "kernel.h"
#include "port.h"
#include "port_avr.h"
#include "tasks.h"

#define PORT_UBRR(baud) ((F_CPU + 8UL * (baud)) / (16UL * (baud)) - 1UL)   /* U2X = 0 */

_Static_assert(PORT_UBRR(PORT_BUS_BAUD) <= 4095UL, "bus baud rate out of UBRR range");
_Static_assert(PORT_UBRR(PORT_PC_BAUD) <= 4095UL, "PC baud rate out of UBRR range");
_Static_assert(F_CPU / 8UL == PORT_TIME_HZ, "time base must be F_CPU / 8 (Timer3 clk/8)");
/* switch.S reads the TCB at fixed offsets */
_Static_assert(offsetof(kernel_task_t, sp) == 0, "switch.S expects TCB.sp at offset 0");
_Static_assert(offsetof(kernel_task_t, next) == 2, "switch.S expects TCB.next at offset 2");

/* Timer1 clock select for KERNEL_TICK_PRESCALE (clk/64: CS11 | CS10). */
#if KERNEL_TICK_PRESCALE == 64
#define PORT_TICK_CS (_BV(CS11) | _BV(CS10))
#else
#error "set PORT_TICK_CS for this KERNEL_TICK_PRESCALE"
#endif

static volatile uint16_t port_time_high;      /* Timer3 overflows */
static volatile uint8_t port_bus_sending;     /* 1 from transmit start to TXC */

/* Bus direction: drive the line (transmit). */
static inline void bus_dir_tx(void)
{
    PORTE = (uint8_t)((PORTE & ~_BV(PORT_BUS_DIR_RX)) | _BV(PORT_BUS_DIR_TX));
}

/* Bus direction: release the line (receive). */
static inline void bus_dir_rx(void)
{
    PORTE = (uint8_t)((PORTE & ~_BV(PORT_BUS_DIR_TX)) | _BV(PORT_BUS_DIR_RX));
}

void port_init(void)
{
    /* LED and bus direction pins are outputs; the bus starts in receive */
    PORT_LED_DDR |= _BV(PORT_LED_BIT);
    DDRE |= _BV(PORT_BUS_DIR_TX) | _BV(PORT_BUS_DIR_RX);
    bus_dir_rx();

    /* USART0: Dynamixel bus, 1 Mbps 8N1, RX-complete, UDRE and TX-complete interrupts */
    UBRR0H = (uint8_t)(PORT_UBRR(PORT_BUS_BAUD) >> 8);
    UBRR0L = (uint8_t)PORT_UBRR(PORT_BUS_BAUD);
    UCSR0A = 0;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);   /* TXCIE0: on a packet's last byte */

    /* USART1: PC link, 57600 8N1 */
    UBRR1H = (uint8_t)(PORT_UBRR(PORT_PC_BAUD) >> 8);
    UBRR1L = (uint8_t)PORT_UBRR(PORT_PC_BAUD);
    UCSR1A = 0;
    UCSR1C = _BV(UCSZ11) | _BV(UCSZ10);
    UCSR1B = _BV(RXEN1) | _BV(TXEN1) | _BV(RXCIE1);

    /* Timer3: free-running time base at F_CPU / 8, overflow interrupt extends it */
    TCCR3A = 0;
    TCCR3B = _BV(CS31);
    ETIMSK |= _BV(TOIE3);

    /* Timer1: the tick, CTC on OCR1A (mode 4), clk / 64. The compare value is written
     * once the mode is set and the clock runs (simavr ignores OCR writes before); any
     * match meanwhile is cleared, and interrupts stay off until the first task starts. */
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | PORT_TICK_CS;
    OCR1A = kernel_tick_top(KERNEL_TICK_START_HZ);
    TCNT1 = 0;
    TIFR = _BV(OCF1A);
    TIMSK |= _BV(OCIE1A);
}

uint8_t port_irq_save(void)
{
    uint8_t s = SREG;

    cli();
    return s;
}

void port_irq_restore(uint8_t state)
{
    SREG = state;
}

uint32_t port_time_ticks(void)
{
    uint8_t s = SREG;
    uint16_t lo, hi;

    cli();
    lo = TCNT3;
    hi = port_time_high;
    if ((ETIFR & _BV(TOV3)) && lo < 0x8000u) {
        hi++;                                 /* overflow pending, not yet counted */
    }
    SREG = s;
    return ((uint32_t)hi << 16) | lo;
}

void port_led_toggle(void)
{
    PORT_LED_PORT ^= _BV(PORT_LED_BIT);
}

void port_pc_tx_kick(void)
{
    UCSR1B |= _BV(UDRIE1);
}

void port_bus_transmit(void)
{
    port_bus_sending = 1;
    bus_dir_tx();
    UCSR0A = _BV(TXC0);                       /* clear a stale TX-complete flag */
    UCSR0B |= _BV(UDRIE0);
}

bool port_bus_tx_done(void)
{
    return port_bus_sending == 0u;
}

uintptr_t kernel_port_init_stack(uint8_t *stack, uint16_t size, void (*entry)(void))
{
    uint8_t *p = stack + size - 1u;
    uint16_t pc = (uint16_t)entry;            /* word address */

    *p-- = (uint8_t)(pc & 0xFFu);             /* reti pops PC high first, then low */
    *p-- = (uint8_t)(pc >> 8);
    *p-- = 0;                                 /* r0 */
    *p-- = 0x80;                              /* SREG: interrupts enabled */
    for (uint8_t r = 1; r <= 31u; r++) {
        *p-- = 0;                             /* r1 (must be 0) .. r31 */
    }
    *p-- = 0;                                 /* RAMPZ */
    return (uintptr_t)p;                      /* SP points below the last byte pushed */
}

void kernel_port_set_tick_top(uint16_t top)
{
    uint8_t s = SREG;
    uint16_t fix;

    cli();
    OCR1A = top;
    fix = kernel_retime(TCNT1, top);
    if (fix != KERNEL_RETIME_KEEP) {
        TCNT1 = fix;
    }
    SREG = s;
}

/* -- interrupts ------------------------------------------------------------------------- */
ISR(TIMER3_OVF_vect)
{
    port_time_high++;
}

ISR(USART1_RX_vect)
{
    uint8_t b = UDR1;

    queue_ring_put_inline(&tasks_pc_rx, b);
}

ISR(USART1_UDRE_vect)
{
    uint8_t b;

    if (queue_ring_get_inline(&tasks_pc_tx, &b)) {
        UDR1 = b;
    } else {
        UCSR1B &= (uint8_t)~_BV(UDRIE1);
    }
}

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;

    if (!port_bus_sending) {                  /* our own echo is dropped */
        queue_ring_put_inline(&tasks_bus_rx, b);
    }
}

/* The end of a packet: release the line to the servos' answers. */
static inline void bus_packet_done(void)
{
    UCSR0B &= (uint8_t)~_BV(TXCIE0);
    bus_dir_rx();
    port_bus_sending = 0;
}

/* One byte per UDRE. TXC is cleared with every byte written and its interrupt enabled only
 * once the queue has drained, so it fires once a packet, after the last byte's stop bit (a
 * TXC interrupt after every byte, on top of UDRE, kept the CPU in bus interrupts for a
 * whole packet and the PC link's RX interrupt waiting). If TXC is already set when the
 * queue drains (the line went idle first), the packet ends here: simavr's UART raises
 * TXC and the last UDRE together, and its interrupt queue may then lose the TXC
 * interrupt (the vector stays marked pending and never runs) unless the flag is cleared. */
ISR(USART0_UDRE_vect)
{
    uint8_t b;

    if (queue_lin_get_inline(&tasks_bus_tx, &b)) {
        /* clear TXC before the write: any TXC up to now is about bytes already gone, and
         * the next will follow this byte (cleared after the write, simavr's UART, which
         * may finish the byte within a few cycles, would lose the packet's last TXC) */
        UCSR0A = _BV(TXC0);
        UDR0 = b;
    } else if (UCSR0A & _BV(TXC0)) {
        UCSR0A = _BV(TXC0);
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        bus_packet_done();
    } else {
        UCSR0B = (uint8_t)((UCSR0B & ~_BV(UDRIE0)) | _BV(TXCIE0));   /* drained */
    }
}

ISR(USART0_TX_vect)
{
    bus_packet_done();                        /* the last stop bit is out */
}
