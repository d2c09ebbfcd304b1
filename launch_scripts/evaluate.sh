#!/usr/bin/env bash
# The paper's Table I through the real nodes and simulator over DDS: after learning
# the six demonstrations, N reproductions per receptacle (default 10) from random
# points along a teleoperated motion toward it, where the heartbeat is dropped.
# Report: RMSE of the end points (cm) against the mean demonstrated end point,
# the demonstrations' spread, successes within 1 cm; in out/evaluate/.
#
# As in the paper (Sec. VI-A: "for each target receptacle, we sample 10 motions"),
# the remote is told the target receptacle; --goal intent sends it as the operator's
# intent with the heartbeat instead; --goal inferred makes the remote infer it from
# its own motion (committing only when sure, else waiting at the branch point).
# --sensor ARM SIGMA BITS (repeatable; ARM operator|remote) makes the simulator publish
# that arm's joint positions with white noise of SIGMA rad and BITS-bit quantisation
# (0: none), e.g. --sensor operator 0.001 14 (issue 19); end points stay the true ones.
#
#   launch_scripts/evaluate.sh [--trials N] [--seed N] [--out DIR] [--goal explicit|intent|inferred]
#                              [--phases LO HI] [--sensor operator|remote SIGMA BITS]...
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
run_scenario evaluate "$@"
