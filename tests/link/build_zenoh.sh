#!/usr/bin/env bash
# Builds the zenoh/ROS 2 bridge of the two-site tests (tests/link/zenoh_bridge/:
# zenoh 1.10.2 + zenoh-plugin-ros2dds 1.10.2, linked statically) into a cache
# outside the clone, and prints the binary's path. A no-op when the cache holds a
# binary built from the same sources with the same rustc. Needs the network the
# first time (crates.io; apt for clang/libclang/cmake, which the plugin's cyclors
# needs to build Cyclone DDS), so run it OUTSIDE tests/isolated.sh.
#
#   tests/link/build_zenoh.sh          # build if needed, print the binary's path
#   tests/link/build_zenoh.sh --check  # exit 0 if the cache is good, 1 if not
#
# Cache: $HSMM_ZENOH_CACHE, else ${XDG_CACHE_HOME:-~/.cache}/hsmm-teleop/zenoh-1.10.2.
# A first build: 22.5 CPU-minutes (60 min wall on 2 cores shared with other builds;
# about 12-20 min on 2 free cores). See docs/link.md.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
src="$here/zenoh_bridge"
cache="${HSMM_ZENOH_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/hsmm-teleop/zenoh-1.10.2}"
bin="$cache/bin/hsmm-zenoh-bridge"
stamp="$cache/bin/.stamp"

want="$( (cat "$src/Cargo.toml" "$src/Cargo.lock" "$src/src/main.rs"; rustc -V) | sha256sum | cut -d' ' -f1)"
if [ -x "$bin" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    echo "$bin"
    exit 0
fi
[ "${1:-}" = "--check" ] && exit 1

missing=()
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v clang >/dev/null 2>&1 || missing+=(clang)
ls /usr/lib/llvm-*/lib/libclang.so >/dev/null 2>&1 || ls /usr/lib/*/libclang*.so >/dev/null 2>&1 \
    || missing+=(libclang-dev)
if [ "${#missing[@]}" -gt 0 ]; then
    echo "build_zenoh: installing ${missing[*]}" >&2
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}"
fi

mkdir -p "$cache/bin"
echo "build_zenoh: building the zenoh bridge into $cache (first time: 12-20 min on 2 free cores)" >&2
t0=$(date +%s)
nice -n "${HSMM_ZENOH_NICE:-10}" cargo build --release --locked --quiet \
    --manifest-path "$src/Cargo.toml" --target-dir "$cache/target" >&2
cp "$cache/target/release/hsmm-zenoh-bridge" "$bin.tmp"
mv "$bin.tmp" "$bin"
echo "$want" > "$stamp"
echo "build_zenoh: built in $(( $(date +%s) - t0 )) s" >&2
echo "$bin"
