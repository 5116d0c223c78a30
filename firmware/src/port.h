/*
 * port: what the portable core needs from a chip port (port/atmega128) or from the host
 * test port (port/host). The core includes this header, never <avr/io.h>.
 */
#ifndef BETTY_PORT_H
#define BETTY_PORT_H

#include <stdbool.h>
#include <stdint.h>

#define PORT_TIME_HZ 2000000UL   /* free-running time base: F_CPU / 8 on the ATmega128 */

/* Disable interrupts; returns the previous state for port_irq_restore. Keep the section
 * between the two a few instructions long. */
uint8_t port_irq_save(void);
void port_irq_restore(uint8_t state);

/* Free-running 32-bit time in 1 / PORT_TIME_HZ s; wraps (differences are modular). */
uint32_t port_time_ticks(void);

void port_led_toggle(void);

/* PC link (USART1): make the transmit interrupt drain tasks_pc_tx. Any context. */
void port_pc_tx_kick(void);

/* Dynamixel bus (USART0): switch the direction pins to transmit and send the packet held
 * in tasks_bus_tx; the port switches back to receive after the last stop bit. */
void port_bus_transmit(void);
/* true once the last transmit has completed and the bus is receiving again */
bool port_bus_tx_done(void);

/* Kernel hooks (port/<chip>/): build a task's first context on its stack, start the first
 * task, give up the CPU, and set the tick compare value. */
uintptr_t kernel_port_init_stack(uint8_t *stack, uint16_t size, void (*entry)(void));
void kernel_port_start(void);
void kernel_port_yield(void);
void kernel_port_set_tick_top(uint16_t top);

#endif
