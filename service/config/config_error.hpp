// The one error type of service/config: where in which file a configuration is wrong, and why.
#pragma once

#include <stdexcept>
#include <string>

namespace armpc::config {

/// Thrown while loading a configuration. what() reads `file:line: key.path: message`; the line is
/// 1-based (0 when unknown, e.g. the file cannot be opened) and the key path is empty for errors
/// about the file as a whole.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key_path, std::string message);

  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& key_path() const { return key_path_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_;
  int line_;
  std::string key_path_;
  std::string message_;
};

}  // namespace armpc::config
