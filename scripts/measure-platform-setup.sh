#!/usr/bin/env bash
# Measures, from scratch, what `make test` spends on the platform builds and checks, the way CI
# meets them (a clean clone, no target/, no .venv, no platform environment), step by step:
#
#   scripts/measure-platform-setup.sh SCRATCH_DIR [--apt]
#
# SCRATCH_DIR (created, must not exist) gets the clean clone of the current commit, its own
# cargo-zigbuild install root (the Makefile installs it on first use there, because ~/.cargo/bin
# is left off PATH) and its own platform environment (debootstrap, Wine prefix). With --apt it
# first times the Debian packages the platform targets install (scripts/debian-packages.sh) in a
# fresh Debian 12 minbase chroot, since they are already installed on this machine. Crates and
# wheels come from the machine's cargo and pip caches when they are there (CI downloads them).
# Prints one line per step (wall and CPU seconds, the load average after it) and writes them
# to SCRATCH_DIR/times.txt. Needs root.
set -euo pipefail
scratch=${1:?usage: measure-platform-setup.sh SCRATCH_DIR [--apt]}
with_apt=${2:-}
here=$(cd "$(dirname "$0")/.." && pwd)
[[ ! -e $scratch ]] || { echo "$scratch exists" >&2; exit 1; }
mkdir -p "$scratch"
scratch=$(cd "$scratch" && pwd)
times=$scratch/times.txt
: >"$times"

# One step: its wall time, and the CPU time (user + system) of it and its children, which on a
# shared, loaded machine says more about a 2-core CI machine than the wall time does.
step() {
    local name=$1
    shift
    local start=$SECONDS
    echo "== $name: $*" >&2
    /usr/bin/time -f '%U %S' -o "$scratch/$name.cpu" "$@" >"$scratch/$name.log" 2>&1 \
        || { tail -30 "$scratch/$name.log" >&2; echo "$name failed" >&2; exit 1; }
    local cpu
    cpu=$(awk '{printf "%d", $1 + $2}' "$scratch/$name.cpu")
    printf '%-16s wall %6d s   cpu %6d s   load %s\n' "$name" $((SECONDS - start)) "$cpu" \
        "$(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$times"
}

if [[ $with_apt == --apt ]]; then
    packages=$(sed -n 's/^\(WINDOWS_PACKAGES\|TEST_PACKAGES\) *:= *//p' "$here/Makefile" | tr '\n' ' ')
    root=$scratch/bookworm
    step apt-chroot debootstrap --variant=minbase bookworm "$root" http://deb.debian.org/debian
    cp /etc/apt/sources.list.d/debian.sources "$root/etc/apt/sources.list.d/" 2>/dev/null || true
    mount -t proc proc "$root/proc"
    trap 'umount "$root/proc" 2>/dev/null || true' EXIT
    cp "$here/scripts/debian-packages.sh" "$root/tmp/"
    # shellcheck disable=SC2086
    step apt-packages chroot "$root" /tmp/debian-packages.sh $packages
    umount "$root/proc"
    trap - EXIT
    rm -rf "$root"
fi

clone=$scratch/lario
git clone --quiet --no-hardlinks "$here" "$clone"
git -C "$clone" checkout --quiet "$(git -C "$here" rev-parse HEAD)"
# PATH with rustup's cargo and rustc but without ~/.cargo/bin's cargo-zigbuild.
mkdir -p "$scratch/bin"
for tool in cargo rustc rustdoc rustup; do ln -s "$(command -v $tool)" "$scratch/bin/$tool"; done
export PATH=$scratch/cargo-root/bin:$scratch/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
export CARGO_INSTALL_ROOT=$scratch/cargo-root
unset CARGO_TARGET_DIR
cd "$clone"
platforms=$scratch/platforms
step venv make venv
step linux-lib make linux-lib
step windows-lib make windows-lib
step fmus make fmus
step platform-env make platform-env PLATFORM_DIR="$platforms"
step platform-tests env LARIO_PLATFORM_DIR="$platforms" .venv/bin/python -m pytest -q \
    --durations=0 python-tests/test_platforms.py python-tests/test_ssp.py python-tests/test_fmpy_defaults.py
step cargo-test cargo test --workspace
step pytest-all env LARIO_PLATFORM_DIR="$platforms" .venv/bin/python -m pytest -q --durations=15 python-tests
echo "times in $times; logs in $scratch/*.log" >&2
