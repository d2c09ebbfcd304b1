#!/usr/bin/env bash
# The paper's Fig. 3 with our own planar letters: learned letter by letter with
# `hsmm learn --resume`, stochastic reproductions, three connecting demonstrations,
# one sampled motion through all letters. Four SVG panels (and fig3_drawing.svg,
# all four stacked) plus summary.json and every stored model in out/drawing/.
# No DDS: nothing here touches the network. ~1 min (mostly the release build).
#
#   research/drawing.sh [--seed 1] [--out out/drawing]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
tests/setup_world.sh
cargo build --release --quiet -p hsmm
PYTHONPATH="$repo/tests:$repo/launch_scripts" "$repo/.venv/bin/python" \
    research/drawing.py --hsmm "${CARGO_TARGET_DIR:-$repo/target}/release/hsmm" "$@"
