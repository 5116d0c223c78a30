/*
 * queue: the byte FIFOs between interrupts and tasks (paper section 3.1).
 *
 * Contract (both kinds):
 *   - Single producer, single consumer. Exactly one context calls the producer functions
 *     (put, and reset for the linear queue) and exactly one context calls the consumer
 *     functions (get, peek); either side may be an interrupt handler, the other a task.
 *     No function disables interrupts: each index is one byte, written only by its owner,
 *     so its loads and stores are atomic on the AVR.
 *   - A put on a full queue stores nothing, returns false and increments the queue's
 *     overflow counter; queued bytes are never overwritten. The counter is free-running
 *     mod 256 and written by the producer only: a reader keeps the last value it saw and
 *     accumulates the difference (queue_overflow_delta).
 *   - A get on an empty queue returns false and leaves *out unchanged.
 *   - Capacities are powers of two from 2 to 128 bytes, checked at compile time by the
 *     QUEUE_RING_DEFINE / QUEUE_LIN_DEFINE macros.
 *
 * Circular queue (queue_ring_*): free-running 8-bit head (producer) and tail (consumer)
 * indices, masked into the buffer; count = head - tail (mod 256) never exceeds the
 * capacity, so full and empty are told apart without a spare slot.
 *
 * Linear queue (queue_lin_*): items are put at the rear and taken from the front of a
 * plain array; space freed by gets is not reused until the producer resets the queue.
 * The producer may call queue_lin_reset only while the consumer is stopped (for the bus
 * transmit queue: the UDRE interrupt is disabled once the queue ran empty). This is the
 * paper's "interrupt linear queue", used for whole packets.
 */
#ifndef BETTY_QUEUE_H
#define BETTY_QUEUE_H

#include <stdbool.h>
#include <stdint.h>

#define QUEUE_SIZE_MAX 128u

typedef struct {
    uint8_t *buf;
    uint8_t mask;               /* capacity - 1 */
    volatile uint8_t head;      /* producer: next slot to write (free-running) */
    volatile uint8_t tail;      /* consumer: next slot to read (free-running) */
    volatile uint8_t overflows; /* producer: puts refused because the queue was full */
} queue_ring_t;

typedef struct {
    uint8_t *buf;
    uint8_t size;               /* capacity */
    volatile uint8_t rear;      /* producer: number of bytes put since the last reset */
    volatile uint8_t front;     /* consumer: number of bytes taken since the last reset */
    volatile uint8_t overflows; /* producer: puts refused because rear reached size */
} queue_lin_t;

#define QUEUE_IS_POW2(n) ((n) >= 2u && (n) <= QUEUE_SIZE_MAX && ((n) & ((n) - 1u)) == 0u)

/* Define a circular queue `name` of `size` bytes (a power of two, 2..128). */
#define QUEUE_RING_DEFINE(name, size)                                                   \
    _Static_assert(QUEUE_IS_POW2(size), #name ": size must be a power of two in 2..128"); \
    static uint8_t name##_storage[(size)];                                              \
    queue_ring_t name = {name##_storage, (uint8_t)((size) - 1u), 0, 0, 0}

/* Define a linear queue `name` of `size` bytes (a power of two, 2..128). */
#define QUEUE_LIN_DEFINE(name, size)                                                    \
    _Static_assert(QUEUE_IS_POW2(size), #name ": size must be a power of two in 2..128"); \
    static uint8_t name##_storage[(size)];                                              \
    queue_lin_t name = {name##_storage, (uint8_t)(size), 0, 0, 0}

/* Circular queue. init: both sides stopped. */
void queue_ring_init(queue_ring_t *q, uint8_t *buf, uint8_t size);
bool queue_ring_put(queue_ring_t *q, uint8_t byte);             /* producer */
bool queue_ring_get(queue_ring_t *q, uint8_t *out);             /* consumer */
bool queue_ring_peek(const queue_ring_t *q, uint8_t *out);      /* consumer */
uint8_t queue_ring_count(const queue_ring_t *q);                /* either side */
uint8_t queue_ring_free(const queue_ring_t *q);                 /* either side */
uint8_t queue_ring_capacity(const queue_ring_t *q);
/* consumer: drop everything queued (the producer may keep putting meanwhile) */
void queue_ring_flush(queue_ring_t *q);

/* Linear queue. init: both sides stopped. */
void queue_lin_init(queue_lin_t *q, uint8_t *buf, uint8_t size);
bool queue_lin_put(queue_lin_t *q, uint8_t byte);               /* producer */
bool queue_lin_get(queue_lin_t *q, uint8_t *out);               /* consumer */
uint8_t queue_lin_count(const queue_lin_t *q);                  /* bytes put, not taken */
uint8_t queue_lin_room(const queue_lin_t *q);                   /* puts left before reset */
bool queue_lin_drained(const queue_lin_t *q);                   /* everything put was taken */
void queue_lin_reset(queue_lin_t *q);                           /* producer, consumer stopped */

/* Overflows since *seen (mod 256) for a counter read now; updates *seen. Any side. */
uint8_t queue_overflow_delta(volatile const uint8_t *counter, uint8_t *seen);

/* Put and get, always inlined, for the interrupt handlers and the per-byte loops on a
 * command's way to the bus: a call from an ISR makes gcc save every call-clobbered
 * register as well (about 60 cycles more per byte, enough for the bus interrupts at
 * 1 Mbps to keep the CPU busy and the PC-link RX interrupt waiting for a whole packet),
 * and a call per byte costs ~25 cycles in a task. Same contract as the functions above,
 * which use them. */
#define QUEUE_INLINE static inline __attribute__((always_inline))

QUEUE_INLINE bool queue_ring_put_inline(queue_ring_t *q, uint8_t byte)
{
    uint8_t head = q->head;

    if ((uint8_t)(head - q->tail) > q->mask) {
        q->overflows++;
        return false;
    }
    q->buf[head & q->mask] = byte;
    q->head = (uint8_t)(head + 1u);   /* publish after the byte is stored */
    return true;
}

QUEUE_INLINE bool queue_ring_get_inline(queue_ring_t *q, uint8_t *out)
{
    uint8_t tail = q->tail;

    if (tail == q->head) {
        return false;
    }
    *out = q->buf[tail & q->mask];
    q->tail = (uint8_t)(tail + 1u);   /* release the slot after the byte is read */
    return true;
}

QUEUE_INLINE bool queue_lin_put_inline(queue_lin_t *q, uint8_t byte)
{
    uint8_t rear = q->rear;

    if (rear >= q->size) {
        q->overflows++;
        return false;
    }
    q->buf[rear] = byte;
    q->rear = (uint8_t)(rear + 1u);
    return true;
}

QUEUE_INLINE bool queue_lin_get_inline(queue_lin_t *q, uint8_t *out)
{
    uint8_t front = q->front;

    if (front == q->rear) {
        return false;
    }
    *out = q->buf[front];
    q->front = (uint8_t)(front + 1u);
    return true;
}

#endif
