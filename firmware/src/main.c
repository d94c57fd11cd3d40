/* main.c -- apfnav reference motor base firmware for an ATmega328P (Arduino Uno class).
 *
 * Interrupts: USART RX/UDRE (ring buffers), PCINT1/PCINT2 (quadrature x4 encoders),
 * TIMER1 OVF (device clock), TIMER1 COMPA (100 Hz control tick), TIMER1 COMPB (wake-up
 * for the next periodic feedback). The main loop parses received bytes, runs the control
 * step when a tick is due, sends periodic feedback and sleeps (idle mode) otherwise.
 * The AVR hardware watchdog resets the MCU if the main loop ever hangs for 250 ms.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "board.h"
#include "control.h"
#include "protocol.h"

/* ---- UART ------------------------------------------------------------------------------ */
#define RX_SIZE 64u                     /* powers of two */
#define TX_SIZE 128u
static volatile uint8_t rx_buf[RX_SIZE], rx_head, rx_tail;
static volatile uint8_t tx_buf[TX_SIZE], tx_head, tx_tail;
static volatile uint16_t rx_overruns;

ISR(USART_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t c = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if ((status & _BV(DOR0)) || next == rx_tail) {
        rx_overruns++;
        if (next == rx_tail)
            return;
    }
    rx_buf[rx_head] = c;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
}

static void uart_init(void)
{
    const uint16_t ubrr = (uint16_t)((F_CPU + 4UL * UART_BAUD) / (8UL * UART_BAUD) - 1);
    UCSR0A = _BV(U2X0);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);                 /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t board_tx(const uint8_t *wire, uint8_t n)
{
    uint8_t used = (uint8_t)((tx_head - tx_tail) & (TX_SIZE - 1));
    if ((uint8_t)(TX_SIZE - 1 - used) < n)
        return 0;                                       /* never block, never queue part */
    uint8_t h = tx_head;
    for (uint8_t i = 0; i < n; i++) {
        tx_buf[h] = wire[i];
        h = (uint8_t)((h + 1) & (TX_SIZE - 1));
    }
    tx_head = h;
    UCSR0B |= _BV(UDRIE0);
    return 1;
}

/* ---- device clock and control tick (Timer1, 4 us per count) ------------------------------ */
static volatile uint16_t clock_overflows;
static volatile uint8_t control_due;
static volatile uint32_t control_tick_count;

ISR(TIMER1_OVF_vect) { clock_overflows++; }

ISR(TIMER1_COMPA_vect)
{
    OCR1A += CONTROL_PERIOD_COUNTS;
    if (control_due < 255)
        control_due++;
}

EMPTY_INTERRUPT(TIMER1_COMPB_vect);                     /* only wakes the main loop */

static uint32_t now_counts(void)
{
    uint8_t sreg = SREG;
    cli();
    uint16_t t = TCNT1;
    uint16_t o = clock_overflows;
    if ((TIFR1 & _BV(TOV1)) && t < 0x8000u)
        o++;                                            /* overflow not yet serviced */
    SREG = sreg;
    return ((uint32_t)o << 16) | t;
}

uint32_t board_now_us(void) { return now_counts() * CLOCK_US_PER_COUNT; }

static void clock_init(void)
{
    TCCR1A = 0;
    TCCR1B = _BV(CS11) | _BV(CS10);                    /* clk/64, normal mode */
    OCR1A = CONTROL_PERIOD_COUNTS;
    TIMSK1 = _BV(TOIE1) | _BV(OCIE1A);
}

/* ---- encoders: quadrature x4 on pin change ------------------------------------------------ */
/* state = A << 1 | B; forward: 00 -> 10 -> 11 -> 01 -> 00. QDEC[prev << 2 | cur]. */
static const int8_t QDEC[16] = {
    0, -1, +1, 0,
    +1, 0, 0, -1,
    -1, 0, 0, +1,
    0, +1, -1, 0,
};
/* counts kept unsigned (defined wrap-around), reported as int32_t two's complement.
 * ENCODER_START (default 0) lets a test build start near the int32 wrap. */
#ifndef ENCODER_START
#define ENCODER_START 0
#endif
static volatile uint32_t enc_left = (uint32_t)(ENCODER_START), enc_right = (uint32_t)(ENCODER_START);
static volatile uint8_t enc_left_state, enc_right_state;
static volatile uint16_t enc_errors;

ISR(PCINT2_vect)                                        /* left: PD2 = A, PD3 = B */
{
    uint8_t pins = PIND;
    uint8_t cur = (uint8_t)(((pins >> PD2) & 1) << 1 | ((pins >> PD3) & 1));
    uint8_t idx = (uint8_t)(enc_left_state << 2 | cur);
    int8_t d = QDEC[idx];
    if (d == 0 && cur != enc_left_state)
        enc_errors++;                                   /* both channels changed: lost edge */
    enc_left += (uint32_t)(int32_t)(LEFT_ENCODER_INVERT ? -d : d);
    enc_left_state = cur;
}

ISR(PCINT1_vect)                                        /* right: PC0 = A, PC1 = B */
{
    uint8_t pins = PINC;
    uint8_t cur = (uint8_t)(((pins >> PC0) & 1) << 1 | ((pins >> PC1) & 1));
    uint8_t idx = (uint8_t)(enc_right_state << 2 | cur);
    int8_t d = QDEC[idx];
    if (d == 0 && cur != enc_right_state)
        enc_errors++;
    enc_right += (uint32_t)(int32_t)(RIGHT_ENCODER_INVERT ? -d : d);
    enc_right_state = cur;
}

static void encoder_init(void)
{
    DDRD &= (uint8_t)~(_BV(PD2) | _BV(PD3));
    PORTD |= _BV(PD2) | _BV(PD3);                       /* pull-ups (open-collector encoders) */
    DDRC &= (uint8_t)~(_BV(PC0) | _BV(PC1) | _BV(PC2) | _BV(PC3));
    PORTC |= _BV(PC0) | _BV(PC1) | _BV(PC2) | _BV(PC3);
    enc_left_state = (uint8_t)(((PIND >> PD2) & 1) << 1 | ((PIND >> PD3) & 1));
    enc_right_state = (uint8_t)(((PINC >> PC0) & 1) << 1 | ((PINC >> PC1) & 1));
    /* PD2 / PD3 are also INT0 / INT1 (unused, EIMSK = 0). Their sense is set to "any
     * change" anyway: in the default low-level mode simavr polls a low pin every few
     * cycles, which slows the emulation ~10x while an encoder channel sits low. */
    EICRA = _BV(ISC10) | _BV(ISC00);
    EIMSK = 0;
    PCMSK2 = _BV(PCINT18) | _BV(PCINT19);
    PCMSK1 = _BV(PCINT8) | _BV(PCINT9);
    PCICR = _BV(PCIE2) | _BV(PCIE1);
}

void board_sample(uint32_t *t_us, int32_t *left, int32_t *right)
{
    uint8_t sreg = SREG;
    cli();
    *left = (int32_t)enc_left;
    *right = (int32_t)enc_right;
    *t_us = board_now_us();
    SREG = sreg;
}

uint8_t board_input_flags(void)
{
    uint8_t pins = PINC, f = 0;
    if (!(pins & _BV(PC2)))
        f |= FLAG_BUMPER;
    if (!(pins & _BV(PC3)))
        f |= FLAG_MOTOR_FAULT;
    return f;
}

/* ---- gyro (board.h: optional analog yaw-rate gyro on A4) ------------------------------------ */
#if GYRO_FITTED
static float gyro_rad_s;

static void gyro_init(void)
{
    DDRC &= (uint8_t)~_BV(PC4);
    PORTC &= (uint8_t)~_BV(PC4);                      /* no pull-up on an analog input */
    DIDR0 = _BV(ADC0D + GYRO_ADC_CHANNEL);            /* digital input buffer off */
    ADMUX = (uint8_t)(_BV(REFS0) | GYRO_ADC_CHANNEL);  /* AVCC reference */
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0) | _BV(ADSC);  /* 125 kHz */
}

/* Each control period: take the finished conversion (104 us, started the period before)
 * and start the next one; never waits. */
static void gyro_sample(void)
{
    if (ADCSRA & _BV(ADSC))
        return;
    float mv = ((float)ADC + 0.5f) * (GYRO_VREF_MV / 1024.0f);  /* the count's midpoint */
    float r = (mv - GYRO_NULL_MV) / GYRO_MV_PER_RAD_S;
    gyro_rad_s = GYRO_INVERT ? -r : r;
    ADCSRA |= _BV(ADSC);
}

uint8_t board_gyro_z(float *rad_s)
{
    *rad_s = gyro_rad_s;
    return 1;
}
#else
static void gyro_init(void) {}
static void gyro_sample(void) {}
uint8_t board_gyro_z(float *rad_s)
{
    (void)rad_s;
    return 0;
}
#endif

/* ---- motor driver --------------------------------------------------------------------------- */
static void motor_init(void)
{
    DDRD |= _BV(PD5) | _BV(PD6);
    DDRB |= _BV(PB0) | _BV(PB1) | _BV(PB2) | _BV(PB3) | _BV(PB4) | _BV(PB5);
    PORTB |= _BV(PB4);                                  /* STBY high: driver enabled */
    OCR0A = 0;
    OCR0B = 0;
    TCCR0A = _BV(WGM01) | _BV(WGM00);                  /* fast PWM, outputs off (low) */
    TCCR0B = PWM_PRESCALER_BITS;
}

/* u in [-1, 1]; 0 = coast (IN1 = IN2 = 0). */
void board_drive(float u_left, float u_right)
{
    if (LEFT_MOTOR_INVERT)
        u_left = -u_left;
    if (RIGHT_MOTOR_INVERT)
        u_right = -u_right;
    uint8_t dl = (uint8_t)((u_left < 0 ? -u_left : u_left) * 255.0f + 0.5f);
    uint8_t dr = (uint8_t)((u_right < 0 ? -u_right : u_right) * 255.0f + 0.5f);
    /* AIN1 = PB3, AIN2 = PB0; BIN1 = PB1, BIN2 = PB2. Run-time outputs are all on port B:
     * PORTC / PORTD (encoder and switch inputs with pull-ups) are written only at start. */
    uint8_t b = PORTB & (uint8_t)~(_BV(PB0) | _BV(PB1) | _BV(PB2) | _BV(PB3));
    if (dl && u_left > 0)
        b |= _BV(PB3);
    else if (dl)
        b |= _BV(PB0);
    if (dr && u_right > 0)
        b |= _BV(PB1);
    else if (dr)
        b |= _BV(PB2);
    /* fast PWM gives a 1/256 pulse at OCR = 0: disconnect the output instead (the pin
     * then follows PORTD = 0), as Arduino's analogWrite(pin, 0) does */
    uint8_t com = (uint8_t)((dl ? _BV(COM0A1) : 0) | (dr ? _BV(COM0B1) : 0));
    if ((TCCR0A & (_BV(COM0A1) | _BV(COM0B1))) != com)
        TCCR0A = (uint8_t)(_BV(WGM01) | _BV(WGM00) | com);
    OCR0A = dl;
    OCR0B = dr;
    PORTB = b;
}

void board_set_wheels(float left_rad_s, float right_rad_s) { control_set(left_rad_s, right_rad_s); }
uint8_t board_wheel_velocity(int16_t *left_mrad_s, int16_t *right_mrad_s)
{
    return control_velocity(left_mrad_s, right_mrad_s);
}
void board_stop_wheels(void) { control_set(0.0f, 0.0f); }

/* ---- main ----------------------------------------------------------------------------------- */
int main(void)
{
    MCUSR = 0;
    wdt_enable(WDTO_250MS);
    uart_init();
    clock_init();
    encoder_init();
    motor_init();
    gyro_init();
    control_init();
    proto_init();
    sei();
    uint16_t wake_at = 0;
    uint8_t wake_armed = 0;
    uint8_t led_on = 0;

    for (;;) {
        wdt_reset();
        while (rx_tail != rx_head) {
            uint8_t c = rx_buf[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
            proto_rx_byte(c);
        }
        if (control_due) {
            cli();
            control_due--;
            sei();
            uint32_t t_us;
            int32_t left, right;
            board_sample(&t_us, &left, &right);
            proto_watchdog(t_us);
            control_step(left, right);
            gyro_sample();
            control_tick_count++;
        }
        uint32_t now = board_now_us();
        proto_poll(now);
        if (g_proto.session != led_on) {
            led_on = g_proto.session;
            if (led_on)
                PORTB |= _BV(PB5);
            else
                PORTB &= (uint8_t)~_BV(PB5);
        }
        /* wake for the next feedback: COMPB at its deadline (fires early, harmlessly, when
         * the deadline is more than one clock wrap of 262 ms away) */
        if (g_proto.session && g_proto.feedback_armed) {
            uint16_t at = (uint16_t)(g_proto.next_feedback_us / CLOCK_US_PER_COUNT);
            if (!wake_armed || at != wake_at) {         /* write only on change */
                wake_at = at;
                wake_armed = 1;
                OCR1B = at;
                TIFR1 = _BV(OCF1B);
                TIMSK1 |= _BV(OCIE1B);
            }
        } else if (wake_armed) {
            wake_armed = 0;
            TIMSK1 &= (uint8_t)~_BV(OCIE1B);
        }
        cli();
        uint8_t feedback_waiting = g_proto.session && g_proto.feedback_armed
            && (int32_t)(board_now_us() - g_proto.next_feedback_us) >= 0;
        if (rx_tail == rx_head && !control_due && !feedback_waiting) {
            set_sleep_mode(SLEEP_MODE_IDLE);
            sleep_enable();
            sei();
            sleep_cpu();                                /* sei; sleep: no lost wake-up */
            sleep_disable();
        }
        sei();
    }
}
