#include "config/trace_csv.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <stdexcept>

#include "config/model_config.hpp"

namespace armpc::config {

std::size_t CsvColumn::rows() const {
  return std::visit([](const auto& v) { return v.size(); }, cells);
}

std::vector<CsvColumn> trace_columns(const sim::ClosedLoopTrace& tr, bool with_failsafe) {
  std::vector<CsvColumn> cols;
  cols.push_back({"k", tr.k});
  auto rows_of = [&](const Matrix& m, const char* prefix) {
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      std::vector<double> v(static_cast<std::size_t>(m.cols()));
      for (Eigen::Index j = 0; j < m.cols(); ++j) v[static_cast<std::size_t>(j)] = m(i, j);
      cols.push_back({prefix + std::to_string(i + 1), std::move(v)});
    }
  };
  rows_of(tr.r, "r");
  rows_of(tr.y, "y");
  rows_of(tr.u, "u");
  rows_of(tr.du, "du");
  rows_of(tr.d, "d");  // measured disturbances d1 .. (none without)
  cols.push_back({"alpha", tr.alpha});
  if (with_failsafe) cols.push_back({"failsafe", tr.failsafe});
  return cols;
}

namespace {
// Shortest exact decimal; non-finite values spelled the way CSV readers expect.
std::string csv_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return format_number(v);
}

std::string csv_text(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}
}  // namespace

void write_csv(std::ostream& out, const std::vector<CsvColumn>& columns) {
  if (columns.empty()) throw std::invalid_argument("write_csv: no columns");
  const std::size_t rows = columns[0].rows();
  std::set<std::string> names;
  for (const auto& c : columns) {
    if (c.rows() != rows)
      throw std::invalid_argument("write_csv: column " + c.name + " has " + std::to_string(c.rows()) + " rows, " +
                                  columns[0].name + " has " + std::to_string(rows));
    if (c.name.empty() || !names.insert(c.name).second)
      throw std::invalid_argument("write_csv: column names must be non-empty and distinct (\"" + c.name + "\")");
  }
  for (std::size_t j = 0; j < columns.size(); ++j) out << (j ? "," : "") << csv_text(columns[j].name);
  out << "\n";
  for (std::size_t i = 0; i < rows; ++i) {
    for (std::size_t j = 0; j < columns.size(); ++j) {
      if (j) out << ',';
      std::visit(
          [&](const auto& v) {
            using T = typename std::decay_t<decltype(v)>::value_type;
            if constexpr (std::is_same_v<T, double>) out << csv_number(v[i]);
            else if constexpr (std::is_same_v<T, long>) out << v[i];
            else out << csv_text(v[i]);
          },
          columns[j].cells);
    }
    out << "\n";
  }
}

void write_trace_csv(const std::string& path, const sim::ClosedLoopTrace& trace, bool with_failsafe,
                     const std::vector<CsvColumn>& extra) {
  auto columns = trace_columns(trace, with_failsafe);
  columns.insert(columns.end(), extra.begin(), extra.end());
  write_csv_file(path, columns);
}

void write_csv_file(const std::string& path, const std::vector<CsvColumn>& columns) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error("cannot open " + path + " for writing");
  write_csv(out, columns);
  out.close();
  if (!out) throw std::runtime_error("writing " + path + " failed");
}

}  // namespace armpc::config
