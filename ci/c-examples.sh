#!/usr/bin/env bash
# The C ABI as a C/C++ integrator uses it (called by ci/test.sh):
#  1. the committed header is what the pinned cbindgen generates (fails on any difference);
#  2. ci/install.sh into a temporary prefix; the examples build against it through pkg-config
#     with -Wall -Wextra -Werror (gcc, g++), shared and static; examples/cpp also builds with CMake
#     through find_package(nmpc_decomp 0.1 CONFIG), shared and static, and runs;
#  3. the C example (both modes; and the full 6-DOF controller in background mode) and the C++
#     example run, then under AddressSanitizer + UBSan, with leak detection, and must report
#     nothing;
#  4. the real-time check (examples/c/rt_step.c): step() in background mode at the 4 ms cycle,
#     obstacles re-sent every cycle, RT_CALLS calls (default 25,000, 100 s); fails on a heap
#     call inside step() after warm-up, p99 > 50 us or max > 1 ms (judged when the machine's own
#     wake-up jitter, measured in the same run, is within them; else step()'s p99 above that
#     jitter or its max above the cycle), or a stop while no deadline was missed;
#  5. the fuzz targets under libFuzzer (cargo fuzz, coverage-guided; on stable Rust with
#     --sanitizer none), from the committed corpus, FUZZ_SECONDS per target (docs/c-api.md).
set -euo pipefail
cd "$(dirname "$0")/.."

CBINDGEN_VERSION=0.29.4
CARGO_FUZZ_VERSION=0.13.2
RT_CALLS=${RT_CALLS:-25000}
FUZZ_SECONDS=${FUZZ_SECONDS:-20}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

echo "== header: cbindgen $CBINDGEN_VERSION"
if ! cbindgen --version 2>/dev/null | grep -qx "cbindgen $CBINDGEN_VERSION"; then
  cargo install cbindgen --version "$CBINDGEN_VERSION" --locked
fi
(cd crates/ffi && cbindgen --quiet --config cbindgen.toml --crate nmpc-ffi --output "$WORK/nmpc_decomp.h" .)
if ! diff -u include/nmpc_decomp.h "$WORK/nmpc_decomp.h"; then
  echo "include/nmpc_decomp.h is stale: regenerate it with" >&2
  echo "  (cd crates/ffi && cbindgen --config cbindgen.toml --crate nmpc-ffi --output ../../include/nmpc_decomp.h .)" >&2
  exit 1
fi

echo "== install"
bash ci/install.sh "$WORK/prefix"
# The shipped library carries no test hook (feature fault-injection of nmpc-ffi).
if nm "$WORK/prefix/lib/libnmpc_decomp.a" 2>/dev/null | grep -E "inject_panic|stall_solver|stall_next_solve" >/dev/null; then
  echo "the installed libnmpc_decomp.a contains test hooks (built with fault-injection?)" >&2
  exit 1
fi
echo "  no test hooks in the installed library"
export PKG_CONFIG_PATH="$WORK/prefix/lib/pkgconfig"
CFLAGS_NMPC=$(pkg-config --cflags nmpc_decomp)
LIBS_NMPC="$(pkg-config --libs nmpc_decomp) -Wl,-rpath,$WORK/prefix/lib"
STATIC_NMPC="-Wl,-Bstatic -lnmpc_decomp -Wl,-Bdynamic $(pkg-config --static --libs nmpc_decomp | sed 's/-lnmpc_decomp//')"
WARN="-Wall -Wextra -Werror"
SAN="-g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"

echo "== build (gcc/g++ $WARN)"
# shellcheck disable=SC2086
{
  gcc -std=c11 -O2 $WARN $CFLAGS_NMPC examples/c/paper_motion.c $LIBS_NMPC -lm -o "$WORK/paper_motion"
  gcc -std=c11 -O2 $WARN $CFLAGS_NMPC examples/c/paper_motion.c $STATIC_NMPC -lm -o "$WORK/paper_motion_static"
  g++ -std=c++17 -O2 $WARN $CFLAGS_NMPC examples/cpp/paper_motion.cpp $LIBS_NMPC -o "$WORK/paper_motion_cpp"
  gcc -std=c11 $WARN $SAN $CFLAGS_NMPC examples/c/paper_motion.c $LIBS_NMPC -lm -o "$WORK/paper_motion_asan"
  g++ -std=c++17 $WARN $SAN $CFLAGS_NMPC examples/cpp/paper_motion.cpp $LIBS_NMPC -o "$WORK/paper_motion_cpp_asan"
  gcc -std=c11 -O2 $WARN $CFLAGS_NMPC examples/c/rt_step.c $LIBS_NMPC -lm -o "$WORK/rt_step"
}

echo "== CMake: examples/cpp through find_package(nmpc_decomp 0.1 CONFIG), shared and static"
for kind in shared static; do
  static=OFF
  if [ "$kind" = static ]; then static=ON; fi
  if ! { cmake -S examples/cpp -B "$WORK/cmake-$kind" -DCMAKE_PREFIX_PATH="$WORK/prefix" \
           -DNMPC_DECOMP_STATIC=$static -DCMAKE_BUILD_TYPE=Release &&
         cmake --build "$WORK/cmake-$kind"; } > "$WORK/cmake-$kind.log" 2>&1; then
    cat "$WORK/cmake-$kind.log"
    echo "CMake build ($kind) failed" >&2
    exit 1
  fi
done
# The shared build loads the installed library; the static one does not need it at all. (ldd's
# output is read whole first: `ldd | grep -q` can fail under pipefail when grep exits early.)
shared_deps=$(ldd "$WORK/cmake-shared/paper_motion_cpp")
static_deps=$(ldd "$WORK/cmake-static/paper_motion_cpp")
if ! grep -q "libnmpc_decomp.so.0 => $WORK/prefix/lib/" <<< "$shared_deps"; then
  echo "the shared CMake build does not load the installed libnmpc_decomp.so.0:" >&2
  echo "$shared_deps" >&2
  exit 1
fi
if grep -q libnmpc_decomp <<< "$static_deps"; then
  echo "the static CMake build links libnmpc_decomp.so" >&2
  exit 1
fi
"$WORK/cmake-shared/paper_motion_cpp" config/deterministic.toml
"$WORK/cmake-static/paper_motion_cpp" config/deterministic.toml

echo "== run"
"$WORK/paper_motion" synchronous
"$WORK/paper_motion_static" synchronous
"$WORK/paper_motion_cpp"

# The full 6-DOF controller through the same library, in background mode (issue 13): the paper's
# motion must reach its goal. The direct formulation with a 50 ms deadline (its solves take 4-8 ms
# per IPOPT iteration here; the paper's formulation, at 8 ms, does not keep up in real time:
# docs/full.md). The run lasts 5 s, and on until the goal is reached (at most 20 s more): it misses
# deadlines on this machine and recovers from them (CI on 2026-12-17 11:55 UTC: 167 degraded
# cycles, 1.88 mm short of the goal at 3.5 s); what that costs in real time is bash ci/main.sh's
# verdict, not this check's.
sed -e 's/^nmpc = "decomposed"/nmpc = "full"/' -e 's/^solve_deadline = inf.*/solve_deadline = 0.05/' \
    -e 's/^formulation = "differential"/formulation = "direct"/' config/deterministic.toml > "$WORK/full_background.toml"
grep -q '^nmpc = "full"' "$WORK/full_background.toml"
"$WORK/paper_motion" background "$WORK/full_background.toml" 5.0

echo "== run under AddressSanitizer + UBSan (leak detection on)"
# IPOPT is several times slower under ASan (it allocates in every iteration): no wall-clock
# deadline in synchronous mode; in background mode a 0.5 s deadline and 20 ms intervals (the
# lead is capped at half the fine horizon: 104 ms with a 200 ms fine horizon, against ASan solves
# of 85-110 ms here; with 10 ms intervals the lead is 56 ms, every plan came late, and the arm
# ended 0.87-1.0 m from its goal in 6 runs on 2026-12-17, also with the code of 00a2fa3).
sed -e 's/^solve_deadline = inf.*/solve_deadline = 0.5/' -e 's/^dt = 0.01 .*/dt = 0.02/' \
    config/deterministic.toml > "$WORK/asan_background.toml"
grep -q '^dt = 0.02' "$WORK/asan_background.toml"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:exitcode=86
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
"$WORK/paper_motion_asan" synchronous config/deterministic.toml
# 5 s and on until the goal is reached: the check here is the sanitizers'; reaching the goal late
# on a slow machine is not a finding.
"$WORK/paper_motion_asan" background "$WORK/asan_background.toml" 5.0
"$WORK/paper_motion_cpp_asan" config/deterministic.toml
# Negative control: a controller that is never freed must be reported (LeakSanitizer sees the
# library's allocations), or the clean runs above prove nothing.
printf '#include "nmpc_decomp.h"\nstatic void make(void) { NmpcController *c = 0; nmpc_controller_new(0, &c); }\nint main(void) { make(); make(); return 0; }\n' > "$WORK/leak.c"
# shellcheck disable=SC2086
gcc -std=c11 $SAN $CFLAGS_NMPC "$WORK/leak.c" $LIBS_NMPC -o "$WORK/leak"
if "$WORK/leak" > "$WORK/leak.log" 2>&1; then
  echo "FAILED: LeakSanitizer did not report a leaked controller" >&2
  exit 1
fi
grep -q "LeakSanitizer: detected memory leaks" "$WORK/leak.log"
echo "negative control: a leaked controller is reported by LeakSanitizer"
unset ASAN_OPTIONS UBSAN_OPTIONS

echo "== real-time check: background step() at the 4 ms cycle, $RT_CALLS calls"
"$WORK/rt_step" "$RT_CALLS"
echo "== fuzz: libFuzzer (cargo fuzz $CARGO_FUZZ_VERSION, --sanitizer none), corpus + ${FUZZ_SECONDS} s per target"
if [ "$(cargo fuzz --version 2>/dev/null)" != "cargo-fuzz $CARGO_FUZZ_VERSION" ]; then
    cargo install --locked cargo-fuzz --version "$CARGO_FUZZ_VERSION"
fi
# New inputs go to a scratch copy of the corpus, so a run never changes the committed one; a
# crash or a panic exits non-zero and leaves its input in fuzz/artifacts/.
for target in config api_calls; do
    cp -r "fuzz/corpus/$target" "$WORK/corpus-$target"
    log="$WORK/fuzz-$target.log"
    if ! (cd fuzz && cargo fuzz run --sanitizer none --features libfuzzer "$target" "$WORK/corpus-$target" \
        -- -max_total_time="$FUZZ_SECONDS" -timeout=60 -max_len=2048 -print_final_stats=1) >"$log" 2>&1; then
        tail -n 60 "$log"
        echo "fuzz $target: FAILED (input in fuzz/artifacts/$target/)"
        exit 1
    fi
    grep -E "INITED|^Done|stat::number_of_executed_units|stat::new_units_added" "$log" | sed "s/^/  $target: /" || true
done
echo "c-examples: all passed"
