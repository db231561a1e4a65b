#!/usr/bin/env bash
# The multi-host test: armpc on five "hosts" (network namespaces) joined by veth pairs to a
# bridge in a sixth, "switch", namespace, addresses from 198.51.100.0/24 (TEST-NET-2, never
# routed). Nothing is attached to the machine's own namespace: no packet can leave.
#
#   plant      198.51.100.10  armpc-plant (both lines, real time) + armpc_wire_recorder
#   mpc1       198.51.100.11  armpc-service with service-line1.yaml (line1)
#   mpc2       198.51.100.12  armpc-service with service-line2.yaml (line2): scale-out
#   standby    198.51.100.13  armpc-service with service-line1.yaml as line1's hot standby
#   supervisor 198.51.100.14  armpc-supervisor with the alpha schedule
#
# Every process runs the command line of its systemd unit (deploy/systemd), expanded from the
# shipped /etc/armpc/armpc.env (deploy/site) with this host's interface (eth0) and peers (the
# four other hosts), the multi-host Cyclone configuration (unicast, no multicast), the test's
# domain and a discovery tag of its own. Both lines run 150 samples of Ts = 0.2 s in real time.
# The checks, from the plant's traces and the wire trace recorded on the plant host
# (armpc_wire_recorder: every Measurement and Move with the GUID of its writer):
#   - every measurement of both lines answered by exactly one move, none answered twice (line1
#     may leave the one measurement of the takeover unanswered);
#   - line2 answered by one writer only, on mpc2, line1 by mpc1's (scale-out: disjoint loops);
#   - hot standby: line1's primary is killed (SIGKILL) 12 s in (or 5 s after the standby started, if later)
#     and started again 6 s later. The standby's first move comes at most one measurement after
#     the primary's last (takeover within two samples), continues from the applied input with an
#     increment like the primary's last ones (bumpless), and from then on the standby alone
#     answers: the restarted primary writes no move (exactly one writer);
#   - tracking: mean |r - y| over the last 30 samples small; the alpha the supervisor ordered
#     from its own host reached the moves (0 -> 1 -> 0 on line1 in steps; 0 -> 0.5 -> 0.3 on
#     line2, ramped at its certified rate, no step above it).
# Names carry this run's PID, so parallel runs cannot collide; a trap ends every process by
# its PID and deletes every namespace on every exit path. Exit 0 pass, 1 fail, 77 skipped.
#   ARMPC_BUILD_DIR (build)  ARMPC_DDS_DOMAIN (195)  ARMPC_RECORDER_EXE  ARMPC_NETNS_KEEP=1 keeps the logs
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
build=${ARMPC_BUILD_DIR:-$repo/build}
domain=${ARMPC_DDS_DOMAIN:-195}
samples=${ARMPC_NETNS_SAMPLES:-150}  # per line, Ts = 0.2 s: 30 s

skip() { echo "SKIP: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "the multi-host test needs root to create network namespaces (run: sudo ctest -R netns_multihost)"
command -v ip >/dev/null || skip "ip (iproute2) not found"

service_exe=$build/service/armpc-service
plant_exe=$build/clients/plant/armpc-plant
supervisor_exe=$build/clients/supervisor/armpc-supervisor
recorder_exe=${ARMPC_RECORDER_EXE:-$build/tests/netns/armpc_wire_recorder}
for exe in "$service_exe" "$plant_exe" "$supervisor_exe" "$recorder_exe"; do
  [ -x "$exe" ] || { echo "FAIL: $exe not built" >&2; exit 1; }
done

run_id=$$
prefix=armpc-$run_id
work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-netns-$run_id.XXXXXX")
namespaces=()
declare -A pids=()
status=1

cleanup() {
  local name pid deadline
  for name in "${!pids[@]}"; do kill -TERM "${pids[$name]}" 2>/dev/null || true; done
  deadline=$((SECONDS + 10))
  for name in "${!pids[@]}"; do
    pid=${pids[$name]}
    while kill -0 "$pid" 2>/dev/null && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  pids=()
  for name in "${namespaces[@]}"; do ip netns del "$name" 2>/dev/null || true; done
  namespaces=()
  if [ "$status" -eq 0 ] && [ -z "${ARMPC_NETNS_KEEP:-}" ]; then rm -rf "$work"; else echo "logs and traces kept in $work"; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

fail() {
  echo "FAIL: $*" >&2
  local f
  for f in "$work"/*.log; do
    [ -f "$f" ] && { echo "--- $(basename "$f") (last lines)" >&2; tail -n 12 "$f" >&2; }
  done
  exit 1
}

# ---- the network: a switch namespace with a bridge, one namespace per host --------------------
mkns() {
  ip netns add "$1" 2>"$work/netns.err" || skip "cannot create a network namespace: $(cat "$work/netns.err")"
  namespaces+=("$1")
  ip -n "$1" link set lo up
}
switch=$prefix-switch
mkns "$switch"
ip -n "$switch" link add br0 type bridge 2>"$work/netns.err" || skip "no bridge support: $(cat "$work/netns.err")"
ip -n "$switch" link set br0 up
hosts=(plant mpc1 mpc2 standby supervisor)
declare -A addr=([plant]=198.51.100.10 [mpc1]=198.51.100.11 [mpc2]=198.51.100.12 [standby]=198.51.100.13
                 [supervisor]=198.51.100.14)
for h in "${hosts[@]}"; do
  mkns "$prefix-$h"
  # The host end is eth0 inside the host's namespace; the switch end is the port on br0.
  ip -n "$switch" link add "p-$h" type veth peer name eth0 netns "$prefix-$h" 2>"$work/netns.err" ||
    skip "no veth support: $(cat "$work/netns.err")"
  ip -n "$switch" link set "p-$h" master br0 up
  ip -n "$prefix-$h" addr add "${addr[$h]}/24" dev eth0
  ip -n "$prefix-$h" link set eth0 up
done
# Carrier on every host's link (both veth ends up, the bridge port forwarding).
for h in "${hosts[@]}"; do
  deadline=$((SECONDS + 10))
  until ip -n "$prefix-$h" link show eth0 | grep -q "LOWER_UP"; do
    [ $SECONDS -lt $deadline ] || fail "$h: eth0 has no carrier"
    sleep 0.1
  done
done
echo "network: ${#hosts[@]} hosts on a bridge in $switch, 198.51.100.0/24, domain $domain, tag $prefix"

# ---- the hosts' /etc/armpc: the shipped files, traces written into the work directory ---------
etc=$work/etc
mkdir -p "$etc" "$work/var"
cp "$repo"/deploy/site/* "$etc/"
sed -i "s#/var/lib/armpc-plant/#$work/var/#g" "$etc/plant.yaml"
sed -i "s/^samples: .*/samples: $samples/" "$etc/line1-sim.yaml" "$etc/line2-sim.yaml"
source "$repo/tests/support/systemd_exec.sh"

# The command line of UNIT on HOST, from the unit file and armpc.env with this host's settings:
# sets cmd (the argv) and UNIT_ENV (the unit's environment) in this shell.
command_of() {  # command_of HOST UNIT [KEY=VALUE...]
  local h=$1 unit=$2 o i=1 line
  shift 2
  local -a peers=()
  for o in "${hosts[@]}"; do [ "$o" != "$h" ] && peers+=("ARMPC_DDS_PEER$i=${addr[$o]}") && i=$((i + 1)); done
  UNIT_ENV=()
  unit_env_load "$etc/armpc.env" "CYCLONEDDS_URI=file://$repo/deploy/cyclonedds/multihost.xml" \
    ARMPC_DDS_INTERFACE=eth0 "ARMPC_DDS_DOMAIN=$domain" "ARMPC_DDS_TAG=$prefix" "${peers[@]}" \
    "ARMPC_SERVICE_CONFIG=$etc/service-line1.yaml" "ARMPC_PLANT_CONFIG=$etc/plant.yaml" \
    "ARMPC_SUPERVISOR_SCHEDULE=$etc/supervisor.yaml" "$@"
  line=$(unit_exec "$repo/deploy/systemd/$unit.service" |
    sed -e "s#^/usr/bin/armpc-service#$service_exe#" -e "s#^/usr/bin/armpc-plant#$plant_exe#" \
        -e "s#^/usr/bin/armpc-supervisor#$supervisor_exe#")
  read -r -a cmd <<<"$line"
  # The DDS part of the unit's environment, for start().
  host_env=()
  for o in CYCLONEDDS_URI ARMPC_DDS_INTERFACE ARMPC_DDS_DOMAIN ARMPC_DDS_TAG ARMPC_DDS_PEER1 ARMPC_DDS_PEER2 \
           ARMPC_DDS_PEER3 ARMPC_DDS_PEER4; do
    host_env+=("$o=${UNIT_ENV[$o]}")
  done
}

# start NAME HOST CMD...: in HOST's namespace with host_env (of the last command_of), in the background.
start() {
  local name=$1 h=$2
  shift 2
  # At the priority the units give them (Nice=-10): a loaded machine's compile jobs must not
  # make a real-time loop miss its interval, here as on a plant's host.
  ip netns exec "$prefix-$h" nice -n -10 env "${host_env[@]}" "$@" >"$work/$name.log" 2>&1 &
  pids[$name]=$!
  echo "  $name on $h (${addr[$h]}), pid ${pids[$name]}: $*" >>"$work/commands.txt"
  echo "    env: ${host_env[*]}" >>"$work/commands.txt"
}
alive() { [ -n "${pids[$1]:-}" ] && kill -0 "${pids[$1]}" 2>/dev/null; }
# stop NAME: SIGTERM by PID (a no-op when it has exited), wait; its exit code goes to rcs[NAME].
declare -A rcs=()
stop() {
  local rc=0
  kill -TERM "${pids[$1]}" 2>/dev/null || true
  wait "${pids[$1]}" || rc=$?
  unset "pids[$1]"
  rcs[$1]=$rc
}
wait_log() {  # wait_log NAME PATTERN SECONDS
  local deadline=$((SECONDS + $3))
  until grep -q "$2" "$work/$1.log" 2>/dev/null; do
    alive "$1" || fail "$1 exited before '$2' appeared in its log"
    [ $SECONDS -lt $deadline ] || fail "'$2' not in $1's log within $3 s"
    sleep 0.1
  done
}

# ---- the run ---------------------------------------------------------------------------------
# Hot standby: mpc1 is line1's primary, the standby host its standby (the shipped armpc.env
# has --role primary; the standby host's says standby). mpc2 is an arbitrated primary without a
# standby, so neither MPC host answers the other's loop ids.
: >"$work/commands.txt"
service_on() {  # service_on NAME HOST CONFIG ROLE
  command_of "$2" armpc-service "ARMPC_SERVICE_CONFIG=$etc/$3"
  "${cmd[0]}" --check-config "${cmd[@]:1}" >"$work/check-$1.log" 2>&1 || fail "check-config of $3: $(cat "$work/check-$1.log")"
  local i found=0
  for i in "${!cmd[@]}"; do
    [ "${cmd[$i]}" = "--role" ] && cmd[$((i + 1))]=$4 && found=1
  done
  [ $found -eq 1 ] || fail "the ExecStart of armpc-service (ARMPC_SERVICE_ARGS of armpc.env) has no --role"
  start "$1" "$2" "${cmd[@]}"
}
service_on mpc1 mpc1 service-line1.yaml primary
service_on mpc2 mpc2 service-line2.yaml primary
command_of plant armpc-plant
# The recorder is the test's instrument, not a unit: it runs under SCHED_RR where this machine
# allows it. A Move lives one Ts (lifespan): a recorder stalled longer by a loaded machine (once
# 360 ms, seq 129 of both lines) never sees a move the service sent in time, and the check would
# count it unanswered.
recorder_rt=()
chrt -r 10 true 2>/dev/null && recorder_rt=(chrt -r 10)
start recorder plant "${recorder_rt[@]}" "$recorder_exe" --out "$work/wire.csv" --sample-time 0.2
for name in mpc1 mpc2; do wait_log "$name" "ready" 60; done
wait_log recorder "recording" 30
# An arbitrated service takes over no loop in its first 3 s (discovery grace, counted from
# before "ready"): the plant starts after it, so that its first samples are answered.
sleep 3

t0=$SECONDS
start plant plant "${cmd[@]}"
command_of supervisor armpc-supervisor
start supervisor supervisor "${cmd[@]}"
# The standby joins a running loop, as it would in a plant: once the primary answers line1 (every
# arbitrated service starts tracking, so started together with the primary it could take the
# loop at the first measurement), and it is in step (it has seen the primary's Move writer)
# long before the primary is killed.
deadline=$((SECONDS + 60))
until [ "$(awk -F, '$1 == "V" && $2 == "line1"' "$work/wire.csv" | wc -l)" -ge 5 ]; do
  alive plant || fail "armpc-plant exited before line1 was answered"
  [ $SECONDS -lt $deadline ] || fail "no moves of line1 within 60 s"
  sleep 0.1
done
standby_started=$SECONDS
service_on standby standby service-line1.yaml standby
wait_log standby "another service's Move writer: rank 0" 30
echo "processes:"; cat "$work/commands.txt"

# The plant exits when both lines have run their samples. With a standby: line1's primary is
# killed (SIGKILL: no goodbye, as when its host dies) 12 s in, and started again 6 s later.
# Not before the standby is past its own discovery grace (3 s from its start; 2 s margin): on a
# loaded machine the plant's first moves, and so the standby's start, can come 13 s in, and a
# standby still in its grace rightly takes over nothing.
kill_at=$((t0 + 12)) killed=0 restarted=0
[ $kill_at -ge $((standby_started + 5)) ] || kill_at=$((standby_started + 5))
restart_at=$((kill_at + 6))
[ $restart_at -le $((t0 + samples / 5 - 6)) ] ||
  fail "the standby started $((standby_started - t0)) s into the run: too late to kill and restart the primary within it"
deadline=$((SECONDS + samples / 5 + 60))
while alive plant; do
  if [ $killed -eq 0 ] && [ $SECONDS -ge $kill_at ]; then
    kill -KILL "${pids[mpc1]}"
    wait "${pids[mpc1]}" 2>/dev/null || true
    unset "pids[mpc1]"
    killed=1
    echo "primary on mpc1 killed (SIGKILL) at +$((SECONDS - t0)) s"
  fi
  if [ $killed -eq 1 ] && [ $restarted -eq 0 ] && [ $SECONDS -ge $restart_at ]; then
    mv "$work/mpc1.log" "$work/mpc1-killed.log"
    service_on mpc1 mpc1 service-line1.yaml primary
    restarted=1
    echo "primary on mpc1 started again at +$((SECONDS - t0)) s"
  fi
  [ $killed -eq 1 ] && [ $restarted -eq 0 ] || alive mpc1 || fail "armpc-service on mpc1 exited during the run"
  alive mpc2 || fail "armpc-service on mpc2 exited during the run"
  alive standby || fail "the standby armpc-service exited during the run"
  [ $SECONDS -lt $deadline ] || fail "armpc-plant did not finish within $((deadline - t0)) s"
  sleep 0.2
done
stop plant; plant_rc=${rcs[plant]}
echo "plant finished after $((SECONDS - t0)) s, exit $plant_rc; $(grep -o "[0-9]* samples, [0-9]* without a move" "$work/plant.log" | paste -sd ';' | sed 's/;/; /g') (moves later than the next sample)"
[ $restarted -eq 1 ] || fail "the run ended before the primary was started again"
while alive supervisor; do
  [ $SECONDS -lt $deadline ] || fail "armpc-supervisor did not finish"
  sleep 0.2
done
stop supervisor; sup_rc=${rcs[supervisor]}
sleep 0.3  # the last moves reach the recorder
stop recorder; rec_rc=${rcs[recorder]}
for name in mpc1 mpc2 standby; do
  stop "$name"
  [ "${rcs[$name]}" -eq 0 ] || fail "armpc-service $name did not stop cleanly (exit ${rcs[$name]})"
done
# Exit 3: some moves came after the plant's next sample (it held its input meanwhile). On a
# loaded machine that happens; whether each measurement was answered is decided on the wire.
[ "$plant_rc" -eq 0 ] || [ "$plant_rc" -eq 3 ] || fail "armpc-plant exited $plant_rc"
[ "$sup_rc" -eq 0 ] || fail "armpc-supervisor exited $sup_rc (an alpha order was not acknowledged)"
[ "$rec_rc" -eq 0 ] || fail "the wire recorder exited $rec_rc"
grep -q "line1" "$work/mpc1.log" && ! grep -q "loop line2 (" "$work/mpc1.log" || fail "mpc1 should host line1 only"
grep -q "line2" "$work/mpc2.log" && ! grep -q "loop line1 (" "$work/mpc2.log" || fail "mpc2 should host line2 only"

# ---- the checks, from the traces -------------------------------------------------------------
echo
echo "wire trace on the plant host ($work/wire.csv):"
awk -F, -v samples="$samples" -v handover=line1 '
  # The recorder may discover the plant a moment after the plant starts: a loop is checked from
  # its first recorded measurement (at most the first 5 may be missing), its moves from seq 1.
  NR == 1 { next }
  $1 == "M" { m[$2, $3] = $6; nm[$2]++; loops[$2] = 1; if (!($2 in first) || $3 < first[$2]) first[$2] = $3 }
  $1 == "V" { v[$2, $3]++; nv[$2]++; if (v[$2, $3] == 1 && (($2, $3) in m)) lat[$2, ++nl[$2]] = ($6 - m[$2, $3]) / 1e6
              if (!(($2, $4) in seenw)) { seenw[$2, $4] = 1; nw[$2]++; writer[$2] = $4 } }
  END {
    bad = 0
    for (l in loops) {
      unanswered = 0; twice = 0; stray = 0; missing = 0
      for (k = 1; k <= samples; ++k) {
        c = v[l, k] + 0
        if (k >= first[l] && !((l, k) in m)) ++missing
        if (c == 0) ++unanswered
        if (c > 1) ++twice
      }
      for (key in v) { split(key, p, SUBSEP); if (p[1] == l && (p[2] < 1 || p[2] > samples)) ++stray }
      # Answer latency: stamp of the move (service clock) - stamp of the measurement (plant
      # clock); the namespaces share the clock of the machine.
      n = nl[l]; for (i = 1; i <= n; ++i) x[i] = lat[l, i]
      for (i = 2; i <= n; ++i) { t = x[i]; for (j = i - 1; j >= 1 && x[j] > t; --j) x[j + 1] = x[j]; x[j + 1] = t }
      printf "  %-6s %4d measurements (from seq %d), %4d moves, %d writer(s) %s; unanswered %d, answered twice %d, stray %d; latency median %.1f ms, max %.1f ms\n",
             l, nm[l], first[l], nv[l], nw[l], writer[l], unanswered, twice, stray, n ? x[int((n + 1) / 2)] : 0, n ? x[n] : 0
      if (first[l] > 5 || missing) { print "  " l ": measurements missing from the trace"; bad = 1 }
      # The loop with a standby may leave the one measurement of the takeover unanswered
      # (checked below: then it lies between the last primary and the first standby move), or
      # answer it twice with the same move (checked below: the primary was killed while sending it).
      if (unanswered > (l == handover ? 1 : 0) || twice > (l == handover ? 1 : 0) || stray) bad = 1
      # The loop with a standby is handed over once (checked below); every other has one writer.
      if (l != handover && nw[l] != 1) { print "  " l ": expected one writer of moves"; bad = 1 }
    }
    if (!("line1" in loops) || !("line2" in loops)) { print "  both lines must be on the wire"; bad = 1 }
    # The first 12 bytes of a GUID name the participant: a different process answers each line.
    exit bad
  }' "$work/wire.csv" || fail "the wire trace shows a measurement not answered exactly once, or a wrong writer"

echo "hot standby of line1 (primary killed at +$((kill_at - t0)) s, started again at +$((restart_at - t0)) s):"
  awk -F, -v samples="$samples" -v other="$(awk -F, '$1 == "V" && $2 == "line2" { print substr($4, 1, 24); exit }' "$work/wire.csv")" '
    NR == 1 { next }
    $1 == "M" && $2 == "line1" { ua[$3] = $7 }
    $1 == "V" && $2 == "line1" {
      if (!($4 in order)) { order[$4] = ++nw; name[nw] = $4; data[nw] = $11; lo[nw] = $3 }
      w = order[$4]; hi[w] = $3; cnt[w]++; du[$3] = $8 + 0; u[$3] = $7 + 0; by[$3] = w; uw[w, $3] = $7 + 0
    }
    function abs(x) { return x < 0 ? -x : x }
    END {
      bad = 0
      if (nw != 2) { printf "  expected two writers of line1 moves (primary, then standby), found %d\n", nw; exit 1 }
      for (w = 1; w <= 2; ++w)
        printf "  writer %d %s (%s): %d moves, seq %d..%d\n", w, name[w], data[w] == "" ? "no user data" : data[w], cnt[w], lo[w], hi[w]
      # The writers are the primary (rank 0) and then the standby (rank 1), by their USER_DATA.
      if (data[1] != "armpc-rank=0" || data[2] != "armpc-rank=1") { print "  expected the rank-0 primary, then the rank-1 standby"; bad = 1 }
      # One switch-over: every primary move precedes every standby move, so one writer at a time.
      # One exception: SIGKILL can land while the primary sends its move to one host after the
      # other (unicast): the plant got it, the standby did not and answers that seq too, with the
      # same move (the same controller). The plant applies the first.
      if (hi[1] == lo[2] && abs(uw[1, lo[2]] - uw[2, lo[2]]) <= 1e-9) {
        printf "  seq %d answered by both with the same move u %.6f: the primary was killed while sending it\n", lo[2], uw[2, lo[2]]
        hi[1] = lo[2] - 1; cnt[1]--
      }
      if (hi[1] >= lo[2]) { print "  the primary and the standby both answered between seq " lo[2] " and " hi[1]; bad = 1 }
      if (lo[1] != 1 || cnt[1] != hi[1]) { print "  the primary left measurements unanswered before it was killed"; bad = 1 }
      gap = lo[2] - hi[1] - 1
      printf "  takeover: last primary move seq %d, first standby move seq %d: %d measurement(s) without an answer (limit 1: within two samples)\n", hi[1], lo[2], gap
      if (gap > 1) bad = 1
      # Bumpless: the first standby move continues from the input the plant applied, with an
      # increment like the primary made in its last 20 intervals.
      k = lo[2]; ref = 0
      for (j = hi[1] - 19; j <= hi[1]; ++j) if ((j in du) && abs(du[j]) > ref) ref = abs(du[j])
      limit = ref * 1.5 > 0.05 ? ref * 1.5 : 0.05
      printf "  first standby move: u(k) %.5f = u_applied %.5f + du %.5f; max |du| of the last 20 primary moves %.5f (limit for the takeover %.5f)\n", u[k], ua[k], du[k], ref, limit
      if (!(k in ua)) { print "  the measurement the standby answered first is not in the trace"; bad = 1 }
      else if (abs(u[k] - (ua[k] + du[k])) > 1e-6) { print "  the first standby move does not continue from the applied input"; bad = 1 }
      if (abs(du[k]) > limit) bad = 1
      # The restarted primary (a third writer) never answered: nw == 2 above. Exactly one writer
      # from the takeover to the end:
      printf "  after the takeover: %d of %d measurements answered by the standby alone; the restarted primary wrote 0 moves\n", cnt[2], samples - lo[2] + 1
      printf "takeover_seq=%d\n", lo[2] > "/dev/stderr"
      if (hi[2] != samples || cnt[2] != samples - lo[2] + 1) bad = 1
      if (substr(name[2], 1, 24) == other || substr(name[1], 1, 24) == other) { print "  line1 answered by line2 service"; bad = 1 }
      exit bad
    }' "$work/wire.csv" 2>"$work/takeover.txt" || fail "the hot-standby handover of line1 is not what the issue asks for"
# Bumpless in the output too: |r - y| over the 10 samples from the takeover stays in the band of
# the 20 samples before it (noise and the last moves), where a bump of the input would show.
takeover_k=$(($(sed -n 's/^takeover_seq=//p' "$work/takeover.txt") - 1))  # the trace counts k from 0
awk -F, -v k0="$takeover_k" '
  NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
  { e = $col["r1"] - $col["y1"]; e = e < 0 ? -e : e
    if ($1 >= k0 - 20 && $1 < k0 && e > before) before = e
    if ($1 >= k0 && $1 < k0 + 10 && e > after) after = e }
  END {
    limit = 2 * before > 0.05 ? 2 * before : 0.05
    printf "  output: max |r - y| %.4f over the 10 samples from the takeover, %.4f over the 20 before (limit %.4f)\n", after, before, limit
    exit !(after <= limit)
  }' "$work/var/line1.csv" || fail "the output of line1 shows a bump at the takeover"
grep -q "ready" "$work/mpc1.log" || fail "the restarted primary did not come up"

# Tracking, from the plant's traces (columns k, r1.., y1.., u1.., du1.., alpha), and the alpha
# the moves used, from the wire (the plant's trace shows its own alpha where a move came late).
trace_check() {  # trace_check LOOP TOLERANCE EXPECTED_PLATEAUS MAX_STEP
  # The alphas the moves used, as plateaus (a value held by at least 3 consecutive moves):
  # a 'switching' loop steps between them, a 'frozen' one ramps at its rate limit (MAX_STEP).
  local seen
  seen=$(awk -F, -v loop="$1" -v max_step="$4" '
    function close_run() { if (run >= 3 && (s == "" || last_plateau != prev)) { s = s (s == "" ? "" : " ") prev; last_plateau = prev } }
    $1 == "V" && $2 == loop { a = $10 + 0
      if (n++ > 0 && a != prev) { d = a - prev; d = d < 0 ? -d : d; if (d > step) step = d; close_run(); run = 0 }
      prev = a; ++run }
    END { close_run(); if (step > max_step + 1e-9) s = s " (step " step " above " max_step ")"; print s }' "$work/wire.csv")
  awk -F, -v loop="$1" -v tol="$2" -v expected="$3" -v seen="$seen" '
    NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; ny = 0; while (("y" (ny + 1)) in col) ++ny; next }
    { n++; for (j = 1; j <= ny; ++j) { e = $col["r" j] - $col["y" j]; err[n, j] = e < 0 ? -e : e } }
    END {
      worst = 0
      for (j = 1; j <= ny; ++j) { s = 0; for (i = n - 29; i <= n; ++i) s += err[i, j]; s /= 30; if (s > worst) worst = s }
      printf "  %-6s %d samples, mean |r - y| over the last 30: %.4f (limit %s); alpha plateaus of the moves: %s\n", loop, n, worst, tol, seen
      exit !(worst < tol && seen == expected)
    }' "$work/var/$1.csv"
}
echo "plant traces:"
trace_check line1 0.05 "0 1 0" 1 || fail "line1 does not track, or the supervisor's alpha 0 -> 1 -> 0 did not reach its moves"
# line2 is certified 'frozen': alpha ramps at 0.00827409 per sample (--check-config prints it).
trace_check line2 0.1 "0 0.5 0.3" 0.0082741 ||
  fail "line2 does not track, or the supervisor's alpha 0 -> 0.5 -> 0.3 did not reach its moves at the certified rate"
echo "supervisor: $(grep -c "applied" "$work/supervisor.log") orders acknowledged by the services' Status"
for h in mpc1 mpc2; do
  echo "$h eth0: $(ip -n "$prefix-$h" -s link show eth0 | awk '/RX:/ { getline; rx = $2 } /TX:/ { getline; tx = $2 } END { print rx " packets in, " tx " out" }')"
done
status=0
echo "multi-host test passed"
