# Build the rig firmware with Debian's arduino-mk:
#
#   make -C hardware/firmware                 # 115,200 baud -> build/uno-115200/origami_rig.{elf,hex}
#   make -C hardware/firmware BAUD=1000000    # the fast link -> build/uno-1000000/
#   make -C hardware/firmware RATE_MAX_HZ=N   # raise the advertised limit (benchmarks only)
#   make -C hardware/firmware CHAIN=AMPLIFIED # the readout HELLO declares (PAPER by default)
#   make -C hardware/firmware BOARD=mega      # Arduino Mega 2560, 6 channels -> build/mega-115200/
#   make -C hardware/firmware upload MONITOR_PORT=/dev/ttyACM0   (or: origami-lab flash --port ...)
#
# Packages: gcc-avr avr-libc arduino-core-avr arduino-mk (avrdude to upload).
# Build products go to build/ (ignored by git through the repository's `build/` pattern).

BAUD ?= 115200
# uno (ATmega328P, 3 channels, the default) or mega (ATmega2560, 6 channels); the pins of
# each are in origami_rig/boards.h.
BOARD ?= uno

ifeq ($(BOARD),uno)
BOARD_TAG     = uno
else ifeq ($(BOARD),mega)
BOARD_TAG     = mega
BOARD_SUB     = atmega2560
else
$(error BOARD must be uno or mega, got $(BOARD))
endif
ARDUINO_DIR  ?= /usr/share/arduino
ARDMK_DIR    ?= /usr/share/arduino
AVR_TOOLS_DIR ?= /usr
ARDUINO_LIBS  =
# Keep arduino-mk away from a user's IDE preferences and sketchbook.
ARDUINO_SKETCHBOOK = $(CURDIR)/build/sketchbook
ARDUINO_PREFERENCES_PATH = /dev/null

SKETCH        = origami_rig
TARGET        = $(SKETCH)
LOCAL_INO_SRCS = $(SKETCH)/$(SKETCH).ino
LOCAL_C_SRCS   = $(wildcard $(SKETCH)/*.c)
LOCAL_CPP_SRCS =
OBJDIR        = $(CURDIR)/build/$(BOARD_TAG)-$(BAUD)$(if $(RATE_MAX_HZ),-max$(RATE_MAX_HZ))$(if $(CHAIN),-$(CHAIN))

# Debian's arduino-core-avr with its gcc-avr 5.4 does not get DECIMAL_DIG from <float.h>
# when it builds the core's WString.cpp: define it (17 = digits of a double).
CXXFLAGS_STD  = -std=gnu++11 -fno-threadsafe-statics -flto -DDECIMAL_DIG=17
CPPFLAGS     += -DORIGAMI_BAUD=$(BAUD)UL $(if $(RATE_MAX_HZ),-DRATE_MAX_HZ=$(RATE_MAX_HZ)) \
                $(if $(CHAIN),-DORIGAMI_CHAIN=CHAIN_$(CHAIN))
MONITOR_BAUDRATE = $(BAUD)

include $(ARDMK_DIR)/Arduino.mk

# arduino-mk prints avr-size after linking; `make size` prints it again.
