// A child process of a test, always ended by its PID: the programs under test (armpc-service,
// armpc-plant, the clients), helper peers and the browser of the operator page's test.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "temp_dir.hpp"

namespace armpc::testing {

// A child process (inheriting the environment: CYCLONEDDS_URI and ARMPC_DDS_DOMAIN come from
// ctest) with stdout and stderr in a log file. The destructor ends it by its PID: SIGTERM, then
// SIGKILL if it has not exited within the grace period. A test that is itself killed (a ctest
// timeout sends SIGKILL: no destructor runs) takes its children with it (PR_SET_PDEATHSIG):
// an orphaned service would otherwise go on answering in the test's DDS domain and disturb
// the next test run there. `in_child`, when given, runs in the child just before the program is
// executed (e.g. to put pipes on the descriptors the program expects); it may only make system
// calls, and a failure in it ends the child with `_exit`.
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, std::string log_path, const std::function<void()>& in_child = {})
      : log_(std::move(log_path)) {
    const pid_t parent = getpid();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      // The death signal follows the forking thread: ChildProcess lives on the test's thread.
      if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || getppid() != parent) _exit(126);
      const int fd = open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
        close(fd);
      }
      if (in_child) in_child();
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~ChildProcess() { stop(); }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  const std::string& log_path() const { return log_; }
  std::string log() const { return read_text(log_); }

  // Exit code (or 128 + signal), or -1 when still running after `timeout`.
  int wait(std::chrono::milliseconds timeout) {
    if (exited_) return status_;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      int st = 0;
      const pid_t r = waitpid(pid_, &st, WNOHANG);
      if (r == pid_) {
        exited_ = true;
        status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        return status_;
      }
      if (std::chrono::steady_clock::now() >= deadline) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  bool running() { return wait(std::chrono::milliseconds(0)) == -1; }

  // SIGTERM and wait; SIGKILL after the grace period. Returns the exit status.
  int stop(std::chrono::milliseconds grace = std::chrono::milliseconds(10000)) {
    if (pid_ <= 0 || exited_) return status_;
    kill(pid_, SIGTERM);
    int rc = wait(grace);
    if (rc == -1) {
      kill(pid_, SIGKILL);
      rc = wait(std::chrono::milliseconds(10000));
    }
    return rc;
  }

 private:
  pid_t pid_ = -1;
  std::string log_;
  bool exited_ = false;
  int status_ = -1;
};

}  // namespace armpc::testing
