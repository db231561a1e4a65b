// service/config: every error names the file, the line and the key; model files round-trip
// exactly; the shipped examples load and run through `armpc simulate`.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "config/limits.hpp"
#include "config/loop_config.hpp"
#include "config/model_config.hpp"
#include "config/simulation_config.hpp"
#include "config/trace_csv.hpp"
#include "integration/runtime/runtime_test_support.hpp"
#include "support/csv.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;
using namespace armpc::config;

namespace {

// The environment wins (ctest's ENVIRONMENT); else the paths compiled in by tests/CMakeLists.txt.
std::string env_dir(const char* name, const char* compiled) {
  const char* s = std::getenv(name);
  if (s) return s;
  if (compiled && *compiled) return compiled;
  ADD_FAILURE() << name << " is neither set nor compiled in";
  return "/nonexistent";
}
#ifndef ARMPC_SOURCE_DIR
#define ARMPC_SOURCE_DIR ""
#endif
#ifndef ARMPC_BINARY_DIR
#define ARMPC_BINARY_DIR ""
#endif
std::string source_dir() { return env_dir("ARMPC_SOURCE_DIR", ARMPC_SOURCE_DIR); }

std::filesystem::path scratch_dir() {
  auto p = std::filesystem::temp_directory_path() / ("armpc_test_config_" + std::to_string(::getpid()) + "_" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::create_directories(p);
  return p;
}

// The ConfigError f throws (the test fails when it throws nothing or something else).
ConfigError error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected a ConfigError, got: " << e.what();
    return ConfigError("", 0, "", "");
  }
  ADD_FAILURE() << "expected a ConfigError, nothing was thrown";
  return ConfigError("", 0, "", "");
}

ConfigError loops_error(const std::string& text) {
  return error_of([&] { parse_loops(ConfigNode::load_string(text, "loops.yaml")["loops"]); });
}
ConfigError simulation_error(const std::string& text) {
  return error_of([&] { parse_simulation(ConfigNode::load_string(text, "sim.yaml")); });
}

// A valid loops file; line numbers matter to the tests below.
const std::string kLoops = R"(loops:
  - loop_id: a
    sample_time: 1.0
    model:
      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}
      mu: 10
      n: 3
    controllers:
      - id: slow
        prediction_horizon: 10
        control_horizon: 1
      - id: fast
        prediction_horizon: 10
        control_horizon: 2
)";

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// A valid 2x2 simulation in the markov form (H_0 = 0, H_1 = G, n = 0).
const std::string kSim = R"(sample_time: 1
samples: 50
plant:
  transfer_function:
    - [{num: [0, 1], den: [1, -0.5]}, {num: [0, 0.2], den: [1, -0.5]}]
    - [{num: [0, 0.1], den: [1, -0.6]}, {num: [0, 1], den: [1, -0.6]}]
model:
  transfer_function: same_as_plant
  mu: 5
  n: auto
controllers:
  - {id: c0, prediction_horizon: 10, control_horizon: 2, move_weight: [0.1, 0.1], output_weight: 1}
setpoint:
  - {k: 5, r: [1, 0]}
  - {k: 25, r: [1, 1]}
)";

}  // namespace

TEST(ConfigLoops, ValidLoopParses) {
  const auto loops = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  ASSERT_EQ(loops.size(), 1u);
  const LoopConfig& l = loops[0];
  EXPECT_EQ(l.loop_id, "a");
  EXPECT_EQ(l.design.model.mu(), 10);
  EXPECT_EQ(l.design.model.n(), 3);
  ASSERT_EQ(l.design.controllers.size(), 2u);
  EXPECT_EQ(l.design.controllers[1].id, "fast");
  EXPECT_EQ(l.design.controllers[1].control_horizon, 2);
  EXPECT_EQ(l.design.limits.u_max.size(), 1);
  EXPECT_TRUE(std::isinf(l.design.limits.u_max(0)));
  EXPECT_DOUBLE_EQ(l.timeouts.max_sample_age, 2.0);              // default 2 Ts
  EXPECT_EQ(l.certification.require, CertificateLevel::frozen);  // the default: some certificate
  EXPECT_EQ(l.input_names, std::vector<std::string>{"u1"});
  EXPECT_EQ(l.source.to_string(), "loops.yaml:2");
}

// certification.require takes a level; true and false are aliases of frozen and none.
TEST(ConfigLoops, CertificationRequireTakesALevelOrTheBooleanAliases) {
  const std::pair<const char*, CertificateLevel> cases[] = {{"switching", CertificateLevel::switching},
                                                            {"frozen", CertificateLevel::frozen},
                                                            {"none", CertificateLevel::none},
                                                            {"true", CertificateLevel::frozen},
                                                            {"false", CertificateLevel::none}};
  for (const auto& [text, level] : cases) {
    const auto loops = parse_loops(
        ConfigNode::load_string(kLoops + "    certification: {require: " + text + "}\n", "loops.yaml")["loops"]);
    EXPECT_EQ(loops[0].certification.require, level) << text;
  }
  const auto e = loops_error(kLoops + "    certification:\n      require: always\n");
  EXPECT_EQ(e.key_path(), "loops[0].certification.require");
  EXPECT_EQ(e.line(), 16);
  EXPECT_NE(e.message().find("switching, frozen, none, true, false"), std::string::npos) << e.what();
}

TEST(ConfigLoops, SolverBudgetDefaultsToHalfTheIntervalAndIsChecked) {
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_EQ(def[0].design.solver.time_budget_ns, 500000000);  // 0.5 Ts, Ts = 1 s
  EXPECT_TRUE(def[0].design.solver.measure_time);             // each Move carries every controller's solve time
  const std::string given = replace(kLoops, "    controllers:\n",
                                    "    solver: {time_budget: 0.02, ipopt_max_iterations: 50}\n    controllers:\n");
  const auto set = parse_loops(ConfigNode::load_string(given, "loops.yaml")["loops"]);
  EXPECT_EQ(set[0].design.solver.time_budget_ns, 20000000);
  EXPECT_EQ(set[0].design.solver.ipopt_max_iterations, 50);
  const auto e =
      loops_error(replace(kLoops, "    controllers:\n", "    solver: {time_budget: 2.5}\n    controllers:\n"));
  EXPECT_EQ(e.key_path(), "loops[0].solver.time_budget");
  EXPECT_EQ(e.line(), 8);
  EXPECT_NE(e.message().find("(0, sample_time = 1] seconds, got 2.5"), std::string::npos) << e.what();
  const auto k = loops_error(replace(kLoops, "    controllers:\n", "    solver: {budget: 0.1}\n    controllers:\n"));
  EXPECT_EQ(k.key_path(), "loops[0].solver.budget");
}

// solver.mode: chain by default (every stage), ipopt (Ipopt then NLopt then clip), audit with
// its share and tolerance; anything else names the key and the line.
TEST(ConfigLoops, SolverModeSelectsTheStagesAndTheAudit) {
  using armpc::qp::SolverMode;
  using armpc::qp::Stage;
  using armpc::qp::stage_bit;
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_EQ(def[0].solver_mode, SolverMode::chain);
  EXPECT_EQ(def[0].design.solver.stages, armpc::qp::kAllStages);
  auto with = [&](const std::string& solver) {
    return replace(kLoops, "    controllers:\n", "    solver: " + solver + "\n    controllers:\n");
  };
  const auto ip = parse_loops(ConfigNode::load_string(with("{mode: ipopt}"), "loops.yaml")["loops"]);
  EXPECT_EQ(ip[0].solver_mode, SolverMode::ipopt);
  EXPECT_EQ(ip[0].design.solver.stages, stage_bit(Stage::ipopt) | stage_bit(Stage::nlopt) | stage_bit(Stage::clip));
  const auto au = parse_loops(
      ConfigNode::load_string(with("{mode: audit, audit_share: 0.25, audit_tolerance: 1e-7}"), "loops.yaml")["loops"]);
  EXPECT_EQ(au[0].solver_mode, SolverMode::audit);
  EXPECT_EQ(au[0].design.solver.stages, armpc::qp::kAllStages);  // the chain answers
  EXPECT_DOUBLE_EQ(au[0].audit.share, 0.25);
  EXPECT_DOUBLE_EQ(au[0].audit.tolerance, 1e-7);
  const auto bad = loops_error(with("{mode: fastest}"));
  EXPECT_EQ(bad.key_path(), "loops[0].solver.mode");
  EXPECT_EQ(bad.line(), 8);
  EXPECT_NE(bad.message().find("chain, ipopt or audit, got 'fastest'"), std::string::npos) << bad.what();
  const auto share = loops_error(with("{mode: audit, audit_share: 0}"));
  EXPECT_EQ(share.key_path(), "loops[0].solver.audit_share");
  const auto lonely = loops_error(with("{audit_share: 0.5}"));
  EXPECT_EQ(lonely.key_path(), "loops[0].solver");
  EXPECT_NE(lonely.message().find("need mode: audit"), std::string::npos) << lonely.what();
}

// The plausibility range of a measurement: unbounded by default, broadcast or per entry,
// infinite ends allowed, min <= max checked at the offending entry's line.
TEST(ConfigLoops, MeasurementRangeDefaultsToUnboundedAndIsChecked) {
  const double inf = std::numeric_limits<double>::infinity();
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  const MeasurementRange& d = def[0].measurement_range;
  ASSERT_EQ(d.y_min.size(), 1);
  ASSERT_EQ(d.u_applied_max.size(), 1);
  EXPECT_EQ(d.y_min(0), -inf);
  EXPECT_EQ(d.y_max(0), inf);
  EXPECT_EQ(d.u_applied_min(0), -inf);
  EXPECT_EQ(d.u_applied_max(0), inf);

  const auto set =
      parse_loops(ConfigNode::load_string(kLoops + "    limits: {u_min: -2.5}\n    measurement_range: {y_min: -5, "
                                                   "y_max: [120], u_applied_max: .inf, u_applied_min: -2.5}\n",
                                          "loops.yaml")["loops"]);
  const MeasurementRange& r = set[0].measurement_range;
  EXPECT_EQ(r.y_min(0), -5.0);
  EXPECT_EQ(r.y_max(0), 120.0);
  EXPECT_EQ(r.u_applied_min(0), -2.5);
  EXPECT_EQ(r.u_applied_max(0), inf);

  const auto crossed = loops_error(kLoops + "    measurement_range:\n      y_min: 10\n      y_max: 9\n");
  EXPECT_EQ(crossed.key_path(), "loops[0].measurement_range.y_max");
  EXPECT_EQ(crossed.line(), 17);
  EXPECT_NE(crossed.message().find("y_min = 10 exceeds y_max = 9"), std::string::npos) << crossed.what();
  const auto size = loops_error(kLoops + "    measurement_range: {u_applied_min: [-1, -2]}\n");
  EXPECT_EQ(size.key_path(), "loops[0].measurement_range.u_applied_min");
  EXPECT_NE(size.message().find("nu = 1 entries"), std::string::npos) << size.what();
  const auto nan = loops_error(kLoops + "    measurement_range: {y_max: .nan}\n");
  EXPECT_EQ(nan.key_path(), "loops[0].measurement_range.y_max");
  const auto key = loops_error(kLoops + "    measurement_range: {y_maximum: 3}\n");
  EXPECT_EQ(key.key_path(), "loops[0].measurement_range.y_maximum");
}

TEST(ConfigLoops, SeqWindowAndPlantDefaultAndAreChecked) {
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_EQ(def[0].seq_window.measurement, 100u);
  EXPECT_EQ(def[0].seq_window.tuning, 600.0);
  EXPECT_EQ(def[0].seq_window.setpoint, 600.0);
  EXPECT_EQ(def[0].seq_window.resync, 3);
  EXPECT_TRUE(def[0].plant.empty());
  const auto set = parse_loops(ConfigNode::load_string(
      kLoops + "    plant: line1.plant-A\n    seq_window: {measurement: 5, tuning: 30, setpoint: 40, resync: 4}\n",
      "loops.yaml")["loops"]);
  EXPECT_EQ(set[0].plant, "line1.plant-A");
  EXPECT_EQ(set[0].seq_window.measurement, 5u);
  EXPECT_EQ(set[0].seq_window.tuning, 30.0);
  EXPECT_EQ(set[0].seq_window.setpoint, 40.0);
  EXPECT_EQ(set[0].seq_window.resync, 4);
  const auto zero = loops_error(kLoops + "    seq_window: {measurement: 0}\n");
  EXPECT_EQ(zero.key_path(), "loops[0].seq_window.measurement");
  EXPECT_EQ(zero.line(), 15);
  const auto resync = loops_error(kLoops + "    seq_window: {resync: 1}\n");
  EXPECT_EQ(resync.key_path(), "loops[0].seq_window.resync");
  const auto huge = loops_error(kLoops + "    seq_window: {tuning: 1e300}\n");
  EXPECT_EQ(huge.key_path(), "loops[0].seq_window.tuning");
  const auto key = loops_error(kLoops + "    seq_window: {measurements: 3}\n");
  EXPECT_EQ(key.key_path(), "loops[0].seq_window.measurements");
  const auto spaced = loops_error(kLoops + "    plant: \"a b\"\n");
  EXPECT_EQ(spaced.key_path(), "loops[0].plant");
  EXPECT_EQ(spaced.line(), 15);
  EXPECT_NE(spaced.message().find("letters, digits"), std::string::npos) << spaced.what();
  const auto long_name = loops_error(kLoops + "    plant: " + std::string(64, 'p') + "\n");
  EXPECT_EQ(long_name.key_path(), "loops[0].plant");
}

TEST(ConfigLoops, SetpointDefaultsToZeroAndMustBeMeasurable) {
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  ASSERT_EQ(def[0].setpoint.size(), 1);
  EXPECT_EQ(def[0].setpoint(0), 0.0);
  const auto one = parse_loops(ConfigNode::load_string(kLoops + "    setpoint: 1.5\n", "loops.yaml")["loops"]);
  EXPECT_EQ(one[0].setpoint(0), 1.5);
  const auto list = parse_loops(ConfigNode::load_string(kLoops + "    setpoint: [-0.25]\n", "loops.yaml")["loops"]);
  EXPECT_EQ(list[0].setpoint(0), -0.25);

  const auto size = loops_error(kLoops + "    setpoint: [1, 2]\n");
  EXPECT_EQ(size.key_path(), "loops[0].setpoint");
  EXPECT_NE(size.message().find("ny = 1 entries"), std::string::npos) << size.what();
  const auto nan = loops_error(kLoops + "    setpoint: .nan\n");
  EXPECT_EQ(nan.key_path(), "loops[0].setpoint");
  const auto inf = loops_error(kLoops + "    setpoint: .inf\n");
  EXPECT_NE(inf.message().find("infinity is not allowed"), std::string::npos) << inf.what();
  const auto outside =
      loops_error(kLoops + "    measurement_range: {y_min: 0, y_max: 10}\n    setpoint:\n      - -1\n");
  EXPECT_EQ(outside.key_path(), "loops[0].setpoint[0]");
  EXPECT_EQ(outside.line(), 17);
  EXPECT_NE(outside.message().find("setpoint -1 is outside measurement_range [0, 10]"), std::string::npos)
      << outside.what();
}

TEST(ConfigLoops, OutputLimitsAndPreviewReachTheDesignAndAreChecked) {
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_FALSE(def[0].design.reference_preview);
  EXPECT_FALSE(def[0].design.output_limits.any_finite());
  const auto set = parse_loops(ConfigNode::load_string(
      kLoops + "    reference_preview: true\n    limits: {du_max: 0.5, y_min: -1, y_max: 2.5, y_max_weight: 300}\n",
      "loops.yaml")["loops"]);
  const OutputLimits& ol = set[0].design.output_limits;
  EXPECT_TRUE(set[0].design.reference_preview);
  EXPECT_EQ(ol.y_min(0), -1.0);
  EXPECT_EQ(ol.y_max(0), 2.5);
  EXPECT_EQ(ol.y_min_weight(0), kDefaultOutputLimitWeight);
  EXPECT_EQ(ol.y_max_weight(0), 300.0);
  EXPECT_EQ(set[0].design.limits.du_max(0), 0.5);

  const auto order = loops_error(kLoops + "    limits: {y_min: 3, y_max: 2}\n");
  EXPECT_EQ(order.key_path(), "loops[0].limits.y_max");
  EXPECT_EQ(order.line(), 15);
  EXPECT_NE(order.message().find("y_min = 3 exceeds y_max = 2"), std::string::npos) << order.what();
  const auto equal = loops_error(kLoops + "    limits: {y_min: 2, y_max: 2}\n");
  EXPECT_NE(equal.message().find("needs width"), std::string::npos) << equal.what();
  const auto weight = loops_error(kLoops + "    limits:\n      y_max: 1\n      y_max_weight: 0\n");
  EXPECT_EQ(weight.key_path(), "loops[0].limits.y_max_weight");
  EXPECT_EQ(weight.line(), 17);
  EXPECT_NE(weight.message().find("must be > 0"), std::string::npos) << weight.what();
  const auto lonely = loops_error(kLoops + "    limits: {y_min_weight: 10}\n");
  EXPECT_EQ(lonely.key_path(), "loops[0].limits.y_min_weight");
  EXPECT_NE(lonely.message().find("which is not given"), std::string::npos) << lonely.what();
  const auto size = loops_error(kLoops + "    limits: {y_max: [1, 2]}\n");
  EXPECT_NE(size.message().find("ny = 1 entries"), std::string::npos) << size.what();
  const auto preview = loops_error(kLoops + "    reference_preview: maybe\n");
  EXPECT_EQ(preview.key_path(), "loops[0].reference_preview");
}

TEST(ConfigErrors, WrongTypeNamesKeyLineAndValue) {
  const auto e = loops_error(replace(kLoops, "control_horizon: 2", "control_horizon: x"));
  EXPECT_EQ(e.file(), "loops.yaml");
  EXPECT_EQ(e.line(), 14);
  EXPECT_EQ(e.key_path(), "loops[0].controllers[1].control_horizon");
  EXPECT_STREQ(e.what(),
               "loops.yaml:14: loops[0].controllers[1].control_horizon: expected an integer in [1, 50], got \"x\"");
}

TEST(ConfigErrors, NumbersAreStrict) {
  // 1.5 is not an integer, "3" quoted is text, 010 is not octal 8, .nan is never a value.
  EXPECT_EQ(loops_error(replace(kLoops, "control_horizon: 2", "control_horizon: 1.5")).key_path(),
            "loops[0].controllers[1].control_horizon");
  EXPECT_NE(std::string(loops_error(replace(kLoops, "mu: 10", "mu: \"10\"")).what()).find("got \"10\""),
            std::string::npos);
  const auto loops = parse_loops(ConfigNode::load_string(replace(kLoops, "mu: 10", "mu: 010"), "loops.yaml")["loops"]);
  EXPECT_EQ(loops[0].design.model.mu(), 10);
  const auto nan = loops_error(replace(kLoops, "sample_time: 1.0", "sample_time: .nan"));
  EXPECT_EQ(nan.line(), 3);
  EXPECT_NE(nan.message().find("NaN"), std::string::npos);
  const auto inf = loops_error(replace(kLoops, "sample_time: 1.0", "sample_time: .inf"));
  EXPECT_NE(inf.message().find("infinity is not allowed"), std::string::npos);
}

TEST(ConfigErrors, UnknownKeyIsNamedWithTheAllowedKeys) {
  const auto e = loops_error(replace(kLoops, "control_horizon: 2", "control_horizon: 2\n        controlhorizon: 3"));
  EXPECT_EQ(e.line(), 15);
  EXPECT_EQ(e.key_path(), "loops[0].controllers[1].controlhorizon");
  EXPECT_NE(e.message().find("unknown key"), std::string::npos);
  EXPECT_NE(e.message().find("control_horizon"), std::string::npos);
  EXPECT_NE(e.message().find("beyond_disturbance_horizon"), std::string::npos);

  const auto top = error_of([] { parse_simulation(ConfigNode::load_string(kSim + "sampels: 3\n", "sim.yaml")); });
  EXPECT_EQ(top.line(), 16);
  EXPECT_EQ(top.key_path(), "sampels");
}

TEST(ConfigErrors, DuplicateKey) {
  const auto e = loops_error(replace(kLoops, "    sample_time: 1.0\n", "    sample_time: 1.0\n    sample_time: 2.0\n"));
  EXPECT_EQ(e.line(), 4);
  EXPECT_EQ(e.key_path(), "loops[0].sample_time");
  EXPECT_NE(e.message().find("twice"), std::string::npos);
}

TEST(ConfigErrors, MissingKeyNamesTheKeyAtTheMappingsLine) {
  const auto e = loops_error(
      replace(kLoops, "        prediction_horizon: 10\n        control_horizon: 1\n", "        control_horizon: 1\n"));
  EXPECT_EQ(e.key_path(), "loops[0].controllers[0].prediction_horizon");
  EXPECT_EQ(e.line(), 9);  // the controller's mapping starts at `id: slow`
  EXPECT_EQ(e.message(), "missing required key");
  EXPECT_EQ(loops_error(replace(kLoops, "    sample_time: 1.0\n", "")).key_path(), "loops[0].sample_time");
}

// The supervisor policy's names are its to_string's, and a duplicate loop_id is found at its
// earliest second definition, named with the first one's place.
TEST(ConfigLoops, OnLivelinessLostReadsItsNameTableAndDuplicateIdsAreFoundOnce) {
  for (const auto& entry : kSupervisorLostActionNames) {
    const auto loops = parse_loops(ConfigNode::load_string(
        kLoops + "    supervisor: {on_liveliness_lost: " + entry.name + "}\n", "loops.yaml")["loops"]);
    EXPECT_EQ(loops[0].supervisor.on_liveliness_lost, entry.value) << entry.name;
    EXPECT_STREQ(to_string(entry.value), entry.name);
  }
  const auto e = loops_error(kLoops + "    supervisor: {on_liveliness_lost: panic}\n");
  EXPECT_EQ(e.message(), "expected one of (keep, failsafe, hold), got \"panic\"");

  std::vector<LoopConfig> loops(5);
  const char* ids[] = {"c", "a", "b", "a", "c"};
  for (std::size_t i = 0; i < loops.size(); ++i) loops[i].loop_id = ids[i];
  const auto twice = duplicate_loop_id(loops);
  ASSERT_TRUE(twice.has_value());
  EXPECT_EQ(twice->first, 1u);  // "a" again at 3 comes before "c" again at 4
  EXPECT_EQ(twice->second, 3u);
  loops[3].loop_id = "d";
  ASSERT_TRUE(duplicate_loop_id(loops).has_value());
  EXPECT_EQ(duplicate_loop_id(loops)->first, 0u);
  EXPECT_EQ(duplicate_loop_id(loops)->second, 4u);
  loops[4].loop_id = "e";
  EXPECT_FALSE(duplicate_loop_id(loops).has_value());
}

// A loop carries where it and its controllers are written, for checks made when it is designed.
TEST(ConfigLoops, SourceLocationsOfTheLoopAndItsControllers) {
  const auto loops = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_EQ(loops[0].source.file, "loops.yaml");
  EXPECT_EQ(loops[0].source.line, 2);
  EXPECT_EQ(loops[0].source.key_path, "loops[0]");
  EXPECT_EQ(loops[0].controllers_source.key_path, "loops[0].controllers");
  EXPECT_GT(loops[0].controllers_source.line, loops[0].source.line);
  const ConfigError at(loops[0].controllers_source, "why");
  EXPECT_EQ(std::string(at.what()),
            "loops.yaml:" + std::to_string(loops[0].controllers_source.line) + ": loops[0].controllers: why");
  EXPECT_EQ((SourceLocation{"f.yaml", 0, ""}).to_string(), "f.yaml");
}

TEST(ConfigErrors, BadEnumListsTheChoices) {
  const auto e = loops_error(
      replace(kLoops, "control_horizon: 2", "control_horizon: 2\n        beyond_disturbance_horizon: forever"));
  EXPECT_EQ(e.line(), 15);
  EXPECT_EQ(e.key_path(), "loops[0].controllers[1].beyond_disturbance_horizon");
  EXPECT_EQ(e.message(), "expected one of (hold, fade), got \"forever\"");
  const auto d = simulation_error(kSim + "disturbances:\n  - {shape: sine, output: 1, start: 3, amplitude: 1}\n");
  EXPECT_EQ(d.key_path(), "disturbances[0].shape");
  EXPECT_EQ(d.line(), 17);
}

TEST(ConfigErrors, WrongDimensionsSaySizes) {
  const auto w = simulation_error(replace(kSim, "move_weight: [0.1, 0.1]", "move_weight: [0.1, 0.1, 0.1]"));
  EXPECT_EQ(w.key_path(), "controllers[0].move_weight");
  EXPECT_EQ(w.line(), 12);
  EXPECT_NE(w.message().find("nu = 2"), std::string::npos);
  EXPECT_NE(w.message().find("got 3"), std::string::npos);

  const auto r = simulation_error(replace(kSim, "r: [1, 0]", "r: [1, 0, 2]"));
  EXPECT_EQ(r.key_path(), "setpoint[0].r");
  EXPECT_EQ(r.line(), 14);

  const auto row = simulation_error(
      replace(kSim, "{num: [0, 1], den: [1, -0.6]}]", "{num: [0, 1], den: [1, -0.6]}, {num: [0, 1]}]"));
  EXPECT_EQ(row.key_path(), "plant.transfer_function[1]");
  EXPECT_EQ(row.line(), 6);
  EXPECT_NE(row.message().find("row 2 has 3 channels but row 1 has 2"), std::string::npos);

  // Markov blocks must all be ny x nu (ny and nu from H_0 when not given).
  const std::string blocks =
      replace(kLoops, "transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 10\n      n: 3",
              "markov: [[[0, 0]], [[1, 2]], [[1, 2], [3, 4]]]");
  const auto m = loops_error(blocks);
  EXPECT_EQ(m.key_path(), "loops[0].model.markov[2]");
  EXPECT_EQ(m.line(), 5);
  EXPECT_NE(m.message().find("expected a 1x2 matrix (ny x nu = 1x2), got 2x2"), std::string::npos);
}

TEST(ConfigErrors, ConsistencyBetweenKeys) {
  const auto m = loops_error(replace(kLoops, "control_horizon: 2", "control_horizon: 12"));
  EXPECT_EQ(m.key_path(), "loops[0].controllers[1].control_horizon");
  EXPECT_NE(m.message().find("exceeds prediction_horizon (N2) = 10"), std::string::npos);

  const auto n = loops_error(replace(kLoops, "n: 3", "n: 2"));
  EXPECT_EQ(n.key_path(), "loops[0].model.n");
  EXPECT_EQ(n.line(), 7);
  EXPECT_NE(n.message().find("needs n >= 3"), std::string::npos);

  const auto forms = loops_error(replace(kLoops, "      mu: 10\n", "      mu: 10\n      markov: [0, 1]\n"));
  EXPECT_EQ(forms.key_path(), "loops[0].model");
  EXPECT_NE(forms.message().find("only one of"), std::string::npos);

  const auto dead =
      simulation_error(replace(kSim, "{num: [0, 1], den: [1, -0.5]}", "{num_s: [1], den_s: [2, 1], dead_time: 1.5}"));
  EXPECT_EQ(dead.key_path(), "plant.transfer_function[0][0].dead_time");
  EXPECT_NE(dead.message().find("not a whole number of samples"), std::string::npos);

  const auto feed = simulation_error(replace(kSim, "{num: [0, 1], den: [1, -0.5]}", "{num: [1], den: [1, -0.5]}"));
  EXPECT_EQ(feed.key_path(), "plant.transfer_function");
  EXPECT_NE(feed.message().find("channel (1,1) has direct feedthrough"), std::string::npos);

  const auto order = simulation_error(replace(kSim, "  - {k: 25, r: [1, 1]}", "  - {k: 3, r: [1, 1]}"));
  EXPECT_EQ(order.key_path(), "setpoint[1].k");
  EXPECT_EQ(order.line(), 15);

  const auto late = simulation_error(replace(kSim, "k: 25", "k: 50"));
  EXPECT_EQ(late.message(), "expected an integer in [0, 49], got \"50\"");

  const auto alpha = simulation_error(kSim + "alpha: 0.5\n");
  EXPECT_EQ(alpha.key_path(), "alpha");
  EXPECT_NE(alpha.message().find("this simulation has one"), std::string::npos);

  const auto lim = loops_error(kLoops + "    limits: {du_min: 0.1}\n");
  EXPECT_EQ(lim.key_path(), "loops[0].limits.du_min");
  EXPECT_EQ(lim.line(), 15);

  const auto same = loops_error(
      replace(kLoops, "transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}", "transfer_function: same_as_plant"));
  EXPECT_EQ(same.key_path(), "loops[0].model.transfer_function");

  const auto dup = loops_error(replace(kLoops, "id: fast", "id: slow"));
  EXPECT_EQ(dup.key_path(), "loops[0].controllers[1]");
  EXPECT_EQ(dup.line(), 12);

  const auto two =
      loops_error(kLoops + replace(replace(kLoops, "loops:\n", ""), "sample_time: 1.0", "sample_time: 2.0"));
  EXPECT_EQ(two.key_path(), "loops[1].loop_id");
  EXPECT_NE(two.message().find("already used at loops.yaml:2"), std::string::npos);
}

TEST(ConfigErrors, YamlSyntaxAndFileErrors) {
  const auto syntax = error_of([] { ConfigNode::load_string("a: [1, 2\nb: 3\n", "bad.yaml"); });
  EXPECT_EQ(syntax.file(), "bad.yaml");
  EXPECT_GE(syntax.line(), 1);
  EXPECT_NE(syntax.message().find("YAML syntax error"), std::string::npos);
  const auto missing = error_of([] { load_simulation("/nonexistent/armpc.yaml"); });
  EXPECT_EQ(missing.file(), "/nonexistent/armpc.yaml");
  EXPECT_EQ(std::string(missing.what()), "/nonexistent/armpc.yaml: cannot open the file for reading");
}

TEST(ConfigLimits, BroadcastPerInputAndInfinity) {
  const auto sc = parse_simulation(
      ConfigNode::load_string(kSim + "limits: {du_max: 0.5, du_min: [-0.5, -.inf], u_max: [.inf, 3]}\n", "sim.yaml"));
  const MoveLimits& l = sc.scenario.loop.limits;
  EXPECT_EQ(l.du_max, Vector::Constant(2, 0.5));
  EXPECT_EQ(l.du_min(0), -0.5);
  EXPECT_EQ(l.du_min(1), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(l.u_max(0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(l.u_max(1), 3.0);
  EXPECT_EQ(l.u_min(1), -std::numeric_limits<double>::infinity());
}

TEST(ConfigController, EveryKeyReachesTheTuning) {
  const std::string text = R"(- id: c
  prediction_horizon: 12
  control_horizon: 3
  output_weight: [1, 2]
  move_weight: 0.5
  steady_state_weight: 4
  steady_state_weight_2: 1
  observer_polynomial: [[1, -0.8], [1]]
  disturbance_horizon: 6
  beyond_disturbance_horizon: fade
)";
  const auto cs = parse_controllers(ConfigNode::load_string(text, "c.yaml"), 2, 2);
  const ControllerTuning& t = cs.at(0);
  EXPECT_EQ(t.prediction_horizon, 12);
  EXPECT_EQ(t.control_horizon, 3);
  EXPECT_EQ(t.output_weight, (Vector(2) << 1, 2).finished());
  EXPECT_EQ(t.move_weight, Vector::Constant(2, 0.5));
  EXPECT_EQ(t.steady_state_weight, 4.0);
  EXPECT_EQ(t.gamma_inf2(), 1.0);
  ASSERT_EQ(t.observer_polynomial.size(), 2u);
  EXPECT_EQ(t.observer_polynomial[0], (Polynomial{1, -0.8}));
  EXPECT_EQ(t.observer_polynomial[1], (Polynomial{1}));
  EXPECT_EQ(t.nd(), 6);
  EXPECT_EQ(t.beyond_disturbance_horizon, DisturbanceBeyondHorizon::fade);
  const auto c0 = error_of(
      [&] { parse_controllers(ConfigNode::load_string(replace(text, "[1, -0.8]", "[2, -0.8]"), "c.yaml"), 2, 2); });
  EXPECT_EQ(c0.key_path(), "[0].observer_polynomial[0][0]");
  EXPECT_EQ(c0.line(), 8);
}

TEST(ConfigModel, MarkovFormWithExplicitDimensions) {
  // A 2x1 model: flat lists are columns when ny and nu say so.
  const std::string text = R"(ny: 2
nu: 1
markov: [[0, 0], [1, 0.5]]
ar: [[[-0.5, 0], [0, -0.4]]]
input: [[0.2, 0.1]]
)";
  const ModelConfig m = parse_model(ConfigNode::load_string(text, "m.yaml"), 1.0);
  EXPECT_EQ(m.form, ModelForm::markov);
  EXPECT_EQ(m.model.ny(), 2);
  EXPECT_EQ(m.model.nu(), 1);
  EXPECT_EQ(m.model.mu(), 2);
  EXPECT_EQ(m.model.n(), 1);
  EXPECT_EQ(m.model.markov_blocks[1](1, 0), 0.5);
  EXPECT_EQ(m.model.input_blocks[0](1, 0), 0.1);
  const auto e = error_of(
      [&] { parse_model(ConfigNode::load_string(replace(text, "input: [[0.2, 0.1]]\n", ""), "m.yaml"), 1.0); });
  EXPECT_EQ(e.key_path(), "ar");
  EXPECT_NE(e.message().find("input is missing"), std::string::npos);
}

TEST(ConfigModelFile, RoundTripIsExact) {
  const TransferMatrix tm = armpc::test::wood_berry();
  const ArmarkovModel model = armarkov_from_transfer_matrix(tm, 7, minimum_residual_order(tm));
  ModelMetadata md;
  md.sample_time = 1.0;
  md.input_names = {"reflux", "steam \"low pressure\""};
  md.output_names = {"top", "bottom"};
  md.description = "Wood-Berry, exact form";
  const auto path = (scratch_dir() / "model.yaml").string();
  write_model_file(path, model, md);
  const ModelFile back = read_model_file(path);
  ASSERT_EQ(back.model.mu(), model.mu());
  ASSERT_EQ(back.model.n(), model.n());
  for (int j = 0; j < model.mu(); ++j) EXPECT_EQ(back.model.markov_blocks[j], model.markov_blocks[j]) << "H_" << j;
  for (int j = 0; j < model.n(); ++j) {
    EXPECT_EQ(back.model.ar_blocks[j], model.ar_blocks[j]) << "A_" << j + 1;
    EXPECT_EQ(back.model.input_blocks[j], model.input_blocks[j]) << "B_" << j + 1;
  }
  EXPECT_EQ(back.metadata.sample_time, 1.0);
  EXPECT_EQ(back.metadata.input_names, md.input_names);
  EXPECT_EQ(back.metadata.output_names, md.output_names);
  EXPECT_EQ(back.metadata.description, md.description);

  // A loop referring to it by a relative path, from a file in the same directory.
  std::ofstream(scratch_dir() / "loops.yaml")
      << "loops:\n  - loop_id: wb\n    sample_time: 1\n    model: {model_file: model.yaml}\n"
         "    controllers: [{prediction_horizon: 30, control_horizon: 5, move_weight: 1}]\n";
  const auto loops = load_loops_file((scratch_dir() / "loops.yaml").string());
  EXPECT_EQ(loops[0].model.form, ModelForm::model_file);
  EXPECT_EQ(loops[0].design.model.markov_blocks[3], model.markov_blocks[3]);
  EXPECT_EQ(loops[0].output_names, md.output_names);  // names come from the model file
  EXPECT_EQ(loops[0].design.controllers[0].id, "C0");

  // A sample-time mismatch names the key in the loop file.
  std::ofstream(scratch_dir() / "loops2.yaml")
      << "loops:\n  - loop_id: wb\n    sample_time: 2\n    model: {model_file: model.yaml}\n"
         "    controllers: [{prediction_horizon: 30, control_horizon: 5}]\n";
  const auto e = error_of([&] { load_loops_file((scratch_dir() / "loops2.yaml").string()); });
  EXPECT_EQ(e.key_path(), "loops[0].model.model_file");
  EXPECT_EQ(e.line(), 4);
  std::filesystem::remove_all(scratch_dir());
}

// Measured disturbances in the model file: written and read back exactly, named, and every
// inconsistency named with its line and key; in a loop the count comes from the model.
TEST(ConfigModelFile, MeasuredDisturbanceBlocksRoundTripAndAreChecked) {
  const TransferMatrix joint{
      1,
      2,
      {c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0), c2d_zero_order_hold({0.8}, {8.0, 6.0, 1.0}, 1.0)}};
  const ArmarkovModel model =
      split_measured_disturbances(armarkov_from_transfer_matrix(joint, 6, minimum_residual_order(joint)), 1);
  ASSERT_EQ(model.nd(), 1);
  ModelMetadata md;
  md.sample_time = 1.0;
  md.disturbance_names = {"feed flow"};
  const auto path = (scratch_dir() / "ff.yaml").string();
  write_model_file(path, model, md);
  const ModelFile back = read_model_file(path);
  ASSERT_EQ(back.model.nd(), 1);
  for (int j = 0; j < model.mu(); ++j)
    EXPECT_EQ(back.model.disturbance_markov_blocks[j], model.disturbance_markov_blocks[j]);
  for (int j = 0; j < model.n(); ++j)
    EXPECT_EQ(back.model.disturbance_input_blocks[j], model.disturbance_input_blocks[j]);
  EXPECT_EQ(back.metadata.disturbance_names, md.disturbance_names);
  std::ofstream(scratch_dir() / "loops.yaml")
      << "loops:\n  - loop_id: ff\n    sample_time: 1\n    model: {model_file: ff.yaml}\n"
         "    controllers: [{prediction_horizon: 15, control_horizon: 2, move_weight: 1}]\n";
  const auto loops = load_loops_file((scratch_dir() / "loops.yaml").string());
  EXPECT_EQ(loops[0].design.model.nd(), 1);
  EXPECT_EQ(loops[0].disturbance_names, md.disturbance_names);

  const std::string text =
      "format: armpc-model-1\nsample_time: 1\nny: 1\nnu: 1\nmu: 2\nn: 1\nmarkov: [0, 0.5]\n"
      "ar: [-0.8]\ninput: [0.4]\nnd: 1\ndisturbance_markov: [0.1, 0.2]\ndisturbance_input: [0.3]\n";
  EXPECT_EQ(parse_model_file(ConfigNode::load_string(text, "m.yaml")).model.nd(), 1);
  const auto count = error_of([&] {
    parse_model_file(ConfigNode::load_string(
        replace(text, "disturbance_markov: [0.1, 0.2]", "disturbance_markov: [0.1]"), "m.yaml"));
  });
  EXPECT_EQ(count.key_path(), "disturbance_markov");
  EXPECT_EQ(count.line(), 11);
  EXPECT_NE(count.message().find("both must number mu"), std::string::npos) << count.what();
  const auto shape = error_of([&] {
    parse_model_file(ConfigNode::load_string(
        replace(text, "disturbance_input: [0.3]", "disturbance_input: [[[0.3, 1]]]"), "m.yaml"));
  });
  EXPECT_EQ(shape.key_path(), "disturbance_input[0]");
  EXPECT_EQ(shape.line(), 12);
  const auto missing = error_of(
      [&] { parse_model_file(ConfigNode::load_string(replace(text, "disturbance_input: [0.3]\n", ""), "m.yaml")); });
  EXPECT_EQ(missing.key_path(), "disturbance_input");
  const auto zero =
      error_of([&] { parse_model_file(ConfigNode::load_string(replace(text, "nd: 1", "nd: 0"), "m.yaml")); });
  EXPECT_EQ(zero.key_path(), "disturbance_markov");
  EXPECT_EQ(zero.line(), 11);

  // The transfer-function form converts y from [u; d] exactly; a loop without disturbances
  // refuses disturbance_names.
  const std::string loop =
      "loops:\n  - loop_id: a\n    sample_time: 1\n    model:\n"
      "      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 6\n      n: auto\n"
      "      disturbance_transfer_function: {num_s: [0.8], den_s: [8, 6, 1]}\n"
      "    controllers: [{prediction_horizon: 15, control_horizon: 2, move_weight: 1}]\n";
  const auto tf = parse_loops(ConfigNode::load_string(loop, "loops.yaml")["loops"]);
  ASSERT_EQ(tf[0].design.model.nd(), 1);
  EXPECT_LT(
      (tf[0].design.model.disturbance_markov_blocks[5] - model.disturbance_markov_blocks[5]).cwiseAbs().maxCoeff(),
      1e-12);
  EXPECT_EQ(tf[0].disturbance_names, std::vector<std::string>{"d1"});
  const auto names =
      loops_error(replace(loop, "      disturbance_transfer_function: {num_s: [0.8], den_s: [8, 6, 1]}\n", "") +
                  "    disturbance_names: [x]\n");
  EXPECT_EQ(names.key_path(), "loops[0].disturbance_names");
  EXPECT_EQ(names.line(), 9);
  std::filesystem::remove_all(scratch_dir());
}

TEST(ConfigModelFile, ErrorsPointIntoTheModelFile) {
  const std::string text = "format: armpc-model-1\nsample_time: 1\nny: 1\nnu: 1\nmu: 3\nn: 0\nmarkov: [0, 1, 2]\n";
  EXPECT_EQ(parse_model_file(ConfigNode::load_string(text, "m.yaml")).model.mu(), 3);
  const auto mu =
      error_of([&] { parse_model_file(ConfigNode::load_string(replace(text, "mu: 3", "mu: 4"), "m.yaml")); });
  EXPECT_EQ(mu.key_path(), "mu");
  EXPECT_EQ(mu.line(), 5);
  EXPECT_NE(mu.message().find("markov has 3 blocks"), std::string::npos);
  const auto fmt = error_of(
      [&] { parse_model_file(ConfigNode::load_string(replace(text, "armpc-model-1", "armpc-model-9"), "m.yaml")); });
  EXPECT_EQ(fmt.key_path(), "format");
  const auto ts =
      error_of([&] { parse_model_file(ConfigNode::load_string(replace(text, "sample_time: 1\n", ""), "m.yaml")); });
  EXPECT_EQ(ts.key_path(), "sample_time");
}

// A model file is external data too: sizes are checked before the blocks are read, an input no
// output depends on (the all-zero model a stuck sensor yields) is refused.
TEST(ConfigModelFile, LimitsAndZeroGain) {
  const std::string text = "format: armpc-model-1\nsample_time: 1\nny: 1\nnu: 1\nmu: 3\nn: 0\nmarkov: [0, 1, 2]\n";
  const auto ny =
      error_of([&] { parse_model_file(ConfigNode::load_string(replace(text, "ny: 1", "ny: 1000000"), "m.yaml")); });
  EXPECT_EQ(ny.key_path(), "ny");
  EXPECT_NE(ny.message().find("[1, 16]"), std::string::npos) << ny.what();
  const auto mu =
      error_of([&] { parse_model_file(ConfigNode::load_string(replace(text, "mu: 3", "mu: 201"), "m.yaml")); });
  EXPECT_EQ(mu.key_path(), "mu");
  const auto zero = error_of([&] {
    parse_model_file(ConfigNode::load_string(replace(text, "markov: [0, 1, 2]", "markov: [0, 0, 0]"), "m.yaml"));
  });
  EXPECT_EQ(zero.key_path(), "markov");
  EXPECT_EQ(zero.line(), 7);
  EXPECT_NE(zero.message().find("zero-gain model"), std::string::npos) << zero.what();
  // A 2x2 model whose second input reaches nothing, and one whose second output nothing reaches.
  const std::string mimo = "format: armpc-model-1\nsample_time: 1\nny: 2\nnu: 2\nmu: 2\nn: 0\n";
  const auto input = error_of([&] {
    parse_model_file(ConfigNode::load_string(mimo + "markov: [[[0, 0], [0, 0]], [[1, 0], [0.5, 0]]]\n", "m.yaml"));
  });
  EXPECT_NE(input.message().find("input 2 moves no output"), std::string::npos) << input.what();
  const auto output = error_of([&] {
    parse_model_file(ConfigNode::load_string(mimo + "markov: [[[0, 0], [0, 0]], [[1, 0.2], [0, 0]]]\n", "m.yaml"));
  });
  EXPECT_NE(output.message().find("output 2 responds to no input"), std::string::npos) << output.what();
  // Coupled but nonzero everywhere it matters: accepted.
  EXPECT_EQ(parse_model_file(ConfigNode::load_string(mimo + "markov: [[[0, 0], [0, 0]], [[1, 0], [0, 1]]]\n", "m.yaml"))
                .model.nu(),
            2);
}

TEST(ConfigLimits, SizesDurationsAndIdentifiersAreBounded) {
  const auto mu = loops_error(replace(kLoops, "mu: 10", "mu: 1000"));
  EXPECT_EQ(mu.key_path(), "loops[0].model.mu");
  EXPECT_EQ(mu.line(), 6);
  // A 2x2 model carries 2 (mu + n) past outputs: mu 200 is too long for it, not for SISO.
  // A simulation's sample_time is a duration like a loop's: inside [1e-6 s, 1e6 s].
  for (const char* ts : {"1e-9", "1e7", "0", ".nan"}) {
    const auto e = simulation_error(replace(kSim, "sample_time: 1\n", std::string("sample_time: ") + ts + "\n"));
    EXPECT_EQ(e.key_path(), "sample_time") << ts;
    EXPECT_EQ(e.line(), 1) << ts;
  }
  const auto memory = simulation_error(replace(kSim, "mu: 5", "mu: 200"));
  EXPECT_EQ(memory.key_path(), "model.mu");
  EXPECT_NE(memory.message().find("ny * (mu + n) = 2 * (200 + 1)"), std::string::npos) << memory.what();
  const auto n = loops_error(replace(kLoops, "n: 3", "n: 21"));
  EXPECT_EQ(n.key_path(), "loops[0].model.n");
  const auto n2 = loops_error(replace(kLoops, "prediction_horizon: 10\n        control_horizon: 1",
                                      "prediction_horizon: 20000\n        control_horizon: 1"));
  EXPECT_EQ(n2.key_path(), "loops[0].controllers[0].prediction_horizon");
  const auto m = loops_error(replace(kLoops, "control_horizon: 2", "control_horizon: 51"));
  EXPECT_EQ(m.key_path(), "loops[0].controllers[1].control_horizon");
  const auto delay = loops_error(replace(kLoops, "den_s: [15, 23, 9, 1]}", "den_s: [15, 23, 9, 1], delay: 100000}"));
  EXPECT_EQ(delay.key_path(), "loops[0].model.transfer_function.delay");
  const auto age =
      loops_error(replace(kLoops, "    controllers:", "    timeouts: {max_sample_age: 1e10}\n    controllers:"));
  EXPECT_EQ(age.key_path(), "loops[0].timeouts.max_sample_age");
  EXPECT_NE(age.message().find("duration in seconds"), std::string::npos) << age.what();
  // The largest duration accepted still fits int64 nanoseconds.
  EXPECT_LT(max_duration_s * 1e9, static_cast<double>(std::numeric_limits<std::int64_t>::max()));
  const auto tiny = loops_error(replace(kLoops, "sample_time: 1.0", "sample_time: 1e-9"));
  EXPECT_EQ(tiny.key_path(), "loops[0].sample_time");
  const auto id = loops_error(replace(kLoops, "loop_id: a", "loop_id: " + std::string(64, 'a')));
  EXPECT_EQ(id.key_path(), "loops[0].loop_id");
  EXPECT_EQ(id.line(), 2);
  EXPECT_NE(id.message().find("at most 63"), std::string::npos) << id.what();
  EXPECT_EQ(loops_error(replace(kLoops, "loop_id: a", "loop_id: \"a\\0b\"")).key_path(), "loops[0].loop_id");
  EXPECT_EQ(loops_error(replace(kLoops, "loop_id: a", "loop_id: ../a")).key_path(), "loops[0].loop_id");
  // Controller ids reach Status and the plots' scripts: the same rule, named where it is.
  const auto ctrl = loops_error(replace(kLoops, "id: slow", "id: \"slow `x` 'y'\""));
  EXPECT_EQ(ctrl.key_path(), "loops[0].controllers[0].id");
  EXPECT_NE(ctrl.message().find("controller id"), std::string::npos) << ctrl.what();
  // At the limits themselves: accepted (63 characters, the widest punctuation allowed).
  EXPECT_EQ(parse_loops(ConfigNode::load_string(replace(kLoops, "loop_id: a", "loop_id: A" + std::string(62, '-')),
                                                "loops.yaml")["loops"])[0]
                .loop_id.size(),
            63u);
}

TEST(ConfigLoops, InputLimitsMustLieInsideTheMeasurementRange) {
  // kLoops has no limits; with 0 <= u <= 1.5 the range must include [0, 1.5].
  const std::string limited =
      replace(kLoops, "    controllers:", "    limits: {u_min: 0, u_max: 1.5}\n    controllers:");
  const auto narrow = loops_error(replace(
      limited, "    controllers:", "    measurement_range: {u_applied_min: -1, u_applied_max: 1.2}\n    controllers:"));
  EXPECT_EQ(narrow.key_path(), "loops[0].measurement_range.u_applied_max");
  EXPECT_NE(narrow.message().find("below limits.u_max = 1.5"), std::string::npos) << narrow.what();
  // Unbounded limits but a bounded range: the controller could command beyond it.
  const auto unbounded =
      loops_error(replace(kLoops, "    controllers:", "    measurement_range: {u_applied_min: -1}\n    controllers:"));
  EXPECT_EQ(unbounded.key_path(), "loops[0].measurement_range.u_applied_min");
  // Equal ends and a wider range are fine.
  for (const char* range : {"{u_applied_min: 0, u_applied_max: 1.5}", "{u_applied_min: -1, u_applied_max: 2}"})
    EXPECT_NO_THROW(parse_loops(ConfigNode::load_string(
        replace(limited, "    controllers:", std::string("    measurement_range: ") + range + "\n    controllers:"),
        "loops.yaml")["loops"]))
        << range;
}

TEST(ConfigSimulation, NoiseFilterMustBeStable) {
  // 1/(1 - 1.01 z^-1): a pole at z = 1.01, the output drifts off to 1e16.
  const auto unstable = simulation_error(kSim + "noise: [{output: 1, variance: 0.1, den: [1, -1.01]}]\n");
  EXPECT_EQ(unstable.key_path(), "noise[0].den");
  EXPECT_NE(unstable.message().find("|z| = 1.01"), std::string::npos) << unstable.what();
  // A double pole at 0.9 is stable, a pair on the unit circle (z^2 + 1) is not.
  EXPECT_NO_THROW(parse_simulation(
      ConfigNode::load_string(kSim + "noise: [{output: 1, variance: 0.1, den: [1, -1.8, 0.81]}]\n", "s.yaml")));
  EXPECT_EQ(simulation_error(kSim + "noise: [{output: 2, variance: 0.1, den: [1, 0, 1]}]\n").key_path(),
            "noise[0].den");
}

// The simulation's loop is designed once, where it runs (parse_simulation checks keys): a design
// that fails is a configuration error at the file's controllers, with their line.
TEST(ConfigSimulation, ADesignThatFailsIsAConfigurationErrorAtTheControllers) {
  // No output weight and no move weight: G'QG + Lambda is singular (the controller cannot be designed).
  const SimulationConfig sc = parse_simulation(ConfigNode::load_string(
      replace(kSim, "move_weight: [0.1, 0.1], output_weight: 1", "move_weight: 0, output_weight: 0"), "sim.yaml"));
  const ConfigError e = error_of([&] { run_simulation(sc); });
  EXPECT_EQ(e.file(), "sim.yaml");
  EXPECT_EQ(e.line(), 12);
  EXPECT_EQ(e.key_path(), "controllers");
  EXPECT_EQ(e.message().rfind("the controller design failed: ", 0), 0u) << e.what();
  // The same scenario run directly keeps the core's DesignError.
  EXPECT_THROW(sim::run_closed_loop(sc.scenario), DesignError);
  EXPECT_NO_THROW(run_simulation(parse_simulation(ConfigNode::load_string(kSim, "sim.yaml"))));
}

TEST(ConfigFiles, DevicesAndHugeFilesAreRefusedUnread) {
  const auto dev = error_of([] { ConfigNode::load_file("/dev/zero"); });
  EXPECT_NE(dev.message().find("not a regular file"), std::string::npos) << dev.what();
  const std::filesystem::path big = scratch_dir() / "big.yaml";
  {
    std::ofstream out(big);
    const std::string line = "# " + std::string(1000, 'x') + "\n";
    for (std::size_t written = 0; written <= max_file_bytes; written += line.size()) out << line;
  }
  const auto huge = error_of([&] { ConfigNode::load_file(big.string()); });
  EXPECT_NE(huge.message().find("larger than 16 MiB"), std::string::npos) << huge.what();
  std::filesystem::remove_all(big.parent_path());
}

TEST(ConfigExamples, ShippedExamplesLoad) {
  const std::string dir = source_dir() + "/deploy/examples/";
  const SimulationConfig siso = load_simulation(dir + "thesis-siso.yaml");
  EXPECT_EQ(siso.scenario.samples, 200);
  EXPECT_EQ(siso.scenario.loop.model.mu(), 10);
  EXPECT_EQ(siso.scenario.loop.model.n(), 3);
  EXPECT_EQ(siso.scenario.loop.controllers.at(0).prediction_horizon, 10);
  ASSERT_EQ(siso.scenario.disturbances.size(), 1u);
  EXPECT_EQ(siso.scenario.disturbances[0].start, 100);
  // (8.78): the ZOH numerator printed in the thesis to four decimals.
  const auto& ch = siso.scenario.plant.channel(0, 0);
  const Polynomial b = ch.delayed_numerator();
  ASSERT_GE(b.size(), 4u);
  EXPECT_NEAR(b[1], 0.0077, 5e-5);
  EXPECT_NEAR(b[2], 0.0212, 5e-5);
  EXPECT_NEAR(b[3], 0.0036, 5e-5);
  EXPECT_NEAR(ch.denominator[1], -1.9031, 5e-5);

  const SimulationConfig mimo = load_simulation(dir + "mimo-2x2.yaml");
  EXPECT_EQ(mimo.scenario.plant.ny, 2);
  EXPECT_EQ(mimo.scenario.loop.model.mu(), 26);
  EXPECT_EQ(mimo.scenario.loop.model.n(), minimum_residual_order(mimo.scenario.plant));
  EXPECT_EQ(mimo.scenario.loop.controllers.size(), 2u);
  EXPECT_EQ(mimo.scenario.alpha.at(200, -1.0), 1.0);
  EXPECT_EQ(mimo.scenario.plant.channel(1, 0).delay, 7);

  const auto loops = load_loops_file(dir + "loops.yaml");
  ASSERT_EQ(loops.size(), 2u);
  EXPECT_EQ(loops[0].model.form, ModelForm::model_file);
  EXPECT_EQ(loops[0].input_names, std::vector<std::string>{"heater"});
  EXPECT_EQ(loops[1].design.controllers.size(), 3u);
  EXPECT_EQ(loops[1].certification.require, CertificateLevel::frozen);  // the exact rank-2 segment test
  EXPECT_EQ(loops[1].output_names, (std::vector<std::string>{"top", "bottom"}));
  // The shipped model file is the exact form of the thesis plant.
  const ArmarkovModel exact = armarkov_from_transfer_matrix(siso.scenario.plant, 10, 3);
  for (int j = 0; j < 10; ++j)
    EXPECT_NEAR(loops[0].design.model.markov_blocks[j](0, 0), exact.markov_blocks[j](0, 0), 1e-15);
}

TEST(ConfigParseContext, BareYamlNodeKeepsFileAndPath) {
  const YAML::Node doc = YAML::Load(kLoops);
  const LoopConfig l = parse_loop(doc["loops"][0], ParseContext{"service.yaml", ".", "service.loops[0]"});
  EXPECT_EQ(l.loop_id, "a");
  const YAML::Node bad = YAML::Load(replace(kLoops, "control_horizon: 2", "control_horizon: -1"));
  const auto e = error_of([&] { parse_loop(bad["loops"][0], ParseContext{"service.yaml", ".", "service.loops[0]"}); });
  EXPECT_STREQ(
      e.what(),
      "service.yaml:14: service.loops[0].controllers[1].control_horizon: expected an integer in [1, 50], got \"-1\"");
}

TEST(TraceCsv, StandardAndExtraColumns) {
  sim::ClosedLoopTrace tr;
  tr.k = {0, 1};
  tr.r = Matrix::Constant(2, 2, 1.0);
  tr.y = (Matrix(2, 2) << 0.1, 0.2, 0.3, 0.4).finished();
  tr.u = Matrix::Constant(1, 2, -0.5);
  tr.du = (Matrix(1, 2) << 0.25, 0).finished();
  tr.alpha = {0, 1};
  tr.failsafe = {0, 0.5};
  std::ostringstream out;
  auto cols = trace_columns(tr, true);
  cols.push_back({"solver", std::vector<std::string>{"shortcut", "active-set, warm"}});
  write_csv(out, cols);
  EXPECT_EQ(out.str(),
            "k,r1,r2,y1,y2,u1,du1,alpha,failsafe,solver\n"
            "0,1,1,0.1,0.3,-0.5,0.25,0,0,shortcut\n"
            "1,1,1,0.2,0.4,-0.5,0,1,0.5,\"active-set, warm\"\n");
  cols.push_back({"short", std::vector<long>{1}});
  EXPECT_THROW(write_csv(out, cols), std::invalid_argument);
}

// --- armpc simulate as a process -------------------------------------------------------------

namespace {
struct ProcessResult {
  int exit_code = -1;
  std::string output;
};
ProcessResult run_armpc(const std::string& args) {
  const std::string binary = env_dir("ARMPC_BINARY_DIR", ARMPC_BINARY_DIR) + "/clients/armpc/armpc";
  const auto log = scratch_dir() / "armpc.out";
  const std::string cmd = "'" + binary + "' " + args + " > '" + log.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  ProcessResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  r.output = s.str();
  return r;
}
}  // namespace

TEST(ArmpcSimulate, ThesisExampleWritesTheTrace) {
  const auto csv = scratch_dir() / "thesis.csv";
  const ProcessResult r =
      run_armpc("simulate '" + source_dir() + "/deploy/examples/thesis-siso.yaml' --csv '" + csv.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("Setpoint steps"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Cost J (6.35)"), std::string::npos) << r.output;
  std::ifstream in(csv);
  std::string header, line;
  std::getline(in, header);
  // Trace columns, then how each controller's move was found (unconstrained example: no solve time).
  EXPECT_EQ(header, "k,r1,y1,u1,du1,alpha,path_armpc,status_armpc");
  long rows = 0;
  std::string last;
  while (std::getline(in, line)) {
    ++rows;
    last = line;
  }
  EXPECT_EQ(rows, 200);
  EXPECT_EQ(last.substr(0, 8), "199,0.5,");  // k = 199 with the last setpoint r = 0.5
  std::filesystem::remove_all(scratch_dir());
}

// The preview example: the input moves before the first setpoint step reaches the loop (at k = 20,
// seen N2 = 10 samples ahead), and the output never passes the soft y_max 1.2 (exact model, the
// limit can be met), resting on it while the setpoint 1.5 lies above.
TEST(ArmpcSimulate, PreviewExampleMovesAheadAndKeepsTheOutputLimit) {
  const auto csv = scratch_dir() / "preview.csv";
  const ProcessResult r = run_armpc("simulate '" + source_dir() + "/deploy/examples/thesis-siso-preview.yaml' --csv '" +
                                    csv.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto trace = armpc::testing::read_csv_columns(csv.string(), {"y1", "u1"});
  const std::vector<double> y = trace["y1"], u = trace["u1"];
  ASSERT_EQ(y.size(), 160u);
  EXPECT_GT(u.at(15), 0.05) << "moving before the step at k = 20";
  EXPECT_EQ(u.at(5), 0.0) << "not before it is within the horizon";
  EXPECT_LE(*std::max_element(y.begin(), y.end()), 1.2 + 1e-6);
  EXPECT_NEAR(y.back(), 1.2, 1e-3);
}

TEST(ArmpcSimulate, BrokenConfigExitsTwoNamingTheKey) {
  const auto file = scratch_dir() / "broken.yaml";
  std::ifstream src(source_dir() + "/deploy/examples/thesis-siso.yaml");
  std::stringstream text;
  text << src.rdbuf();
  std::ofstream(file) << replace(text.str(), "control_horizon: 1 ", "control_horizon: one ");
  const ProcessResult r = run_armpc("simulate '" + file.string() + "' --quiet");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("broken.yaml:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("controllers[0].control_horizon: expected an integer in [1, 50], got \"one\""),
            std::string::npos)
      << r.output;
  const ProcessResult usage = run_armpc("simulate");
  EXPECT_EQ(usage.exit_code, 2) << usage.output;
  std::filesystem::remove_all(scratch_dir());
}

TEST(ConfigReadme, ExamplesInTheConfigurationReferenceParse) {
  std::ifstream in(source_dir() + "/docs/configuration.md");
  std::stringstream s;
  s << in.rdbuf();
  const std::string text = s.str();
  const auto begin = text.find("<!-- config-reference:begin -->"), end = text.find("<!-- config-reference:end -->");
  ASSERT_NE(begin, std::string::npos);
  ASSERT_NE(end, std::string::npos);
  const std::string section = text.substr(begin, end - begin);
  std::vector<std::string> blocks;
  for (auto at = section.find("```yaml\n"); at != std::string::npos; at = section.find("```yaml\n", at + 1)) {
    const auto from = at + 8;
    blocks.push_back(section.substr(from, section.find("```", from) - from));
  }
  ASSERT_EQ(blocks.size(), 2u);
  const SimulationConfig sim =
      parse_simulation(ConfigNode::load_string(blocks[0], "docs/configuration.md simulation example"));
  EXPECT_EQ(sim.scenario.samples, 200);
  const ModelFile model =
      parse_model_file(ConfigNode::load_string(blocks[1], "docs/configuration.md model-file example"));
  EXPECT_EQ(model.model.mu(), 2);
  EXPECT_EQ(model.model.ar_blocks[0](0, 0), -0.8);
  EXPECT_EQ(model.metadata.output_names, std::vector<std::string>{"temperature"});
  EXPECT_EQ(model.metadata.noise_model, (std::vector<Polynomial>{{1.0, -0.5}}));
}

// --- the cost J (6.35) as the thesis counts it ------------------------------------------------

namespace {
// The number after `label` in the tool's output (-1 when absent).
double number_after(const std::string& text, const std::string& label) {
  const auto at = text.find(label);
  return at == std::string::npos ? -1.0 : std::stod(text.substr(at + label.size()));
}
}  // namespace

TEST(ArmpcSimulate, PrintedCostIsTheThesisSumOverTheTrace) {
  const auto csv = scratch_dir() / "thesis.csv";
  const ProcessResult r =
      run_armpc("simulate '" + source_dir() + "/deploy/examples/thesis-siso.yaml' --csv '" + csv.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // (6.35) from the trace: sum over i = 1 .. N-1 of (y_sp(i) - y(i))^2, y_sp(i) = r(i-1), lambda = 0.
  const auto trace = armpc::testing::read_csv_columns(csv.string(), {"r1", "y1"});
  const std::vector<double>& rs = trace.at("r1");
  const std::vector<double>& ys = trace.at("y1");
  ASSERT_EQ(rs.size(), 200u);
  double thesis = 0.0, same_sample = 0.0;
  for (std::size_t i = 1; i < ys.size(); ++i) thesis += (rs[i - 1] - ys[i]) * (rs[i - 1] - ys[i]);
  for (std::size_t k = 0; k < ys.size(); ++k) same_sample += (rs[k] - ys[k]) * (rs[k] - ys[k]);
  const double printed = number_after(r.output, "lambda u(i)'u(i) = ");
  EXPECT_NEAR(printed, thesis, 1e-5 * thesis) << r.output;
  EXPECT_NE(r.output.find("Cost J (6.35), samples i = 1..199"), std::string::npos) << r.output;
  EXPECT_NEAR(number_after(r.output, "which counts it: "), same_sample, 1e-5 * same_sample) << r.output;
  // The steps 0 -> 1 (k = 10) and 1 -> 0.5 (k = 50) arrive at rest: |step|^2 = 1 + 0.25 apart.
  EXPECT_NEAR(same_sample - thesis, 1.25, 1e-3);
  std::filesystem::remove_all(scratch_dir());
}

// A simulation with a measured disturbance runs twice on the same d and prints J of both: the
// feed-forward's J is the thesis sum over its own trace (the CSV, with its d column), and below
// half the feedback-only J.
TEST(ArmpcSimulate, MeasuredDisturbanceReportsJWithAndWithoutFeedForward) {
  const auto csv = scratch_dir() / "ff.csv";
  const ProcessResult r = run_armpc("simulate '" + source_dir() +
                                    "/deploy/examples/thesis-siso-feed-forward.yaml' --csv '" + csv.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const double j_ff = number_after(r.output, "with feed-forward"),
               j_noff = number_after(r.output, "without (feedback only)");
  ASSERT_GT(j_ff, 0.0) << r.output;
  EXPECT_LT(j_ff, 0.5 * j_noff) << r.output;
  const auto trace = armpc::testing::read_csv_columns(csv.string(), {"r1", "y1", "d1"});
  const std::vector<double>& rs = trace.at("r1");
  const std::vector<double>& ys = trace.at("y1");
  double thesis = 0.0;
  for (std::size_t i = 1; i < ys.size(); ++i) thesis += (rs[i - 1] - ys[i]) * (rs[i - 1] - ys[i]);
  EXPECT_NEAR(j_ff, thesis, 1e-4 * thesis) << r.output;
  EXPECT_EQ(trace.at("d1").at(39), 0.0);
  EXPECT_EQ(trace.at("d1").at(40), 1.0);
  EXPECT_EQ(trace.at("d1").at(120), 0.0);
  std::filesystem::remove_all(scratch_dir());
}

// measured_disturbances in a simulation file goes with a model that has disturbance blocks, and
// each mistake names its key and line.
TEST(ConfigSimulation, MeasuredDisturbancesNeedTheModelsBlocksAndASignal) {
  const std::string base =
      "sample_time: 1\nsamples: 50\nplant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n"
      "model:\n  transfer_function: same_as_plant\n  mu: 6\n  n: auto\n"
      "  disturbance_transfer_function: {num_s: [0.8], den_s: [8, 6, 1]}\n"
      "controllers: [{prediction_horizon: 10, control_horizon: 2, move_weight: 1}]\n";
  const std::string signal =
      "measured_disturbances:\n  schedule: [{shape: step, disturbance: 1, start: 10, amplitude: 1}]\n";
  const SimulationConfig ok = parse_simulation(ConfigNode::load_string(base + signal, "sim.yaml"));
  EXPECT_EQ(ok.scenario.measured_disturbance(9)(0), 0.0);
  EXPECT_EQ(ok.scenario.measured_disturbance(10)(0), 1.0);
  EXPECT_EQ(ok.scenario.disturbance_paths.nu, 1);
  const auto missing = simulation_error(base);
  EXPECT_EQ(missing.key_path(), "model");
  EXPECT_NE(missing.message().find("measured_disturbances"), std::string::npos) << missing.what();
  const auto index = simulation_error(base + replace(signal, "disturbance: 1", "disturbance: 2"));
  EXPECT_EQ(index.key_path(), "measured_disturbances.schedule[0].disturbance");
  EXPECT_EQ(index.line(), 12);
  const auto none = simulation_error(
      replace(base, "  disturbance_transfer_function: {num_s: [0.8], den_s: [8, 6, 1]}\n", "") + signal);
  EXPECT_EQ(none.key_path(), "measured_disturbances");
  const auto no_signal = simulation_error(base + "measured_disturbances: {}\n");
  EXPECT_EQ(no_signal.key_path(), "measured_disturbances");
}

// --- integrating outputs and gamma_inf -------------------------------------------------------

namespace {
// 0.1 / (s (5 s + 1)) at Ts = 1: an integrating output (a pole at z = 1); line numbers matter.
const std::string kIntegrating = R"(sample_time: 1
samples: 120
plant:
  transfer_function: {num_s: [0.1], den_s: [5, 1, 0]}
model:
  transfer_function: same_as_plant
  mu: 4
  n: auto
controllers:
  - id: c
    prediction_horizon: 10
    control_horizon: 2
    move_weight: 0.1
setpoint:
  - {k: 10, r: 1.0}
)";
}  // namespace

TEST(ConfigController, SteadyStateWeightOnAnIntegratingOutputNamesTheKey) {
  const ConfigError e = simulation_error(
      replace(kIntegrating, "    move_weight: 0.1\n", "    move_weight: 0.1\n    steady_state_weight: 1\n"));
  EXPECT_EQ(e.key_path(), "controllers[0].steady_state_weight") << e.what();
  EXPECT_EQ(e.line(), 14);
  EXPECT_NE(e.message().find("the model integrates"), std::string::npos) << e.what();
  // The same on a service loop.
  const std::string loop =
      "loops:\n  - loop_id: tank\n    sample_time: 1\n    model:\n"
      "      transfer_function: {num_s: [0.1], den_s: [5, 1, 0]}\n      mu: 4\n      n: auto\n"
      "    controllers:\n      - {id: c, prediction_horizon: 10, control_horizon: 2, steady_state_weight: 0.5}\n";
  const ConfigError l = loops_error(loop);
  EXPECT_EQ(l.key_path(), "loops[0].controllers[0].steady_state_weight") << l.what();
  EXPECT_EQ(l.line(), 9);
  // The core refuses the steady-state gain itself (a 1 x 1 FullPivLU never reports singular).
  const SimulationConfig sc = parse_simulation(ConfigNode::load_string(kIntegrating, "sim.yaml"));
  EXPECT_TRUE(has_singular_steady_state(sc.scenario.loop.model));
  EXPECT_LT(steady_state_conditioning(sc.scenario.loop.model), 1e-12);
  EXPECT_THROW(steady_state_gain(sc.scenario.loop.model), DesignError);
  EXPECT_THROW(steady_state_gain_state_space(sc.scenario.loop.model), DesignError);
}

TEST(ConfigController, IntegratingOutputWithoutSteadyStateWeightTracksTheSetpoint) {
  const SimulationConfig sc = parse_simulation(ConfigNode::load_string(kIntegrating, "sim.yaml"));
  const sim::ClosedLoopTrace tr = sim::run_closed_loop(sc.scenario);
  ASSERT_TRUE(tr.y.allFinite() && tr.u.allFinite());
  // The output leaves rest after the step and settles on the setpoint; the input of an
  // integrating plant returns to zero at rest.
  EXPECT_EQ(tr.y(0, 10), 0.0);
  EXPECT_GT(tr.y(0, 20), 0.3);
  for (long k = 100; k < 120; ++k) {
    EXPECT_NEAR(tr.y(0, k), 1.0, 1e-3) << k;
    EXPECT_NEAR(tr.u(0, k), 0.0, 1e-3) << k;
  }
}

TEST(ConfigLoops, TrendAndPerformanceDefaultAndAreChecked) {
  const auto def = parse_loops(ConfigNode::load_string(kLoops, "loops.yaml")["loops"]);
  EXPECT_EQ(def[0].trend_decimation, 1u);
  EXPECT_EQ(def[0].performance.window, 0u) << "the assessment is off unless asked for";
  const auto set = parse_loops(ConfigNode::load_string(
      kLoops + "    trend: {decimation: 0}\n    performance: {window: 1000, every: 50, ar_order: 5, mismatch_ratio: 2,"
               " disturbance_variance: 0.01, measurement_variance: 0.001}\n",
      "loops.yaml")["loops"]);
  EXPECT_EQ(set[0].trend_decimation, 0u);
  EXPECT_EQ(set[0].performance.window, 1000u);
  EXPECT_EQ(set[0].performance.every_intervals(), 50u);
  EXPECT_EQ(set[0].performance.assessment.minimum_variance.ar_order, 5);
  EXPECT_EQ(set[0].performance.assessment.mismatch_ratio, 2.0);
  EXPECT_EQ(set[0].performance.noise.disturbance_variance, 0.01);
  EXPECT_EQ(set[0].performance.noise.measurement_variance, 0.001);
  const auto quarter =
      parse_loops(ConfigNode::load_string(kLoops + "    performance: {window: 800}\n", "loops.yaml")["loops"]);
  EXPECT_EQ(quarter[0].performance.every_intervals(), 200u);
  EXPECT_EQ(loops_error(kLoops + "    trend: {decimation: -1}\n").key_path(), "loops[0].trend.decimation");
  EXPECT_EQ(loops_error(kLoops + "    trend: {every: 2}\n").key_path(), "loops[0].trend.every");
  // 8 batches of 10 p samples at least: 800 for p = 10.
  const auto short_window = loops_error(kLoops + "    performance: {window: 799}\n");
  EXPECT_EQ(short_window.key_path(), "loops[0].performance.window");
  EXPECT_NE(short_window.message().find("at least 800"), std::string::npos) << short_window.what();
  EXPECT_EQ(loops_error(kLoops + "    performance: {window: 200000}\n").key_path(), "loops[0].performance.window");
  EXPECT_EQ(loops_error(kLoops + "    performance: {mismatch_ratio: 1}\n").key_path(),
            "loops[0].performance.mismatch_ratio");
  EXPECT_EQ(loops_error(kLoops + "    performance: {windows: 800}\n").key_path(), "loops[0].performance.windows");
}
