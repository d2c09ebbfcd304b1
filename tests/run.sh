#!/usr/bin/env bash
# The test command: sets up everything on a fresh machine (Debian tools, the Python
# venv of the Cyclone DDS test world), builds the workspace, then runs every Rust
# and Python test inside a private network namespace that holds only loopback, so
# no DDS discovery traffic can leave this machine.
#
#   tests/run.sh            # everything, then the real-ROS 2 tier (tests/ros2/)
#   tests/run.sh --quick    # Rust tests only (no Python world, no ROS 2)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

quick=false
[ "${1:-}" = "--quick" ] && quick=true

echo "== setup"
tests/setup_world.sh
# Build outside the namespace (crates may need downloading), test inside it.
cargo test --workspace --no-run --quiet
cargo build --workspace --bins --examples --quiet
if ! $quick; then
    # the zenoh/DDS bridge of tests/test_two_site_zenoh.py, cached outside the clone
    # (a first build ~15 min on 2 cores; a no-op afterwards)
    tests/link/build_zenoh.sh >/dev/null
fi

echo "== Rust tests (isolated network namespace)"
tests/isolated.sh cargo test --workspace --offline --quiet

if ! $quick; then
    echo "== Python test world and wire tests (isolated network namespace)"
    tests/isolated.sh env HSMM_REQUIRE_ZENOH=1 .venv/bin/python -m pytest -q -p no:cacheprovider \
        tests --ignore=tests/ros2

    # ROS 2 from ../shared/ros2 unless one is sourced; its own summary line
    # "ros2 tier: N checks, M passed".
    echo "== real ROS 2 tier (isolated network namespace)"
    tests/ros2/tier.sh
fi
