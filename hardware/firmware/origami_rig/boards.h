/* boards.h -- the pin map of every board the rig's firmware runs on, in one place.
 *
 * The sketch (origami_rig.ino) drives its pins from the table of the chip it is built
 * for; the simavr harness (hardware/sim/origami_sim.c) reads the same table to know
 * which port bit, timer and comparator each motor, direction and limit input is. A pin
 * is given both ways: its Arduino number (what the sketch writes) and the AVR port and
 * bit behind it (what the simulated chip exposes), as the core's variants/<board>/
 * pins_arduino.h maps them. hardware/wiring.md draws the same tables.
 *
 *   uno   Arduino Uno (ATmega328P): one module, 3 tendons, 3 bridges on A0..A2;
 *         2 TB6612FNG (U1, U2); limit inputs A3..A5. The default build.
 *   mega  Arduino Mega 2560 (ATmega2560): two stacked modules, 6 tendons, 6 bridges on
 *         A0..A5; 3 TB6612FNG (U1..U3); limit inputs A8..A13.
 *
 * Channel k (0-based) is tendon k + 1: on the Mega, 1..3 are the lower module's,
 * 4..6 the upper's. The bridges are ADC channels 0 .. n-1 (A0 ..).
 *
 * PWM timers. Timer1 is the sample clock on both boards, Timer0 also runs millis().
 * Uno: D3 = OC2B, D5 = OC0B, D6 = OC0A (the sketch puts Timer2 in fast PWM like
 * Timer0). Mega: D2, D3, D5 = OC3B, OC3C, OC3A and D6, D7, D8 = OC4A, OC4B, OC4C (the
 * sketch puts Timers 3 and 4 in 8-bit fast PWM). Every motor then runs at 976 Hz.
 *
 * Plain C, so that both the sketch (C++) and the harness (C, on the host) include it.
 */
#ifndef ORIGAMI_RIG_BOARDS_H
#define ORIGAMI_RIG_BOARDS_H

#include <stdint.h>

#define ORIGAMI_BOARD_MAX_CHANNELS 8

/* One pin: its Arduino number and the AVR port bit it is. */
typedef struct {
  uint8_t pin;  /* Arduino pin number (A0 on the Uno is 14, on the Mega 54) */
  char port;    /* AVR port letter, 'A'.. */
  uint8_t bit;  /* bit in that port */
} origami_pin_t;

/* One motor channel: a TB6612FNG half (PWMx, xIN1, xIN2) and its limit input. */
typedef struct {
  origami_pin_t pwm;
  char timer;     /* the timer that drives pwm: '0'..'5' */
  uint8_t comp;   /* its output compare unit: 0 = OCnA, 1 = OCnB, 2 = OCnC */
  origami_pin_t in1, in2;
  origami_pin_t limit;  /* both end-stops of the tendon, in parallel to GND */
} origami_channel_pins_t;

typedef struct {
  const char *name;    /* "uno", "mega" (sim://?board=NAME) */
  const char *mcu;     /* simavr's core name */
  uint8_t n_channels;  /* tendons the board has pins for */
  origami_pin_t stby;  /* STBY of every TB6612FNG */
  origami_channel_pins_t ch[ORIGAMI_BOARD_MAX_CHANNELS];
} origami_board_t;

/* On the chip the tables live in flash (read with pgm_read_byte), not in the Uno's 2 KB
 * of RAM. */
#if defined(__AVR__)
#include <avr/pgmspace.h>
#define ORIGAMI_BOARD_STORAGE PROGMEM
#else
#define ORIGAMI_BOARD_STORAGE
#endif

#define ORIGAMI_UNO_CHANNELS 3
#define ORIGAMI_MEGA_CHANNELS 6

/* clang-format off */
static const origami_board_t ORIGAMI_BOARD_UNO ORIGAMI_BOARD_STORAGE = {
  "uno", "atmega328p", ORIGAMI_UNO_CHANNELS,
  {12, 'B', 4},                                     /* STBY: D12 */
  {/*  PWM            timer comp  IN1            IN2            limit */
    {{3, 'D', 3},  '2', 1, {2, 'D', 2},  {4, 'D', 4},  {17, 'C', 3}},  /* U1 A: D3, D2, D4, A3 */
    {{5, 'D', 5},  '0', 1, {7, 'D', 7},  {8, 'B', 0},  {18, 'C', 4}},  /* U1 B: D5, D7, D8, A4 */
    {{6, 'D', 6},  '0', 0, {9, 'B', 1},  {10, 'B', 2}, {19, 'C', 5}},  /* U2 A: D6, D9, D10, A5 */
  },
};

static const origami_board_t ORIGAMI_BOARD_MEGA ORIGAMI_BOARD_STORAGE = {
  "mega", "atmega2560", ORIGAMI_MEGA_CHANNELS,
  {34, 'C', 3},                                     /* STBY: D34 */
  {/*  PWM            timer comp  IN1             IN2             limit */
    {{2, 'E', 4},  '3', 1, {22, 'A', 0}, {23, 'A', 1}, {62, 'K', 0}},  /* U1 A: D2, D22, D23, A8 */
    {{3, 'E', 5},  '3', 2, {24, 'A', 2}, {25, 'A', 3}, {63, 'K', 1}},  /* U1 B: D3, D24, D25, A9 */
    {{5, 'E', 3},  '3', 0, {26, 'A', 4}, {27, 'A', 5}, {64, 'K', 2}},  /* U2 A: D5, D26, D27, A10 */
    {{6, 'H', 3},  '4', 0, {28, 'A', 6}, {29, 'A', 7}, {65, 'K', 3}},  /* U2 B: D6, D28, D29, A11 */
    {{7, 'H', 4},  '4', 1, {30, 'C', 7}, {31, 'C', 6}, {66, 'K', 4}},  /* U3 A: D7, D30, D31, A12 */
    {{8, 'H', 5},  '4', 2, {32, 'C', 5}, {33, 'C', 4}, {67, 'K', 5}},  /* U3 B: D8, D32, D33, A13 */
  },
};
/* clang-format on */

/* The board the sketch is being compiled for (none on the host). */
#if defined(__AVR_ATmega2560__)
#define ORIGAMI_BOARD ORIGAMI_BOARD_MEGA
#define ORIGAMI_BOARD_CHANNELS ORIGAMI_MEGA_CHANNELS
#elif defined(__AVR_ATmega328P__)
#define ORIGAMI_BOARD ORIGAMI_BOARD_UNO
#define ORIGAMI_BOARD_CHANNELS ORIGAMI_UNO_CHANNELS
#elif defined(__AVR__)
#error "origami_rig runs on an ATmega328P (Uno) or an ATmega2560 (Mega 2560): add a table above"
#endif

/* Unless the build says otherwise, the firmware streams every channel the board has
 * pins for; protocol.h (included after this file) takes it as ORIGAMI_N_CHANNELS. */
#if defined(ORIGAMI_BOARD_CHANNELS) && !defined(ORIGAMI_N_CHANNELS)
#define ORIGAMI_N_CHANNELS ORIGAMI_BOARD_CHANNELS
#endif

#endif /* ORIGAMI_RIG_BOARDS_H */
