// Configuration errors (docs/testing.md, the fault suite): the real armpc-service on bad loops files exits with code 2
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
void expect_rejected(const std::string& tag, const std::string& text, const std::string& marker, const std::string& key,
                     const std::string& words = "") {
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

// The fault loops file with its model section replaced by `model`.
std::string with_model(const std::string& model) {
  std::string text = fault_loops_yaml();
  const auto from = text.find("    model:\n");
  text.replace(from, text.find("    controllers:") - from, model);
  return text;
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

// The controller may command u up to limits.u_max = 1.6; a measurement range that refuses a
// reported u above 1.5 would freeze the loop on the first saturated move.
TEST(ServiceConfigErrors, InputLimitsOutsideTheMeasurementRange) {
  const std::string text = fault_loops_yaml("    measurement_range: {u_applied_min: -2, u_applied_max: 1.5}\n");
  expect_rejected("cfg-urange", text, "measurement_range", "loops[0].measurement_range.u_applied_max",
                  "below limits.u_max = 1.6");
  const std::string low = fault_loops_yaml("    measurement_range: {u_applied_min: -1.5}\n");
  expect_rejected("cfg-urange-low", low, "measurement_range", "loops[0].measurement_range.u_applied_min",
                  "above limits.u_min = -1.6");
}

// 1e10 s does not fit int64 nanoseconds (it once became -9.2e9 s: every sample stale).
TEST(ServiceConfigErrors, DurationsBeyondWhatNanosecondsCarry) {
  const std::string text = replaced(fault_loops_yaml(), "max_sample_age: 1", "max_sample_age: 1e10");
  expect_rejected("cfg-age", text, "max_sample_age", "loops[0].timeouts.max_sample_age", "duration in seconds");
  const std::string ts_text = replaced(fault_loops_yaml(), "sample_time: 0.1", "sample_time: 1e300");
  expect_rejected("cfg-ts", ts_text, "sample_time", "loops[0].sample_time", "duration in seconds");
}

// Loop ids have one syntax: what the wire carries (63 characters) and nothing a file name, a
// shell or gnuplot would read as syntax. Such ids once passed --check-config.
TEST(ServiceConfigErrors, LoopIdsTheWireCannotCarry) {
  const std::string long_id = replaced(fault_loops_yaml(), "loop_id: f", "loop_id: " + std::string(64, 'f'));
  expect_rejected("cfg-id-long", long_id, "loop_id", "loops[0].loop_id", "the wire carries at most 63");
  const std::string control = replaced(fault_loops_yaml(), "loop_id: f", "loop_id: \"f\\x01g\"");
  expect_rejected("cfg-id-ctl", control, "loop_id", "loops[0].loop_id", "f\\x01g");
  const std::string quote = replaced(fault_loops_yaml(), "loop_id: f", "loop_id: \"f';system('id')\"");
  expect_rejected("cfg-id-quote", quote, "loop_id", "loops[0].loop_id", "only letters, digits");
}

// Documented limits, checked before anything is allocated: mu 1000 once took more than 300 s
// in --check-config, N2 = M = 20000 ended in std::bad_alloc after 2 GB, with no key named.
TEST(ServiceConfigErrors, SizesBeyondTheDocumentedLimits) {
  const auto started = std::chrono::steady_clock::now();
  expect_rejected("cfg-mu", replaced(fault_loops_yaml(), "mu: 10", "mu: 100000"), "mu: 100000", "loops[0].model.mu",
                  "[1, 200]");
  expect_rejected("cfg-n2",
                  replaced(fault_loops_yaml(), "prediction_horizon: 10, control_horizon: 1",
                           "prediction_horizon: 20000, control_horizon: 20000"),
                  "prediction_horizon: 20000", "loops[0].controllers[0].prediction_horizon", "[1, 500]");
  expect_rejected("cfg-m",
                  replaced(fault_loops_yaml(), "prediction_horizon: 10, control_horizon: 1",
                           "prediction_horizon: 400, control_horizon: 400"),
                  "control_horizon: 400", "loops[0].controllers[0].control_horizon", "[1, 50]");
  // Not a figure to meet: a hint that none of them did the work first.
  EXPECT_LT(std::chrono::steady_clock::now() - started, std::chrono::seconds(120));
}

// model_file: /dev/zero once read until std::bad_alloc.
TEST(ServiceConfigErrors, ModelFileThatIsADevice) {
  const std::string text = with_model("    model: {model_file: /dev/zero}\n");
  expect_rejected("cfg-dev", text, "model_file", "loops[0].model.model_file", "/dev/zero is not a regular file");
}

TEST(ServiceConfigErrors, ZeroGainModel) {
  const std::string text = with_model("    model:\n      markov: [[[0]], [[0]]]\n");
  expect_rejected("cfg-zero", text, "markov", "loops[0].model.markov", "zero-gain model");
}

// armpc-plant checks every option before it touches DDS: exit 2 naming the option. --samples 0
// once ran all samples, an unstable noise filter drove the output to -5e16.
TEST(PlantCommandLine, OptionsAndTheSimulationAreCheckedUpFront) {
  TempDir dir("plant-cli");
  const std::string sim = dir.write("sim.yaml", fault_simulation_yaml(50));
  const std::string unstable =
      dir.write("unstable.yaml", replaced(fault_simulation_yaml(50), "noise: [{output: 1, variance: 0.0001}]",
                                          "noise: [{output: 1, variance: 0.0001, den: [1, -1.01]}]"));
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases{
      {{"--loop", "f", "--simulation", sim, "--samples", "0"}, "--samples"},
      {{"--loop", "f", "--simulation", sim, "--samples", "-5"}, "--samples"},
      {{"--loop", "f;touch x", "--simulation", sim}, "--loop"},
      {{"--loop", "f", "--simulation", sim, "--requester", "a b"}, "--requester"},
      {{"--loop", "f", "--simulation", unstable}, "noise[0].den"},
  };
  int run = 0;
  for (const auto& [args, what] : cases) {
    std::vector<std::string> argv{ARMPC_PLANT_EXE};
    argv.insert(argv.end(), args.begin(), args.end());
    ChildProcess plant(argv, dir.file("plant-" + std::to_string(++run) + ".log"));
    EXPECT_EQ(plant.wait(std::chrono::seconds(30)), 2) << what << "\n" << plant.log();
    EXPECT_NE(plant.log().find(what), std::string::npos) << plant.log();
  }
}
