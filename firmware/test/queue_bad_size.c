/* Must NOT compile: a queue size that is not a power of two (ctest queue_size_check). */
#include "queue.h"

QUEUE_RING_DEFINE(bad_ring, 24);
