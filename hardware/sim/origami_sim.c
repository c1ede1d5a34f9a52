/* origami_sim.c -- the rig's firmware on a simulated ATmega328P or ATmega2560 (simavr).
 *
 * Runs the firmware ELF built by `make -C hardware/firmware [BOARD=mega]` at 16 MHz and
 * wires the simulated chip to the outside world, with the pins of the board's table in
 * ../firmware/origami_rig/boards.h (--board uno, the default, or mega; n channels:
 * 3 on the Uno, 6 on the Mega):
 *
 *   UART0      a pseudo-terminal (simavr's uart_pty); the host driver opens it like the
 *              board's USB port. Its path is on the `ready` line.
 *   A0..       millivolts from the `adc` command (the plant's bridge outputs).
 *   limits     the travel-limit switches (Uno A3..A5, Mega A8..A13), from `limit`.
 *   motors     the TB6612FNG inputs (PWM duty measured on the pin, IN1, IN2, STBY),
 *              reported as `motor` / `stby` lines when they change.
 *
 * Control is one line per command on stdin, one line per report on stdout (simavr's own
 * messages go to stderr). Times T are board time in microseconds (cycles / 16).
 *
 *   start             run (the harness starts paused with --paused)
 *   adc MV1 .. MVn    analog inputs A0 .. A(n-1) [mV] (fewer: the first ones)
 *   limit K 0|1       1 closes limit switch K (1..n), pulling its pin to GND
 *   pace F            run at F x wall-clock speed; 0 = as fast as the host allows
 *   sync US           every US microseconds of board time print `sync ...` and wait
 *                     for `go` (lock step with a plant); 0 turns it off
 *   go                continue after `sync`
 *   state             print `state ...` now
 *   reset             an external reset (the Uno's auto-reset on DTR, the reset button):
 *                     MCUSR gets EXTRF, the chip boots again (into Optiboot with --bootloader)
 *   flash [ADDR N]    print N bytes of flash from byte address ADDR (default: all of it)
 *   quit              (also on end of input)
 *
 *   ready PTY N                         N = the board's channels
 *   motor T K DUTY IN1 IN2              K = 1..n, DUTY in [0, 1] measured on the PWM pin
 *   stby T LEVEL
 *   state T D1 A1 B1 .. Dn An Bn STBY   (D = duty, A = IN1, B = IN2)
 *   sync T ...                          same fields as state
 *   reset T CAUSE                       the chip was reset: external or watchdog
 *   flash ADDR HEX                      the bytes asked for, two hex digits each
 *   error MESSAGE
 *
 * With --bootloader HEX (the Uno's Optiboot, optiboot_atmega328.hex from arduino-core-avr)
 * the hex is loaded where it says (0x7E00) and the chip starts there, as an Uno's BOOTRST
 * fuse makes it: Optiboot waits for STK500v1 after an external reset (EXTRF, also set at
 * start: the auto-reset of the host opening the port) and jumps to the application after
 * any other. The application is the ELF, or with --erased none (0xFF: the chip comes back
 * to the bootloader, like a new board). Optiboot's own watchdog reset after programming
 * boots what it wrote.
 *
 * Build: make -C hardware/sim   (needs libsimavr-dev, libsimavrparts1)
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_adc.h>
#include <avr_ioport.h>
#include <avr_timer.h>
#include <avr_uart.h>
#include <parts/uart_pty.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_hex.h>

/* The boards' pin maps, shared with the sketch. */
#include "../firmware/origami_rig/boards.h"
#define MAX_MOTORS ORIGAMI_BOARD_MAX_CHANNELS
#define SERVICE_HZ 1000      /* commands, pacing and PWM time-outs every 1 ms of board time */
#define PWM_STALE_S 0.004    /* no edge for this long: the pin holds a constant level */
#define DUTY_STEP (1.0 / 256) /* one step of the 8-bit PWM */

static avr_t *avr;
static const origami_board_t *board = &ORIGAMI_BOARD_UNO;
static int n_motors;         /* the board's channels */
static FILE *out;            /* the report stream (the original stdout) */
static uart_pty_t pty;
static uint32_t vref_mv = 5000;

/* ------------------------------------------------------------------ reports */

static uint64_t board_us(void) { return avr->cycle * 1000000ULL / avr->frequency; }

static void report(const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vfprintf(out, fmt, ap);
  va_end(ap);
  fputc('\n', out);
  fflush(out);
}

/* ------------------------------------------------------------------ motor pins */

/* One digital pin: port letter and bit (boards.h gives its Arduino number too). */
typedef struct { char port; uint8_t bit; } pin_t;

static pin_t pin_of(origami_pin_t p) { return (pin_t){p.port, p.bit}; }

/* TCCRnA of timer n in data space (the same on the ATmega328P and the ATmega2560) and
 * the COMnx1 bit of compare unit x: set, the timer drives the pin; clear, PORT does. */
static uint16_t tccra_of(char timer) {
  switch (timer) {
    case '0': return 0x44;
    case '1': return 0x80;
    case '2': return 0xB0;
    case '3': return 0x90;
    case '4': return 0xA0;
    case '5': return 0x120;
  }
  return 0;
}
static const uint8_t COM1_BIT[3] = {1 << 7, 1 << 5, 1 << 3}; /* COMnA1, COMnB1, COMnC1 */

#define PWM_PIN(k) pin_of(board->ch[k].pwm)
#define IN1_PIN(k) pin_of(board->ch[k].in1)
#define IN2_PIN(k) pin_of(board->ch[k].in2)
#define LIMIT_PIN(k) pin_of(board->ch[k].limit)

typedef struct {
  int level;                  /* the PWM pin now */
  avr_cycle_count_t rise, fall, last_edge;
  int have_rise, have_fall;
  double candidate;           /* duty of the last full period */
  double duty;                /* last reported */
  int in1, in2;
} motor_t;

static motor_t motor[MAX_MOTORS];
static int stby = -1;
static uint8_t limit_closed;  /* bit k: switch k+1 closed */

static void report_motor(int k) {
  report("motor %llu %d %.5f %d %d", (unsigned long long)board_us(), k + 1, motor[k].duty,
         motor[k].in1, motor[k].in2);
}

/* Report a new duty; the measurement jitters by a cycle or two of the 16384 in a
 * period, so only a change of more than half an 8-bit PWM step counts. */
static void set_duty(int k, double d) {
  if (fabs(d - motor[k].duty) <= DUTY_STEP / 2) return;
  motor[k].duty = d;
  report_motor(k);
}

/* An edge from the timer on PWM pin k: a full period (rise to rise) gives the duty; it
 * is reported once two periods in a row agree, so a period cut short by a new command
 * is never reported. */
static void pwm_edge(int k, int v) {
  motor_t *m = &motor[k];
  v = v ? 1 : 0;
  if (v == m->level) return;
  avr_cycle_count_t now = avr->cycle;
  if (v) {
    if (m->have_rise && m->have_fall && m->fall > m->rise) {
      double d = (double)(m->fall - m->rise) / (double)(now - m->rise);
      if (fabs(d - m->candidate) <= DUTY_STEP / 4) set_duty(k, d);
      m->candidate = d;
    }
    m->rise = now;
    m->have_rise = 1;
  } else {
    m->fall = now;
    m->have_fall = 1;
  }
  m->level = v;
  m->last_edge = now;
}

/* PWM pin k held at a constant level v. */
static void pwm_constant(int k, int v) {
  motor_t *m = &motor[k];
  m->level = v;
  m->have_rise = m->have_fall = 0;
  m->candidate = -1;
  m->last_edge = avr->cycle;
  set_duty(k, v);
}

/* Does the timer drive PWM pin k (COMnx1 set), or the PORT register? */
static int timer_owns_pin(int k) {
  const origami_channel_pins_t *c = &board->ch[k];
  return (avr->data[tccra_of(c->timer)] & COM1_BIT[c->comp]) != 0;
}

static void on_pwm_timer(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  int k = (int)(intptr_t)param;
  if (timer_owns_pin(k)) pwm_edge(k, value & 1);
}

/* Every write to a PWM pin's PORT (made unfiltered below): analogWrite(pin, 0 or 255)
 * disconnects the timer, then writes the level into PORT. */
static void on_port_write(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  char port = (char)(intptr_t)param;
  for (int k = 0; k < n_motors; k++)
    if (PWM_PIN(k).port == port && !timer_owns_pin(k))
      pwm_constant(k, (value >> PWM_PIN(k).bit) & 1);
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  int k = (int)(intptr_t)param & 0xFF;
  int which = (int)(intptr_t)param >> 8;
  int *slot = which ? &motor[k].in2 : &motor[k].in1;
  int v = value & 1;
  if (v == *slot) return;
  *slot = v;
  report_motor(k);
}

static void on_stby(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  int v = value & 1;
  if (v == stby) return;
  stby = v;
  report("stby %llu %d", (unsigned long long)board_us(), v);
}

/* A PWM pin without edges for a while holds its level: duty 0 or 1. */
static void pwm_timeouts(void) {
  avr_cycle_count_t stale = (avr_cycle_count_t)(PWM_STALE_S * avr->frequency);
  for (int k = 0; k < n_motors; k++) {
    motor_t *m = &motor[k];
    if (avr->cycle - m->last_edge > stale) pwm_constant(k, m->level);
  }
}

static avr_irq_t *port_irq(pin_t p) {
  return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.port), p.bit);
}

static void connect_motor_pins(void) {
  for (int k = 0; k < n_motors; k++) {
    memset(&motor[k], 0, sizeof motor[k]);
    motor[k].candidate = -1;
    avr_irq_t *t = avr_io_getirq(avr, AVR_IOCTL_TIMER_GETIRQ(board->ch[k].timer),
                                 TIMER_IRQ_OUT_COMP + board->ch[k].comp);
    avr_irq_register_notify(t, on_pwm_timer, (void *)(intptr_t)k);
    avr_irq_register_notify(port_irq(IN1_PIN(k)), on_dir, (void *)(intptr_t)k);
    avr_irq_register_notify(port_irq(IN2_PIN(k)), on_dir, (void *)(intptr_t)(k | 1 << 8));
  }
  avr_irq_register_notify(port_irq(pin_of(board->stby)), on_stby, NULL);
  for (int k = 0; k < n_motors; k++) { /* each PWM pin's port, once */
    char port = PWM_PIN(k).port;
    int seen = 0;
    for (int i = 0; i < k; i++) seen |= PWM_PIN(i).port == port;
    if (seen) continue;
    avr_irq_t *w = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), IOPORT_IRQ_REG_PORT);
    w->flags &= ~IRQ_FLAG_FILTERED;
    avr_irq_register_notify(w, on_port_write, (void *)(intptr_t)port);
  }
}

/* ------------------------------------------------------------------ inputs */

/* simavr 1.6 converts as mV * 1023 / Vref; the ATmega328P datasheet (sec. 24.7) and the
 * ATmega2560's (sec. 26.7) say floor(Vin * 1024 / Vref), clipped to 1023. Hand simavr
 * the value that makes it return the datasheet's count. */
static double adc_mv[MAX_MOTORS]; /* what the plant last put on A0.., restored after a reset */

static void set_adc(int ch, double mv) {
  adc_mv[ch] = mv;
  double c = floor(mv * 1024.0 / vref_mv);
  uint32_t counts = c < 0 ? 0 : c > 1023 ? 1023 : (uint32_t)c;
  uint32_t sim_mv = (counts * vref_mv + 1022) / 1023;
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch), sim_mv);
}

/* A closed switch pulls its pin to GND; an open one leaves it to the internal pull-up. */
static void set_limits(void) {
  for (int k = 0; k < n_motors; k++) { /* each limit pin's port, once */
    char port = LIMIT_PIN(k).port;
    int seen = 0;
    for (int i = 0; i < k; i++) seen |= LIMIT_PIN(i).port == port;
    if (seen) continue;
    avr_ioport_external_t ext = {.name = port, .mask = 0, .value = 0};
    for (int i = 0; i < n_motors; i++)
      if (LIMIT_PIN(i).port == port && (limit_closed & (1 << i)))
        ext.mask |= 1 << LIMIT_PIN(i).bit;
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
  }
  for (int k = 0; k < n_motors; k++)
    avr_raise_irq(port_irq(LIMIT_PIN(k)), (limit_closed & (1 << k)) ? 0 : 1);
}

/* ------------------------------------------------------------------ pacing */

static double pace;           /* 0: free running */
static double wall0;          /* wall clock [s] when board time was board0 */
static uint64_t board0;

static double wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void pace_rebase(void) {
  wall0 = wall_now();
  board0 = board_us();
}

static void pace_wait(void) {
  if (pace <= 0) return;
  double target = wall0 + (board_us() - board0) * 1e-6 / pace;
  double ahead = target - wall_now();
  if (ahead > 0) {
    struct timespec ts = {(time_t)ahead, (long)((ahead - (time_t)ahead) * 1e9)};
    nanosleep(&ts, NULL);
  } else if (ahead < -0.1) {
    pace_rebase();  /* the host is too slow for this pace: do not race to catch up */
  }
}

/* ------------------------------------------------------------------ commands */

static int running;           /* 0 while --paused and before `start` */
static int quitting;
static int reset_pending;
static int waiting_go;
static uint64_t sync_us, next_sync_us;

/* Print flash bytes [addr, addr + n) as hex. */
static void dump_flash(uint32_t addr, uint32_t n) {
  uint32_t size = avr->flashend + 1;
  if (addr > size || n > size - addr) {
    report("error flash %lu %lu is outside the %lu bytes of flash", (unsigned long)addr,
           (unsigned long)n, (unsigned long)size);
    return;
  }
  static const char digits[] = "0123456789abcdef";
  char *line = malloc(2 * (size_t)n + 1);
  if (!line) return;
  for (uint32_t i = 0; i < n; i++) {
    line[2 * i] = digits[avr->flash[addr + i] >> 4];
    line[2 * i + 1] = digits[avr->flash[addr + i] & 15];
  }
  line[2 * n] = 0;
  report("flash %lu %s", (unsigned long)addr, line);
  free(line);
}

static void report_state(const char *tag) {
  char buf[256];
  int n = snprintf(buf, sizeof buf, "%s %llu", tag, (unsigned long long)board_us());
  for (int k = 0; k < n_motors; k++)
    n += snprintf(buf + n, sizeof buf - n, " %.5f %d %d", motor[k].duty, motor[k].in1,
                  motor[k].in2);
  snprintf(buf + n, sizeof buf - n, " %d", stby < 0 ? 0 : stby);
  report("%s", buf);
}

static void command(char *line) {
  char word[16] = "";
  double a;
  int k, v;
  if (sscanf(line, "%15s", word) != 1) return;
  if (!strcmp(word, "adc")) {
    char *p = line + 3, *end;
    double mv[MAX_MOTORS];
    int n = 0;
    for (; n < n_motors; n++, p = end) {
      mv[n] = strtod(p, &end);
      if (end == p) break;
    }
    while (*p == ' ' || *p == '\t') p++;
    if (n == 0 || *p) {
      report("error adc takes 1 to %d millivolts: %s", n_motors, line);
      return;
    }
    for (int ch = 0; ch < n; ch++) set_adc(ch, mv[ch]);
  } else if (!strcmp(word, "limit") && sscanf(line, "%*s %d %d", &k, &v) == 2 && k >= 1 &&
             k <= n_motors) {
    limit_closed = v ? (limit_closed | 1 << (k - 1)) : (limit_closed & ~(1 << (k - 1)));
    set_limits();
  } else if (!strcmp(word, "pace") && sscanf(line, "%*s %lf", &a) == 1 && a >= 0) {
    pace = a;
    pace_rebase();
  } else if (!strcmp(word, "sync") && sscanf(line, "%*s %lf", &a) == 1 && a >= 0) {
    sync_us = (uint64_t)a;
    next_sync_us = board_us() + sync_us;
  } else if (!strcmp(word, "go")) {
    waiting_go = 0;
  } else if (!strcmp(word, "start")) {
    running = 1;
    pace_rebase();
  } else if (!strcmp(word, "state")) {
    report_state("state");
  } else if (!strcmp(word, "reset")) {
    reset_pending = 1; /* not here: this runs inside a cycle timer that avr_reset clears */
  } else if (!strcmp(word, "flash")) {
    unsigned long addr = 0, n = avr->flashend + 1;
    int got = sscanf(line, "%*s %lu %lu", &addr, &n);
    if (got == 1) n = avr->flashend + 1 - addr;
    dump_flash(addr, n);
  } else if (!strcmp(word, "quit")) {
    quitting = 1;
  } else {
    report("error unknown or malformed command: %s", line);
  }
}

static char inbuf[4096];
static size_t inlen;

/* Read what stdin has (waiting up to timeout_ms) and run every complete line. */
static void read_commands(int timeout_ms) {
  struct pollfd pfd = {.fd = 0, .events = POLLIN};
  if (poll(&pfd, 1, timeout_ms) <= 0) return;
  ssize_t r = read(0, inbuf + inlen, sizeof inbuf - 1 - inlen);
  if (r <= 0) {
    quitting = 1;  /* the host went away */
    return;
  }
  inlen += r;
  char *start = inbuf, *nl;
  while ((nl = memchr(start, '\n', inbuf + inlen - start))) {
    *nl = 0;
    command(start);
    start = nl + 1;
  }
  inlen -= start - inbuf;
  memmove(inbuf, start, inlen);
  if (inlen == sizeof inbuf - 1) inlen = 0;  /* an absurdly long line: drop it */
}

/* Wait (wall time) while the host drains what the chip sent: simavr's pty bridge has
 * a 512-byte buffer and drops bytes when it overflows, which the real USB link does
 * not. Give up after 1 s without progress (nobody is reading the port): a host slowed
 * by a loaded machine stalls for tens of milliseconds, and must not lose bytes for it. */
static uint16_t uart_backlog(void) {
  const uint16_t size = sizeof pty.pty.in.buffer; /* a power of two: 512 */
  return (pty.pty.in.write + size - pty.pty.in.read) & (size - 1);
}

static void drain_uart(void) {
  uint16_t level = uart_backlog(), last = level;
  double since = wall_now();
  while (level > 256) {
    struct timespec ts = {0, 100000};
    nanosleep(&ts, NULL);
    level = uart_backlog();
    if (level < last) {
      last = level;
      since = wall_now();
    } else if (wall_now() - since > 1.0) {
      break;
    }
  }
}

/* Every 1 ms of board time. */
static avr_cycle_count_t service(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  drain_uart();
  read_commands(0);
  pwm_timeouts();
  if (sync_us && board_us() >= next_sync_us) {
    next_sync_us += sync_us;
    report_state("sync");
    waiting_go = 1;
    while (waiting_go && !quitting) read_commands(-1);
    /* no pace_rebase() here: the plant's turn is wall time that passes as on the bench,
     * and pace_wait() rebases only once the chip falls 0.1 s behind */
  }
  pace_wait();
  return when + avr->frequency / SERVICE_HZ;
}

/* Every reset of the chip, whoever asks for it: simavr clears the registers, the pending
 * interrupts and every cycle timer, so the harness puts back its own timer and what the
 * world outside the chip holds on its pins. Its watchdog resets the chip inside avr_run
 * (Optiboot after programming, a hung sketch): avr->reset, chained below, marks it. */
#define MCUSR_ADDR 0x54      /* MCUSR in data space (I/O 0x34) */
#define EXTRF_BIT (1 << 1)
#define WDRF_BIT (1 << 3)
static void (*core_reset)(avr_t *);
static int chip_was_reset;

static void on_core_reset(avr_t *a) {
  if (core_reset) core_reset(a);
  chip_was_reset = 1;
}

static void after_reset(const char *cause) {
  for (int k = 0; k < n_motors; k++) {
    motor[k].have_rise = motor[k].have_fall = 0;
    motor[k].candidate = -1;
    motor[k].last_edge = avr->cycle;
  }
  /* avr_reset zeroed PINC, but simavr drops an IRQ that repeats the pin's last value:
   * mark the limit pins unset so that the open switches' high levels get through. */
  for (int k = 0; k < n_motors; k++) port_irq(LIMIT_PIN(k))->flags |= IRQ_FLAG_INIT;
  set_limits();
  for (int ch = 0; ch < n_motors; ch++) set_adc(ch, adc_mv[ch]);
  if (sync_us) next_sync_us = board_us() + sync_us;
  avr_cycle_timer_register(avr, avr->frequency / SERVICE_HZ, service, NULL);
  pace_rebase();
  report("reset %llu %s", (unsigned long long)board_us(), cause);
}

/* The RESET pin pulled low and released (the Uno's auto-reset, the button). */
static void reset_chip(void) {
  avr_reset(avr);
  avr->data[MCUSR_ADDR] |= EXTRF_BIT;
}

/* Load an Intel-hex bootloader into flash, record after record as a programmer writes
 * them; return its lowest byte address, or -1.
 *
 * Debian's optiboot_atmega328.hex (Optiboot 4.4 rebuilt with gcc-avr 5.4) is 532 bytes
 * at 0x7E00: its last 20 (the end of watchdogConfig, and appStart) lie past the 32 KB,
 * and its version word at 0x7FFE, written last, lands on watchdogConfig's first store
 * (the WDCE write that opens the watchdog's timed sequence). The harness gives the flash
 * array room for the overhang, which simavr runs in place; it wraps relative calls at
 * 0x8000 as the chip does, so `rcall appStart` lands on 0x0004, the application's INT0
 * vector, which in a sketch is `jmp __bad_interrupt` -> `jmp 0`: the sketch starts and
 * turns the watchdog off itself. simavr 1.6 keeps Optiboot's 1 s timeout despite the
 * lost WDCE store; an erased chip, whose watchdog appStart never turns off, goes through
 * 16 ms watchdog resets outside a programming session. A real ATmega328P would wrap at
 * 0x8000: never burn this hex onto a board (the Arduino IDE's own 500-byte build of the
 * same source fits). */
static long load_bootloader(const char *path) {
  ihex_chunk_p chunk = NULL;
  int n = read_ihex_chunks(path, &chunk);  /* warns (stderr) about record type 03 */
  if (n <= 0) return -1;
  uint32_t end = avr->flashend + 1, size = end;
  for (int i = 0; i < n; i++)
    if (chunk[i].baseaddr + chunk[i].size > end) end = chunk[i].baseaddr + chunk[i].size;
  if (end > size) {
    fprintf(stderr, "origami_sim: %s runs to 0x%x, past the flash (0x%x): run in place\n",
            path, end, size);
    uint8_t *grown = realloc(avr->flash, end + 4);
    if (!grown) return -1;
    avr->flash = grown;
    memset(avr->flash + size, 0xff, end + 4 - size);
  }
  long start = -1;
  for (int i = 0; i < n; i++) {
    memcpy(avr->flash + chunk[i].baseaddr, chunk[i].data, chunk[i].size);
    if (start < 0 || chunk[i].baseaddr < (uint32_t)start) start = chunk[i].baseaddr;
  }
  free_ihex_chunks(chunk);
  return start;
}

/* ------------------------------------------------------------------ main */

static void usage(const char *argv0) {
  fprintf(stderr,
          "usage: %s [--board uno|mega] [--mcu NAME] [--freq HZ] [--vref MV] [--pace F] [--paused] "
          "[--bootloader OPTIBOOT.hex [--erased]] FIRMWARE.elf\n"
          "       (with --erased no FIRMWARE.elf: the application flash stays 0xFF)\n",
          argv0);
  exit(2);
}

/* simavr logs to stdout; keep stdout for reports. */
static void log_to_stderr(avr_t *a, const int level, const char *fmt, va_list ap) {
  if (!a || level <= a->log) vfprintf(stderr, fmt, ap);
}

int main(int argc, char **argv) {
  const char *mcu = NULL, *elf = NULL, *bootloader = NULL;
  uint32_t freq = 16000000;
  int paused = 0, erased = 0;
  for (int i = 1; i < argc; i++) {
    if (!strcmp(argv[i], "--mcu") && i + 1 < argc) mcu = argv[++i];
    else if (!strcmp(argv[i], "--board") && i + 1 < argc) {
      const char *name = argv[++i];
      if (!strcmp(name, "mega")) board = &ORIGAMI_BOARD_MEGA;
      else if (strcmp(name, "uno")) usage(argv[0]);
    }
    else if (!strcmp(argv[i], "--freq") && i + 1 < argc) freq = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--vref") && i + 1 < argc) vref_mv = strtoul(argv[++i], NULL, 10);
    else if (!strcmp(argv[i], "--pace") && i + 1 < argc) pace = atof(argv[++i]);
    else if (!strcmp(argv[i], "--paused")) paused = 1;
    else if (!strcmp(argv[i], "--bootloader") && i + 1 < argc) bootloader = argv[++i];
    else if (!strcmp(argv[i], "--erased")) erased = 1;
    else if (argv[i][0] == '-') usage(argv[0]);
    else elf = argv[i];
  }
  if (erased ? (elf || !bootloader) : !elf) usage(argv[0]);
  if (!mcu) mcu = board->mcu;
  n_motors = board->n_channels;

  /* Reports on the original stdout; everything simavr prints goes to stderr. */
  out = fdopen(dup(1), "w");
  dup2(2, 1);
  avr_global_logger_set(log_to_stderr);

  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf && elf_read_firmware(elf, &fw) != 0) {
    report("error cannot read firmware %s", elf);
    return 1;
  }
  avr = avr_make_mcu_by_name(mcu);
  if (!avr) {
    report("error unknown mcu %s", mcu);
    return 1;
  }
  avr_init(avr);
  avr->log = LOG_ERROR;
  fw.frequency = freq;
  strncpy(fw.mmcu, mcu, sizeof fw.mmcu - 1);
  if (elf) avr_load_firmware(avr, &fw);
  if (bootloader) {
    long boot = load_bootloader(bootloader);
    if (boot < 0) {
      report("error cannot load the bootloader %s into flash", bootloader);
      return 1;
    }
    /* the BOOTRST fuse: reset into the boot section; code runs anywhere in flash */
    avr->reset_pc = avr->pc = (avr_flashaddr_t)boot;
    avr->codeend = avr->flashend;
    avr->data[MCUSR_ADDR] |= EXTRF_BIT;  /* the auto-reset as the host opens the port */
  }
  core_reset = avr->reset;
  avr->reset = on_core_reset;
  avr->frequency = freq;
  avr->vcc = avr->avcc = avr->aref = vref_mv;

  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  /* The Arduino core never polls UCSR0A in a loop: no need for simavr's 1 us naps. */
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~AVR_UART_FLAG_POLL_SLEEP;
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  /* Keep the terminal side raw and open: no echo of the firmware's bytes back into it
   * before the host opens the port, and no hang-up when the host closes it. */
  int slave = open(pty.pty.slavename, O_RDWR | O_NOCTTY);
  if (slave >= 0) {
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
  }

  connect_motor_pins();
  set_limits();
  for (int ch = 0; ch < n_motors; ch++) set_adc(ch, 0);
  avr_cycle_timer_register(avr, avr->frequency / SERVICE_HZ, service, NULL);

  report("ready %s %d", pty.pty.slavename, n_motors);
  running = !paused;
  while (!running && !quitting) read_commands(-1);
  pace_rebase();
  while (!quitting) {
    int state = avr_run(avr);
    const char *cause = avr->data[MCUSR_ADDR] & WDRF_BIT ? "watchdog" : "other";
    if (reset_pending) {
      reset_pending = 0;
      reset_chip();
      cause = "external";
    }
    if (chip_was_reset) {
      chip_was_reset = 0;
      after_reset(cause);
      continue;
    }
    if (state == cpu_Done || state == cpu_Crashed) {
      report("error the simulated chip stopped (state %d)", state);
      break;
    }
  }
  uart_pty_stop(&pty);
  if (slave >= 0) close(slave);
  return 0;
}
