#!/usr/bin/env bash
# The real-ROS 2 tier: the nodes against the tools a ROS 2 user runs (colcon,
# ros2 interface/topic/node/param/service/launch, rclpy), inside a private network
# namespace (tests/isolated.sh). Prints one summary line "ros2 tier: N checks, M passed".
#
#   tests/ros2/tier.sh          # builds the debug binaries first
#
# ROS 2: the one sourced (ROS_DISTRO set) if any, else the minimal Jazzy of
# ../shared/ros2 beside the repository, installed once into /opt/ros/jazzy.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$repo"

if [ -z "${ROS_DISTRO:-}" ]; then
    prefix=/opt/ros/jazzy
    bundle="$repo/../shared/ros2/install.sh"
    if [ -f "$bundle" ]; then
        # every time: a no-op when the prefix holds this bundle, a reinstall when it
        # holds an older one (a package added since, e.g. tf2_msgs)
        bash "$bundle" "$prefix" >/dev/null
    elif [ ! -f "$prefix/setup.bash" ]; then
        echo "ros2 tier: no ROS 2 sourced and no $bundle to install one" >&2
        exit 1
    fi
    export HSMM_ROS2_SETUP="$prefix/setup.bash"
fi

cargo build --quiet -p operator_node -p remote_node -p hsmm --bins
exec tests/isolated.sh tests/ros2/inside.sh "$@"
