/* Host tests of pid: config checks, bounds, anti-windup, settling on a plant model. */
#include <string.h>

#include "check.h"
#include "pid.h"

/*
 * Plant model of the torque round (see firmware/README.md "Latency model"): the round is
 * bus time plus `waits` scheduler waits, each about one tick period long (the idle task
 * keeps the CPU until the next tick), plus a small deterministic disturbance.
 *   latency_us = bus_us + waits * 1e6 / tick_hz + noise
 */
typedef struct {
    int32_t bus_us;
    int32_t waits;
    uint32_t noise_state;
    int32_t noise_us;
} plant_t;

/* Next value of a 32-bit LCG; deterministic across runs. */
static uint32_t lcg_next(uint32_t *state)
{
    *state = *state * 1664525UL + 1013904223UL;
    return *state;
}

/* One round of the plant at tick rate hz -> its latency [us]. */
static uint32_t plant_latency(plant_t *p, int32_t hz)
{
    int32_t noise = 0;
    if (p->noise_us > 0) {
        noise = (int32_t)(lcg_next(&p->noise_state) >> 16) % (2 * p->noise_us + 1)
                - p->noise_us;
    }
    int32_t lat = p->bus_us + (int32_t)(p->waits * 1000000L / hz) + noise;
    return (uint32_t)(lat > 0 ? lat : 0);
}

static void test_config_checks(void)
{
    pid_config_t c;
    pid_state_t s;

    pid_default_config(&c);
    CHECK_EQ(pid_check_config(&c), PID_OK);
    CHECK_EQ(pid_init(&s, &c, 10), PID_OK);
    CHECK_EQ(s.output_hz, 10);

    c.setpoint_us = 0;
    CHECK_EQ(pid_check_config(&c), PID_ERR_SETPOINT);
    pid_default_config(&c);
    c.ki_q12 = -1;
    CHECK_EQ(pid_check_config(&c), PID_ERR_GAIN);
    pid_default_config(&c);
    c.kp_q12 = 2048;
    CHECK_EQ(pid_check_config(&c), PID_ERR_GAIN);
    pid_default_config(&c);
    c.min_hz = 100;
    c.max_hz = 50;
    CHECK_EQ(pid_check_config(&c), PID_ERR_BOUNDS);
    pid_default_config(&c);
    c.max_hz = 16384;
    CHECK_EQ(pid_check_config(&c), PID_ERR_BOUNDS);
    pid_default_config(&c);
    c.error_clamp_us = 0;
    CHECK_EQ(pid_check_config(&c), PID_ERR_CLAMP);
    CHECK_EQ(pid_init(NULL, &c, 10), PID_ERR_NULL);
    CHECK_EQ(pid_init(&s, NULL, 10), PID_ERR_NULL);

    /* a bad config leaves the state untouched */
    memset(&s, 0x5A, sizeof s);
    c.error_clamp_us = 0;
    CHECK_EQ(pid_init(&s, &c, 10), PID_ERR_CLAMP);
    CHECK_EQ(s.output_hz, 0x5A5A5A5A);

    CHECK_EQ(pid_config_size(), 8 * 4);
    CHECK_EQ(pid_state_size(), 8 * 4 + 7 * 4);
}

static void test_start_rate_clamped(void)
{
    pid_config_t c;
    pid_state_t s;

    pid_default_config(&c);
    pid_init(&s, &c, 1);
    CHECK_EQ(s.output_hz, c.min_hz);
    pid_init(&s, &c, 100000);
    CHECK_EQ(s.output_hz, c.max_hz);
}

/* Run the closed loop; return the first round from which |pv - sp| stays within tol_us. */
static int run_loop(pid_state_t *s, plant_t *p, int rounds, int32_t tol_us, int verbose)
{
    int settled_at = -1;
    uint32_t prev = 0;
    int32_t hz = s->output_hz;

    for (int k = 0; k < rounds; k++) {
        uint32_t lat = plant_latency(p, hz);
        uint32_t jit = k == 0 ? 0 : (lat > prev ? lat - prev : prev - lat);
        prev = lat;
        hz = pid_update(s, lat, jit);
        CHECK(hz >= s->cfg.min_hz && hz <= s->cfg.max_hz);
        int32_t err = (int32_t)lat - s->cfg.setpoint_us;
        if (err < 0) {
            err = -err;
        }
        if (err <= tol_us) {
            if (settled_at < 0) {
                settled_at = k;
            }
        } else {
            settled_at = -1;
        }
        if (verbose && (k < 12 || k % 10 == 0)) {
            printf("  round %3d  latency %7lu us  tick %4ld Hz\n", k, (unsigned long)lat,
                   (long)hz);
        }
    }
    return settled_at;
}

static void test_settles_on_plant(void)
{
    pid_config_t c;
    pid_state_t s;
    plant_t p = {7000, 10, 12345u, 0};

    pid_default_config(&c);
    CHECK_EQ(pid_init(&s, &c, 10), PID_OK);
    printf("settling from 10 Hz, set point %ld us:\n", (long)c.setpoint_us);
    int settled = run_loop(&s, &p, 200, c.setpoint_us / 20, 0);
    printf("  settled (within 5%%) from round %d, final tick %ld Hz\n", settled,
           (long)s.output_hz);
    CHECK(settled >= 0);
    CHECK(settled < 60);
    /* the analytic operating point: waits * 1e6 / (sp - bus) = 769 Hz */
    CHECK(s.output_hz > 700 && s.output_hz < 840);

    /* with measurement noise it still holds the set point on average */
    plant_t noisy = {7000, 10, 99u, 800};
    pid_init(&s, &c, 10);
    run_loop(&s, &noisy, 150, c.setpoint_us, 0);
    int64_t sum = 0;
    for (int k = 0; k < 100; k++) {
        uint32_t lat = plant_latency(&noisy, s.output_hz);
        sum += lat;
        pid_update(&s, lat, 0);
    }
    int32_t mean = (int32_t)(sum / 100);
    printf("  noisy plant: mean latency %ld us over 100 rounds\n", (long)mean);
    CHECK(mean > c.setpoint_us - 1000 && mean < c.setpoint_us + 1000);

    /* a set point change is followed: 50 ms -> about 233 Hz */
    c.setpoint_us = 50000;
    pid_init(&s, &c, 1000);
    settled = run_loop(&s, &p, 200, c.setpoint_us / 20, 0);
    CHECK(settled >= 0 && settled < 80);
    CHECK(s.output_hz > 200 && s.output_hz < 270);
}

static void test_anti_windup(void)
{
    pid_config_t c;
    pid_state_t s;
    plant_t p = {7000, 10, 1u, 0};

    pid_default_config(&c);
    c.setpoint_us = 5000;    /* below the bus time: unreachable, the output saturates */
    pid_init(&s, &c, 10);
    for (int k = 0; k < 500; k++) {
        pid_update(&s, plant_latency(&p, s.output_hz), 0);
    }
    CHECK_EQ(s.output_hz, c.max_hz);
    /* the integral stopped at the bound instead of winding up */
    CHECK(s.integral_q12 >= -(c.max_hz << 12));

    /* a reachable set point again: recovers in a few rounds, not hundreds */
    s.cfg.setpoint_us = 20000;
    int settled = run_loop(&s, &p, 200, 1000, 0);
    CHECK(settled >= 0 && settled < 60);

    /* huge inputs saturate instead of overflowing */
    pid_init(&s, &c, 100);
    int32_t hz = pid_update(&s, 0xFFFFFFFFUL, 0xFFFFFFFFUL);
    CHECK(hz >= c.min_hz && hz <= c.max_hz);
    CHECK(hz > 100);   /* a late round asks for a faster tick */
    hz = pid_update(&s, 0, 0);
    CHECK(hz >= c.min_hz && hz <= c.max_hz);
}

static void test_jitter_raises_rate(void)
{
    pid_config_t c;
    pid_state_t a, b;

    pid_default_config(&c);
    pid_init(&a, &c, 500);
    pid_init(&b, &c, 500);
    int32_t ha = pid_update(&a, 20000, 0);
    int32_t hb = pid_update(&b, 20000, 8000);
    CHECK_EQ(ha, 500);      /* on the set point with no jitter: no change */
    CHECK(hb > ha);         /* jitter counts as latency */
}

int main(void)
{
    test_config_checks();
    test_start_rate_clamped();
    test_settles_on_plant();
    test_anti_windup();
    test_jitter_raises_rate();
    return check_report("test_pid");
}
