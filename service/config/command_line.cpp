#include "config/command_line.hpp"

namespace armpc::config {

const char* version() { return ARMPC_VERSION; }

void add_version_flag(CLI::App& app, const std::string& program) {
  app.set_version_flag("--version", program + " " + version(), "print the armpc version and exit");
}

std::optional<int> parse_command_line(CLI::App& app, int argc, const char* const* argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // app.exit prints help, the version or the error; only its 0 (help, version) is kept.
    return app.exit(e) == 0 ? 0 : exit_command_line_error;
  }
  return std::nullopt;
}

}  // namespace armpc::config
