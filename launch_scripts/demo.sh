#!/usr/bin/env bash
# The whole story in one command: six hot-stab demonstrations played into the
# simulator's left arm and learned online by operator_node; then, for each
# receptacle, a teleoperated motion toward it, the link (heartbeat) dropped half-way,
# and remote_node finishing the task on its own. Progress is printed as it runs; the
# report (Markdown, JSON, SVG figures) goes to out/demo/.
#
#   launch_scripts/demo.sh [--seed N] [--out DIR] [--learn stream|topic]
#
# Needs root (a private network namespace), a Rust toolchain and Python 3 with venv;
# installs what else it needs (tests/setup_world.sh).
source "$(dirname "${BASH_SOURCE[0]}")/_common.sh"
run_scenario demo "$@"
