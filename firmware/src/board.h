/* board.h -- pins, rates, limits and gains of the apfnav reference motor base.
 *
 * Target: ATmega328P at 16 MHz (Arduino Uno / Nano) driving two DC gear motors through a
 * TB6612FNG dual H-bridge (an L298N works the same way: ENA/ENB take the PWM, STBY is
 * unused) with two quadrature encoders. Every pin below is given as AVR port/bit and
 * Arduino pin name; docs/firmware.md has the wiring table.
 */
#ifndef APFNAV_BOARD_H
#define APFNAV_BOARD_H

#include <stdint.h>

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

/* ---- serial ------------------------------------------------------------------------- */
#define UART_BAUD 115200UL          /* D0 (PD0) RXD, D1 (PD1) TXD, 8N1, U2X: UBRR 16 */

/* ---- motor driver (TB6612FNG) -------------------------------------------------------- */
/* Left  motor: PWMA = D6 (PD6, OC0A), AIN1 = D11 (PB3), AIN2 = D8 (PB0)                 */
/* Right motor: PWMB = D5 (PD5, OC0B), BIN1 = D9 (PB1), BIN2 = D10 (PB2)                  */
/* STBY = D12 (PB4), driven high while the firmware runs.                                 */
/* Timer0 fast PWM, prescaler 64: 16 MHz / 64 / 256 = 977 Hz, the frequency of Arduino's   */
/* analogWrite() on D5/D6; duty 0 disconnects the output (fast PWM would leave a 1/256     */
/* pulse). Faster PWM (quieter motors): PWM_PRESCALER_BITS=2 (clk/8, 7.8 kHz).             */
/* (simavr emulates phase-correct PWM count by count, ~4x the host CPU: hence fast PWM.)   */
#ifndef PWM_PRESCALER_BITS
#define PWM_PRESCALER_BITS ((1 << 1) | (1 << 0))  /* CS01 | CS00: clk/64 */
#endif

/* ---- encoders (quadrature x4 on pin-change interrupts) --------------------------------- */
/* Left : A = D2 (PD2, PCINT18), B = D3 (PD3, PCINT19) -> PCINT2_vect                    */
/* Right: A = A0 (PC0, PCINT8),  B = A1 (PC1, PCINT9)  -> PCINT1_vect                    */
/* Inputs: bumper switch A2 (PC2, active low, pull-up), driver fault A3 (PC3, active low,  */
/* pull-up; leave open or tie high when the driver has no fault output).                 */
/* Status LED: D13 (PB5), on while a session is open.                                     */

/* Motor / encoder polarity: set to 1 when a wheel counts backwards when driven forward
 * (the right motor of a real base is usually mounted mirrored). */
#ifndef LEFT_MOTOR_INVERT
#define LEFT_MOTOR_INVERT 0
#endif
#ifndef RIGHT_MOTOR_INVERT
#define RIGHT_MOTOR_INVERT 0
#endif
#ifndef LEFT_ENCODER_INVERT
#define LEFT_ENCODER_INVERT 0
#endif
#ifndef RIGHT_ENCODER_INVERT
#define RIGHT_ENCODER_INVERT 0
#endif

/* ---- timing --------------------------------------------------------------------------- */
/* Timer1 free-running, prescaler 64: 4 us per count, overflow every 262.144 ms. The device
 * clock is (overflows << 16 | TCNT1) * 4 us, a uint32_t that wraps at 2^32 us. */
#define CLOCK_US_PER_COUNT 4u
#define CONTROL_RATE_HZ 100u        /* OCR1A compare, every 2500 counts */
#define CONTROL_PERIOD_COUNTS (1000000u / CLOCK_US_PER_COUNT / CONTROL_RATE_HZ)
#define CONTROL_PERIOD_S (1.0f / CONTROL_RATE_HZ)

/* ---- protocol defaults (docs/protocol.md) ---------------------------------------------- */
#define DEFAULT_WATCHDOG_MS 500u
#define DEFAULT_FEEDBACK_HZ 50u

/* ---- gyro (protocol v2 FEEDBACK gyro_z_rad_s) --------------------------------------------
 * Optional single-axis analog yaw-rate gyro (ADXRS620 class: ratiometric output, null at
 * half supply, 6 mV per deg/s, +-300 deg/s) on A4 (PC4, ADC4, AVCC reference). The
 * reference board has none: GYRO_FITTED 0 (the default) reports gyro_z_rad_s absent in
 * every FEEDBACK (NaN on the wire; the host sees None) and leaves A4 alone. Build with
 * AVR_EXTRA=-DGYRO_FITTED=1 when one is wired: the ADC is sampled each control period
 * (10 bits: 4.9 mV = 0.014 rad/s per count) and FEEDBACK carries the rate, rad/s,
 * counter-clockwise positive (mount the sensor's axis up, or flip GYRO_INVERT). */
#ifndef GYRO_FITTED
#define GYRO_FITTED 0
#endif
#define GYRO_ADC_CHANNEL 4u
#define GYRO_NULL_MV 2500.0f        /* output at zero rate (mV) */
#define GYRO_MV_PER_RAD_S 343.775f  /* 6 mV per deg/s */
#define GYRO_VREF_MV 5000.0f        /* AVCC */
#ifndef GYRO_INVERT
#define GYRO_INVERT 0
#endif

/* ---- wheels (Kobuki class, robot.drive.WheelParams defaults) ---------------------------- */
#define TICKS_PER_REV 2578.33f      /* encoder counts per wheel revolution, x4 decoding */
#define TICKS_PER_RAD (TICKS_PER_REV / 6.2831853f)
#define MAX_WHEEL_RAD_S 20.0f       /* set-points are clipped to +-this */
#define MAX_WHEEL_ACCEL_RAD_S2 40.0f /* set-point ramp, also used when stopping */

/* ---- PI velocity controller (per wheel), output u in [-1, 1] = signed duty ---------------
 * u = u_ff + KP * e + i,  u_ff = w_ref / FF_RAD_S (feed-forward from the no-load speed),
 * i += KI * e * dt only while u is not saturated in the direction of e (anti-windup by
 * conditional integration), |i| <= I_MAX. Tuning: docs/firmware.md. */
#ifndef FF_RAD_S
#define FF_RAD_S 26.0f              /* wheel speed at 100 % duty under the nominal load */
#endif
#ifndef KP
#define KP 0.02f                    /* duty per rad/s */
#endif
#ifndef KI
#define KI 0.20f                    /* duty per rad */
#endif
#define I_MAX 0.5f

#endif
