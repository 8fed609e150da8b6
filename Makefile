# sfm-ekf - build, test, benchmark, demo.
#   make          build everything into build/
#   make test     install missing dependencies, build, run every test
#   make bench    benchmarks (medians and ratios, the worst frame of 10 000)
#   make budget   instructions per stage per frame (callgrind) against sfm_config.h
#   make demo     the user's first command
#   make results  reproduce the paper's figures into docs/RESULTS.md

CC      ?= gcc
CXX     ?= g++
BUILD   := build
WARN    := -Wall -Wextra -Wshadow -Wconversion -Werror -Wvla
OPT     ?= -O2
# The core is built with -O3 so that its axpy kernels vectorize (no -ffast-math:
# no reassociation, results stay bit-reproducible).
OPT_CORE ?= -O3
CSTD    := -std=c11
# The core: C11, no OS headers, no heap, no VLAs.
CFLAGS_CORE := $(CSTD) $(OPT_CORE) $(WARN) -Iinclude -ffp-contract=off
# Platform and tools may use POSIX.
CFLAGS_PLAT := $(CSTD) $(OPT) $(WARN) -Iinclude -Itools -D_POSIX_C_SOURCE=200809L -ffp-contract=off
CXXFLAGS := -std=c++17 $(OPT_CORE) -Wall -Wextra -Iinclude -isystem /usr/include/eigen3 -ffp-contract=off
LDLIBS  := -lm -pthread

CORE_SRC := $(wildcard src/*.c)
CORE_OBJ := $(patsubst src/%.c,$(BUILD)/core/%.o,$(CORE_SRC))
PLAT_SRC := $(filter-out platform/sfm_main.c,$(wildcard platform/*.c))
PLAT_OBJ := $(patsubst platform/%.c,$(BUILD)/plat/%.o,$(PLAT_SRC))
LIB      := $(BUILD)/libsfm.a
PLIB     := $(BUILD)/libsfmplat.a

UNIT_C   := $(wildcard tests/unit/test_*.c)
UNIT_BIN := $(patsubst tests/unit/%.c,$(BUILD)/tests/%,$(UNIT_C))
ORACLE_OBJ := $(BUILD)/oracle/sfm_oracle.o

VENV := $(BUILD)/venv
PY   := $(VENV)/bin/python

# MAVLink 2 C headers, generated at build time by pymavlink's mavgen (common dialect).
MAVLINK_DIR := $(BUILD)/mavlink
MAVLINK_H   := $(MAVLINK_DIR)/common/mavlink.h

.PHONY: all deps test bench budget costmodel fc demo results clean venv eval nees compare-frontend
all: $(LIB) $(PLIB) $(BUILD)/sfm-sim $(BUILD)/sfm $(BUILD)/sfm-render $(BUILD)/sfm-calibrate $(UNIT_BIN) $(BUILD)/tests/test_oracle $(BUILD)/tests/test_oracle_selfcheck $(BUILD)/bench_ekf $(BUILD)/bench_frames $(BUILD)/sfm-fc

deps:
	@sh tools/install-deps.sh

$(BUILD)/core/%.o: src/%.c $(wildcard include/*.h src/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -c $< -o $@
$(BUILD)/plat/%.o: platform/%.c $(wildcard include/*.h platform/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -c $< -o $@
$(BUILD)/tools/%.o: tools/%.c $(wildcard include/*.h tools/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -c $< -o $@
$(LIB): $(CORE_OBJ)
	@mkdir -p $(dir $@)
	ar rcs $@ $^
$(PLIB): $(PLAT_OBJ)
	ar rcs $@ $^

$(BUILD)/sfm-sim: $(BUILD)/tools/sfm_sim_main.o $(BUILD)/tools/sim.o $(PLIB) $(LIB)
	$(CC) $^ -lyaml -lpng -ljpeg -lgpiod $(LDLIBS) -o $@
# sfm calibrate's solver: OpenCV (tools/calibrate.cpp), Eigen for the covariance
$(BUILD)/sfm-calibrate: tools/calibrate.cpp $(PLIB) $(LIB) $(wildcard include/*.h)
	$(CXX) $(CXXFLAGS) -I/usr/include/opencv4 $< $(PLIB) $(LIB) -lopencv_calib3d -lopencv_imgproc -lopencv_core -lapriltag -lyaml -lpng -ljpeg -lgpiod $(LDLIBS) -o $@
$(BUILD)/sfm-render: $(BUILD)/tools/render_main.o $(BUILD)/tools/render_target.o $(PLIB) $(LIB)
	$(CC) $^ -lyaml -lapriltag -lpng -ljpeg -lgpiod $(LDLIBS) -o $@
$(BUILD)/tools/render_main.o: tools/render.c tools/render.h $(wildcard include/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -c $< -o $@
# tests that link the renderer's functions
$(BUILD)/tests/test_render $(BUILD)/tests/test_frontend: LDLIBS += -lapriltag
$(BUILD)/sfm: $(BUILD)/plat/sfm_main.o $(PLIB) $(LIB)
	$(CC) $^ -lyaml -lapriltag -lpng -ljpeg -lgpiod $(LDLIBS) -o $@
$(BUILD)/plat/sfm_main.o: platform/sfm_main.c $(wildcard include/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -c $< -o $@

$(BUILD)/tests/%: tests/unit/%.c $(BUILD)/tools/sim.o $(PLIB) $(LIB) $(wildcard tests/unit/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -Itests/unit $< $(BUILD)/tools/sim.o $(PLIB) $(LIB) -lyaml -lapriltag -lpng -ljpeg -lgpiod -ldl $(LDLIBS) -o $@

# Fault injection renders its frames in process (tools/render.c without its main).
$(BUILD)/tests/test_faults: tests/unit/test_faults.c $(BUILD)/bench/render_nomain.o $(BUILD)/tools/sim.o $(PLIB) $(LIB) $(wildcard tests/unit/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -Itests/unit $< $(BUILD)/bench/render_nomain.o $(BUILD)/tools/sim.o $(PLIB) $(LIB) -lyaml -lapriltag -lpng -ljpeg -lgpiod -ldl $(LDLIBS) -o $@

$(BUILD)/oracle/%.o: tests/oracle/%.cpp tests/oracle/sfm_oracle.h tests/oracle/sfm_oracle_model.hpp
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@
$(BUILD)/tests/test_oracle_selfcheck: $(BUILD)/oracle/test_oracle_selfcheck.o $(ORACLE_OBJ)
	@mkdir -p $(dir $@)
	$(CXX) $^ -o $@
$(BUILD)/tests/test_oracle: tests/oracle/test_oracle.cpp $(ORACLE_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -Itests/oracle $< $(ORACLE_OBJ) $(LIB) -o $@
# The update's FLOP rate against OpenBLAS dgemm on one core, at N = 64 (the
# default build) and N = 128 (the core rebuilt with SFM_MAX_FEATURES=128).
N128 := $(BUILD)/n128
N128_OBJ := $(patsubst src/%.c,$(N128)/core/%.o,$(CORE_SRC))
$(N128)/core/%.o: src/%.c $(wildcard include/*.h src/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -DSFM_MAX_FEATURES=128 -c $< -o $@
$(N128)/libsfm.a: $(N128_OBJ)
	$(AR) rcs $@ $^
$(BUILD)/bench_flops: tests/bench/bench_flops.c $(LIB)
	@sh tools/install-deps.sh bench
	$(CC) $(CFLAGS_PLAT) $< $(LIB) -lopenblas $(LDLIBS) -o $@
$(BUILD)/bench_flops128: tests/bench/bench_flops.c $(N128)/libsfm.a
	@sh tools/install-deps.sh bench
	$(CC) $(CFLAGS_PLAT) -DSFM_MAX_FEATURES=128 $< $(N128)/libsfm.a -lopenblas $(LDLIBS) -o $@

# PX4 EKF2 (PX4-ECL of PX4 v1.12) built from ../shared/vendor at test time (never copied
# here), and the harness that feeds it our ODOMETRY stream (tests/fc/, issue 11).
VENDOR := ../shared/vendor
$(BUILD)/px4-ecl/libecl.a:
	sh $(VENDOR)/build-px4-ecl.sh $(BUILD)/px4-ecl
$(BUILD)/fc_harness: tests/fc/fc_harness.cpp $(BUILD)/px4-ecl/libecl.a $(MAVLINK_H)
	$(CXX) -std=c++14 -O2 -DECL_STANDALONE -I$(VENDOR)/px4-ecl -I$(VENDOR)/px4-ecl/EKF -I$(VENDOR)/px4-matrix \
		-I$(MAVLINK_DIR) -Wno-address-of-packed-member $< $(BUILD)/px4-ecl/libecl.a -o $@

# The harness's flights into docs/FC.md with plots (needs ../shared/vendor).
fc: deps all venv $(BUILD)/fc_harness
	$(PY) tools/fc_report.py --build $(BUILD) --doc docs/FC.md

# build/sfm-fc: any sequence with a ground truth through PX4's EKF2 (tools/sfm_fc.py)
$(BUILD)/sfm-fc: tools/sfm_fc.py
	@mkdir -p $(BUILD)
	printf '#!/bin/sh\nexec python3 "%s/tools/sfm_fc.py" "$$@"\n' "$(CURDIR)" > $@
	chmod +x $@

# The per-frame path over a periodic rendered motion (worst frame, instruction budgets).
$(BUILD)/bench_frames: tests/bench/frames.c $(PLIB) $(LIB)
	$(CC) $(CFLAGS_PLAT) $< $(PLIB) $(LIB) -lyaml -lapriltag -lpng -ljpeg -lgpiod $(LDLIBS) -o $@

$(BUILD)/bench_ekf: tests/bench/bench_ekf.cpp $(ORACLE_OBJ) $(LIB)
	$(CXX) $(CXXFLAGS) -Itests/oracle $< $(ORACLE_OBJ) $(LIB) -o $@

$(MAVLINK_H): tools/gen_mavlink.sh $(VENV)/.ok
	sh tools/gen_mavlink.sh $(MAVLINK_DIR) $(PY)
	touch $@
$(BUILD)/plat/mavlink_out.o $(BUILD)/tests/test_mavlink: CFLAGS_PLAT += -I$(MAVLINK_DIR)
$(BUILD)/plat/mavlink_out.o $(BUILD)/tests/test_mavlink: $(MAVLINK_H)

test: deps-test all venv $(BUILD)/soak
	@sh tests/run.sh $(BUILD)

# What make test needs beyond make demo: clang-14 and libFuzzer (the fuzzers'
# regression inputs run in make test; make fuzz runs them for SECONDS each).
.PHONY: deps-test soak
deps-test:
	@sh tools/install-deps.sh test

# The bounded soak (issue 12): SOAK_FRAMES simulated frames (occlusion and
# insertion; short tracks in a room) with P checked symmetric positive definite
# and the resident size flat, and SOAK_RENDERED rendered 320x240 frames through
# sfm replay. make test runs a short one (tests/run.sh soak_short).
SOAK_FRAMES ?= 100000
SOAK_RENDERED ?= 3000
$(BUILD)/soak: tests/soak/soak.c $(BUILD)/tools/sim.o $(PLIB) $(LIB) tests/unit/check.h
	$(CC) $(CFLAGS_PLAT) -Itests/unit $< $(BUILD)/tools/sim.o $(PLIB) $(LIB) -lyaml -lapriltag -lpng -ljpeg -lgpiod -ldl $(LDLIBS) -o $@
soak: deps all venv $(BUILD)/soak
	@sh tests/soak/run.sh $(BUILD) $(SOAK_FRAMES) $(SOAK_RENDERED)

# OpenCV is only needed for the front-end comparison (make bench), not for make test.
# V4L2 capture against the kernel's vivid driver in a QEMU guest (also run by make test).
.PHONY: test-kernel
test-kernel: all
	bash tests/kernel/run.sh

bench: deps all $(BUILD)/bench_frontend $(BUILD)/bench_flops $(BUILD)/bench_flops128 $(BUILD)/bench_seq/times.txt $(BUILD)/orbit420/times.txt
	$(BUILD)/bench_ekf
	$(BUILD)/bench_flops
	$(BUILD)/bench_flops128
	$(BUILD)/bench_frontend
	@echo "bench: the per-frame path, 10 000 frames of a 640x480 orbit (0.5 m/s, 26 deg/s, features turning over), 64 features, the lens covered 6 frames in 2000, MAVLink to 127.0.0.1; 3 runs, each frame's least time:"
	$(BUILD)/bench_frames $(BUILD)/orbit420 --frames 10000 --blackout 2000:6 --mavlink udp:127.0.0.1:14599 --runs 3 --json $(BUILD)/bench_frames.json
	sh tools/jitter.sh $(BUILD) $(BUILD)/bench_seq
	sh tools/jitter.sh $(BUILD) $(BUILD)/orbit420

# One period of orbit-in (14 s = 420 frames), noise-free: bench_frames adds the noise.
$(BUILD)/orbit420/times.txt: $(BUILD)/sfm-render
	$(BUILD)/sfm-render --out $(BUILD)/orbit420 --traj orbit-in --frames 420 --supersample 1 --noise-sigma 0 --quiet

$(BUILD)/bench_seq/times.txt: $(BUILD)/sfm-render
	$(BUILD)/sfm-render --out $(BUILD)/bench_seq --traj sideways --frames 150 --supersample 2 --quiet

$(BUILD)/bench/render_nomain.o: tools/render.c tools/render.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_PLAT) -DSFM_RENDER_NO_MAIN -c $< -o $@
$(BUILD)/bench_frontend: tests/bench/bench_frontend.cpp $(BUILD)/bench/render_nomain.o $(PLIB) $(LIB)
	@sh tools/install-deps.sh bench
	$(CXX) $(CXXFLAGS) -Itools -isystem /usr/include/opencv4 $< $(BUILD)/bench/render_nomain.o $(PLIB) $(LIB) \
		-lopencv_video -lopencv_imgproc -lopencv_core -lyaml -lapriltag -lpng -ljpeg -lgpiod -lm -o $@

# Instructions per stage per frame under callgrind against SFM_BUDGET_INSN_* (also run by make test).
budget: deps all
	python3 tools/budget.py --build $(BUILD)

# Raspberry Pi 4 / 5 frame-time estimates from arm64 instruction counts under qemu (docs/PERFORMANCE.md).
costmodel: deps all $(BUILD)/qemu_icount
	@command -v qemu-aarch64-static >/dev/null || sh tools/install-deps.sh cross
	sh tools/arm64-sysroot.sh $(XSYSROOT) $(XBUILD)/debs
	$(MAKE) --no-print-directory $(XBUILD)/bench_frames
	python3 tools/costmodel.py --build $(BUILD)

venv: $(VENV)/.ok
$(VENV)/.ok: tools/requirements.txt
	@sh tools/install-deps.sh
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q -r tools/requirements.txt
	touch $@

results: deps all venv
	$(PY) tools/results.py --sim $(BUILD)/sfm-sim --out docs

# The evaluation matrix (issue 9): point and image scenes, the filter against the
# truth and against batch bundle adjustment on the same tracks -> docs/EVAL.md
eval: deps all venv
	$(PY) tools/eval.py --build $(BUILD) --out docs/EVAL.md --json $(BUILD)/eval/eval.json

# The covariance the filter sends against the truth over make eval's point scenes, 10 trials
# each, with the 95 % chi-square band (issue 11; docs/NEES.md)
nees: deps all venv
	$(PY) tools/nees.py --build $(BUILD) --out docs/NEES.md --json $(BUILD)/nees.json

# The first-sighting templates against the KLT alone and other front-end settings, on cached
# renders (docs/EVAL.md, front-end findings)
compare-frontend: deps all venv
	$(PY) tools/compare_frontend.py --build $(BUILD) "" "frontend.fb_with_templates=true" "frontend.anchor_patches=false" \
	  "frontend.patch_max_dissimilarity=0.05" "frontend.patch_deform_sigma=0" "frontend.patch_win=21"

demo: deps all venv
	@sh tools/demo.sh $(BUILD)

# arm64 (Raspberry Pi class): the core, the core-only tests and the sfm program
# (all of platform/, the native flags), cross-built with Debian's
# gcc-aarch64-linux-gnu and run under qemu-aarch64-static when it is there
# (qemu-user translates no V4L2 or GPIO ioctls: logic only).
# Dynamic links: test_alloc interposes malloc, which a static libc forbids.
# sfm links arm64 libyaml, libpng, zlib, libgpiod and libapriltag: tools/arm64-sysroot.sh
# unpacks Debian's arm64 .debs into $(XBUILD)/sysroot (nothing installed; the
# .debs are kept in $(XBUILD)/debs, so only the first run needs the network).
# When that is not possible the sfm part is skipped with the reason and the core
# tests still run. The MAVLink headers are the native build's (generated C,
# architecture-independent). tools/arm64-check-sfm.sh runs `sfm --help` and the
# `sfm tracks` run of test_replay under qemu and compares it with the native build.
XBUILD := $(BUILD)-arm64
XCC    := aarch64-linux-gnu-gcc
XAR    := aarch64-linux-gnu-ar
XCORE_OBJ := $(patsubst src/%.c,$(XBUILD)/core/%.o,$(CORE_SRC))
XTESTS := $(XBUILD)/test_jacobians $(XBUILD)/test_alloc $(XBUILD)/test_timing
XSYSROOT := $(XBUILD)/sysroot
XSYSLIB  := $(XSYSROOT)/usr/lib/aarch64-linux-gnu $(XSYSROOT)/lib/aarch64-linux-gnu
XPLAT_OBJ := $(patsubst platform/%.c,$(XBUILD)/plat/%.o,$(PLAT_SRC))
XCFLAGS_PLAT := $(CFLAGS_PLAT) -isystem $(XSYSROOT)/usr/include -isystem $(XSYSROOT)/usr/include/aarch64-linux-gnu
XLDFLAGS := $(foreach d,$(XSYSLIB),-L$(d) -Wl,-rpath-link,$(d))
.PHONY: cross cross-sfm
cross: $(XTESTS)
	@if command -v qemu-aarch64-static >/dev/null; then \
	    for t in $(XTESTS); do qemu-aarch64-static -L /usr/aarch64-linux-gnu $$t | tail -n 1 || exit 1; done; \
	else echo "cross: built $(XTESTS); qemu-aarch64-static not installed, not run"; fi
	@if sh tools/arm64-sysroot.sh $(XSYSROOT) $(XBUILD)/debs; then \
	    $(MAKE) --no-print-directory cross-sfm || exit 1; \
	else echo "cross: SKIPPED $(XBUILD)/sfm: no arm64 libyaml/libpng/zlib/libgpiod/libapriltag (reason above); the core tests above ran"; fi
cross-sfm: $(XBUILD)/sfm $(BUILD)/sfm
	@if command -v qemu-aarch64-static >/dev/null; then \
	    sh tools/arm64-check-sfm.sh $(BUILD)/sfm $(XBUILD)/sfm $(XSYSROOT) $(XBUILD)/check; \
	else echo "cross: built $(XBUILD)/sfm; qemu-aarch64-static not installed, not run"; fi
$(XBUILD)/core/%.o: src/%.c $(wildcard include/*.h src/*.h)
	@command -v $(XCC) >/dev/null || sh tools/install-deps.sh cross
	@mkdir -p $(dir $@)
	$(XCC) $(CFLAGS_CORE) -c $< -o $@
$(XBUILD)/libsfm.a: $(XCORE_OBJ)
	$(XAR) rcs $@ $^
$(XBUILD)/test_%: tests/unit/test_%.c $(XBUILD)/libsfm.a
	$(XCC) $(CFLAGS_PLAT) -Itests/unit $< $(XBUILD)/libsfm.a $(LDLIBS) -ldl -o $@
$(XSYSROOT)/.ok: tools/arm64-sysroot.sh
	sh tools/arm64-sysroot.sh $(XSYSROOT) $(XBUILD)/debs
$(XBUILD)/plat/%.o: platform/%.c $(wildcard include/*.h platform/*.h) $(XSYSROOT)/.ok
	@command -v $(XCC) >/dev/null || sh tools/install-deps.sh cross
	@mkdir -p $(dir $@)
	$(XCC) $(XCFLAGS_PLAT) -c $< -o $@
$(XBUILD)/plat/mavlink_out.o: XCFLAGS_PLAT += -I$(MAVLINK_DIR)
$(XBUILD)/plat/mavlink_out.o: $(MAVLINK_H)
$(XBUILD)/libsfmplat.a: $(XPLAT_OBJ)
	$(XAR) rcs $@ $^
$(XBUILD)/bench_frames: tests/bench/frames.c $(XBUILD)/libsfmplat.a $(XBUILD)/libsfm.a
	$(XCC) $(XCFLAGS_PLAT) $^ $(XLDFLAGS) -lyaml -lapriltag -lpng -ljpeg -lgpiod $(LDLIBS) -o $@
$(BUILD)/qemu_icount: tools/qemu_icount.c
	$(CC) $(CFLAGS_PLAT) $< -o $@
$(XBUILD)/sfm: $(XBUILD)/plat/sfm_main.o $(XBUILD)/libsfmplat.a $(XBUILD)/libsfm.a
	$(XCC) $^ $(XLDFLAGS) -lyaml -lapriltag -lpng -ljpeg -lgpiod $(LDLIBS) -o $@

clean:
	rm -rf $(BUILD) $(BUILD)-arm64

# libFuzzer harnesses of the input parsers: make fuzz [SECONDS=60], make fuzz-regress
include tests/fuzz/fuzz.mk
include tests/asan.mk
