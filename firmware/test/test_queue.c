/* Host tests of queue: empty, full, wrap-around, overflow, linear reset. */
#include "check.h"
#include "queue.h"

QUEUE_RING_DEFINE(ring8, 8);
QUEUE_RING_DEFINE(ring128, 128);
QUEUE_LIN_DEFINE(lin4, 4);

static void test_ring_empty(void)
{
    uint8_t b = 0xAA;

    CHECK_EQ(queue_ring_count(&ring8), 0);
    CHECK_EQ(queue_ring_free(&ring8), 8);
    CHECK_EQ(queue_ring_capacity(&ring8), 8);
    CHECK(!queue_ring_get(&ring8, &b));
    CHECK(!queue_ring_peek(&ring8, &b));
    CHECK_EQ(b, 0xAA);                     /* untouched on empty */
    CHECK_EQ(ring8.overflows, 0);
}

static void test_ring_full_and_overflow(void)
{
    uint8_t b;

    for (uint8_t i = 0; i < 8; i++) {
        CHECK(queue_ring_put(&ring8, (uint8_t)(10 + i)));
    }
    CHECK_EQ(queue_ring_count(&ring8), 8);
    CHECK_EQ(queue_ring_free(&ring8), 0);
    /* three puts on a full queue: refused, counted, nothing overwritten */
    CHECK(!queue_ring_put(&ring8, 99));
    CHECK(!queue_ring_put(&ring8, 98));
    CHECK(!queue_ring_put(&ring8, 97));
    CHECK_EQ(ring8.overflows, 3);
    CHECK_EQ(queue_ring_count(&ring8), 8);
    CHECK(queue_ring_peek(&ring8, &b));
    CHECK_EQ(b, 10);
    for (uint8_t i = 0; i < 8; i++) {
        CHECK(queue_ring_get(&ring8, &b));
        CHECK_EQ(b, 10 + i);
    }
    CHECK(!queue_ring_get(&ring8, &b));
    CHECK_EQ(queue_ring_count(&ring8), 0);
}

static void test_ring_wrap_around(void)
{
    /* run the free-running indices through many wraps of 256, at every fill level */
    uint8_t next_put = 0, next_get = 0, b;

    for (int round = 0; round < 1000; round++) {
        int n = 1 + round % 8;
        for (int i = 0; i < n; i++) {
            CHECK(queue_ring_put(&ring8, next_put++));
        }
        CHECK_EQ(queue_ring_count(&ring8), n);
        for (int i = 0; i < n; i++) {
            CHECK(queue_ring_get(&ring8, &b));
            CHECK_EQ(b, next_get);
            next_get++;
        }
    }
    CHECK_EQ(ring8.overflows, 3);          /* only the earlier overflow test's three */

    /* the largest queue: 128 full with 8-bit indices, across the 255 -> 0 wrap */
    for (int k = 0; k < 200; k++) {
        CHECK(queue_ring_put(&ring128, (uint8_t)k));
        CHECK(queue_ring_get(&ring128, &b));
    }
    for (int k = 0; k < 128; k++) {
        CHECK(queue_ring_put(&ring128, (uint8_t)(k ^ 0x55)));
    }
    CHECK_EQ(queue_ring_count(&ring128), 128);
    CHECK(!queue_ring_put(&ring128, 0));
    CHECK_EQ(ring128.overflows, 1);
    for (int k = 0; k < 128; k++) {
        CHECK(queue_ring_get(&ring128, &b));
        CHECK_EQ(b, (uint8_t)(k ^ 0x55));
    }
    CHECK_EQ(queue_ring_count(&ring128), 0);
}

static void test_ring_flush_and_delta(void)
{
    uint8_t seen = 0, b;

    queue_ring_put(&ring8, 1);
    queue_ring_put(&ring8, 2);
    queue_ring_flush(&ring8);
    CHECK_EQ(queue_ring_count(&ring8), 0);
    CHECK(!queue_ring_get(&ring8, &b));
    CHECK_EQ(queue_overflow_delta(&ring8.overflows, &seen), 3);
    CHECK_EQ(queue_overflow_delta(&ring8.overflows, &seen), 0);
    /* the counter wraps mod 256; the delta stays right */
    ring8.overflows = 254;
    seen = 254;
    for (int k = 0; k < 5; k++) {
        queue_ring_put(&ring8, 0);
    }
    for (int k = 0; k < 9; k++) {
        queue_ring_put(&ring8, 0);   /* 8 fit after the 5 -> 3 fit, 6 overflow... */
    }
    CHECK_EQ(queue_ring_count(&ring8), 8);
    CHECK_EQ(queue_overflow_delta(&ring8.overflows, &seen), 6);
    CHECK_EQ(ring8.overflows, 4);    /* 254 + 6 mod 256 */
    queue_ring_flush(&ring8);
}

static void test_linear(void)
{
    uint8_t b = 0x77;

    CHECK(queue_lin_drained(&lin4));
    CHECK(!queue_lin_get(&lin4, &b));
    CHECK_EQ(b, 0x77);
    CHECK_EQ(queue_lin_room(&lin4), 4);
    for (uint8_t i = 0; i < 4; i++) {
        CHECK(queue_lin_put(&lin4, (uint8_t)(i + 1)));
    }
    CHECK_EQ(queue_lin_count(&lin4), 4);
    CHECK(!queue_lin_put(&lin4, 9));         /* full: counted, not stored */
    CHECK_EQ(lin4.overflows, 1);
    CHECK(queue_lin_get(&lin4, &b));
    CHECK_EQ(b, 1);
    /* linear: a get does not make room at the rear */
    CHECK_EQ(queue_lin_room(&lin4), 0);
    CHECK(!queue_lin_put(&lin4, 9));
    CHECK_EQ(lin4.overflows, 2);
    for (uint8_t i = 2; i <= 4; i++) {
        CHECK(queue_lin_get(&lin4, &b));
        CHECK_EQ(b, i);
    }
    CHECK(queue_lin_drained(&lin4));
    CHECK(!queue_lin_get(&lin4, &b));
    queue_lin_reset(&lin4);
    CHECK_EQ(queue_lin_room(&lin4), 4);
    CHECK(queue_lin_put(&lin4, 42));
    CHECK(queue_lin_get(&lin4, &b));
    CHECK_EQ(b, 42);
}

static void test_init(void)
{
    static uint8_t storage[16];
    queue_ring_t r;
    queue_lin_t l;
    uint8_t b;

    queue_ring_init(&r, storage, 16);
    CHECK_EQ(queue_ring_capacity(&r), 16);
    CHECK(queue_ring_put(&r, 5));
    CHECK(queue_ring_get(&r, &b));
    CHECK_EQ(b, 5);
    queue_lin_init(&l, storage, 16);
    CHECK_EQ(queue_lin_room(&l), 16);
}

int main(void)
{
    test_ring_empty();
    test_ring_full_and_overflow();
    test_ring_wrap_around();
    test_ring_flush_and_delta();
    test_linear();
    test_init();
    return check_report("test_queue");
}
