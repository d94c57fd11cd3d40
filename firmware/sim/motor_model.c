/* motor_model.c -- see motor_model.h. */
#include "motor_model.h"

#include <math.h>

/* Kobuki-class wheel: 2578.33 counts per revolution; 25 rad/s (0.875 m/s at r = 35 mm)
 * at full duty under load, tau = 80 ms, 4 % dead band. The firmware's feed-forward
 * assumes 26 rad/s (board.h FF_RAD_S), so its PI loop has a real error to remove. */
const struct motor_params MOTOR_DEFAULTS = {
    .k_rad_s = 25.0,
    .tau_s = 0.080,
    .u0 = 0.04,
    .ticks_per_rad = 2578.33 / (2.0 * M_PI),
};

void motor_advance(const struct motor_params *p, struct motor_state *s, double u, double dt_s)
{
    if (dt_s <= 0.0)
        return;
    double mag = fabs(u) - p->u0;
    double drive = mag > 0.0 ? copysign(mag / (1.0 - p->u0), u) : 0.0;
    double w_ss = p->k_rad_s * drive;
    double a = exp(-dt_s / p->tau_s);
    s->theta_rad += w_ss * dt_s + (s->w_rad_s - w_ss) * p->tau_s * (1.0 - a);
    s->w_rad_s = w_ss + (s->w_rad_s - w_ss) * a;
}

uint8_t encoder_phase_ab(int64_t count)
{
    static const uint8_t GRAY[4] = {0, 2, 3, 1};   /* 00, 10, 11, 01 */
    return GRAY[(uint8_t)((count + 2) & 3)];        /* count 0 rests at 11 (pull-up level) */
}
