// armpc-supervisor: steers loops by publishing Tuning (transient-local, last by seq wins) and
// checks the service's Status to see that each order was applied.
//
//   armpc-supervisor set --loop ID --alpha A [--low 0 --high 1] [--hold] [--wait S]
//   armpc-supervisor setpoint LOOP r1,r2,..   (a Setpoint: the loop's new constant reference r)
//   armpc-supervisor schedule FILE     (FILE: entries: [{at: seconds, loop: ID, alpha: A, hold: false}])
//   armpc-supervisor auto --loop ID [--loop ID2 ...] [--config AUTO.yaml] [policy options]
//   common: [--requester NAME] [--domain N] [--log-level info]
//
// auto: the fail-safe policy of auto_policy.hpp on every Status of the loops: alpha toward the
// safe end when the prediction residual or the saturation share is high, back when calm, with
// hysteresis, a calm time and a rate limit; options from the YAML file, then the flags. With
// --assessment the calm alpha is searched from the loops' Performance (AssessmentTuner).
//
// The seq of each Tuning is above the highest already on the topic for that loop (read from
// the transient-local history first) and never behind the clock in microseconds, so a
// restarted or second supervisor is not ignored as "older" (the service applies the last by
// seq). Exit codes: 0 applied, 4 rejected by the service (reason printed), 5 superseded by a
// newer Tuning of another requester (set / schedule), 1 no acknowledgement within --wait,
// 2 bad arguments or schedule file. `set --watch S` then logs the loop's alpha for S seconds.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include "auto_policy.hpp"
#include "tuning_writer.hpp"

#include "config/command_line.hpp"
#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "config/identifier.hpp"
#include "config/limits.hpp"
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

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

class Supervisor {
 public:
  Supervisor(int domain, std::string requester, double wait)
      : participant_(domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(domain)),
        requester_(std::move(requester)),
        wait_(wait) {}

  // 0 applied, 4 rejected, 5 superseded by a newer Tuning (higher seq) of another requester,
  // 1 not acknowledged.
  int send(const Order& o) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(wait_ * 1e9);
    // Current Status of the loop (transient-local), so the acknowledgement is recognised.
    while (!poll(o.loop) && dds::now_ns() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!status_.count(o.loop)) {
      spdlog::error("loop {}: no Status from a service within {} s", o.loop, wait_);
      return 1;
    }
    const StatusSample before = status_[o.loop];
    TuningSample t;
    t.loop_id = o.loop;
    t.alpha = o.alpha;
    t.controller_low = o.low;
    t.controller_high = o.high;
    t.hold = o.hold;
    publish(t, dds::now_ns());
    while (dds::now_ns() < deadline) {
      poll(o.loop);
      const StatusSample& s = status_[o.loop];
      const bool applied = s.counters.tunings_applied > before.counters.tunings_applied;
      if (applied && s.alpha == o.alpha) {
        spdlog::info("loop {}: tuning seq {} applied: alpha {}{} (state {})", o.loop, t.seq, s.alpha,
                     o.hold ? " hold" : "", to_string(s.state));
        return 0;
      }
      // A pair certified 'frozen' only: the loop ramps alpha at its rate limit (README).
      if (applied && (s.alpha - before.alpha) * (o.alpha - s.alpha) > 0.0) {
        spdlog::info(
            "loop {}: tuning seq {} applied: alpha ramping {} -> {} at the loop's rate limit, now {} (state {})",
            o.loop, t.seq, before.alpha, o.alpha, s.alpha, to_string(s.state));
        return 0;
      }
      if (s.counters.rejected.total() > before.counters.rejected.total() && s.last_reject_seq == t.seq) {
        spdlog::error("loop {}: tuning seq {} rejected ({}): {}", o.loop, t.seq, to_string(s.last_reject_reason),
                      config::escaped(s.last_error, 300));
        return 4;
      }
      // Last by seq wins: a newer order from someone else, in force, replaces ours (which may
      // have been applied for an interval, or refused as older, without this process seeing it).
      const TuningSample* newer = tunings_.newest(o.loop);
      if (newer && newer->seq > t.seq && s.alpha == newer->alpha &&
          s.counters.tunings_applied > before.counters.tunings_applied) {
        spdlog::warn("loop {}: tuning seq {} superseded by seq {} from '{}': alpha {}", o.loop, t.seq, newer->seq,
                     config::escaped(newer->requester), s.alpha);
        return 5;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    spdlog::error("loop {}: tuning seq {} not acknowledged within {} s", o.loop, t.seq, wait_);
    return 1;
  }

  // Publishes a constant reference r for the loop (Setpoint, last by seq) and waits for the
  // Status that says it was applied (0) or refused (4, reason printed); 1 not acknowledged.
  int send_setpoint(const std::string& loop, const std::vector<double>& r) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(wait_ * 1e9);
    while (!poll(loop) && dds::now_ns() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!status_.count(loop)) {
      spdlog::error("loop {}: no Status from a service within {} s", loop, wait_);
      return 1;
    }
    const StatusSample before = status_[loop];
    if (!setpoints_) setpoints_.emplace(participant_, &dds::setpoint_qos);
    SetpointSample sp;
    sp.loop_id = loop;
    sp.seq = setpoints_->next_seq(loop);
    sp.source_stamp_ns = dds::now_ns();
    sp.r = r;
    setpoints_->writer.write(sp);
    return acknowledged(loop, before, sp.seq, "setpoint", deadline, [&](const StatusSample& s) {
      return s.counters.setpoints_applied > before.counters.setpoints_applied;
    });
  }

  // Publishes new limits for the loop (Limits, last by seq; empty vectors unchanged) and waits
  // for the Status that says they were applied (0) or refused (4, reason printed); 1 not acknowledged.
  int send_limits(LimitsSample l) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(wait_ * 1e9);
    while (!poll(l.loop_id) && dds::now_ns() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!status_.count(l.loop_id)) {
      spdlog::error("loop {}: no Status from a service within {} s", l.loop_id, wait_);
      return 1;
    }
    const StatusSample before = status_[l.loop_id];
    if (!limits_) limits_.emplace(participant_, &dds::limits_qos);
    l.seq = limits_->next_seq(l.loop_id);
    l.source_stamp_ns = dds::now_ns();
    l.requester = requester_;
    limits_->writer.write(l);
    // A weight change is applied when the service has designed, certified and swapped it in.
    if (!l.move_weight.empty() || !l.output_weight.empty())
      return acknowledged(l.loop_id, before, l.seq, "weights", deadline,
                          [&](const StatusSample& s) { return s.weights_applied > before.weights_applied; });
    return acknowledged(l.loop_id, before, l.seq, "limits", deadline, [&](const StatusSample& s) {
      return s.counters.limits_applied > before.counters.limits_applied;
    });
  }

  // Waits for the Status of a command sample: 0 applied, 4 refused (the reason logged), 1 none by the deadline.
  template <class Applied>
  int acknowledged(const std::string& loop, const StatusSample& before, std::uint64_t seq, const char* what,
                   std::int64_t deadline, Applied applied) {
    while (dds::now_ns() < deadline) {
      poll(loop);
      const StatusSample& s = status_[loop];
      if (applied(s)) {
        spdlog::info("loop {}: {} seq {} applied (state {})", loop, what, seq, to_string(s.state));
        return 0;
      }
      if (s.counters.rejected.total() > before.counters.rejected.total() && s.last_reject_seq == seq) {
        spdlog::error("loop {}: {} seq {} rejected ({}): {}", loop, what, seq, to_string(s.last_reject_reason),
                      config::escaped(s.last_error, 300));
        return 4;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    spdlog::error("loop {}: {} seq {} not acknowledged within {} s", loop, what, seq, wait_);
    return 1;
  }

  // Writes t with the next seq of its loop and the given stamp (tuning_writer.hpp: the seq rules).
  void publish(TuningSample& t, std::int64_t stamp_ns) { tunings_.publish(t, stamp_ns, requester_); }

  // Logs every alpha the loop's Status reports for `seconds`, then the final one.
  void watch(const std::string& loop, double seconds) {
    const std::int64_t end = dds::now_ns() + static_cast<std::int64_t>(seconds * 1e9);
    double last = status_.count(loop) ? status_[loop].alpha : -1.0;
    while (dds::now_ns() < end && !g_stop) {
      poll(loop);
      if (status_.count(loop) && status_[loop].alpha != last) {
        last = status_[loop].alpha;
        spdlog::info("loop {}: alpha {} (watching)", loop, last);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!status_.count(loop)) {
      spdlog::error("loop {}: no Status while watching", loop);
      return;
    }
    const StatusSample& st = status_[loop];
    spdlog::info("loop {}: final alpha {} (pair {}-{}, state {}, {} tunings applied)", loop, st.alpha,
                 st.controller_low, st.controller_high, to_string(st.state), st.counters.tunings_applied);
  }

  // Takes every Performance sample that arrived (auto with assessment); the reader is created at
  // the first call, so the other verbs need no grant of the topic under DDS Security.
  template <class F>
  void poll_performance(F&& on_performance) {
    if (!performances_) performances_.emplace(participant_);
    performances_->reader.take_each([&](const PerformanceSample& p, const dds_sample_info_t&) { on_performance(p); });
  }

  // Takes every Status that arrived; on_status(s) for each.
  template <class F>
  void poll_all(F&& on_status) {
    statuses_.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      status_[s.loop_id] = s;
      on_status(s);
    });
  }

 private:
  bool poll(const std::string& loop) {
    statuses_.take_each([&](const StatusSample& s, const dds_sample_info_t&) { status_[s.loop_id] = s; });
    return status_.count(loop) > 0;
  }

  dds::Participant participant_;
  // Only the topics it uses: under DDS Security a participant may create only topics its
  // permissions name (deploy/security/make-pki.sh).
  supervisor::TuningWriter tunings_{participant_};
  dds::Topic<armpc_Status> status_topic_{participant_};
  dds::SampleReader<StatusSample> statuses_{participant_, status_topic_, dds::status_qos(std::chrono::seconds(3))};
  std::string requester_;
  double wait_;
  std::map<std::string, StatusSample> status_;
  // A command topic other than Tuning (Setpoint, Limits), created only by the verb that uses it:
  // its writer and a reader of its transient-local history (for the next seq).
  template <class Sample>
  struct CommandEndpoints {
    CommandEndpoints(const dds::Participant& p, dds::Qos (*qos)())
        : topic(p), writer(p, topic, qos()), history(p, topic, qos()) {}
    dds::Topic<dds::WireType<Sample>> topic;
    dds::SampleWriter<Sample> writer;
    dds::SampleReader<Sample> history;
    // Last by seq wins: the next seq is above the topic's history for the loop (another
    // operator's last sample) and never behind the clock in microseconds, as for Tuning.
    std::uint64_t next_seq(const std::string& loop) {
      std::uint64_t highest = 0;
      history.reader().wait_for_historical_data(std::chrono::seconds(1));
      history.take_each([&](const Sample& h, const dds_sample_info_t&) {
        if (h.loop_id == loop && h.seq <= command_seq_ceiling(dds::now_ns(), default_command_seq_window_s))
          highest = std::max(highest, h.seq);
      });
      return next_command_seq(highest, dds::now_ns());
    }
  };
  struct PerformanceEndpoints {
    explicit PerformanceEndpoints(const dds::Participant& p) : topic(p), reader(p, topic, dds::performance_qos()) {}
    dds::Topic<armpc_Performance> topic;
    dds::SampleReader<PerformanceSample> reader;
  };
  std::optional<PerformanceEndpoints> performances_;
  std::optional<CommandEndpoints<SetpointSample>> setpoints_;
  std::optional<CommandEndpoints<LimitsSample>> limits_;
};

// "r1,r2,.." into numbers; `infinite`: .inf, inf, -inf allowed. On a bad entry the message says
// which and returns false.
bool parse_numbers(const std::string& text, bool infinite, const char* what, std::vector<double>& out) {
  out.clear();
  std::stringstream in(text);
  for (std::string cell; std::getline(in, cell, ',');) {
    std::string c = cell;
    if (infinite && (c == ".inf" || c == "-.inf" || c == "+.inf")) c.erase(c.find('.'), 1);
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(c, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != c.size() || std::isnan(v) || (!infinite && std::isinf(v))) {
      std::fprintf(stderr, "armpc-supervisor: entry %zu of %s is \"%s\", not a %snumber\n", out.size() + 1, what,
                   config::escaped(cell, 40).c_str(), infinite ? "" : "finite ");
      return false;
    }
    out.push_back(v);
  }
  return true;
}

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
    if (auto problem = config::identifier_problem(o.loop, "loop")) e["loop"].fail(*problem);
    o.alpha = e.required("alpha").as_double_in(0.0, 1.0);
    if (e.has("low")) o.low = static_cast<std::uint32_t>(e["low"].as_int(0, 2));
    if (e.has("high")) o.high = static_cast<std::uint32_t>(e["high"].as_int(0, 2));
    if (e.has("hold")) o.hold = e["hold"].as_bool();
    if (!out.empty() && o.at < out.back().at) e["at"].fail("entries must be in time order");
    out.push_back(o);
  }
  return out;
}

// auto.yaml: every key optional, names as in AutoOptions (docs/cli.md). Whatever the file
// does not set keeps its default; the command line then overrides the file.
void read_auto_file(const std::string& path, supervisor::AutoOptions& o, bool& nominal_set, bool& safe_set) {
  const auto root = config::ConfigNode::load_file(path);
  root.expect_keys({"loops", "failsafe", "nominal_alpha", "safe_alpha", "low", "high", "alpha1", "residual_enter",
                    "residual_leave", "saturation_enter", "saturation_leave", "calm_time", "max_rate", "min_step",
                    "period", "duration", "assessment", "assessment_step", "assessment_tolerance"});
  if (root.has("loops")) o.loops = root["loops"].as_string_list();
  if (root.has("failsafe")) o.failsafe = root["failsafe"].as_bool();
  if (root.has("nominal_alpha")) {
    o.nominal_alpha = root["nominal_alpha"].as_double_in(0.0, 1.0);
    nominal_set = true;
  }
  if (root.has("safe_alpha")) {
    o.safe_alpha = root["safe_alpha"].as_double_in(0.0, 1.0);
    safe_set = true;
  }
  if (root.has("low")) o.low = static_cast<std::uint32_t>(root["low"].as_int(0, 2));
  if (root.has("high")) o.high = static_cast<std::uint32_t>(root["high"].as_int(0, 2));
  if (root.has("alpha1")) o.alpha1 = root["alpha1"].as_double_in(0.0, 1.0);
  if (root.has("residual_enter")) o.residual_enter = root["residual_enter"].as_double_in(0.0, 1e12);
  if (root.has("residual_leave")) o.residual_leave = root["residual_leave"].as_double_in(0.0, 1e12);
  if (root.has("saturation_enter")) o.saturation_enter = root["saturation_enter"].as_double_in(0.0, 1.0);
  if (root.has("saturation_leave")) o.saturation_leave = root["saturation_leave"].as_double_in(0.0, 1.0);
  if (root.has("calm_time")) o.calm_time = root["calm_time"].as_double_in(0.0, 1e6);
  if (root.has("max_rate")) o.max_rate = root["max_rate"].as_double_in(1e-9, 1e9);
  if (root.has("min_step")) o.min_step = root["min_step"].as_double_in(1e-9, 1.0);
  if (root.has("period")) o.period = root["period"].as_double_in(0.001, 60.0);
  if (root.has("duration")) o.duration = root["duration"].as_double_in(0.0, 1e9);
  if (root.has("assessment")) o.assessment = root["assessment"].as_bool();
  if (root.has("assessment_step")) o.assessment_step = root["assessment_step"].as_double_in(1e-9, 1.0);
  if (root.has("assessment_tolerance")) o.assessment_tolerance = root["assessment_tolerance"].as_double_in(0.0, 1e3);
}

// The automatic policy over every loop it steers: each loop's policy (and, with o.assessment,
// its assessment search), this supervisor's last Tuning seq per loop, and the exit code so far.
class AutoSupervision {
 public:
  explicit AutoSupervision(const supervisor::AutoOptions& o) : o_(o) {
    std::string loop_list;
    for (const auto& l : o.loops) {
      policies_.emplace(l, supervisor::AutoPolicy(o));
      if (o.assessment) tuners_.emplace(l, supervisor::AssessmentTuner(o));
      loop_list += (loop_list.empty() ? "" : ", ") + l;
    }
    spdlog::info(
        "auto: loops {}; residual enter/leave {}/{}, saturation enter/leave {}/{}, calm {} s, max rate {}/s, "
        "alpha nominal {} safe {}{}",
        loop_list, o.residual_enter, o.residual_leave, o.saturation_enter, o.saturation_leave, o.calm_time, o.max_rate,
        o.nominal_alpha, o.safe_alpha, o.failsafe ? " (fail-safe weight)" : "");
  }

  // A loop's Status: its policy's alarm or calm, a refusal of this supervisor's last Tuning.
  void on_status(const StatusSample& s, std::int64_t now) {
    const auto it = policies_.find(s.loop_id);
    if (it == policies_.end()) return;
    if (!it->second.started()) {
      alpha1_[s.loop_id] = o_.alpha1 ? *o_.alpha1 : s.alpha1;
      spdlog::info("loop {}: auto starts at alpha {} (state {})", s.loop_id, s.alpha, to_string(s.state));
    }
    const auto auto_seq = last_seq_.find(s.loop_id);
    if (auto_seq != last_seq_.end() && s.last_reject_seq == auto_seq->second &&
        s.last_reject_reason != RejectReason::none && rc_ == 0) {
      spdlog::error("loop {}: tuning seq {} rejected ({}): {}", s.loop_id, auto_seq->second,
                    to_string(s.last_reject_reason), config::escaped(s.last_error, 300));
      rc_ = 4;
    }
    if (const auto tr = it->second.on_status(s, now))
      spdlog::warn("loop {}: {} -> alpha toward {} ({})", s.loop_id,
                   tr->to == supervisor::AutoPolicy::Mode::alarm ? "ALARM" : "calm", it->second.target(), tr->why);
    if (const auto t = tuners_.find(s.loop_id); t != tuners_.end()) t->second.on_status(s);
  }

  // A loop's assessment: the search may move the policy's nominal alpha, or pause.
  void on_performance(const PerformanceSample& p) {
    const auto t = tuners_.find(p.loop_id);
    if (t == tuners_.end()) return;
    const std::string before = t->second.paused();
    const auto d = t->second.on_performance(p);
    if (t->second.paused() != before)
      spdlog::warn("loop {}: assessment search {}{}", p.loop_id,
                   t->second.paused().empty() ? "resumed" : "paused: ", t->second.paused());
    if (d) {
      policies_.at(p.loop_id).set_nominal(d->nominal);
      spdlog::info("loop {}: assessment: {} -> nominal alpha {}", p.loop_id, d->why, d->nominal);
    }
  }

  // The Tuning of every loop whose policy moves alpha now.
  void command(Supervisor& sup, std::int64_t now) {
    for (auto& [loop, policy] : policies_) {
      const auto alpha = policy.command(now);
      if (!alpha) continue;
      TuningSample t;
      t.loop_id = loop;
      t.alpha = *alpha;
      if (o_.failsafe) {
        t.surface = true;
        t.alpha1 = alpha1_[loop];
      } else {
        t.controller_low = o_.low;
        t.controller_high = o_.high;
      }
      sup.publish(t, now);
      last_seq_[loop] = t.seq;
      spdlog::info("loop {}: tuning seq {} alpha {:.4f} ({})", loop, t.seq, t.alpha,
                   policy.mode() == supervisor::AutoPolicy::Mode::alarm ? "alarm" : "nominal");
    }
  }

  // 0, 4 when the service refused one of the Tunings, 1 when a loop never reported a Status.
  int exit_code() {
    for (const auto& [loop, policy] : policies_)
      if (!policy.started()) {
        spdlog::error("loop {}: no Status from a service", loop);
        if (rc_ == 0) rc_ = 1;
      }
    return rc_;
  }

 private:
  const supervisor::AutoOptions& o_;
  std::map<std::string, supervisor::AutoPolicy> policies_;
  std::map<std::string, supervisor::AssessmentTuner> tuners_;  // with o.assessment
  std::map<std::string, std::uint64_t> last_seq_;              // this supervisor's last Tuning seq per loop
  std::map<std::string, double> alpha1_;
  int rc_ = 0;
};

// Runs the policy of every loop until --duration or SIGINT / SIGTERM. 0, or 4 when the service
// refused one of its Tuning samples, 1 when a loop never reported a Status.
int run_auto(Supervisor& sup, const supervisor::AutoOptions& o) {
  AutoSupervision supervision(o);
  const auto start = std::chrono::steady_clock::now();
  const auto period =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(o.period));
  auto next = start;
  while (!g_stop &&
         (o.duration <= 0.0 || std::chrono::steady_clock::now() - start < std::chrono::duration<double>(o.duration))) {
    const std::int64_t now = dds::now_ns();
    sup.poll_all([&](const StatusSample& s) { supervision.on_status(s, now); });
    if (o.assessment) sup.poll_performance([&](const PerformanceSample& p) { supervision.on_performance(p); });
    supervision.command(sup, now);
    next += period;
    std::this_thread::sleep_until(next);
  }
  return supervision.exit_code();
}

// Everything the command line sets: the common options, then each verb's.
struct SupervisorCommand {
  std::string requester = "armpc-supervisor", log_level = "info";
  int domain = -1;
  double wait = 10.0;
  enum class Verb { set, setpoint, limits, schedule, autopilot } verb = Verb::set;
  Order order;  // set
  double watch_seconds = 0.0;
  std::string setpoint_loop, setpoint_values;  // setpoint
  LimitsSample new_limits;                     // limits
  std::map<std::string, std::string> limit_text;
  std::string schedule_file;   // schedule
  supervisor::AutoOptions ao;  // auto: defaults < file < command line, resolved by parse()
  std::string auto_file;
  std::vector<std::string> auto_loops;
  double alpha1 = 0.0;
};

// Loop ids and the requester name have one syntax (config/identifier.hpp), checked here first.
CLI::Validator identifier(const char* what) {
  return CLI::Validator([what](std::string& v) { return config::identifier_problem(v, what).value_or(""); }, "ID");
}

CLI::App* add_limits_verb(CLI::App& app, SupervisorCommand& c) {
  auto* limits = app.add_subcommand("limits",
                                    "publish new limits of a loop (those given; the others unchanged) and wait "
                                    "until they are applied");
  limits->add_option("loop", c.new_limits.loop_id, "loop id")->required()->check(identifier("loop id"));
  for (const char* key : {"du-min", "du-max", "u-min", "u-max", "y-min", "y-max"})
    limits->add_option(std::string("--") + key, c.limit_text[key],
                       "one number per input (du, u) or output (y): v1,v2,..; .inf allowed");
  limits->add_option("--in-service", c.limit_text["in-service"],
                     "per input 1 (in service) or 0 (out: held at its last value, moves fixed at zero): 1,0,..");
  limits->add_option("--move-weight", c.limit_text["move-weight"],
                     "new move weights lambda of --controller, one per input");
  limits->add_option("--output-weight", c.limit_text["output-weight"],
                     "new output weights q of --controller, one per output");
  limits->add_option("--controller", c.new_limits.weights_controller, "the controller whose weights change (default 0)")
      ->check(CLI::Range(0, 2));
  return limits;
}

CLI::App* add_auto_verb(CLI::App& app, SupervisorCommand& c) {
  supervisor::AutoOptions& ao = c.ao;
  auto* autopilot = app.add_subcommand("auto",
                                       "fail-safe policy: alpha toward the safe end on a high prediction residual "
                                       "or saturation, back when calm (hysteresis, calm time, rate limit)");
  autopilot->add_option("--config", c.auto_file, "policy YAML (keys as the long options, with _ for -)");
  autopilot->add_option("--loop", c.auto_loops, "loop id (repeat for several loops)")->check(identifier("loop id"));
  autopilot->add_flag("--failsafe", ao.failsafe,
                      "three-controller loop: alpha is the fail-safe weight (tuning surface)");
  autopilot->add_option("--nominal-alpha", ao.nominal_alpha, "alpha when calm (default 1; --failsafe: 0)");
  autopilot->add_option("--safe-alpha", ao.safe_alpha, "alpha under alarm (default 0; --failsafe: 1)");
  autopilot->add_option("--low", ao.low, "controller at alpha = 0")->check(CLI::Range(0, 2));
  autopilot->add_option("--high", ao.high, "controller at alpha = 1")->check(CLI::Range(0, 2));
  autopilot->add_option("--alpha1", c.alpha1, "tuning-surface weight kept with --failsafe (default: the loop's)");
  autopilot->add_option("--residual-enter", ao.residual_enter, "alarm above this prediction residual");
  autopilot->add_option("--residual-leave", ao.residual_leave, "calm needs the residual below this");
  autopilot->add_option("--saturation-enter", ao.saturation_enter, "alarm above this saturation share");
  autopilot->add_option("--saturation-leave", ao.saturation_leave, "calm needs the saturation share below this");
  autopilot->add_option("--calm-time", ao.calm_time, "seconds of calm before returning to nominal");
  autopilot->add_option("--max-rate", ao.max_rate, "largest alpha change per second");
  autopilot->add_option("--min-step", ao.min_step, "smallest alpha change worth a Tuning");
  autopilot->add_option("--period", ao.period, "seconds between evaluations");
  autopilot->add_option("--duration", ao.duration, "seconds to run; 0 until SIGINT / SIGTERM");
  autopilot->add_flag("--assessment", ao.assessment,
                      "move the nominal alpha toward the design's LQG curve from the loop's Performance assessment");
  autopilot->add_option("--assessment-step", ao.assessment_step, "the assessment search's first alpha step");
  autopilot->add_option("--assessment-tolerance", ao.assessment_tolerance,
                        "a change of the LQG distance (log10) below this is no change");
  return autopilot;
}

// auto's options: defaults < file < command line (the flags given are applied over the file's
// values), then checked. The exit code on an error.
std::optional<int> resolve_auto(const CLI::App& autopilot, SupervisorCommand& c) {
  supervisor::AutoOptions& ao = c.ao;
  const supervisor::AutoOptions cli = ao;
  bool nominal_set = autopilot.count("--nominal-alpha") > 0, safe_set = autopilot.count("--safe-alpha") > 0;
  if (!c.auto_file.empty()) {
    supervisor::AutoOptions file;
    try {
      read_auto_file(c.auto_file, file, nominal_set, safe_set);
    } catch (const config::ConfigError& e) {
      std::fprintf(stderr, "armpc-supervisor: %s\n", e.what());
      return 2;
    }
    ao = file;
    auto take = [&](const char* flag, auto member) {
      if (autopilot.count(flag)) ao.*member = cli.*member;
    };
    take("--failsafe", &supervisor::AutoOptions::failsafe);
    take("--nominal-alpha", &supervisor::AutoOptions::nominal_alpha);
    take("--safe-alpha", &supervisor::AutoOptions::safe_alpha);
    take("--low", &supervisor::AutoOptions::low);
    take("--high", &supervisor::AutoOptions::high);
    take("--residual-enter", &supervisor::AutoOptions::residual_enter);
    take("--residual-leave", &supervisor::AutoOptions::residual_leave);
    take("--saturation-enter", &supervisor::AutoOptions::saturation_enter);
    take("--saturation-leave", &supervisor::AutoOptions::saturation_leave);
    take("--calm-time", &supervisor::AutoOptions::calm_time);
    take("--max-rate", &supervisor::AutoOptions::max_rate);
    take("--min-step", &supervisor::AutoOptions::min_step);
    take("--period", &supervisor::AutoOptions::period);
    take("--duration", &supervisor::AutoOptions::duration);
    take("--assessment", &supervisor::AutoOptions::assessment);
    take("--assessment-step", &supervisor::AutoOptions::assessment_step);
    take("--assessment-tolerance", &supervisor::AutoOptions::assessment_tolerance);
  }
  if (!c.auto_loops.empty()) ao.loops = c.auto_loops;
  if (autopilot.count("--alpha1")) ao.alpha1 = c.alpha1;
  // A fail-safe weight: calm is 0 (no fail-safe share), alarm is 1 (the fail-safe controller alone).
  if (ao.failsafe && !nominal_set) ao.nominal_alpha = 0.0;
  if (ao.failsafe && !safe_set) ao.safe_alpha = 1.0;
  if (const auto e = ao.validate()) {
    std::fprintf(stderr, "armpc-supervisor auto%s: %s\n",
                 c.auto_file.empty() ? "" : (" (" + c.auto_file + " and flags)").c_str(), e->c_str());
    return 2;
  }
  return std::nullopt;
}

// limits' numbers into c.new_limits. The exit code on an error.
std::optional<int> resolve_limits(SupervisorCommand& c) {
  LimitsSample& l = c.new_limits;
  const std::pair<const char*, std::vector<double>*> keys[] = {{"du-min", &l.du_min},
                                                               {"du-max", &l.du_max},
                                                               {"u-min", &l.u_min},
                                                               {"u-max", &l.u_max},
                                                               {"y-min", &l.y_min},
                                                               {"y-max", &l.y_max},
                                                               {"move-weight", &l.move_weight},
                                                               {"output-weight", &l.output_weight}};
  bool any = false;
  for (const auto& [key, v] : keys) {
    if (c.limit_text[key].empty()) continue;
    if (!parse_numbers(c.limit_text[key], std::string(key).find("weight") == std::string::npos, key, *v)) return 2;
    any = true;
  }
  if (!c.limit_text["in-service"].empty()) {
    std::vector<double> flags;
    if (!parse_numbers(c.limit_text["in-service"], false, "in-service", flags)) return 2;
    for (double f : flags) {
      if (f != 0.0 && f != 1.0) {
        std::fprintf(stderr, "armpc-supervisor limits: --in-service takes 1 or 0 per input\n");
        return 2;
      }
      l.input_in_service.push_back(f == 1.0);
    }
    any = true;
  }
  if (!any) {
    std::fprintf(stderr,
                 "armpc-supervisor limits: give at least one of --du-min .. --y-max, --in-service, --move-weight, "
                 "--output-weight\n");
    return 2;
  }
  return std::nullopt;
}

// The command line into c; the exit code when the program must end now.
std::optional<int> parse(int argc, char** argv, SupervisorCommand& c) {
  CLI::App app{"armpc-supervisor: set or schedule alpha of armpc loops"};
  app.add_option("--requester", c.requester, "name logged by the service with each change")
      ->check(identifier("requester"));
  app.add_option("--domain", c.domain, "DDS domain id")->check(CLI::Range(0, 230));
  // Durations become int64 nanoseconds: bounded as in the configuration files (config/limits.hpp).
  const auto seconds = CLI::Range(config::min_duration_s, config::max_duration_s);
  app.add_option("--wait", c.wait, "seconds to wait for the service's acknowledgement")->check(seconds);
  app.add_option("--log-level", c.log_level)->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.require_subcommand(1);
  app.fallthrough();  // common options may follow the subcommand
  auto* set = app.add_subcommand("set", "publish one Tuning and wait until it is applied");
  set->add_option("--loop", c.order.loop, "loop id")->required()->check(identifier("loop id"));
  set->add_option("--alpha", c.order.alpha, "alpha in [0, 1]")->required()->check(CLI::Range(0.0, 1.0));
  set->add_option("--low", c.order.low, "controller at alpha = 0")->check(CLI::Range(0, 2));
  set->add_option("--high", c.order.high, "controller at alpha = 1")->check(CLI::Range(0, 2));
  set->add_flag("--hold", c.order.hold, "supervisor-ordered hold");
  set->add_option("--watch", c.watch_seconds, "then watch the loop's alpha for S seconds and log the final one")
      ->check(CLI::Range(0.0, config::max_duration_s));
  auto* setpoint =
      app.add_subcommand("setpoint", "publish a Setpoint (the loop's constant reference) and wait until it is applied");
  setpoint->add_option("loop", c.setpoint_loop, "loop id")->required()->check(identifier("loop id"));
  setpoint->add_option("r", c.setpoint_values, "the reference, one number per output: r1,r2,..")->required();
  auto* limits = add_limits_verb(app, c);
  auto* schedule = app.add_subcommand("schedule", "publish the Tuning entries of a file at their times");
  schedule->add_option("file", c.schedule_file, "schedule YAML")->required();
  auto* autopilot = add_auto_verb(app, c);
  config::add_version_flag(app, "armpc-supervisor");
  if (const auto rc = config::parse_command_line(app, argc, argv)) return rc;
  using Verb = SupervisorCommand::Verb;
  c.verb = *autopilot  ? Verb::autopilot
           : *setpoint ? Verb::setpoint
           : *limits   ? Verb::limits
           : *schedule ? Verb::schedule
                       : Verb::set;
  if (c.verb == Verb::autopilot) return resolve_auto(*autopilot, c);
  if (c.verb == Verb::limits) return resolve_limits(c);
  return std::nullopt;
}

// One verb on a Supervisor; a failure of DDS or the service is exit code 1.
template <class F>
int with_supervisor(const SupervisorCommand& c, F&& verb) {
  try {
    Supervisor sup(c.domain, c.requester, c.wait);
    return verb(sup);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}

// set and schedule: the orders at their times, then (set --watch) the loop's alpha.
int run_orders(const SupervisorCommand& c) {
  std::vector<Order> orders;
  if (c.verb == SupervisorCommand::Verb::set) {
    orders.push_back(c.order);
  } else {
    try {
      orders = read_schedule(c.schedule_file);
    } catch (const config::ConfigError& e) {
      std::fprintf(stderr, "armpc-supervisor: %s\n", e.what());
      return 2;
    }
  }
  return with_supervisor(c, [&](Supervisor& sup) {
    const auto start = std::chrono::steady_clock::now();
    int rc = 0;
    for (const auto& o : orders) {
      std::this_thread::sleep_until(
          start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(o.at)));
      const int r = sup.send(o);
      if (r != 0 && rc == 0) rc = r;
    }
    if (c.verb == SupervisorCommand::Verb::set && c.watch_seconds > 0.0) {
      std::signal(SIGINT, on_signal);
      std::signal(SIGTERM, on_signal);
      sup.watch(c.order.loop, c.watch_seconds);
    }
    return rc;
  });
}

}  // namespace

int main(int argc, char** argv) {
  SupervisorCommand c;
  if (const auto rc = parse(argc, argv, c)) return *rc;
  spdlog::set_default_logger(spdlog::stderr_color_mt("armpc-supervisor"));
  spdlog::set_level(spdlog::level::from_str(c.log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  switch (c.verb) {
    case SupervisorCommand::Verb::autopilot:
      std::signal(SIGINT, on_signal);
      std::signal(SIGTERM, on_signal);
      return with_supervisor(c, [&](Supervisor& sup) { return run_auto(sup, c.ao); });
    case SupervisorCommand::Verb::setpoint: {
      std::vector<double> r;
      if (!parse_numbers(c.setpoint_values, false, "r", r)) return 2;
      return with_supervisor(c, [&](Supervisor& sup) { return sup.send_setpoint(c.setpoint_loop, r); });
    }
    case SupervisorCommand::Verb::limits:
      return with_supervisor(c, [&](Supervisor& sup) { return sup.send_limits(c.new_limits); });
    case SupervisorCommand::Verb::set:
    case SupervisorCommand::Verb::schedule: return run_orders(c);
  }
  return 1;
}
