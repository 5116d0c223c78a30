/* Host tests of kernel: round-robin pick, stack paint and canaries, tick top values and
 * the retiming rule that keeps a rate change from losing a tick. */
#include "check.h"
#include "kernel.h"
#include "port_host.h"

static uint8_t stacks[5][64];
static kernel_task_t tasks[5];

/* A task body for kernel_add_task; the host tests never run it. */
static void never_run(void)
{
}

static void test_ring_and_pick(void)
{
    kernel_init();
    CHECK_EQ(kernel_task_count(), 0);
    for (int i = 0; i < 4; i++) {
        CHECK_EQ(kernel_add_task(&tasks[i], never_run, stacks[i], sizeof stacks[i]), i);
    }
    CHECK_EQ(kernel_add_task(&tasks[4], never_run, stacks[4], sizeof stacks[4]), -1);
    CHECK_EQ(kernel_task_count(), 4);
    CHECK(kernel_current == &tasks[0]);
    /* round robin in the order added, wrapping, every task equally often */
    int runs[4] = {0};
    for (int k = 0; k < 400; k++) {
        kernel_task_t *next = kernel_pick_next();
        CHECK(next == &tasks[(k + 1) % 4]);
        runs[next->index]++;
    }
    for (int i = 0; i < 4; i++) {
        CHECK_EQ(runs[i], 100);
        CHECK(kernel_task(i) == &tasks[i]);
    }
    CHECK(kernel_task(4) == NULL);
    /* a stack too small for a first context is refused */
    kernel_init();
    CHECK_EQ(kernel_add_task(&tasks[0], never_run, stacks[0], 16), -1);
    /* a single task is its own successor */
    CHECK_EQ(kernel_add_task(&tasks[0], never_run, stacks[0], sizeof stacks[0]), 0);
    CHECK(kernel_pick_next() == &tasks[0]);
}

static void test_canaries(void)
{
    kernel_init();
    for (int i = 0; i < 4; i++) {
        kernel_add_task(&tasks[i], never_run, stacks[i], sizeof stacks[i]);
    }
    for (int i = 0; i < 4; i++) {
        CHECK_EQ(kernel_stack_unused(&tasks[i]), sizeof stacks[i]);   /* fully painted */
    }
    CHECK_EQ(kernel_check_stacks(), 0);
    /* a task using its stack down to 10 bytes from the bottom: no fault, high water seen */
    for (int b = 10; b < 64; b++) {
        stacks[1][b] = 0;
    }
    CHECK_EQ(kernel_check_stacks(), 0);
    CHECK_EQ(kernel_stack_unused(&tasks[1]), 10);
    /* the servo task (2) overflows into its last canary byte */
    stacks[2][KERNEL_CANARY_BYTES - 1] = 0x00;
    CHECK_EQ(kernel_check_stacks(), 0x04);
    /* the mask is sticky: repairing the byte does not hide the fault */
    stacks[2][KERNEL_CANARY_BYTES - 1] = KERNEL_STACK_PAINT;
    CHECK_EQ(kernel_check_stacks(), 0x04);
    stacks[3][0] = 0x42;
    CHECK_EQ(kernel_check_stacks(), 0x0C);
    /* a write just above the canary is not a fault */
    kernel_init();
    kernel_add_task(&tasks[0], never_run, stacks[0], sizeof stacks[0]);
    stacks[0][KERNEL_CANARY_BYTES] = 0;
    CHECK_EQ(kernel_check_stacks(), 0);
}

static void test_tick_top(void)
{
    /* computed from F_CPU and the prescaler: 16 MHz / 64 = 250 kHz */
    CHECK_EQ(KERNEL_TICK_CLOCK_HZ, 250000UL);
    CHECK_EQ(kernel_tick_top(10), 24999);
    CHECK_EQ(kernel_tick_top(100), 2499);
    CHECK_EQ(kernel_tick_top(1000), 249);
    CHECK_EQ(kernel_tick_top(2000), 124);
    CHECK_EQ(kernel_tick_top(1), kernel_tick_top(KERNEL_TICK_MIN_HZ));
    CHECK_EQ(kernel_tick_top(60000), kernel_tick_top(KERNEL_TICK_MAX_HZ));
    for (uint32_t hz = KERNEL_TICK_MIN_HZ; hz <= KERNEL_TICK_MAX_HZ; hz++) {
        double real = (double)KERNEL_TICK_CLOCK_HZ / (kernel_tick_top((uint16_t)hz) + 1.0);
        double rel = real / (double)hz - 1.0;
        CHECK(rel < 0.005 && rel > -0.005);   /* within 0.5 % of the asked rate */
    }
    port_host_reset();
    kernel_init();
    CHECK_EQ(kernel_tick_hz(), KERNEL_TICK_START_HZ);
    CHECK_EQ(kernel_set_tick_hz(1000), 1000);
    CHECK_EQ(port_host_tick_top, 249);
    CHECK_EQ(kernel_tick_hz(), 1000);
    CHECK_EQ(kernel_set_tick_hz(3), KERNEL_TICK_MIN_HZ);
    CHECK_EQ(port_host_tick_top, 24999);
}

/*
 * Model of Timer1 in CTC mode (ATmega128 data sheet): at each timer clock the counter is
 * cleared if it equals OCR1A (a compare match: one tick), else incremented (wrapping at
 * 0xFFFF); a CPU write to TCNT1 blocks the match of the next timer clock.
 */
typedef struct {
    uint16_t tcnt, ocr;
    int blocked;
    uint32_t ticks, since_tick, longest;
} ctc_t;

/* One timer clock of the model. */
static void ctc_clock(ctc_t *t)
{
    if (t->tcnt == t->ocr && !t->blocked) {
        t->tcnt = 0;
        t->ticks++;
        if (t->since_tick + 1 > t->longest) {
            t->longest = t->since_tick + 1;
        }
        t->since_tick = 0;
    } else {
        t->tcnt++;
        t->since_tick++;
    }
    t->blocked = 0;
}

/* Change the top as kernel_port_set_tick_top does (or naively); `race` puts a timer clock
 * between the OCR write and the counter read. */
static void ctc_set_top(ctc_t *t, uint16_t top, int use_retime, int race)
{
    t->ocr = top;
    if (race) {
        ctc_clock(t);
    }
    if (use_retime) {
        uint16_t fix = kernel_retime(t->tcnt, top);
        if (fix != KERNEL_RETIME_KEEP) {
            t->tcnt = fix;
            t->blocked = 1;
        }
    }
}

/* Run random rate changes; returns the longest gap between ticks in timer clocks. */
static uint32_t ctc_run(int use_retime, uint32_t seed, uint32_t *ticks, uint32_t *bound)
{
    ctc_t t = {0, kernel_tick_top(2000), 0, 0, 0, 0};
    static const uint16_t rates[] = {10, 2000, 1000, 37, 2000, 100, 1999, 10, 500, 2000};

    *bound = 0;
    for (int change = 0; change < 100; change++) {
        uint16_t old_top = t.ocr;
        uint16_t hz = rates[(seed >> 3) % 10];
        seed = seed * 1103515245UL + 12345UL;
        uint32_t wait = (seed >> 8) % (uint32_t)(old_top + 1u);   /* anywhere in a period */
        for (uint32_t c = 0; c < wait; c++) {
            ctc_clock(&t);
        }
        uint16_t top = kernel_tick_top(hz);
        /* the gap around a change may last old (if already past) or new top + slack */
        uint32_t allowed = (uint32_t)(old_top > top ? old_top : top) + 4u;
        if (allowed > *bound) {
            *bound = allowed;
        }
        ctc_set_top(&t, top, use_retime, (int)((seed >> 20) & 1u));
        for (uint32_t c = 0; c < 3u * (top + 1u); c++) {
            ctc_clock(&t);
        }
    }
    *ticks = t.ticks;
    return t.longest;
}

static void test_rate_change_loses_no_tick(void)
{
    uint32_t ticks, bound;

    for (uint32_t seed = 1; seed < 12; seed++) {
        uint32_t longest = ctc_run(1, seed, &ticks, &bound);
        /* never a period past the longer of the old and the new one (no run to 0xFFFF) */
        CHECK(longest <= bound);
        CHECK(ticks >= 100u * 2u);
    }
    /* the same schedule without the rule does lose ticks (the check above can fail) */
    int lost = 0;
    for (uint32_t seed = 1; seed < 12; seed++) {
        if (ctc_run(0, seed, &ticks, &bound) > bound) {
            lost++;
        }
    }
    CHECK(lost > 0);
    /* the rule itself */
    CHECK_EQ(kernel_retime(10, 124), KERNEL_RETIME_KEEP);
    CHECK_EQ(kernel_retime(122, 124), KERNEL_RETIME_KEEP);
    CHECK_EQ(kernel_retime(123, 124), 122);
    CHECK_EQ(kernel_retime(124, 124), 122);
    CHECK_EQ(kernel_retime(20000, 124), 122);
}

int main(void)
{
    test_ring_and_pick();
    test_canaries();
    test_tick_top();
    test_rate_change_loses_no_tick();
    return check_report("test_kernel");
}
