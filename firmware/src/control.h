/* control.h -- per-wheel PI velocity control with a set-point ramp (acceleration limit). */
#ifndef APFNAV_CONTROL_H
#define APFNAV_CONTROL_H

#include <stdint.h>

void control_init(void);
/* New set-points (rad/s), clipped to +-MAX_WHEEL_RAD_S; non-finite never reaches here. */
void control_set(float left_rad_s, float right_rad_s);
/* One control period: encoder counts now (cumulative); computes and applies the duty. */
void control_step(int32_t ticks_left, int32_t ticks_right);
/* Measured wheel velocities (mrad/s, saturated at +-32767) over the last VEL_WINDOW control
 * periods; 0 before the second control period (no estimate yet). */
uint8_t control_velocity(int16_t *left_mrad_s, int16_t *right_mrad_s);
/* Board hook: signed duty in [-1, 1] per wheel. */
void board_drive(float u_left, float u_right);

#endif
