// Numeric CSV data (logged plant data, replay files): a header of column names, then one row per
// sample. Errors name the file, line and column (ConfigError), never a bare parse failure.
#pragma once

#include <string>
#include <vector>

#include "core/common.hpp"

namespace armpc::config {

struct CsvTable {
  std::string file;
  std::vector<std::string> names;         ///< header
  std::vector<std::vector<double>> cells;  ///< per column, one value per data row
  std::vector<int> lines;                  ///< file line of each data row (1-based)
  std::size_t rows() const { return cells.empty() ? 0 : cells[0].size(); }
  /// Index of a named column; ConfigError listing the columns when absent.
  std::size_t column(const std::string& name) const;
  /// The named columns as a signals x samples matrix (NaN/Inf rejected, naming column and line).
  Matrix signals(const std::vector<std::string>& columns) const;
};

/// Reads a comma-separated file with a header line; blank lines and lines starting with '#'
/// are skipped. Every data line must have as many fields as the header and every field must
/// be a number (NaN and Inf are read, and rejected by signals()).
CsvTable read_csv_table(const std::string& path);

}  // namespace armpc::config
