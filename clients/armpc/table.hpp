// Aligned plain-text tables for the offline tool's reports.
#pragma once

#include <initializer_list>
#include <ostream>
#include <string>
#include <vector>

namespace armpc::tool {

class TextTable {
 public:
  enum class Align { left, right };
  /// One column: heading and alignment of its cells (headings follow their cells).
  TextTable& column(std::string heading, Align align = Align::right);
  /// Several right-aligned columns, in order.
  TextTable& columns(std::initializer_list<const char*> headings);
  /// One row; must have one cell per column.
  TextTable& row(std::vector<std::string> cells);
  bool empty() const { return rows_.empty(); }
  /// Heading line, a rule of dashes, the rows; each line starts with `indent`.
  void print(std::ostream& out, const std::string& indent = "  ") const;

 private:
  std::vector<std::string> headings_;
  std::vector<Align> align_;
  std::vector<std::vector<std::string>> rows_;
};

/// Numbers for people: at most `digits` significant digits, trailing zeros dropped (%g).
std::string format_value(double v, int digits = 4);

}  // namespace armpc::tool
