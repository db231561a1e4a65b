// The project's one CSV reader (logged plant data, trace files, replay and excitation files,
// fault logs): a header of column names, then one row per sample. Tolerant of what other tools
// write: quoted names and cells ("a, b", "" for a quote), blank lines and '#' comment lines,
// text columns (solver paths, states) kept as text and only parsed when selected. Errors name
// the file, line and column (ConfigError), never a bare parse failure.
#pragma once

#include <istream>
#include <string>
#include <vector>

#include "core/common.hpp"

namespace armpc::config {

struct CsvReadOptions {
  /// Drop a last line without its '\n': a file another process is still writing shows a row
  /// being written, not a row.
  bool complete_lines_only = false;
};

struct CsvTable {
  std::string file;
  std::vector<std::string> names;               ///< header
  std::vector<std::vector<std::string>> cells;  ///< per column, the text of every data row
  std::vector<int> lines;                       ///< file line of each data row (1-based)
  std::size_t rows() const { return lines.size(); }
  bool has(const std::string& name) const;
  /// Index of a named column; ConfigError listing the columns when absent.
  std::size_t column(const std::string& name) const;
  /// The cell as a number (NaN and Inf read); ConfigError "file:line: name (column c): expected a
  /// number, got ..." otherwise.
  double number(std::size_t column, std::size_t row) const;
  /// A whole named column as numbers (non-finite values kept).
  std::vector<double> numbers(const std::string& name) const;
  /// The named columns as a signals x samples matrix (NaN/Inf rejected, naming column and line).
  Matrix signals(const std::vector<std::string>& columns) const;
};

/// Reads a comma-separated file with a header line. A data line with more fields than the
/// header is an error; a shorter one reads its missing cells as empty (an error only when a
/// selected cell is parsed).
CsvTable read_csv_table(const std::string& path, const CsvReadOptions& options = {});
/// The same from a stream; `name` stands for the file in messages.
CsvTable parse_csv_table(std::istream& in, const std::string& name, const CsvReadOptions& options = {});

/// The fields of one CSV line (quotes removed, blanks around unquoted fields trimmed); throws
/// ConfigError naming `file` and `line` on an unterminated quote.
std::vector<std::string> split_csv_line(const std::string& text, const std::string& file = "", int line = 0);

}  // namespace armpc::config
