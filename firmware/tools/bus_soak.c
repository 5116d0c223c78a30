/*
 * bus_soak: the AVR firmware under a PC rig that never pauses, in libsimavr.
 *
 *   bus_soak betty_firmware.elf [seconds]
 *
 * Runs the .elf on simavr's ATmega128 at 16 MHz for `seconds` of simulated time (default
 * 40) with a PC that sends full-resolution SYNC_WRITEs back to back (the next byte as soon
 * as the firmware has read the last, as the harness does), switching the tick between a
 * fixed 1000 Hz and 10 Hz every 50 frames, and ten minimal servos answering every
 * READ_DATA 500 us after it (both links: soak_link.c). The bus must never fall silent for a second, and SYNC_WRITEs
 * and reports must keep flowing to the end; exits 1 if not (printing the state of the bus
 * interrupts), 2 on a usage error. Cycle-exact: the same firmware gives the same run.
 * (A TXC flag cleared after the UDR0 write, not before, lost a packet's end in simavr's
 * UART after some 12 s of this traffic and wedged the bus for good.)
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "soak_link.h"

#define SOAK_F_CPU SOAK_LINK_F_CPU
#define SOAK_PC_BYTE 2992u          /* simavr's byte at UBRR 16: (16 + 1) x 16 x 11 cycles */
#define SOAK_SILENCE (SOAK_F_CPU)   /* one second without a bus byte: wedged */
#define SOAK_UCSR1A 0x9Bu           /* data-space addresses (ATmega128) */
#define SOAK_UCSR0A 0x2Bu
#define SOAK_UCSR0B 0x2Au
#define SOAK_RXC 0x80u

static soak_link_t rig;           /* the simulated CM-2+ and its two links */
static soak_link_script_t script;
static size_t script_pos;
static unsigned long n_pc_in;

/* 100 SYNC_WRITEs, a KERNEL frame before the 1st (fixed 1000 Hz) and the 51st (fixed 10 Hz). */
static void build_script(void)
{
    for (int k = 0; k < 100; k++) {
        if (k % 50 == 0) {
            soak_link_script_kernel(&script, 1, k == 0 ? 1000 : 10);
        }
        soak_link_script_sync_write(&script, (uint16_t)(300 + 4 * k));
    }
}

/* Next PC byte onto USART1, once the firmware has read the last one; the script loops. */
static avr_cycle_count_t pc_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (a->data[SOAK_UCSR1A] & SOAK_RXC) {
        return when + 8u;
    }
    avr_raise_irq(rig.pc_in, script.bytes[script_pos]);
    n_pc_in++;
    script_pos = (script_pos + 1u) % script.len;
    return when + SOAK_PC_BYTE;
}

int main(int argc, char **argv)
{
    double seconds = argc > 2 ? atof(argv[2]) : 40.0;
    unsigned long sync_half = 0, out_half = 0;

    if (argc < 2 || seconds <= 0) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [seconds > 0]\n", argv[0]);
        return 2;
    }
    build_script();
    avr_t *avr = soak_link_start(&rig, "bus_soak", argv[1], pc_tick);
    avr_cycle_count_t end = (avr_cycle_count_t)(seconds * SOAK_F_CPU);
    int wedged = 0;
    int state = soak_link_run(&rig, end / 2u, SOAK_SILENCE, &wedged);
    if (!wedged && avr->cycle >= end / 2u) {
        sync_half = rig.n_sync_writes ? rig.n_sync_writes : 1u;   /* the counts at half time */
        out_half = rig.n_pc_out;
    }
    if (!wedged && state != cpu_Done && state != cpu_Crashed) {
        state = soak_link_run(&rig, end, SOAK_SILENCE, &wedged);
    }
    printf("bus_soak: %.1f s simulated; PC bytes in %lu, out %lu; bus SYNC_WRITEs %lu, "
           "READ_DATA answered %lu\n", (double)avr->cycle / SOAK_F_CPU, n_pc_in, rig.n_pc_out,
           rig.n_sync_writes, rig.n_replies);
    if (state == cpu_Crashed) {
        fprintf(stderr, "bus_soak: the simulated CPU crashed at pc 0x%05X\n", avr->pc);
        return 1;
    }
    if (wedged) {
        fprintf(stderr, "bus_soak: no bus byte for 1 s since cycle %llu; UCSR0A=%02X "
                "UCSR0B=%02X\n", (unsigned long long)rig.last_bus_byte, avr->data[SOAK_UCSR0A],
                avr->data[SOAK_UCSR0B]);
        return 1;
    }
    if (rig.n_sync_writes <= sync_half || rig.n_pc_out <= out_half || rig.n_replies == 0) {
        fprintf(stderr, "bus_soak: SYNC_WRITEs or reports stopped in the second half\n");
        return 1;
    }
    return 0;
}
