/* emulated_base.c -- the apfnav reference firmware on an emulated board (libsimavr).
 *
 *   emulated-base FIRMWARE.elf [--mcu atmega328p] [--freq 16000000]
 *
 * Loads the ELF into simavr, connects UART0 to a fresh pty (its slave path is the first
 * line of stdout; every run gets its own /dev/pts/N, so parallel runs never collide),
 * models the two motors from the PWM duty and direction pins (motor_model.h) and feeds
 * the encoder pins with the resulting quadrature edges. Runs in real time (simulated time
 * never runs ahead of the wall clock) until SIGINT / SIGTERM, then prints counters on
 * stderr and exits 0. SIGUSR1 toggles the motor-driver fault input (A3 low).
 *
 * The UART bridge is written here rather than taken from simavr's uart_pty part: that
 * part makes a fixed /tmp/simavr-uart0 symlink (parallel runs would collide), prints to
 * stdout and busy-polls in a thread. This one is single-threaded: pty I/O runs from a
 * cycle timer every IO_PERIOD_US and from the sleep callback while the AVR idles.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_cycle_timers.h"
#include "sim_time.h"

#include "motor_model.h"

/* The firmware's own types, laid out as on the AVR (no padding: every AVR type has
 * alignment 1), to read its counters from the emulated RAM at exit. */
#pragma pack(push, 1)
#include "../src/protocol.h"
#pragma pack(pop)

#define IO_PERIOD_US 200u
#define HOST_BUF 4096u

/* ATmega328P data-space addresses of the registers the motor model reads. */
#define REG_PORTB 0x25
#define REG_OCR0A 0x47
#define REG_OCR0B 0x48

static volatile sig_atomic_t g_stop, g_toggle_fault;
static avr_t *g_avr;
static int g_master = -1, g_slave = -1;
static avr_irq_t *g_uart_in;
static int g_xoff;
static uint64_t g_t0_ns;

static uint8_t g_rx[HOST_BUF];          /* pty -> AVR, pending */
static size_t g_rx_len, g_rx_done;
static uint8_t g_tx[HOST_BUF];          /* AVR -> pty, pending */
static size_t g_tx_len;

static struct {
    uint64_t bytes_in, bytes_out, tx_dropped, sleep_cycles, encoder_edges;
} g_count;

/* Input pins the board drives. simavr re-applies the internal pull-up (level 1) of every
 * input pin whose PORT bit is 1 on each PORTx/DDRx write of that port. The firmware
 * writes PORTC/PORTD only at start-up (all its run-time outputs are on port B), and every
 * driven pin rests at 1 at start (encoders at quadrature phase 11, bumper and fault
 * released), so that re-application never changes a level the model drives. */
static avr_irq_t *port_pin(char port, int bit)
{
    return avr_io_getirq(g_avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
}

struct wheel_sim {
    struct motor_state s;
    avr_cycle_count_t last;
    avr_irq_t *pin_a, *pin_b;
    int left;
};
static struct wheel_sim g_wheels[2];
static int g_fault;

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static double cycles_to_s(avr_cycle_count_t c) { return (double)c / (double)g_avr->frequency; }

/* ---- UART <-> pty ----------------------------------------------------------------------- */

static void feed_uart(void)
{
    while (!g_xoff && g_rx_done < g_rx_len) {
        avr_raise_irq(g_uart_in, g_rx[g_rx_done++]);
        g_count.bytes_in++;
    }
    if (g_rx_done == g_rx_len)
        g_rx_done = g_rx_len = 0;
}

static void read_pty(void)
{
    if (g_rx_len != 0)
        return;                          /* previous chunk still being fed */
    ssize_t r = read(g_master, g_rx, sizeof g_rx);
    if (r > 0) {
        g_rx_len = (size_t)r;
        g_rx_done = 0;
    }
}

static void flush_tx(void)
{
    if (!g_tx_len)
        return;
    ssize_t w = write(g_master, g_tx, g_tx_len);
    if (w < 0) {
        /* nobody reading (pty buffer full): drop, like the firmware's own transmitter */
        g_count.tx_dropped += g_tx_len;
        g_tx_len = 0;
        return;
    }
    memmove(g_tx, g_tx + w, g_tx_len - (size_t)w);
    g_tx_len -= (size_t)w;
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    if (g_tx_len == sizeof g_tx) {
        g_count.tx_dropped++;
        return;
    }
    g_tx[g_tx_len++] = (uint8_t)value;
    g_count.bytes_out++;
}

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    g_xoff = 0;
    feed_uart();
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    g_xoff = 1;
}

/* ---- gyro: an analog yaw-rate sensor on ADC4 (firmware board.h, GYRO_FITTED builds) --------
 * The body yaw rate of the two modelled wheels, r (w_right - w_left) / L (Kobuki: r =
 * 35 mm, L = 230 mm; no slip), as the ADXRS620-class output: 2500 mV + 6 mV per deg/s,
 * clipped to 0..5000 mV, in whole mV. Updated every 1 ms; a firmware without the gyro
 * never reads it. */
#define GYRO_WHEEL_RADIUS_M 0.035
#define GYRO_WHEEL_SEPARATION_M 0.230
#define GYRO_ADC_CHANNEL 4
static avr_irq_t *g_gyro_adc;

static avr_cycle_count_t gyro_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    double yaw = GYRO_WHEEL_RADIUS_M * (g_wheels[1].s.w_rad_s - g_wheels[0].s.w_rad_s)
                 / GYRO_WHEEL_SEPARATION_M;
    double mv = 2500.0 + yaw * (6.0 * 180.0 / M_PI);
    mv = mv < 0.0 ? 0.0 : mv > 5000.0 ? 5000.0 : mv;
    avr_raise_irq(g_gyro_adc, (uint32_t)lround(mv));
    return when + avr_usec_to_cycles(avr, 1000);
}

static avr_cycle_count_t io_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    read_pty();
    feed_uart();
    flush_tx();
    if (g_toggle_fault) {
        g_toggle_fault = 0;
        g_fault = !g_fault;
        avr_raise_irq(port_pin('C', 3), g_fault ? 0 : 1);
    }
    return when + avr_usec_to_cycles(avr, IO_PERIOD_US);
}

/* Real-time pacing: the AVR idles for how_long cycles; wait until the wall clock reaches
 * that simulated time, waking early for pty input (then the idle period is cut short so
 * the byte arrives at the simulated time it arrived on the wall clock). */
static void sleep_hook(avr_t *avr, avr_cycle_count_t how_long)
{
    flush_tx();
    avr_cycle_count_t c0 = avr->cycle;
    double f = (double)avr->frequency;
    uint64_t target_ns = g_t0_ns + (uint64_t)((double)(c0 + how_long) * 1e9 / f);
    for (;;) {
        uint64_t now = mono_ns();
        if (now >= target_ns || g_stop) {
            g_count.sleep_cycles += how_long + 1;
            return;
        }
        uint64_t left = target_ns - now;
        if (left < 50000 && g_rx_len == 0) {
            g_count.sleep_cycles += how_long + 1;
            return;                      /* too short to sleep: catch up on a later one */
        }
        struct timespec ts = {(time_t)(left / 1000000000ull), (long)(left % 1000000000ull)};
        struct pollfd pfd = {g_master, POLLIN, 0};
        int n = ppoll(&pfd, g_rx_len == 0 ? 1 : 0, &ts, NULL);
        if (n > 0 && (pfd.revents & POLLIN)) {
            read_pty();
            feed_uart();
            uint64_t woke = mono_ns();
            double slept = woke > g_t0_ns ? (double)(woke - g_t0_ns) * f / 1e9 - (double)c0 : 0;
            avr_cycle_count_t s = slept <= 0 ? 0 : (avr_cycle_count_t)slept;
            if (s < how_long) {
                avr->cycle -= how_long - s;   /* the caller adds how_long + 1 */
                g_count.sleep_cycles += s + 1;
                return;
            }
        } else if (n < 0 && errno != EINTR) {
            g_count.sleep_cycles += how_long + 1;
            return;
        }
    }
}

/* ---- motors and encoders -------------------------------------------------------------------- */

/* Signed duty from the TB6612FNG inputs: PWM on OC0A/OC0B, IN1/IN2 direction, STBY. */
static double wheel_duty(int left)
{
    uint8_t portb = g_avr->data[REG_PORTB];
    if (!(portb & (1 << 4)))
        return 0.0;                      /* STBY (PB4) low */
    int in1, in2;
    double duty;
    if (left) {
        in1 = (portb >> 3) & 1; in2 = portb & 1; duty = g_avr->data[REG_OCR0A] / 255.0;
    } else {
        in1 = (portb >> 1) & 1; in2 = (portb >> 2) & 1; duty = g_avr->data[REG_OCR0B] / 255.0;
    }
    if (in1 && !in2)
        return duty;
    if (in2 && !in1)
        return -duty;
    return 0.0;                          /* coast (00) or short brake (11): modelled as 0 */
}

static avr_cycle_count_t wheel_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    struct wheel_sim *w = param;
    const struct motor_params *p = &MOTOR_DEFAULTS;
    motor_advance(p, &w->s, wheel_duty(w->left), cycles_to_s(when - w->last));
    w->last = when;
    int64_t target = (int64_t)floor(w->s.theta_rad * p->ticks_per_rad);
    if (target != w->s.count) {
        uint8_t before = encoder_phase_ab(w->s.count);
        w->s.count += target > w->s.count ? 1 : -1;
        uint8_t after = encoder_phase_ab(w->s.count);
        if ((before ^ after) & 2)
            avr_raise_irq(w->pin_a, (after >> 1) & 1);
        if ((before ^ after) & 1)
            avr_raise_irq(w->pin_b, after & 1);
        g_count.encoder_edges++;
    }
    /* next edge: one count at the current speed, 20 us .. 1 ms */
    double rate = fabs(w->s.w_rad_s) * p->ticks_per_rad;
    double dt = rate > 1.0 ? 1.0 / rate : 1e-3;
    if (llabs(target - w->s.count) > 0)
        dt = 20e-6;
    if (dt < 20e-6)
        dt = 20e-6;
    if (dt > 1e-3)
        dt = 1e-3;
    return when + avr_usec_to_cycles(avr, (uint32_t)(dt * 1e6));
}

/* ---- main ----------------------------------------------------------------------------------- */

static void on_signal(int sig)
{
    if (sig == SIGUSR1)
        g_toggle_fault = 1;
    else
        g_stop = 1;
}

static int open_pty(char *name, size_t cap)
{
    char path[128];
    if (openpty(&g_master, &g_slave, path, NULL, NULL) < 0) {
        fprintf(stderr, "emulated-base: cannot create a pty: %s\n", strerror(errno));
        return -1;
    }
    struct termios tio;
    tcgetattr(g_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(g_slave, TCSANOW, &tio);
    fcntl(g_master, F_SETFL, fcntl(g_master, F_GETFL) | O_NONBLOCK);
    /* g_slave stays open: the master never sees EIO / hang-up while no client is attached */
    snprintf(name, cap, "%s", path);
    return 0;
}

/* Print the firmware's link counters (g_proto.stats in its RAM, located by the ELF's
 * symbol table) as "proto_stats name=value ..." on stderr. */
static void report_proto_stats(const elf_firmware_t *fw)
{
    for (uint32_t i = 0; i < fw->symbolcount; i++) {
        const avr_symbol_t *sym = fw->symbol[i];
        if (strcmp(sym->symbol, "g_proto") != 0)
            continue;
        uint32_t at = (sym->addr & 0xFFFFu) + (uint32_t)offsetof(struct proto, stats);
        if (at + sizeof(struct proto_stats) > g_avr->ramend + 1u)
            break;
        struct proto_stats st;
        memcpy(&st, g_avr->data + at, sizeof st);
        fprintf(stderr,
                "emulated-base: proto_stats frames_good=%u crc_errors=%u cobs_errors=%u "
                "short_frames=%u oversized=%u protocol_errors=%u seq_gaps=%u duplicates=%u "
                "refusals=%u commands=%u watchdog_trips=%u tx_dropped=%u\n",
                st.frames_good, st.crc_errors, st.cobs_errors, st.short_frames, st.oversized,
                st.protocol_errors, st.seq_gaps, st.duplicates, st.refusals, st.commands,
                st.watchdog_trips, st.tx_dropped);
        return;
    }
    fprintf(stderr, "emulated-base: proto_stats unavailable (no g_proto symbol)\n");
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *mcu = "atmega328p";
    uint32_t freq = 16000000u;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--mcu") && i + 1 < argc)
            mcu = argv[++i];
        else if (!strcmp(argv[i], "--freq") && i + 1 < argc)
            freq = (uint32_t)strtoul(argv[++i], NULL, 10);
        else if (argv[i][0] != '-' && !elf)
            elf = argv[i];
        else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--mcu NAME] [--freq HZ]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--mcu NAME] [--freq HZ]\n", argv[0]);
        return 2;
    }
    /* simavr's loader and logger print to stdout: keep stdout for the pty line only */
    fflush(stdout);
    int out_fd = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    if (access(elf, R_OK) != 0) {
        fprintf(stderr, "emulated-base: cannot read %s: %s\n", elf, strerror(errno));
        return 2;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "emulated-base: %s is not a loadable AVR ELF\n", elf);
        return 2;
    }
    if (!fw.mmcu[0])
        snprintf(fw.mmcu, sizeof fw.mmcu, "%s", mcu);
    if (!fw.frequency)
        fw.frequency = freq;
    g_avr = avr_make_mcu_by_name(fw.mmcu);
    if (!g_avr) {
        fprintf(stderr, "emulated-base: simavr does not know the MCU %s\n", fw.mmcu);
        return 2;
    }
    avr_init(g_avr);
    avr_load_firmware(g_avr, &fw);
    g_avr->log = LOG_ERROR;

    char name[128];
    if (open_pty(name, sizeof name) != 0)
        return 1;

    uint32_t flags = 0;              /* no stdio echo of UART bytes, no poll-sleep */
    avr_ioctl(g_avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    g_uart_in = avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff_hook, NULL);

    /* inputs at rest: bumper (PC2) and fault (PC3) released (high), encoders at 11 */
    avr_raise_irq(port_pin('C', 2), 1);
    avr_raise_irq(port_pin('C', 3), 1);
    g_wheels[0] = (struct wheel_sim){.left = 1, .pin_a = port_pin('D', 2), .pin_b = port_pin('D', 3)};
    g_wheels[1] = (struct wheel_sim){.left = 0, .pin_a = port_pin('C', 0), .pin_b = port_pin('C', 1)};
    for (int k = 0; k < 2; k++) {
        uint8_t ab = encoder_phase_ab(0);
        avr_raise_irq(g_wheels[k].pin_a, (ab >> 1) & 1);
        avr_raise_irq(g_wheels[k].pin_b, ab & 1);
        avr_cycle_timer_register_usec(g_avr, 1000, wheel_timer, &g_wheels[k]);
    }
    avr_cycle_timer_register_usec(g_avr, IO_PERIOD_US, io_timer, NULL);
    g_avr->vcc = g_avr->avcc = g_avr->aref = 5000;     /* mV: the ADC's AVCC reference */
    g_gyro_adc = avr_io_getirq(g_avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + GYRO_ADC_CHANNEL);
    avr_raise_irq(g_gyro_adc, 2500);
    avr_cycle_timer_register_usec(g_avr, 1000, gyro_timer, NULL);
    g_avr->sleep = sleep_hook;

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    dprintf(out_fd, "%s\n", name);
    close(out_fd);

    g_t0_ns = mono_ns();
    int state = cpu_Running;
    while (!g_stop) {
        state = avr_run(g_avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
    }
    double sim_s = cycles_to_s(g_avr->cycle);
    double busy = g_avr->cycle ? 1.0 - (double)g_count.sleep_cycles / (double)g_avr->cycle : 0;
    fprintf(stderr,
            "emulated-base: sim_s=%.3f wall_s=%.3f cpu_fraction=%.4f bytes_in=%llu "
            "bytes_out=%llu tx_dropped=%llu encoder_edges=%llu left_ticks=%lld "
            "right_ticks=%lld state=%d\n",
            sim_s, (double)(mono_ns() - g_t0_ns) / 1e9, busy,
            (unsigned long long)g_count.bytes_in, (unsigned long long)g_count.bytes_out,
            (unsigned long long)g_count.tx_dropped, (unsigned long long)g_count.encoder_edges,
            (long long)g_wheels[0].s.count, (long long)g_wheels[1].s.count, state);
    report_proto_stats(&fw);
    close(g_master);
    close(g_slave);
    if (state == cpu_Crashed) {
        fprintf(stderr, "emulated-base: the firmware crashed\n");
        return 1;
    }
    return 0;
}
