#!/bin/sh
# `make fuzz`: a long campaign of tests/fuzz_fmi.rs, the same generators CI runs for a few
# thousand cases. cargo-fuzz needs a nightly toolchain, which this project's machines do not
# have, so the campaign is the suite's own generators for many cases on every core.
#   LARIO_FUZZ_CASES (default 1000000), LARIO_FUZZ_SEED (default: the time), LARIO_FUZZ_THREADS
#   (default: the CPU count).
set -eu
cd "$(dirname "$0")/.."
: "${LARIO_FUZZ_CASES:=1000000}"
: "${LARIO_FUZZ_SEED:=$(date +%s)}"
: "${LARIO_FUZZ_THREADS:=$(nproc 2>/dev/null || echo 1)}"
export LARIO_FUZZ_CASES LARIO_FUZZ_SEED LARIO_FUZZ_THREADS
echo "fuzz: $LARIO_FUZZ_CASES cases per campaign, seed $LARIO_FUZZ_SEED, $LARIO_FUZZ_THREADS threads"
start=$(date +%s)
cargo test --release --quiet --test fuzz_fmi -- --nocapture --test-threads 1
echo "fuzz: done in $(( $(date +%s) - start )) s"
