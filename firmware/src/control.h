/* control.h -- per-wheel PI velocity control with a set-point ramp (acceleration limit). */
#ifndef APFNAV_CONTROL_H
#define APFNAV_CONTROL_H

#include <stdint.h>

void control_init(void);
/* New set-points (rad/s), clipped to +-MAX_WHEEL_RAD_S; non-finite never reaches here. */
void control_set(float left_rad_s, float right_rad_s);
/* One control period: encoder counts now (cumulative); computes and applies the duty. */
void control_step(int32_t ticks_left, int32_t ticks_right);
/* Board hook: signed duty in [-1, 1] per wheel. */
void board_drive(float u_left, float u_right);

#endif
