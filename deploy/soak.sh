#!/usr/bin/env bash
# Soak: N lock-step samples through one loop of a real armpc-service over loopback DDS, with
# faults sprinkled in (NaN, duplicates, reordered seq, wrong length, stale stamps) and setpoint
# and alpha changes; the service's RSS is sampled from /proc/PID/status.
#
#   deploy/soak.sh [--samples N] [--build DIR] [--domain ID] [--no-build] [-- DRIVER OPTIONS]
#
#   --samples   good samples (default 1000000)
#   --build     build directory with armpc-service and armpc_soak_driver (default build)
#   --domain    DDS domain id (default 210; the soak uses 210..214)
#   --no-build  do not (re)build the two executables
# Driver options (tests/soak/soak_driver.cpp): --fault-every 50, --tuning-every 1000,
# --setpoint-every 500, --rss-every 10000, --warmup 0.1, --rss-tolerance 0.05, --seed 1.
# Writes DIR/soak-service.log, DIR/soak-rss.csv and DIR/soak.log; exit 0 when every check held.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build
samples=1000000
domain=210
do_build=1
extra=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --samples) samples=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --no-build) do_build=0; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "$0: unknown argument $1" >&2; exit 2 ;;
  esac
done
if [[ $do_build -eq 1 ]]; then
  export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$root}
  cmake --build "$build" -j "${ARMPC_BUILD_JOBS:-2}" --target armpc-service armpc_soak_driver
fi
service_exe=$build/service/armpc-service
driver_exe=$build/tests/soak/armpc_soak_driver
config=$root/tests/soak/soak-loop.yaml
export CYCLONEDDS_URI=file://$root/deploy/cyclonedds/loopback.xml
export ARMPC_DDS_DOMAIN=$domain

service_pid=
cleanup() {
  if [[ -n $service_pid ]] && kill -0 "$service_pid" 2>/dev/null; then
    kill -TERM "$service_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$service_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$service_pid" 2>/dev/null || true
  fi
}
trap cleanup EXIT INT TERM

"$service_exe" --config "$config" --status-period-ms 500 --log-level warn >"$build/soak-service.log" 2>&1 &
service_pid=$!
echo "soak: armpc-service pid $service_pid, domain $domain, $samples samples"
set +e
"$driver_exe" --config "$config" --loop soak --service-pid "$service_pid" --samples "$samples" \
  --rss-csv "$build/soak-rss.csv" "${extra[@]}" 2>&1 | tee "$build/soak.log"
rc=${PIPESTATUS[0]}  # the driver's verdict, not tee's
set -e
kill -0 "$service_pid" 2>/dev/null || { echo "soak: armpc-service died (see $build/soak-service.log)"; rc=1; }
exit "$rc"
