#!/usr/bin/env bash
# Shutdown time of both nodes after AGE seconds (SIGINT to exit), and their
# ERROR/WARN lines. Inside a private namespace:
#   tests/isolated.sh tests/ros2/measure_shutdown.sh 20
#   BIN=/other/target/debug tests/isolated.sh tests/ros2/measure_shutdown.sh 20
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} NO_COLOR=1
B=${BIN:-target/debug}
W=$(mktemp -d)
"$B"/operator_node --model-file "$W"/m.json --fresh --ros-args -p heartbeat_input_timeout:=0.0 \
    >"$W"/op.log 2>&1 &
OP=$!
"$B"/remote_node >"$W"/rem.log 2>&1 &
REM=$!
sleep "${1:-5}"
for p in $OP $REM; do
    t0=$(date +%s%N); kill -INT $p; wait $p; rc=$?; t1=$(date +%s%N)
    echo "pid $p rc $rc shutdown_ms $(( (t1 - t0) / 1000000 ))"
done
grep -c ERROR "$W"/op.log "$W"/rem.log
grep -h "ERROR\|WARN" "$W"/op.log "$W"/rem.log | cut -c1-200 | head -20
