# turbodiag build.  `make` builds the library and both programs, `make check`
# builds and runs every test, `make sanitize` runs the tests under
# ASan+UBSan, `make valgrind` under memcheck, `make bench` the benchmarks.

CC      ?= cc
BUILD   ?= build
BIN     ?= bin
WERROR  ?= 1
OPT     ?= -O2
SAN     ?=

PKGS     := fftw3 sndfile jansson inih sqlite3 samplerate zlib
# Libraries loaded when first needed, not linked (src/dynlib/dynlib.h):
# libmatio (src/io/matrec.c) brings HDF5, curl, GnuTLS and Kerberos;
# LAPACKE and ARPACK (src/modal) bring LAPACK, OpenBLAS and gfortran;
# libmosquitto (src/alarm/mqtt.c) brings OpenSSL; libpq (src/history/pg.c)
# OpenSSL, GnuTLS, Kerberos and LDAP.  Linked, they cost every run of the
# programs 20 ms of start whether or not it read a MAT file, solved a model,
# sent an alarm or wrote to PostgreSQL (docs/benchmarks.md, issue 23 item
# 10).  Each soname (TD_<NAME>_SONAME in the sources) is read from the
# library the linker would take (the compiler's -print-file-name: Debian
# 12's libmosquitto.pc names a wrong libdir), so that the ABI loaded is the
# one its header describes.  The tests and benchmarks link them (some write
# MAT files or call LAPACK themselves; linking is harmless there).
DLOPEN_PKGS := matio lapacke arpack libmosquitto libpq
soname_of = $(shell objdump -p "$$($(CC) -print-file-name=lib$(1).so)" 2>/dev/null | \
              sed -n 's/^ *SONAME *//p')
MATIO_SONAME     := $(call soname_of,matio)
LAPACKE_SONAME   := $(call soname_of,lapacke)
ARPACK_SONAME    := $(call soname_of,arpack)
MOSQUITTO_SONAME := $(call soname_of,mosquitto)
PQ_SONAME        := $(call soname_of,pq)
DLOPEN_NAMES     := MATIO LAPACKE ARPACK MOSQUITTO PQ
$(foreach v,$(DLOPEN_NAMES),$(if $($(v)_SONAME),,$(error the soname of \
    $(v) was not found: is its -dev package installed (and binutils' objdump)?)))
DLOPEN_DEFS := $(foreach v,$(DLOPEN_NAMES),-DTD_$(v)_SONAME='"$($(v)_SONAME)"')
PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) $(DLOPEN_PKGS))
PKG_LIBS   := $(shell pkg-config --libs $(PKGS))
DLOPEN_LIBS := $(shell pkg-config --libs $(DLOPEN_PKGS)) -llapack -lblas

WARN := -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes \
        -Wmissing-prototypes -Wformat=2 -Wundef -Wvla -Wcast-qual \
        -Wpointer-arith -Wwrite-strings -Wno-format-truncation
ifeq ($(WERROR),1)
WARN += -Werror
endif

CPPFLAGS += -Iinclude -Isrc -Itests/support -I/usr/include/suitesparse $(PKG_CFLAGS) \
            $(DLOPEN_DEFS)
CFLAGS   ?= $(OPT) -g
CFLAGS   += -std=c11 $(WARN) $(SAN) -MMD -MP
LDFLAGS  += $(SAN)
# Libraries without a pkg-config file (also listed in turbodiag.pc).
SYS_LIBS := -lcsv -lklu -lamd -lcolamd -lbtf -lsuitesparseconfig -lm -ldl -pthread
LDLIBS   += $(PKG_LIBS) $(SYS_LIBS)

LIB_SRC  := $(sort $(wildcard src/*/*.c))
LIB_OBJ  := $(LIB_SRC:%.c=$(BUILD)/%.o)
LIB      := $(BUILD)/libturbodiag.a

SIM_SRC  := $(sort $(wildcard simulate/*.c))
DIAG_SRC := $(sort $(wildcard diagnose/*.c))
SIM_OBJ  := $(SIM_SRC:%.c=$(BUILD)/%.o)
DIAG_OBJ := $(DIAG_SRC:%.c=$(BUILD)/%.o)

TEST_SUPPORT_SRC := $(sort $(wildcard tests/support/*.c))
TEST_SUPPORT_OBJ := $(TEST_SUPPORT_SRC:%.c=$(BUILD)/%.o)
TEST_SRC := $(sort $(wildcard tests/test_*.c))
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)

BENCH_SRC := $(sort $(wildcard bench/*.c))
BENCH_BIN := $(BENCH_SRC:bench/%.c=$(BUILD)/bench/%)

TOOL_SRC := $(sort $(wildcard tools/*.c))
TOOL_BIN := $(TOOL_SRC:tools/%.c=$(BUILD)/tools/%)

PROGRAMS := $(BIN)/simulate $(BIN)/diagnose

.SECONDARY:
.PHONY: all check check-baseline sanitize valgrind bench demo eval clean tests
all: $(LIB) $(PROGRAMS)

# The time integrator's kernels at -O3 with unrolled loops: -O3's
# vectorizer handles their short loops over the coupling block and the DOFs
# (-O2's cost model only vectorizes loops without a remainder, and the block
# size is a run-time value), and unrolling halves the loop overhead of the
# sparse products and triangular solves, whose columns hold a handful of
# entries.  Without -ffast-math no floating-point operation is reordered,
# so the results are the same bits as at -O2.  OPT=... on the command line
# (as `make sanitize` passes) applies to these files as well.
KERNEL_OPT ?= -O3 -funroll-loops
KERNEL_OBJ := $(addprefix $(BUILD)/src/,newmark/newmark.o sparse/csc.o sparse/klu.o \
                coupling/coupling.o film/film.o simulate/train.o simulate/element.o \
                spectrum/welch.o analysis/analysis.o io/recording.o)
$(KERNEL_OBJ): OPT = $(KERNEL_OPT)
# The coupling's packet loop is written to vectorise across the packets
# (src/coupling/coupling.c, eval_packets): sqrt without the errno branch
# and selects computed on every packet need these two.  Neither changes a
# result: no operation is reordered, contracted or approximated.
PACKET_CFLAGS := -fno-math-errno -fno-trapping-math
$(BUILD)/src/coupling/coupling.o: CFLAGS += $(PACKET_CFLAGS)
# A kernel listed under a path that no longer exists would silently build at
# OPT (the module rename of eebef94 did that to newmark.c).
$(foreach o,$(KERNEL_OBJ),$(if $(wildcard $(o:$(BUILD)/%.o=%.c)),,\
    $(error KERNEL_OBJ names $(o), but $(o:$(BUILD)/%.o=%.c) does not exist)))

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	$(AR) rcs $@ $^

$(BIN)/simulate: $(SIM_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) -o $@ $(SIM_OBJ) $(LIB) $(LDLIBS)

$(BIN)/diagnose: $(DIAG_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) -o $@ $(DIAG_OBJ) $(LIB) $(LDLIBS)

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(TEST_SUPPORT_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $< $(TEST_SUPPORT_OBJ) $(LIB) $(LDLIBS) $(DLOPEN_LIBS) -lcmocka

$(BUILD)/bench/%: $(BUILD)/bench/%.o $(LIB)
	$(CC) $(LDFLAGS) -o $@ $< $(LIB) $(LDLIBS) $(DLOPEN_LIBS)

$(BUILD)/tools/%: $(BUILD)/tools/%.o $(LIB)
	$(CC) $(LDFLAGS) -o $@ $< $(LIB) $(LDLIBS)

tests: $(TEST_BIN) $(PROGRAMS) $(TOOL_BIN)

# Every test binary runs; tests/run.sh prints one summary line
# "N passed, N failed" that CI reads, and fails if any test failed.
check: tests
	@BIN=$(BIN) TD_TOOLS=$(BUILD)/tools sh tests/run.sh $(TEST_BIN)

# ASan+UBSan build in its own tree so that it never mixes with the normal one.
sanitize:
	$(MAKE) BUILD=build/san BIN=build/san/bin OPT=-O1 \
	    SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" check

# The tests of the time step's kernels on their baseline x86-64 copy (the
# build without TD_KERNEL_CLONES, src/core/kernel.h), in its own tree: on
# an AVX2 processor `make check` runs only the AVX2 copy, and a processor
# without AVX2 runs this one.
BASELINE_TESTS := test_coupling test_newmark test_sparse test_train test_train_lowrank \
                  test_train_film test_elements test_simrun
check-baseline: all
	$(MAKE) BUILD=build/baseline BIN=build/baseline/bin SAN=-DTD_NO_KERNEL_CLONES \
	    $(BASELINE_TESTS:%=build/baseline/tests/%)
	@BIN=$(BIN) TD_TOOLS=$(BUILD)/tools sh tests/run.sh $(BASELINE_TESTS:%=build/baseline/tests/%)

# The test suite under valgrind memcheck; any error or leak fails the run.
valgrind: tests
	@BIN=$(BIN) TD_TOOLS=$(BUILD)/tools TD_VALGRIND=1 sh tests/run.sh $(TEST_BIN)

bench: all $(BENCH_BIN)
	sh bench/run.sh

demo: all
	BIN=$(BIN) sh tools/demo.sh

# The labelled evaluation (docs/evaluation.md): every case of
# fixtures/eval/cases.tsv simulated or generated, diagnosed, and the
# confusion table per fault printed; fails on a false alarm on a healthy or
# noise recording or a missed fault above the detectability limit.
# Then the real recordings (tools/eval_real.sh: CWRU, PHM 2009) from
# EVAL_DATA, default ../shared/data; a data set that is absent is skipped
# with a line saying so.
EVAL_DATA ?= ../shared/data
eval: all $(TOOL_BIN)
	BIN=$(BIN) TOOLS=$(BUILD)/tools EVAL_DIR=$(BUILD)/eval sh tools/eval.sh
	BIN=$(BIN) EVAL_DIR=$(BUILD)/eval EVAL_DATA=$(EVAL_DATA) sh tools/eval_real.sh

clean:
	rm -rf build bin

# The HTML report's chart library (npm, embedded into a generated header)
# and the headless-Chromium check of rendered reports.
include report.mk

# Fuzz targets (libFuzzer, clang): `make fuzz` runs each for a bounded time.
-include fuzz/fuzz.mk

# The installed library (static and shared), headers, turbodiag.pc and
# programs: `make install PREFIX=DIR`, `make uninstall`; the examples.
include install.mk

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
