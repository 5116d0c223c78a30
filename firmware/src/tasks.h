/*
 * tasks: the paper's four tasks (section 3.1) and the queues between them.
 *
 *   0 idle    always ready: toggles the LED, checks the stack canaries; keeps the CPU
 *             until the next tick unless work for a PC command waits (a complete frame
 *             in the receive queue, a goal, a bus the servo task can now take)
 *   1 PC      USART1 receive queue -> frame decoder -> goal FIFO / kernel requests;
 *             report queue -> USART1 transmit queue
 *   2 servo   goal FIFO -> joint-limit clamp -> Dynamixel SYNC_WRITE on the bus
 *   3 torque  READ_DATA of servos 1..10 -> TORQUE_REPORT (+ STATUS every 8th) -> report
 *             queue; runs the PID on the round's latency and jitter
 *
 * Each task body is a step function doing a bounded piece of work and returning whether
 * it made progress; the target wraps it in `for (;;) if (!step()) kernel_yield();`, the
 * host tests call the steps directly.
 *
 * Queues (contract in queue.h; P = producer, C = consumer):
 *   tasks_pc_rx     ring   P: USART1 RX interrupt   C: PC task
 *   tasks_pc_tx     ring   P: PC task               C: USART1 UDRE interrupt
 *   tasks_report_q  ring   P: torque task           C: PC task
 *   tasks_bus_tx    linear P: bus owner task        C: USART0 UDRE interrupt
 *   tasks_bus_rx    ring   P: USART0 RX interrupt   C: bus owner task
 * The goal FIFO (PC -> servo task) is a ring of whole SYNC_WRITEs with the same SPSC
 * discipline. The bus is shared by the servo and torque tasks through a one-byte lock
 * held for one packet exchange; a task refused while it is busy is next in line, so a
 * SYNC_WRITE waits at most for the READ_DATA exchange in progress.
 */
#ifndef BETTY_TASKS_H
#define BETTY_TASKS_H

#include <stdbool.h>
#include <stdint.h>

#include "pid.h"
#include "proto.h"
#include "queue.h"

#define TASKS_PC_RX_SIZE 128u
#define TASKS_PC_TX_SIZE 128u
#define TASKS_REPORT_SIZE 128u
#define TASKS_BUS_TX_SIZE 64u
#define TASKS_BUS_RX_SIZE 64u
#define TASKS_GOALS 4u                    /* SYNC_WRITEs waiting for the servo task */
#define TASKS_STATUS_EVERY 8u             /* a STATUS after every 8th TORQUE_REPORT */
#define TASKS_REPLY_TIMEOUT_US 3000UL     /* a servo silent this long after READ_DATA */
#define TASKS_SYNC_SOON_BYTES 4u          /* PC bytes ~ one READ_DATA exchange (0.7 ms) */

enum { TASKS_IDLE = 0, TASKS_PC = 1, TASKS_SERVO = 2, TASKS_TORQUE = 3 };

extern queue_ring_t tasks_pc_rx;
extern queue_ring_t tasks_pc_tx;
extern queue_ring_t tasks_report_q;
extern queue_lin_t tasks_bus_tx;
extern queue_ring_t tasks_bus_rx;

/* Counters and state, readable by tests and the STATUS frame. */
typedef struct {
    uint16_t applied;                     /* SYNC_WRITEs put on the bus */
    uint16_t bad_frames;                  /* decoder bad frames + KERNEL frames with a bad mode */
    uint16_t overflows;                   /* bytes/goals lost in any FIFO, saturating */
    uint16_t bad_status;                  /* bad / missing / foreign status packets */
    uint16_t timeouts;                    /* servo timeout mask of the last round */
    uint8_t dxl_errors;                   /* error bits OR-ed since the last STATUS */
    uint8_t reported_faults;              /* stack faults already sent in a STATUS */
    uint8_t seq;                          /* next TORQUE_REPORT sequence number */
    uint8_t adaptive;                     /* 1: the PID sets the tick */
    uint32_t latency_us;                  /* last round */
    uint32_t jitter_us;                   /* |latency(k) - latency(k-1)| */
    uint32_t rounds;                      /* torque rounds completed */
    pid_state_t pid;
} tasks_stats_t;

extern tasks_stats_t tasks_stats;

/* Reset every queue, counter and state machine (power-up state: adaptive, 10 Hz). */
void tasks_init(void);

/* true: work for a PC command is waiting that the other tasks can do now (the idle task
 * then yields instead of keeping the CPU until the next tick) */
bool tasks_idle_step(void);
/* false: nothing to do, or a goal was just queued for the servo task: yield */
bool tasks_pc_step(void);
bool tasks_servo_step(void);
bool tasks_torque_step(void);

/* Task bodies for kernel_add_task (never return). */
void tasks_idle_main(void);
void tasks_pc_main(void);
void tasks_servo_main(void);
void tasks_torque_main(void);

#endif
