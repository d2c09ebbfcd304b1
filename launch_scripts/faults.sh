#!/usr/bin/env bash
# The fault-injection suite: heartbeat drops at random phases (default 30), a
# flapping heartbeat, operator_node killed -9 and restarted (idle and
# mid-demonstration), remote_node killed and restarted mid-task, invalid models from
# a foreign peer. Report: switch latencies (p50/p99/max), successes, joint-limit
# violations, lost model revisions; in out/faults/.
#
#   launch_scripts/faults.sh [--drops N] [--seed N] [--out DIR]
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
run_scenario faults "$@"
