#!/usr/bin/env bash
# What the operator's model generalises, on two skills: Algorithm 1 at the old
# default, the rest-aware learner with merging but without progress-aware assignment
# (the previous default) and the operator's defaults (config/operator_node.yaml:
# rest-aware, merging, progress-aware assignment):
# K, start states, goals, sharing between demonstrations of one goal, duration
# spread, end-state and reproduction precision, message size, growth with the number
# of demonstrations. No DDS (the learner is the node's own code, through `hsmm`).
# Report: out/compact/report.md, report.json, growth.svg.
#
#   research/compact.sh [--seeds 1-10] [--out DIR] [--no-growth] [--skip-old]
# (--skip-old: Algorithm 1 only in the growth figure, not the table: the slow part.)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
tests/setup_world.sh
cargo build --release --quiet -p hsmm
exec "$repo/.venv/bin/python" research/compact.py "$@"
