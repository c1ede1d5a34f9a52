# The simavr harness: make -C hardware/sim   -> build/origami_sim (Uno and Mega: --board)
# Packages: libsimavr-dev libsimavrparts1 (and gcc, make).
CC      ?= cc
CFLAGS  ?= -O2 -g -Wall -Wextra
# simavr's part headers include sim_irq.h unqualified.
CPPFLAGS += -I/usr/include/simavr
LDLIBS  += -lsimavr -lsimavrparts -lpthread -lutil -lm

build/origami_sim: origami_sim.c ../firmware/origami_rig/boards.h | build
	$(CC) $(CPPFLAGS) $(CFLAGS) $< -o $@ $(LDLIBS)

build:
	mkdir -p $@

clean:
	rm -rf build

.PHONY: clean
