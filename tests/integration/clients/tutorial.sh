#!/bin/bash
# Runs docs/tutorial.md's command block exactly as written, from the repository root, with T
# a temporary directory and build/ the build tree under test; then checks the closed loop
# reached the setpoint and that a replay of the test's data runs. ctest gives CYCLONEDDS_URI, ARMPC_DDS_DOMAIN and ARMPC_DDS_TAG. The
# service the block starts is ended by its PID (svc) whatever happens.
set -euo pipefail
src=$1 bin=$2
work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-tutorial.XXXXXX")
svc=
cleanup() {
  if [ -n "$svc" ] && kill -0 "$svc" 2>/dev/null; then kill "$svc"; wait "$svc" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
block=$(sed -n '/<!-- tutorial:begin -->/,/<!-- tutorial:end -->/p' "$src/docs/tutorial.md" | sed '1,2d;$d' | sed '$d')
[ -n "$block" ] || { echo "no tutorial block in docs/tutorial.md" >&2; exit 1; }
# The block names build/...: run it in a directory where build is the tree under test.
mkdir "$work/root"
ln -s "$bin" "$work/root/build"
ln -s "$src/deploy" "$work/root/deploy"
cd "$work/root"
export T="$work/t"
eval "$block"
svc=
# The closed loop: the output settled at the setpoint 1 over the last 30 samples.
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "y1") c = i; next }
         { y[NR] = $c } END { n = 0; s = 0; for (i = NR - 29; i <= NR; i++) { s += y[i]; n++ }
                             m = s / n; printf "closed loop: mean y1 over the last 30 samples %.4f\n", m;
                             exit (m > 0.95 && m < 1.05) ? 0 : 1 }' "$T/closed-loop.csv"
test -s "$T/plots/fit.png" && test -s "$T/plots/steps.png"
grep -q '^realization:' "$T/model.yaml"
# The plant's replay reads the open-loop trace (text-free, y1 and u1 columns) through the one
# CSV reader: 30 replayed samples, each answered by the service.
build/service/armpc-service --config "$T/loops.yaml" & svc=$!
build/clients/plant/armpc-plant --loop tutorial --replay "$T/data.csv" --sample-time 1 --samples 30 --csv "$T/replay.csv"
kill "$svc"; wait "$svc"; svc=
test "$(grep -c . "$T/replay.csv")" -eq 31
echo "tutorial: every step ran"
