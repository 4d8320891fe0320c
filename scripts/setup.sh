#!/usr/bin/env bash
# Install what the build and the tests need on a fresh machine. Idempotent: a second run only checks.
# - iproute2 / util-linux: `ip` and `unshare`, for the private network namespace (scripts/netns.sh).
# - a Python venv in .venv with the reference LCM implementation (PyPI `lcm`) for interop tests.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
command -v ip >/dev/null 2>&1 || need_apt+=(iproute2)
command -v unshare >/dev/null 2>&1 || need_apt+=(util-linux)
if [ "${#need_apt[@]}" -gt 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
fi

if [ -x scripts/setup-interop.sh ]; then
    scripts/setup-interop.sh
fi

cargo fetch --locked
