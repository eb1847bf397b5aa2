#!/usr/bin/env bash
# Regenerates docs/benchmarks.md in one run (issue 7):
#   1. kinematics and planner criterion benchmarks (target/criterion/**/estimates.json);
#   2. Table 3: benches/benches/table3.rs, ours (decomposed, full (paper), full (direct)) with
#      IPOPT and the SQP backend (converged and RTI) over the three cases and k = 10, 20, five
#      closed loops per row with shifted starts (every solve a sample, failed ones included),
#      samples to target/bench/table3.json;
#   3. the CasADi peers of the decomposed and the full OCPs: benches/peer/run.sh (exports our
#      instances and solutions, solves them with CasADi, checks the optimum, times both),
#      statistics to target/peer/peer.json;
#   4. the scaling curves: benches/benches/scaling.rs (docs/img/scaling_*.svg, target/bench/scaling.json);
#      and the QP solver against Clarabel: benches/benches/qp.rs (docs/img/qp_*.svg, target/bench/qp.json);
#   5. the C API's real-time test, examples/c/rt_step.c with RT_CALLS calls (built against a
#      temporary install as ci/c-examples.sh does);
#   6. benches/bench_report.py writes docs/benchmarks.md from those files.
#
#   bash ci/bench.sh                 # the full run, about 30 min on the 2-core machine
#   BENCH_QUICK=1 bash ci/bench.sh   # smoke run: one 0.8 s motion per row, short criterion runs, two points
#                                    # per scaling curve, 2,000 rt_step calls; writes
#                                    # target/bench/benchmarks.md instead of docs/benchmarks.md
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
out="$root/target/bench"
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt
start=$(date +%s)
quick=${BENCH_QUICK:-0}
if [ "$quick" = 1 ]; then
    export BENCH_MOTION_SECONDS=${BENCH_MOTION_SECONDS:-0.8}
    export BENCH_RUNS=${BENCH_RUNS:-1}
    export SCALING_QUICK=1
    export SCALING_IMG_DIR="$out/img"
    export PEER_REPEAT=${PEER_REPEAT:-1}
    RT_CALLS=${RT_CALLS:-2000}
    criterion_args=(--warm-up-time 0.2 --measurement-time 0.5 --sample-size 10)
    doc="$out/benchmarks.md"
else
    RT_CALLS=${RT_CALLS:-100000}
    criterion_args=()
    doc="$root/docs/benchmarks.md"
fi
mkdir -p "${SCALING_IMG_DIR:-$root/docs/img}"

machine() {
    printf '{"date":"%s","nproc":%s,"cpu":"%s","loadavg":"%s"}\n' \
        "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$(nproc)" \
        "$(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')" "$(cut -d' ' -f1-3 /proc/loadavg)"
}
step() { echo "== $(date -u +%H:%M:%S) $*"; }

machine > "$out/machine_start.json"
# The commit measured is the one at the start (and whether the tree differed from it then).
git rev-parse HEAD > "$out/commit.txt"
if ! git diff --quiet HEAD -- crates benches ci; then echo "dirty" >> "$out/commit.txt"; fi
step "build"
cargo bench -p nmpc-benches --no-run --locked 2>&1 | tail -1

step "1/5 kinematics and planner (criterion)"
rm -rf target/criterion/kinematics target/criterion/planner
cargo bench -p nmpc-benches --locked --bench kinematics --bench planner -- "${criterion_args[@]}" > "$out/criterion.txt" 2>&1

step "2/5 Table 3 (ours)"
TABLE3_JSON="$out/table3.json" cargo bench -p nmpc-benches --locked --bench table3 | tee "$out/table3.md"

step "3/5 CasADi peers (decomposed and full)"
# A failed peer check (exit 1) is reported in the document (its mismatch count), not fatal here.
peer_rc=0
bash benches/peer/run.sh | tee "$out/peer.txt" || peer_rc=$?
echo "$peer_rc" > "$out/peer_rc.txt"

step "4/5 scaling curves"
SCALING_JSON="$out/scaling.json" cargo bench -p nmpc-benches --locked --bench scaling | tee "$out/scaling.md"

step "4b/5 QP solver (nmpc-qp against Clarabel)"
qp_quick=0
[ "$quick" = 1 ] && qp_quick=1
QP_QUICK=$qp_quick QP_JSON="$out/qp.json" QP_IMG_DIR="${SCALING_IMG_DIR:-$root/docs/img}" \
    cargo bench -p nmpc-benches --locked --bench qp | tee "$out/qp.md"

step "5/5 C API rt_step $RT_CALLS"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bash ci/install.sh "$work/prefix" > "$out/install.txt" 2>&1
export PKG_CONFIG_PATH="$work/prefix/lib/pkgconfig"
# shellcheck disable=SC2046
gcc -std=c11 -O2 -Wall -Wextra -Werror $(pkg-config --cflags nmpc_decomp) examples/c/rt_step.c \
    $(pkg-config --libs nmpc_decomp) -Wl,-rpath,"$work/prefix/lib" -lm -o "$work/rt_step"
"$work/rt_step" "$RT_CALLS" | tee "$out/rt_step.txt"

machine > "$out/machine_end.json"
echo $(( $(date +%s) - start )) > "$out/seconds.txt"
cmd="bash ci/bench.sh"
[ "$quick" = 1 ] && cmd="BENCH_QUICK=1 bash ci/bench.sh"
step "report -> $doc"
python3 benches/bench_report.py --dir "$out" --peer "$root/target/peer/peer.json" \
    --criterion "$root/target/criterion" --command "$cmd" --img "${SCALING_IMG_DIR:-docs/img}" --out "$doc"
step "done in $(( $(date +%s) - start )) s (peer checks: exit $peer_rc)"
