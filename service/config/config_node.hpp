// A YAML node together with where it came from (file, key path, line), and typed readers whose
// errors name all three. Every parser in service/config reads YAML through this class, so every
// message has the same shape: `file:line: key.path: what was expected, what was found`.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <climits>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "core/common.hpp"
#include "core/enum_names.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::config {

class ConfigNode {
 public:
  /// Parse a whole file (ConfigError when it cannot be read or is not valid YAML).
  static ConfigNode load_file(const std::string& path);
  /// Parse text; `name` stands in for the file name in messages, `base_dir` resolves relative
  /// file references (model_file) found inside it.
  static ConfigNode load_string(const std::string& text, const std::string& name,
                                const std::filesystem::path& base_dir = std::filesystem::current_path());

  ConfigNode(YAML::Node node, std::string file, std::filesystem::path base_dir, std::string path, int fallback_line);

  const YAML::Node& yaml() const { return node_; }
  const std::string& file() const { return file_; }
  /// Key path from the document root, e.g. `loops[0].controllers[1].control_horizon`.
  const std::string& path() const { return path_; }
  /// 1-based line of the node (of the enclosing mapping when the key is missing); 0 when unknown.
  int line() const;
  /// File, line and key path together, for a check made after parsing (LoopConfig::source).
  SourceLocation location() const { return {file_, line(), path_}; }
  /// Directory of the file the node was read from: relative file names inside resolve against it.
  const std::filesystem::path& base_dir() const { return base_dir_; }

  bool defined() const { return node_.IsDefined(); }
  bool is_null() const { return node_.IsDefined() && node_.IsNull(); }
  bool is_scalar() const { return node_.IsDefined() && node_.IsScalar(); }
  bool is_sequence() const { return node_.IsDefined() && node_.IsSequence(); }
  bool is_map() const { return node_.IsDefined() && node_.IsMap(); }
  /// A short description of the value for "got ..." in messages: `"x"`, `a list of 3`, `a mapping`.
  std::string describe() const;

  [[noreturn]] void fail(const std::string& message) const;
  /// "expected one of (a, b, ...), got ..." at this node.
  [[noreturn]] void fail_choices(const std::vector<std::string>& choices) const;

  // Mappings.
  /// Require a mapping whose keys are all in `allowed` (and none repeated); the error names the
  /// offending key and lists the allowed ones.
  void expect_keys(std::initializer_list<const char*> allowed) const;
  void expect_keys(const std::vector<std::string>& allowed) const;
  bool has(const std::string& key) const;
  /// The value under `key`; not defined() when absent (its line is then the mapping's).
  ConfigNode operator[](const std::string& key) const;
  /// The value under `key`; ConfigError "missing required key" when absent.
  ConfigNode required(const std::string& key) const;

  // Sequences.
  void expect_sequence() const;
  std::size_t size() const;
  ConfigNode at(std::size_t index) const;

  // Scalars.
  /// A number (YAML 1.2 float or integer syntax). `.inf`/`-.inf` only when allow_infinite;
  /// NaN never.
  double as_double(bool allow_infinite = false) const;
  double as_double_in(double min, double max) const;
  /// A duration in seconds within [min_duration_s, max_duration_s] (config/limits.hpp).
  double as_seconds() const;
  /// A whole number in [min, max] (decimal only: `010` is not octal here, `1.0` is not an integer).
  long as_integer(long min = LONG_MIN, long max = LONG_MAX) const;
  int as_int(int min = INT_MIN, int max = INT_MAX) const;
  bool as_bool() const;
  std::string as_string() const;
  /// One of `choices` (the error lists them).
  std::string as_enum(std::initializer_list<const char*> choices) const;
  /// The value of `table` (core/enum_names.hpp) this scalar spells; the error lists the table's
  /// names, in its order.
  template <class E, std::size_t N>
  E as_enum(const std::array<EnumName<E>, N>& table) const {
    if (is_scalar())
      if (const std::optional<E> value = parse_name(table, node_.Scalar())) return *value;
    fail_choices(names_of(table));
  }

  // Arrays.
  /// `size` numbers: a list of exactly `size`, or (broadcast) one number for all. `what` names
  /// the count in messages, e.g. "nu = 2 entries (one per input)".
  Vector as_vector(int size, bool broadcast, const std::string& what, bool allow_infinite = false) const;
  /// A matrix of any shape: a number is 1x1, a list is one row, a list of lists is rows.
  Matrix as_matrix() const;
  /// A rows x cols matrix: as as_matrix(), and a flat list is accepted for a row or a column.
  /// `what` names the expected shape in messages, e.g. "ny x nu".
  Matrix as_matrix(int rows, int cols, const std::string& what) const;
  /// Polynomial coefficients p0, p1, ... (a number is a constant polynomial).
  Polynomial as_polynomial() const;
  /// A list of strings.
  std::vector<std::string> as_string_list() const;

 private:
  ConfigNode child(YAML::Node node, std::string path) const;
  YAML::Node node_;
  std::string file_;
  std::filesystem::path base_dir_;
  std::string path_;
  int fallback_line_;
};

}  // namespace armpc::config
