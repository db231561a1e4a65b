// LoopRuntime::on_supervisor_lost without a network: the supervisor.on_liveliness_lost policy
// (keep, failsafe with two and three controllers, hold), who counts as the supervisor, and the
// configuration checks of the supervisor section.
#include <gtest/gtest.h>

#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using runtime::LoopRuntime;
using runtime::Outcome;

namespace {

constexpr std::int64_t s = 1'000'000'000;

config::LoopConfig loop(const std::string& extra, const char* controllers = armpc::testing::siso_controllers_yaml) {
  std::string yaml = std::string("loops:\n  - loop_id: siso\n    sample_time: 1.0\n") +
                     armpc::testing::siso_model_yaml + controllers +
                     "    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}\n" +
                     "    certification: {require: false}\n" + extra;
  const auto root = config::ConfigNode::load_string(yaml, "test.yaml");
  return config::parse_loops(root["loops"]).at(0);
}

TuningSample tuning(std::uint64_t seq, double alpha) {
  TuningSample t;
  t.loop_id = "siso";
  t.seq = seq;
  t.requester = "operator-1";
  t.alpha = alpha;
  return t;
}

MeasurementSample measurement(std::uint64_t seq, std::int64_t stamp) {
  MeasurementSample m;
  m.loop_id = "siso";
  m.seq = seq;
  m.source_stamp_ns = stamp;
  m.y = {0.1};
  m.u_applied = {0.0};
  return m;
}

const char* three_controllers = R"(
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}
      - {id: failsafe, prediction_horizon: 10, control_horizon: 1, move_weight: [5.0]}
)";

}  // namespace

TEST(SupervisorPolicy, DefaultKeepsAlphaAndSaysSo) {
  LoopRuntime rt(loop(""));
  ASSERT_EQ(rt.on_tuning(tuning(1, 0.7), 0, 77), Outcome::applied);
  EXPECT_EQ(rt.supervisor_writer(), 77u);
  EXPECT_FALSE(rt.on_supervisor_lost(78, false, s)) << "another writer is not the loop's supervisor";
  EXPECT_TRUE(rt.on_supervisor_lost(77, false, s));
  EXPECT_EQ(rt.alpha(), 0.7);
  EXPECT_NE(rt.last_error().find("supervisor 'operator-1' lost"), std::string::npos) << rt.last_error();
  EXPECT_NE(rt.last_error().find("policy keep"), std::string::npos);
  EXPECT_EQ(rt.supervisor_writer(), 0u);
  EXPECT_FALSE(rt.on_supervisor_lost(77, true, s)) << "lost once, not twice";
}

TEST(SupervisorPolicy, FailsafeWithTwoControllersGoesToFailsafeAlpha) {
  LoopRuntime rt(loop("    supervisor: {on_liveliness_lost: failsafe, failsafe_alpha: 0.2}\n"));
  ASSERT_EQ(rt.on_tuning(tuning(1, 0.9), 0, 5), Outcome::applied);
  ASSERT_EQ(rt.on_measurement(measurement(1, 0), 0), Outcome::move);
  EXPECT_TRUE(rt.on_supervisor_lost(0, true, s)) << "no Tuning writer alive at all";
  EXPECT_EQ(rt.alpha(), 0.2);
  EXPECT_EQ(rt.requester(), "liveliness-policy");
  ASSERT_EQ(rt.on_measurement(measurement(2, s), s), Outcome::move);
  EXPECT_EQ(rt.move().alpha, 0.2);
  EXPECT_EQ(rt.state(), LoopState::running);
  // A new supervisor's order applies as usual.
  ASSERT_EQ(rt.on_tuning(tuning(2, 0.5), s, 6), Outcome::applied);
  EXPECT_EQ(rt.alpha(), 0.5);
}

TEST(SupervisorPolicy, FailsafeWithThreeControllersRunsTheFailsafeController) {
  LoopRuntime rt(loop("    supervisor: {on_liveliness_lost: failsafe}\n", three_controllers));
  ASSERT_EQ(rt.on_tuning(tuning(1, 0.4), 0, 9), Outcome::applied);
  EXPECT_TRUE(rt.on_supervisor_lost(9, false, s));
  const StatusSample& st = rt.status(s);
  EXPECT_EQ(st.alpha, 1.0) << "the fail-safe weight";
  EXPECT_EQ(st.alpha1, 0.0);
  EXPECT_EQ(st.controller_high, 2u);
  ASSERT_EQ(rt.on_measurement(measurement(1, s), s), Outcome::move);
  EXPECT_EQ(rt.move().alpha, 1.0);
}

TEST(SupervisorPolicy, HoldKeepsTheInputUntilANewTuningReleasesIt) {
  LoopRuntime rt(loop("    supervisor: {on_liveliness_lost: hold}\n"));
  ASSERT_EQ(rt.on_tuning(tuning(1, 0.3), 0, 4), Outcome::applied);
  ASSERT_EQ(rt.on_measurement(measurement(1, 0), 0), Outcome::move);
  EXPECT_TRUE(rt.on_supervisor_lost(4, false, s));
  EXPECT_EQ(rt.state(), LoopState::holding);
  ASSERT_EQ(rt.on_measurement(measurement(2, s), s), Outcome::move);
  EXPECT_EQ(rt.move().du[0], 0.0);
  EXPECT_EQ(rt.move().state, LoopState::holding);
  ASSERT_EQ(rt.on_tuning(tuning(2, 0.3), s, 8), Outcome::applied);
  ASSERT_EQ(rt.on_measurement(measurement(3, 2 * s), 2 * s), Outcome::move);
  EXPECT_EQ(rt.move().state, LoopState::running);
}

TEST(SupervisorPolicy, NoSupervisorNoEvent) {
  LoopRuntime rt(loop("    supervisor: {on_liveliness_lost: failsafe}\n"));
  EXPECT_FALSE(rt.on_supervisor_lost(3, true, s)) << "alpha from the configuration has no supervisor to lose";
  EXPECT_EQ(rt.alpha(), 0.0);
}

TEST(SupervisorPolicy, ConfigurationChecks) {
  auto error_of = [](const std::string& extra, const char* controllers = armpc::testing::siso_controllers_yaml) {
    try {
      loop(extra, controllers);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of("    supervisor: {on_liveliness_lost: panic}\n").find("supervisor.on_liveliness_lost"),
            std::string::npos);
  EXPECT_NE(error_of("    supervisor: {failsafe_alpha: 1.5}\n").find("supervisor.failsafe_alpha"), std::string::npos);
  EXPECT_NE(error_of("    supervisor: {failsafe_alpha: 0.5}\n", three_controllers).find("two controllers"),
            std::string::npos);
  const char* one = "    controllers:\n      - {id: only, prediction_horizon: 10, control_horizon: 1}\n";
  EXPECT_NE(error_of("    supervisor: {on_liveliness_lost: failsafe}\n", one).find("two or three controllers"),
            std::string::npos);
  EXPECT_EQ(error_of("    supervisor: {on_liveliness_lost: keep, failsafe_alpha: 0.0}\n"), "");
}
