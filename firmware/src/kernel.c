/* kernel: see kernel.h. The chip-specific half lives in port/<chip>/. */
#include "kernel.h"

#include "port.h"

#define KERNEL_MIN_STACK 48u   /* first context (36 bytes) + canary + a little */

kernel_task_t *volatile kernel_current;

static kernel_task_t *kernel_tasks[KERNEL_MAX_TASKS];
static uint8_t kernel_ntasks;
static volatile uint8_t kernel_faults;
static volatile uint16_t kernel_hz;

void kernel_init(void)
{
    kernel_ntasks = 0;
    kernel_faults = 0;
    kernel_current = 0;
    kernel_hz = KERNEL_TICK_START_HZ;
}

int kernel_add_task(kernel_task_t *t, void (*entry)(void), uint8_t *stack, uint16_t size)
{
    if (kernel_ntasks >= KERNEL_MAX_TASKS || size < KERNEL_MIN_STACK) {
        return -1;
    }
    for (uint16_t i = 0; i < size; i++) {
        stack[i] = KERNEL_STACK_PAINT;
    }
    t->stack = stack;
    t->stack_size = size;
    t->index = kernel_ntasks;
    t->sp = kernel_port_init_stack(stack, size, entry);
    kernel_tasks[kernel_ntasks++] = t;
    /* close the ring: the newest task leads back to the first */
    t->next = kernel_tasks[0];
    if (t->index > 0) {
        kernel_tasks[t->index - 1u]->next = t;
    }
    if (kernel_current == 0) {
        kernel_current = t;
    }
    return t->index;
}

void kernel_start(void)
{
    kernel_set_tick_hz(kernel_hz);
    kernel_port_start();
}

kernel_task_t *kernel_pick_next(void)
{
    kernel_current = kernel_current->next;
    return kernel_current;
}

void kernel_yield(void)
{
    kernel_port_yield();
}

uint16_t kernel_tick_top(uint16_t hz)
{
    if (hz < KERNEL_TICK_MIN_HZ) {
        hz = KERNEL_TICK_MIN_HZ;
    }
    if (hz > KERNEL_TICK_MAX_HZ) {
        hz = KERNEL_TICK_MAX_HZ;
    }
    return (uint16_t)((KERNEL_TICK_CLOCK_HZ + hz / 2u) / hz - 1u);
}

uint16_t kernel_retime(uint16_t tcnt, uint16_t new_top)
{
    /* The counter only matches when it steps onto the top. If it already stands on or
     * past the new top (or is one step short, racing the write), it would run on to
     * 0xFFFF and lose the tick: put it two steps short so the period ends at once.
     * (A counter write blocks a match in the next timer clock, hence two, not one.) */
    if ((uint32_t)tcnt + 1u >= new_top) {
        return (uint16_t)(new_top - 2u);
    }
    return KERNEL_RETIME_KEEP;
}

uint16_t kernel_set_tick_hz(uint16_t hz)
{
    if (hz < KERNEL_TICK_MIN_HZ) {
        hz = KERNEL_TICK_MIN_HZ;
    }
    if (hz > KERNEL_TICK_MAX_HZ) {
        hz = KERNEL_TICK_MAX_HZ;
    }
    kernel_port_set_tick_top(kernel_tick_top(hz));
    kernel_hz = hz;
    return hz;
}

uint16_t kernel_tick_hz(void)
{
    return kernel_hz;
}

uint8_t kernel_check_stacks(void)
{
    uint8_t mask = 0;

    for (uint8_t t = 0; t < kernel_ntasks; t++) {
        const uint8_t *bottom = kernel_tasks[t]->stack;
        for (uint8_t i = 0; i < KERNEL_CANARY_BYTES; i++) {
            if (bottom[i] != KERNEL_STACK_PAINT) {
                mask |= (uint8_t)(1u << t);
                break;
            }
        }
    }
    if (mask) {
        uint8_t s = port_irq_save();     /* two tasks may report at once */
        kernel_faults |= mask;
        port_irq_restore(s);
    }
    return kernel_faults;
}

uint16_t kernel_stack_unused(const kernel_task_t *t)
{
    uint16_t n = 0;

    while (n < t->stack_size && t->stack[n] == KERNEL_STACK_PAINT) {
        n++;
    }
    return n;
}

uint8_t kernel_task_count(void)
{
    return kernel_ntasks;
}

kernel_task_t *kernel_task(uint8_t index)
{
    return index < kernel_ntasks ? kernel_tasks[index] : 0;
}
