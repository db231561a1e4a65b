// How a subcommand of `armpc` plugs into the CLI11 app (see main.cpp): NAME.cpp defines
//   armpc::tool::Subcommand armpc::tool::add_NAME_command(CLI::App& app);
// which adds `app.add_subcommand("NAME", ...)` with its options and returns the action to run
// once the command line is parsed. The action returns the exit code; main maps exceptions:
// config::ConfigError (and command-line errors) -> 2, any other std::exception -> 1.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace armpc::tool {

/// Exit codes of every armpc subcommand.
enum ExitCode : int { exit_ok = 0, exit_runtime_failure = 1, exit_configuration_error = 2 };

struct Subcommand {
  CLI::App* command = nullptr;
  std::function<int()> run;
};

}  // namespace armpc::tool
