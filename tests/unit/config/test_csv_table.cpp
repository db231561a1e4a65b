// The one CSV reader: what `armpc simulate`, `armpc-plant` and spreadsheets write reads back;
// text columns are ignored unless selected; a bad selected cell names its line and column.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "config/config_error.hpp"
#include "config/csv_table.hpp"
#include "config/trace_csv.hpp"
#include "support/error_message.hpp"

using namespace armpc;
using namespace armpc::config;

namespace {
CsvTable parse(const std::string& text, const CsvReadOptions& o = {}) {
  std::istringstream in(text);
  return parse_csv_table(in, "data.csv", o);
}
std::string error_of(const std::function<void()>& f) { return armpc::test::message_of<ConfigError>(f, "no error"); }
}  // namespace

TEST(CsvTable, TextColumnsAreIgnoredUnlessSelected) {
  const CsvTable t = parse("k,y1,u1,path_c\n0,1.5,2,unconstrained\n1,-0.25,3,active-set\n");
  const Matrix y = t.signals({"y1", "u1"});
  ASSERT_EQ(y.rows(), 2);
  ASSERT_EQ(y.cols(), 2);
  EXPECT_EQ(y(0, 0), 1.5);
  EXPECT_EQ(y(0, 1), -0.25);
  EXPECT_EQ(y(1, 1), 3.0);
  EXPECT_EQ(t.cells[t.column("path_c")][1], "active-set");
  EXPECT_EQ(error_of([&] { t.signals({"path_c"}); }),
            "data.csv:2: path_c (column 4): expected a number, got \"unconstrained\"");
}

TEST(CsvTable, QuotedNamesCommentsAndBlankLines) {
  const CsvTable t = parse(
      "# logged by the historian\n\n\"flow, kg/s\",\"say \"\"hi\"\"\", plain \n"
      "# a comment between rows\n 1 , \"2\" ,x\n\n3,4,y\n");
  ASSERT_EQ(t.names.size(), 3u);
  EXPECT_EQ(t.names[0], "flow, kg/s");
  EXPECT_EQ(t.names[1], "say \"hi\"");
  EXPECT_EQ(t.names[2], "plain");
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.lines[0], 5);
  EXPECT_EQ(t.lines[1], 7);
  const Matrix m = t.signals({"flow, kg/s", "say \"hi\""});
  EXPECT_EQ(m(0, 0), 1.0);
  EXPECT_EQ(m(1, 0), 2.0);
  EXPECT_EQ(m(0, 1), 3.0);
  EXPECT_EQ(m(1, 1), 4.0);
}

TEST(CsvTable, BadCellsNameLineAndColumn) {
  const CsvTable t = parse("a,b\n1,2\n3\n5,nan\n");
  EXPECT_EQ(t.rows(), 3u);
  EXPECT_EQ(error_of([&] { t.signals({"b"}); }), "data.csv:3: b (column 2): expected a number, the cell is empty");
  EXPECT_EQ(t.numbers("a"), (std::vector<double>{1, 3, 5}));
  const CsvTable n = parse("a,b\n1,2\n5,nan\n");
  EXPECT_EQ(error_of([&] { n.signals({"b"}); }), "data.csv:3: b: sample 1 is NaN");
  EXPECT_TRUE(std::isnan(n.numbers("b")[1]));
  EXPECT_EQ(error_of([&] { parse("a,b\n1,2,3\n"); }),
            "data.csv:2: expected at most 2 fields (as in the header on line 1), got 3");
  EXPECT_EQ(error_of([&] { parse("a,\"b\n"); }), "data.csv:1: a quoted field is not closed (no matching '\"')");
  EXPECT_EQ(error_of([&] { parse("a,,c\n"); }), "data.csv:1: header: column 2 has no name");
  EXPECT_EQ(error_of([&] { parse("# only a comment\n"); }), "data.csv: the data file has no header line");
  EXPECT_EQ(error_of([&] { n.column("c"); }), "data.csv: c: no such column; the file has: a, b");
}

TEST(CsvTable, ALineStillBeingWrittenIsNotARow) {
  EXPECT_EQ(parse("a,b\n1,2\n3,").rows(), 2u);
  CsvReadOptions o;
  o.complete_lines_only = true;
  const CsvTable t = parse("a,b\n1,2\n3,", o);
  ASSERT_EQ(t.rows(), 1u);
  EXPECT_EQ(t.numbers("b"), (std::vector<double>{2}));
}

// What write_csv writes (text quoted when it must be, numbers in shortest exact form) reads
// back cell for cell.
TEST(CsvTable, ReadsWhatWriteCsvWrites) {
  const std::vector<CsvColumn> cols{{"k", std::vector<long>{0, 1, 2}},
                                    {"y 1, \"raw\"", std::vector<double>{0.1, 1e-300, -2.5}},
                                    {"state", std::vector<std::string>{"running", "a, \"b\"", ""}}};
  std::ostringstream out;
  write_csv(out, cols);
  const CsvTable t = parse(out.str());
  ASSERT_EQ(t.names.size(), 3u);
  EXPECT_EQ(t.names[1], "y 1, \"raw\"");
  EXPECT_EQ(t.numbers("y 1, \"raw\""), (std::vector<double>{0.1, 1e-300, -2.5}));
  EXPECT_EQ(t.cells[2][1], "a, \"b\"");
  EXPECT_EQ(t.cells[2][2], "");
  EXPECT_EQ(t.numbers("k"), (std::vector<double>{0, 1, 2}));
}
