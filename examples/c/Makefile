# mesh_info through pkg-config, without CMake. With libldf installed under PREFIX:
#
#   export PKG_CONFIG_PATH=PREFIX/lib/pkgconfig
#   make -f examples/c/Makefile            # shared: mesh_info (rpath to libldf's libdir)
#   make -f examples/c/Makefile static     # static: mesh_info_static (libldf.a + Libs.private)
#   make -f examples/c/Makefile O=build/x  # put the programs in build/x
#
# The one-liners these rules run:
#   cc -std=c99 mesh_info.c $(pkg-config --cflags --libs ldf) -o mesh_info
#   cc -std=c99 mesh_info.c $(pkg-config --cflags ldf) $LIBDIR/libldf.a \
#      <pkg-config --static --libs ldf, minus -L/-lldf> -o mesh_info_static

PKG_CONFIG ?= pkg-config
CC ?= cc
O ?= .
SRC := $(dir $(lastword $(MAKEFILE_LIST)))mesh_info.c

CFLAGS ?= -O2
CFLAGS += -std=c99 -Wall -Wextra -Wpedantic $(shell $(PKG_CONFIG) --cflags ldf)
LDF_LIBDIR := $(shell $(PKG_CONFIG) --variable=libdir ldf)
# Libs.private of ldf.pc: the libraries Rust's std needs when libldf.a is linked.
LDF_STATIC_DEPS := $(filter-out -L% -lldf,$(shell $(PKG_CONFIG) --static --libs ldf))

all: $(O)/mesh_info
static: $(O)/mesh_info_static

$(O)/mesh_info: $(SRC)
	@mkdir -p $(O)
	$(CC) $(CFLAGS) $< $(shell $(PKG_CONFIG) --libs ldf) -Wl,-rpath,$(LDF_LIBDIR) -o $@

$(O)/mesh_info_static: $(SRC)
	@mkdir -p $(O)
	$(CC) $(CFLAGS) $< $(LDF_LIBDIR)/libldf.a $(LDF_STATIC_DEPS) -o $@

clean:
	rm -f $(O)/mesh_info $(O)/mesh_info_static

.PHONY: all static clean
