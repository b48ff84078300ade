# lario: the two commands for a fresh machine are `make demo` and `make test`.
# They install what they need on first use: crates through cargo, Python packages into a
# project-local .venv, Debian packages through apt-get (the platform builds and their tests).

VENV    := .venv
PYTHON  ?= python3
PIP     := $(VENV)/bin/pip
PYTEST  := $(VENV)/bin/python -m pytest
COSIM   := $(VENV)/bin/lario-cosim

# The Linux library is linked against glibc 2.17 by cargo-zigbuild, with zig from the venv.
ZIGBUILD_VERSION := 0.25.0
LINUX_TARGET     := x86_64-unknown-linux-gnu
LINUX_LIB        := target/$(LINUX_TARGET)/release/liblario.so
# The Windows DLL: Debian's Rust toolchain builds the standard library from its sources
# (-Zbuild-std; rustup's toolchains here have no Windows std), mingw-w64 links it. Its own
# target dir keeps Debian's rustc and rustup's from invalidating each other's builds.
WINDOWS_TARGET   := x86_64-pc-windows-gnu
WINDOWS_DIR      := target/windows
WINDOWS_DLL      := $(WINDOWS_DIR)/$(WINDOWS_TARGET)/release/lario.dll
WINDOWS_PACKAGES := rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64 binutils
# What the platform tests run on: a Debian 11 (glibc 2.31) userland and Wine.
TEST_PACKAGES    := debootstrap wine wine64 binutils
# What the SSP engines of python-tests/test_ssp.py load: Ecos's library (ecospy) links libtbb.
ENGINE_PACKAGES  := libtbb12
PLATFORM_DIR     ?= /var/cache/lario/platforms

.PHONY: demo test fmus fmus-linux linux-lib windows-lib platform-env xml venv bench clean fuzz memcheck

## venv: the project-local virtual environment with pinned packages and lario_cosim installed
venv: $(VENV)/.installed

$(VENV)/.installed: python-tests/requirements.txt python/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet -r python-tests/requirements.txt
	$(PIP) install --quiet --no-deps -e python
	touch $@

## linux-lib: the library for binaries/linux64, needing nothing above GLIBC_2.17
## (fmu-build asserts it)
linux-lib: venv
	@cargo-zigbuild --version 2>/dev/null | grep -qx 'cargo-zigbuild $(ZIGBUILD_VERSION)' \
	  || cargo install --locked --quiet cargo-zigbuild --version $(ZIGBUILD_VERSION)
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" cargo zigbuild --release --quiet --lib -p lario --target $(LINUX_TARGET).2.17

## windows-lib: the DLL for binaries/win64
windows-lib:
	scripts/debian-packages.sh $(WINDOWS_PACKAGES)
	RUSTC_BOOTSTRAP=1 RUSTC=/usr/bin/rustc \
	  CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc \
	  /usr/bin/cargo build --release --quiet --lib -p lario --target $(WINDOWS_TARGET) \
	  -Zbuild-std=std,panic_unwind --target-dir $(WINDOWS_DIR)

## fmus: dist/*.fmu with the Linux (glibc 2.17) and Windows binaries; also the `lario` binary
## (target/release/lario) that the Monte Carlo campaign and the Python checks call
fmus: linux-lib windows-lib
	cargo run --release --quiet -p fmu-build -- --linux64 $(LINUX_LIB) --win64 $(WINDOWS_DLL)
	cargo build --release --quiet --bin lario

## fmus-linux: the same FMUs with the Linux binary only (quicker: no Windows build)
fmus-linux: linux-lib
	cargo run --release --quiet -p fmu-build -- --linux64 $(LINUX_LIB)
	cargo build --release --quiet --bin lario

## platform-env: the Debian 11 chroot and the Wine prefix the platform tests run in
platform-env: venv
	scripts/debian-packages.sh $(TEST_PACKAGES)
	scripts/platform-env.sh $(PLATFORM_DIR)

## xml: regenerate the committed modelDescription/*.xml from the variable tables
xml:
	cargo run --quiet -p fmu-build -- --xml-only

## demo: the main job on the embedded default (the real record where the data folder is):
## the paper's 2160-hour case with all four strategies, then the plant replay of 2000
demo: venv fmus-linux
	$(COSIM) simulate --strategies all --out out/demo
	$(COSIM) replay --out out/demo/replay

## test: cargo test plus pytest, including the platform checks (Debian 11 chroot, Wine)
test: venv fmus platform-env
	scripts/debian-packages.sh $(ENGINE_PACKAGES)
	cargo test --workspace
	LARIO_PLATFORM_DIR=$(PLATFORM_DIR) $(PYTEST) python-tests -q

## fuzz: a long campaign of the fuzz suite CI runs briefly (1 000 000 cases; scripts/fuzz.sh)
fuzz:
	sh scripts/fuzz.sh

## memcheck: the C-API tests and fuzzed sequences under valgrind (scripts/memcheck.sh)
memcheck:
	sh scripts/memcheck.sh

## bench: criterion benchmarks (not part of test)
bench:
	cargo bench --workspace

clean:
	rm -rf dist out target $(VENV)
