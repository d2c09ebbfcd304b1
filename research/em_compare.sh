#!/usr/bin/env bash
# The paper's Fig. 7: online learning vs batch HSMM EM on the hot-stab
# demonstrations (training and held-out log-likelihoods, matched states), and the
# cost of both at 1x, 4x, 16x the demonstrations. Writes report.md, report.json and
# fig7_em_vs_online.svg into out/em_compare/. No DDS. Several minutes (EM).
#
#   research/em_compare.sh [--max-iter 100] [--cost-iter 5] [--scales 1 4 16]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
tests/setup_world.sh
cargo build --release --quiet -p hsmm
PYTHONPATH="$repo/tests:$repo/launch_scripts" "$repo/.venv/bin/python" \
    research/em_compare.py --hsmm "${CARGO_TARGET_DIR:-$repo/target}/release/hsmm" "$@"
