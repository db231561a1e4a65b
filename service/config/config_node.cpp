#include "config/config_node.hpp"

#include <cerrno>
#include <cmath>
#include <fstream>
#include <limits>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "config/limits.hpp"

namespace armpc::config {

namespace {

std::string quoted(const std::string& s) { return "\"" + s + "\""; }

std::string join(const std::vector<std::string>& items) {
  std::string s;
  for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ", " : "") + items[i];
  return s;
}

bool is_quoted(const YAML::Node& n) { return n.Tag() == "!"; }

}  // namespace

ConfigNode ConfigNode::load_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw ConfigError(path, 0, "", "not a regular file (a device, a directory or a pipe is never a configuration)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, 0, "", "cannot open the file for reading");
  // Read in chunks up to the limit: a huge file (or /proc's size-0 ones) is refused without
  // being held in memory.
  std::string text;
  char chunk[1 << 16];
  while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
    if (text.size() > max_file_bytes)
      throw ConfigError(path, 0, "",
                        "the file is larger than " + std::to_string(max_file_bytes >> 20) +
                            " MiB (the limit of a configuration file)");
  }
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  return load_string(text, path, dir);
}

ConfigNode ConfigNode::load_string(const std::string& text, const std::string& name,
                                   const std::filesystem::path& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(name, e.mark.line >= 0 ? e.mark.line + 1 : 0, "", "YAML syntax error: " + e.msg);
  }
  if (!root.IsDefined() || root.IsNull()) throw ConfigError(name, 1, "", "the file is empty");
  return ConfigNode(root, name, base_dir, "", 1);
}

ConfigNode::ConfigNode(YAML::Node node, std::string file, std::filesystem::path base_dir, std::string path,
                       int fallback_line)
    : node_(std::move(node)),
      file_(std::move(file)),
      base_dir_(std::move(base_dir)),
      path_(std::move(path)),
      fallback_line_(fallback_line) {}

int ConfigNode::line() const {
  if (node_.IsDefined()) {
    const YAML::Mark m = node_.Mark();
    if (m.line >= 0) return m.line + 1;
  }
  return fallback_line_;
}

ConfigNode ConfigNode::child(YAML::Node node, std::string path) const {
  return ConfigNode(std::move(node), file_, base_dir_, std::move(path), line());
}

std::string ConfigNode::describe() const {
  if (!node_.IsDefined()) return "nothing (the key is missing)";
  if (node_.IsNull()) return "nothing (null)";
  if (node_.IsScalar()) return quoted(node_.Scalar());
  if (node_.IsSequence()) {
    if (node_.size() == 0) return "an empty list";
    return "a list of " + std::to_string(node_.size());
  }
  if (node_.IsMap()) return "a mapping";
  return "an unreadable value";
}

void ConfigNode::fail(const std::string& message) const { throw ConfigError(file_, line(), path_, message); }

void ConfigNode::expect_keys(std::initializer_list<const char*> allowed) const {
  expect_keys(std::vector<std::string>(allowed.begin(), allowed.end()));
}

void ConfigNode::expect_keys(const std::vector<std::string>& allowed) const {
  if (!is_map()) fail("expected a mapping with keys (" + join(allowed) + "), got " + describe());
  std::set<std::string> seen;
  for (const auto& entry : node_) {
    const YAML::Node key = entry.first;
    const int key_line = key.Mark().line >= 0 ? key.Mark().line + 1 : line();
    if (!key.IsScalar()) throw ConfigError(file_, key_line, path_, "keys must be plain names");
    const std::string name = key.Scalar();
    const std::string where = path_.empty() ? name : path_ + "." + name;
    bool known = false;
    for (const auto& a : allowed) known = known || a == name;
    if (!known) throw ConfigError(file_, key_line, where, "unknown key; allowed keys here: " + join(allowed));
    if (!seen.insert(name).second) throw ConfigError(file_, key_line, where, "the key is given twice");
  }
}

bool ConfigNode::has(const std::string& key) const { return is_map() && node_[key].IsDefined(); }

ConfigNode ConfigNode::operator[](const std::string& key) const {
  const std::string p = path_.empty() ? key : path_ + "." + key;
  if (!is_map()) return child(YAML::Node(YAML::NodeType::Undefined), p);
  const YAML::Node& self = node_;
  return child(self[key], p);
}

ConfigNode ConfigNode::required(const std::string& key) const {
  ConfigNode c = (*this)[key];
  if (!c.defined()) c.fail("missing required key");
  return c;
}

void ConfigNode::expect_sequence() const {
  if (!is_sequence()) fail("expected a list, got " + describe());
}

std::size_t ConfigNode::size() const { return node_.IsDefined() ? node_.size() : 0; }

ConfigNode ConfigNode::at(std::size_t index) const {
  const YAML::Node& self = node_;
  return child(self[index], path_ + "[" + std::to_string(index) + "]");
}

double ConfigNode::as_double(bool allow_infinite) const {
  static const std::regex number(R"([-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?)");
  static const std::regex infinity(R"([-+]?\.(inf|Inf|INF))");
  static const std::regex nan(R"(\.(nan|NaN|NAN))");
  const char* expected = allow_infinite ? "expected a number (or .inf / -.inf)" : "expected a finite number";
  if (!is_scalar() || is_quoted(node_)) fail(std::string(expected) + ", got " + describe());
  const std::string& s = node_.Scalar();
  if (std::regex_match(s, number)) {
    const double v = std::strtod(s.c_str(), nullptr);
    if (!std::isfinite(v)) fail(std::string(expected) + ", got " + quoted(s) + " (out of range)");
    return v;
  }
  if (std::regex_match(s, infinity)) {
    if (!allow_infinite) fail("expected a finite number, got " + quoted(s) + " (infinity is not allowed here)");
    return s[0] == '-' ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
  }
  if (std::regex_match(s, nan)) fail("NaN is not allowed in a configuration");
  fail(std::string(expected) + ", got " + describe());
}

double ConfigNode::as_double_in(double min, double max) const {
  const double v = as_double();
  if (v < min || v > max) {
    std::ostringstream m;
    m << "expected a number in [" << min << ", " << max << "], got " << describe();
    fail(m.str());
  }
  return v;
}

double ConfigNode::as_seconds() const {
  const double v = as_double();
  if (v < min_duration_s || v > max_duration_s) {
    std::ostringstream m;
    m << "expected a duration in seconds in [" << min_duration_s << ", " << max_duration_s << "], got " << describe();
    fail(m.str());
  }
  return v;
}

long ConfigNode::as_integer(long min, long max) const {
  static const std::regex integer(R"([-+]?[0-9]+)");
  auto expectation = [&] {
    if (min != LONG_MIN && max != LONG_MAX)
      return "expected an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
    if (min != LONG_MIN) return "expected an integer >= " + std::to_string(min);
    if (max != LONG_MAX) return "expected an integer <= " + std::to_string(max);
    return std::string("expected an integer");
  };
  if (!is_scalar() || is_quoted(node_) || !std::regex_match(node_.Scalar(), integer))
    fail(expectation() + ", got " + describe());
  errno = 0;
  const long v = std::strtol(node_.Scalar().c_str(), nullptr, 10);
  if (errno == ERANGE || v < min || v > max) fail(expectation() + ", got " + describe());
  return v;
}

int ConfigNode::as_int(int min, int max) const {
  // An int bound at the type's limit is no bound the user needs to read about.
  const long lo = min == INT_MIN ? LONG_MIN : min, hi = max == INT_MAX ? LONG_MAX : max;
  const long v = as_integer(lo, hi);
  if (v < INT_MIN || v > INT_MAX) fail("the integer " + describe() + " is too large");
  return static_cast<int>(v);
}

bool ConfigNode::as_bool() const {
  if (is_scalar() && !is_quoted(node_)) {
    const std::string& s = node_.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  fail("expected true or false, got " + describe());
}

std::string ConfigNode::as_string() const {
  if (!is_scalar()) fail("expected a text value, got " + describe());
  return node_.Scalar();
}

std::string ConfigNode::as_enum(std::initializer_list<const char*> choices) const {
  std::vector<std::string> all(choices.begin(), choices.end());
  if (is_scalar())
    for (const auto& c : all)
      if (node_.Scalar() == c) return c;
  fail_choices(all);
}

void ConfigNode::fail_choices(const std::vector<std::string>& choices) const {
  fail("expected one of (" + join(choices) + "), got " + describe());
}

Vector ConfigNode::as_vector(int size, bool broadcast, const std::string& what, bool allow_infinite) const {
  if (is_scalar()) {
    if (!broadcast && size != 1) fail("expected a list of " + what + ", got the single value " + describe());
    return Vector::Constant(size, as_double(allow_infinite));
  }
  if (!is_sequence())
    fail(std::string(broadcast ? "expected a number or a list of " : "expected a list of ") + what + ", got " +
         describe());
  if (static_cast<int>(size_t(node_.size())) != size)
    fail("expected " + what + ", got " + std::to_string(node_.size()));
  Vector v(size);
  for (int i = 0; i < size; ++i) v(i) = at(static_cast<std::size_t>(i)).as_double(allow_infinite);
  return v;
}

Matrix ConfigNode::as_matrix() const {
  if (is_scalar()) return Matrix::Constant(1, 1, as_double());
  if (!is_sequence() || node_.size() == 0)
    fail("expected a matrix (a number, a list of numbers, or a list of rows), got " + describe());
  const bool nested = at(0).is_sequence();
  if (!nested) {
    Matrix m(1, static_cast<Eigen::Index>(node_.size()));
    for (std::size_t j = 0; j < node_.size(); ++j) {
      const ConfigNode e = at(j);
      if (e.is_sequence()) e.fail("mixed numbers and rows in one matrix; write every row as a list");
      m(0, static_cast<Eigen::Index>(j)) = e.as_double();
    }
    return m;
  }
  const std::size_t rows = node_.size(), cols = at(0).size();
  if (cols == 0) at(0).fail("a matrix row must not be empty");
  Matrix m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  for (std::size_t i = 0; i < rows; ++i) {
    const ConfigNode row = at(i);
    if (!row.is_sequence()) row.fail("expected a row (a list of numbers), got " + row.describe());
    if (row.size() != cols)
      row.fail("row " + std::to_string(i + 1) + " has " + std::to_string(row.size()) + " entries but row 1 has " +
               std::to_string(cols));
    for (std::size_t j = 0; j < cols; ++j)
      m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = row.at(j).as_double();
  }
  return m;
}

Matrix ConfigNode::as_matrix(int rows, int cols, const std::string& what) const {
  Matrix m = as_matrix();
  if (m.rows() == 1 && m.cols() == rows * cols && (rows == 1 || cols == 1)) {
    Matrix r(rows, cols);
    for (int i = 0; i < rows * cols; ++i) r(rows == 1 ? 0 : i, rows == 1 ? i : 0) = m(0, i);
    return r;
  }
  if (m.rows() != rows || m.cols() != cols)
    fail("expected a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix (" + what + "), got " +
         std::to_string(m.rows()) + "x" + std::to_string(m.cols()));
  return m;
}

Polynomial ConfigNode::as_polynomial() const {
  if (is_scalar()) return {as_double()};
  if (!is_sequence() || node_.size() == 0)
    fail("expected polynomial coefficients (a number or a list of numbers), got " + describe());
  Polynomial p;
  for (std::size_t i = 0; i < node_.size(); ++i) p.push_back(at(i).as_double());
  return p;
}

std::vector<std::string> ConfigNode::as_string_list() const {
  if (!is_sequence()) fail("expected a list of names, got " + describe());
  std::vector<std::string> out;
  for (std::size_t i = 0; i < node_.size(); ++i) out.push_back(at(i).as_string());
  return out;
}

}  // namespace armpc::config
