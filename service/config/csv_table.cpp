#include "config/csv_table.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "config/config_error.hpp"

namespace armpc::config {

namespace {
std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) {
    const auto b = field.find_first_not_of(" \t\r"), e = field.find_last_not_of(" \t\r");
    out.push_back(b == std::string::npos ? std::string() : field.substr(b, e - b + 1));
  }
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}
}  // namespace

CsvTable read_csv_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot open the data file");
  CsvTable t;
  t.file = path;
  std::string line;
  int lineno = 0, header_line = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[line.find_first_not_of(" \t")] == '#') continue;
    const auto fields = split_fields(line);
    if (t.names.empty()) {
      t.names = fields;
      header_line = lineno;
      for (std::size_t i = 0; i < fields.size(); ++i)
        if (fields[i].empty()) throw ConfigError(path, lineno, "header", "column " + std::to_string(i + 1) + " has no name");
      t.cells.assign(fields.size(), {});
      continue;
    }
    if (fields.size() != t.names.size())
      throw ConfigError(path, lineno, "", "expected " + std::to_string(t.names.size()) + " fields (as in the header on line " +
                                              std::to_string(header_line) + "), got " + std::to_string(fields.size()));
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const std::string& f = fields[i];
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(f.c_str(), &end);
      if (f.empty() || end != f.c_str() + f.size() || errno == ERANGE)
        throw ConfigError(path, lineno, t.names[i], "expected a number, got \"" + f + "\"");
      t.cells[i].push_back(v);
    }
    t.lines.push_back(lineno);
  }
  if (t.names.empty()) throw ConfigError(path, 0, "", "the data file has no header line");
  return t;
}

std::size_t CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  std::string all;
  for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
  throw ConfigError(file, 0, name, "no such column; the file has: " + all);
}

Matrix CsvTable::signals(const std::vector<std::string>& columns) const {
  Matrix m(static_cast<Eigen::Index>(columns.size()), static_cast<Eigen::Index>(rows()));
  for (std::size_t c = 0; c < columns.size(); ++c) {
    const std::size_t idx = column(columns[c]);
    for (std::size_t r = 0; r < rows(); ++r) {
      const double v = cells[idx][r];
      if (!std::isfinite(v))
        throw ConfigError(file, lines[r], columns[c], "sample " + std::to_string(r) + " is " +
                                                          (std::isnan(v) ? "NaN" : "infinite"));
      m(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(r)) = v;
    }
  }
  return m;
}

}  // namespace armpc::config
