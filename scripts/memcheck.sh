#!/bin/sh
# `make memcheck`: the tests that call the exported C functions (tests/fmi2_c_api.rs,
# tests/hardening.rs) and a few hundred fuzzed call sequences and states (tests/fuzz_fmi.rs)
# under valgrind's memcheck. Fails on any memory error or definite leak. Installs valgrind
# through apt-get on first use where it is missing.
set -eu
cd "$(dirname "$0")/.."
if ! command -v valgrind >/dev/null 2>&1; then
    apt-get update -qq && apt-get install -y -qq valgrind
fi
: "${LARIO_FUZZ_CASES:=300}"
export LARIO_FUZZ_CASES LARIO_FUZZ_HANG_S=3600 LARIO_FUZZ_THREADS=1
status=0
for test in fmi2_c_api hardening fuzz_fmi; do
    binary=$(cargo test --release --test "$test" --no-run 2>&1 \
        | sed -n "s|.*Executable tests/$test.rs (\(.*\))|\1|p" | tail -n 1)
    if [ -z "$binary" ]; then
        echo "memcheck: could not build tests/$test.rs" >&2
        exit 1
    fi
    echo "memcheck: $binary"
    valgrind --quiet --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
        --show-leak-kinds=definite "$binary" --test-threads 1 || status=$?
    [ "$status" -eq 0 ] || { echo "memcheck: tests/$test.rs failed under valgrind (status $status)" >&2; exit "$status"; }
done
echo "memcheck: 0 errors, 0 definite leaks"
