#!/usr/bin/env bash
# The two-site suite over the emulated DexROV link (tests/link/; plain DDS or zenoh): model
# delivery, false switches on an alive lossy link, cuts in both directions at random
# phases. Report in out/link/ (report.md, report.json, fig_link.svg).
#
#   launch_scripts/link.sh [--demos 6] [--alive-minutes 2] [--cuts 20] [--timeout 1.5]
#                          [--link dexrov|dexrov-10pct|dexrov-64k|...] [--seed N] [--out DIR]
#                          [--transport dds|zenoh-bridge] [--static-peers]
# --transport zenoh-bridge: one zenoh/DDS bridge per site, only zenoh crosses the link
# (tests/link/zenoh_bridge.py); builds the bridge first (tests/link/build_zenoh.sh, cached).
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
case " $* " in *" --transport zenoh-bridge "*|*" --transport=zenoh-bridge "*)
    "$repo/tests/link/build_zenoh.sh" >/dev/null ;; esac
echo "== run (private network namespace): two sites over the link $*"
tests/isolated.sh env PYTHONPATH="$repo/tests:$repo/launch_scripts" \
    "$repo/.venv/bin/python" -m scenario.linksuite "$@"
