# lario: the two commands for a fresh machine are `make demo` and `make test`.
# They install what they need: crates through cargo, Python packages into a project-local .venv.

VENV    := .venv
PYTHON  ?= python3
PIP     := $(VENV)/bin/pip
PYTEST  := $(VENV)/bin/python -m pytest
COSIM   := $(VENV)/bin/lario-cosim

.PHONY: demo test fmus xml venv bench clean fuzz memcheck

## venv: the project-local virtual environment with pinned packages and lario_cosim installed
venv: $(VENV)/.installed

$(VENV)/.installed: python-tests/requirements.txt python/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet -r python-tests/requirements.txt
	$(PIP) install --quiet --no-deps -e python
	touch $@

## fmus: build the library in release mode and package dist/*.fmu; also build the `lario`
## binary (target/release/lario) that the Monte Carlo campaign and the Python checks call
fmus:
	cargo run --release --quiet -p fmu-build
	cargo build --release --quiet --bin lario

## xml: regenerate the committed modelDescription/*.xml from the variable tables
xml:
	cargo run --quiet -p fmu-build -- --xml-only

## demo: the main job on the embedded default (the real record where the data folder is):
## the paper's 2160-hour case with all four strategies, then the plant replay of 2000
demo: venv fmus
	$(COSIM) simulate --strategies all --out out/demo
	$(COSIM) replay --out out/demo/replay

## test: cargo test plus pytest
test: venv fmus
	cargo test --workspace
	$(PYTEST) python-tests -q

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
