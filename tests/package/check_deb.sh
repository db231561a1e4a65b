#!/usr/bin/env bash
# The Debian package against what its systemd units expect:
#   1. cpack -G DEB in the build directory (BUILD, first argument; default build)
#   2. dpkg -c: every path a unit names (ExecStart/ExecStartPre binaries, EnvironmentFile) and
#      every file the shipped armpc.env names (CYCLONEDDS_URI, loop/plant/schedule configs,
#      the simulation files the plant config refers to) is in the package
#   3. systemd-analyze verify of each unit on the extracted package (any warning fails)
#   4. dry run of the service unit: its ExecStartPre and ExecStart command lines, with the
#      variables of armpc.env expanded as systemd does, run with the packaged binary and
#      --check-config on every packaged loops file (exit 0, loops designed and certified)
# Exit 0 all good, 1 a check failed, 77 skipped (a tool missing), with the reason.
set -euo pipefail
build=${1:-build}
build=$(cd "$build" && pwd)
for tool in cpack dpkg-deb systemd-analyze; do
  command -v "$tool" >/dev/null || { echo "SKIP: $tool not found"; exit 77; }
done

work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-deb.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

echo "== cpack -G DEB"
(cd "$build" && cpack -G DEB -B "$work/out" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log" >&2; fail "cpack failed"; }
# Three packages (CPack components): armpc (the runtime), armpc-dev, python3-armpc.
deb=$(ls "$work"/out/armpc_*.deb)
echo "package: $(basename "$deb")"
dpkg-deb -f "$deb" Package Version Architecture Depends | sed 's/^/  /'
dpkg -c "$deb" >"$work/listing"
# Paths as installed (dpkg -c prints ./usr/bin/x): one absolute path per line, files only.
awk '$1 !~ /^d/ { p = $6; sub(/^\./, "", p); print p }' "$work/listing" | sort >"$work/files"
echo "files: $(wc -l <"$work/files")"
has() { grep -qxF "$1" "$work/files" || fail "$2: $1 is not in the package"; }

root="$work/root"
dpkg-deb -x "$deb" "$root"
units=(armpc-service armpc-plant armpc-supervisor)
env_file=/etc/armpc/armpc.env
has "$env_file" "conffile"
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles >"$work/conffiles"
grep -qxF "$env_file" "$work/conffiles" || fail "$env_file is not marked as a conffile"

# The variables of armpc.env, and the units' command lines expanded as systemd does.
source "$(dirname "$0")/../support/systemd_exec.sh"
unit_env_load "$root$env_file"
declare -n envv=UNIT_ENV
for name in CYCLONEDDS_URI ARMPC_SERVICE_CONFIG ARMPC_PLANT_CONFIG ARMPC_SUPERVISOR_SCHEDULE; do
  [ -n "${envv[$name]:-}" ] || fail "$env_file does not set $name"
done
has "${envv[CYCLONEDDS_URI]#file://}" "CYCLONEDDS_URI of $env_file"
for name in ARMPC_SERVICE_CONFIG ARMPC_PLANT_CONFIG ARMPC_SUPERVISOR_SCHEDULE; do
  has "${envv[$name]}" "$name of $env_file"
done
# The plant config's simulation files are relative to it.
plant_dir=$(dirname "${envv[ARMPC_PLANT_CONFIG]}")
for sim in $(sed -n 's/.*simulation: *\([^,} ]*\).*/\1/p' "$root${envv[ARMPC_PLANT_CONFIG]}"); do
  case "$sim" in /*) has "$sim" "simulation of the plant config" ;; *) has "$plant_dir/$sim" "simulation of the plant config" ;; esac
done
# Scale-out: every packaged service-*.yaml is a candidate for ARMPC_SERVICE_CONFIG.
mapfile -t service_configs < <(grep -E '^/etc/armpc/service-.*\.yaml$' "$work/files")
[ ${#service_configs[@]} -ge 2 ] || fail "expected two service configurations (scale-out), found ${#service_configs[@]}"

echo "== units"
sandbox=/usr/lib/systemd/system/armpc-.service.d/10-sandbox.conf
has "$sandbox" "the sandbox drop-in of the armpc units"
for key in DynamicUser=yes ProtectSystem=strict NoNewPrivileges=yes; do
  grep -qx "$key" "$root$sandbox" || fail "$sandbox does not set $key"
done
for u in "${units[@]}"; do
  unit=/usr/lib/systemd/system/$u.service
  has "$unit" "unit"
  for ef in $(sed -n 's/^EnvironmentFile=-\{0,1\}//p' "$root$unit"); do has "$ef" "EnvironmentFile of $u"; done
  for doc in $(sed -n 's|^Documentation=file://||p' "$root$unit"); do has "$doc" "Documentation of $u"; done
  while IFS= read -r cmd; do
    exe=${cmd%% *}
    has "$exe" "executable of $u"
    [ -x "$root$exe" ] || fail "$exe is not executable in the package"
    echo "  $u: $(unit_expand "$cmd")"
  done < <(sed -n 's/^ExecStart\(Pre\)\{0,1\}=//p' "$root$unit")
done
# verify needs the systemd units the armpc units refer to (targets) inside the root.
mkdir -p "$root/usr/lib/systemd/system"
for d in /usr/lib/systemd/system /lib/systemd/system; do
  [ -d "$d" ] && cp -an "$d/." "$root/usr/lib/systemd/system/" 2>/dev/null || true
done
for u in "${units[@]}"; do
  out=$(systemd-analyze verify --man=no --root="$root" "/usr/lib/systemd/system/$u.service" 2>&1) ||
    fail "systemd-analyze verify $u: $out"
  [ -z "$out" ] || fail "systemd-analyze verify $u warns: $out"
  echo "  systemd-analyze verify $u.service: ok"
done

echo "== dry run of armpc-service's command lines (packaged binary, --check-config)"
unit="$root/usr/lib/systemd/system/armpc-service.service"
pre=$(unit_exec "$unit" Pre)
start=$(unit_exec "$unit")
[[ "$pre" == *--check-config* ]] || fail "ExecStartPre of armpc-service does not check the configuration: $pre"
run_packaged() {  # the command line with /usr/bin and /etc/armpc taken from the extracted package
  local -a argv
  read -r -a argv <<<"$1"
  local i
  for i in "${!argv[@]}"; do
    case "${argv[$i]}" in /usr/* | /etc/*) argv[$i]="$root${argv[$i]}" ;; esac
  done
  "${argv[@]}"
}
for cfg in "${service_configs[@]}"; do
  for cmd in "$pre" "$start --check-config"; do
    line=${cmd//${envv[ARMPC_SERVICE_CONFIG]}/$cfg}
    rc=0
    out=$(run_packaged "$line" 2>&1) || rc=$?
    [ "$rc" -eq 0 ] || fail "$line exited $rc: $out"
    echo "  $line"
    echo "$out" | grep -E "configuration valid|certification" | sed 's/^.*\(loop \|armpc-service: \)/    \1/'
  done
done
echo "package check passed: $(basename "$deb"), $(wc -l <"$work/files") files"
