#include "runtime/systemd_notifier.hpp"

#include <systemd/sd-daemon.h>

#include <spdlog/spdlog.h>

#include <cstdint>
#include <cstdlib>

#include "dds/entity.hpp"

namespace armpc::runtime {

SystemdNotifier::SystemdNotifier(const Service& service) : service_(service) {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  if (socket == nullptr || *socket == '\0') return;
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_ = std::chrono::microseconds(usec);
  thread_ = std::thread([this] { run(); });
}

SystemdNotifier::~SystemdNotifier() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
  sd_notify(0, "STOPPING=1");
}

bool SystemdNotifier::stopped_within(std::chrono::microseconds d) {
  std::unique_lock<std::mutex> lock(mutex_);
  return wake_.wait_for(lock, d, [this] { return stop_; });
}

void SystemdNotifier::run() {
  while (service_.oldest_worker_wake_ns() == 0)
    if (stopped_within(std::chrono::milliseconds(5))) return;
  sd_notifyf(0, "READY=1\nSTATUS=%zu worker(s) answering", service_.workers());
  spdlog::info("systemd: READY=1 sent{}",
               watchdog_.count() > 0 ? " (watchdog pings every " + std::to_string(watchdog_.count() / 2000) + " ms)"
                                     : std::string());
  if (watchdog_.count() == 0) return;
  const std::chrono::microseconds half = watchdog_ / 2;
  const std::int64_t half_ns = std::chrono::nanoseconds(half).count();
  bool quiet = false;  // the warning once per hang, not once per ping
  while (!stopped_within(half)) {
    const std::int64_t behind_ns = dds::now_ns() - service_.oldest_worker_wake_ns();
    if (behind_ns < half_ns) {
      sd_notify(0, "WATCHDOG=1");
      quiet = false;
    } else if (!quiet) {
      spdlog::error("systemd: a worker has not woken for {:.3f} s: no watchdog ping (systemd restarts the service)",
                    static_cast<double>(behind_ns) * 1e-9);
      quiet = true;
    }
  }
}

}  // namespace armpc::runtime
