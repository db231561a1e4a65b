// Configuration errors (issue 6): the real armpc-service on bad loops files exits with code 2
// and a message that names the file, the line and the key, before it touches DDS.
#include "fault_test_support.hpp"

using namespace armpc;
using namespace armpc::fault_testing;

namespace {

// 1-based line of the first line containing `marker`.
int line_of(const std::string& text, const std::string& marker) {
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n)
    if (line.find(marker) != std::string::npos) return n;
  ADD_FAILURE() << "marker " << marker << " not in the file";
  return 0;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  if (p != std::string::npos) text.replace(p, from.size(), to);
  return text;
}

// Runs the service on `text`; expects exit 2 and "<file>:<line>: <key>" in its message.
void expect_rejected(const std::string& tag, const std::string& text, const std::string& marker,
                     const std::string& key, const std::string& words = "") {
  TempDir dir(tag);
  const std::string file = dir.write("loops.yaml", text);
  ChildProcess service(service_args(file), dir.file("service.log"));
  const int rc = service.wait(std::chrono::seconds(60));
  const std::string log = service.log();
  EXPECT_EQ(rc, 2) << log;
  const std::string where = file + ":" + std::to_string(line_of(text, marker)) + ": " + key;
  EXPECT_NE(log.find(where), std::string::npos) << "expected '" << where << "' in:\n" << log;
  if (!words.empty()) {
    EXPECT_NE(log.find(words), std::string::npos) << log;
  }
  EXPECT_EQ(log.find("ready"), std::string::npos) << "the service must not start";
}

}  // namespace

TEST(ServiceConfigErrors, UnknownKey) {
  const std::string text = replaced(fault_loops_yaml(), "    timeouts:", "    sample_tme: 0.1\n    timeouts:");
  expect_rejected("cfg-unknown", text, "sample_tme", "loops[0].sample_tme", "unknown key");
}

TEST(ServiceConfigErrors, UnknownKeyInTheSupervisorSection) {
  const std::string text = fault_loops_yaml("    supervisor: {on_liveliness_lost: keep, grace: 3}\n");
  expect_rejected("cfg-unknown-sv", text, "grace", "loops[0].supervisor.grace", "unknown key");
}

TEST(ServiceConfigErrors, WrongType) {
  const std::string text = replaced(fault_loops_yaml(), "sample_time: 0.1", "sample_time: fast");
  expect_rejected("cfg-type", text, "sample_time: fast", "loops[0].sample_time");
}

TEST(ServiceConfigErrors, WrongTypeOfThePolicy) {
  const std::string text = fault_loops_yaml("    supervisor:\n      on_liveliness_lost: explode\n");
  expect_rejected("cfg-policy", text, "explode", "loops[0].supervisor.on_liveliness_lost", "keep");
}

TEST(ServiceConfigErrors, InconsistentDimensions) {
  // Two move weights for a one-input plant.
  const std::string text = replaced(fault_loops_yaml(), "control_horizon: 1, move_weight: [1.0]",
                                    "control_horizon: 1, move_weight: [1.0, 2.0]");
  expect_rejected("cfg-dims", text, "move_weight: [1.0, 2.0]", "loops[0].controllers[0].move_weight", "nu = 1");
}

TEST(ServiceConfigErrors, InconsistentLimitDimensions) {
  const std::string text = replaced(fault_loops_yaml(), "limits: {du_min: -0.15,", "limits: {du_min: [-0.15, -0.1],");
  expect_rejected("cfg-limits", text, "limits:", "loops[0].limits.du_min", "nu = 1");
}

TEST(ServiceConfigErrors, BlendWeakerThanTheRequiredCertificate) {
  // Without the SDP (sdp_max_states 0) the fault loop's pair is certified 'frozen' only (its
  // induced norms are above 1); a blend of it on a loop that requires 'switching' is refused at
  // start-up. The message names the loop's line and the key alpha.
  std::string text = replaced(fault_loops_yaml(), "certification: {require: false}",
                              "certification: {require: switching, sdp_max_states: 0}");
  text = replaced(text, "    timeouts:", "    alpha: 0.5\n    timeouts:");
  expect_rejected("cfg-cert", text, "loop_id: f", "alpha", "certified 'frozen'");
}
