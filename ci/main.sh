#!/usr/bin/env bash
# The project's main job (README's first command): the paper's evaluation (Sections 4.2-4.4).
# Runs every scenario in scenarios/ in the closed-loop simulator, prints progress and a summary
# table, and writes the CSV time series, the figures (SVG, PNG) and the one-page report to
# target/evaluation/ (index.html). Arguments are passed on: a scenario file or folder, --out DIR.
# Exits non-zero when a scenario collides, breaks a constraint or misses its goal.
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/install-deps.sh
cargo run --release --locked -p nmpc-sim --bin nmpc-eval -- "$@"
