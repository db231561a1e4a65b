#!/usr/bin/env bash
# Installs every Debian package armpc needs. Idempotent and quiet: safe to run on every build.
set -euo pipefail
pkgs=(
  build-essential cmake pkg-config git
  libeigen3-dev
  cyclonedds-dev cyclonedds-tools libddsc0debian
  coinor-libipopt-dev
  libnlopt-dev libnlopt-cxx-dev
  libdsdp-dev                   # the certificate's SDP solver (common Lyapunov function)
  libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox
  libsystemd-dev                # sd_notify: READY and watchdog pings of armpc-service
  libtcmalloc-minimal4          # armpc-service's allocator (docs/performance-notes.md)
  libgoogle-perftools-dev       # its system-allocator header: tcmalloc's memory in huge pages
  pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib   # the Python module
  lintian                       # checks the .deb packages (docs/deploy.md)
  libcpp-httplib-dev            # armpc-monitor serve (overview page, /metrics)
  iproute2 procps openssl
  chromium                      # the operator page's browser test (headless, tests/integration/clients)
  clang-14 libclang-rt-14-dev   # deploy/fuzz.sh (libFuzzer, ASan, UBSan)
  clang-format-14               # the source_format test (.clang-format)
  universal-ctags               # layers_function_length_checker: an independent parser to check the checker against
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
echo "setup: installing ${missing[*]}" >&2
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
