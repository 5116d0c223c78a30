/*
 * kernel: pre-emptive round-robin multitasking (paper section 3.1).
 *
 * Every task is always ready; a task with nothing to do calls kernel_yield() and the next
 * one runs at once. The timer compare interrupt pre-empts the running task at every tick.
 * A switch (port/atmega128/switch.S) saves the complete task state (r0..r31, SREG,
 * RAMPZ) on the task's own stack, stores SP in the task's TCB, picks the next task of the
 * ring (kernel_pick_next: current = current->next) and restores that task the same way.
 * The tick starts at KERNEL_TICK_START_HZ and is changed at run time with
 * kernel_set_tick_hz (the PID, or a KERNEL frame from the PC).
 * Stacks are painted with KERNEL_STACK_PAINT; the lowest KERNEL_CANARY_BYTES of each are
 * its canary, checked by kernel_check_stacks (sticky fault mask, reported in STATUS).
 */
#ifndef BETTY_KERNEL_H
#define BETTY_KERNEL_H

#include <stdint.h>

#ifndef F_CPU
#error "F_CPU must be defined (the CPU clock in Hz), e.g. -DF_CPU=16000000UL"
#endif

#define KERNEL_MAX_TASKS 4u
#define KERNEL_TICK_PRESCALE 64UL       /* Timer1 clock = F_CPU / 64 */
#define KERNEL_TICK_CLOCK_HZ (F_CPU / KERNEL_TICK_PRESCALE)
#define KERNEL_TICK_START_HZ 10u        /* paper: initial timer frequency 10 Hz */
#define KERNEL_TICK_MIN_HZ 10u
#define KERNEL_TICK_MAX_HZ 2000u
#define KERNEL_STACK_PAINT 0xA5u
#define KERNEL_CANARY_BYTES 4u
#define KERNEL_RETIME_KEEP 0xFFFFu

/* The 16-bit compare register must hold every top in range */
_Static_assert(KERNEL_TICK_CLOCK_HZ / KERNEL_TICK_MIN_HZ - 1u <= 0xFFFFu,
               "slowest tick does not fit Timer1: raise KERNEL_TICK_PRESCALE");
_Static_assert(KERNEL_TICK_CLOCK_HZ / KERNEL_TICK_MAX_HZ - 1u >= 16u,
               "fastest tick too short for the timer: lower KERNEL_TICK_PRESCALE");

/* Task control block. The switch code relies on sp at offset 0 and next right after. */
typedef struct kernel_task {
    volatile uintptr_t sp;              /* saved stack pointer while not running */
    struct kernel_task *next;           /* ring order of the round robin */
    uint8_t *stack;                     /* lowest address of the stack (canary end) */
    uint16_t stack_size;
    uint8_t index;                      /* 0..KERNEL_MAX_TASKS-1, bit of the fault mask */
} kernel_task_t;

extern kernel_task_t *volatile kernel_current;

/* Forget all tasks (before adding them). */
void kernel_init(void);

/* Add a task to the ring: paint its stack and build its first context. Returns its
 * index, or -1 if KERNEL_MAX_TASKS are already added or the stack is too small. */
int kernel_add_task(kernel_task_t *t, void (*entry)(void), uint8_t *stack, uint16_t size);

/* Start the tick and the first task added; never returns on the target. */
void kernel_start(void);

/* The scheduler's choice (also done inline by the switch code): the next task in the
 * ring becomes current. Returns it. */
kernel_task_t *kernel_pick_next(void);

/* Give the rest of this slice to the next task. Call with interrupts enabled. */
void kernel_yield(void);

/* Compare value (Timer1 top) for a tick of hz (clamped to the bounds), rounded. */
uint16_t kernel_tick_top(uint16_t hz);

/* Retiming rule used by the port when the top changes: with the counter at tcnt and the
 * new top already written, return the counter value to write so the current period ends
 * at the new top without being lost (KERNEL_RETIME_KEEP: leave the counter alone). */
uint16_t kernel_retime(uint16_t tcnt, uint16_t new_top);

/* Set the tick rate (clamped to KERNEL_TICK_MIN_HZ..KERNEL_TICK_MAX_HZ); returns the rate
 * set. Takes effect within the current tick period; no tick is lost. Any task. */
uint16_t kernel_set_tick_hz(uint16_t hz);
uint16_t kernel_tick_hz(void);

/* Check every task's canary; returns the sticky mask of tasks whose canary broke. */
uint8_t kernel_check_stacks(void);

/* Bytes at the bottom of a task's stack never written so far (high-water mark). */
uint16_t kernel_stack_unused(const kernel_task_t *t);

/* Number of tasks added. */
uint8_t kernel_task_count(void);
kernel_task_t *kernel_task(uint8_t index);

#endif
