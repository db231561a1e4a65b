// libFuzzer target: the YAML loaders of service/config on arbitrary text. The first byte picks
// the document (0 loops file, 1 model file, 2 simulation file); the rest is the YAML. The
// contract checked: any input either loads or throws config::ConfigError (which names file,
// line and key); every other exception, a crash, a hang or a runaway allocation is a finding.
//
// Relative model_file references resolve against a directory holding one valid model file
// (model.yaml), so the fuzzer can reach the model-file path of a loop too.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "config/model_config.hpp"
#include "config/simulation_config.hpp"

namespace {

std::filesystem::path g_base;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  char pattern[] = "/tmp/armpc-fuzz-config-XXXXXX";
  if (!mkdtemp(pattern)) std::abort();
  g_base = pattern;
  // A small SISO model file: a loop may say model_file: model.yaml.
  std::ofstream(g_base / "model.yaml") << "format: armpc-model-1\nsample_time: 1\nny: 1\nnu: 1\nmu: 2\nn: 1\n"
                                          "markov: [[[0]], [[0.5]]]\nar: [[[-0.8]]]\ninput: [[[0.1]]]\n";
  std::atexit([] {
    std::error_code ec;
    std::filesystem::remove_all(g_base, ec);
  });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    const auto root = armpc::config::ConfigNode::load_string(text, "fuzz.yaml", g_base);
    switch (data[0] % 3) {
      case 0: (void)armpc::config::parse_loops_file(root); break;
      case 1: (void)armpc::config::parse_model_file(root); break;
      default: (void)armpc::config::parse_simulation(root); break;
    }
  } catch (const armpc::config::ConfigError&) {
    // The documented outcome of bad input.
  }
  return 0;
}
