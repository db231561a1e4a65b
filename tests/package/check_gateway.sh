#!/usr/bin/env bash
# The C plant gateway (clients/gateway) against a real armpc-service over loopback:
#   1. cmake --install of the runtime and dev components into a scratch prefix; the gateway
#      built out of tree from the installed IDL (find_package(armpc), idlc)
#   2. armpc-service (this build) with one loop; the gateway feeds it 40 measurements from a
#      file and applies each Move; service and gateway are ended by their PIDs (and die with
#      this script: setpriv --pdeathsig)
#   3. every measurement answered, and each applied u equal (1e-12) to the core's LoopController
#      (the Python module of this build) stepped with the same y and u(k-1)
# Needs CYCLONEDDS_URI (loopback.xml) and ARMPC_DDS_DOMAIN from ctest. Exit 0 good, 1 failed.
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
src=$(cd "$(dirname "$0")/../.." && pwd)
[ -n "${CYCLONEDDS_URI:-}" ] && [ -n "${ARMPC_DDS_DOMAIN:-}" ] || { echo "FAIL: run through ctest (CYCLONEDDS_URI, ARMPC_DDS_DOMAIN)" >&2; exit 1; }
work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-gateway.XXXXXX")
svc=""
cleanup() {
  if [ -n "$svc" ] && kill -0 "$svc" 2>/dev/null; then
    kill -TERM "$svc"
    for _ in $(seq 100); do kill -0 "$svc" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$svc" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; [ -f "$work/service.log" ] && tail -20 "$work/service.log" >&2; exit 1; }

prefix=$work/prefix
for c in runtime dev; do
  cmake --install "$build" --prefix "$prefix" --component "$c" >"$work/install-$c.log" || fail "install $c"
done
gw_src=$prefix/share/doc/armpc-dev/gateway
[ -f "$gw_src/gateway.c" ] || fail "the gateway's source is not installed ($gw_src)"
cmake -S "$gw_src" -B "$work/gw" -DCMAKE_PREFIX_PATH="$prefix" >"$work/gw-configure.log" 2>&1 || { cat "$work/gw-configure.log"; fail "configure of the gateway"; }
cmake --build "$work/gw" >"$work/gw-build.log" 2>&1 || { cat "$work/gw-build.log"; fail "build of the gateway"; }
echo "gateway built against $prefix"

loop=gateway-$$
cat >"$work/loops.yaml" <<YAML
loops:
  - loop_id: $loop
    sample_time: 0.2
    model:
      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}
      mu: 10
      n: 3
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.1}
    alpha: 0.5
    setpoint: 1.0
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: none}
YAML
setpriv --pdeathsig KILL "$build/service/armpc-service" --config "$work/loops.yaml" --workers 1 >"$work/service.log" 2>&1 &
svc=$!
for _ in $(seq 300); do grep -q "ready" "$work/service.log" && break; kill -0 "$svc" 2>/dev/null || fail "armpc-service exited"; sleep 0.1; done
grep -q "ready" "$work/service.log" || fail "armpc-service not ready within 30 s"

# A measured output that moves like a plant's: 40 samples, deterministic.
awk 'BEGIN { for (k = 0; k < 40; k++) printf "%.6f\n", 0.8 * (1 - exp(-k / 8.0)) + 0.02 * sin(k) }' >"$work/y.txt"
rc=0
setpriv --pdeathsig KILL "$work/gw/armpc-gateway" --loop "$loop" --sample-time 0.2 --timeout 5 --input "$work/y.txt" \
  >"$work/gateway.out" 2>"$work/gateway.err" || rc=$?
cat "$work/gateway.err"
[ "$rc" -eq 0 ] || fail "the gateway exited $rc: $(tail -3 "$work/gateway.out")"
[ "$(grep -c '|' "$work/gateway.out")" -eq 40 ] || fail "expected 40 answered samples, got: $(wc -l <"$work/gateway.out")"
head -3 "$work/gateway.out" | sed 's/^/  /'

PYTHONPATH=$build/python /usr/bin/python3 - "$work/gateway.out" <<'PY'
import sys
import numpy as np
import armpc
rows = [line.split("|") for line in open(sys.argv[1])]
y = [float(r[0].split()[1]) for r in rows]
u = [float(r[1]) for r in rows]
model = armpc.model_from_transfer_function(armpc.TransferMatrix([[armpc.c2d([1], [15, 23, 9, 1], 0.2)]]), mu=10, n=3)
loop = armpc.LoopController(model, [armpc.ControllerTuning("conservative", 10, 1, move_weight=np.array([1.0])),
                                    armpc.ControllerTuning("aggressive", 10, 2, move_weight=np.array([0.1]))])
u_prev = 0.0
loop.reset(np.array([y[0]]), np.array([u_prev]))
worst = 0.0
for k, (yk, uk) in enumerate(zip(y, u)):
    expected = loop.step(np.array([yk]), np.array([u_prev]), np.array([1.0]), alpha=0.5)["u"][0]
    worst = max(worst, abs(uk - expected) / max(1.0, abs(expected)))
    u_prev = uk
print(f"  applied u against the core's LoopController: largest relative difference {worst:.3g} over {len(u)} samples")
sys.exit(0 if worst <= 1e-12 else 1)
PY
echo "gateway check passed"
