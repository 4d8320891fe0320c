#!/usr/bin/env bash
# The project's test command: set up, build outside the network namespace (which has no
# network), then run every test inside a private namespace (multicast stays on its loopback).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --workspace --all-targets --locked
cargo test --workspace --no-run --locked
scripts/netns.sh cargo test --workspace --offline --locked --no-fail-fast
