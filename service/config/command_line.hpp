// The command line every armpc program shares: `--version` (CMake's project version) and one
// exit code, 2, for every command-line error. CLI11's own codes (105 for a bad value, 106
// for an unknown option, 109 for an extra argument, ...) would make systemd's Restart= retry
// a typo in a unit file; 2 is what the programs return for a configuration error too, and the
// units' RestartPreventExitStatus=2 stops there.
#pragma once

#include <CLI/CLI.hpp>

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>

#include "core/enum_names.hpp"

namespace armpc::config {

inline constexpr int exit_command_line_error = 2;

// The armpc release, "MAJOR.MINOR.PATCH" (project(VERSION) in the top CMakeLists.txt).
const char* version();

// Adds --version to app: prints "PROGRAM VERSION" and exits 0.
void add_version_flag(CLI::App& app, const std::string& program);

// Parses the command line. Returns the exit code when the program must end now (0 after
// --help or --version, exit_command_line_error after any error, the message on stderr),
// nothing when it should go on.
std::optional<int> parse_command_line(CLI::App& app, int argc, const char* const* argv);

// An enum's name table (core/enum_names.hpp) as CLI11's choices for an option of that enum
// (CLI::CheckedTransformer): the command line spells every value as files and reports do.
template <class E, std::size_t N>
std::map<std::string, E> cli_choices(const std::array<EnumName<E>, N>& table) {
  std::map<std::string, E> choices;
  for (const EnumName<E>& entry : table) choices.emplace(entry.name, entry.value);
  return choices;
}

}  // namespace armpc::config
