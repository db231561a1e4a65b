#!/usr/bin/env bash
# The README's benchmark command (docs/design.md section 7; docs/benchmarks.md): builds the tree in
# Release with -DARMPC_BUILD_BENCHMARKS=ON, runs every benchmark, and ends with one table of
# every figure against its target (medians, p99, ratios).
#
#   deploy/bench.sh                 # build + run all benchmarks (about 50 minutes on 2 cores)
#   ARMPC_BENCH_BUILD_DIR=dir ...   # build directory (default build-bench)
#   ARMPC_BENCH_JOBS=N ...          # parallel compile jobs (default 2)
#   ARMPC_BENCH_QUICK=1 ...         # fewer repetitions and short scale runs, for a smoke run
#   ARMPC_BENCH_ONLY="a b" ...      # only these parts: core qp dds startup workers scale
#   ARMPC_BENCH_SUMMARY_OF=file     # only print the summary table of a saved bench.sh output
#
# Parts:
#   core   bench_core (Google Benchmark): unconstrained step vs its mat-vec floor, identification
#   qp     bench_qp: every stage of the constrained move problem and the whole chain
#   dds    dds_pingpong (raw Cyclone C, two processes and one) and armpc_load latency (through
#          armpc-service), run back to back: the ratio of their p50 is the figure
#   startup  armpc_load scale of 10,000 loops sharing 4 designs (start-up time, every seq 1
#          answered) and of 1,000 loops
#   workers  armpc_load scale of 2,000 loops with 1, 2 and 4 workers: service CPU per sample
#   scale  armpc_load search: the largest number of SISO loops one armpc-service answers at
#          10 Hz with zero deadline misses, unconstrained and constrained, with its CPU
#
# Every DDS process uses deploy/cyclonedds/loopback.xml and a domain of 200..209; the load
# driver starts each armpc-service itself and ends it by its PID. Timings are medians and p99
# on a machine that may be shared: read them with the load average printed beside them.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${ARMPC_BENCH_BUILD_DIR:-build-bench}
jobs=${ARMPC_BENCH_JOBS:-2}
only=${ARMPC_BENCH_ONLY:-core qp dds startup workers scale}
quick=${ARMPC_BENCH_QUICK:-}
want() { [[ " $only " == *" $1 "* ]]; }

if [ -n "${ARMPC_BENCH_SUMMARY_OF:-}" ]; then
  only=""
  log=$ARMPC_BENCH_SUMMARY_OF
else
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DARMPC_BUILD_BENCHMARKS=ON >/dev/null
cmake --build "$build" -j"$jobs" --target bench_core bench_qp dds_pingpong armpc_load armpc-service

export CYCLONEDDS_URI=file://$PWD/deploy/cyclonedds/loopback.xml
bin=$build/tests/bench
service=$build/service/armpc-service
log=$(mktemp "${TMPDIR:-/tmp}/armpc-bench-XXXXXX.log")
trap 'rm -f "$log"' EXIT
fi

loadavg() { cut -d' ' -f1-3 /proc/loadavg; }
if [ -z "${ARMPC_BENCH_SUMMARY_OF:-}" ]; then
echo "## machine"
echo
echo "- nproc: $(nproc)"
echo "- CPU: $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n1)"
echo "- load average before the run (1/5/15 min): $(loadavg)"
echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
echo "- command: deploy/bench.sh${quick:+ (ARMPC_BENCH_QUICK=1)}"
echo
fi

status=0
# run <title> <command...>: prints the command's output and keeps it for the summary.
run() {
  local title=$1
  shift
  echo "## $title"
  echo
  echo "    $*"
  echo
  if ! "$@" 2>&1 | tee -a "$log"; then
    echo "($title failed)"
    status=1
  fi
  echo "- load average after $title: $(loadavg)" | tee -a "$log"
  echo
}

if want core; then
  args=(--benchmark_color=false)
  [ -n "$quick" ] && args+=(--benchmark_min_time=0.05)
  run bench_core "$bin/bench_core" "${args[@]}"
fi
if want qp; then
  args=()
  [ -n "$quick" ] && args+=(--quick)
  run bench_qp "$bin/bench_qp" "${args[@]}"
fi
if want dds; then
  rt=2000
  [ -n "$quick" ] && rt=300
  ARMPC_DDS_DOMAIN=200 run "dds_pingpong (two processes)" "$bin/dds_pingpong" "$rt" --two-processes
  ARMPC_DDS_DOMAIN=201 run "dds_pingpong (one process)" "$bin/dds_pingpong" "$rt" --in-process
  ARMPC_DDS_DOMAIN=202 run "armpc_load latency" "$bin/armpc_load" latency --service "$service" --round-trips "$rt"
fi
if want startup; then
  n=10000
  [ -n "$quick" ] && n=1000
  ARMPC_DDS_DOMAIN=205 run "armpc_load scale ($n loops, 4 designs: start-up)" "$bin/armpc_load" scale --service "$service" \
    --loops "$n" --designs 4 --rate 10 --seconds 5 --workers 2 --tag startup_many
  ARMPC_DDS_DOMAIN=206 run "armpc_load scale (1000 loops: every seq 1)" "$bin/armpc_load" scale --service "$service" \
    --loops 1000 --rate 10 --seconds 5 --workers 2 --tag startup_1000
fi
if want workers; then
  secs=10
  [ -n "$quick" ] && secs=3
  for w in 1 2 4; do
    ARMPC_DDS_DOMAIN=207 run "armpc_load scale (2000 loops, $w workers)" "$bin/armpc_load" scale --service "$service" \
      --loops 2000 --rate 10 --seconds "$secs" --workers "$w" --tag "workers_$w"
  done
fi
if want scale; then
  secs=20
  max=16000
  if [ -n "$quick" ]; then secs=4; max=500; fi
  ARMPC_DDS_DOMAIN=203 run "armpc_load search (unconstrained)" "$bin/armpc_load" search --service "$service" \
    --rate 10 --seconds "$secs" --start 250 --max "$max" --workers 2
  ARMPC_DDS_DOMAIN=204 run "armpc_load search (constrained)" "$bin/armpc_load" search --service "$service" \
    --rate 10 --seconds "$secs" --start 125 --max "$max" --workers 2 --constrained
fi

# ---- summary: one table of every figure against its target ----------------------------
kv() {  # kv <RESULT name> <key>: value of key=... on the RESULT line of that name
  sed -n "s/^RESULT $1 \(.* \)\{0,1\}$2=\([^[:space:]]*\).*/\2/p" "$log" | tail -n1
}
verdict() {  # verdict <value> <op> <target>
  awk -v v="$1" -v t="$3" -v op="$2" 'BEGIN {
    if (v == "" || v == "nan") { print "not measured"; exit }
    ok = (op == "<=") ? (v + 0 <= t + 0) : (v + 0 >= t + 0)
    print ok ? "met" : "MISSED" }'
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "" || b == "" || b + 0 == 0) print ""; else printf "%.2f", a / b }'; }
# The whole-chain rows of bench_qp: "| siso | **whole chain, per interval** | p50 | p99 | ..."
chain() { sed -n "s/^| $1 | \*\*whole chain, per interval\*\* | \([^ ]*\) | \([^ ]*\) |.*/\\$2/p" "$log" | tail -n1; }
pingpong() { sed -n "s/^$1 .* p50=\([0-9.]*\) us.* p99=\([0-9.]*\) us.*/\\$2/p" "$log" | tail -n1; }

echo "## summary against the targets (docs/benchmarks.md)"
echo
echo "| figure | median / p50 | p99 | ratio | target | result |"
echo "|---|---|---|---|---|---|"
for size in siso 2x2; do
  m=$(kv "step_unconstrained_$size" median); p=$(kv "step_unconstrained_$size" p99); r=$(kv "step_unconstrained_$size" ratio)
  f=$(kv "floor_matvec_$size" median)
  echo "| unconstrained step, $size (floor: K_e E mat-vec, $f us) | $m us | $p us | ${r}x floor | <= 5x floor | $(verdict "$r" "<=" 5) |"
done
for size in "siso M5" "2x2 M5"; do
  m=$(chain "$size" 1); p=$(chain "$size" 2)
  echo "| constrained move, whole chain per interval, $size | $m us | $p us | - | p50 <= 20 us | $(verdict "$m" "<=" 20) |"
done
m=$(kv batch_ls_2x2_3000 median); p=$(kv batch_ls_2x2_3000 p99)
echo "| identification: batch LS 2x2, mu 26, n 2, 3000 samples | $m ms | $p ms | - | <= 10 ms | $(verdict "$m" "<=" 10) |"
m=$(kv rls_update_2x2 median); p=$(kv rls_update_2x2 p99)
echo "| identification: one RLS update (same size) | $m us | $p us | - | <= 10 ms | $(verdict "$m" "<=" 10000) |"
m=$(kv dds_e2e_service p50); p=$(kv dds_e2e_service p99); pp=$(pingpong two-processes 1); pq=$(pingpong two-processes 2)
r=$(ratio "$m" "$pp")
echo "| DDS sample published -> move received via armpc-service, lock-step 2x2 | $m us | $p us | ${r}x ping-pong | p50 <= 2x raw ping-pong | $(verdict "$r" "<=" 2) |"
echo "| (raw Cyclone C ping-pong, same payload, two processes) | $pp us | $pq us | - | - | floor |"
for kind in unconstrained constrained; do
  n=$(kv "scale_$kind" loops); c=$(kv "scale_$kind" cpu_per_loop_pct); s=$(kv "scale_$kind" cpu_per_sample_us)
  lp=$(kv "scale_$kind" p50); lq=$(kv "scale_$kind" p99); ip=$(kv "scale_$kind" ipopt)
  extra=""
  [ "$kind" = constrained ] && extra=", Ipopt answered $ip controller solves"
  echo "| SISO loops at 10 Hz, zero misses, $kind (service CPU ${c} % of a core per loop$extra) | N = $n (latency p50 $lp us) | $lq us | - | >= 10000 loops | $(verdict "$n" ">=" 10000) |"
  echo "| service CPU per answered sample at that N, $kind | $s us | - | - | <= 10 us | $(verdict "$s" "<=" 10) |"
done
n=$(kv startup_many loops); t=$(kv startup_many startup_s); f=$(kv startup_many first_answered)
echo "| start-up of $n loops sharing 4 designs (Status of every loop, every worker matched) | $t s | - | - | < 5 s | $(verdict "$t" "<=" 5) |"
echo "| seq 1 answered within Ts, $n loops | $f of $n | - | - | every loop | $(verdict "$f" ">=" "${n:-1}") |"
f=$(kv startup_1000 first_answered)
echo "| seq 1 answered within Ts, 1000 loops | $f of 1000 | - | - | every loop | $(verdict "$f" ">=" 1000) |"
for w in 1 2 4; do
  s=$(kv "workers_$w" cpu_per_sample_us); k=$(kv "workers_$w" clean)
  echo "| service CPU per answered sample, 2000 loops, $w worker(s) (clean run: ${k}) | $s us | - | - | - | - |"
done
echo
[ -z "${ARMPC_BENCH_SUMMARY_OF:-}" ] && echo "- load average at the end: $(loadavg)"
exit $status
