/* control.c -- wheel velocity control at CONTROL_RATE_HZ.
 *
 * Per wheel, each period dt:
 *   w_ref   += clip(w_cmd - w_ref, -A dt, +A dt)            set-point ramp, A = max accel
 *   w_meas   = (ticks - ticks_prev) / TICKS_PER_RAD / dt     rad/s over the last period
 *   e        = w_ref - w_meas
 *   u        = w_ref / FF_RAD_S + KP e + i                   feed-forward + PI
 *   i       += KI e dt   unless u is saturated (|u| >= 1) and e pushes further out
 *   duty     = clip(u, -1, 1)
 * With w_cmd = w_ref = 0 the integrator is cleared and the motor coasts once it has
 * (nearly) stopped, so a parked base does not hum or creep on a residual integral.
 *
 * Reported velocity (FEEDBACK, protocol v3): the encoder counts over the last VEL_WINDOW
 * control periods (fewer right after start), w = (ticks - ticks_{k-n}) / TICKS_PER_RAD /
 * (n dt): 40 ms at 100 Hz, so one count is 0.061 rad/s instead of the 0.24 rad/s of the
 * single-period w_meas the PI loop uses.
 */
#include "control.h"

#include "board.h"

#ifndef VEL_WINDOW
#define VEL_WINDOW 4u               /* control periods of the reported velocity */
#endif

struct wheel {
    float cmd, ref, integ;
    int32_t prev;
    int32_t hist[VEL_WINDOW];       /* counts at the last VEL_WINDOW control ticks */
};

static struct wheel wheels[2];
static uint8_t primed;
static uint8_t hist_pos, hist_n;    /* next slot; periods measured (0..VEL_WINDOW) */
static int16_t vel_mrad_s[2];

static float clipf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }

void control_init(void)
{
    for (uint8_t k = 0; k < 2; k++) {
        wheels[k].cmd = wheels[k].ref = wheels[k].integ = 0.0f;
        wheels[k].prev = 0;
    }
    primed = 0;
    hist_pos = hist_n = 0;
    board_drive(0.0f, 0.0f);
}

void control_set(float left_rad_s, float right_rad_s)
{
    wheels[0].cmd = clipf(left_rad_s, -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S);
    wheels[1].cmd = clipf(right_rad_s, -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S);
}

static float wheel_step(struct wheel *w, int32_t ticks)
{
    const float dt = CONTROL_PERIOD_S;
    const float dv = MAX_WHEEL_ACCEL_RAD_S2 * CONTROL_PERIOD_S;
    float meas = (float)(int32_t)((uint32_t)ticks - (uint32_t)w->prev) * (1.0f / (TICKS_PER_RAD * CONTROL_PERIOD_S));
    w->prev = ticks;
    w->ref += clipf(w->cmd - w->ref, -dv, dv);
    if (w->cmd == 0.0f && w->ref == 0.0f) {
        w->integ = 0.0f;
        return 0.0f;                                  /* coast; the ramp already braked */
    }
    float e = w->ref - meas;
    float u = w->ref * (1.0f / FF_RAD_S) + KP * e + w->integ;
    if (!((u >= 1.0f && e > 0.0f) || (u <= -1.0f && e < 0.0f)))
        w->integ = clipf(w->integ + KI * e * dt, -I_MAX, I_MAX);
    return clipf(u, -1.0f, 1.0f);
}

void control_step(int32_t ticks_left, int32_t ticks_right)
{
    if (!primed) {                                    /* first period: no speed estimate */
        wheels[0].prev = ticks_left;
        wheels[1].prev = ticks_right;
        primed = 1;
    } else if (hist_n < VEL_WINDOW) {
        hist_n++;
    }
    float ul = wheel_step(&wheels[0], ticks_left);
    float ur = wheel_step(&wheels[1], ticks_right);
    board_drive(ul, ur);
    /* the counts hist_n periods ago sit hist_n slots behind the next one (with a full
     * window: in the slot about to be overwritten); unsigned difference: wraps mod 2^32 */
    uint8_t oldest = (uint8_t)((hist_pos + VEL_WINDOW - hist_n) % VEL_WINDOW);
    if (hist_n) {
        const float k = 1000.0f / (TICKS_PER_RAD * CONTROL_PERIOD_S);
        for (uint8_t w = 0; w < 2; w++) {
            int32_t d = (int32_t)((uint32_t)(w ? ticks_right : ticks_left)
                                  - (uint32_t)wheels[w].hist[oldest]);
            float v = (float)d * k / (float)hist_n;
            v = clipf(v, -32767.0f, 32767.0f);
            vel_mrad_s[w] = (int16_t)(v < 0.0f ? v - 0.5f : v + 0.5f);
        }
    }
    wheels[0].hist[hist_pos] = ticks_left;
    wheels[1].hist[hist_pos] = ticks_right;
    hist_pos = (uint8_t)((hist_pos + 1) % VEL_WINDOW);
}

uint8_t control_velocity(int16_t *left_mrad_s, int16_t *right_mrad_s)
{
    if (!hist_n)
        return 0;
    *left_mrad_s = vel_mrad_s[0];
    *right_mrad_s = vel_mrad_s[1];
    return 1;
}
