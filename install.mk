# The installed library (issue 17), included by the Makefile:
#   make install   PREFIX=DIR (default /usr/local), DESTDIR for staging
#   make uninstall PREFIX=DIR  removes exactly the files install wrote
#   make shared    builds the shared library only
# Installed: lib/libturbodiag.a, lib/libturbodiag.so.VERSION with the links
# libturbodiag.so.MAJOR (the soname) and libturbodiag.so, include/turbodiag.h
# and include/turbodiag/*.h, lib/pkgconfig/turbodiag.pc, bin/simulate and
# bin/diagnose.  The shared library is built from its own tree of
# position-independent objects ($(BUILD)/pic), so the static library, the
# programs, the tests and the benchmarks keep the objects they had.

PREFIX     ?= /usr/local
DESTDIR    ?=
BINDIR     ?= $(PREFIX)/bin
LIBDIR     ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
PCDIR      ?= $(LIBDIR)/pkgconfig
INSTALL    ?= install

# The version is the one the reports show (turbodiag/version.h); the
# soname carries its major number, raised on an incompatible ABI change.
TD_VERSION_NUM := $(shell sed -n 's/^\#define TD_VERSION "\(.*\)"/\1/p' include/turbodiag/version.h)
TD_SOMAJOR     := $(firstword $(subst ., ,$(TD_VERSION_NUM)))
SHLIB_NAME     := libturbodiag.so.$(TD_VERSION_NUM)
SHLIB_SONAME   := libturbodiag.so.$(TD_SOMAJOR)
SHLIB          := $(BUILD)/$(SHLIB_NAME)

PIC_OBJ  := $(LIB_SRC:%.c=$(BUILD)/pic/%.o)
PUB_HDR  := $(sort $(wildcard include/turbodiag/*.h))

.PHONY: shared install uninstall

shared: $(SHLIB)

$(BUILD)/pic/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -fPIC -c $< -o $@

# The integrator's kernels at KERNEL_OPT, as in the static library.
$(KERNEL_OBJ:$(BUILD)/%=$(BUILD)/pic/%): OPT = $(KERNEL_OPT)
$(BUILD)/pic/src/coupling/coupling.o: CFLAGS += $(PACKET_CFLAGS)

# The report page's generated asset header, as for the static object.
$(BUILD)/pic/src/report/html.o: $(REPORT_ASSET_H)
$(BUILD)/pic/src/report/html.o: CPPFLAGS += -I$(BUILD)/gen

# --no-undefined: every symbol the library needs is resolved at its own
# link, so that a program needs nothing but -lturbodiag to use it.
$(SHLIB): $(PIC_OBJ)
	@mkdir -p $(dir $@)
	$(CC) -shared -Wl,-soname,$(SHLIB_SONAME) -Wl,--no-undefined $(LDFLAGS) \
	    -o $@ $(PIC_OBJ) $(LDLIBS)

# The tests build the examples against an installed copy
# (tests/test_install.c), so check builds the shared library first; the
# install test and the header test get the compiler and flags of the build.
check: $(SHLIB)
TD_INSTALL_TEST_DEFS = -DTD_TEST_CC='"$(CC)"' -DTD_TEST_SAN='"$(SAN)"' \
    -DTD_TEST_OPT='"$(OPT)"' -DTD_TEST_BUILD='"$(BUILD)"' -DTD_TEST_WARN='"$(WARN)"'
$(BUILD)/tests/test_install.o $(BUILD)/tests/test_headers.o: CPPFLAGS += $(TD_INSTALL_TEST_DEFS)
$(BUILD)/tests/test_install.o $(BUILD)/tests/test_headers.o: install.mk

# turbodiag.pc: the dependencies with a pkg-config file are Requires.private
# (their flags come with `pkg-config --static`), the others Libs.private.
# libsndfile is the exception, named as -lsndfile: Debian 12's sndfile.pc
# lists -lmp3lame among its private libraries while libsndfile1-dev does
# not depend on libmp3lame-dev, so through Requires.private every
# `pkg-config --static` link of turbodiag would fail on a stock Debian 12
# ("cannot find -lmp3lame"); Debian ships no static libsndfile anyway, so
# a static link takes the shared one, which brings its own codecs.
# Written under a temporary name and renamed, so that an interrupted
# install leaves no half file.
TD_PC_REQUIRES     := $(filter-out sndfile,$(PKGS))
TD_PC_LIBS_PRIVATE := $(if $(filter sndfile,$(PKGS)),-lsndfile) $(SYS_LIBS)
define TD_PC_BODY
prefix=$(PREFIX)
libdir=$(patsubst $(PREFIX)/%,$${prefix}/%,$(LIBDIR))
includedir=$(patsubst $(PREFIX)/%,$${prefix}/%,$(INCLUDEDIR))

Name: turbodiag
Description: Simulation and vibration diagnosis of steam-turbine rotor trains
Version: $(TD_VERSION_NUM)
Requires.private: $(TD_PC_REQUIRES)
Cflags: -I$${includedir}
Libs: -L$${libdir} -lturbodiag
Libs.private: $(TD_PC_LIBS_PRIVATE)
endef
export TD_PC_BODY

install: $(LIB) $(SHLIB) $(PROGRAMS)
	$(INSTALL) -d $(DESTDIR)$(BINDIR) $(DESTDIR)$(LIBDIR) $(DESTDIR)$(PCDIR) \
	    $(DESTDIR)$(INCLUDEDIR)/turbodiag
	$(INSTALL) -m 644 $(LIB) $(DESTDIR)$(LIBDIR)/libturbodiag.a
	$(INSTALL) -m 755 $(SHLIB) $(DESTDIR)$(LIBDIR)/$(SHLIB_NAME)
	ln -sf $(SHLIB_NAME) $(DESTDIR)$(LIBDIR)/$(SHLIB_SONAME)
	ln -sf $(SHLIB_SONAME) $(DESTDIR)$(LIBDIR)/libturbodiag.so
	$(INSTALL) -m 644 include/turbodiag.h $(DESTDIR)$(INCLUDEDIR)/turbodiag.h
	$(INSTALL) -m 644 $(PUB_HDR) $(DESTDIR)$(INCLUDEDIR)/turbodiag/
	$(INSTALL) -m 755 $(PROGRAMS) $(DESTDIR)$(BINDIR)/
	printf '%s\n' "$$TD_PC_BODY" > $(DESTDIR)$(PCDIR)/turbodiag.pc.tmp
	mv -f $(DESTDIR)$(PCDIR)/turbodiag.pc.tmp $(DESTDIR)$(PCDIR)/turbodiag.pc

# Only what install wrote: the standard folders (bin, lib, lib/pkgconfig,
# include) may hold other software and stay; include/turbodiag is ours and
# goes when it is empty.
uninstall:
	rm -f $(DESTDIR)$(LIBDIR)/libturbodiag.a $(DESTDIR)$(LIBDIR)/$(SHLIB_NAME) \
	    $(DESTDIR)$(LIBDIR)/$(SHLIB_SONAME) $(DESTDIR)$(LIBDIR)/libturbodiag.so \
	    $(DESTDIR)$(INCLUDEDIR)/turbodiag.h $(DESTDIR)$(PCDIR)/turbodiag.pc \
	    $(PUB_HDR:include/turbodiag/%=$(DESTDIR)$(INCLUDEDIR)/turbodiag/%) \
	    $(PROGRAMS:$(BIN)/%=$(DESTDIR)$(BINDIR)/%)
	d=$(DESTDIR)$(INCLUDEDIR)/turbodiag; \
	if [ -d "$$d" ] && [ -z "$$(ls -A "$$d")" ]; then rmdir "$$d"; fi
