// Helpers of the runtime and client integration tests: child processes that are always ended
// by their PID (RAII), temporary directories, the test loops, and waiting for conditions.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace armpc::testing {

template <class Predicate>
bool eventually(Predicate&& pred, std::chrono::milliseconds bound = std::chrono::milliseconds(20000)) {
  const auto deadline = std::chrono::steady_clock::now() + bound;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= deadline) return pred();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

// A directory removed with everything in it when the object goes.
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    std::string pattern = (std::filesystem::temp_directory_path() / ("armpc-" + tag + "-XXXXXX")).string();
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed");
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name)) << text;
    return file(name);
  }

 private:
  std::filesystem::path path_;
};

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A child process (inheriting the environment: CYCLONEDDS_URI and ARMPC_DDS_DOMAIN come from
// ctest) with stdout and stderr in a log file. The destructor ends it by its PID: SIGTERM, then
// SIGKILL if it has not exited within the grace period. A test that is itself killed (a ctest
// timeout sends SIGKILL: no destructor runs) takes its children with it (PR_SET_PDEATHSIG):
// an orphaned service would otherwise go on answering in the test's DDS domain and disturb
// the next test run there.
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, std::string log_path) : log_(std::move(log_path)) {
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

#ifdef ARMPC_SERVICE_EXE
// armpc-service on the loops file `loops_yaml` (written to dir/loops.yaml), publishing Status
// every `status_period_ms`, its output in dir/service.log.
inline ChildProcess start_service(const TempDir& dir, const std::string& loops_yaml, int status_period_ms = 200) {
  return ChildProcess({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops_yaml), "--status-period-ms",
                       std::to_string(status_period_ms)},
                      dir.file("service.log"));
}
#endif

// The thesis SISO example (8.78): 1/((s+1)(3s+1)(5s+1)), Ts = 1, ZOH, as a loop's model: mu 10
// Markov blocks and an ARX residual of order `n` (a number, or auto: the plant's order).
inline std::string thesis_siso_model_yaml(const std::string& n) {
  return "\n    model:\n      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 10\n      n: " + n + "\n";
}
// The thesis example with n auto, and two controllers.
inline const std::string siso_model_yaml = thesis_siso_model_yaml("auto");
inline const char* siso_controllers_yaml = R"(
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}
)";

// The Wood-Berry column (2x2, Ts = 1, ZOH; DC gains 12.8, -18.9 / 6.6, -19.4) as a loop's model.
inline const char* wood_berry_model_yaml = R"(
    model:
      transfer_function:
        - - {num_s: [12.8], den_s: [16.7, 1], delay: 1}
          - {num_s: [-18.9], den_s: [21.0, 1], delay: 3}
        - - {num_s: [6.6], den_s: [10.9, 1], delay: 7}
          - {num_s: [-19.4], den_s: [14.4, 1], delay: 3}
      mu: 26
      n: auto
)";

// A loops file with the SISO loop `id` (and more text appended to the loop mapping).
inline std::string siso_loops_yaml(const std::string& id, const std::string& extra = "") {
  return std::string("loops:\n  - loop_id: ") + id + "\n    sample_time: 1.0\n" + siso_model_yaml +
         siso_controllers_yaml +
         "    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}\n"
         "    certification: {require: false}\n" +
         extra;
}

}  // namespace armpc::testing
