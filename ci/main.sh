#!/usr/bin/env bash
# The project's main job (README's first command): the paper's evaluation (Sections 4.2-4.4).
# Runs every scenario in scenarios/ in the closed-loop simulator in real time (the configured
# deadline on, each solve's wall time spent on the simulated clock), in both execution modes,
# prints progress (misses, fallbacks, stops) and a summary table, and writes the CSV time series,
# the figures (SVG, PNG) and the one-page report to target/evaluation/ (index.html). Then runs
# the tracking comparison (issue 7, deterministic): 4.2 and 4.3 (a) again with both full 6-DOF
# controllers, a table (printed and in the report) and a figure.
# Arguments are passed on: a scenario file or folder, --out DIR, --modes M,N, --deterministic
# (deadline off, solves take no time: reproducible, not real time), --compare A,B (both full
# controllers), --compare-direct C,D (the direct one only), --no-comparison.
# Exits non-zero when a run of the decomposed controller collides, breaks a constraint, stops
# without a plan or misses its goal, or when any run cannot be set up (the comparison's verdicts
# are informative).
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/install-deps.sh
cargo run --release --locked -p nmpc-sim --bin nmpc-eval -- "$@"
