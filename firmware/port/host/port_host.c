/* port_host: see port_host.h. */
#include "port_host.h"

#include <string.h>

#include "port.h"
#include "tasks.h"

uint32_t port_host_time;
uint32_t port_host_led_toggles;
uint16_t port_host_tick_top;
uint32_t port_host_yields;
uint8_t port_host_pc_out[PORT_HOST_CAPTURE];
uint32_t port_host_pc_out_len;
void (*port_host_bus_hook)(const uint8_t *packet, uint8_t len);
uint8_t port_host_bus_last[64];
uint8_t port_host_bus_last_len;
uint32_t port_host_bus_packets;
uint32_t port_host_bus_busy_until;

static uint8_t host_irq_enabled = 1;

void port_host_reset(void)
{
    port_host_time = 0;
    port_host_led_toggles = 0;
    port_host_tick_top = 0;
    port_host_yields = 0;
    port_host_pc_out_len = 0;
    port_host_bus_last_len = 0;
    port_host_bus_packets = 0;
    port_host_bus_busy_until = 0;
    host_irq_enabled = 1;
}

uint8_t port_irq_save(void)
{
    uint8_t was = host_irq_enabled;

    host_irq_enabled = 0;
    return was;
}

void port_irq_restore(uint8_t state)
{
    host_irq_enabled = state;
}

uint32_t port_time_ticks(void)
{
    return port_host_time;
}

void port_led_toggle(void)
{
    port_host_led_toggles++;
}

void port_pc_tx_kick(void)
{
    uint8_t b;

    /* what the UDRE interrupt does, all at once */
    while (queue_ring_get(&tasks_pc_tx, &b)) {
        if (port_host_pc_out_len < PORT_HOST_CAPTURE) {
            port_host_pc_out[port_host_pc_out_len++] = b;
        }
    }
}

void port_bus_transmit(void)
{
    uint8_t b;

    port_host_bus_last_len = 0;
    while (queue_lin_get(&tasks_bus_tx, &b)) {
        if (port_host_bus_last_len < sizeof port_host_bus_last) {
            port_host_bus_last[port_host_bus_last_len++] = b;
        }
    }
    port_host_bus_packets++;
    port_host_bus_busy_until = port_host_time
                               + port_host_bus_last_len * 10u * (PORT_TIME_HZ / 1000000UL);
    if (port_host_bus_hook) {
        port_host_bus_hook(port_host_bus_last, port_host_bus_last_len);
    }
}

bool port_bus_tx_done(void)
{
    return (int32_t)(port_host_time - port_host_bus_busy_until) >= 0;
}

uintptr_t kernel_port_init_stack(uint8_t *stack, uint16_t size, void (*entry)(void))
{
    (void)entry;   /* host tests call the task steps directly */
    return (uintptr_t)(stack + size - 1u);
}

void kernel_port_start(void)
{
}

void kernel_port_yield(void)
{
    port_host_yields++;
}

void kernel_port_set_tick_top(uint16_t top)
{
    port_host_tick_top = top;
}
