// A test that fails, run by test_child_process.cpp as a separate process (never by ctest): it
// starts a long-running child through ChildProcess, writes the child's PID to
// $ARMPC_PROBE_PIDFILE, and then ends the way $ARMPC_PROBE_MODE says:
//   assert   a failing ASSERT (the test body returns: destructors run)
//   throw    an exception out of the test body (gtest catches it: destructors run)
//   sigkill  the test process is killed, as by a ctest timeout (no destructor runs)
// After a failed test the next one writes to $ARMPC_PROBE_PIDFILE.after whether the child was
// still there: the failed test's destructors, not the probe's exit, must have ended it.
#include <gtest/gtest.h>

#include <signal.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>

#include "runtime_test_support.hpp"

namespace {

std::string env_or_empty(const char* name) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : std::string();
}

TEST(Probe, StartsAChildAndThenFails) {
  const std::string mode = env_or_empty("ARMPC_PROBE_MODE");
  const std::string pidfile = env_or_empty("ARMPC_PROBE_PIDFILE");
  ASSERT_FALSE(pidfile.empty()) << "run by test_child_process.cpp only";
  armpc::testing::ChildProcess child({"/bin/sleep", "300"}, pidfile + ".log");
  // Wait for the exec: only then is the child's parent-death signal surely armed (a child whose
  // parent died before that exits 126 on its own, which would test nothing).
  const std::string comm = "/proc/" + std::to_string(child.pid()) + "/comm";
  ASSERT_TRUE(armpc::testing::eventually([&] { return armpc::testing::read_text(comm) == "sleep\n"; }))
      << "the child never became sleep";
  {
    std::ofstream out(pidfile + ".tmp");
    out << child.pid() << "\n";
  }
  std::rename((pidfile + ".tmp").c_str(), pidfile.c_str());  // the reader sees the whole PID
  if (mode == "assert") {
    ASSERT_TRUE(false) << "deliberate failure with a child running";
  }
  if (mode == "throw") throw std::runtime_error("deliberate exception with a child running");
  if (mode == "sigkill") std::raise(SIGKILL);
  FAIL() << "unknown ARMPC_PROBE_MODE '" << mode << "'";
}

TEST(Probe, TheFailedTestsChildIsGone) {
  const std::string pidfile = env_or_empty("ARMPC_PROBE_PIDFILE");
  ASSERT_FALSE(pidfile.empty()) << "run by test_child_process.cpp only";
  pid_t child = -1;
  std::ifstream(pidfile) >> child;
  ASSERT_GT(child, 0);
  const bool gone = kill(child, 0) == -1 && errno == ESRCH;
  std::ofstream(pidfile + ".after") << (gone ? "gone" : "alive") << "\n";
  EXPECT_TRUE(gone);
}

}  // namespace
