#!/usr/bin/env bash
# The installed C++ library from an out-of-tree project:
#   1. cmake --install of the runtime and dev components into a scratch prefix
#   2. the consumer project (tests/package/consumer) configured with find_package(armpc) against
#      that prefix, built and run; and built once more from armpc.pc (pkg-config) alone
#   3. its first move against the closed form: plant y(k) = a y(k-1) + b u(k-1), N2 = n, M = 1,
#      move weight lambda, from rest to setpoint r: du = r sum S_i / (sum S_i^2 + lambda), S_i =
#      b (1 - a^i) / (1 - a); the rate-limited move is the limit itself
# Exit 0 all good, 1 a check failed.
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
src=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/armpc-consumer.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
prefix=$work/prefix
for c in runtime dev; do
  cmake --install "$build" --prefix "$prefix" --component "$c" >"$work/install-$c.log" || { cat "$work/install-$c.log"; fail "install $c"; }
done
echo "installed: $(find "$prefix" -type f | wc -l) files; headers $(find "$prefix/include/armpc" -name '*.hpp' | wc -l)"

# The installed headers' own includes ("core/...", "armpc.h") resolve with the installed include
# paths only (one translation unit that includes every header).
(cd "$prefix/include" && find armpc -name '*.hpp' | sort | sed 's/.*/#include <&>/') >"$work/all.cpp"
g++ -std=c++17 -fsyntax-only -I"$prefix/include" -I"$prefix/include/armpc" -I/usr/include/eigen3 "$work/all.cpp" 2>"$work/all.log" ||
  { cat "$work/all.log"; fail "the installed headers do not compile from the prefix"; }
echo "all $(wc -l <"$work/all.cpp") installed headers compile from the prefix"

cmake -S "$src/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$work/configure.log" 2>&1 ||
  { cat "$work/configure.log"; fail "configure of the consumer"; }
cmake --build "$work/consumer" >"$work/build.log" 2>&1 || { cat "$work/build.log"; fail "build of the consumer"; }

a=0.8 b=0.5 n=5 lambda=0.3 r=2 du_max=0.25
model=$prefix/share/armpc/examples/thesis-model.yaml
out=$("$work/consumer/armpc_consumer" $a $b $n $lambda $r $du_max "$model")
echo "$out" | sed 's/^/  /'
expected=$(awk -v a=$a -v b=$b -v n=$n -v l=$lambda -v r=$r 'BEGIN {
  s1 = 0; s2 = 0; for (i = 1; i <= n; i++) { s = b * (1 - a^i) / (1 - a); s1 += s; s2 += s * s }
  printf "%.17g", r * s1 / (s2 + l) }')
close() { awk -v x="$1" -v y="$2" 'BEGIN { d = x - y; if (d < 0) d = -d; exit !(d <= 1e-12 * (1 + (y < 0 ? -y : y))) }'; }
got=$(echo "$out" | sed -n 's/^move //p')
close "$got" "$expected" || fail "move $got, closed form $expected"
got=$(echo "$out" | sed -n 's/^limited move //p')
close "$got" "$du_max" || fail "limited move $got, the limit is $du_max (unconstrained $expected)"
mu=$(sed -n 's/^mu: //p' "$model") n_model=$(sed -n 's/^n: //p' "$model")
echo "$out" | grep -qx "model file mu $mu n $n_model" || fail "model file read as: $(echo "$out" | grep 'model file')"
echo "$out" | grep -qx "idl $prefix/share/armpc/idl/armpc.idl" || fail "armpc_IDL_FILE: $(echo "$out" | grep '^idl')"
echo "closed form $expected: agrees"

# pkg-config alone (the core only): same first move.
cat >"$work/pc.cpp" <<'CPP'
#include <armpc/core/control/controller.hpp>
#include <armpc/core/model/transfer_function.hpp>
#include <cstdio>
#include <cstdlib>
int main(int, char** argv) {
  const double a = std::atof(argv[1]), b = std::atof(argv[2]);
  armpc::TransferMatrix plant{1, 1, {armpc::DiscreteTransferFunction{{0.0, b}, {1.0, -a}, 0}}};
  armpc::ControllerTuning t;
  t.prediction_horizon = std::atoi(argv[3]);
  t.move_weight = armpc::Vector::Constant(1, std::atof(argv[4]));
  const armpc::ControllerDesign d(armpc::armarkov_from_transfer_matrix(plant, 1, 1), t);
  // From rest the free response is 0, so dU* = K_e R (8.65).
  const armpc::Vector e = armpc::Vector::Constant(t.prediction_horizon, std::atof(argv[5]));
  armpc::Vector du(1);
  d.unconstrained_moves(e, armpc::Vector::Zero(1), du);
  std::printf("%.17g\n", du(0));
}
CPP
export PKG_CONFIG_PATH=$prefix/lib/pkgconfig
g++ -std=c++17 "$work/pc.cpp" -o "$work/pc" $(pkg-config --cflags --libs armpc) 2>"$work/pc.log" || { cat "$work/pc.log"; fail "build with pkg-config armpc"; }
got=$("$work/pc" $a $b $n $lambda $r)
close "$got" "$expected" || fail "pkg-config build: move $got, closed form $expected"
echo "pkg-config armpc $(pkg-config --modversion armpc): move $got"
echo "consumer check passed"
