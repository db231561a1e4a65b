// armpc: the offline tool. Each subcommand lives in its own NAME.cpp (see subcommand.hpp).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <vector>

#include "config/command_line.hpp"
#include "config/config_error.hpp"
#include "subcommand.hpp"

// The subcommands, in the order `armpc --help` lists them. Adding one is one line here: X(name).
#define ARMPC_SUBCOMMANDS(X) \
  X(excite)                  \
  X(identify)                \
  X(simulate)                \
  X(analyze)                 \
  X(tune)

namespace armpc::tool {
#define ARMPC_DECLARE_SUBCOMMAND(name) Subcommand add_##name##_command(CLI::App& app);
ARMPC_SUBCOMMANDS(ARMPC_DECLARE_SUBCOMMAND)
#undef ARMPC_DECLARE_SUBCOMMAND
}  // namespace armpc::tool

int main(int argc, char** argv) {
  using namespace armpc::tool;
  auto log = spdlog::stderr_color_st("armpc");
  log->set_pattern("armpc: %^%l%$: %v");
  spdlog::set_default_logger(log);

  CLI::App app{
      "armpc: offline tool for ARMarkov MPC (excite, identify, design, simulate, analyze, tune).\n"
      "Exit codes: 0 ok, 1 runtime failure, 2 configuration or command-line error.",
      "armpc"};
  app.require_subcommand(1);
  std::vector<Subcommand> subcommands;
#define ARMPC_ADD_SUBCOMMAND(name) subcommands.push_back(add_##name##_command(app));
  ARMPC_SUBCOMMANDS(ARMPC_ADD_SUBCOMMAND)
#undef ARMPC_ADD_SUBCOMMAND

  armpc::config::add_version_flag(app, "armpc");
  if (const auto rc = armpc::config::parse_command_line(app, argc, argv)) return *rc;
  for (const auto& s : subcommands) {
    if (!s.command->parsed()) continue;
    try {
      return s.run();
    } catch (const armpc::config::ConfigError& e) {
      spdlog::error("{}", e.what());
      return exit_configuration_error;
    } catch (const std::exception& e) {
      spdlog::error("{} failed: {}", s.command->get_name(), e.what());
      return exit_runtime_failure;
    }
  }
  return exit_configuration_error;  // unreachable with require_subcommand(1)
}
