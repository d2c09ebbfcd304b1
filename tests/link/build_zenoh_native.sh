#!/usr/bin/env bash
# Builds the native-zenoh probe (tests/link/zenoh_native/: ros2-client 0.12.1 with
# `default-features = false, features = ["zenoh"]`, i.e. no DDS; zenoh 1.10.2) into
# a cache outside the clone, and prints the binary's path. A no-op when the cache
# holds a binary built from the same sources with the same rustc. Needs the network
# the first time (crates.io), so run it OUTSIDE tests/isolated.sh. Not run by
# tests/run.sh (docs/link.md).
#
#   tests/link/build_zenoh_native.sh          # build if needed, print the binary's path
#   tests/link/build_zenoh_native.sh --check  # exit 0 if the cache is good, 1 if not
#
# Cache: $HSMM_ZENOH_NATIVE_CACHE, else ${XDG_CACHE_HOME:-~/.cache}/hsmm-teleop/zenoh-native.
# A first build starts its target dir as a copy of the bridge's (build_zenoh.sh),
# if that exists: the dependencies both share with the same features are not
# compiled again (zenoh itself is: its features differ by unification).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
src="$here/zenoh_native"
base="${XDG_CACHE_HOME:-$HOME/.cache}/hsmm-teleop"
cache="${HSMM_ZENOH_NATIVE_CACHE:-$base/zenoh-native}"
bridge_target="${HSMM_ZENOH_CACHE:-$base/zenoh-1.10.2}/target"
bin="$cache/bin/hsmm-zenoh-native"
stamp="$cache/bin/.stamp"

want="$( (cat "$src/Cargo.toml" "$src/Cargo.lock" "$src/src/main.rs"; rustc -V) | sha256sum | cut -d' ' -f1)"
if [ -x "$bin" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    echo "$bin"
    exit 0
fi
[ "${1:-}" = "--check" ] && exit 1

mkdir -p "$cache/bin"
if [ ! -d "$cache/target" ] && [ -d "$bridge_target" ]; then
    echo "build_zenoh_native: starting from a copy of $bridge_target" >&2
    cp -a "$bridge_target" "$cache/target.tmp"
    mv "$cache/target.tmp" "$cache/target"
fi
echo "build_zenoh_native: building the probe into $cache" >&2
t0=$(date +%s)
nice -n "${HSMM_ZENOH_NICE:-10}" cargo build --release --locked --quiet -j "${HSMM_ZENOH_JOBS:-2}" \
    --manifest-path "$src/Cargo.toml" --target-dir "$cache/target" >&2
cp "$cache/target/release/hsmm-zenoh-native" "$bin.tmp"
mv "$bin.tmp" "$bin"
echo "$want" > "$stamp"
echo "build_zenoh_native: built in $(( $(date +%s) - t0 )) s" >&2
echo "$bin"
