/* pid: see pid.h for the equations, units and ranges. */
#include "pid.h"

#define PID_GAIN_MAX 2047L           /* |gain| * |error| must fit in 2^29 */
#define PID_RATE_LIMIT_HZ 16383L     /* 14-bit field of the TORQUE_REPORT */
#define PID_ERROR_CLAMP_MAX 262143L  /* 2^18 - 1 */
#define PID_PV_INPUT_MAX 1048575UL   /* latency and jitter are saturated to 2^20 - 1 us */

/* v limited to [lo, hi]. */
static int32_t clamp32(int32_t v, int32_t lo, int32_t hi)
{
    if (v < lo) {
        return lo;
    }
    return v > hi ? hi : v;
}

/* Arithmetic shift right of a signed Q12 value to whole units, rounding to nearest. */
static int32_t q12_round(int32_t v)
{
    return v >= 0 ? (v + 2048L) >> 12 : -((-v + 2048L) >> 12);
}

void pid_default_config(pid_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->setpoint_us = 20000L;
    cfg->kp_q12 = 4;             /* 0.001 Hz/us */
    cfg->ki_q12 = 20;            /* 0.005 Hz/us per round */
    cfg->kd_q12 = 1;             /* 0.00024 Hz/us */
    cfg->jitter_weight_q8 = 64;  /* a quarter of the jitter counts as latency */
    cfg->min_hz = 10;
    cfg->max_hz = 2000;
    cfg->error_clamp_us = 200000L;
}

int pid_check_config(const pid_config_t *cfg)
{
    if (cfg == NULL) {
        return PID_ERR_NULL;
    }
    if (cfg->setpoint_us <= 0) {
        return PID_ERR_SETPOINT;
    }
    if (cfg->kp_q12 < 0 || cfg->kp_q12 > PID_GAIN_MAX || cfg->ki_q12 < 0
            || cfg->ki_q12 > PID_GAIN_MAX || cfg->kd_q12 < 0 || cfg->kd_q12 > PID_GAIN_MAX
            || cfg->jitter_weight_q8 < 0 || cfg->jitter_weight_q8 > PID_GAIN_MAX) {
        return PID_ERR_GAIN;
    }
    if (cfg->min_hz < 1 || cfg->max_hz < cfg->min_hz || cfg->max_hz > PID_RATE_LIMIT_HZ) {
        return PID_ERR_BOUNDS;
    }
    if (cfg->error_clamp_us < 1 || cfg->error_clamp_us > PID_ERROR_CLAMP_MAX) {
        return PID_ERR_CLAMP;
    }
    return PID_OK;
}

int pid_init(pid_state_t *s, const pid_config_t *cfg, int32_t start_hz)
{
    int rc;

    if (s == NULL) {
        return PID_ERR_NULL;
    }
    rc = pid_check_config(cfg);
    if (rc != PID_OK) {
        return rc;
    }
    s->cfg = *cfg;
    start_hz = clamp32(start_hz, cfg->min_hz, cfg->max_hz);
    s->integral_q12 = -(start_hz << 12);
    s->prev_error_us = 0;
    s->output_hz = start_hz;
    s->p_q12 = 0;
    s->d_q12 = 0;
    s->last_error_us = 0;
    s->updates = 0;
    return PID_OK;
}

int32_t pid_update(pid_state_t *s, uint32_t latency_us, uint32_t jitter_us)
{
    const pid_config_t *c = &s->cfg;
    int32_t pv, e, de, co, i_min, i_max, lo, hi, i_next, out;

    if (latency_us > PID_PV_INPUT_MAX) {
        latency_us = PID_PV_INPUT_MAX;
    }
    if (jitter_us > PID_PV_INPUT_MAX) {
        jitter_us = PID_PV_INPUT_MAX;
    }
    pv = (int32_t)latency_us + (int32_t)(((int32_t)jitter_us * c->jitter_weight_q8) >> 8);
    e = clamp32(c->setpoint_us - pv, -c->error_clamp_us, c->error_clamp_us);
    de = (s->updates == 0) ? 0 : e - s->prev_error_us;  /* no derivative kick at start */
    de = clamp32(de, -c->error_clamp_us, c->error_clamp_us);

    s->p_q12 = c->kp_q12 * e;
    s->d_q12 = c->kd_q12 * de;

    /* anti-windup: the integral stays inside the output range on its own, and inside
     * the headroom that P and D leave (back-calculation), so it never winds up while the
     * output is saturated */
    i_min = -(c->max_hz << 12);
    i_max = -(c->min_hz << 12);
    lo = -(c->max_hz << 12) - (s->p_q12 + s->d_q12);
    hi = -(c->min_hz << 12) - (s->p_q12 + s->d_q12);
    if (lo > i_min) {
        i_min = lo < i_max ? lo : i_max;
    }
    if (hi < i_max) {
        i_max = hi > i_min ? hi : i_min;
    }
    i_next = clamp32(s->integral_q12 + c->ki_q12 * e, i_min, i_max);

    co = s->p_q12 + i_next + s->d_q12;                  /* eq. 5 */
    out = -q12_round(co);
    s->integral_q12 = i_next;
    s->prev_error_us = e;
    s->last_error_us = e;
    s->updates++;
    s->output_hz = clamp32(out, c->min_hz, c->max_hz);
    return s->output_hz;
}

size_t pid_config_size(void)
{
    return sizeof(pid_config_t);
}

size_t pid_state_size(void)
{
    return sizeof(pid_state_t);
}
