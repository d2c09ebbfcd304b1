#!/usr/bin/env bash
# The paper's Table I through the real nodes and simulator over DDS: after learning
# the six demonstrations, N reproductions per receptacle (default 10) from random
# points along a teleoperated motion toward it, where the heartbeat is dropped.
# Report: RMSE of the end points (cm) against the mean demonstrated end point,
# the demonstrations' spread, successes within 1 cm; in out/evaluate/.
#
#   launch_scripts/evaluate.sh [--trials N] [--seed N] [--out DIR]
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
run_scenario evaluate "$@"
