/* motor_model.h -- first-order DC gear motor with load, and its quadrature encoder.
 *
 *   dw/dt = (K * s(u) - w) / tau,    s(u) = sign(u) * max(|u| - u0, 0) / (1 - u0)
 *
 * w: wheel angular velocity (rad/s); u: signed PWM duty in [-1, 1] (0 = coast);
 * K: steady wheel speed at full duty under the nominal load (rad/s); tau: mechanical time
 * constant of motor + gearbox + reflected robot inertia (s); u0: static-friction dead
 * band (duty). Integrated exactly for piecewise-constant u:
 *   w(t+dt)     = w_ss + (w - w_ss) e^(-dt/tau)
 *   theta(t+dt) = theta + w_ss dt + (w - w_ss) tau (1 - e^(-dt/tau))
 * The encoder count is floor(theta * ticks_per_rad); each count change is one quadrature
 * edge (x4 decoding), phase p = (count + 2) mod 4 -> (A, B) = 00, 10, 11, 01 (count 0
 * is phase 11, the level the AVR's pull-ups give undriven pins).
 */
#ifndef APFNAV_MOTOR_MODEL_H
#define APFNAV_MOTOR_MODEL_H

#include <stdint.h>

struct motor_params {
    double k_rad_s;          /* steady speed at full duty (rad/s) */
    double tau_s;            /* time constant (s) */
    double u0;               /* dead band (duty) */
    double ticks_per_rad;    /* encoder counts per wheel radian (x4) */
};

struct motor_state {
    double w_rad_s;
    double theta_rad;
    int64_t count;           /* encoder counts emitted so far */
};

extern const struct motor_params MOTOR_DEFAULTS;

/* Advance by dt_s with duty u held constant. */
void motor_advance(const struct motor_params *p, struct motor_state *s, double u, double dt_s);
/* Quadrature (A, B) levels of an encoder count: bit 1 = A, bit 0 = B. */
uint8_t encoder_phase_ab(int64_t count);

#endif
