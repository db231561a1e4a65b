// CSV output of closed-loop traces: one header row, one row per sample. The standard columns are
// k, r1..r_ny, y1..y_ny, u1..u_nu, du1..du_nu, alpha (and failsafe with three controllers);
// callers append their own named columns (solver path, status, iterations, ...).
#pragma once

#include <ostream>
#include <string>
#include <variant>
#include <vector>

#include "core/sim/closed_loop.hpp"

namespace armpc::config {

/// One named column, one cell per row: numbers or text (text is quoted when it needs to be).
struct CsvColumn {
  std::string name;
  std::variant<std::vector<double>, std::vector<long>, std::vector<std::string>> cells;
  std::size_t rows() const;
};

/// The standard columns of a trace, in the order above.
std::vector<CsvColumn> trace_columns(const sim::ClosedLoopTrace& trace, bool with_failsafe);

/// Write the columns (all the same length, distinct names) as CSV. Numbers in shortest exact
/// form. Throws std::invalid_argument when the columns do not line up.
void write_csv(std::ostream& out, const std::vector<CsvColumn>& columns);

/// The columns written to `path`. Throws std::runtime_error when it cannot be written.
void write_csv_file(const std::string& path, const std::vector<CsvColumn>& columns);

/// trace_columns + `extra`, written to `path`. Throws std::runtime_error when it cannot be written.
void write_trace_csv(const std::string& path, const sim::ClosedLoopTrace& trace, bool with_failsafe,
                     const std::vector<CsvColumn>& extra = {});

}  // namespace armpc::config
