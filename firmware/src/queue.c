/* queue: see queue.h for the SPSC contract. */
#include "queue.h"

void queue_ring_init(queue_ring_t *q, uint8_t *buf, uint8_t size)
{
    q->buf = buf;
    q->mask = (uint8_t)(size - 1u);
    q->head = 0;
    q->tail = 0;
    q->overflows = 0;
}

bool queue_ring_put(queue_ring_t *q, uint8_t byte)
{
    return queue_ring_put_inline(q, byte);
}

bool queue_ring_get(queue_ring_t *q, uint8_t *out)
{
    return queue_ring_get_inline(q, out);
}

bool queue_ring_peek(const queue_ring_t *q, uint8_t *out)
{
    uint8_t tail = q->tail;

    if (tail == q->head) {
        return false;
    }
    *out = q->buf[tail & q->mask];
    return true;
}

uint8_t queue_ring_count(const queue_ring_t *q)
{
    return (uint8_t)(q->head - q->tail);
}

uint8_t queue_ring_free(const queue_ring_t *q)
{
    return (uint8_t)(q->mask + 1u - queue_ring_count(q));
}

uint8_t queue_ring_capacity(const queue_ring_t *q)
{
    return (uint8_t)(q->mask + 1u);
}

void queue_ring_flush(queue_ring_t *q)
{
    q->tail = q->head;
}

void queue_lin_init(queue_lin_t *q, uint8_t *buf, uint8_t size)
{
    q->buf = buf;
    q->size = size;
    q->rear = 0;
    q->front = 0;
    q->overflows = 0;
}

bool queue_lin_put(queue_lin_t *q, uint8_t byte)
{
    return queue_lin_put_inline(q, byte);
}

bool queue_lin_get(queue_lin_t *q, uint8_t *out)
{
    return queue_lin_get_inline(q, out);
}

uint8_t queue_lin_count(const queue_lin_t *q)
{
    return (uint8_t)(q->rear - q->front);
}

uint8_t queue_lin_room(const queue_lin_t *q)
{
    return (uint8_t)(q->size - q->rear);
}

bool queue_lin_drained(const queue_lin_t *q)
{
    return q->front == q->rear;
}

void queue_lin_reset(queue_lin_t *q)
{
    q->front = 0;
    q->rear = 0;
}

uint8_t queue_overflow_delta(volatile const uint8_t *counter, uint8_t *seen)
{
    uint8_t now = *counter;
    uint8_t delta = (uint8_t)(now - *seen);

    *seen = now;
    return delta;
}
