#!/usr/bin/env bash
# The README's main command: install dependencies, build, run the closed-loop demo.
# With the networked demo present (deploy/demo.sh: service + plants + supervisor + monitor over
# loopback DDS) it runs that; the offline closed loops of the thesis examples run in any case.
set -euo pipefail
cd "$(dirname "$0")/.."
./deploy/setup.sh
build=${ARMPC_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DARMPC_BUILD_TESTS=OFF >/dev/null
cmake --build "$build" -j2
out=${ARMPC_DEMO_OUT:-out/demo}
mkdir -p "$out"
echo "== offline closed loop: thesis SISO example (8.78), mu = 10, n = 3, N2 = 10, M = 1"
"$build/clients/armpc/armpc" simulate deploy/examples/thesis-siso.yaml --csv "$out/thesis-siso.csv"
echo
echo "== offline closed loop: 2x2 plant, two controllers blended by alpha"
"$build/clients/armpc/armpc" simulate deploy/examples/mimo-2x2.yaml --csv "$out/mimo-2x2.csv"
if [ -x deploy/demo.sh ]; then
  echo
  echo "== networked demo over loopback DDS"
  ARMPC_BUILD_DIR="$build" ARMPC_DEMO_OUT="$out" ./deploy/demo.sh
fi
echo
echo "traces written to $out/"
