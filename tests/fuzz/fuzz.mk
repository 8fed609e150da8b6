# tests/fuzz/fuzz.mk - libFuzzer harnesses of the input parsers (tests/fuzz/README.md).
#
# Included from the top-level Makefile (include tests/fuzz/fuzz.mk), or used
# beside it: make -f Makefile -f tests/fuzz/fuzz.mk fuzz SECONDS=20
#   make fuzz          every harness for $(SECONDS) s (default 60) on a copy of its
#                      seed corpus in build/fuzz/corpus/<name>; one line per harness,
#                      then "fuzz: P passed, F failed"; non-zero exit on any crash
#   make fuzz-regress  every harness once over tests/fuzz/regress/<name>/ and the
#                      committed seed corpus, no fuzzing (seconds; part of make test);
#                      skipped with a message when $(FUZZ_CC) is not installed
#   make fuzz-build    the harness binaries only (build/fuzz/fuzz_<name>)
# The parsers are compiled again, directly from src/ and platform/, with
# clang and -fsanitize=fuzzer-no-link,address,undefined into build/fuzz/obj.
ifndef SFM_FUZZ_MK
SFM_FUZZ_MK := $(lastword $(MAKEFILE_LIST))

BUILD       ?= build
MAVLINK_DIR ?= $(BUILD)/mavlink
MAVLINK_H   ?= $(MAVLINK_DIR)/common/mavlink.h
SECONDS     ?= 60

FUZZ_CC     ?= clang-14
FUZZ_DIR    := $(BUILD)/fuzz
FUZZ_SRCDIR := tests/fuzz
FUZZ_NAMES  := runconfig camera_yaml tracks_csv sequence mavlink_rx tagcheck mjpeg
FUZZ_BINS   := $(patsubst %,$(FUZZ_DIR)/fuzz_%,$(FUZZ_NAMES))

FUZZ_SAN    := -fsanitize=address,undefined -fno-sanitize-recover=undefined
FUZZ_BASE   := -std=c11 -D_POSIX_C_SOURCE=200809L -Iinclude -Itools -I$(MAVLINK_DIR) \
               -g -O1 -fno-omit-frame-pointer -ffp-contract=off -Wall -Wextra -Wno-unused-parameter
# the library objects: coverage instrumentation, no libFuzzer main
FUZZ_OBJ_CFLAGS := $(FUZZ_BASE) $(FUZZ_SAN) -fsanitize=fuzzer-no-link
# the harnesses: linked with libFuzzer
FUZZ_CFLAGS := $(FUZZ_BASE) $(FUZZ_SAN) -fsanitize=fuzzer
FUZZ_LDLIBS := -lyaml -lpng -ljpeg -lapriltag -lm -pthread

# What each harness needs from platform/ (all of src/ comes from an archive).
FUZZ_PLAT_runconfig   := runconfig
FUZZ_PLAT_camera_yaml := camera_yaml
FUZZ_PLAT_tracks_csv  := tracks_csv
FUZZ_PLAT_sequence    := sequence camera_yaml
FUZZ_PLAT_mavlink_rx  := mavlink_out
FUZZ_PLAT_tagcheck    := tagcheck tags align
FUZZ_PLAT_mjpeg       := mjpeg

# -max_len per harness (bytes)
FUZZ_MAXLEN_runconfig   := 4096
FUZZ_MAXLEN_camera_yaml := 4096
FUZZ_MAXLEN_tracks_csv  := 8192
FUZZ_MAXLEN_sequence    := 16384
FUZZ_MAXLEN_mavlink_rx  := 2048
FUZZ_MAXLEN_tagcheck    := 2700
FUZZ_MAXLEN_mjpeg       := 8192

FUZZ_CORE_OBJ := $(patsubst src/%.c,$(FUZZ_DIR)/obj/core/%.o,$(wildcard src/*.c))
FUZZ_HDRS     := $(wildcard include/*.h src/*.h platform/*.h) $(FUZZ_SRCDIR)/fuzz_common.h

$(FUZZ_DIR)/obj/core/%.o: src/%.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_OBJ_CFLAGS) -c $< -o $@
$(FUZZ_DIR)/obj/plat/%.o: platform/%.c $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_OBJ_CFLAGS) -c $< -o $@
$(FUZZ_DIR)/obj/plat/mavlink_out.o: $(MAVLINK_H)
$(FUZZ_DIR)/libsfmcore.a: $(FUZZ_CORE_OBJ)
	@rm -f $@
	ar rcs $@ $^

# build/fuzz/fuzz_<name>: tests/fuzz/fuzz_<name>.c + its platform objects + the core
define FUZZ_HARNESS
$(FUZZ_DIR)/fuzz_$(1): $(FUZZ_SRCDIR)/fuzz_$(1).c $(patsubst %,$(FUZZ_DIR)/obj/plat/%.o,$(FUZZ_PLAT_$(1))) $(FUZZ_DIR)/libsfmcore.a $(FUZZ_HDRS)
	@mkdir -p $$(dir $$@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) $$< $(patsubst %,$(FUZZ_DIR)/obj/plat/%.o,$(FUZZ_PLAT_$(1))) $(FUZZ_DIR)/libsfmcore.a $(FUZZ_LDLIBS) -o $$@
endef
$(foreach n,$(FUZZ_NAMES),$(eval $(call FUZZ_HARNESS,$(n))))
$(FUZZ_DIR)/fuzz_mavlink_rx: $(MAVLINK_H)

# "name:max_len" pairs for the runner
FUZZ_SPECS = $(foreach n,$(FUZZ_NAMES),$(n):$(FUZZ_MAXLEN_$(n)))

.PHONY: fuzz fuzz-regress fuzz-build fuzz-seeds
fuzz-build: $(FUZZ_BINS)

# Regenerate the committed seed corpora (tests/fuzz/corpus/): gen_seeds.py from the
# repository's files, the MAVLink 2 frames from the project's own encoders.
$(FUZZ_DIR)/gen_mavlink_seeds: $(FUZZ_SRCDIR)/gen_mavlink_seeds.c platform/mavlink_out.c $(MAVLINK_H) $(FUZZ_HDRS)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) -std=c11 -D_POSIX_C_SOURCE=200809L -Iinclude -I$(MAVLINK_DIR) -O1 $< platform/mavlink_out.c -lm -o $@
$(FUZZ_DIR)/gen_mjpeg_seeds: $(FUZZ_SRCDIR)/gen_mjpeg_seeds.c
	@mkdir -p $(dir $@)
	$(FUZZ_CC) -std=c11 -O1 $< -ljpeg -o $@
fuzz-seeds: $(FUZZ_DIR)/gen_mavlink_seeds $(FUZZ_DIR)/gen_mjpeg_seeds
	python3 $(FUZZ_SRCDIR)/gen_seeds.py
	$(FUZZ_DIR)/gen_mavlink_seeds $(FUZZ_SRCDIR)/corpus/mavlink_rx
	$(FUZZ_DIR)/gen_mjpeg_seeds $(FUZZ_SRCDIR)/corpus/mjpeg

fuzz: $(FUZZ_BINS)
	@sh $(FUZZ_SRCDIR)/run.sh fuzz $(FUZZ_DIR) $(SECONDS) $(FUZZ_SPECS)

# No compiler, no regression run (make test on a machine without clang-14).
fuzz-regress:
	@if command -v $(FUZZ_CC) >/dev/null 2>&1; then \
	    mkdir -p $(FUZZ_DIR); \
	    $(MAKE) --no-print-directory -f $(firstword $(MAKEFILE_LIST)) -f $(SFM_FUZZ_MK) fuzz-build >$(FUZZ_DIR)/build.log 2>&1 \
	        || { cat $(FUZZ_DIR)/build.log; echo "fuzz-regress: build failed"; exit 1; }; \
	    sh $(FUZZ_SRCDIR)/run.sh regress $(FUZZ_DIR) 0 $(FUZZ_SPECS); \
	else echo "fuzz-regress: SKIPPED: $(FUZZ_CC) not found (apt-get install clang-14 libclang-rt-14-dev)"; fi

endif
