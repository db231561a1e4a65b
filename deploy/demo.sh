#!/usr/bin/env bash
# Networked demo over loopback DDS: one armpc-service (two loops: the thesis SISO plant (8.78)
# and the 2x2 Wood-Berry column, each with two controllers blended by alpha), one armpc-plant
# process simulating both plants in real time, and an armpc-supervisor schedule switching alpha
# 0 -> 0.5 -> 1 mid-run. Then a summary per loop from the plant's trace CSVs and gnuplot PNGs.
#   ARMPC_BUILD_DIR (build)  ARMPC_DEMO_OUT (out/demo)  ARMPC_DDS_DOMAIN (7)  ARMPC_DEMO_TIMEOUT (120 s)
#   ARMPC_DEMO_MAX_LATE_PERCENT (2): moves later than the plant's next sample allowed per loop
# Every process is started in the background with its PID recorded; the trap stops exactly those.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
build=${ARMPC_BUILD_DIR:-build}
out=${ARMPC_DEMO_OUT:-out/demo}
limit=${ARMPC_DEMO_TIMEOUT:-120}
case "$build" in /*) ;; *) build="$repo/$build" ;; esac
case "$out" in /*) ;; *) out="$repo/$out" ;; esac
mkdir -p "$out"
export CYCLONEDDS_URI="file://$repo/deploy/cyclonedds/loopback.xml"
export ARMPC_DDS_DOMAIN=${ARMPC_DDS_DOMAIN:-7}

service_exe="$build/service/armpc-service"
plant_exe="$build/clients/plant/armpc-plant"
supervisor_exe="$build/clients/supervisor/armpc-supervisor"
monitor_exe="$build/clients/monitor/armpc-monitor"  # optional: Status recording and final table
for exe in "$service_exe" "$plant_exe" "$supervisor_exe"; do
  [ -x "$exe" ] || { echo "demo: $exe not built" >&2; exit 1; }
done

# The plant config names its simulation files and CSVs relative to itself: run from a copy in $out.
work="$out/demo-run"
rm -rf "$work" && mkdir -p "$work"
cp deploy/examples/demo-loops.yaml deploy/examples/demo-plant.yaml deploy/examples/demo-siso.yaml \
   deploy/examples/demo-2x2.yaml deploy/examples/demo-supervisor.yaml "$work/"

declare -A pids=()
cleanup() {
  local name
  for name in "${!pids[@]}"; do
    kill -TERM "${pids[$name]}" 2>/dev/null || true
  done
  for name in "${!pids[@]}"; do
    wait "${pids[$name]}" 2>/dev/null || true
  done
  pids=()
}
trap cleanup EXIT
trap 'exit 130' INT TERM

start() {  # start NAME CMD...: in the background, log in $work/NAME.log
  local name=$1; shift
  "$@" >"$work/$name.log" 2>&1 &
  pids[$name]=$!
}
alive() { kill -0 "${pids[$1]}" 2>/dev/null; }
fail() {
  echo "demo: $1" >&2
  local name
  for name in service plant supervisor; do
    [ -f "$work/$name.log" ] && { echo "--- $name.log (last lines)" >&2; tail -n 8 "$work/$name.log" >&2; }
  done
  exit 1
}

echo "domain $ARMPC_DDS_DOMAIN on loopback ($CYCLONEDDS_URI); logs and traces in $work"
start service "$service_exe" --config "$work/demo-loops.yaml" --workers 2 --status-period-ms 500
sleep 1
alive service || fail "armpc-service exited at start-up"
[ -x "$monitor_exe" ] && start monitor "$monitor_exe" record --csv "$work/monitor.csv"
start plant "$plant_exe" --config "$work/demo-plant.yaml"
start supervisor "$supervisor_exe" schedule "$work/demo-supervisor.yaml"

# Wait for the plant (it exits 0 when every sample was answered).
deadline=$((SECONDS + limit))
while alive plant; do
  alive service || fail "armpc-service exited while the plant was running"
  [ $SECONDS -lt $deadline ] || fail "armpc-plant did not finish within $limit s (still running:$(alive service && echo " armpc-service")$(alive supervisor && echo " armpc-supervisor"))"
  sleep 0.2
done
plant_rc=0; wait "${pids[plant]}" || plant_rc=$?; unset 'pids[plant]'
# 3: some moves came after the plant's next sample (a loaded machine); the plant held its input
# then, as a real one would. The summary counts them; more than max_late_percent fails the demo.
[ "$plant_rc" -eq 0 ] || [ "$plant_rc" -eq 3 ] || fail "armpc-plant exited with code $plant_rc"
while alive supervisor; do
  [ $SECONDS -lt $deadline ] || fail "armpc-supervisor did not finish within $limit s"
  sleep 0.2
done
sup_rc=0; wait "${pids[supervisor]}" || sup_rc=$?; unset 'pids[supervisor]'
[ "$sup_rc" -eq 0 ] || fail "armpc-supervisor exited with code $sup_rc"
if [ -x "$monitor_exe" ]; then
  echo
  echo "service Status at the end (armpc-monitor):"
  "$monitor_exe" watch --duration 1.2 --period-ms 1000 | awk 'BEGIN { RS = ""; ORS = "\n" } { last = $0 } END { print last }'
fi
cleanup
[ -s "$work/monitor.csv" ] && "$monitor_exe" plot "$work/monitor.csv" --out "$out" || true

# Moves that did not come before the plant's next sample, per loop (armpc-plant's last line).
late_moves() {  # late_moves LOOP
  sed -n "s/.* loop $1: [0-9]* samples, \([0-9]*\) without a move.*/\1/p" "$work/plant.log" | tail -n 1
}
max_late_percent=${ARMPC_DEMO_MAX_LATE_PERCENT:-2}

# Summary per loop from the trace CSVs (columns k, r1.., y1.., u1.., du1.., alpha).
summary() {  # summary LOOP CSV LATE
  awk -F, -v loop="$1" -v late="$3" '
    NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i
              ny = 0; while (("y" (ny + 1)) in col) ++ny
              nu = 0; while (("u" (nu + 1)) in col) ++nu
              next }
    { ++n; for (i = 1; i <= NF; ++i) last[i] = $i
      for (j = 1; j <= nu; ++j) { d = $col["du" j]; if (d < 0) d = -d; if (d > maxdu[j]) maxdu[j] = d }
      a = $col["alpha"] + 0
      if (n == 1 || a != prev) { ++m; ev_v[m] = a; ev_k[m] = $col["k"] + 0; prev = a } }
    END {
      # A ramp at the certified rate (alpha moves every sample the same way) is one entry.
      seen = ev_v[1] " (k " ev_k[1] ")"
      for (i = 2; i <= m; i = j + 1) {
        j = i
        while (j < m && ev_k[j + 1] == ev_k[j] + 1 && (ev_v[j + 1] - ev_v[j]) * (ev_v[i] - ev_v[i - 1]) > 0) ++j
        if (j - i >= 2) seen = seen " -> ramp to " ev_v[j] " (k " ev_k[i] ".." ev_k[j] ")"
        else for (t = i; t <= j; ++t) seen = seen " -> " ev_v[t] " (k " ev_k[t] ")"
      }
      printf "%-10s %7d %6s  ", loop, n, late
      s = ""; for (j = 1; j <= ny; ++j) { e = last[col["r" j]] - last[col["y" j]]; if (e < 0) e = -e; s = s sprintf("%s%.4f", j > 1 ? " " : "", e) }
      printf "%-16s ", s
      s = ""; for (j = 1; j <= nu; ++j) s = s sprintf("%s%.4f", j > 1 ? " " : "", maxdu[j])
      printf "%-16s %s\n", s, seen
    }' "$2"
}
echo
printf "%-10s %7s %6s  %-16s %-16s %s\n" loop samples late "final |r-y|" "max |du|" "alpha seen (from sample k)"
too_late=""
for loop in demo-siso demo-2x2; do
  late=$(late_moves "$loop")
  [ -n "$late" ] || fail "armpc-plant did not report loop $loop"
  summary "$loop" "$work/$loop.csv" "$late"
  samples=$(($(wc -l <"$work/$loop.csv") - 1))
  [ $((100 * late)) -le $((max_late_percent * samples)) ] || too_late+=" $loop ($late of $samples)"
done
[ "$plant_rc" -eq 0 ] || echo "note: some moves came after the plant's next sample (the machine was busy); the plant held its input for those samples"

# Plots: y and r, u, alpha per loop (one PNG per loop, three panels).
if command -v gnuplot >/dev/null; then
  for loop in demo-siso demo-2x2; do
    csv="$work/$loop.csv"
    header=$(head -n 1 "$csv")
    ny=$(tr , '\n' <<<"$header" | grep -c '^y[0-9]')
    nu=$(tr , '\n' <<<"$header" | grep -c '^u[0-9]')
    yplot="" uplot=""
    for ((j = 1; j <= ny; ++j)); do
      yplot+="${yplot:+, }'$csv' using 'k':'y$j' with lines lw 2 title 'y$j', '' using 'k':'r$j' with steps dt 2 title 'r$j'"
    done
    for ((j = 1; j <= nu; ++j)); do
      uplot+="${uplot:+, }'$csv' using 'k':'u$j' with steps lw 2 title 'u$j'"
    done
    gnuplot <<GP
set terminal pngcairo size 1000,900
set output '$out/$loop.png'
set datafile separator ','
set key autotitle columnhead
set grid
set multiplot layout 3,1 title '$loop over loopback DDS (armpc-service + armpc-plant + armpc-supervisor)'
set ylabel 'y, r'
plot $yplot
set ylabel 'u'
plot $uplot
set ylabel 'alpha'
set xlabel 'sample k'
set yrange [-0.05:1.05]
plot '$csv' using 'k':'alpha' with steps lw 2 title 'alpha (from the moves)'
unset multiplot
GP
    echo "plot: $out/$loop.png"
  done
else
  echo "gnuplot not found: no plots"
fi
[ -z "$too_late" ] || { echo "demo: more than $max_late_percent % of the moves came late:$too_late" >&2; exit 1; }
