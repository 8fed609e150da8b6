# tests/asan.mk - sanitizer and memcheck targets, included from the top-level Makefile
# (include tests/asan.mk). Nothing here changes the normal build in $(BUILD).
#
#   make test-asan   the whole suite (tests/run.sh) built with AddressSanitizer and
#                    UndefinedBehaviorSanitizer into build-asan/ (the Makefile's own
#                    rules, by a recursive make with BUILD, CC, CXX, OPT, OPT_CORE
#                    overridden). Timing and instruction-budget tests and the QEMU
#                    kernel test skip themselves with the reason (SFM_SANITIZER=1);
#                    the heap-call counting tests count through the sanitizer's
#                    allocator hooks instead of interposing malloc. Last line
#                    "asan: P passed, F failed"; exit 1 on any failure or report.
#   make memcheck    valgrind memcheck (--leak-check=full --error-exitcode=1) on
#                    build/sfm over the committed replay sequence (tests/data/replay,
#                    `sfm tracks`, as test_replay runs it) and on `sfm replay` of a small
#                    rendered image sequence. Last line "memcheck: P passed, F failed".

ASAN_BUILD ?= build-asan
ASAN_CC    ?= gcc-12
ASAN_CXX   ?= g++-12
ASAN_OPT   ?= -O2
SAN_FLAGS  := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g
# The sanitizer flags ride in CC/CXX so that they reach every compile and every link
# rule of the Makefile (the link rules use neither OPT nor CFLAGS_*), and CFLAGS_PLAT
# keeps its target-specific additions (-I$(MAVLINK_DIR)), which a command-line
# CFLAGS_PLAT would discard.
ASAN_MAKE  = $(MAKE) --no-print-directory BUILD=$(ASAN_BUILD) \
	CC="$(ASAN_CC) $(SAN_FLAGS)" CXX="$(ASAN_CXX) $(SAN_FLAGS)" \
	OPT="$(ASAN_OPT)" OPT_CORE="$(ASAN_OPT)"

.PHONY: test-asan asan-build memcheck

# test_fc.py runs `make BUILD_DIR/fc_harness`, which the Makefile has no rule for when
# BUILD_DIR is not $(BUILD): the harness (PX4 EKF2 from $(VENDOR), which
# build-px4-ecl.sh compiles uninstrumented; the harness's own file is instrumented) is
# built here beforehand, so that make finds it up to date.
ASAN_FC := $(if $(wildcard $(VENDOR)/build-px4-ecl.sh),$(ASAN_BUILD)/fc_harness)
# tests/run.sh's soak_short runs BUILD_DIR/soak (the Makefile's $(BUILD)/soak rule), when there is one.
ASAN_SOAK := $(if $(wildcard tests/soak/soak.c),$(ASAN_BUILD)/soak)

# The Python tests run $(ASAN_BUILD)/venv/bin/python: a link to the normal build's venv
# (the venv holds no build products; the MAVLink headers are generated anew into
# $(ASAN_BUILD)/mavlink through it).
asan-build: deps venv
	@mkdir -p $(ASAN_BUILD)
	@[ -e $(ASAN_BUILD)/venv ] || ln -s ../$(BUILD)/venv $(ASAN_BUILD)/venv
	+$(ASAN_MAKE) all $(ASAN_FC) $(ASAN_SOAK)

test-asan: asan-build
	@sh tests/asan.sh $(ASAN_BUILD)

memcheck: deps all
	@sh tests/memcheck.sh $(BUILD)
