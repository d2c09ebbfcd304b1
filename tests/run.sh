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
if ! $quick && [ -z "${ROS_DISTRO:-}" ] && [ -f ../shared/ros2/install.sh ]; then
    # The ROS 2 prefix the tier uses (tests/ros2/tier.sh installs it too, a no-op
    # then): the Python suite's checks against ROS 2's own Cyclone DDS
    # (test_security.py) need it, and would be skipped on a fresh machine.
    bash ../shared/ros2/install.sh /opt/ros/jazzy >/dev/null
fi
zenoh_pid=""
zenoh_log="$(mktemp -t hsmm-zenoh-build.XXXXXX)"
if ! $quick; then
    # The zenoh/DDS bridge of tests/test_two_site_zenoh.py, cached outside the clone
    # (a no-op once built). A first build is 10-25 min of CPU on 2 cores: it runs in
    # the background at the lowest priority (nice 19: a test at nice 0 gets ~98 % of
    # a contended core) while the workspace builds and the other tests run, and is
    # waited for just before the one test that needs it. After setup_world.sh: both
    # may apt-get install.
    HSMM_ZENOH_NICE=19 tests/link/build_zenoh.sh >"$zenoh_log" 2>&1 &
    zenoh_pid=$!
fi
# Build outside the namespace (crates may need downloading), test inside it.
cargo test --workspace --no-run --quiet
cargo build --workspace --bins --examples --quiet

echo "== Rust tests (isolated network namespace)"
tests/isolated.sh cargo test --workspace --offline --quiet

if ! $quick; then
    echo "== Python test world and wire tests (isolated network namespace)"
    # with_cores.sh: a crash of the suite's process prints its native backtrace.
    tests/with_cores.sh tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider \
        tests --ignore=tests/ros2 --ignore=tests/test_two_site_zenoh.py

    echo "== zenoh bridge test (waits for the bridge build started at setup)"
    t0=$(date +%s)
    if ! wait "$zenoh_pid"; then
        cat "$zenoh_log" >&2
        echo "tests/run.sh: tests/link/build_zenoh.sh failed (its output above)" >&2
        exit 1
    fi
    grep -h "build_zenoh: built in" "$zenoh_log" || true
    echo "(waited $(( $(date +%s) - t0 )) s for the bridge build)"
    tests/isolated.sh env HSMM_REQUIRE_ZENOH=1 .venv/bin/python -m pytest -q -p no:cacheprovider \
        tests/test_two_site_zenoh.py

    # ROS 2 from ../shared/ros2 unless one is sourced; its own summary line
    # "ros2 tier: N checks, M passed".
    echo "== real ROS 2 tier (isolated network namespace)"
    tests/ros2/tier.sh
fi
