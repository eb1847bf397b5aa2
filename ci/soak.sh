#!/usr/bin/env bash
# Soak test of libnmpc_decomp (issue 17): ci/soak.c drives one controller per execution mode
# through the shared library for N cycles (default 20,000) with random goal changes, obstacles
# appearing, moving and re-sent every cycle, band changes, resets, NaN/inf/NULL bursts, time
# jitter and solver stalls, and counts statuses, limit violations, heap calls inside step(),
# goals reached against reachable, and the longest stop (docs/c-api.md, "What can go wrong").
#
#   bash ci/soak.sh [N] [SEED]
#   SOAK_GOALS=report bash ci/soak.sh N     # the goal criterion printed, not judged (CI)
#
# The library is built with the test hooks (cargo feature fault-injection) and copied out at once;
# the next ci/install.sh rebuilds the shipped one without them (only nmpc-ffi recompiles).
# Exits non-zero when either mode fails its checks or crashes.
set -euo pipefail
cd "$(dirname "$0")/.."

N=${1:-20000}
SEED=${2:-1}
TARGET=target
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

echo "== soak: build libnmpc_decomp with the test hooks"
cargo build --release --locked -p nmpc-ffi --features fault-injection
# The library's soname is libnmpc_decomp.so.0 (ci/install.sh makes the same links).
mkdir -p "$WORK/lib"
cp "$TARGET/release/libnmpc_decomp.so" "$WORK/lib/"
ln -s libnmpc_decomp.so "$WORK/lib/libnmpc_decomp.so.0"
gcc -std=c11 -O2 -Wall -Wextra -Werror -DNMPC_FAULT_INJECTION -Iinclude ci/soak.c \
    -L"$WORK/lib" -lnmpc_decomp -Wl,-rpath,"$WORK/lib" -lm -o "$WORK/soak"

status=0
for mode in synchronous background; do
  echo "== soak: $mode, $N cycles, seed $SEED"
  start=$(date +%s)
  if "$WORK/soak" "$mode" "$N" "$SEED"; then
    :
  else
    code=$?
    if [ "$code" -gt 128 ]; then
      echo "  CRASHED (signal $((code - 128)))"
    fi
    status=1
  fi
  echo "  ($(( $(date +%s) - start )) s)"
done
exit $status
