#include "table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace armpc::tool {

TextTable& TextTable::column(std::string heading, Align align) {
  headings_.push_back(std::move(heading));
  align_.push_back(align);
  return *this;
}

TextTable& TextTable::columns(std::initializer_list<const char*> headings) {
  for (const char* h : headings) column(h);
  return *this;
}

TextTable& TextTable::row(std::vector<std::string> cells) {
  if (cells.size() != headings_.size()) throw std::logic_error("TextTable: row has the wrong number of cells");
  rows_.push_back(std::move(cells));
  return *this;
}

void TextTable::print(std::ostream& out, const std::string& indent) const {
  std::vector<std::size_t> width(headings_.size());
  for (std::size_t j = 0; j < headings_.size(); ++j) {
    width[j] = headings_[j].size();
    for (const auto& r : rows_) width[j] = std::max(width[j], r[j].size());
  }
  auto line = [&](const std::vector<std::string>& cells) {
    std::string s = indent;
    for (std::size_t j = 0; j < cells.size(); ++j) {
      const std::string pad(width[j] - cells[j].size(), ' ');
      s += (j ? "  " : "") + (align_[j] == Align::left ? cells[j] + pad : pad + cells[j]);
    }
    while (!s.empty() && s.back() == ' ') s.pop_back();
    out << s << "\n";
  };
  line(headings_);
  std::vector<std::string> rule;
  for (std::size_t w : width) rule.emplace_back(w, '-');
  line(rule);
  for (const auto& r : rows_) line(r);
}

std::string format_value(double v, int digits) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v == 0.0 ? 0.0 : v);  // no "-0"
  return buf;
}

}  // namespace armpc::tool
