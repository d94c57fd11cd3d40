# apfnav reference firmware (ATmega328P, Arduino Uno class) and its emulated board.
#
#   make                 firmware/build/apfnav_base.elf (+ .hex), the emulator host
#                        firmware/build/emulated-base, sizes printed, budget checked
#   make sim-host        only the emulator host
#   make size            avr-size and the flash / RAM budget check (fails when over)
#   make flash PORT=/dev/ttyACM0   avrdude through the Arduino bootloader
#   make clean
#   make AVR_EXTRA="-DRIGHT_MOTOR_INVERT=1 -DKP=0.03"   override src/board.h settings

MCU        ?= atmega328p
F_CPU      ?= 16000000UL
PORT       ?= /dev/ttyACM0
AVRDUDE_PROGRAMMER ?= arduino
AVRDUDE_BAUD ?= 115200

# Budgets (bytes): half of the ATmega328P's 32 KiB flash (minus the 0.5 KiB Optiboot
# bootloader) and half of its 2 KiB SRAM (static data + bss; the rest is stack).
FLASH_BUDGET ?= 16384
RAM_BUDGET   ?= 1024

BUILD := build
AVR_CC      ?= avr-gcc
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE    ?= avr-size
AVR_CFLAGS  := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu99 -Wall -Wextra -Werror \
               -ffunction-sections -fdata-sections -fshort-enums -Isrc $(AVR_EXTRA)
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

HOST_CC     ?= cc
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr)
SIMAVR_LIBS   := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lm
HOST_CFLAGS ?= -O2 -g -std=gnu99 -Wall -Wextra -Werror

FW_SRC := src/main.c src/protocol.c src/control.c
FW_HDR := $(wildcard src/*.h)
SIM_SRC := sim/emulated_base.c sim/motor_model.c
SIM_HDR := $(wildcard sim/*.h) src/protocol.h

.PHONY: all sim-host size flash clean
all: $(BUILD)/apfnav_base.elf $(BUILD)/apfnav_base.hex $(BUILD)/emulated-base size

sim-host: $(BUILD)/emulated-base

$(BUILD):
	mkdir -p $@

$(BUILD)/apfnav_base.elf: $(FW_SRC) $(FW_HDR) Makefile | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(FW_SRC)

$(BUILD)/apfnav_base.hex: $(BUILD)/apfnav_base.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/emulated-base: $(SIM_SRC) $(SIM_HDR) Makefile | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) $(SIMAVR_CFLAGS) -o $@ $(SIM_SRC) $(SIMAVR_LIBS)

# flash = .text + .data; RAM = .data + .bss (static). Fails when over budget.
size: $(BUILD)/apfnav_base.elf
	$(AVR_SIZE) $<
	@$(AVR_SIZE) -A $< | awk -v fb=$(FLASH_BUDGET) -v rb=$(RAM_BUDGET) \
	  '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} \
	   END{f=t+d; r=d+b; printf "flash %d / %d bytes, ram %d / %d bytes\n", f, fb, r, rb; \
	       if (f>fb || r>rb) {print "over budget"; exit 1}}'

flash: $(BUILD)/apfnav_base.hex
	avrdude -p $(MCU) -c $(AVRDUDE_PROGRAMMER) -P $(PORT) -b $(AVRDUDE_BAUD) -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
