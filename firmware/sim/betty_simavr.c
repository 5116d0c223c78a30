/*
 * betty_simavr: the CM-2+ board in simulation (simavr, ATmega128 at 16 MHz).
 *
 *   USART1 (PC link)     <-> a pty whose path is printed as "PTY /dev/pts/N"
 *   USART0 (Dynamixel)   <-> ten virtual servos (sim_servo.h)
 *   PE2/PE3 (bus dir)    recorded with every bus packet
 *
 * Usage and log formats: firmware/sim/README.md. stdout carries only the line protocol
 * (PTY, READY, STATE blocks, EXIT); simavr's own messages and warnings go to stderr.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <limits.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

#include "sim_servo.h"

#define MCU_NAME "atmega128"
#define F_CPU_HZ 16000000u
#define SERVICE_PERIOD_CYCLES (F_CPU_HZ / 1000u) /* pty, stdin and pacing every 1 ms */
#define BUS_GAP_CYCLES (F_CPU_HZ / 1000u)        /* a partial bus packet older than this is junk */
#define REALTIME_LEAD_S 0.0002                   /* realtime: sleep when this far ahead */
#define RETRY_CYCLES 8u                          /* wait for the firmware to empty UDRn */
#define RING_SIZE 65536u
#define OPCODE_RETI 0x9518u
#define ATMEGA128_VECTORS 35
#define VECTOR_BYTES 4u
/* data-space addresses (ATmega128 datasheet, register summary) */
#define ADDR_SPL 0x5D
#define ADDR_SPH 0x5E
#define ADDR_UCSR0B 0x2A
#define ADDR_UCSR1B 0x9A
#define BIT_RXEN 4
/* CM-2+ half duplex: PE2 = transmit driver on, PE3 = receiver on (bit 0 PE2, bit 1 PE3) */
#define PINS_TRANSMIT 0x01
#define PINS_RECEIVE 0x02
#define DEFAULT_ELF_FROM_EXE "../../firmware-avr/betty_firmware.elf"

typedef struct {
	uint8_t data[RING_SIZE];
	uint32_t head, tail; /* free-running; head - tail = bytes held */
} ring_t;

static uint32_t ring_count(const ring_t *r) { return r->head - r->tail; }
static int ring_put(ring_t *r, uint8_t b)
{
	if (ring_count(r) >= RING_SIZE)
		return 0;
	r->data[r->head++ % RING_SIZE] = b;
	return 1;
}
static uint8_t ring_get(ring_t *r) { return r->data[r->tail++ % RING_SIZE]; }
static uint8_t ring_peek(const ring_t *r, uint32_t i) { return r->data[(r->tail + i) % RING_SIZE]; }

typedef struct {
	uint8_t bytes[SIM_PACKET_MAX];
	uint16_t len;
	uint16_t sent;
	avr_cycle_count_t start;      /* first byte onto the wire */
	avr_cycle_count_t first_cycle;
	uint16_t lost;
	uint8_t pins;
} bus_reply_t;

#define REPLY_QUEUE 16

static struct {
	/* options */
	const char *elf_path;
	const char *bus_log_path, *pc_log_path, *switch_log_path;
	int switch_vector;            /* -1 = no switch trace */
	double time_limit_s;          /* 0 = none */
	int realtime;
	int quiet;
	int exit_on_stdin_eof;
	/* simulation */
	avr_t *avr;
	avr_uart_t *uart0, *uart1;
	sim_bus_t bus;
	/* PC link */
	int pty_master;
	char pty_name[PATH_MAX];
	int client;                   /* a program holds the pty open */
	ring_t pc_in, pc_out;
	int pc_wire_busy;
	avr_cycle_count_t pc_next_start;
	uint64_t pc_rx_bytes, pc_tx_bytes, pc_tx_dropped, pc_rx_lost;
	/* bus */
	sim_framer_t tx_framer;
	avr_cycle_count_t bus_tx_end;     /* the shift register is busy until then */
	avr_cycle_count_t bus_pkt_start;  /* UDR0 write cycle of the packet's first byte */
	uint8_t bus_pkt_pins;
	avr_cycle_count_t bus_last_tx;
	bus_reply_t replies[REPLY_QUEUE];
	uint32_t reply_head, reply_tail;
	int bus_wire_busy;
	uint64_t bus_rx_lost, bus_collisions, bus_junk_bytes;
	uint64_t bus_dir_errors;          /* packets sent or answered against PE2/PE3 */
	uint8_t pins_pe;                  /* bit 0 = PE2, bit 1 = PE3 */
	/* logs */
	FILE *bus_log, *pc_log, *switch_log;
	/* switch trace */
	uint32_t vector_addr;
	int in_switch;
	avr_cycle_count_t switch_entry;
	uint16_t switch_sp_in;
	uint64_t switches;
	/* control */
	volatile sig_atomic_t stop_signal, dump_signal;
	int stop;
	const char *stop_reason;
	int stdin_open;
	char stdin_line[256];
	size_t stdin_len;
	struct timespec wall_start;
	avr_cycle_count_t wall_start_cycle;
	uint64_t realtime_lag_events;
} H;

/* All of simavr's own messages go to stderr: stdout is the line protocol. */
static void logger_to_stderr(avr_t *avr, const int level, const char *fmt, va_list ap)
{
	(void)avr;
	if (level <= LOG_WARNING)
		vfprintf(stderr, fmt, ap);
}

static void die(const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	fputs("betty_simavr: ", stderr);
	vfprintf(stderr, fmt, ap);
	fputc('\n', stderr);
	va_end(ap);
	exit(2);
}

static double cycles_to_s(avr_cycle_count_t c) { return (double)c / F_CPU_HZ; }

static int rx_enabled(uint16_t ucsrb_addr)
{
	return (H.avr->data[ucsrb_addr] >> BIT_RXEN) & 1;
}

/* The UART model's receive FIFO holds no byte the firmware has not read. */
static int uart_input_empty(const avr_uart_t *u)
{
	return u->input.read == u->input.write;
}

/* ---------------------------------------------------------------- PC link (USART1) */

/* Put the next PC byte on the line once UDR1 is empty: it is readable cpb cycles later. */
static avr_cycle_count_t pc_wire_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)param;
	if (ring_count(&H.pc_in) == 0) {
		H.pc_wire_busy = 0;
		return 0;
	}
	if (!uart_input_empty(H.uart1))
		return when + RETRY_CYCLES;
	uint8_t b = ring_get(&H.pc_in);
	if (!rx_enabled(ADDR_UCSR1B))
		H.pc_rx_lost++;
	avr_raise_irq(H.uart1->io.irq + UART_IRQ_INPUT, b);
	H.pc_rx_bytes++;
	avr_cycle_count_t cpb = H.uart1->cycles_per_byte;
	if (H.pc_log)
		fprintf(H.pc_log, "%llu pc>fw %02X\n", (unsigned long long)(avr->cycle + cpb), b);
	return when + cpb;
}

static void pc_wire_kick(void)
{
	if (H.pc_wire_busy || ring_count(&H.pc_in) == 0)
		return;
	H.pc_wire_busy = 1;
	avr_cycle_timer_register(H.avr, 1, pc_wire_tick, NULL);
}

static void uart1_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	(void)param;
	H.pc_tx_bytes++;
	if (H.pc_log)
		fprintf(H.pc_log, "%llu fw>pc %02X\n", (unsigned long long)H.avr->cycle,
			value & 0xFF);
	if (!H.client || !ring_put(&H.pc_out, (uint8_t)value))
		H.pc_tx_dropped++;
}

/* Move bytes between the pty and the rings; notice a client opening or closing it. */
static void pty_service(void)
{
	struct pollfd p = {.fd = H.pty_master, .events = POLLIN | POLLOUT};
	if (poll(&p, 1, 0) < 0)
		return;
	int client = !(p.revents & POLLHUP);
	if (client != H.client) {
		H.client = client;
		if (!H.quiet)
			fprintf(stderr, "betty_simavr: pty %s %s\n", H.pty_name,
				client ? "opened" : "closed (waiting for a client)");
		if (!client)
			H.pc_out.tail = H.pc_out.head; /* nobody listens: the bytes are gone */
	}
	if (p.revents & POLLIN) { /* also after a hang-up: what the client wrote still counts */
		uint8_t buf[512];
		uint32_t room = RING_SIZE - ring_count(&H.pc_in);
		size_t want = room < sizeof(buf) ? room : sizeof(buf);
		ssize_t n = want ? read(H.pty_master, buf, want) : 0;
		for (ssize_t i = 0; i < n; i++)
			ring_put(&H.pc_in, buf[i]);
		/* n < 0 with EIO: the client went away between poll and read; seen next time */
		pc_wire_kick();
	}
	if (!client)
		return;
	while (ring_count(&H.pc_out)) {
		uint8_t buf[512];
		uint32_t n = ring_count(&H.pc_out);
		n = n < sizeof(buf) ? n : (uint32_t)sizeof(buf);
		for (uint32_t i = 0; i < n; i++)
			buf[i] = ring_peek(&H.pc_out, i);
		ssize_t w = write(H.pty_master, buf, n);
		if (w <= 0)
			break; /* EAGAIN (client slow) or EIO (client gone): retry next tick */
		H.pc_out.tail += (uint32_t)w;
	}
}

static void pty_open(void)
{
	int slave;
	struct termios tio;
	if (openpty(&H.pty_master, &slave, H.pty_name, NULL, NULL) < 0)
		die("openpty failed: %s", strerror(errno));
	if (tcgetattr(slave, &tio) == 0) {
		cfmakeraw(&tio);
		cfsetispeed(&tio, B57600);
		cfsetospeed(&tio, B57600);
		tcsetattr(slave, TCSANOW, &tio);
	}
	/* Closing our slave end leaves only the client's: read gives EIO (poll POLLHUP)
	 * whenever no program holds it, and the master stays valid for the next client. */
	close(slave);
	fcntl(H.pty_master, F_SETFL, fcntl(H.pty_master, F_GETFL) | O_NONBLOCK);
	fcntl(H.pty_master, F_SETFD, FD_CLOEXEC);
}

/* ---------------------------------------------------------------- Dynamixel bus (USART0) */

static void log_bus(avr_cycle_count_t start, avr_cycle_count_t end, const char *dir,
		    const uint8_t *b, uint16_t n, const char *note, uint8_t pins)
{
	if (!H.bus_log)
		return;
	fprintf(H.bus_log, "%llu %llu %s ", (unsigned long long)start, (unsigned long long)end,
		dir);
	for (uint16_t i = 0; i < n; i++)
		fprintf(H.bus_log, "%02X", b[i]);
	fprintf(H.bus_log, " pe=%d%d%s%s\n", pins & 1, (pins >> 1) & 1, note ? " " : "",
		note ? note : "");
}

static avr_cycle_count_t bus_wire_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)param;
	if (H.reply_head == H.reply_tail) {
		H.bus_wire_busy = 0;
		return 0;
	}
	bus_reply_t *r = &H.replies[H.reply_tail % REPLY_QUEUE];
	if (when < r->start)
		return r->start;
	if (!uart_input_empty(H.uart0))
		return when + RETRY_CYCLES;
	if (r->sent == 0) {
		r->first_cycle = avr->cycle;
		r->pins = H.pins_pe;
	}
	uint8_t b = r->bytes[r->sent++];
	if (rx_enabled(ADDR_UCSR0B))
		avr_raise_irq(H.uart0->io.irq + UART_IRQ_INPUT, b);
	else
		r->lost++;
	avr_cycle_count_t cpb = H.uart0->cycles_per_byte;
	if (r->sent < r->len)
		return when + cpb;
	char note[48] = "";
	int n = 0;
	if (r->lost) {
		n += snprintf(note + n, sizeof(note) - n, "lost=%u", r->lost);
		H.bus_rx_lost += r->lost;
	}
	if (r->pins != PINS_RECEIVE) { /* the CM-2+ would not hear this answer */
		snprintf(note + n, sizeof(note) - n, "%sdir_not_rx", n ? "," : "");
		H.bus_dir_errors++;
	}
	log_bus(r->first_cycle, avr->cycle + cpb, "bus>fw", r->bytes, r->len,
		note[0] ? note : NULL, r->pins);
	H.reply_tail++;
	if (H.reply_head == H.reply_tail) {
		H.bus_wire_busy = 0;
		return 0;
	}
	bus_reply_t *next = &H.replies[H.reply_tail % REPLY_QUEUE];
	avr_cycle_count_t t = when + cpb;
	return next->start > t ? next->start : t;
}

static void bus_reply_queue(const sim_reply_t *rep, avr_cycle_count_t after)
{
	if (H.reply_head - H.reply_tail >= REPLY_QUEUE)
		return;
	bus_reply_t *r = &H.replies[H.reply_head++ % REPLY_QUEUE];
	memcpy(r->bytes, rep->bytes, rep->len);
	r->len = rep->len;
	r->sent = 0;
	r->lost = 0;
	r->start = after + (avr_cycle_count_t)rep->delay_us * (F_CPU_HZ / 1000000u);
	if (!H.bus_wire_busy) {
		H.bus_wire_busy = 1;
		avr_cycle_timer_register(H.avr, r->start - H.avr->cycle, bus_wire_tick, NULL);
	}
}

static void bus_flush_partial(void)
{
	uint16_t n = sim_framer_flush(&H.tx_framer);
	if (n) {
		H.bus_junk_bytes += n;
		log_bus(H.bus_pkt_start, H.bus_last_tx, "fw>bus", H.tx_framer.buf, n,
			"partial", H.bus_pkt_pins);
	}
}

static void uart0_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	(void)param;
	avr_cycle_count_t now = H.avr->cycle;
	avr_cycle_count_t cpb = H.uart0->cycles_per_byte;
	avr_cycle_count_t end = (now > H.bus_tx_end ? now : H.bus_tx_end) + cpb;
	H.bus_tx_end = end;
	H.bus_last_tx = end;
	if (H.bus_wire_busy && H.reply_head != H.reply_tail &&
	    H.replies[H.reply_tail % REPLY_QUEUE].sent > 0)
		H.bus_collisions++; /* the firmware talks while a servo answers */
	if (H.tx_framer.len == 0 || H.tx_framer.done) {
		H.bus_pkt_start = now;
		H.bus_pkt_pins = H.pins_pe;
	}
	sim_frame_event_t ev = sim_framer_feed(&H.tx_framer, (uint8_t)value);
	if (ev == SIM_FRAME_JUNK) {
		H.bus_junk_bytes += H.tx_framer.len;
		log_bus(H.bus_pkt_start, end, "fw>bus", H.tx_framer.buf, H.tx_framer.len, "junk",
			H.bus_pkt_pins);
	} else if (ev == SIM_FRAME_PACKET) {
		sim_reply_t rep;
		const uint8_t *pkt = H.tx_framer.buf;
		uint16_t len = H.tx_framer.len;
		int bad = sim_dxl_checksum(pkt, len) != pkt[len - 1];
		int dir_bad = H.bus_pkt_pins != PINS_TRANSMIT; /* the driver was off */
		H.bus_dir_errors += (uint64_t)dir_bad;
		log_bus(H.bus_pkt_start, end, "fw>bus", pkt, len,
			bad ? (dir_bad ? "bad_checksum,dir_not_tx" : "bad_checksum")
			    : (dir_bad ? "dir_not_tx" : NULL),
			H.bus_pkt_pins);
		if (sim_bus_handle_packet(&H.bus, pkt, len, cycles_to_s(end), &rep))
			bus_reply_queue(&rep, end);
	}
}

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	int bit = (int)(intptr_t)param;
	H.pins_pe = (uint8_t)((H.pins_pe & ~(1u << bit)) | ((value & 1u) << bit));
}

/* ---------------------------------------------------------------- state, commands */

static void dump_state(void)
{
	sim_bus_advance(&H.bus, cycles_to_s(H.avr->cycle));
	printf("STATE cycle=%llu time_s=%.6f\n", (unsigned long long)H.avr->cycle,
	       cycles_to_s(H.avr->cycle));
	for (int i = 0; i < SIM_SERVO_COUNT; i++) {
		sim_servo_t *s = &H.bus.servo[i];
		sim_servo_refresh(&H.bus, s);
		printf("SERVO id=%u joint=%s model=%s goal=%u speed=%u position=%u "
		       "present_speed=%u load=%u torque=%u rdt=%u cw_limit=%u ccw_limit=%u "
		       "packets=%u replies=%u sync_writes=%u bad_checksums=%u silent=%u "
		       "forced_error=%u\n",
		       s->table[SIM_ADDR_ID], s->param.joint, s->param.is_rx64 ? "RX-64" : "AX-12",
		       sim_table_word(s, SIM_ADDR_GOAL_POSITION),
		       sim_table_word(s, SIM_ADDR_MOVING_SPEED),
		       sim_table_word(s, SIM_ADDR_PRESENT_POSITION),
		       sim_table_word(s, SIM_ADDR_PRESENT_SPEED),
		       sim_table_word(s, SIM_ADDR_PRESENT_LOAD), s->table[SIM_ADDR_TORQUE_ENABLE],
		       s->table[SIM_ADDR_RETURN_DELAY], sim_table_word(s, SIM_ADDR_CW_LIMIT),
		       sim_table_word(s, SIM_ADDR_CCW_LIMIT), s->packets_seen, s->replies_sent,
		       s->sync_writes, s->bad_checksums, s->silent, s->forced_error);
	}
	printf("BUS packets=%u bad=%u sync_writes=%u junk_bytes=%llu rx_lost=%llu "
	       "collisions=%llu dir_errors=%llu\n",
	       H.bus.packets, H.bus.bad_packets, H.bus.sync_writes,
	       (unsigned long long)H.bus_junk_bytes, (unsigned long long)H.bus_rx_lost,
	       (unsigned long long)H.bus_collisions, (unsigned long long)H.bus_dir_errors);
	printf("PC rx_bytes=%llu tx_bytes=%llu tx_dropped=%llu rx_lost=%llu client=%d "
	       "switches=%llu realtime_lag=%llu\n",
	       (unsigned long long)H.pc_rx_bytes, (unsigned long long)H.pc_tx_bytes,
	       (unsigned long long)H.pc_tx_dropped, (unsigned long long)H.pc_rx_lost, H.client,
	       (unsigned long long)H.switches, (unsigned long long)H.realtime_lag_events);
	printf("STATE end\n");
	fflush(stdout);
}

static void flush_logs(void)
{
	if (H.bus_log)
		fflush(H.bus_log);
	if (H.pc_log)
		fflush(H.pc_log);
	if (H.switch_log)
		fflush(H.switch_log);
}

static void command(char *line)
{
	unsigned id = 0, v = 0;
	while (*line == ' ')
		line++;
	if (!*line)
		return;
	if (!strcmp(line, "state")) {
		flush_logs();
		dump_state();
	} else if (!strcmp(line, "flush")) {
		flush_logs();
		printf("FLUSHED cycle=%llu\n", (unsigned long long)H.avr->cycle);
	} else if (!strcmp(line, "quit")) {
		H.stop = 1;
		H.stop_reason = "quit";
	} else if (!strcmp(line, "cycle")) {
		printf("CYCLE %llu\n", (unsigned long long)H.avr->cycle);
	} else if (sscanf(line, "silent %u %u", &id, &v) == 2 && sim_bus_servo(&H.bus, id)) {
		sim_bus_servo(&H.bus, (uint8_t)id)->silent = v != 0;
		printf("OK silent %u %u\n", id, v != 0);
	} else if (sscanf(line, "error %u %u", &id, &v) == 2 && sim_bus_servo(&H.bus, id)) {
		sim_bus_servo(&H.bus, (uint8_t)id)->forced_error = (uint8_t)(v & 0x7F);
		printf("OK error %u %u\n", id, v & 0x7F);
	} else {
		printf("ERROR unknown command '%s' (state, flush, cycle, quit, silent ID 0|1, "
		       "error ID BITS)\n", line);
	}
	fflush(stdout);
}

static void stdin_service(void)
{
	if (!H.stdin_open)
		return;
	struct pollfd p = {.fd = 0, .events = POLLIN};
	while (poll(&p, 1, 0) > 0 && (p.revents & (POLLIN | POLLHUP))) {
		char c;
		ssize_t n = read(0, &c, 1);
		if (n <= 0) {
			H.stdin_open = 0; /* EOF: take no more commands */
			if (H.exit_on_stdin_eof && !H.stop) {
				H.stop = 1; /* the controlling program is gone */
				H.stop_reason = "stdin-eof";
			}
			return;
		}
		if (c == '\n') {
			H.stdin_line[H.stdin_len] = 0;
			command(H.stdin_line);
			H.stdin_len = 0;
		} else if (H.stdin_len + 1 < sizeof(H.stdin_line)) {
			H.stdin_line[H.stdin_len++] = c;
		}
	}
}

static void realtime_pace(void)
{
	struct timespec now;
	clock_gettime(CLOCK_MONOTONIC, &now);
	double wall_s = (now.tv_sec - H.wall_start.tv_sec) +
			(now.tv_nsec - H.wall_start.tv_nsec) * 1e-9;
	double sim_s = cycles_to_s(H.avr->cycle - H.wall_start_cycle);
	double ahead_s = sim_s - wall_s;
	/* Sleep as soon as the simulation leads the wall clock by more than 0.2 ms: the pty is
	 * then serviced at an even ~1 ms of wall time, like a USB adapter's frames. (Letting it
	 * lead by 2 ms bunched the services: a PC write waited up to 2 ms for one.) */
	if (ahead_s > REALTIME_LEAD_S) {
		struct timespec d = {.tv_sec = 0, .tv_nsec = (long)(ahead_s * 1e9)};
		nanosleep(&d, NULL);
	} else if (ahead_s < -0.1) {
		/* the host cannot keep up: restart the reference instead of bursting */
		H.realtime_lag_events++;
		H.wall_start = now;
		H.wall_start_cycle = H.avr->cycle;
	}
}

static avr_cycle_count_t service_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)param;
	pty_service();
	stdin_service();
	if (H.dump_signal) {
		H.dump_signal = 0;
		flush_logs();
		dump_state();
	}
	if (H.stop_signal && !H.stop) {
		H.stop = 1;
		H.stop_reason = "signal";
	}
	if (H.tx_framer.len && !H.tx_framer.done && avr->cycle > H.bus_last_tx + BUS_GAP_CYCLES)
		bus_flush_partial();
	if (H.time_limit_s > 0 && cycles_to_s(avr->cycle) >= H.time_limit_s && !H.stop) {
		H.stop = 1;
		H.stop_reason = "time-limit";
	}
	if (H.realtime)
		realtime_pace();
	return when + SERVICE_PERIOD_CYCLES;
}

/* ---------------------------------------------------------------- setup and run */

static void on_signal(int sig)
{
	if (sig == SIGUSR1)
		H.dump_signal = 1;
	else
		H.stop_signal = 1;
}

static avr_uart_t *find_uart(char name)
{
	for (avr_io_t *io = H.avr->io_port; io; io = io->next)
		if (io->kind && !strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == name)
			return (avr_uart_t *)io;
	die("the %s model has no UART%c", MCU_NAME, name);
	return NULL;
}

static const char *default_elf(void)
{
	static char path[PATH_MAX + 64];
	char exe[PATH_MAX];
	ssize_t n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
	if (n <= 0)
		return "build/firmware-avr/betty_firmware.elf";
	exe[n] = 0;
	char *slash = strrchr(exe, '/');
	if (slash)
		*slash = 0;
	snprintf(path, sizeof(path), "%s/%s", exe, DEFAULT_ELF_FROM_EXE);
	return path;
}

static void usage(FILE *f)
{
	fprintf(f,
		"usage: betty_simavr [options] [FIRMWARE.elf]\n"
		"Runs the firmware on a simulated ATmega128 at 16 MHz (the CM-2+).\n"
		"  FIRMWARE.elf            default: build/firmware-avr/betty_firmware.elf\n"
		"  --bus-log FILE          every Dynamixel packet with its cycle times\n"
		"  --pc-log FILE           every PC-link byte with its cycle time\n"
		"  --switch-vector N       trace interrupt vector N (e.g. 12 = TIMER1_COMPA)\n"
		"  --switch-log FILE       ... one line per ISR entry -> next task (default stderr)\n"
		"  --time-limit SECONDS    stop after this much simulated time\n"
		"  --fast                  run as fast as the host can (default: real time)\n"
		"  --gravity-scale F       load model: gravity term factor (default 1)\n"
		"  --load-error-units U    load model: position error for stall torque (256; 0 off)\n"
		"  --return-delay UNITS    Return Delay Time of every servo at power-up (250)\n"
		"  --servo-silent ID       servo ID never answers (repeatable)\n"
		"  --servo-error ID:BITS   servo ID reports these error bits (repeatable)\n"
		"  --exit-on-stdin-eof     stop when stdin closes (the controlling program ended)\n"
		"  --quiet                 no status messages on stderr\n"
		"stdout: 'PTY <path>', 'READY ...', STATE blocks, 'EXIT ...'. stdin commands:\n"
		"  state | flush | cycle | quit | silent ID 0|1 | error ID BITS\n"
		"SIGUSR1 dumps the state; SIGINT/SIGTERM stop cleanly.\n");
}

static long parse_long(const char *s, const char *what, long lo, long hi)
{
	char *end;
	errno = 0;
	long v = strtol(s, &end, 0);
	if (errno || *end || v < lo || v > hi)
		die("%s: '%s' is not an integer in %ld..%ld", what, s, lo, hi);
	return v;
}

static double parse_double(const char *s, const char *what, double lo)
{
	char *end;
	double v = strtod(s, &end);
	if (*end || !(v >= lo))
		die("%s: '%s' is not a number >= %g", what, s, lo);
	return v;
}

static void parse_args(int argc, char **argv)
{
	enum { O_BUS = 1000, O_PC, O_SWV, O_SWL, O_TIME, O_FAST, O_GRAV, O_ERRU, O_RDT,
	       O_SILENT, O_SERR, O_QUIET, O_EOF, O_HELP };
	static const struct option opts[] = {
		{"bus-log", required_argument, 0, O_BUS},
		{"pc-log", required_argument, 0, O_PC},
		{"switch-vector", required_argument, 0, O_SWV},
		{"switch-log", required_argument, 0, O_SWL},
		{"time-limit", required_argument, 0, O_TIME},
		{"fast", no_argument, 0, O_FAST},
		{"gravity-scale", required_argument, 0, O_GRAV},
		{"load-error-units", required_argument, 0, O_ERRU},
		{"return-delay", required_argument, 0, O_RDT},
		{"servo-silent", required_argument, 0, O_SILENT},
		{"servo-error", required_argument, 0, O_SERR},
		{"quiet", no_argument, 0, O_QUIET},
		{"exit-on-stdin-eof", no_argument, 0, O_EOF},
		{"help", no_argument, 0, O_HELP},
		{0, 0, 0, 0},
	};
	H.switch_vector = -1;
	H.realtime = 1;
	int c;
	while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (c) {
		case O_BUS: H.bus_log_path = optarg; break;
		case O_PC: H.pc_log_path = optarg; break;
		case O_SWV:
			H.switch_vector = (int)parse_long(optarg, "--switch-vector", 1,
							  ATMEGA128_VECTORS - 1);
			break;
		case O_SWL: H.switch_log_path = optarg; break;
		case O_TIME: H.time_limit_s = parse_double(optarg, "--time-limit", 0.0); break;
		case O_FAST: H.realtime = 0; break;
		case O_GRAV: H.bus.gravity_scale = parse_double(optarg, "--gravity-scale", 0.0); break;
		case O_ERRU:
			H.bus.error_full_units = parse_double(optarg, "--load-error-units", 0.0);
			break;
		case O_RDT: {
			long v = parse_long(optarg, "--return-delay", 0, 254);
			for (int i = 0; i < SIM_SERVO_COUNT; i++)
				H.bus.servo[i].table[SIM_ADDR_RETURN_DELAY] = (uint8_t)v;
			break;
		}
		case O_SILENT: {
			long id = parse_long(optarg, "--servo-silent", 1, SIM_SERVO_COUNT);
			sim_bus_servo(&H.bus, (uint8_t)id)->silent = 1;
			break;
		}
		case O_SERR: {
			char *colon = strchr(optarg, ':');
			if (!colon)
				die("--servo-error: '%s' is not ID:BITS (e.g. 5:32)", optarg);
			*colon = 0;
			long id = parse_long(optarg, "--servo-error ID", 1, SIM_SERVO_COUNT);
			long bits = parse_long(colon + 1, "--servo-error BITS", 0, 0x7F);
			sim_bus_servo(&H.bus, (uint8_t)id)->forced_error = (uint8_t)bits;
			break;
		}
		case O_QUIET: H.quiet = 1; break;
		case O_EOF: H.exit_on_stdin_eof = 1; break;
		case O_HELP:
		case 'h': usage(stdout); exit(0);
		default: usage(stderr); exit(2);
		}
	}
	if (optind < argc - 1)
		die("one firmware file at most, got '%s' and '%s'", argv[optind], argv[optind + 1]);
	H.elf_path = optind < argc ? argv[optind] : default_elf();
}

static FILE *open_log(const char *path, const char *header)
{
	if (!path)
		return NULL;
	FILE *f = fopen(path, "w");
	if (!f)
		die("cannot write log '%s': %s", path, strerror(errno));
	fputs(header, f);
	return f;
}

static void load_firmware(void)
{
	static elf_firmware_t fw;
	memset(&fw, 0, sizeof(fw));
	if (access(H.elf_path, R_OK) != 0)
		die("firmware '%s' not found (%s); build it with 'make firmware-avr'", H.elf_path,
		    strerror(errno));
	if (elf_read_firmware(H.elf_path, &fw) != 0)
		die("'%s' is not a readable AVR ELF file", H.elf_path);
	if (fw.mmcu[0] && strcmp(fw.mmcu, MCU_NAME))
		fprintf(stderr, "betty_simavr: warning: %s names MCU '%s' (AVR_MCU section); "
			"running it as %s\n", H.elf_path, fw.mmcu, MCU_NAME);
	else if (fw.mmcu[0])
		fprintf(stderr, "betty_simavr: warning: %s carries an AVR_MCU section; simavr "
			"may load .data wrong, set MCU and clock here instead\n", H.elf_path);
	snprintf(fw.mmcu, sizeof(fw.mmcu), "%s", MCU_NAME);
	fw.frequency = F_CPU_HZ;
	H.avr = avr_make_mcu_by_name(fw.mmcu);
	if (!H.avr)
		die("this simavr has no %s model", MCU_NAME);
	avr_init(H.avr);
	avr_load_firmware(H.avr, &fw);
	H.avr->frequency = F_CPU_HZ;
	H.avr->log = LOG_WARNING;
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
	(void)avr;
	(void)how_long; /* pacing is done by realtime_pace(), in simulated time */
}

static void connect_peripherals(void)
{
	H.uart0 = find_uart('0');
	H.uart1 = find_uart('1');
	uint32_t flags = 0; /* no stdio echo, no polling usleep */
	avr_ioctl(H.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
	avr_ioctl(H.avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
	avr_irq_register_notify(H.uart1->io.irq + UART_IRQ_OUTPUT, uart1_output, NULL);
	avr_irq_register_notify(H.uart0->io.irq + UART_IRQ_OUTPUT, uart0_output, NULL);
	avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 2),
				pin_changed, (void *)(intptr_t)0);
	avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 3),
				pin_changed, (void *)(intptr_t)1);
	H.avr->sleep = no_sleep;
	avr_cycle_timer_register(H.avr, SERVICE_PERIOD_CYCLES, service_tick, NULL);
}

static uint16_t read_sp(void)
{
	return (uint16_t)(H.avr->data[ADDR_SPL] | (H.avr->data[ADDR_SPH] << 8));
}

/* One instruction, watching for the traced vector's entry and the RETI that leaves it. */
static int run_traced(void)
{
	avr_flashaddr_t pc = H.avr->pc;
	uint16_t op = (uint16_t)(H.avr->flash[pc] | (H.avr->flash[pc + 1] << 8));
	int state = avr_run(H.avr);
	if (!H.in_switch) {
		if (H.avr->pc == H.vector_addr && pc != H.vector_addr) {
			H.in_switch = 1;
			H.switch_entry = H.avr->cycle;
			H.switch_sp_in = read_sp();
		}
	} else if (op == OPCODE_RETI) {
		H.in_switch = 0;
		H.switches++;
		uint16_t sp_out = read_sp();
		int nested = H.avr->pc < ATMEGA128_VECTORS * VECTOR_BYTES;
		fprintf(H.switch_log ? H.switch_log : stderr,
			"SWITCH entry=%llu exit=%llu cycles=%llu sp_in=0x%04X sp_out=0x%04X "
			"pc_out=0x%05X switched=%d nested=%d\n",
			(unsigned long long)H.switch_entry, (unsigned long long)H.avr->cycle,
			(unsigned long long)(H.avr->cycle - H.switch_entry), H.switch_sp_in, sp_out,
			(unsigned)H.avr->pc, sp_out != (uint16_t)(H.switch_sp_in + H.avr->address_size), nested);
	}
	return state;
}

int main(int argc, char **argv)
{
	sim_bus_init(&H.bus);
	parse_args(argc, argv);
	avr_global_logger_set(logger_to_stderr);
	load_firmware();
	H.bus_log = open_log(H.bus_log_path,
		"# betty_simavr bus log: one Dynamixel packet per line\n"
		"# start_cycle end_cycle direction hex pe=<PE2><PE3> [note]\n"
		"# fw>bus: start = UDR0 write of the first byte, end = last byte off the wire\n"
		"# bus>fw: start = first byte onto the wire, end = last byte readable in UDR0\n"
		"# notes: junk (bytes outside a packet), partial, bad_checksum, lost=N\n");
	H.pc_log = open_log(H.pc_log_path,
		"# betty_simavr PC-link log: cycle direction byte\n"
		"# pc>fw: cycle the byte is readable in UDR1; fw>pc: cycle of the UDR1 write\n");
	H.switch_log = open_log(H.switch_log_path,
		"# betty_simavr switch log: entry = cycle the vector's first instruction "
		"starts, exit = cycle the instruction after its RETI starts\n");
	connect_peripherals();
	if (H.switch_vector > 0)
		H.vector_addr = (uint32_t)H.switch_vector * VECTOR_BYTES;

	struct sigaction sa;
	memset(&sa, 0, sizeof(sa));
	sa.sa_handler = on_signal;
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGUSR1, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);

	pty_open();
	H.stdin_open = 1;
	printf("PTY %s\n", H.pty_name);
	printf("READY elf=%s mcu=%s f_cpu=%u realtime=%d\n", H.elf_path, MCU_NAME, F_CPU_HZ,
	       H.realtime);
	fflush(stdout);
	clock_gettime(CLOCK_MONOTONIC, &H.wall_start);

	int state = cpu_Running;
	H.stop_reason = "?";
	while (!H.stop) {
		state = H.switch_vector > 0 ? run_traced() : avr_run(H.avr);
		if (state == cpu_Done || state == cpu_Crashed) {
			H.stop_reason = state == cpu_Done ? "cpu-done" : "cpu-crashed";
			break;
		}
	}
	pty_service();
	bus_flush_partial();
	flush_logs();
	dump_state();
	printf("EXIT reason=%s cycle=%llu pc=0x%05X\n", H.stop_reason,
	       (unsigned long long)H.avr->cycle, (unsigned)H.avr->pc);
	fflush(stdout);
	if (H.bus_log)
		fclose(H.bus_log);
	if (H.pc_log)
		fclose(H.pc_log);
	if (H.switch_log)
		fclose(H.switch_log);
	close(H.pty_master);
	avr_terminate(H.avr);
	return state == cpu_Crashed ? 1 : 0;
}
