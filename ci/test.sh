#!/usr/bin/env bash
# The project's test command (README, .ci/run): deps, format, lints, docs, tests.
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/install-deps.sh

echo "== cargo fmt --check"
cargo fmt --all --check

echo "== lock files are current (workspace and the excluded fuzz crate)"
cargo metadata --locked --format-version 1 > /dev/null
(cd fuzz && cargo metadata --locked --format-version 1 > /dev/null)

echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings

echo "== cargo doc"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

echo "== cargo test"
cargo test --workspace --locked

echo "== C ABI: header, install, C/C++ examples under ASan+UBSan, real-time proof"
bash ci/c-examples.sh
