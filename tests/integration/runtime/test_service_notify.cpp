// armpc-service under a systemd-like supervisor: the test binds the notify socket (a unix
// datagram socket, as systemd does for Type=notify), passes it in NOTIFY_SOCKET with a watchdog
// interval in WATCHDOG_USEC, and reads what arrives: READY=1 once, after which a measurement
// is answered; WATCHDOG=1 about every half interval; STOPPING=1 on SIGTERM. A configuration
// error exits 2 without READY.
#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <cstdlib>
#include <cstring>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"
#include "wire_peer.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

// The receiving end of sd_notify(3): one datagram per notification.
class NotifySocket {
 public:
  explicit NotifySocket(const std::string& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("socket(AF_UNIX) failed");
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.size() >= sizeof addr.sun_path) throw std::runtime_error("socket path too long: " + path);
    std::strcpy(addr.sun_path, path.c_str());
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0)
      throw std::runtime_error("bind " + path + ": " + std::strerror(errno));
  }
  ~NotifySocket() { ::close(fd_); }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  // The next notification within `timeout`, or "" when none came.
  std::string next(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return "";
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : "";
  }
  // Reads notifications until one contains `what`; every one read is appended to `seen`.
  bool wait_for(const std::string& what, std::vector<std::string>& seen, std::chrono::milliseconds bound) {
    const auto deadline = std::chrono::steady_clock::now() + bound;
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string m = next(std::chrono::milliseconds(100));
      if (m.empty()) continue;
      seen.push_back(m);
      if (m.find(what) != std::string::npos) return true;
    }
    return false;
  }

 private:
  std::string path_;
  int fd_ = -1;
};

// What systemd puts in a Type=notify service's environment, set only while the child forks
// (it inherits the environment).
struct NotifyEnvironment {
  NotifyEnvironment(const std::string& socket, const char* watchdog_usec) {
    ::setenv("NOTIFY_SOCKET", socket.c_str(), 1);
    ::setenv("WATCHDOG_USEC", watchdog_usec, 1);
  }
  ~NotifyEnvironment() {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
  }
};

ChildProcess start_notified(const std::vector<std::string>& argv, const std::string& log, const std::string& socket,
                            const char* watchdog_usec) {
  const NotifyEnvironment env(socket, watchdog_usec);
  return ChildProcess(argv, log);
}

}  // namespace

TEST(ServiceNotify, ReadyWhenAnsweringThenWatchdogPingsThenStopping) {
  TempDir dir("svc-notify");
  NotifySocket notify(dir.file("notify"));
  const std::string loop = "notified";
  const std::string config = dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop));
  ChildProcess service = start_notified({ARMPC_SERVICE_EXE, "--config", config, "--status-period-ms", "200"},
                                        dir.file("service.log"), dir.file("notify"), "400000");
  std::vector<std::string> seen;
  ASSERT_TRUE(notify.wait_for("READY=1", seen, std::chrono::seconds(60))) << service.log();
  EXPECT_EQ(seen.size(), 1u) << "nothing before READY=1: " << seen.front();

  // Ready means answering: a measurement now gets its Move.
  WirePeer plant(dds::move_qos(std::chrono::seconds(1)));
  ASSERT_TRUE(plant.matched()) << service.log();
  EXPECT_TRUE(plant.step(loop, 1, 0.0, 0.0)) << service.log();

  // WATCHDOG_USEC 400 ms: a ping about every 200 ms. Three within 3 s, and no second READY.
  seen.clear();
  int pings = 0;
  for (int i = 0; i < 3; ++i) pings += notify.wait_for("WATCHDOG=1", seen, std::chrono::seconds(3)) ? 1 : 0;
  EXPECT_EQ(pings, 3) << service.log();
  for (const auto& s : seen) EXPECT_EQ(s.find("READY=1"), std::string::npos) << s;

  ::kill(service.pid(), SIGTERM);
  EXPECT_TRUE(notify.wait_for("STOPPING=1", seen, std::chrono::seconds(10))) << service.log();
  EXPECT_EQ(service.wait(std::chrono::seconds(10)), 0) << service.log();
}

TEST(ServiceNotify, AConfigurationErrorExitsTwoWithoutReady) {
  TempDir dir("svc-notify-bad");
  NotifySocket notify(dir.file("notify"));
  const std::string config = dir.write("loops.yaml", "loops:\n  - loop_id: bad\n    sample_time: -1\n");
  ChildProcess service =
      start_notified({ARMPC_SERVICE_EXE, "--config", config}, dir.file("service.log"), dir.file("notify"), "400000");
  EXPECT_EQ(service.wait(std::chrono::seconds(30)), 2) << service.log();
  EXPECT_EQ(notify.next(std::chrono::milliseconds(200)), "");
}
