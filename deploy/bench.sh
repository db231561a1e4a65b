#!/usr/bin/env bash
# The README's benchmark command (DESIGN.md section 7, issues 4 and 9): builds the tree in
# Release with -DARMPC_BUILD_BENCHMARKS=ON and runs every benchmark declared in
# tests/bench/CMakeLists.txt (each `armpc_add_benchmark(<name> ...)`), printing their tables,
# preceded by the machine (nproc, CPU model, load average) they ran on.
#
#   deploy/bench.sh                 # build + run all benchmarks
#   ARMPC_BENCH_BUILD_DIR=dir ...   # build directory (default build-bench)
#   ARMPC_BENCH_JOBS=N ...          # parallel compile jobs (default 2)
#   ARMPC_BENCH_QUICK=1 ...         # fewer repetitions (bench_qp --quick), for a smoke run
#
# Timings are medians and p99 on a machine that may be shared: read them with the load
# average printed beside them, and re-run when the machine is quiet.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${ARMPC_BENCH_BUILD_DIR:-build-bench}
jobs=${ARMPC_BENCH_JOBS:-2}

mapfile -t benches < <(sed -n 's/^[[:space:]]*armpc_add_benchmark(\([A-Za-z0-9_]*\).*/\1/p' tests/bench/CMakeLists.txt)
if [ "${#benches[@]}" -eq 0 ]; then
  echo "bench.sh: no armpc_add_benchmark targets in tests/bench/CMakeLists.txt" >&2
  exit 1
fi

cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DARMPC_BUILD_BENCHMARKS=ON >/dev/null
cmake --build "$build" -j"$jobs" --target "${benches[@]}"

echo "## machine"
echo
echo "- nproc: $(nproc)"
echo "- CPU: $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n1)"
echo "- load average before the run (1/5/15 min): $(cut -d' ' -f1-3 /proc/loadavg)"
echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
echo

status=0
for b in "${benches[@]}"; do
  exe="$build/tests/bench/$b"
  echo "## $b"
  echo
  if [ ! -x "$exe" ]; then
    echo "(not built: $exe missing)"
    status=1
    continue
  fi
  case "$b" in
    bench_qp)
      args=()
      [ -n "${ARMPC_BENCH_QUICK:-}" ] && args+=(--quick)
      "$exe" "${args[@]}" || status=1
      ;;
    dds_pingpong)
      # Raw Cyclone DDS round trip over loopback (two processes), and in one process.
      export CYCLONEDDS_URI=${CYCLONEDDS_URI:-file://$PWD/deploy/cyclonedds/loopback.xml}
      rt=2000
      [ -n "${ARMPC_BENCH_QUICK:-}" ] && rt=300
      "$exe" "$rt" --two-processes || status=1
      "$exe" "$rt" --in-process || status=1
      ;;
    *)
      "$exe" || status=1
      ;;
  esac
  echo "- load average after $b: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo
done
exit $status
