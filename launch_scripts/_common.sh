# Shared by demo.sh, evaluate.sh and faults.sh (sourced, not run).
# Sets up the Python test world, builds the nodes in release mode, then runs
# `python -m scenario "$@"` inside ONE private network namespace (tests/isolated.sh)
# that holds only loopback: the simulator, both nodes and every DDS peer are
# children of that one process, so no DDS traffic can leave the machine.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"

if ! unshare -n true 2>/dev/null; then
    echo "$(basename "$0"): cannot create a private network namespace (needs root or" \
         "CAP_SYS_ADMIN). The nodes have no loopback-only DDS option yet, so the" \
         "scenario refuses to run on the real network." >&2
    exit 97
fi

echo "== setup: Python test world (.venv) and tools"
tests/setup_world.sh
if [ "${SKIP_BUILD:-0}" != 1 ]; then
    echo "== build: operator_node and remote_node (release)"
    cargo build --release --quiet -p operator_node -p remote_node
fi
run_scenario() {
    echo "== run (private network namespace): scenario $*"
    tests/isolated.sh env PYTHONPATH="$repo/tests:$repo/launch_scripts" \
        "$repo/.venv/bin/python" -m scenario "$@"
}
