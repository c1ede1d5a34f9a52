/* origami_rig.ino -- firmware of the proprioceptive origami manipulator's rig.
 *
 * Arduino Uno (ATmega328P, 16 MHz; one module, 3 tendons) or Arduino Mega 2560
 * (ATmega2560, 16 MHz; two modules, 6 tendons): the pins are boards.h's. Speaks the binary wire protocol of protocol.h
 * (generated from origami_lab/rig/wire.py -- never edit it by hand):
 *
 *   - HELLO at boot and on GET_HELLO;
 *   - STREAM: Timer1 ticks at the requested rate; each tick starts an interrupt-driven
 *     conversion of A0 .. A(n-1) (the Wheatstone bridges) and stamps it with
 *     micros(); the main loop sends the finished reading as one SAMPLE frame;
 *   - SET_MOTORS: signed duty per motor on TB6612FNG dual H-bridges (pin table in
 *     boards.h and hardware/wiring.md);
 *   - PING -> PONG, STOP_ALL, ERROR for every refused frame;
 *   - a 500 ms command watchdog: no accepted frame for ORIGAMI_WATCHDOG_MS stops every
 *     motor and puts the drivers in standby (FLAG_WATCHDOG until the next SET_MOTORS);
 *   - travel limits: one input per tendon (Uno A3..A5, Mega A8..A13) with two end-stop switches in
 *     parallel to GND, one at each end of its travel. While it is closed FLAG_LIMIT_n
 *     is up and the motor may only move away from the end it ran into. Which end that
 *     was is kept in EEPROM, so that a board reset while a tendon sits at its pulled-in
 *     stop (the auto-reset of every port opening, a brown-out) does not let the motor
 *     pull on into it. A switch that closes while its motor is stopped (it coasts) is
 *     taken as the end the motor last moved toward; before any move since boot, as the
 *     end on record; with none on record, as home;
 *   - the AVR's hardware watchdog resets the board if the loop ever hangs.
 *
 * Build: make -C hardware/firmware            (BAUD=1000000 for the fast link,
 *                                               BOARD=mega for the Mega 2560)
 */
#include <avr/eeprom.h>
#include <avr/wdt.h>
#include <string.h>

#include "boards.h" /* before protocol.h: the board sets the channel count */
#include "framing.h"
#include "protocol.h"

#ifndef ORIGAMI_BAUD
#define ORIGAMI_BAUD 115200UL
#endif

#define FW_NAME "origami_rig"
#define FW_MAJOR 0
#define FW_MINOR 1
#define FW_PATCH 0

/* The channel count is protocol.h's ORIGAMI_N_CHANNELS (HELLO declares it): by default
 * every channel the board has pins for (boards.h), 3 on the Uno and 6 on the Mega. */
#define N_CH ORIGAMI_N_CHANNELS
#if N_CH > ORIGAMI_BOARD_CHANNELS
#error "ORIGAMI_N_CHANNELS exceeds the channels this board has pins for (boards.h)"
#endif
#define ADC_BITS 10
#define ADC_REF_MV 5000 /* AVcc */
/* The readout circuit behind A0..A2, declared in HELLO so that the host turns counts into
 * ohms with the right chain: CHAIN_PAPER (the paper's bridge into the ADC) or
 * CHAIN_AMPLIFIED (hardware/bridge.md). Build with -DORIGAMI_CHAIN=CHAIN_AMPLIFIED. */
#ifndef ORIGAMI_CHAIN
#define ORIGAMI_CHAIN CHAIN_PAPER
#endif
#define RATE_MIN_HZ 1
/* A SAMPLE frame of 3 channels is 26 bytes = 260 bit times: 443 frames/s fill 115,200
 * baud. At 1,000,000 baud the CPU is the limit (the UART's
 * interrupt every 10 us, CRC and COBS): about 1,937/s on the simulated chip. The limits
 * leave room for the host's commands and the PONGs (benchmarks/firmware.py). A frame
 * of n channels is 14 + 4n bytes: the limits scale by 26 / (14 + 4n), rounded down to
 * 10 Hz (6 channels: 270 Hz and 1,020 Hz; origami_lab.rig.firmware_model.rate_max_hz). */
#ifndef RATE_MAX_HZ /* benchmarks/firmware.py builds with a higher one to find the limit */
#if ORIGAMI_BAUD >= 500000UL
#define RATE_MAX_3CH_HZ 1500UL
#else
#define RATE_MAX_3CH_HZ 400UL
#endif
#define RATE_MAX_HZ ((uint16_t)(RATE_MAX_3CH_HZ * 26 / (14 + 4 * N_CH) / 10 * 10))
#endif

/* Pins: boards.h (hardware/wiring.md), whose tables are in flash. Timer1 is the sample
 * clock, so its pins serve as plain outputs at most. */
#define PIN_PWM(k) pgm_read_byte(&ORIGAMI_BOARD.ch[k].pwm.pin)
#define PIN_IN1(k) pgm_read_byte(&ORIGAMI_BOARD.ch[k].in1.pin)
#define PIN_IN2(k) pgm_read_byte(&ORIGAMI_BOARD.ch[k].in2.pin)
#define PIN_LIMIT(k) pgm_read_byte(&ORIGAMI_BOARD.ch[k].limit.pin)
#define PIN_STBY pgm_read_byte(&ORIGAMI_BOARD.stby.pin)
static const uint8_t PIN_LED = LED_BUILTIN;      /* on while streaming */

/* ---------------------------------------------------------------- sampling (ISRs) */

static volatile uint16_t adc_acc[N_CH];  /* the conversion in progress */
static volatile uint8_t adc_ch;          /* its channel; N_CH when idle */
static volatile uint32_t adc_t_us;       /* time stamp of the tick that started it */
static volatile uint16_t ready_counts[N_CH];
static volatile uint32_t ready_t_us;
static volatile bool ready;              /* a finished reading waits for the loop */
static volatile bool overrun;            /* a tick or a reading was lost */

ISR(TIMER1_COMPA_vect) {
  if (adc_ch < N_CH) {  /* the last conversions are not done yet */
    overrun = true;
    return;
  }
  adc_t_us = micros();
  adc_ch = 0;
  ADMUX = _BV(REFS0);  /* AVcc reference, channel 0 */
  ADCSRA |= _BV(ADSC) | _BV(ADIE);
}

ISR(ADC_vect) {
  adc_acc[adc_ch] = ADC;
  if (++adc_ch < N_CH) {
    ADMUX = _BV(REFS0) | adc_ch;
    ADCSRA |= _BV(ADSC);
    return;
  }
  if (ready) overrun = true;  /* the loop has not sent the previous one */
  for (uint8_t k = 0; k < N_CH; k++) ready_counts[k] = adc_acc[k];
  ready_t_us = adc_t_us;
  ready = true;
}

/* Start Timer1 in CTC mode at rate_hz, with the smallest prescaler that fits. */
static void sample_clock_start(uint16_t rate_hz) {
  static const uint16_t prescalers[] = {1, 8, 64, 256, 1024};
  uint8_t cs = 1;
  uint32_t top = 0;
  for (; cs <= 5; cs++) {
    top = (F_CPU / prescalers[cs - 1] + rate_hz / 2) / rate_hz;
    if (top <= 65536UL) break;
  }
  noInterrupts();
  TCCR1A = 0;
  TCCR1B = 0;
  TCNT1 = 0;
  OCR1A = (uint16_t)(top - 1);
  TIFR1 = _BV(OCF1A);
  TIMSK1 = _BV(OCIE1A);
  TCCR1B = _BV(WGM12) | cs;
  interrupts();
}

static void sample_clock_stop(void) {
  TIMSK1 = 0;
  TCCR1B = 0;
  ready = false;
}

/* ---------------------------------------------------------------- sending frames */

static uint16_t tx_seq;

/* Frame payload = header + body + crc, COBS-encode it and queue it for the UART.
 * With wait = false the frame is dropped (returns false) when the TX buffer is full. */
static bool send_frame(uint8_t type, const void *body, uint8_t body_size, bool wait) {
  uint8_t payload[ORIGAMI_MAX_PAYLOAD];
  uint8_t wire[ORIGAMI_MAX_PAYLOAD + 2];
  origami_header_t head = {ORIGAMI_PROTOCOL_VERSION, type, tx_seq};
  uint8_t n = sizeof head;
  memcpy(payload, &head, n);
  memcpy(payload + n, body, body_size);
  n += body_size;
  uint16_t crc = origami_crc16(payload, n);
  payload[n++] = crc & 0xFF;
  payload[n++] = crc >> 8;
  uint8_t len = cobs_encode(payload, n, wire);
  wire[len++] = 0;
  if (!wait && Serial.availableForWrite() < len) return false;
  Serial.write(wire, len);
  tx_seq++;
  return true;
}

static void send_hello(void) {
  origami_hello_t h;
  memset(&h, 0, sizeof h);
  strncpy(h.firmware, FW_NAME, sizeof h.firmware);
  h.fw_version[0] = FW_MAJOR;
  h.fw_version[1] = FW_MINOR;
  h.fw_version[2] = FW_PATCH;
  h.protocol = ORIGAMI_PROTOCOL_VERSION;
  h.board_id = eeprom_read_dword((const uint32_t *)0);  /* 0xFFFFFFFF until set */
  h.adc_bits = ADC_BITS;
  h.adc_ref_mv = ADC_REF_MV;
  h.chain = ORIGAMI_CHAIN;
  h.n_channels = N_CH;
  h.rate_min_hz = RATE_MIN_HZ;
  h.rate_max_hz = RATE_MAX_HZ;
  send_frame(MSG_HELLO, &h, sizeof h, true);
}

static void send_error(uint8_t code, uint8_t offending_type) {
  origami_error_t e = {code, offending_type};
  send_frame(MSG_ERROR, &e, sizeof e, true);
}

/* ---------------------------------------------------------------- motors */

static int16_t duty_cmd[N_CH];    /* what the host asked for [1/1000] */
static int16_t duty_out[N_CH];    /* what is applied after the limits */
static uint16_t flags;            /* FLAG_WATCHDOG and FLAG_LIMIT_n */
static uint32_t last_rx_us;       /* micros() of the last well-formed frame */

static int8_t blocked[N_CH];      /* direction held at an end-stop: +1 pull, -1 release */
static int8_t last_dir[N_CH];     /* sign of the last non-zero duty applied; 0 since boot */

static bool at_limit(uint8_t k) { return digitalRead(PIN_LIMIT(k)) == LOW; }

/* The end each tendon last reached, in EEPROM after the board id (bytes 0-3): END_PULL
 * or END_HOME; erased EEPROM (0xFF) means none on record. eeprom_update_byte writes only
 * a change, so a tendon shuttling between its ends costs one write per arrival. */
#define END_PULL 0x01
#define END_HOME 0x02
static uint8_t *const END_EEPROM = (uint8_t *)4;

static int8_t end_on_record(uint8_t k) {
  return eeprom_read_byte(END_EEPROM + k) == END_PULL ? 1 : -1;
}

/* Drive motor k: +duty pulls (IN1 high), -duty releases (IN2 high), 0 stops. */
static void motor_write(uint8_t k, int16_t duty) {
  duty_out[k] = duty;
  if (duty) last_dir[k] = duty > 0 ? 1 : -1;
  uint8_t pwm = (uint8_t)(((uint32_t)abs(duty) * 255 + ORIGAMI_DUTY_FULL_SCALE / 2) /
                          ORIGAMI_DUTY_FULL_SCALE);
  digitalWrite(PIN_IN1(k), duty > 0 ? HIGH : LOW);
  digitalWrite(PIN_IN2(k), duty < 0 ? HIGH : LOW);
  analogWrite(PIN_PWM(k), pwm);
}

/* Apply the commands through the travel limits. */
static void motors_update(void) {
  for (uint8_t k = 0; k < N_CH; k++) {
    int16_t d = duty_cmd[k];
    uint16_t bit = (uint16_t)FLAG_LIMIT_1 << k;
    if (at_limit(k)) {
      if (!(flags & bit)) { /* just reached, or closed when found: which end is it? */
        /* The way the motor last moved (a stopped motor coasts on for a moment), and
         * only if it has not moved since boot, the end on record. */
        blocked[k] = last_dir[k] ? last_dir[k] : end_on_record(k);
        eeprom_update_byte(END_EEPROM + k, blocked[k] > 0 ? END_PULL : END_HOME);
      }
      flags |= bit;
      if ((blocked[k] > 0 && d > 0) || (blocked[k] < 0 && d < 0)) d = 0;
    } else {
      flags &= ~bit;
    }
    if (d != duty_out[k]) motor_write(k, d);
  }
}

static void motors_stop(void) {
  for (uint8_t k = 0; k < N_CH; k++) {
    duty_cmd[k] = 0;
    motor_write(k, 0);
  }
}

/* Commanded, not applied: a motor held at a limit would start again when freed. */
static bool motors_running(void) {
  for (uint8_t k = 0; k < N_CH; k++)
    if (duty_cmd[k] != 0) return true;
  return false;
}

/* ---------------------------------------------------------------- receiving frames */

static uint8_t rx_buf[ORIGAMI_MAX_PAYLOAD + 2];
static uint8_t rx_len;
static bool rx_discard;  /* an over-long frame: skip to the next delimiter */

static uint8_t body_size_of(uint8_t type) {
  switch (type) {
    case MSG_SET_MOTORS: return ORIGAMI_SET_MOTORS_BODY_SIZE;
    case MSG_STREAM: return ORIGAMI_STREAM_BODY_SIZE;
    case MSG_PING: return ORIGAMI_PING_BODY_SIZE;
    case MSG_STOP_ALL: return ORIGAMI_STOP_ALL_BODY_SIZE;
    case MSG_GET_HELLO: return ORIGAMI_GET_HELLO_BODY_SIZE;
    default: return 0xFF;
  }
}

/* Act on one well-formed frame. */
static void handle(uint8_t type, const uint8_t *body) {
  switch (type) {
    case MSG_SET_MOTORS: {
      origami_set_motors_t m;
      memcpy(&m, body, sizeof m);
      for (uint8_t k = 0; k < N_CH; k++) {
        if (m.duties[k] > ORIGAMI_DUTY_FULL_SCALE || m.duties[k] < -ORIGAMI_DUTY_FULL_SCALE) {
          send_error(ERR_BAD_DUTY, type);
          return;
        }
      }
      for (uint8_t k = 0; k < N_CH; k++) duty_cmd[k] = m.duties[k];
      flags &= ~FLAG_WATCHDOG;
      digitalWrite(PIN_STBY, HIGH);
      motors_update();
      return;
    }
    case MSG_STREAM: {
      origami_stream_t s;
      memcpy(&s, body, sizeof s);
      if (!s.enable) {
        sample_clock_stop();
        digitalWrite(PIN_LED, LOW);
        return;
      }
      if (s.rate_hz < RATE_MIN_HZ || s.rate_hz > RATE_MAX_HZ) {
        send_error(ERR_BAD_RATE, type);
        return;
      }
      sample_clock_start(s.rate_hz);
      digitalWrite(PIN_LED, HIGH);
      return;
    }
    case MSG_PING: {
      origami_pong_t p;
      memcpy(&p.token, body, sizeof p.token);
      p.t_us = micros();
      send_frame(MSG_PONG, &p, sizeof p, true);
      return;
    }
    case MSG_STOP_ALL:
      motors_stop();
      return;
    case MSG_GET_HELLO:
      send_hello();
      return;
  }
}

/* One complete COBS frame sits in rx_buf[0..rx_len): decode, check, act. */
static void frame_received(void) {
  uint8_t n = cobs_decode(rx_buf, rx_len, rx_buf);
  const uint8_t head = sizeof(origami_header_t);
  if (n < head + 2) return;  /* not COBS, or too short to name its type: drop silently */
  uint16_t crc = rx_buf[n - 2] | (uint16_t)rx_buf[n - 1] << 8;
  if (origami_crc16(rx_buf, n - 2) != crc) return;  /* damaged: drop silently */
  uint8_t type = rx_buf[1];
  if (rx_buf[0] != ORIGAMI_PROTOCOL_VERSION) return send_error(ERR_BAD_VERSION, type);
  uint8_t size = body_size_of(type);
  if (size == 0xFF) return send_error(ERR_UNKNOWN_TYPE, type);
  if (n != head + size + 2) return send_error(ERR_BAD_LENGTH, type);
  last_rx_us = micros();  /* every well-formed frame feeds the watchdog */
  handle(type, rx_buf + head);
}

static void receive(void) {
  int c;
  while ((c = Serial.read()) >= 0) {
    if (c == 0) {
      if (!rx_discard && rx_len) frame_received();
      rx_len = 0;
      rx_discard = false;
    } else if (rx_len < sizeof rx_buf) {
      rx_buf[rx_len++] = (uint8_t)c;
    } else {
      rx_discard = true;
    }
  }
}

/* ---------------------------------------------------------------- main */

static void send_sample_if_ready(void) {
  if (!ready) return;
  origami_sample_t s;
  noInterrupts();
  for (uint8_t k = 0; k < N_CH; k++) s.counts[k] = ready_counts[k];
  s.t_us = ready_t_us;
  ready = false;
  bool lost = overrun;
  overrun = false;
  interrupts();
  for (uint8_t k = 0; k < N_CH; k++) s.motors[k] = duty_out[k];
  s.flags = flags | (lost ? FLAG_OVERRUN : 0);
  if (!send_frame(MSG_SAMPLE, &s, sizeof s, false)) overrun = true;  /* link full */
}

void setup() {
  MCUSR = 0;
  wdt_disable();
  for (uint8_t k = 0; k < N_CH; k++) {
    pinMode(PIN_IN1(k), OUTPUT);
    pinMode(PIN_IN2(k), OUTPUT);
    pinMode(PIN_PWM(k), OUTPUT);
    pinMode(PIN_LIMIT(k), INPUT_PULLUP);
    motor_write(k, 0);
  }
  /* The PWM timers in fast PWM like Timer0 (the core sets phase-correct): every motor
   * at the same 976 Hz, and the mode simavr models. */
#if defined(__AVR_ATmega2560__)
  TCCR3B |= _BV(WGM32); /* with the core's WGM30: mode 5, 8-bit fast PWM */
  TCCR4B |= _BV(WGM42);
#else
  TCCR2A = _BV(WGM21) | _BV(WGM20);
#endif
  pinMode(PIN_STBY, OUTPUT);
  digitalWrite(PIN_STBY, HIGH);
  pinMode(PIN_LED, OUTPUT);
  adc_ch = N_CH;
  DIDR0 = (uint8_t)((1u << N_CH) - 1);  /* analog inputs A0..: no digital buffers */
  Serial.begin(ORIGAMI_BAUD);
  send_hello();
  last_rx_us = micros();
  wdt_enable(WDTO_250MS);
}

void loop() {
  wdt_reset();
  receive();
  /* micros(), not millis(): millis() steps by 1.024 ms and skips a count now and then */
  if (motors_running() && micros() - last_rx_us >= ORIGAMI_WATCHDOG_MS * 1000UL) {
    motors_stop();
    digitalWrite(PIN_STBY, LOW);
    flags |= FLAG_WATCHDOG;
  }
  motors_update();
  send_sample_if_ready();
}
