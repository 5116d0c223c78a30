/* port_avr: CM-2+ board wiring and the ATmega128 port's own entry point. */
#ifndef BETTY_PORT_AVR_H
#define BETTY_PORT_AVR_H

#include <avr/io.h>

#define PORT_BUS_BAUD 1000000UL   /* USART0: Dynamixel bus */
#define PORT_PC_BAUD 57600UL      /* USART1: PC link */

/* Half-duplex buffer of the CM-2+: transmit = PE2 high, PE3 low; receive = the reverse */
#define PORT_BUS_DIR_TX PE2
#define PORT_BUS_DIR_RX PE3

/* Status LED toggled by the idle task */
#define PORT_LED_PORT PORTC
#define PORT_LED_DDR DDRC
#define PORT_LED_BIT PC0

/* Pins, USARTs and timers; interrupts stay disabled until the first task starts. */
void port_init(void);

#endif
