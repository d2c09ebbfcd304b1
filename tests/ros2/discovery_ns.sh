#!/usr/bin/env bash
# A network namespace of its own with loopback and a veth pair d0/d0peer (d0
# 10.77.0.1/24, multicast, the multicast route on d0; its peer end without an
# address): a host with a "real" interface besides lo, every packet out of it
# counted (d0's tx_packets). A dummy interface would do, where the kernel has
# the module. Runs its arguments there (checks.py: discovery_probe.py). Started
# inside the tier's namespace, so nothing reaches a real network either way.
set -euo pipefail
exec unshare -n -- sh -c '
    set -e
    ip link set lo up
    ip link set lo multicast on
    ip link add d0 type veth peer name d0peer
    # No IPv6 on them: router solicitations and MLD reports of the kernel
    # would be counted as packets out of d0.
    sysctl -qw net.ipv6.conf.d0.disable_ipv6=1 net.ipv6.conf.d0peer.disable_ipv6=1 ||
        echo "discovery_ns.sh: IPv6 stays on d0 (its kernel packets are counted)" >&2
    ip addr add 10.77.0.1/24 dev d0
    ip link set d0 multicast on
    ip link set d0peer up
    ip link set d0 up
    ip route add 224.0.0.0/4 dev d0
    exec "$@"
' discovery-ns "$@"
