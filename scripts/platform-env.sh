#!/usr/bin/env bash
# Prepares, once, what the platform tests (python-tests/test_platforms.py) run in, under DIR:
# - DIR/bullseye: a Debian 11 userland (glibc 2.31, Python 3.9) made by debootstrap, with
#   fmpy and its dependencies (python-tests/requirements-debian11.txt) unpacked from wheels
#   fetched on the host (pip in the chroot does not trust the host's certificates);
# - DIR/wine: a Wine prefix, initialised (the first wineboot takes a while).
# Each part is redone only when its stamp is missing, so the script is cheap on a prepared
# machine. Needs root (debootstrap, chroot), the network the first time (deb.debian.org, PyPI)
# and the packages the Makefile's platform-env installs; whatever is missing, it stops and says
# what, so `make test` never runs without the platform checks. A lock file serialises
# concurrent runs on the same DIR.
set -euo pipefail
dir=${1:?usage: platform-env.sh DIR}
here=$(cd "$(dirname "$0")/.." && pwd)
python=${PYTHON_VENV:-$here/.venv/bin/python}
fail() {
    echo "platform-env: $*" >&2
    exit 1
}
[[ $(uname -m) == x86_64 ]] || fail "the platform checks run x86-64 binaries (a Debian 11 amd64 chroot, Wine 64-bit); this machine is $(uname -m)"
[[ $(id -u) -eq 0 ]] || fail "debootstrap and chroot need root: run make test as root, or make platform-env once as root"
for tool in debootstrap chroot wine wineboot wineserver; do
    command -v "$tool" >/dev/null || fail "$tool is missing (make platform-env installs it with apt-get)"
done
mkdir -p "$dir"
exec 9>"$dir/.lock"
flock 9

chroot_dir=$dir/bullseye
if [[ ! -f $chroot_dir/.lario-ready ]]; then
    echo "platform-env: debootstrap Debian 11 (bullseye) into $chroot_dir"
    rm -rf "$chroot_dir"
    debootstrap --variant=minbase --include=python3 bullseye "$chroot_dir" \
        http://deb.debian.org/debian >"$dir/debootstrap.log" 2>&1 \
        || { tail -20 "$dir/debootstrap.log" >&2
             fail "debootstrap of Debian 11 failed (it needs deb.debian.org); log: $dir/debootstrap.log"; }
    touch "$chroot_dir/.lario-ready"
fi

requirements=$here/python-tests/requirements-debian11.txt
site=$chroot_dir/opt/lario-python
stamp=$site/.requirements
if ! cmp -s "$requirements" "$stamp"; then
    echo "platform-env: fmpy for the chroot's Python 3.9 into $site"
    wheels=$(mktemp -d)
    "$python" -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.9 \
        --platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 \
        -d "$wheels" -r "$requirements" \
        || fail "pip could not download the chroot's wheels ($requirements)"
    rm -rf "$site"
    mkdir -p "$site"
    for wheel in "$wheels"/*.whl; do
        "$python" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' "$wheel" "$site"
    done
    rm -rf "$wheels"
    cp "$requirements" "$stamp"
fi

prefix=$dir/wine
if [[ ! -f $prefix/.lario-ready ]]; then
    echo "platform-env: Wine prefix in $prefix"
    rm -rf "$prefix"
    WINEPREFIX=$prefix WINEDEBUG=-all WINEDLLOVERRIDES="mscoree,mshtml=" wineboot --init \
        >"$dir/wineboot.log" 2>&1 \
        || { tail -20 "$dir/wineboot.log" >&2; fail "wineboot failed; log: $dir/wineboot.log"; }
    WINEPREFIX=$prefix wineserver --wait || true
    touch "$prefix/.lario-ready"
fi
