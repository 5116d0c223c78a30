/*
 * bus_soak: the AVR firmware under a PC link that never pauses, in libsimavr.
 *
 *   bus_soak betty_firmware.elf [seconds]
 *
 * Runs the .elf on simavr's ATmega128 at 16 MHz for `seconds` of simulated time (default
 * 40) with a PC that sends full-resolution SYNC_WRITEs back to back (the next byte as soon
 * as the firmware has read the last, as the harness does), switching the tick between a
 * fixed 1000 Hz and 10 Hz every 50 frames, and ten minimal servos answering every
 * READ_DATA 500 us after it. The bus must never fall silent for a second, and SYNC_WRITEs
 * and reports must keep flowing to the end; exits 1 if not (printing the state of the bus
 * interrupts), 2 on a usage error. Cycle-exact: the same firmware gives the same run.
 * (A TXC flag cleared after the UDR0 write, not before, lost a packet's end in simavr's
 * UART after some 12 s of this traffic and wedged the bus for good.)
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

#define SOAK_F_CPU 16000000UL
#define SOAK_PC_BYTE 2992u          /* simavr's byte at UBRR 16: (16 + 1) x 16 x 11 cycles */
#define SOAK_BUS_GAP 200u           /* cycles between servo bytes (> one byte at 1 Mbps) */
#define SOAK_REPLY_DELAY 8000u      /* 500 us Return Delay Time */
#define SOAK_SILENCE (SOAK_F_CPU)   /* one second without a bus byte: wedged */
#define SOAK_UCSR1A 0x9Bu           /* data-space addresses (ATmega128) */
#define SOAK_UCSR0A 0x2Bu
#define SOAK_UCSR0B 0x2Au
#define SOAK_RXC 0x80u

static avr_t *avr;
static avr_irq_t *pc_in, *bus_in;

static uint8_t script[4096];
static size_t script_len, script_pos;
static uint8_t bus_rx[16];
static size_t bus_rx_len;
static uint8_t reply[12];
static size_t reply_len, reply_pos;
static unsigned long n_replies, n_sync_writes, n_pc_out, n_pc_in;
static avr_cycle_count_t last_bus_byte;

/* Low byte of ~(sum of n bytes). */
static uint8_t ck(const uint8_t *b, size_t n)
{
    unsigned s = 0;
    for (size_t i = 0; i < n; i++) {
        s += b[i];
    }
    return (uint8_t)~s;
}

/* Append a PC frame FF cmd payload CK to the script. */
static void script_frame(uint8_t cmd, const uint8_t *payload, size_t n)
{
    if (script_len + n + 3 > sizeof script) {
        return;
    }
    script[script_len++] = 0xFF;
    script[script_len++] = cmd;
    memcpy(script + script_len, payload, n);
    script_len += n;
    unsigned s = cmd;
    for (size_t i = 0; i < n; i++) {
        s += payload[i];
    }
    script[script_len++] = (uint8_t)~s;
}

/* 100 SYNC_WRITEs (0x03), a KERNEL frame before the 1st (1000 Hz) and the 51st (10 Hz). */
static void build_script(void)
{
    uint8_t p[22];
    for (int k = 0; k < 100; k++) {
        if (k % 50 == 0) {
            uint16_t hz = k == 0 ? 1000 : 10;
            uint8_t kp[3] = {1, (uint8_t)(hz >> 7), (uint8_t)(hz & 0x7F)};
            script_frame(0x05, kp, sizeof kp);
        }
        uint16_t pos = (uint16_t)(300 + 4 * k);
        p[0] = 0;
        p[1] = 100;
        for (int i = 0; i < 10; i++) {
            p[2 + 2 * i] = (uint8_t)(pos >> 7);
            p[3 + 2 * i] = (uint8_t)(pos & 0x7F);
        }
        script_frame(0x03, p, sizeof p);
    }
}

/* Next PC byte onto USART1, once the firmware has read the last one. */
static avr_cycle_count_t pc_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (a->data[SOAK_UCSR1A] & SOAK_RXC) {
        return when + 8u;
    }
    avr_raise_irq(pc_in, script[script_pos]);
    n_pc_in++;
    script_pos = (script_pos + 1u) % script_len;
    return when + SOAK_PC_BYTE;
}

/* Next byte of the pending servo reply onto USART0. */
static avr_cycle_count_t bus_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)param;
    if (reply_pos >= reply_len) {
        return 0;
    }
    avr_raise_irq(bus_in, reply[reply_pos++]);
    return when + SOAK_BUS_GAP;
}

/* A byte the firmware sent on the bus: answer complete READ_DATA packets. */
static void bus_out(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    last_bus_byte = avr->cycle;
    if (bus_rx_len == 0 && value != 0xFF) {
        return;
    }
    bus_rx[bus_rx_len++] = (uint8_t)value;
    if (bus_rx_len == 2 && bus_rx[1] != 0xFF) {
        bus_rx_len = 0;
        return;
    }
    if (bus_rx_len >= 4 && bus_rx_len == (size_t)bus_rx[3] + 4u) {
        uint8_t id = bus_rx[2];
        if (bus_rx[4] == 0x02 && id >= 1 && id <= 10) {
            uint8_t r[12] = {0xFF, 0xFF, id, 8, 0, 0, 2, 0, 0, (uint8_t)(id * 10), 0, 0};
            r[11] = ck(r + 2, 9);
            memcpy(reply, r, sizeof r);
            reply_len = sizeof r;
            reply_pos = 0;
            avr_cycle_timer_register(avr, SOAK_REPLY_DELAY, bus_tick, NULL);
            n_replies++;
        }
        bus_rx_len = 0;
    } else if (bus_rx_len >= sizeof bus_rx) {
        n_sync_writes += (bus_rx[2] == 0xFE && bus_rx[4] == 0x83);
        bus_rx_len = 0;   /* a SYNC_WRITE (58 bytes) or junk: nothing to answer */
    }
}

static void pc_out(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    n_pc_out++;
}

int main(int argc, char **argv)
{
    static elf_firmware_t fw;
    double seconds = argc > 2 ? atof(argv[2]) : 40.0;
    unsigned long sync_half = 0, out_half = 0;

    if (argc < 2 || seconds <= 0) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [seconds > 0]\n", argv[0]);
        return 2;
    }
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "bus_soak: cannot read %s\n", argv[1]);
        return 2;
    }
    snprintf(fw.mmcu, sizeof fw.mmcu, "atmega128");
    fw.frequency = SOAK_F_CPU;
    avr = avr_make_mcu_by_name(fw.mmcu);
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = SOAK_F_CPU;
    avr->log = LOG_ERROR;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
    pc_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_INPUT);
    bus_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            bus_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUTPUT),
                            pc_out, NULL);
    build_script();
    avr_cycle_timer_register(avr, SOAK_F_CPU / 2, pc_tick, NULL);   /* after 0.5 s */

    avr_cycle_count_t end = (avr_cycle_count_t)(seconds * SOAK_F_CPU);
    avr_cycle_count_t half = end / 2u;
    int state = cpu_Running, wedged = 0;
    while (avr->cycle < end && state != cpu_Done && state != cpu_Crashed) {
        state = avr_run(avr);
        if (avr->cycle > last_bus_byte + SOAK_SILENCE && last_bus_byte) {
            wedged = 1;
            break;
        }
        if (!sync_half && avr->cycle >= half) {
            sync_half = n_sync_writes ? n_sync_writes : 1u;
            out_half = n_pc_out;
        }
    }
    printf("bus_soak: %.1f s simulated; PC bytes in %lu, out %lu; bus SYNC_WRITEs %lu, "
           "READ_DATA answered %lu\n", (double)avr->cycle / SOAK_F_CPU, n_pc_in, n_pc_out,
           n_sync_writes, n_replies);
    if (state == cpu_Crashed) {
        fprintf(stderr, "bus_soak: the simulated CPU crashed at pc 0x%05X\n", avr->pc);
        return 1;
    }
    if (wedged) {
        fprintf(stderr, "bus_soak: no bus byte for 1 s since cycle %llu; UCSR0A=%02X "
                "UCSR0B=%02X\n", (unsigned long long)last_bus_byte, avr->data[SOAK_UCSR0A],
                avr->data[SOAK_UCSR0B]);
        return 1;
    }
    if (n_sync_writes <= sync_half || n_pc_out <= out_half || n_replies == 0) {
        fprintf(stderr, "bus_soak: SYNC_WRITEs or reports stopped in the second half\n");
        return 1;
    }
    return 0;
}
