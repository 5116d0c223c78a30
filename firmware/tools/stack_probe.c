/*
 * stack_probe: stack high-water marks of the four firmware tasks under traffic.
 *
 *   avr-nm -S betty_firmware.elf | stack_probe betty_firmware.elf [seconds]
 *
 * Runs the AVR .elf on simavr's ATmega128 at 16 MHz for `seconds` of simulated time
 * (default 4) with a PC that sends a frame every 20 ms on USART1 (SYNC_WRITE, KERNEL at
 * 1000, 2000, 10 Hz and back to adaptive, and bursts of garbage), and ten minimal servos on
 * USART0 that answer every READ_DATA 500 us after it (both links: soak_link.c). Then it
 * counts, for each stack_* symbol read from stdin (avr-nm -S lines), the bytes at the bottom
 * still holding the paint (0xA5). Prints a table; exits 1
 * if a task came within 8 bytes of its canary (or broke it), 2 on a usage error.
 * This is a check of stack sizes, not a timing: the traffic is fixed, cycle-exact.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "soak_link.h"

#define PROBE_F_CPU SOAK_LINK_F_CPU
#define PROBE_PC_GAP 3300u          /* cycles between PC bytes (> one byte at 57600) */
#define PROBE_MARGIN 8u
#define PROBE_MAX_STACKS 8

static soak_link_t rig;           /* the simulated CM-2+ and its two links */
static soak_link_script_t script; /* frame_end: a 20 ms pause after this byte */
static size_t pc_pos;

/* The PC side: SYNC_WRITEs at many positions, rate changes, garbage. */
static void build_script(void)
{
    static const uint16_t rates[] = {1000, 2000, 10, 1000};
    for (int k = 0; k < 40; k++) {
        soak_link_script_sync_write(&script, (uint16_t)(300 + 10 * k));
        if (k % 10 == 5) {
            soak_link_script_kernel(&script, 1, rates[k / 10]);
        }
        if (k % 7 == 3) {
            for (int g = 0; g < 30 && script.len < sizeof script.bytes; g++) {
                script.bytes[script.len++] = (uint8_t)(g * 37 + k);   /* garbage, FF included */
            }
        }
    }
    soak_link_script_kernel(&script, 0, 10);   /* back to adaptive, from 10 Hz */
}

/* Next PC byte onto USART1; the script runs once. */
static avr_cycle_count_t pc_tick(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)param;
    if (pc_pos >= script.len) {
        return 0;
    }
    avr_raise_irq(rig.pc_in, script.bytes[pc_pos]);
    return when + (script.frame_end[pc_pos++] ? PROBE_F_CPU / 50u : PROBE_PC_GAP);
}

int main(int argc, char **argv)
{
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
    build_script();
    avr_t *avr = soak_link_start(&rig, "stack_probe", argv[1], pc_tick);
    int state = soak_link_run(&rig, (avr_cycle_count_t)(seconds * PROBE_F_CPU), 0, NULL);
    if (state == cpu_Crashed) {
        fprintf(stderr, "stack_probe: the simulated CPU crashed at pc 0x%05X\n", avr->pc);
        return 1;
    }
    printf("stack_probe: %.1f s simulated; PC bytes in %zu, out %lu; bus SYNC_WRITEs %lu, "
           "READ_DATA answered %lu\n", seconds, pc_pos, rig.n_pc_out, rig.n_sync_writes,
           rig.n_replies);
    if (rig.n_sync_writes == 0 || rig.n_replies == 0 || rig.n_pc_out == 0) {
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
