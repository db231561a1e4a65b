#include "config/csv_table.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>

#include "config/config_error.hpp"

namespace armpc::config {

namespace {
std::string trimmed(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

bool skipped(const std::string& line) {
  const auto first = line.find_first_not_of(" \t\r");
  return first == std::string::npos || line[first] == '#';
}
}  // namespace

std::vector<std::string> split_csv_line(const std::string& text, const std::string& file, int line) {
  std::vector<std::string> out;
  std::string field;
  bool quoted = false, in_quotes = false;
  for (std::size_t i = 0; i <= text.size(); ++i) {
    const char c = i < text.size() ? text[i] : ',';
    if (in_quotes) {
      if (i == text.size()) throw ConfigError(file, line, "", "a quoted field is not closed (no matching '\"')");
      if (c != '"') {
        field += c;
      } else if (i + 1 < text.size() && text[i + 1] == '"') {
        field += '"';  // "" inside quotes is one quote (RFC 4180)
        ++i;
      } else {
        in_quotes = false;
      }
    } else if (c == '"' && trimmed(field).empty()) {
      in_quotes = quoted = true;
      field.clear();
    } else if (c == ',') {
      out.push_back(quoted ? field : trimmed(field));
      field.clear();
      quoted = false;
    } else if (!(quoted && (c == ' ' || c == '\t' || c == '\r'))) {
      field += c;
    }
  }
  return out;
}

CsvTable parse_csv_table(std::istream& in, const std::string& name, const CsvReadOptions& options) {
  CsvTable t;
  t.file = name;
  std::string line;
  int lineno = 0, header_line = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (options.complete_lines_only && in.eof()) break;  // no '\n' after it: still being written
    if (skipped(line)) continue;
    auto fields = split_csv_line(line, name, lineno);
    if (t.names.empty()) {
      for (std::size_t i = 0; i < fields.size(); ++i)
        if (fields[i].empty())
          throw ConfigError(name, lineno, "header", "column " + std::to_string(i + 1) + " has no name");
      t.names = std::move(fields);
      header_line = lineno;
      t.cells.assign(t.names.size(), {});
      continue;
    }
    if (fields.size() > t.names.size())
      throw ConfigError(name, lineno, "",
                        "expected at most " + std::to_string(t.names.size()) + " fields (as in the header on line " +
                            std::to_string(header_line) + "), got " + std::to_string(fields.size()));
    fields.resize(t.names.size());
    for (std::size_t i = 0; i < fields.size(); ++i) t.cells[i].push_back(std::move(fields[i]));
    t.lines.push_back(lineno);
  }
  if (t.names.empty()) throw ConfigError(name, 0, "", "the data file has no header line");
  return t;
}

CsvTable read_csv_table(const std::string& path, const CsvReadOptions& options) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot open the data file");
  return parse_csv_table(in, path, options);
}

bool CsvTable::has(const std::string& name) const {
  for (const auto& n : names)
    if (n == name) return true;
  return false;
}

std::size_t CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  std::string all;
  for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
  throw ConfigError(file, 0, name, "no such column; the file has: " + all);
}

double CsvTable::number(std::size_t col, std::size_t row) const {
  const std::string& f = cells.at(col).at(row);
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(f.c_str(), &end);
  if (f.empty() || end != f.c_str() + f.size() || errno == ERANGE)
    throw ConfigError(
        file, lines.at(row), names[col] + " (column " + std::to_string(col + 1) + ")",
        f.empty() ? std::string("expected a number, the cell is empty") : "expected a number, got \"" + f + "\"");
  return v;
}

std::vector<double> CsvTable::numbers(const std::string& name) const {
  const std::size_t idx = column(name);
  std::vector<double> out(rows());
  for (std::size_t r = 0; r < rows(); ++r) out[r] = number(idx, r);
  return out;
}

Matrix CsvTable::signals(const std::vector<std::string>& columns) const {
  Matrix m(static_cast<Eigen::Index>(columns.size()), static_cast<Eigen::Index>(rows()));
  for (std::size_t c = 0; c < columns.size(); ++c) {
    const std::size_t idx = column(columns[c]);
    for (std::size_t r = 0; r < rows(); ++r) {
      const double v = number(idx, r);
      if (!std::isfinite(v))
        throw ConfigError(file, lines[r], columns[c],
                          "sample " + std::to_string(r) + " is " + (std::isnan(v) ? "NaN" : "infinite"));
      m(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(r)) = v;
    }
  }
  return m;
}

}  // namespace armpc::config
