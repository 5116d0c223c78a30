/*
 * Virtual Dynamixel servos on a Protocol 1.0 bus (the simavr harness's USART0 side).
 *
 * Pure C, no simavr: the harness feeds it the bytes the firmware puts on the bus, with the
 * time each byte finished on the wire, and sends back the status packets it returns after
 * each servo's Return Delay Time. Tested on its own by sim/test/test_sim_servo.c.
 *
 * Servos: IDs 1..10 as in betty.yaml (AX-12 for 1..4, RX-64 for 5..10), each with the
 * control table of its manual (EEPROM 0..23, RAM 24..49). Handled instructions: PING,
 * READ_DATA, WRITE_DATA, REG_WRITE, ACTION, RESET, SYNC_WRITE. Broadcast (0xFE) packets get
 * no reply. Status Return Level 2 (the default) answers every packet sent to one ID.
 *
 * Motion: Present Position moves toward Goal Position at the Moving Speed (0 = the
 * model's no-load speed, and never faster than it), inside the CW/CCW angle limits.
 *
 * Load model (Present Load, the torque the servo must give, in the servo's own sense):
 *   tau = gravity_scale * direction * tau_gravity(joint angles)
 *       + stall * clamp((goal - present) / error_full_units, -1, 1)
 * where tau_gravity is the holding torque of the arm's pitch joints (shoulder frontal and
 * elbow, from link masses and lengths of betty.yaml; head and shoulder-lateral joints have
 * none), and the error term is the servo's proportional drive (0 when error_full_units is
 * 0). Present Load = min(1023, |tau| / stall * 1023), bit 10 set when tau is CW
 * (toward decreasing position).
 */
#ifndef SIM_SERVO_H
#define SIM_SERVO_H

#include <stdint.h>

#define SIM_SERVO_COUNT 10
#define SIM_TABLE_SIZE 50
#define SIM_PACKET_MAX 160
#define SIM_BROADCAST_ID 0xFE

/* Control table addresses (Robotis AX-12 / RX-64 manuals). */
enum {
	SIM_ADDR_MODEL = 0,
	SIM_ADDR_FIRMWARE = 2,
	SIM_ADDR_ID = 3,
	SIM_ADDR_BAUD = 4,
	SIM_ADDR_RETURN_DELAY = 5,
	SIM_ADDR_CW_LIMIT = 6,
	SIM_ADDR_CCW_LIMIT = 8,
	SIM_ADDR_TEMP_LIMIT = 11,
	SIM_ADDR_LOW_VOLT = 12,
	SIM_ADDR_HIGH_VOLT = 13,
	SIM_ADDR_MAX_TORQUE = 14,
	SIM_ADDR_STATUS_LEVEL = 16,
	SIM_ADDR_ALARM_LED = 17,
	SIM_ADDR_ALARM_SHUTDOWN = 18,
	SIM_ADDR_TORQUE_ENABLE = 24,
	SIM_ADDR_LED = 25,
	SIM_ADDR_CW_MARGIN = 26,
	SIM_ADDR_CCW_MARGIN = 27,
	SIM_ADDR_CW_SLOPE = 28,
	SIM_ADDR_CCW_SLOPE = 29,
	SIM_ADDR_GOAL_POSITION = 30,
	SIM_ADDR_MOVING_SPEED = 32,
	SIM_ADDR_TORQUE_LIMIT = 34,
	SIM_ADDR_PRESENT_POSITION = 36,
	SIM_ADDR_PRESENT_SPEED = 38,
	SIM_ADDR_PRESENT_LOAD = 40,
	SIM_ADDR_PRESENT_VOLTAGE = 42,
	SIM_ADDR_PRESENT_TEMP = 43,
	SIM_ADDR_REGISTERED = 44,
	SIM_ADDR_MOVING = 46,
	SIM_ADDR_LOCK = 47,
	SIM_ADDR_PUNCH = 48,
};

/* Instructions and status error bits (Protocol 1.0). */
enum {
	SIM_INST_PING = 0x01,
	SIM_INST_READ = 0x02,
	SIM_INST_WRITE = 0x03,
	SIM_INST_REG_WRITE = 0x04,
	SIM_INST_ACTION = 0x05,
	SIM_INST_RESET = 0x06,
	SIM_INST_SYNC_WRITE = 0x83,
};
enum {
	SIM_ERR_VOLTAGE = 1 << 0,
	SIM_ERR_ANGLE = 1 << 1,
	SIM_ERR_OVERHEAT = 1 << 2,
	SIM_ERR_RANGE = 1 << 3,
	SIM_ERR_CHECKSUM = 1 << 4,
	SIM_ERR_OVERLOAD = 1 << 5,
	SIM_ERR_INSTRUCTION = 1 << 6,
};

typedef enum { SIM_ROLE_NONE = 0, SIM_ROLE_FRONTAL, SIM_ROLE_ELBOW } sim_role_t;

/* Fixed facts of one servo, from betty.yaml (generated sim_servo_params.h). */
typedef struct {
	uint8_t id;
	const char *joint;
	uint8_t is_rx64;
	int8_t direction;          /* +1: position up = joint angle up */
	double zero_offset_rad;    /* joint angle at position 512 */
	double stall_nm;
	double max_speed_rad_s;
	sim_role_t role;           /* which gravity term applies */
	uint8_t partner_id;        /* the arm's other pitch joint */
} sim_servo_param_t;

typedef struct {
	sim_servo_param_t param;
	uint8_t table[SIM_TABLE_SIZE];
	uint8_t reg_table[SIM_TABLE_SIZE]; /* REG_WRITE staging */
	uint8_t reg_start, reg_len;
	double position;           /* present position [units], continuous */
	double velocity;           /* [units/s], signed */
	uint8_t forced_error;      /* error bits always reported (fault injection) */
	uint8_t silent;            /* never answers (timeout injection) */
	uint32_t packets_seen;     /* packets addressed to this servo (own ID or broadcast) */
	uint32_t replies_sent;
	uint32_t sync_writes;      /* SYNC_WRITEs that carried data for this servo */
	uint32_t bad_checksums;
} sim_servo_t;

/* Protocol 1.0 packet framer: FF FF ID LEN <LEN bytes>. */
typedef struct {
	uint8_t buf[SIM_PACKET_MAX];
	uint16_t len;
	uint16_t need;             /* total length once LEN is known, else 0 */
	uint8_t done;              /* buf holds a finished packet or junk */
} sim_framer_t;

typedef enum {
	SIM_FRAME_NONE = 0,        /* byte consumed, nothing complete */
	SIM_FRAME_PACKET,          /* buf[0..len) is one whole packet */
	SIM_FRAME_JUNK,            /* buf[0..len) were bytes outside any packet */
} sim_frame_event_t;

typedef struct {
	sim_servo_t servo[SIM_SERVO_COUNT];
	double gravity_scale;      /* 1 = the betty.yaml arm, 0 = no gravity */
	double error_full_units;   /* position error that asks for stall torque; 0 = off */
	double time_s;             /* time of the motion state */
	uint32_t packets;
	uint32_t bad_packets;      /* framing or checksum */
	uint32_t sync_writes;
} sim_bus_t;

/* A status packet to send back, and when (relative to the end of the instruction). */
typedef struct {
	uint8_t bytes[SIM_PACKET_MAX];
	uint16_t len;
	uint8_t id;
	uint32_t delay_us;         /* Return Delay Time of the answering servo */
} sim_reply_t;

/* Servos at their power-up control tables, positions at 512, time 0. */
void sim_bus_init(sim_bus_t *bus);

/* Servo `id` (1..10) or NULL. */
sim_servo_t *sim_bus_servo(sim_bus_t *bus, uint8_t id);

/* Move every servo to time t_s (monotonic; an earlier time is ignored). */
void sim_bus_advance(sim_bus_t *bus, double t_s);

/* Feed one byte; returns what completed (framer->buf holds it). */
sim_frame_event_t sim_framer_feed(sim_framer_t *framer, uint8_t byte);
/* Drop a partial packet (after a long bus gap); returns how many bytes buf held. */
uint16_t sim_framer_flush(sim_framer_t *framer);

/* Checksum of a Protocol 1.0 packet buf[0..len): ~(sum of buf[2..len-1)). */
uint8_t sim_dxl_checksum(const uint8_t *buf, uint16_t len);

/*
 * Handle one whole packet that finished on the wire at t_s. Returns 1 and fills *reply
 * when a servo answers, else 0.
 */
int sim_bus_handle_packet(sim_bus_t *bus, const uint8_t *pkt, uint16_t len, double t_s,
			  sim_reply_t *reply);

/* Registers 36..41 (position, speed, load) refreshed from the motion state at time_s. */
void sim_servo_refresh(sim_bus_t *bus, sim_servo_t *servo);

static inline uint16_t sim_table_word(const sim_servo_t *s, uint8_t addr)
{
	return (uint16_t)(s->table[addr] | (s->table[addr + 1] << 8));
}

#endif
