/*
 * port_host: the host stand-in for the ATmega128 port, for the host tests.
 *
 * Time is a variable the test advances. The PC link's transmit side is captured into a
 * buffer (as the USART1 UDRE interrupt would send it). The Dynamixel bus is a test double:
 * port_bus_transmit hands each packet to a hook the test installs (fake servos), which may
 * answer by putting bytes into tasks_bus_rx as the USART0 RX interrupt would. A transmit
 * takes the packet's time on a 1 Mbps wire (10 us a byte) of port_host_time.
 */
#ifndef BETTY_PORT_HOST_H
#define BETTY_PORT_HOST_H

#include <stdint.h>

#define PORT_HOST_CAPTURE 8192

extern uint32_t port_host_time;                    /* port_time_ticks() value */
extern uint32_t port_host_led_toggles;
extern uint16_t port_host_tick_top;                /* last kernel_port_set_tick_top */
extern uint32_t port_host_yields;

extern uint8_t port_host_pc_out[PORT_HOST_CAPTURE]; /* bytes sent to the PC */
extern uint32_t port_host_pc_out_len;

/* Packet hook of the fake bus; NULL: packets are only logged. */
extern void (*port_host_bus_hook)(const uint8_t *packet, uint8_t len);
extern uint8_t port_host_bus_last[64];
extern uint8_t port_host_bus_last_len;
extern uint32_t port_host_bus_packets;
/* port_bus_tx_done() is false until port_host_time reaches this (set by a transmit to the
 * packet's duration at 1 Mbps) */
extern uint32_t port_host_bus_busy_until;

/* Back to power-up: clears time, captures and counters (not the hook). */
void port_host_reset(void);

#endif
