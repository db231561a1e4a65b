// armpc-supervisor: steers loops by publishing Tuning (transient-local, last by seq wins) and
// checks the service's Status to see that each order was applied.
//
//   armpc-supervisor set --loop ID --alpha A [--low 0 --high 1] [--hold] [--wait S]
//   armpc-supervisor schedule FILE     (FILE: entries: [{at: seconds, loop: ID, alpha: A, hold: false}])
//   common: [--requester NAME] [--domain N] [--log-level info]
//
// The seq of each Tuning is above the highest already on the topic for that loop (read from
// the transient-local history first) and never behind the clock in microseconds, so a
// restarted or second supervisor is not ignored as "older" (the service applies the last by seq). Exit codes: 0 applied, 4 rejected by the service (reason printed), 1 no
// acknowledgement within --wait, 2 bad arguments or schedule file.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <map>
#include <thread>

#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

using namespace armpc;

namespace {

struct Order {
  double at = 0.0;  // seconds after start (schedule)
  std::string loop;
  double alpha = 0.0;
  std::uint32_t low = 0, high = 1;
  bool hold = false;
};

std::uint64_t rejected_total(const StatusCounters& c) {
  const auto& r = c.rejected;
  return r.dimension + r.nonfinite + r.duplicate + r.reordered + r.stale + r.unknown_loop + r.bad_alpha +
         r.bad_controller + r.bad_quality + r.not_permitted;
}

class Supervisor {
 public:
  Supervisor(int domain, std::string requester, double wait)
      : participant_(domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(domain)),
        requester_(std::move(requester)),
        wait_(wait) {}

  // 0 applied, 4 rejected, 1 not acknowledged.
  int send(const Order& o) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(wait_ * 1e9);
    // Current Status of the loop (transient-local), so the acknowledgement is recognised.
    while (!poll(o.loop) && dds::now_ns() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!status_.count(o.loop)) {
      spdlog::error("loop {}: no Status from a service within {} s", o.loop, wait_);
      return 1;
    }
    history_.reader().wait_for_historical_data(std::chrono::seconds(1));
    history_.take_each([&](const TuningSample& t, const dds_sample_info_t&) {
      seq_[t.loop_id] = std::max(seq_[t.loop_id], t.seq);
    });
    const StatusSample before = status_[o.loop];
    TuningSample t;
    t.loop_id = o.loop;
    // Last by seq wins: the seq continues from the topic's history and never falls behind the
    // clock (microseconds), so a restarted supervisor is not taken for an older one.
    seq_[o.loop] = std::max<std::uint64_t>(seq_[o.loop] + 1, static_cast<std::uint64_t>(dds::now_ns() / 1000));
    t.seq = seq_[o.loop];
    t.source_stamp_ns = dds::now_ns();
    t.requester = requester_;
    t.alpha = o.alpha;
    t.controller_low = o.low;
    t.controller_high = o.high;
    t.hold = o.hold;
    writer_.write(t);
    while (dds::now_ns() < deadline) {
      poll(o.loop);
      const StatusSample& s = status_[o.loop];
      if (s.counters.tunings_applied > before.counters.tunings_applied && s.alpha == o.alpha) {
        spdlog::info("loop {}: tuning seq {} applied: alpha {}{} (state {})", o.loop, t.seq, s.alpha, o.hold ? " hold" : "",
                     to_string(s.state));
        return 0;
      }
      if (rejected_total(s.counters) > rejected_total(before.counters) && s.last_reject_seq == t.seq) {
        spdlog::error("loop {}: tuning seq {} rejected ({}): {}", o.loop, t.seq, to_string(s.last_reject_reason),
                      s.last_error);
        return 4;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    spdlog::error("loop {}: tuning seq {} not acknowledged within {} s", o.loop, t.seq, wait_);
    return 1;
  }

 private:
  bool poll(const std::string& loop) {
    statuses_.take_each([&](const StatusSample& s, const dds_sample_info_t&) { status_[s.loop_id] = s; });
    return status_.count(loop) > 0;
  }

  dds::Participant participant_;
  // Only the topics it uses: under DDS Security a participant may create only topics its
  // permissions name (deploy/security/make-pki.sh).
  dds::Topic<armpc_Tuning> tuning_topic_{participant_};
  dds::Topic<armpc_Status> status_topic_{participant_};
  dds::SampleWriter<TuningSample> writer_{participant_, tuning_topic_, dds::tuning_qos()};
  dds::SampleReader<TuningSample> history_{participant_, tuning_topic_, dds::tuning_qos()};
  dds::SampleReader<StatusSample> statuses_{participant_, status_topic_, dds::status_qos(std::chrono::seconds(3))};
  std::string requester_;
  double wait_;
  std::map<std::string, StatusSample> status_;
  std::map<std::string, std::uint64_t> seq_;
};

std::vector<Order> read_schedule(const std::string& path) {
  const auto root = config::ConfigNode::load_file(path);
  root.expect_keys({"entries"});
  const auto list = root.required("entries");
  list.expect_sequence();
  std::vector<Order> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const auto e = list.at(i);
    e.expect_keys({"at", "loop", "alpha", "low", "high", "hold"});
    Order o;
    o.at = e.required("at").as_double_in(0.0, 1e7);
    o.loop = e.required("loop").as_string();
    o.alpha = e.required("alpha").as_double_in(0.0, 1.0);
    if (e.has("low")) o.low = static_cast<std::uint32_t>(e["low"].as_int(0, 2));
    if (e.has("high")) o.high = static_cast<std::uint32_t>(e["high"].as_int(0, 2));
    if (e.has("hold")) o.hold = e["hold"].as_bool();
    if (!out.empty() && o.at < out.back().at) e["at"].fail("entries must be in time order");
    out.push_back(o);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"armpc-supervisor: set or schedule alpha of armpc loops"};
  std::string requester = "armpc-supervisor", log_level = "info";
  int domain = -1;
  double wait = 10.0;
  app.add_option("--requester", requester, "name logged by the service with each change");
  app.add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--wait", wait, "seconds to wait for the service's acknowledgement")->check(CLI::PositiveNumber);
  app.add_option("--log-level", log_level)->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.require_subcommand(1);
  app.fallthrough();  // common options may follow the subcommand
  Order order;
  auto* set = app.add_subcommand("set", "publish one Tuning and wait until it is applied");
  set->add_option("--loop", order.loop, "loop id")->required();
  set->add_option("--alpha", order.alpha, "alpha in [0, 1]")->required()->check(CLI::Range(0.0, 1.0));
  set->add_option("--low", order.low, "controller at alpha = 0")->check(CLI::Range(0, 2));
  set->add_option("--high", order.high, "controller at alpha = 1")->check(CLI::Range(0, 2));
  set->add_flag("--hold", order.hold, "supervisor-ordered hold");
  std::string schedule_file;
  auto* schedule = app.add_subcommand("schedule", "publish the Tuning entries of a file at their times");
  schedule->add_option("file", schedule_file, "schedule YAML")->required();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_default_logger(spdlog::stderr_color_mt("armpc-supervisor"));
  spdlog::set_level(spdlog::level::from_str(log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  try {
    std::vector<Order> orders;
    if (*set) {
      orders.push_back(order);
    } else {
      try {
        orders = read_schedule(schedule_file);
      } catch (const config::ConfigError& e) {
        std::fprintf(stderr, "armpc-supervisor: %s\n", e.what());
        return 2;
      }
    }
    Supervisor sup(domain, requester, wait);
    const auto start = std::chrono::steady_clock::now();
    int rc = 0;
    for (const auto& o : orders) {
      std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                std::chrono::duration<double>(o.at)));
      const int r = sup.send(o);
      if (r != 0 && rc == 0) rc = r;
    }
    return rc;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}
