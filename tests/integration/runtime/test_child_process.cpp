// The tests' child processes end with the test that started them, however the test ends: a
// failing ASSERT, an exception, or the test process killed (a ctest timeout sends SIGKILL).
// child_process_probe is such a failing test; it starts `sleep 300` through ChildProcess and
// writes its PID. This process is made a child subreaper, so a grandchild left behind by the
// probe is reparented here and its end (or its survival) can be seen with waitpid.
#include <gtest/gtest.h>

#include <sys/prctl.h>
#include <sys/wait.h>

#include <cerrno>
#include <csignal>
#include <fstream>
#include <thread>

#include "runtime_test_support.hpp"

using namespace armpc::testing;

namespace {

struct Ended {
  bool ended = false;
  int signal = 0;  // the signal that ended it, when it was reaped here (0: not known)
};

// Waits up to `bound` for `pid` to be gone: reaped here (it was reparented to this subreaper),
// or reaped by its own parent before (then it no longer exists). A survivor is killed and reaped
// afterwards, so that a failing check leaves nothing running.
Ended wait_until_gone(pid_t pid, std::chrono::milliseconds bound) {
  Ended e;
  const auto deadline = std::chrono::steady_clock::now() + bound;
  while (std::chrono::steady_clock::now() < deadline) {
    int st = 0;
    const pid_t r = waitpid(pid, &st, WNOHANG);
    if (r == pid) {
      e.ended = true;
      e.signal = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
      return e;
    }
    if (r == -1 && errno == ECHILD && kill(pid, 0) == -1 && errno == ESRCH) {
      e.ended = true;
      return e;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return e;
}

struct ProbeRun {
  int exit_status = -1;
  pid_t child = -1;
  std::string log;
  std::string after;  // the probe's next test: was the child gone when it ran?
};

ProbeRun run_probe(const std::string& mode) {
  EXPECT_EQ(prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  TempDir dir("child-process");
  const std::string pidfile = dir.file("child.pid");
  ProbeRun run;
  {
    ChildProcess probe(
        {"/usr/bin/env", "ARMPC_PROBE_MODE=" + mode, "ARMPC_PROBE_PIDFILE=" + pidfile, ARMPC_CHILD_PROCESS_PROBE_EXE},
        dir.file("probe.log"));
    run.exit_status = probe.wait(std::chrono::seconds(60));
    run.log = probe.log();
  }
  std::ifstream(pidfile) >> run.child;
  std::ifstream(pidfile + ".after") >> run.after;
  return run;
}

// A probe run that failed in its test body (mode assert or throw, printing `message`): its
// child was ended by the failed test's destructors, before the probe's next test ran.
void expect_the_failed_test_ended_its_child(const std::string& mode, const std::string& message) {
  const ProbeRun run = run_probe(mode);
  EXPECT_EQ(run.exit_status, 1) << run.log;
  EXPECT_NE(run.log.find(message), std::string::npos) << run.log;
  ASSERT_GT(run.child, 0) << "the probe wrote no PID\n" << run.log;
  EXPECT_TRUE(wait_until_gone(run.child, std::chrono::seconds(10)).ended)
      << "sleep " << run.child << " outlived the failed test";
  EXPECT_EQ(run.after, "gone") << "the failed test's destructors left its child running";
}

TEST(ChildProcesses, AFailingAssertionEndsTheTestsChildren) {
  expect_the_failed_test_ended_its_child("assert", "deliberate failure with a child running");
}

TEST(ChildProcesses, AnExceptionOutOfTheTestEndsItsChildren) {
  expect_the_failed_test_ended_its_child("throw", "deliberate exception with a child running");
}

TEST(ChildProcesses, AKilledTestTakesItsChildrenWithIt) {
  const ProbeRun run = run_probe("sigkill");
  EXPECT_EQ(run.exit_status, 128 + SIGKILL) << run.log;
  ASSERT_GT(run.child, 0) << "the probe wrote no PID\n" << run.log;
  // No destructor ran in the probe: the child dies of its parent-death signal and, orphaned,
  // is reaped here.
  const Ended e = wait_until_gone(run.child, std::chrono::seconds(10));
  EXPECT_TRUE(e.ended) << "sleep " << run.child << " outlived the killed test";
  EXPECT_EQ(e.signal, SIGKILL);
}

}  // namespace
