/* Virtual Dynamixel servos: control tables, Protocol 1.0, motion and load (sim_servo.h). */
#include "sim_servo.h"

#include <math.h>
#include <string.h>

#include "sim_servo_params.h"

#define POSITION_MAX 1023
#define SPEED_MAX 1023
#define LOAD_MAX 1023
#define DIRECTION_CW_BIT 0x400
#define STATUS_OVERHEAD 6 /* FF FF ID LEN ERR .. CK */
#define CENTER_POSITION 512

static const sim_servo_param_t servo_params[SIM_SERVO_PARAM_COUNT] = {SIM_SERVO_PARAM_ROWS};

/* Put a little-endian word into the table. */
static void put_word(uint8_t *table, uint8_t addr, uint16_t v)
{
	table[addr] = (uint8_t)(v & 0xFF);
	table[addr + 1] = (uint8_t)(v >> 8);
}

/* The power-up control table of a servo (AX-12 / RX-64 manual defaults). */
static void table_defaults(sim_servo_t *s)
{
	uint8_t *t = s->table;
	memset(t, 0, SIM_TABLE_SIZE);
	put_word(t, SIM_ADDR_MODEL, s->param.is_rx64 ? 64 : 12);
	t[SIM_ADDR_FIRMWARE] = s->param.is_rx64 ? 0x23 : 0x18;
	t[SIM_ADDR_ID] = s->param.id;
	t[SIM_ADDR_BAUD] = 1; /* 1 Mbps */
	t[SIM_ADDR_RETURN_DELAY] = 250;
	put_word(t, SIM_ADDR_CW_LIMIT, 0);
	put_word(t, SIM_ADDR_CCW_LIMIT, POSITION_MAX);
	t[SIM_ADDR_TEMP_LIMIT] = s->param.is_rx64 ? 80 : 70;
	t[SIM_ADDR_LOW_VOLT] = 60;
	t[SIM_ADDR_HIGH_VOLT] = s->param.is_rx64 ? 240 : 140;
	put_word(t, SIM_ADDR_MAX_TORQUE, LOAD_MAX);
	t[SIM_ADDR_STATUS_LEVEL] = 2;
	t[SIM_ADDR_ALARM_LED] = 0x24;
	t[SIM_ADDR_ALARM_SHUTDOWN] = 0x24;
	t[SIM_ADDR_CW_MARGIN] = 1;
	t[SIM_ADDR_CCW_MARGIN] = 1;
	t[SIM_ADDR_CW_SLOPE] = 32;
	t[SIM_ADDR_CCW_SLOPE] = 32;
	put_word(t, SIM_ADDR_GOAL_POSITION, CENTER_POSITION);
	put_word(t, SIM_ADDR_TORQUE_LIMIT, LOAD_MAX);
	put_word(t, SIM_ADDR_PRESENT_POSITION, CENTER_POSITION);
	t[SIM_ADDR_PRESENT_VOLTAGE] = s->param.is_rx64 ? 150 : 120;
	t[SIM_ADDR_PRESENT_TEMP] = 32;
	put_word(t, SIM_ADDR_PUNCH, 32);
}

void sim_bus_init(sim_bus_t *bus)
{
	memset(bus, 0, sizeof(*bus));
	bus->gravity_scale = 1.0;
	bus->error_full_units = 256.0;
	for (int i = 0; i < SIM_SERVO_COUNT && i < SIM_SERVO_PARAM_COUNT; i++) {
		sim_servo_t *s = &bus->servo[i];
		s->param = servo_params[i];
		s->position = CENTER_POSITION;
		table_defaults(s);
	}
}

sim_servo_t *sim_bus_servo(sim_bus_t *bus, uint8_t id)
{
	for (int i = 0; i < SIM_SERVO_COUNT; i++)
		if (bus->servo[i].table[SIM_ADDR_ID] == id)
			return &bus->servo[i];
	return NULL;
}

/* Speed the servo moves at [units/s]: Moving Speed, 0 = the no-load speed. */
static double move_speed_units_s(const sim_servo_t *s)
{
	double max_units_s = s->param.max_speed_rad_s / SIM_POSITION_UNIT_RAD;
	uint16_t ms = sim_table_word(s, SIM_ADDR_MOVING_SPEED) & SPEED_MAX;
	if (ms == 0)
		return max_units_s;
	double v = ms * SIM_SPEED_UNIT_RAD_S / SIM_POSITION_UNIT_RAD;
	return v < max_units_s ? v : max_units_s;
}

void sim_bus_advance(sim_bus_t *bus, double t_s)
{
	double dt = t_s - bus->time_s;
	if (dt <= 0.0)
		return;
	bus->time_s = t_s;
	for (int i = 0; i < SIM_SERVO_COUNT; i++) {
		sim_servo_t *s = &bus->servo[i];
		s->velocity = 0.0;
		if (!s->table[SIM_ADDR_TORQUE_ENABLE])
			continue;
		double goal = sim_table_word(s, SIM_ADDR_GOAL_POSITION);
		double err = goal - s->position;
		if (err == 0.0)
			continue;
		double v = move_speed_units_s(s);
		double step = v * dt;
		if (fabs(err) <= step) {
			s->position = goal; /* arrived: at rest from now on */
		} else {
			s->position += err > 0 ? step : -step;
			s->velocity = err > 0 ? v : -v;
		}
	}
}

/* Joint angle [rad] of a servo at its present position. */
static double joint_angle_rad(const sim_servo_t *s)
{
	return s->param.zero_offset_rad +
	       s->param.direction * (s->position - CENTER_POSITION) * SIM_POSITION_UNIT_RAD;
}

/* Holding torque against gravity [N*m] in the joint's sense (sim_servo.h, load model). */
static double gravity_joint_nm(sim_bus_t *bus, const sim_servo_t *s)
{
	if (s->param.role == SIM_ROLE_NONE)
		return 0.0;
	sim_servo_t *other = sim_bus_servo(bus, s->param.partner_id);
	if (!other)
		return 0.0;
	double q = joint_angle_rad(s);
	double q_other = joint_angle_rad(other);
	if (s->param.role == SIM_ROLE_FRONTAL)
		return SIM_K_FRONTAL_UPPER_NM * cos(q) + SIM_K_FOREARM_NM * cos(q - q_other);
	return -SIM_K_FOREARM_NM * cos(q_other - q);
}

/* Signed torque the servo gives [N*m], toward increasing position. */
static double servo_torque_nm(sim_bus_t *bus, const sim_servo_t *s)
{
	if (!s->table[SIM_ADDR_TORQUE_ENABLE])
		return 0.0;
	double tau = bus->gravity_scale * s->param.direction * gravity_joint_nm(bus, s);
	if (bus->error_full_units > 0.0) {
		double e = (sim_table_word(s, SIM_ADDR_GOAL_POSITION) - s->position) /
			   bus->error_full_units;
		e = e > 1.0 ? 1.0 : (e < -1.0 ? -1.0 : e);
		tau += s->param.stall_nm * e;
	}
	return tau;
}

void sim_servo_refresh(sim_bus_t *bus, sim_servo_t *s)
{
	long pos = lround(s->position);
	pos = pos < 0 ? 0 : (pos > POSITION_MAX ? POSITION_MAX : pos);
	put_word(s->table, SIM_ADDR_PRESENT_POSITION, (uint16_t)pos);

	long speed = lround(fabs(s->velocity) * SIM_POSITION_UNIT_RAD / SIM_SPEED_UNIT_RAD_S);
	speed = speed > SPEED_MAX ? SPEED_MAX : speed;
	put_word(s->table, SIM_ADDR_PRESENT_SPEED,
		 (uint16_t)(speed | (s->velocity < 0 ? DIRECTION_CW_BIT : 0)));

	double tau = servo_torque_nm(bus, s);
	long load = lround(fabs(tau) / s->param.stall_nm * LOAD_MAX);
	load = load > LOAD_MAX ? LOAD_MAX : load;
	put_word(s->table, SIM_ADDR_PRESENT_LOAD,
		 (uint16_t)(load | (tau < 0 ? DIRECTION_CW_BIT : 0)));

	s->table[SIM_ADDR_MOVING] = pos != sim_table_word(s, SIM_ADDR_GOAL_POSITION);
}

uint8_t sim_dxl_checksum(const uint8_t *buf, uint16_t len)
{
	unsigned sum = 0;
	for (uint16_t i = 2; i + 1 < len; i++)
		sum += buf[i];
	return (uint8_t)(~sum & 0xFF);
}

sim_frame_event_t sim_framer_feed(sim_framer_t *f, uint8_t byte)
{
	if (f->done) {
		f->len = 0;
		f->need = 0;
		f->done = 0;
	}
	if (f->len < 2 && byte != 0xFF) {
		f->buf[f->len++] = byte; /* junk: the header bytes so far and this one */
		f->done = 1;
		return SIM_FRAME_JUNK;
	}
	if (f->len == 2 && byte == 0xFF) /* one more header byte: still waiting for the ID */
		return SIM_FRAME_NONE;
	f->buf[f->len++] = byte;
	if (f->len == 4) {
		if (byte < 2 || byte + 4 > SIM_PACKET_MAX) {
			f->done = 1;
			return SIM_FRAME_JUNK;
		}
		f->need = (uint16_t)(byte + 4);
	} else if (f->len > 4 && f->len == f->need) {
		f->done = 1;
		return SIM_FRAME_PACKET;
	}
	return SIM_FRAME_NONE;
}

uint16_t sim_framer_flush(sim_framer_t *f)
{
	uint16_t n = f->done ? 0 : f->len;
	f->len = 0;
	f->need = 0;
	f->done = 0;
	return n;
}

/* Build the status packet of servo s with error bits and params. */
static void make_status(sim_servo_t *s, uint8_t err, const uint8_t *params, uint8_t n,
			sim_reply_t *r)
{
	r->id = s->table[SIM_ADDR_ID];
	r->bytes[0] = 0xFF;
	r->bytes[1] = 0xFF;
	r->bytes[2] = r->id;
	r->bytes[3] = (uint8_t)(n + 2);
	r->bytes[4] = (uint8_t)(err | s->forced_error);
	if (n)
		memcpy(&r->bytes[5], params, n);
	r->len = (uint16_t)(n + STATUS_OVERHEAD);
	r->bytes[r->len - 1] = sim_dxl_checksum(r->bytes, r->len);
	r->delay_us = 2u * s->table[SIM_ADDR_RETURN_DELAY];
}

/* Addresses a WRITE may change (EEPROM from 3, RAM from 24, minus read-only). */
static int writable(uint8_t addr)
{
	if (addr < SIM_ADDR_ID)
		return 0;
	if (addr == 10) /* reserved */
		return 0;
	if (addr >= SIM_ADDR_PRESENT_POSITION && addr <= SIM_ADDR_MOVING)
		return 0;
	return addr < SIM_TABLE_SIZE;
}

/* Write data into servo s's table as the firmware of a servo would; returns error bits. */
static uint8_t write_table(sim_servo_t *s, uint8_t addr, const uint8_t *data, uint8_t n)
{
	if ((unsigned)addr + n > SIM_TABLE_SIZE)
		return SIM_ERR_RANGE;
	uint8_t next[SIM_TABLE_SIZE];
	memcpy(next, s->table, SIM_TABLE_SIZE);
	for (uint8_t i = 0; i < n; i++)
		if (writable((uint8_t)(addr + i)))
			next[addr + i] = data[i];
	uint16_t goal = (uint16_t)(next[SIM_ADDR_GOAL_POSITION] |
				   (next[SIM_ADDR_GOAL_POSITION + 1] << 8));
	uint16_t cw = (uint16_t)(next[SIM_ADDR_CW_LIMIT] | (next[SIM_ADDR_CW_LIMIT + 1] << 8));
	uint16_t ccw = (uint16_t)(next[SIM_ADDR_CCW_LIMIT] | (next[SIM_ADDR_CCW_LIMIT + 1] << 8));
	int touches_goal = addr <= SIM_ADDR_GOAL_POSITION + 1 &&
			   addr + n > SIM_ADDR_GOAL_POSITION;
	if (goal > POSITION_MAX || cw > POSITION_MAX || ccw > POSITION_MAX)
		return SIM_ERR_RANGE;
	if (touches_goal && (goal < cw || goal > ccw))
		return SIM_ERR_ANGLE; /* the servo refuses a goal outside its angle limits */
	if (next[SIM_ADDR_ID] >= SIM_BROADCAST_ID)
		return SIM_ERR_RANGE;
	memcpy(s->table, next, SIM_TABLE_SIZE);
	if (touches_goal)
		s->table[SIM_ADDR_TORQUE_ENABLE] = 1; /* a goal write turns the torque on */
	return 0;
}

/* SYNC_WRITE: addr, len L, then (ID, L data bytes) per servo. Never answered. */
static void handle_sync_write(sim_bus_t *bus, const uint8_t *p, uint16_t n)
{
	if (n < 2)
		return;
	uint8_t addr = p[0];
	uint8_t l = p[1];
	if (l == 0 || (n - 2) % (l + 1) != 0)
		return;
	for (uint16_t k = 2; k + l < n + 1; k = (uint16_t)(k + l + 1)) {
		sim_servo_t *s = sim_bus_servo(bus, p[k]);
		if (!s)
			continue;
		s->packets_seen++;
		s->sync_writes++;
		write_table(s, addr, &p[k + 1], l);
	}
	bus->sync_writes++;
}

/* Carry out servo t's REG_WRITE, if any, and clear it; returns error bits (none pending:
 * SIM_ERR_INSTRUCTION). */
static uint8_t run_registered(sim_servo_t *t)
{
	if (!t->table[SIM_ADDR_REGISTERED])
		return SIM_ERR_INSTRUCTION;
	uint8_t err = write_table(t, t->reg_start, &t->reg_table[t->reg_start], t->reg_len);
	t->table[SIM_ADDR_REGISTERED] = 0;
	return err;
}

/* A broadcast instruction (params p, n bytes) on every servo. Never answered. */
static void handle_broadcast(sim_bus_t *bus, uint8_t inst, const uint8_t *p, uint16_t n)
{
	if (inst == SIM_INST_SYNC_WRITE) {
		handle_sync_write(bus, p, n);
	} else if (inst == SIM_INST_WRITE && n >= 1) {
		for (int i = 0; i < SIM_SERVO_COUNT; i++) {
			bus->servo[i].packets_seen++;
			write_table(&bus->servo[i], p[0], p + 1, (uint8_t)(n - 1));
		}
	} else if (inst == SIM_INST_ACTION) {
		for (int i = 0; i < SIM_SERVO_COUNT; i++) {
			bus->servo[i].packets_seen++;
			run_registered(&bus->servo[i]); /* a servo with nothing registered ignores it */
		}
	}
}

/* READ (params: addr, length) into data / *nd; returns error bits. */
static uint8_t handle_read(sim_bus_t *bus, sim_servo_t *s, const uint8_t *p, uint16_t n,
			   uint8_t *data, uint8_t *nd)
{
	if (n != 2 || (unsigned)p[0] + p[1] > SIM_TABLE_SIZE)
		return n != 2 ? SIM_ERR_INSTRUCTION : SIM_ERR_RANGE;
	sim_servo_refresh(bus, s);
	memcpy(data, &s->table[p[0]], p[1]);
	*nd = p[1];
	return 0;
}

/* REG_WRITE (params: addr, data): keep the write for a later ACTION; returns error bits. */
static uint8_t handle_reg_write(sim_servo_t *s, const uint8_t *p, uint16_t n)
{
	if (n < 1 || (unsigned)p[0] + n - 1 > SIM_TABLE_SIZE)
		return SIM_ERR_RANGE;
	memcpy(&s->reg_table[p[0]], p + 1, n - 1);
	s->reg_start = p[0];
	s->reg_len = (uint8_t)(n - 1);
	s->table[SIM_ADDR_REGISTERED] = 1;
	return 0;
}

/* RESET: factory defaults, but the ID stays so the bus can still address the servo. */
static void handle_reset(sim_servo_t *s)
{
	uint8_t keep_id = s->table[SIM_ADDR_ID];
	table_defaults(s);
	s->table[SIM_ADDR_ID] = keep_id;
	s->position = CENTER_POSITION;
}

/* Execute instruction inst on servo s; fills the status params data / *nd, returns error bits. */
static uint8_t execute(sim_bus_t *bus, sim_servo_t *s, uint8_t inst, const uint8_t *p,
		       uint16_t n, uint8_t *data, uint8_t *nd)
{
	switch (inst) {
	case SIM_INST_PING:
		return 0;
	case SIM_INST_READ:
		return handle_read(bus, s, p, n, data, nd);
	case SIM_INST_WRITE:
		return n >= 1 ? write_table(s, p[0], p + 1, (uint8_t)(n - 1)) : SIM_ERR_INSTRUCTION;
	case SIM_INST_REG_WRITE:
		return handle_reg_write(s, p, n);
	case SIM_INST_ACTION:
		return run_registered(s);
	case SIM_INST_RESET:
		handle_reset(s);
		return 0;
	default:
		return SIM_ERR_INSTRUCTION;
	}
}

/* Whether servo s answers inst with a status packet (silent flag, Status Return Level). */
static int answers(const sim_servo_t *s, uint8_t inst)
{
	if (s->silent)
		return 0;
	if (s->table[SIM_ADDR_STATUS_LEVEL] == 0 && inst != SIM_INST_PING)
		return 0;
	if (s->table[SIM_ADDR_STATUS_LEVEL] == 1 && inst != SIM_INST_PING &&
	    inst != SIM_INST_READ)
		return 0;
	return 1;
}

/* Send servo s's status with error bits err and nd params; returns 1 (a reply is ready). */
static int send_status(sim_servo_t *s, uint8_t err, const uint8_t *data, uint8_t nd,
		       sim_reply_t *reply)
{
	make_status(s, err, data, nd, reply);
	s->replies_sent++;
	return 1;
}

int sim_bus_handle_packet(sim_bus_t *bus, const uint8_t *pkt, uint16_t len, double t_s,
			  sim_reply_t *reply)
{
	sim_bus_advance(bus, t_s);
	bus->packets++;
	uint8_t id = pkt[2];
	uint8_t inst = pkt[4];
	const uint8_t *p = &pkt[5];
	uint16_t n = (uint16_t)(len - STATUS_OVERHEAD);
	int broadcast = id == SIM_BROADCAST_ID;
	sim_servo_t *s = broadcast ? NULL : sim_bus_servo(bus, id);
	if (!broadcast && !s)
		return 0;
	if (sim_dxl_checksum(pkt, len) != pkt[len - 1]) {
		bus->bad_packets++;
		if (!s)
			return 0;
		s->bad_checksums++;
		s->packets_seen++;
		return s->silent ? 0 : send_status(s, SIM_ERR_CHECKSUM, NULL, 0, reply);
	}
	if (broadcast) {
		handle_broadcast(bus, inst, p, n);
		return 0;
	}
	s->packets_seen++;
	uint8_t data[SIM_TABLE_SIZE];
	uint8_t nd = 0;
	uint8_t err = execute(bus, s, inst, p, n, data, &nd);
	return answers(s, inst) ? send_status(s, err, data, nd, reply) : 0;
}
