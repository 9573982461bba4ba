# rigd: the rig side of vsctl-rig/2 in C (docs/rig-side.md).
# Build dependencies (Debian): apt-get install -y build-essential libcjson-dev libssl-dev
CC ?= cc
CFLAGS ?= -O2 -g
WARN = -std=c11 -Wall -Wextra -Werror -pthread
CPPFLAGS += -Iinclude $(shell pkg-config --cflags libcjson 2>/dev/null)
LDLIBS = $(shell pkg-config --libs libcjson 2>/dev/null || echo -lcjson) -lcrypto -lm -pthread

LIB_SRC = src/ring.c src/publish.c src/encode.c src/jsonnum.c src/auth.c src/server.c \
          src/config.c src/models.c src/velocity.c src/sosm.c src/experiments.c \
          src/simhal.c src/firmware.c src/contract.c
HDRS = include/vsctl_rig.h src/internal.h src/fw.h src/trial_schema.h

all: build/libvsctl_rig.a build/vsctl-rigd build/rigd-bench

build/%.o: src/%.c $(HDRS) | build
	$(CC) $(WARN) $(CPPFLAGS) $(CFLAGS) -c -o $@ $<

build/libvsctl_rig.a: $(LIB_SRC:src/%.c=build/%.o)
	$(AR) rcs $@ $^

build/vsctl-rigd: build/rigd_main.o build/libvsctl_rig.a
	$(CC) $(WARN) $(CFLAGS) -o $@ $^ $(LDLIBS)

build/rigd-bench: bench/rigd_bench.c build/libvsctl_rig.a $(HDRS)
	$(CC) $(WARN) $(CPPFLAGS) $(CFLAGS) -Isrc -o $@ bench/rigd_bench.c build/libvsctl_rig.a $(LDLIBS)

build/rigd_main.o: src/rigd_main.c $(HDRS) | build
	$(CC) $(WARN) $(CPPFLAGS) $(CFLAGS) -c -o $@ $<

# AddressSanitizer + UndefinedBehaviorSanitizer build of the daemon: build/asan/vsctl-rigd
asan:
	$(MAKE) BUILD=asan build/asan/vsctl-rigd

SAN = -O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
build/asan/vsctl-rigd: $(LIB_SRC) src/rigd_main.c $(HDRS)
	mkdir -p build/asan
	$(CC) $(WARN) $(CPPFLAGS) $(SAN) -o $@ $(LIB_SRC) src/rigd_main.c $(LDLIBS)

build:
	mkdir -p build

clean:
	rm -rf build

.PHONY: all asan clean
