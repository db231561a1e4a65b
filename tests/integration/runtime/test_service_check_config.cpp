// armpc-service --check-config: the dry run the systemd unit (ExecStartPre) and a package
// install use. It designs and certifies exactly as a start does, and never touches DDS.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <utility>
#include <vector>
#include <string>

#include "runtime_test_support.hpp"

using namespace armpc::testing;

namespace {

#ifdef ARMPC_SERVICE_EXE
// Every test runs under a Cyclone configuration that cannot be loaded: any process that creates a participant with
// it fails, so a check that exits 0 under it has not gone near the network.
class ServiceCheckConfig : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* uri = std::getenv("CYCLONEDDS_URI");
    saved_ = uri ? uri : "";
    setenv("CYCLONEDDS_URI", "file:///nonexistent/armpc-check-config/cyclonedds.xml", 1);
  }
  void TearDown() override { setenv("CYCLONEDDS_URI", saved_.c_str(), 1); }
  std::string saved_;
};

// A bound for a hung process, not a speed check: the shipped files' certificates (SDPs, segment
// tests) took over 60 s on a machine loaded 13 deep.
int run(ChildProcess& p) { return p.wait(std::chrono::seconds(300)); }

// armpc-service --check-config on `text`, written to dir/<file>; its output in dir/<log>.
ChildProcess check_config(const TempDir& dir, const std::string& file, const std::string& text,
                          const std::string& log = "check.log") {
  return ChildProcess({ARMPC_SERVICE_EXE, "--check-config", "--config", dir.write(file, text)}, dir.file(log));
}

TEST_F(ServiceCheckConfig, ValidConfigurationExitsZeroNamingTheLoopsWithoutDds) {
  TempDir dir("check-config");
  const std::string text =
      armpc::testing::siso_loops_yaml("line1") +
      armpc::testing::siso_loops_yaml("line2", "    setpoint: 0.7\n").substr(std::string("loops:\n").size());
  const std::string file = dir.write("loops.yaml", text);
  ChildProcess check({ARMPC_SERVICE_EXE, "--check-config", "--config", file}, dir.file("check.log"));
  EXPECT_EQ(run(check), 0) << check.log();
  const std::string log = check.log();
  EXPECT_NE(log.find("configuration valid, 2 loop(s): line1 line2"), std::string::npos) << log;
  EXPECT_NE(log.find("certification not required"), std::string::npos) << log;
  EXPECT_NE(log.find("loop line1 (" + file + ":2): Ts 1 s, 1x1, 2 controller(s), alpha 0, setpoint [0],"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("loop line2 ("), std::string::npos) << log;
  EXPECT_NE(log.find("alpha 0, setpoint [0.7],"), std::string::npos) << log;

  // The same file without --check-config does go to DDS, and the unusable configuration stops it.
  ChildProcess start({ARMPC_SERVICE_EXE, "--config", file}, dir.file("start.log"));
  EXPECT_EQ(run(start), 1) << start.log();
}

TEST_F(ServiceCheckConfig, SyntaxErrorExitsTwoNamingLineAndKey) {
  TempDir dir("check-config-bad");
  std::string text = armpc::testing::siso_loops_yaml("siso");
  text.replace(text.find("sample_time: 1.0"), 16, "sample_time: -1.0");
  ChildProcess check = check_config(dir, "loops.yaml", text);
  EXPECT_EQ(run(check), 2) << check.log();
  const std::string log = check.log();
  EXPECT_NE(log.find("loops.yaml:3"), std::string::npos) << log;
  EXPECT_NE(log.find("sample_time"), std::string::npos) << log;
  EXPECT_EQ(log.find("configuration valid"), std::string::npos) << log;
}

TEST_F(ServiceCheckConfig, BlendWeakerThanRequiredExitsTwo) {
  // Without the SDP (sdp_max_states 0) the test pair is certified 'frozen' only (its norms are
  // above 1): blending it at alpha 0.5 on a loop that requires switching is a configuration error.
  TempDir dir("check-config-cert");
  std::string text = armpc::testing::siso_loops_yaml("strict", "    alpha: 0.5\n");
  text.replace(text.find("{require: false}"), 16, "{require: switching, sdp_max_states: 0}");
  ChildProcess check = check_config(dir, "loops.yaml", text);
  EXPECT_EQ(run(check), 2) << check.log();
  EXPECT_NE(check.log().find("certified 'frozen'"), std::string::npos) << check.log();
  EXPECT_NE(check.log().find("loops.yaml:2: alpha"), std::string::npos) << check.log();

  // At alpha 0 the pair is not blended: the same loop is valid, and the check prints the level.
  text.replace(text.find("alpha: 0.5"), 10, "alpha: 0.0");
  ChildProcess ok = check_config(dir, "loops0.yaml", text, "ok.log");
  EXPECT_EQ(run(ok), 0) << ok.log();
  EXPECT_NE(ok.log().find("certification required (switching); (0,1): frozen, rho "), std::string::npos) << ok.log();
  EXPECT_NE(ok.log().find("exact segment test"), std::string::npos) << ok.log();
  EXPECT_NE(ok.log().find("alpha rate limit"), std::string::npos) << ok.log();
}

// Every shipped service loops file (each file in deploy/examples and deploy/site with
// controllers) passes the check and prints each blended loop's level as docs/mathematics.md
// ("Stability certificates") states: the SISO pairs 'switching', the Wood-Berry 2x2 loops
// 'frozen' (the exact segment test on their rank-2 change), none of them 'none'.
TEST_F(ServiceCheckConfig, ShippedLoopsFilesCertifyAtTheDocumentedLevel) {
  TempDir dir("check-config-shipped");
  const char* source_dir = std::getenv("ARMPC_SOURCE_DIR");
  ASSERT_NE(source_dir, nullptr);
  const std::string source = source_dir;
  const std::string frozen = "certification required (frozen); (0,1): frozen, rho ";
  const std::map<std::string, std::vector<std::pair<std::string, std::string>>> files = {
      {"deploy/examples/loops.yaml",
       {{"thesis-siso", "certification required (switching); (0,1): switching, rho "},
        {"wood-berry", frozen},
        {"wood-berry", "surface (0,1,2): frozen, rho "}}},
      {"deploy/examples/demo-loops.yaml",
       {{"demo-siso", "certification required (frozen); (0,1): switching, rho "}, {"demo-2x2", frozen}}},
      {"deploy/examples/quickstart.yaml", {{"quickstart", "certification required (frozen); (0,1): switching, rho "}}},
      {"deploy/site/service-line1.yaml", {{"line1", "certification required (switching); (0,1): switching, rho "}}},
      {"deploy/site/service-line2.yaml", {{"line2", frozen}}},
  };
  // No shipped service file is left out of the table.
  for (const char* sub : {"deploy/examples", "deploy/site"})
    for (const auto& e : std::filesystem::directory_iterator(source + "/" + sub)) {
      if (e.path().extension() != ".yaml") continue;
      const std::string text = armpc::testing::read_text(e.path().string());
      EXPECT_EQ(text.find("require: false"), std::string::npos) << e.path();
      EXPECT_EQ(text.find("require: none"), std::string::npos) << e.path();
      if (text.find("loops:") == std::string::npos || text.find("controllers:") == std::string::npos) continue;
      EXPECT_EQ(files.count(std::string(sub) + "/" + e.path().filename().string()), 1u)
          << e.path() << " is not checked";
    }
  int i = 0;
  for (const auto& [file, loops] : files) {
    const std::string log_name = "check" + std::to_string(i++) + ".log";
    ChildProcess check({ARMPC_SERVICE_EXE, "--check-config", "--config", source + "/" + file}, dir.file(log_name));
    ASSERT_EQ(run(check), 0) << file << "\n" << check.log();
    const std::string log = check.log();
    for (const auto& [loop, level] : loops) {
      const auto at = log.find("loop " + loop + " (");
      ASSERT_NE(at, std::string::npos) << file << ": " << loop << "\n" << log;
      const std::string line = log.substr(at, log.find('\n', at) - at);
      EXPECT_NE(line.find(level), std::string::npos) << file << ": " << line;
      EXPECT_EQ(line.find(": none"), std::string::npos) << file << ": " << line;
    }
  }
}

TEST_F(ServiceCheckConfig, OneControllerHasNothingToCertify) {
  TempDir dir("check-config-one");
  std::string text = armpc::testing::siso_loops_yaml("single");
  const std::string two = "      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n";
  text.erase(text.find(two), two.size());
  ChildProcess check = check_config(dir, "loops.yaml", text);
  EXPECT_EQ(run(check), 0) << check.log();
  EXPECT_NE(check.log().find("nothing to certify (one controller)"), std::string::npos) << check.log();
  EXPECT_EQ(check.log().find("(0,0)"), std::string::npos) << check.log();
}

TEST_F(ServiceCheckConfig, StandbyAnswerWaitMustEndWithinTheSamplingInterval) {
  // A standby (rank 1) waits 2 answer slots: 2 x 400 ms fits Ts = 1 s, 2 x 600 ms does not.
  TempDir dir("check-config-standby");
  const std::string file = dir.write("loops.yaml", armpc::testing::siso_loops_yaml("siso"));
  ChildProcess fits(
      {ARMPC_SERVICE_EXE, "--check-config", "--config", file, "--role", "standby", "--answer-slot-ms", "400"},
      dir.file("fits.log"));
  EXPECT_EQ(run(fits), 0) << fits.log();
  ChildProcess late(
      {ARMPC_SERVICE_EXE, "--check-config", "--config", file, "--role", "standby", "--answer-slot-ms", "600"},
      dir.file("late.log"));
  EXPECT_EQ(run(late), 2) << late.log();
  EXPECT_NE(late.log().find("not less than the sampling interval"), std::string::npos) << late.log();
}

TEST_F(ServiceCheckConfig, MissingFileExitsTwo) {
  TempDir dir("check-config-missing");
  ChildProcess check({ARMPC_SERVICE_EXE, "--check-config", "--config", dir.file("nope.yaml")}, dir.file("check.log"));
  EXPECT_EQ(run(check), 2) << check.log();
  EXPECT_NE(check.log().find("nope.yaml"), std::string::npos) << check.log();
}
#endif

}  // namespace
