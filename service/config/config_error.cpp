#include "config/config_error.hpp"

namespace armpc::config {

namespace {
std::string format_error(const std::string& file, int line, const std::string& key, const std::string& msg) {
  std::string s = file.empty() ? std::string("<config>") : file;
  if (line > 0) s += ":" + std::to_string(line);
  s += ": ";
  if (!key.empty()) s += key + ": ";
  return s + msg;
}
}  // namespace

std::string SourceLocation::to_string() const { return line > 0 ? file + ":" + std::to_string(line) : file; }

ConfigError::ConfigError(std::string file, int line, std::string key_path, std::string message)
    : std::runtime_error(format_error(file, line, key_path, message)),
      file_(std::move(file)),
      line_(line),
      key_path_(std::move(key_path)),
      message_(std::move(message)) {}

ConfigError::ConfigError(const SourceLocation& where, std::string message)
    : ConfigError(where.file, where.line, where.key_path, std::move(message)) {}

ConfigError::ConfigError(const SourceLocation& where, std::string key, std::string message)
    : ConfigError(where.file, where.line, std::move(key), std::move(message)) {}

}  // namespace armpc::config
