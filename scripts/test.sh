#!/usr/bin/env bash
# The one command that runs every test of boresight on a fresh machine:
#   bash scripts/test.sh
# It installs what the tests need (a Python virtual environment with the
# outside reference implementations: pymap3d, pyproj, libasterix, stonesoup; Wireshark's
# tshark for its ASTERIX dissector), checks the
# formatting and the lints (warnings are errors), builds the workspace and runs
# all tests with cargo-nextest (falling back to cargo test), then checks that they left
# nothing behind.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/setup-python.sh
bash scripts/setup-tshark.sh
export BORESIGHT_PYTHON="$root/.venv/bin/python"
export PATH="$root/.venv/bin:$PATH"
cargo fmt --all --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
# Nothing may be left behind: entries of the tests' prefixes and scratch directories that
# were not there before are named, and fail the command (scripts/leftovers.sh).
before=$(mktemp)
bash scripts/leftovers.sh snapshot "$before"
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --workspace --no-fail-fast --failure-output final
  cargo test --workspace --doc --quiet
else
  cargo test --workspace --no-fail-fast
fi
bash scripts/leftovers.sh check "$before"
rm -f "$before"
