// The tests' view of a CSV file (a plant trace, a monitor recording, a fault log), read by the
// project's one reader (config/csv_table.hpp): quoted cells, comments and text columns as the
// tools write them.
#pragma once

#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "config/csv_table.hpp"

namespace armpc::testing {

// The cells row by row, as numbers (Csv: a plant trace) or as text (TextCsv: a monitor
// recording, a fault log).
template <class Cell>
struct CsvRows {
  std::vector<std::string> header;
  std::vector<std::vector<Cell>> rows;
  std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    throw std::runtime_error("no column " + name);
  }
};
using Csv = CsvRows<double>;
using TextCsv = CsvRows<std::string>;

inline Csv read_csv(const std::string& path) {
  const config::CsvTable t = config::read_csv_table(path);
  Csv c;
  c.header = t.names;
  c.rows.assign(t.rows(), std::vector<double>(t.names.size()));
  for (std::size_t r = 0; r < t.rows(); ++r)
    for (std::size_t j = 0; j < t.names.size(); ++j) c.rows[r][j] = t.number(j, r);
  return c;
}

// A file another process may still be writing: its unfinished last line is not a row. A file
// that does not exist yet reads as no rows.
inline TextCsv read_text_csv(const std::string& path) {
  TextCsv c;
  if (!std::ifstream(path)) return c;
  config::CsvReadOptions o;
  o.complete_lines_only = true;
  config::CsvTable t;
  try {
    t = config::read_csv_table(path, o);
  } catch (const config::ConfigError&) {
    return c;  // not even a complete header yet
  }
  c.header = t.names;
  c.rows.assign(t.rows(), std::vector<std::string>(t.names.size()));
  for (std::size_t r = 0; r < t.rows(); ++r)
    for (std::size_t j = 0; j < t.names.size(); ++j) c.rows[r][j] = t.cells[j][r];
  return c;
}

// Some numeric columns by name; the others may be text (an `armpc simulate` trace has solver paths).
inline std::map<std::string, std::vector<double>> read_csv_columns(const std::string& path,
                                                                   const std::vector<std::string>& names) {
  const config::CsvTable t = config::read_csv_table(path);
  std::map<std::string, std::vector<double>> out;
  for (const auto& n : names) out[n] = t.numbers(n);
  return out;
}

}  // namespace armpc::testing
