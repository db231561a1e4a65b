// The one error type of service/config: where in which file a configuration is wrong, and why.
#pragma once

#include <stdexcept>
#include <string>

namespace armpc::config {

/// Where a part of a configuration was written: the file, the 1-based line (0 when unknown) and
/// the key path of the node (e.g. `loops[3].controllers`). Carried in parsed structs so that a
/// check made after parsing (a design, a certificate) names the same place a parser would.
struct SourceLocation {
  std::string file;
  int line = 0;
  std::string key_path;
  /// `file:line` (or `file` when the line is unknown), as messages print it.
  std::string to_string() const;
};

/// Thrown while loading a configuration. what() reads `file:line: key.path: message`; the line is
/// 1-based (0 when unknown, e.g. the file cannot be opened) and the key path is empty for errors
/// about the file as a whole.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key_path, std::string message);
  /// At `where` (its key path), or at the key `key` of the node at `where`'s file and line.
  ConfigError(const SourceLocation& where, std::string message);
  ConfigError(const SourceLocation& where, std::string key, std::string message);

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
