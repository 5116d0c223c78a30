/*
 * pid: the kernel's adaptive tick (paper section 3.3, eq. 1-5), integer only.
 *
 * Process variable: the torque-report latency plus a share of its jitter [us].
 * Output: the context-switch (tick) frequency [Hz].
 *
 *   pv(t)  = latency_us + jitter_us * jitter_weight_q8 / 256
 *   e(t)   = sp - pv(t)                                   (eq. 1)
 *   P      = Kp * e(t)                                    (eq. 2)
 *   I      = Ki * sum e(t)          (clamped, anti-windup) (eq. 3)
 *   D      = Kd * (e(t) - e(t-1))                         (eq. 4)
 *   co     = P + I + D                                    (eq. 5)
 *   tick_hz = clamp(-co, min_hz, max_hz)
 *
 * The plant is reverse acting (a faster tick shortens every wait of the torque thread for
 * the scheduler, so the latency falls), hence tick_hz = -co with positive gains.
 * Gains are Q12 fixed point in Hz per us (4096 = 1 Hz per us). The integral is kept as
 * Ki * sum e (Q12 Hz), so it is clamped directly to the output range; it is preloaded by
 * pid_init so that the first output is the start rate (bumpless start). Anti-windup:
 * the integral never leaves [-max_hz, -min_hz] and does not integrate further while the
 * output is saturated in the direction the error pushes.
 *
 * The same file is built into the firmware and into libbetty_pid.so (host), which the
 * MuJoCo twin loads with ctypes: every struct field is an int32_t (no padding, the same
 * layout everywhere); pid_config_size() / pid_state_size() let a binding check its copy.
 */
#ifndef BETTY_PID_H
#define BETTY_PID_H

#include <stddef.h>
#include <stdint.h>

#define PID_GAIN_ONE_Q12 4096L   /* gain of 1.0 Hz per us */

typedef struct {
    int32_t setpoint_us;       /* latency set point [us], > 0 */
    int32_t kp_q12;            /* proportional gain [Hz/us, Q12], >= 0 */
    int32_t ki_q12;            /* integral gain per update [Hz/us, Q12], >= 0 */
    int32_t kd_q12;            /* derivative gain per update [Hz/us, Q12], >= 0 */
    int32_t jitter_weight_q8;  /* share of jitter added to the latency (256 = 1.0), >= 0 */
    int32_t min_hz;            /* lowest tick rate, >= 1 */
    int32_t max_hz;            /* highest tick rate, >= min_hz, <= 16383 */
    int32_t error_clamp_us;    /* |e| is limited to this before the gains, 1..262143 */
} pid_config_t;

typedef struct {
    pid_config_t cfg;          /* copy of the configuration given to pid_init */
    int32_t integral_q12;      /* Ki * sum e [Hz, Q12] */
    int32_t prev_error_us;     /* e(t-1) */
    int32_t output_hz;         /* last tick rate returned */
    int32_t p_q12;             /* last P term [Hz, Q12] (diagnostics) */
    int32_t d_q12;             /* last D term [Hz, Q12] (diagnostics) */
    int32_t last_error_us;     /* last e(t), after clamping */
    int32_t updates;           /* number of pid_update calls since pid_init */
} pid_state_t;

/* pid_init / pid_check_config results */
#define PID_OK 0
#define PID_ERR_SETPOINT (-1)  /* setpoint_us <= 0 */
#define PID_ERR_GAIN (-2)      /* a gain or the jitter weight is negative or > 2047 (0.5 Hz/us) */
#define PID_ERR_BOUNDS (-3)    /* min_hz < 1, max_hz < min_hz or max_hz > 16383 */
#define PID_ERR_CLAMP (-4)     /* error_clamp_us outside 1..262143 */
#define PID_ERR_NULL (-5)      /* a NULL pointer */

/* The defaults the firmware boots with (set point 20 ms, tick 10..2000 Hz). */
void pid_default_config(pid_config_t *cfg);

/* 0 if cfg is usable, else one of the PID_ERR_ codes above. */
int pid_check_config(const pid_config_t *cfg);

/* Check cfg, copy it into s, preload the integral so the first output is start_hz
 * (clamped to the bounds). Returns PID_OK or a PID_ERR_ code (s then untouched). */
int pid_init(pid_state_t *s, const pid_config_t *cfg, int32_t start_hz);

/* One control step on a finished torque round; returns the new tick rate [Hz]. */
int32_t pid_update(pid_state_t *s, uint32_t latency_us, uint32_t jitter_us);

size_t pid_config_size(void);
size_t pid_state_size(void);

#endif
