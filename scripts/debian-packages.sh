#!/usr/bin/env bash
# Installs the Debian packages named as arguments that are not installed yet (apt-get, as
# root), so a make target can name what it needs and run on a fresh machine or a prepared one.
# Where they cannot be installed it fails and says why: no dpkg/apt-get (not a Debian-family
# machine: install the equivalents by hand, or use `make fmus-linux`, which needs none), not
# root, or apt-get failing (no network, or a release without these packages: the names are
# Debian 12's, where rustc-web and rust-web-src give a toolchain new enough for the crates).
set -euo pipefail
fail() {
    echo "debian-packages.sh: $*" >&2
    exit 1
}
missing=()
if command -v dpkg-query >/dev/null; then
    for package in "$@"; do
        status=$(dpkg-query -W -f='${Status}' "$package" 2>/dev/null || true)
        [[ "$status" == "install ok installed" ]] || missing+=("$package")
    done
else
    missing=("$@")
fi
[[ ${#missing[@]} -eq 0 ]] && exit 0
command -v apt-get >/dev/null \
    || fail "${missing[*]} needed, and this machine has no apt-get (not Debian-family): install them by hand"
[[ $(id -u) -eq 0 ]] || fail "${missing[*]} missing; installing them needs root (apt-get)"
echo "debian-packages.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq || fail "apt-get update failed (network, or the package sources): cannot install ${missing[*]}"
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
    || fail "apt-get could not install ${missing[*]} (see above; the names are Debian 12's)"
