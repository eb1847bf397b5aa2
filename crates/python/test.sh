#!/usr/bin/env bash
# The Python package's tests (called by ci/test.sh): a virtual environment under
# target/python-venv with the build and test requirements (installed once; a re-run only
# checks them), the package built from this tree into it (maturin through pip; cargo rebuilds
# only what changed), the Rust simulator's reference run, pytest, and the two examples.
set -euo pipefail
cd "$(dirname "$0")/../.."

# Absolute: CARGO_TARGET_DIR may be absolute or relative to the workspace.
TARGET=$(realpath -m "${CARGO_TARGET_DIR:-target}")
VENV=$TARGET/python-venv
REQUIREMENTS=("maturin>=1.8,<2" "numpy>=1.21" "pytest>=7" "pyyaml>=6" "matplotlib>=3.5")

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
export PATH="$VENV/bin:$PATH"
stamp="$VENV/.requirements"
if [ "$(cat "$stamp" 2>/dev/null)" != "${REQUIREMENTS[*]}" ]; then
  pip install --quiet --disable-pip-version-check "${REQUIREMENTS[@]}"
  echo "${REQUIREMENTS[*]}" > "$stamp"
fi
echo "  python: $(python --version), $(pip list --disable-pip-version-check 2>/dev/null | grep -iE '^(maturin|numpy|pytest) ' | tr -s ' ' | paste -sd ',' -)"

echo "== python: pip install ./crates/python"
pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps --force-reinstall ./crates/python

echo "== python: the Rust simulator's reference (nmpc-sim-metrics)"
cargo build --release --locked -p nmpc-python-oracle
export NMPC_SIM_METRICS="$TARGET/release/nmpc-sim-metrics"

echo "== python: pytest crates/python/tests"
python -m pytest -q crates/python/tests

echo "== python: examples/python"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
MPLBACKEND=Agg python examples/python/paper_motion.py --config config/deterministic.toml --figure "$out/paper_motion.png"
test -s "$out/paper_motion.png"
python examples/python/closed_loop.py --config config/deterministic.toml
