#!/usr/bin/env bash
# Runs every test of neuronav: Rust unit, property and integration tests, the fuzz
# target's build, and the Python end-to-end tests with real clients (pymavlink, MAVSDK,
# MAVProxy, eclipse-zenoh) against the real binaries. Creates its own Python venv (.venv).
#
#   scripts/test.sh            # everything
#   scripts/test.sh -k mavsdk  # extra arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== build (release profile: one build serves tests, binaries and benches)"
cargo build --release --workspace --all-targets --locked

# Where cargo puts the binaries the end-to-end tests run.
bin_dir="${CARGO_TARGET_DIR:-$PWD/target}/release"
export NEURONAV_BIN_DIR="${NEURONAV_BIN_DIR:-$bin_dir}"
bin_dir="$NEURONAV_BIN_DIR"

echo "== cargo test"
# Property tests draw their cases from a fixed seed, so that a run is reproducible (set
# PROPTEST_RNG_SEED to explore other cases; failures are also kept in proptest-regressions/).
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-2718281828}"
cargo test --release --workspace --locked
# The protocol's criterion benches once each, in test mode (their decode paths must work).
cargo test --release --locked -p neuronav-protocol --benches

echo "== fuzz target builds"
cargo build --release --locked --manifest-path protocol/fuzz/Cargo.toml

echo "== python end-to-end tests"
venv="$(scripts/python-env.sh | tail -n 1)"   # honours VENV=/some/dir
NEURONAV_BIN_DIR="$bin_dir" "$venv/bin/python" -m pytest tests/python -v "$@"
