/*
 * stack_probe: stack high-water marks of the four firmware tasks under traffic.
 *
 *   avr-nm -S betty_firmware.elf | stack_probe betty_firmware.elf [seconds]
 *
 * Runs the AVR .elf on simavr's ATmega128 at 16 MHz for `seconds` of simulated time
 * (default 4) with a PC that sends a frame every 20 ms on USART1 (SYNC_WRITE, KERNEL at 1000,
 * 2000, 10 Hz and back to adaptive, and bursts of garbage), and ten minimal servos on USART0 that answer every READ_DATA
 * 500 us after it. Then it counts, for each stack_* symbol read from stdin (avr-nm -S
 * lines), the bytes at the bottom still holding the paint (0xA5). Prints a table; exits 1
 * if a task came within 8 bytes of its canary (or broke it), 2 on a usage error.
 * This is a check of stack sizes, not a timing: the traffic is fixed, cycle-exact.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

#define PROBE_F_CPU 16000000UL
#define PROBE_PC_GAP 3300u          /* cycles between PC bytes (> one byte at 57600) */
#define PROBE_BUS_GAP 200u          /* cycles between servo bytes (> one byte at 1 Mbps) */
#define PROBE_REPLY_DELAY 8000u     /* 500 us Return Delay Time */
#define PROBE_MARGIN 8u
#define PROBE_MAX_STACKS 8

static avr_t *avr;
static avr_irq_t *pc_in, *bus_in;

static uint8_t pc_script[4096];
static uint8_t pc_pause[4096];     /* 1: a 20 ms pause after this byte (end of a frame) */
static size_t pc_len, pc_pos;
static uint8_t bus_rx[16];
static size_t bus_rx_len;
static uint8_t reply[12];
static size_t reply_len, reply_pos;
static unsigned n_replies, n_sync_writes, n_pc_out;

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
    if (pc_len + n + 3 > sizeof pc_script) {
        return;
    }
    pc_script[pc_len++] = 0xFF;
    pc_script[pc_len++] = cmd;
    memcpy(pc_script + pc_len, payload, n);
    pc_len += n;
    unsigned s = cmd;
    for (size_t i = 0; i < n; i++) {
        s += payload[i];
    }
    pc_script[pc_len] = (uint8_t)~s;
    pc_pause[pc_len++] = 1;
}

/* The PC side: SYNC_WRITEs at many positions, rate changes, garbage. */
static void build_script(void)
{
    uint8_t p[22];
    static const uint16_t rates[] = {1000, 2000, 10, 1000};
    for (int k = 0; k < 40; k++) {
        uint16_t pos = (uint16_t)(300 + 10 * k);
        p[0] = 0;
        p[1] = 100;
        for (int i = 0; i < 10; i++) {
            p[2 + 2 * i] = (uint8_t)(pos >> 7);
            p[3 + 2 * i] = (uint8_t)(pos & 0x7F);
        }
        script_frame(0x03, p, 22);
        if (k % 10 == 5) {
            uint8_t kp[3] = {1, (uint8_t)(rates[k / 10] >> 7), (uint8_t)(rates[k / 10] & 0x7F)};
            script_frame(0x05, kp, 3);
        }
        if (k % 7 == 3) {
            for (int g = 0; g < 30 && pc_len < sizeof pc_script; g++) {
                pc_script[pc_len++] = (uint8_t)(g * 37 + k);   /* garbage, FF included */
            }
        }
    }
    uint8_t adaptive[3] = {0, 0, 10};
    script_frame(0x05, adaptive, 3);
}

/* Next PC byte onto USART1. */
static avr_cycle_count_t pc_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)param;
    if (pc_pos >= pc_len) {
        return 0;
    }
    avr_raise_irq(pc_in, pc_script[pc_pos]);
    return when + (pc_pause[pc_pos++] ? PROBE_F_CPU / 50u : PROBE_PC_GAP);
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
    return when + PROBE_BUS_GAP;
}

/* A byte the firmware sent on the bus: answer complete READ_DATA packets. */
static void bus_out(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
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
            avr_cycle_timer_register(avr, PROBE_REPLY_DELAY, bus_tick, NULL);
            n_replies++;
        }
        bus_rx_len = 0;
    } else if (bus_rx_len >= sizeof bus_rx) {
        n_sync_writes += (bus_rx[2] == 0xFE && bus_rx[4] == 0x83);
        bus_rx_len = 0;   /* a SYNC_WRITE (58 bytes) or junk: nothing to answer */
    }
}

/* Firmware output to the PC: dropped (the probe only looks at memory). */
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
    char line[256];
    struct { char name[64]; unsigned addr, size; } st[PROBE_MAX_STACKS];
    int nst = 0, bad = 0;
    double seconds = argc > 2 ? atof(argv[2]) : 4.0;

    if (argc < 2) {
        fprintf(stderr, "usage: avr-nm -S FIRMWARE.elf | %s FIRMWARE.elf [seconds]\n", argv[0]);
        return 2;
    }
    while (fgets(line, sizeof line, stdin) && nst < PROBE_MAX_STACKS) {
        char name[64];
        unsigned addr, size;
        char kind;
        if (sscanf(line, "%x %x %c %63s", &addr, &size, &kind, name) == 4
                && strncmp(name, "stack_", 6) == 0) {
            snprintf(st[nst].name, sizeof st[nst].name, "%s", name);
            st[nst].addr = addr & 0xFFFFu;
            st[nst].size = size;
            nst++;
        }
    }
    if (nst == 0) {
        fprintf(stderr, "stack_probe: no stack_* symbols on stdin (pipe avr-nm -S %s)\n",
                argv[1]);
        return 2;
    }
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "stack_probe: cannot read %s\n", argv[1]);
        return 2;
    }
    snprintf(fw.mmcu, sizeof fw.mmcu, "atmega128");
    fw.frequency = PROBE_F_CPU;
    avr = avr_make_mcu_by_name(fw.mmcu);
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = PROBE_F_CPU;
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
    avr_cycle_timer_register(avr, PROBE_F_CPU / 2, pc_tick, NULL);   /* after 0.5 s */

    avr_cycle_count_t end = (avr_cycle_count_t)(seconds * PROBE_F_CPU);
    int state = cpu_Running;
    while (avr->cycle < end && state != cpu_Done && state != cpu_Crashed) {
        state = avr_run(avr);
    }
    if (state == cpu_Crashed) {
        fprintf(stderr, "stack_probe: the simulated CPU crashed at pc 0x%05X\n", avr->pc);
        return 1;
    }
    printf("stack_probe: %.1f s simulated; PC bytes in %zu, out %u; bus SYNC_WRITEs %u, "
           "READ_DATA answered %u\n", seconds, pc_pos, n_pc_out, n_sync_writes, n_replies);
    if (n_sync_writes == 0 || n_replies == 0 || n_pc_out == 0) {
        fprintf(stderr, "stack_probe: the firmware did not serve the traffic\n");
        bad = 1;
    }
    printf("%-14s %6s %6s %10s\n", "stack", "size", "used", "untouched");
    for (int i = 0; i < nst; i++) {
        unsigned n = 0;
        while (n < st[i].size && avr->data[st[i].addr + n] == 0xA5) {
            n++;
        }
        printf("%-14s %6u %6u %10u\n", st[i].name, st[i].size, st[i].size - n, n);
        if (n < PROBE_MARGIN) {
            fprintf(stderr, "stack_probe: %s is within %u bytes of its canary\n", st[i].name,
                    PROBE_MARGIN);
            bad = 1;
        }
    }
    return bad;
}
