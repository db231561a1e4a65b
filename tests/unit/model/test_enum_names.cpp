// The core enums' name tables: to_string and parsing read one table, so every value reads
// back as itself, no two values share a spelling, and anything else is refused.
#include "core/analysis/parameter_search.hpp"
#include "core/control/certificate_level.hpp"
#include "core/control/tuning.hpp"
#include "core/enum_names.hpp"
#include "core/ident/data.hpp"
#include "core/ident/excitation.hpp"
#include "core/qp/move_audit.hpp"
#include "core/qp/move_problem.hpp"
#include "core/sim/plant.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace {

using namespace armpc;

// Every value of table parses back from its name; names unique; other text refused.
template <class E, std::size_t N>
void expect_names_parse_back(const std::array<EnumName<E>, N>& table) {
  std::set<std::string> seen;
  for (const EnumName<E>& entry : table) {
    const std::string name = entry.name;
    EXPECT_TRUE(seen.insert(name).second) << "two values spelled " << name;
    const std::optional<E> back = parse_name(table, name);
    ASSERT_TRUE(back.has_value()) << name;
    EXPECT_EQ(*back, entry.value) << name;
  }
  EXPECT_EQ(names_of(table).size(), N);
  EXPECT_FALSE(parse_name(table, "").has_value());
  EXPECT_FALSE(parse_name(table, std::string(table[0].name) + " ").has_value());
}

// The same, and every value's to_string is its table name.
template <class E, std::size_t N>
void expect_one_spelling_each(const std::array<EnumName<E>, N>& table) {
  expect_names_parse_back(table);
  for (const EnumName<E>& entry : table) EXPECT_STREQ(to_string(entry.value), entry.name);
}

TEST(EnumNames, EveryCoreEnumHasOneSpellingPerValue) {
  expect_one_spelling_each(qp::kStageNames);
  expect_one_spelling_each(qp::kSolveStatusNames);
  expect_one_spelling_each(qp::kSolverModeNames);
  expect_one_spelling_each(sim::kDisturbanceShapeNames);
  expect_one_spelling_each(kDisturbanceBeyondHorizonNames);
  expect_one_spelling_each(kCertificateLevelNames);
  expect_one_spelling_each(analysis::kSearchAlgorithmNames);
  // Parsed from the command line only (armpc identify --detrend, armpc excite --signal).
  expect_names_parse_back(ident::kDetrendNames);
  expect_names_parse_back(ident::kExcitationShapeNames);
}

TEST(EnumNames, TablesCoverEveryEnumerator) {
  // The enums are dense from 0: the last enumerator's number + 1 is the count.
  EXPECT_EQ(qp::kStageNames.size(), static_cast<std::size_t>(qp::Stage::clip) + 1);
  EXPECT_EQ(qp::kSolveStatusNames.size(), static_cast<std::size_t>(qp::SolveStatus::not_run) + 1);
  EXPECT_EQ(qp::kSolverModeNames.size(), static_cast<std::size_t>(qp::SolverMode::audit) + 1);
  EXPECT_EQ(sim::kDisturbanceShapeNames.size(), static_cast<std::size_t>(sim::DisturbanceShape::pulse) + 1);
  EXPECT_EQ(kDisturbanceBeyondHorizonNames.size(), static_cast<std::size_t>(DisturbanceBeyondHorizon::fade) + 1);
  EXPECT_EQ(kCertificateLevelNames.size(), static_cast<std::size_t>(CertificateLevel::switching) + 1);
  EXPECT_EQ(analysis::kSearchAlgorithmNames.size(), static_cast<std::size_t>(analysis::SearchAlgorithm::cobyla) + 1);
  EXPECT_EQ(ident::kDetrendNames.size(), static_cast<std::size_t>(ident::DetrendKind::kLinear) + 1);
  EXPECT_EQ(ident::kExcitationShapeNames.size(), static_cast<std::size_t>(ident::ExcitationShape::steps) + 1);
}

TEST(EnumNames, AValueOutsideTheTableIsNamedUnknownAndParseSolverModeChangesNothingOnBadText) {
  EXPECT_STREQ(qp::to_string(static_cast<qp::Stage>(17)), "unknown_stage");
  EXPECT_STREQ(qp::to_string(static_cast<qp::SolveStatus>(200)), "unknown_status");
  qp::SolverMode m = qp::SolverMode::ipopt;
  EXPECT_FALSE(qp::parse_solver_mode("Chain", m));
  EXPECT_EQ(m, qp::SolverMode::ipopt);
  EXPECT_TRUE(qp::parse_solver_mode("audit", m));
  EXPECT_EQ(m, qp::SolverMode::audit);
}

}  // namespace
