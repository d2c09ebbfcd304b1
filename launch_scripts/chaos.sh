#!/usr/bin/env bash
# The chaos campaign (launch_scripts/scenario/chaos.py): two sites over the emulated
# DexROV link, seeded random faults (kills, SIGSTOP, cuts, loss, foreign peers, a
# full or read-only model directory) for --minutes, invariants checked all along.
# Report in out/chaos/ (report.md, report.json, replay.json on a violation).
#
#   launch_scripts/chaos.sh [--minutes 30] [--seed 1] [--out DIR] [--profile debug]
#   launch_scripts/chaos.sh --replay out/chaos/replay.json
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
run_scenario_module() {
    echo "== run (private network namespace): chaos $*"
    tests/isolated.sh env PYTHONPATH="$repo/tests:$repo/launch_scripts" \
        "$repo/.venv/bin/python" -m scenario.chaos "$@"
}
run_scenario_module "$@"
