// armpc-service under systemd (Type=notify, WatchdogSec=): sd_notify(3) from a thread of its own.
//
// READY=1 once every worker has entered its loop (its readers and writers exist and it has
// published its loops' first Status), so each loop can answer its first sample; then, when the
// unit sets WatchdogSec=, WATCHDOG=1 every half watchdog interval while every worker has woken
// within that half interval. A hung worker stops the pings and systemd restarts the service
// (its loops hold meanwhile, and the restart is bumpless). STOPPING=1 when the object goes.
// Without NOTIFY_SOCKET (not started by systemd) it does nothing.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "runtime/service.hpp"

namespace armpc::runtime {

class SystemdNotifier {
 public:
  /// Starts the notifying thread when systemd waits for a notification. The service must
  /// outlive the notifier.
  explicit SystemdNotifier(const Service& service);
  ~SystemdNotifier();
  SystemdNotifier(const SystemdNotifier&) = delete;
  SystemdNotifier& operator=(const SystemdNotifier&) = delete;

 private:
  void run();
  // Waits for `d` or stop; true when stopped.
  bool stopped_within(std::chrono::microseconds d);

  const Service& service_;
  std::chrono::microseconds watchdog_{0};  // 0: no watchdog
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace armpc::runtime
