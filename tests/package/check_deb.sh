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
#   5. armpc-dev and python3-armpc: headers, CMake and pkg-config files, the gateway source, the
#      module; `import armpc` from the extracted package alone; lintian errors only those
#      explained in docs/deploy.md (tests/package/lintian-explained.txt)
# Exit 0 all good, 1 a check failed or a tool is missing (deploy/setup.sh installs every one;
# tests/package/CMakeLists.txt already refuses to configure without them), with the reason.
set -euo pipefail
build=${1:-build}
build=$(cd "$build" && pwd)
python=${2:-}  # "python": the build has the Python module, so python3-armpc must be there too
for tool in cpack dpkg-deb systemd-analyze lintian; do
  command -v "$tool" >/dev/null || { echo "FAIL: $tool not found (deploy/setup.sh installs it)"; exit 1; }
done

work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-deb.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

echo "== cpack -G DEB"
(cd "$build" && cpack -G DEB -B "$work/out" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log" >&2; fail "cpack failed"; }
# Three packages (CPack components): armpc (the runtime), armpc-dev, python3-armpc.
deb=$(ls "$work"/out/armpc_*.deb)
dev_deb=$(ls "$work"/out/armpc-dev_*.deb)
py_deb=""
[ "$python" != python ] || py_deb=$(ls "$work"/out/python3-armpc_*.deb)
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
  for doc in $(sed -n 's|^Documentation=||p' "$root$unit" | grep -o 'file://[^ ]*' | sed 's|^file://||'); do
    has "$doc" "Documentation of $u"
  done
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
echo "== armpc-dev and python3-armpc"
listing() { dpkg -c "$1" | awk '$1 !~ /^d/ { p = $6; sub(/^\./, "", p); print p }' | sort; }
listing "$dev_deb" >"$work/dev-files"
in_pkg() { grep -qxF "$2" "$work/$1" || fail "$2 is not in $3"; }
for f in /usr/share/armpc/idl/armpc.idl /usr/share/armpc/cyclonedds/secure.xml /usr/share/armpc/security/make-pki.sh \
         /usr/share/doc/armpc/copyright /usr/share/doc/armpc/docs/integration.md; do
  in_pkg files "$f" "$(basename "$deb")"
done
for f in /usr/include/armpc/core/control/loop_controller.hpp /usr/include/armpc/dds/qos.hpp /usr/include/armpc/armpc.h \
         /usr/lib/libarmpc_core.a /usr/lib/cmake/armpc/armpcConfig.cmake /usr/lib/cmake/armpc/armpcConfigVersion.cmake \
         /usr/lib/cmake/armpc/armpcTargets.cmake /usr/lib/pkgconfig/armpc.pc /usr/share/doc/armpc-dev/gateway/gateway.c \
         /usr/share/doc/armpc-dev/copyright; do
  in_pkg dev-files "$f" "$(basename "$dev_deb")"
done
echo "  $(basename "$dev_deb"): $(wc -l <"$work/dev-files") files ($(grep -c '^/usr/include/armpc/' "$work/dev-files") headers); depends: $(dpkg-deb -f "$dev_deb" Depends)"
if [ -n "$py_deb" ]; then
  listing "$py_deb" >"$work/py-files"
  for f in /usr/lib/python3/dist-packages/armpc/__init__.py /usr/share/doc/python3-armpc/copyright \
           /usr/share/doc/python3-armpc/examples/identify_design_certify.py; do
    in_pkg py-files "$f" "$(basename "$py_deb")"
  done
  grep -q '^/usr/lib/python3/dist-packages/armpc/_armpc\..*\.so$' "$work/py-files" || fail "the compiled module is not in $(basename "$py_deb")"
  echo "  $(basename "$py_deb"): $(wc -l <"$work/py-files") files; depends: $(dpkg-deb -f "$py_deb" Depends)"
  # The module from the installed tree alone (the build tree is not on the path): import and use it.
  dpkg-deb -x "$py_deb" "$root"
  out=$(cd "$work" && env -u PYTHONPATH PYTHONPATH="$root/usr/lib/python3/dist-packages" PYTHONNOUSERSITE=1 /usr/bin/python3 -c "
import armpc, numpy as np
assert armpc.__file__.startswith('$root'), armpc.__file__
tm = armpc.TransferMatrix([[armpc.DiscreteTransferFunction([0.0, 0.5], [1.0, -0.8])]])
loop = armpc.LoopController(armpc.model_from_transfer_function(tm, mu=1, n=1), [armpc.ControllerTuning('c', 1, 1)])
loop.reset(np.zeros(1), np.zeros(1))
du = loop.step(np.zeros(1), np.zeros(1), np.ones(1))['du'][0]
# N2 = M = 1, no move weight, from rest: du = r / b = 2.
assert abs(du - 2.0) <= 1e-12, f'first move {du!r}, expected r / b = 2'
print(armpc.__file__, du)
  ") || fail "python3 -c 'import armpc' from the installed python3-armpc failed"
  echo "  import armpc from the package: ${out% *}; first move ${out##* } (= r / b)"
fi

echo "== lintian"
for d in "$deb" "$dev_deb" $py_deb; do
  lintian --no-tag-display-limit "$d" >"$work/lintian.log" 2>&1 || true
  errors=$(grep -E '^E: ' "$work/lintian.log" | grep -vFf "$(dirname "$0")/lintian-explained.txt" || true)
  [ -z "$errors" ] || fail "lintian errors on $(basename "$d") not explained in docs/deploy.md:
$errors"
  echo "  $(basename "$d"): $(grep -c '^E: ' "$work/lintian.log" || true) error(s) (each explained in docs/deploy.md), $(grep -c '^W: ' "$work/lintian.log" || true) warning(s)"
done
echo "package check passed: $(basename "$deb"), $(wc -l <"$work/files") files; $(basename "$dev_deb")${py_deb:+, $(basename "$py_deb")}"
