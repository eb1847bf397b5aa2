#!/usr/bin/env bash
# The project's test command (README, .ci/run): deps, format, lints, docs, tests.
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/install-deps.sh

# CI's disk is shared: stop 24 failed with "No space left on device" five minutes in. A test run
# needs neither incremental caches nor full debug info, and they are most of a debug target's size
# (README, Layout, has the measurement). A developer's own settings win.
export CARGO_INCREMENTAL=${CARGO_INCREMENTAL:-0}
export CARGO_PROFILE_DEV_DEBUG=${CARGO_PROFILE_DEV_DEBUG:-line-tables-only}
echo "== disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free where the build goes"

echo "== cargo fmt --check"
cargo fmt --all --check

echo "== lock files are current (workspace and the excluded fuzz crate)"
cargo metadata --locked --format-version 1 > /dev/null
(cd fuzz && cargo metadata --locked --format-version 1 > /dev/null)

# The C ABI's test hooks (feature fault-injection) are linted and tested; the shipped library is
# built without them (ci/install.sh) and ci/c-examples.sh checks that they are absent there.
echo "== cargo clippy (without and with the test hooks)"
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo clippy --workspace --all-targets --locked --features nmpc-ffi/fault-injection -- -D warnings

echo "== cargo doc"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

echo "== cargo test"
cargo test --workspace --locked --features nmpc-ffi/fault-injection

echo "== C ABI: header, install, C/C++ examples under ASan+UBSan, real-time proof"
bash ci/c-examples.sh

echo "== Python package: pip install ./crates/python, pytest, examples/python"
bash crates/python/test.sh

# Both modes through libnmpc_decomp.so under random goals, obstacles, bad input, resets, jitter
# and solver stalls (issue 17; docs/c-api.md reports a 10^6-cycle run). It fails on a crash, a
# command outside a limit, an unexpected status or a heap call inside a background step(); the
# goal criterion (every reachable goal reached) depends on the solver keeping up on this shared
# machine, and is reported here, judged in the long run.
echo "== soak: ${SOAK_CYCLES:-20000} cycles per mode"
SOAK_GOALS=${SOAK_GOALS:-report} bash ci/soak.sh "${SOAK_CYCLES:-20000}"

echo "== disk: $(du -sh "${CARGO_TARGET_DIR:-target}" | cut -f1) in the target directory, $(df -h --output=avail . | tail -1 | tr -d ' ') free"
