#!/usr/bin/env bash
# Runs its arguments inside a private network namespace that holds only loopback,
# with multicast on and a route for 224.0.0.0/4, so DDS discovery stays on this
# machine and cannot hear (or be heard by) anything else. Exit code is the command's.
#
#   tests/isolated.sh .venv/bin/python -m pytest tests/world
#
# Fails loudly (exit 97) if a private namespace cannot be made: it never falls back
# to the real network.
set -euo pipefail

if [ "$#" -eq 0 ]; then
    echo "usage: $0 COMMAND [ARG...]" >&2
    exit 2
fi
for tool in unshare ip; do
    if ! command -v "$tool" >/dev/null 2>&1; then
        echo "isolated.sh: '$tool' not found (run tests/setup_world.sh)" >&2
        exit 97
    fi
done
if ! unshare -n true 2>/dev/null; then
    echo "isolated.sh: cannot create a network namespace (unshare -n failed; need root" \
         "or CAP_SYS_ADMIN). Refusing to run DDS on the real network." >&2
    exit 97
fi

# Inside: bring loopback up with multicast, check that nothing but loopback exists,
# then exec the command with its arguments untouched.
exec unshare -n -- sh -c '
    set -e
    ip link set lo up
    ip link set lo multicast on
    ip route add 224.0.0.0/4 dev lo
    if ip -o link show | grep -v " lo:" | grep -q .; then
        echo "isolated.sh: namespace has interfaces other than lo" >&2
        exit 97
    fi
    exec "$@"
' isolated "$@"
