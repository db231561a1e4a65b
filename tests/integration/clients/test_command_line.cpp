// The command line of every installed program: --version prints CMake's project version and
// exits 0; an unknown option, a bad value, a missing required option or an extra argument is
// exit 2 (never CLI11's own 105/106/109, which systemd's RestartPreventExitStatus=2 would not
// stop), with the message on stderr. `armpc-monitor plot --out DIR` with a missing DIR is one.
#include <gtest/gtest.h>

#include "runtime_test_support.hpp"

using namespace armpc::testing;

namespace {

struct Program {
  const char* name;
  const char* exe;
  std::vector<std::string> valid_prefix;  // a subcommand, where the program needs one
  std::vector<std::string> bad_value;     // an option with a value its check refuses
};

const std::vector<Program>& programs() {
  static const std::vector<Program> all = {
      {"armpc-service", ARMPC_SERVICE_EXE, {}, {"--domain", "999"}},
      {"armpc-plant", ARMPC_PLANT_EXE, {}, {"--domain", "999"}},
      {"armpc", ARMPC_CLI_EXE, {"analyze"}, {"--lqg-points", "1"}},
      {"armpc-supervisor", ARMPC_SUPERVISOR_EXE, {"set"}, {"--domain", "999"}},
      {"armpc-monitor", ARMPC_MONITOR_EXE, {"watch"}, {"--domain", "999"}},
  };
  return all;
}

int run(const std::string& exe, const std::vector<std::string>& args, const TempDir& dir, std::string& output) {
  std::vector<std::string> argv{exe};
  argv.insert(argv.end(), args.begin(), args.end());
  ChildProcess p(argv, dir.file("out.log"));
  const int rc = p.wait(std::chrono::seconds(30));
  output = p.log();
  return rc;
}

}  // namespace

TEST(CommandLine, EveryProgramPrintsTheProjectVersion) {
  TempDir dir("cli-version");
  for (const auto& p : programs()) {
    std::string out;
    EXPECT_EQ(run(p.exe, {"--version"}, dir, out), 0) << p.name << ": " << out;
    EXPECT_EQ(out, std::string(p.name) + " " + ARMPC_PROJECT_VERSION + "\n") << p.name;
  }
}

TEST(CommandLine, EveryErrorIsExitTwoWithAMessage) {
  TempDir dir("cli-errors");
  for (const auto& p : programs()) {
    auto with = [&](std::vector<std::string> tail) {
      std::vector<std::string> args = p.valid_prefix;
      args.insert(args.end(), tail.begin(), tail.end());
      return args;
    };
    const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
        {"unknown option", with({"--no-such-option"})},
        {"bad value", with(p.bad_value)},
        {"extra argument", with({"stray", "words", "left", "over"})},
    };
    for (const auto& [what, args] : cases) {
      std::string out;
      EXPECT_EQ(run(p.exe, args, dir, out), 2) << p.name << " " << what << ": " << out;
      EXPECT_FALSE(out.empty()) << p.name << " " << what << ": no message";
    }
    std::string out;
    EXPECT_EQ(run(p.exe, {"--help"}, dir, out), 0) << p.name << ": " << out;
  }
}

TEST(CommandLine, MonitorPlotIntoAMissingDirectoryIsAnError) {
  TempDir dir("cli-plot");
  const std::string csv = dir.write("rec.csv", "time_s,loop,state,alpha\n0,a,running,0\n");
  const std::string missing = dir.file("no-such-dir");
  std::string out;
  EXPECT_EQ(run(ARMPC_MONITOR_EXE, {"plot", csv, "--out", missing}, dir, out), 2) << out;
  EXPECT_NE(out.find("no-such-dir"), std::string::npos) << out;
  EXPECT_EQ(out.find("PNG"), std::string::npos) << "no image bytes on the terminal";
  EXPECT_FALSE(std::filesystem::exists(missing));
}

// A simulation file whose controller cannot be designed: every offline command that designs it
// (simulate, analyze, tune) refuses it as a configuration error at the file's controllers line,
// exit 2, before any output of its own work.
TEST(CommandLine, AnUndesignableControllerIsAnErrorAtItsLineInEveryOfflineCommand) {
  TempDir dir("cli-design");
  const std::string file = dir.write("bad.yaml",
                                     "sample_time: 1\n"
                                     "samples: 50\n"
                                     "plant:\n"
                                     "  transfer_function:\n"
                                     "    - [{num: [0, 1], den: [1, -0.5]}]\n"
                                     "model:\n"
                                     "  transfer_function: same_as_plant\n"
                                     "  mu: 5\n"
                                     "  n: auto\n"
                                     "controllers:\n"
                                     "  - {id: c0, prediction_horizon: 10, control_horizon: 2, move_weight: 0, "
                                     "output_weight: 0}\n");
  const std::vector<std::vector<std::string>> commands = {
      {"simulate", file},
      {"analyze", file, "--lqg-points", "3"},
      {"tune", file, "--parameter", "lambda", "--target", "min-cost"}};
  for (const auto& args : commands) {
    std::string out;
    EXPECT_EQ(run(ARMPC_CLI_EXE, args, dir, out), 2) << args[0] << ": " << out;
    EXPECT_NE(out.find("bad.yaml:11: controllers: the controller design failed"), std::string::npos)
        << args[0] << ": " << out;
  }
}
