#!/usr/bin/env bash
# Sets up the Python test world: <repo>/.venv with the pinned packages of
# tests/requirements.txt, plus the system tools tests/isolated.sh needs (iproute2,
# util-linux). Needs the network, so run it OUTSIDE the private namespace.
# Idempotent: quick when requirements.txt has not changed since the last install.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
venv="$repo/.venv"
req="$here/requirements.txt"
stamp="$venv/.requirements.sha256"

# System tools used by isolated.sh; OpenSSL (headers, pkg-config) for the nodes'
# `security` feature (DDS Security, on by default) and the CLI for
# launch_scripts/keystore.sh.
missing=()
command -v ip >/dev/null 2>&1 || missing+=(iproute2)
command -v unshare >/dev/null 2>&1 || missing+=(util-linux)
command -v pkg-config >/dev/null 2>&1 || missing+=(pkg-config)
command -v openssl >/dev/null 2>&1 || missing+=(openssl)
{ command -v pkg-config >/dev/null 2>&1 && pkg-config --exists openssl; } || missing+=(libssl-dev)
if [ "${#missing[@]}" -gt 0 ]; then
    echo "setup_world: installing ${missing[*]}" >&2
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}"
fi

want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    exit 0
fi

if [ ! -x "$venv/bin/python" ]; then
    if ! python3 -m venv "$venv"; then
        echo "setup_world: python3 -m venv failed; installing python3-venv" >&2
        rm -rf "$venv"
        apt-get update -q
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q python3-venv
        python3 -m venv "$venv"
    fi
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
echo "$want" > "$stamp"
echo "setup_world: $venv ready" >&2
