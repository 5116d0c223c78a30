/* main: bring up the CM-2+ and start the four tasks (paper section 3.1). */
#include <stdint.h>

#include "kernel.h"
#include "port_avr.h"
#include "tasks.h"

/* Stack sizes [bytes]: static worst case and measured high water plus margin
 * (firmware/README.md); -DSTACK_...= overrides them for experiments. */
#ifndef STACK_IDLE
#define STACK_IDLE 96u
#endif
#ifndef STACK_PC
#define STACK_PC 128u
#endif
#ifndef STACK_SERVO
#define STACK_SERVO 128u
#endif
#ifndef STACK_TORQUE
#define STACK_TORQUE 192u
#endif

static uint8_t stack_idle[STACK_IDLE];
static uint8_t stack_pc[STACK_PC];
static uint8_t stack_servo[STACK_SERVO];
static uint8_t stack_torque[STACK_TORQUE];

static kernel_task_t task_idle, task_pc, task_servo, task_torque;

int main(void)
{
    port_init();
    tasks_init();
    kernel_init();
    /* ring order = task numbers of the STATUS stack-fault mask */
    kernel_add_task(&task_idle, tasks_idle_main, stack_idle, sizeof stack_idle);
    kernel_add_task(&task_pc, tasks_pc_main, stack_pc, sizeof stack_pc);
    kernel_add_task(&task_servo, tasks_servo_main, stack_servo, sizeof stack_servo);
    kernel_add_task(&task_torque, tasks_torque_main, stack_torque, sizeof stack_torque);
    kernel_start();
    for (;;) {
    }
}
