#!/usr/bin/env bash
# `ros2 param list` (every node) three times with both nodes and the ros2 daemon
# up, next to `ros2 param list /operator_node` and `ros2 node list`. Inside a
# private namespace, ROS 2 at /opt/ros/jazzy:
#   tests/isolated.sh tests/ros2/measure_param_list.sh
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
set +u; source "${HSMM_ROS2_SETUP:-/opt/ros/jazzy/setup.bash}"; set -u
export RMW_IMPLEMENTATION=rmw_cyclonedds_cpp ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} NO_COLOR=1
B=${BIN:-target/debug}
W=$(mktemp -d)
"$B"/operator_node --model-file "$W"/m.json --fresh --ros-args -p heartbeat_input_timeout:=0.0 \
    >"$W"/op.log 2>&1 &
OP=$!
"$B"/remote_node >"$W"/rem.log 2>&1 &
REM=$!
ros2 daemon start >/dev/null 2>&1
sleep 4
ms() { echo $(( ($2 - $1) / 1000000 )); }
for i in 1 2 3; do
    t0=$(date +%s%N); ros2 param list >"$W"/pl.txt 2>&1; t1=$(date +%s%N)
    echo "param list (all) $(ms $t0 $t1) ms: $(grep -c ':$' "$W"/pl.txt) nodes;" \
         "$(grep -ci 'timed out' "$W"/pl.txt) timeouts"
done
t0=$(date +%s%N); ros2 param list /operator_node >/dev/null 2>&1; t1=$(date +%s%N)
echo "param list /operator_node $(ms $t0 $t1) ms"
t0=$(date +%s%N); ros2 node list >/dev/null 2>&1; t1=$(date +%s%N)
echo "node list $(ms $t0 $t1) ms; load $(cut -d' ' -f1 /proc/loadavg)"
kill -INT $OP $REM; wait
ros2 daemon stop >/dev/null 2>&1
