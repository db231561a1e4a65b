#!/usr/bin/env bash
# libFuzzer runs of the YAML loaders, the sample validator and the wire's strings (tests/fuzz), in a separate clang
# build directory with -fsanitize=fuzzer,address,undefined:
#
#   deploy/fuzz.sh [--runs N] [--timeout S] [--build DIR] [--light-asan | --no-asan] [--core-from GCC_BUILD] [TARGET ...]
#
#   TARGET       fuzz_config, fuzz_sample_validator, fuzz_wire_strings (default: all three)
#   --runs       inputs per target (default 1000000)
#   --timeout    seconds one input may take before it counts as a hang (default 10)
#   --build      build directory (default build-fuzz)
#   --light-asan no allocation stacks and no fill of new blocks (ASAN_OPTIONS malloc_context_size=0,
#                max_malloc_fill_size=0): the validator's Ipopt solves allocate so much that ASan's
#                stack depot was most of its time. Every error is still caught; a heap report then
#                names the access but not the allocation: rerun the artifact without it for that.
#   --no-asan    UBSan and libFuzzer only (default build directory build-fuzz-ubsan): memory errors
#                are caught only when they crash, every check of the harnesses still runs. For
#                long runs of fuzz_sample_validator, whose Ipopt solves spend most of an ASan
#                run in ASan's allocator (about 100 inputs/s with it).
#   --core-from  link GCC_BUILD/service/core/libarmpc_core.a instead of compiling the core with
#                the fuzz flags: the code under test (service/config, the loop runtime, the
#                harnesses) is still instrumented, the mathematics are not. A clang ASan build of
#                the Eigen-heavy core takes hours on a loaded 2-core machine; this takes minutes.
#
# Each target keeps its corpus in DIR/fuzz-corpus/TARGET (fuzz_config is seeded with
# deploy/examples/*.yaml, fuzz_wire_strings with loop ids and a recording), writes crashing inputs to DIR/fuzz-artifacts/ and its log to
# DIR/fuzz-TARGET.log, and the script prints the inputs executed and the findings. Exit status 1
# when a target found a crash, a leak, a timeout or an out-of-memory input. Reproduce one with
#   DIR/tests/fuzz/TARGET DIR/fuzz-artifacts/TARGET-crash-...
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build-fuzz
runs=1000000
timeout=10
targets=()
core_lib=
light_asan=
no_asan=
build_set=
while [[ $# -gt 0 ]]; do
  case $1 in
    --runs) runs=$2; shift 2 ;;
    --timeout) timeout=$2; shift 2 ;;
    --build) build=$2; build_set=1; shift 2 ;;
    --light-asan) light_asan=1; shift ;;
    --no-asan) no_asan=1; shift ;;
    --core-from) core_lib=$(cd "$2" && pwd)/service/core/libarmpc_core.a; shift 2 ;;
    -h|--help) sed -n '2,31p' "$0"; exit 0 ;;
    fuzz_*) targets+=("$1"); shift ;;
    *) echo "$0: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ ${#targets[@]} -gt 0 ]] || targets=(fuzz_config fuzz_sample_validator fuzz_wire_strings)
command -v clang++-14 >/dev/null || { echo "$0: clang++-14 not found (apt-get install clang-14)" >&2; exit 1; }

sanitizers=address,undefined
if [[ -n $no_asan ]]; then
  sanitizers=undefined
  [[ -n $build_set ]] || build=$root/build-fuzz-ubsan
fi
flags="-O1 -gline-tables-only -fsanitize=fuzzer-no-link,$sanitizers -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$root}
# Warnings stay on; -Werror is the gcc build's gate (clang warns differently on third-party-heavy code).
# Build type "Fuzz": no flags of its own, so the code is built with -O1 and line tables only
# (the flags above: enough to symbolize every report).
CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Fuzz \
  -DARMPC_BUILD_TESTS=OFF -DARMPC_BUILD_FUZZERS=ON -DARMPC_WERROR=OFF \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$sanitizers" -DARMPC_FUZZ_CORE_LIBRARY="$core_lib" \
  "${launcher[@]}" >/dev/null
if [[ -n $core_lib ]]; then
  [[ -f $core_lib ]] || { echo "$0: $core_lib not found (build armpc_core there first)" >&2; exit 1; }
fi
cmake --build "$build" -j "${ARMPC_BUILD_JOBS:-2}" --target "${targets[@]}"

# Seeds: every example document, prefixed with the byte that selects its parser (fuzz_config.cpp).
seeds=$build/fuzz-seeds
mkdir -p "$seeds" "$build/fuzz-artifacts"
for f in "$root"/deploy/examples/*.yaml; do
  if grep -q '^loops:' "$f"; then kind='\x00'
  elif grep -q '^format: armpc-model' "$f"; then kind='\x01'
  else kind='\x02'; fi
  { printf "$kind"; cat "$f"; } >"$seeds/$(basename "$f")"
done

# Seeds of fuzz_wire_strings: loop ids, hostile ones among them, and a monitor recording.
string_seeds=$build/fuzz-seeds-strings
mkdir -p "$string_seeds"
printf '%s' thesis-siso >"$string_seeds/id"
printf '%s' "x';print system('touch /tmp/x');'" >"$string_seeds/gnuplot"
printf '%s' 'a$(touch /tmp/x);b' >"$string_seeds/shell"
printf 'time_s,loop,state,alpha\n0.1,demo-siso,running,0.5\n0.2,../x,running,0\n0.3,a\tb,held,1\n' >"$string_seeds/recording"

# UBSan aborts on the first report (halt_on_error) so libFuzzer records it as a crash.
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0${light_asan:+:malloc_context_size=0:max_malloc_fill_size=0}
status=0
summary=()
for t in "${targets[@]}"; do
  corpus=$build/fuzz-corpus/$t
  mkdir -p "$corpus"
  extra=()
  [[ $t == fuzz_config ]] && extra=("$seeds")
  [[ $t == fuzz_wire_strings ]] && extra=("$string_seeds")
  log=$build/fuzz-$t.log
  echo "== $t: $runs inputs (log $log)"
  start=$(date +%s)
  rc=0
  "$build/tests/fuzz/$t" -runs="$runs" -max_len=4096 -timeout="$timeout" -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$build/fuzz-artifacts/$t-" "$corpus" "${extra[@]}" >"$log" 2>&1 || rc=$?
  secs=$(( $(date +%s) - start ))
  executed=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  findings=$(grep -c -E '^==[0-9]+==ERROR|^SUMMARY: (AddressSanitizer|UndefinedBehaviorSanitizer|libFuzzer)|ALARM: working on the last Unit for|out-of-memory' "$log" || true)
  line="$t: ${executed:-?} inputs in ${secs} s, corpus $(ls "$corpus" | wc -l) files, exit $rc"
  if [[ $rc -ne 0 ]]; then
    status=1
    line+=", FINDING (see $log; artifacts in $build/fuzz-artifacts)"
    grep -E '^SUMMARY|^==[0-9]+==ERROR|fuzz_sample_validator:|Test unit written' "$log" | head -5 || true
  else
    line+=", no crash"
  fi
  [[ $findings -gt 0 && $rc -eq 0 ]] && line+=" ($findings sanitizer lines: check the log)"
  summary+=("$line")
done
printf '%s\n' "${summary[@]}"
exit $status
