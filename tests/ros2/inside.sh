#!/usr/bin/env bash
# Inside the private namespace (tests/ros2/tier.sh starts this): sources ROS 2,
# builds the workspace with colcon into target/ros2_ws and runs the checks.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$repo"
# The bundled ROS 2: Debian's python3 first (rclpy is built for it, not for a
# venv on PATH), then its setup. A ROS 2 the user sourced is taken as it is.
if [ -n "${HSMM_ROS2_SETUP:-}" ]; then
    export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
    set +u; source "$HSMM_ROS2_SETUP"; set -u
fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_cyclonedds_cpp}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
unset ROS_LOCALHOST_ONLY ROS_AUTOMATIC_DISCOVERY_RANGE
trap 'ros2 daemon stop >/dev/null 2>&1 || true' EXIT

# The workspace as a user builds it: colcon crawls the repository (hsmm_msgs,
# hsmm_teleop; tests/ros2/baxter_core_msgs is COLCON_IGNOREd there so that it never
# clashes with a real Baxter SDK, and built from a copy here), outside the source
# tree (target/ is ignored by git). hsmm_teleop's cargo build reuses the debug
# binaries tier.sh just built (same target directory, same profile): a no-op.
# Counted as a check by checks.py.
ws="$repo/target/ros2_ws"
mkdir -p "$ws/test_src"
rm -rf "$ws/test_src/baxter_core_msgs"
cp -rp tests/ros2/baxter_core_msgs "$ws/test_src/"   # -p: unchanged files stay built
rm -f "$ws/test_src/baxter_core_msgs/COLCON_IGNORE"
# A build directory configured from the package's old place (before the copy).
cache="$ws/build/baxter_core_msgs/CMakeCache.txt"
if [ -f "$cache" ] && ! grep -q "^CMAKE_HOME_DIRECTORY:INTERNAL=$ws/test_src/baxter_core_msgs\$" "$cache"; then
    rm -rf "$ws/build/baxter_core_msgs"
fi
start=$(date +%s%N)
rc=0
CARGO_NET_OFFLINE=true colcon --log-base "$ws/log" build --build-base "$ws/build" \
    --install-base "$ws/install" --base-paths "$repo" \
    --cmake-args -DHSMM_CARGO_PROFILE=debug "-DHSMM_CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$repo/target}" \
    --event-handlers console_direct- >"$ws/colcon.log" 2>&1 || rc=$?
end=$(date +%s%N)
if [ "$rc" = 0 ]; then
    set +u; source "$ws/install/setup.bash"; set -u
fi
# Not exec: the EXIT trap above must run to stop this namespace's ros2 daemon
# (which would otherwise outlive the tier, one per run).
status=0
python3 tests/ros2/checks.py --colcon-rc "$rc" --colcon-ms "$(( (end - start) / 1000000 ))" \
    --colcon-log "$ws/colcon.log" "$@" || status=$?
exit "$status"
