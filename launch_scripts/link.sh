#!/usr/bin/env bash
# The two-site suite over the emulated DexROV link (tests/link/, plain DDS): model
# delivery, false switches on an alive lossy link, cuts in both directions at random
# phases. Report in out/link/ (report.md, report.json, fig_link.svg).
#
#   launch_scripts/link.sh [--demos 6] [--alive-minutes 2] [--cuts 20] [--timeout 1.5]
#                          [--link dexrov|dexrov-10pct|dexrov-64k|...] [--seed N] [--out DIR]
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
echo "== run (private network namespace): two sites over the link $*"
tests/isolated.sh env PYTHONPATH="$repo/tests:$repo/launch_scripts" \
    "$repo/.venv/bin/python" -m scenario.linksuite "$@"
