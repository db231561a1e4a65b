// The machine's load while a benchmark ran, printed beside its figures (docs/benchmarks.md: a
// figure is read with the load it was measured under).
#pragma once

#include <fstream>
#include <string>

namespace armpc::test {

// The 1, 5 and 15 minute load averages of /proc/loadavg, as "a b c".
inline std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

}  // namespace armpc::test
