#!/usr/bin/env bash
# Run a command inside a private network namespace whose only interface is loopback,
# with multicast routed to it. LCM's udpm:// traffic can never leave this namespace.
# Usage: scripts/netns.sh CMD [ARGS...]
set -euo pipefail
if [ "$#" -eq 0 ]; then
    echo "usage: $0 CMD [ARGS...]" >&2
    exit 2
fi
exec unshare -n -- sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' netns "$@"
