/* Host test of the virtual Dynamixel servos (sim_servo.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim_servo.h"

static int failures;

#define CHECK(cond)                                                                    \
	do {                                                                           \
		if (!(cond)) {                                                         \
			fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
			failures++;                                                    \
		}                                                                      \
	} while (0)

/* Build an instruction packet FF FF id len inst params ck; returns its length. */
static uint16_t packet(uint8_t *out, uint8_t id, uint8_t inst, const uint8_t *p, uint8_t n)
{
	out[0] = 0xFF;
	out[1] = 0xFF;
	out[2] = id;
	out[3] = (uint8_t)(n + 2);
	out[4] = inst;
	if (n)
		memcpy(&out[5], p, n);
	uint16_t len = (uint16_t)(n + 6);
	out[len - 1] = sim_dxl_checksum(out, len);
	return len;
}

/* Feed bytes through a framer; return how many whole packets came out (last one in *f). */
static int feed_all(sim_framer_t *f, const uint8_t *b, uint16_t n, int *junk)
{
	int packets = 0;
	for (uint16_t i = 0; i < n; i++) {
		sim_frame_event_t ev = sim_framer_feed(f, b[i]);
		packets += ev == SIM_FRAME_PACKET;
		if (junk)
			*junk += ev == SIM_FRAME_JUNK ? f->len : 0;
	}
	return packets;
}

static void test_checksum_and_framer(void)
{
	/* READ_DATA of servo 1, Present Position, 6 bytes (PROTOCOL.md): FF FF 01 04 02 24 06 CK */
	uint8_t pkt[16];
	uint8_t params[] = {0x24, 0x06};
	uint16_t len = packet(pkt, 1, SIM_INST_READ, params, 2);
	CHECK(len == 8);
	CHECK(pkt[7] == (uint8_t)~(0x01 + 0x04 + 0x02 + 0x24 + 0x06));

	sim_framer_t f = {0};
	uint8_t stream[32] = {0x12, 0xFF, 0x34};
	memcpy(&stream[3], pkt, len);
	int junk = 0;
	CHECK(feed_all(&f, stream, (uint16_t)(3 + len), &junk) == 1);
	CHECK(junk == 3); /* 12, then FF 34 */
	CHECK(f.len == len && memcmp(f.buf, pkt, len) == 0);

	/* a third header byte is skipped, a LEN of 1 is junk */
	uint8_t three[] = {0xFF, 0xFF, 0xFF, 0x01, 0x04, 0x02, 0x24, 0x06, pkt[7]};
	CHECK(feed_all(&f, three, sizeof(three), NULL) == 1);
	uint8_t badlen[] = {0xFF, 0xFF, 0x01, 0x01};
	junk = 0;
	CHECK(feed_all(&f, badlen, sizeof(badlen), &junk) == 0);
	CHECK(junk == 4);
	uint8_t partial[] = {0xFF, 0xFF, 0x01, 0x04, 0x02};
	feed_all(&f, partial, sizeof(partial), NULL);
	CHECK(sim_framer_flush(&f) == 5);
	CHECK(sim_framer_flush(&f) == 0);
}

static void test_sync_write_and_read(void)
{
	sim_bus_t bus;
	sim_bus_init(&bus);
	/* SYNC_WRITE goal position + speed to the 10 servos (PROTOCOL.md, 58 bytes) */
	uint8_t params[2 + 10 * 5];
	params[0] = SIM_ADDR_GOAL_POSITION;
	params[1] = 4;
	for (int i = 0; i < 10; i++) {
		uint16_t pos = (uint16_t)(300 + 40 * i), speed = (uint16_t)(100 + i);
		uint8_t *p = &params[2 + 5 * i];
		p[0] = (uint8_t)(i + 1);
		p[1] = pos & 0xFF;
		p[2] = (uint8_t)(pos >> 8);
		p[3] = speed & 0xFF;
		p[4] = (uint8_t)(speed >> 8);
	}
	uint8_t pkt[SIM_PACKET_MAX];
	uint16_t len = packet(pkt, SIM_BROADCAST_ID, SIM_INST_SYNC_WRITE, params, sizeof(params));
	CHECK(len == 58 && pkt[3] == 0x36);
	sim_reply_t rep;
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 0); /* broadcast: silent */
	for (int i = 0; i < 10; i++) {
		sim_servo_t *s = sim_bus_servo(&bus, (uint8_t)(i + 1));
		CHECK(sim_table_word(s, SIM_ADDR_GOAL_POSITION) == 300 + 40 * i);
		CHECK(sim_table_word(s, SIM_ADDR_MOVING_SPEED) == 100 + i);
		CHECK(s->table[SIM_ADDR_TORQUE_ENABLE] == 1);
	}
	CHECK(bus.sync_writes == 1);

	/* servo 1 moves 212 units toward 300 at speed 100 (100 x 0.111 rpm) */
	sim_servo_t *s1 = sim_bus_servo(&bus, 1);
	double units_s = 100 * 0.011623892818282236 / 0.0051132692929521375;
	sim_bus_advance(&bus, 0.5);
	CHECK(fabs(s1->position - (512 - units_s * 0.5)) < 1e-6);

	uint8_t rd[] = {SIM_ADDR_PRESENT_POSITION, 6};
	len = packet(pkt, 1, SIM_INST_READ, rd, 2);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.5, &rep) == 1);
	CHECK(rep.len == 12 && rep.bytes[2] == 1 && rep.bytes[3] == 8 && rep.bytes[4] == 0);
	CHECK(rep.bytes[11] == sim_dxl_checksum(rep.bytes, rep.len));
	CHECK(rep.delay_us == 500); /* Return Delay Time 250 x 2 us */
	unsigned pos = rep.bytes[5] | (rep.bytes[6] << 8);
	unsigned speed = rep.bytes[7] | (rep.bytes[8] << 8);
	CHECK(pos == (unsigned)lround(512 - units_s * 0.5));
	CHECK(speed == (100 | 0x400)); /* moving CW (down) at the commanded speed */
	unsigned load = rep.bytes[9] | (rep.bytes[10] << 8);
	CHECK((load & 0x400) != 0 && (load & 0x3FF) > 0); /* drives toward the goal, CW */

	sim_bus_advance(&bus, 10.0);
	CHECK(s1->position == 300.0);
	sim_servo_refresh(&bus, s1);
	CHECK(sim_table_word(s1, SIM_ADDR_PRESENT_SPEED) == 0);
	CHECK(s1->table[SIM_ADDR_MOVING] == 0);
	CHECK((sim_table_word(s1, SIM_ADDR_PRESENT_LOAD) & 0x3FF) == 0); /* head: no gravity */
}

static void test_gravity_load(void)
{
	sim_bus_t bus;
	sim_bus_init(&bus);
	bus.error_full_units = 0.0;
	/* right shoulder frontal (5) holds the arm: with the elbow at its offset the forearm
	 * is in line; the load must be larger with the arm horizontal than hanging. */
	sim_servo_t *f = sim_bus_servo(&bus, 5);
	f->table[SIM_ADDR_TORQUE_ENABLE] = 1;
	sim_bus_servo(&bus, 7)->table[SIM_ADDR_TORQUE_ENABLE] = 1;
	/* joint angle 0 (horizontal): position = 512 + 0.7 rad / unit */
	f->position = 512 + 0.7 / 0.0051132692929521375;
	sim_servo_refresh(&bus, f);
	unsigned horizontal = sim_table_word(f, SIM_ADDR_PRESENT_LOAD);
	f->position = 512 + (0.7 - 1.5707963267948966) / 0.0051132692929521375;
	sim_servo_refresh(&bus, f);
	unsigned hanging = sim_table_word(f, SIM_ADDR_PRESENT_LOAD);
	CHECK((horizontal & 0x3FF) > (hanging & 0x3FF) + 20);
	CHECK((horizontal & 0x400) == 0); /* lifting = toward increasing position (CCW) */
	bus.gravity_scale = 0.0;
	sim_servo_refresh(&bus, f);
	CHECK(sim_table_word(f, SIM_ADDR_PRESENT_LOAD) == 0);
}

static void test_errors(void)
{
	sim_bus_t bus;
	sim_bus_init(&bus);
	sim_reply_t rep;
	uint8_t pkt[32];
	uint8_t rd[] = {SIM_ADDR_PRESENT_POSITION, 2};
	uint16_t len = packet(pkt, 3, SIM_INST_READ, rd, 2);
	pkt[len - 1] ^= 0x55;
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(rep.bytes[4] == SIM_ERR_CHECKSUM && rep.len == 6);

	uint8_t far[] = {SIM_ADDR_PRESENT_POSITION, 20};
	len = packet(pkt, 3, SIM_INST_READ, far, 2);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(rep.bytes[4] == SIM_ERR_RANGE);

	len = packet(pkt, 3, 0x42, NULL, 0);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(rep.bytes[4] == SIM_ERR_INSTRUCTION);

	/* a goal outside the angle limits is refused with the angle-limit bit */
	uint8_t lim[] = {SIM_ADDR_CW_LIMIT, 100, 0, 0x00, 0x03};
	len = packet(pkt, 3, SIM_INST_WRITE, lim, sizeof(lim));
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1 && rep.bytes[4] == 0);
	uint8_t goal[] = {SIM_ADDR_GOAL_POSITION, 50, 0};
	len = packet(pkt, 3, SIM_INST_WRITE, goal, sizeof(goal));
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(rep.bytes[4] == SIM_ERR_ANGLE);
	CHECK(sim_table_word(sim_bus_servo(&bus, 3), SIM_ADDR_GOAL_POSITION) == 512);

	/* fault injection: forced error bits, a silent servo, an unknown ID */
	sim_bus_servo(&bus, 4)->forced_error = SIM_ERR_OVERHEAT;
	len = packet(pkt, 4, SIM_INST_PING, NULL, 0);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(rep.bytes[4] == SIM_ERR_OVERHEAT);
	sim_bus_servo(&bus, 4)->silent = 1;
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 0);
	len = packet(pkt, 42, SIM_INST_PING, NULL, 0);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 0);

	/* REG_WRITE then ACTION */
	uint8_t reg[] = {SIM_ADDR_GOAL_POSITION, 0x00, 0x02};
	len = packet(pkt, 2, SIM_INST_REG_WRITE, reg, sizeof(reg));
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 1);
	CHECK(sim_table_word(sim_bus_servo(&bus, 2), SIM_ADDR_GOAL_POSITION) == 512);
	len = packet(pkt, SIM_BROADCAST_ID, SIM_INST_ACTION, NULL, 0);
	CHECK(sim_bus_handle_packet(&bus, pkt, len, 0.0, &rep) == 0);
	CHECK(sim_table_word(sim_bus_servo(&bus, 2), SIM_ADDR_GOAL_POSITION) == 0x200);
}

int main(void)
{
	test_checksum_and_framer();
	test_sync_write_and_read();
	test_gravity_load();
	test_errors();
	if (failures) {
		fprintf(stderr, "test_sim_servo: %d failure(s)\n", failures);
		return EXIT_FAILURE;
	}
	printf("test_sim_servo: all passed\n");
	return EXIT_SUCCESS;
}
