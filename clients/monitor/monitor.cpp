// armpc-monitor: reads the Status (and Move) topics of every loop on the domain.
//
//   armpc-monitor [watch] [--period-ms 1000] [--duration S]   live table, one block per period
//   armpc-monitor record --csv OUT.csv [--duration S]          one row per Status sample
//   armpc-monitor plot RECORDING.csv [--out DIR]               gnuplot PNG per loop (alpha, answered)
//   armpc-monitor serve [--listen 127.0.0.1:8080]              HTTP: overview page and /metrics (Prometheus)
//   common: [--domain N] [--log-level warn]
//   watch: [--stale-after-ms 3000]: a loop whose Status stopped for that long shows as `stale`
//
// A service publishes each loop's Status at least once per status period (1 s by default) and
// its Status writer's liveliness lease is 3 s: a loop without Status for longer is shown as
// `stale` with the age of its last Status, whatever state that one said (a SIGKILLed service
// says nothing more). A Move writer conflict and a refused Measurement writer are shown
// under the loop's row.
//
// The table shows per loop: state, alpha, the controller pair and the level its blend is
// certified at with rho (switching / frozen / none), the last move's solve time and
// solver path, the service's counters, and the recent prediction residual and saturation share
// (what armpc-supervisor auto watches). --duration 0 runs until SIGINT / SIGTERM.
// Loop ids from the wire or a recording are identifiers (config/identifier.hpp) or are dropped;
// other text from the wire (last_error) is shown escaped.
// Exit codes: 0 ok, 1 runtime failure, 2 bad arguments or a recording with refused rows (the
// valid loops are still plotted).
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <chrono>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "config/command_line.hpp"
#include "config/identifier.hpp"
#include "config/limits.hpp"
#include "config/model_config.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "gnuplot.hpp"
#include "metrics.hpp"
#include "page.hpp"
#include "recording.hpp"
#include "supervisor/tuning_writer.hpp"

#include <httplib.h>

#include <memory>
#include <mutex>
#include <optional>

using namespace armpc;

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

struct LastMove {
  double solve_us = 0.0;
  std::string path = "-";
  std::uint64_t seq = 0;
};

class Monitor {
 public:
  explicit Monitor(int domain) : participant_(domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(domain)) {}

  // Takes what arrived; calls on_status for every Status sample.
  template <class F>
  void poll(F&& on_status) {
    statuses_.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (refused(s.loop_id, "Status")) return;
      status_[s.loop_id] = s;
      received_[s.loop_id] = std::chrono::steady_clock::now();
      if (s.move_writer_conflict) conflict_seen_[s.loop_id] = received_[s.loop_id];
      on_status(s);
    });
    performances_.take_each([&](const PerformanceSample& p, const dds_sample_info_t&) {
      if (!refused(p.loop_id, "Performance")) performance_[p.loop_id] = p;
    });
    trends_.take_each([&](const TrendSample& t, const dds_sample_info_t&) {
      if (!refused(t.loop_id, "Trend")) trend_[t.loop_id].add(t);
    });
    moves_.take_each([&](const MoveSample& m, const dds_sample_info_t&) {
      if (refused(m.loop_id, "Move")) return;
      if (on_move_) on_move_(m);
      LastMove& lm = move_[m.loop_id];
      lm.seq = m.seq;
      lm.solve_us = static_cast<double>(m.total_solve_time_ns) / 1e3;
      lm.path = m.controllers.empty() ? "-" : to_string(m.controllers.front().path);
      for (std::size_t i = 1; i < m.controllers.size(); ++i)
        lm.path += std::string("/") + to_string(m.controllers[i].path);
    });
  }
  void poll() {
    poll([](const StatusSample&) {});
  }

  void print_table(std::ostream& os, std::chrono::milliseconds stale_after) const {
    char line[512];
    std::snprintf(line, sizeof line,
                  "%-14s %-9s %6s %6s %5s %-16s %10s %-14s %9s %9s %8s %7s %7s %6s %6s %5s %9s %9s %5s\n", "loop",
                  "state", "age_s", "alpha", "pair", "certificate", "solve_us", "path", "accepted", "answered",
                  "rejected", "tuning", "setpt", "fallbk", "missed", "lost", "p99_us", "residual", "sat");
    os << line;
    for (const auto& [id, s] : status_) {
      const auto it = move_.find(id);
      const LastMove lm = it == move_.end() ? LastMove{} : it->second;
      const auto age = std::chrono::steady_clock::now() - received_.at(id);
      const bool stale = age > stale_after;
      char certificate[32];
      if (s.certificate_level == CertificateLevel::none) std::snprintf(certificate, sizeof certificate, "none");
      else std::snprintf(certificate, sizeof certificate, "%s %.4f", to_string(s.certificate_level), s.certificate_rho);
      std::snprintf(line, sizeof line,
                    "%-14s %-9s %6.1f %6.3f %2u-%-2u %-16s %10.1f %-14s %9llu %9llu %8llu %7llu %7llu %6llu %6llu "
                    "%5llu %9.1f %9.3g %5.2f\n",
                    id.c_str(), stale ? "stale" : to_string(s.state), std::chrono::duration<double>(age).count(),
                    s.alpha, static_cast<unsigned>(s.controller_low), static_cast<unsigned>(s.controller_high),
                    certificate, lm.solve_us, lm.path.c_str(), static_cast<unsigned long long>(s.counters.accepted),
                    static_cast<unsigned long long>(s.counters.answered),
                    static_cast<unsigned long long>(s.counters.rejected.total()),
                    static_cast<unsigned long long>(s.counters.tunings_applied),
                    static_cast<unsigned long long>(s.counters.setpoints_applied),
                    static_cast<unsigned long long>(s.counters.solver_fallbacks),
                    static_cast<unsigned long long>(s.counters.deadline_missed),
                    static_cast<unsigned long long>(s.counters.samples_lost), s.metrics.p99_solve_time_us,
                    s.metrics.prediction_residual, s.metrics.saturation);
      os << line;
      if (stale)
        os << "  STALE: no Status for " << std::chrono::duration_cast<std::chrono::milliseconds>(age).count()
           << " ms (the last one said " << to_string(s.state) << "): its service is gone or hangs\n";
      // Two services publish Status for the loop in a conflict, and the row shows whichever came
      // last: a conflict any of them reported within the stale window stays on screen.
      const auto conflict = conflict_seen_.find(id);
      if (s.move_writer_conflict ||
          (conflict != conflict_seen_.end() && std::chrono::steady_clock::now() - conflict->second <= stale_after))
        os << "  MOVE WRITER CONFLICT: two services answer this loop\n";
      if (!s.refused_writer.empty())
        os << "  refused Measurement writer: " << config::escaped(s.refused_writer) << "\n";
      if (!s.last_error.empty()) os << "  last error: " << config::escaped(s.last_error, 300) << "\n";
      print_service(os, s);
      if (const auto p = performance_.find(id); p != performance_.end()) print_performance(os, p->second);
    }
    if (status_.empty()) os << "(no Status received yet)\n";
  }

  // Variables out of service now or before (one line, only when there are any): which, how
  // many times, how many intervals without the output; live weight changes.
  static void print_service(std::ostream& os, const StatusSample& s) {
    std::string line;
    auto add = [&](const char* kind, std::uint32_t now, const auto& events, const auto* samples) {
      for (std::size_t i = 0; i < max_service_signals; ++i) {
        const bool out = (now >> i) & 1u;
        if (!out && events[i] == 0) continue;
        line += std::string(" ") + kind + std::to_string(i + 1) + (out ? " OUT" : " in") + " (out " +
                std::to_string(events[i]) + "x" +
                (samples ? ", " + std::to_string((*samples)[i]) + " intervals without it" : std::string()) + ")";
      }
    };
    add("y", s.outputs_out_of_service, s.output_out_events, &s.output_out_samples);
    add("u", s.inputs_out_of_service, s.input_out_events, static_cast<const decltype(s.output_out_samples)*>(nullptr));
    if (!line.empty()) os << "  in/out of service:" << line << "\n";
    if (s.weights_applied || s.weights_refused)
      os << "  weight changes: " << s.weights_applied << " applied, " << s.weights_refused << " refused\n";
  }

  // The loop's last assessment (chapter 10): one line, and one more when the model disagrees.
  static void print_performance(std::ostream& os, const PerformanceSample& p) {
    os << "  performance (last " << p.window << " intervals, to seq " << p.k << "): harris";
    for (std::size_t i = 0; i < p.harris_index.size(); ++i)
      os << " " << fmt_number(p.harris_index[i], "%.3f") << "+-"
         << fmt_number(i < p.harris_half_width.size() ? p.harris_half_width[i] : 0.0, "%.3f");
    if (p.harris_multivariable) os << " (multivariable " << fmt_number(p.harris_multivariable_index, "%.3f") << ")";
    os << ", LQG distance " << fmt_number(p.lqg_log_distance, "%.3g") << " (var y " << fmt_number(p.var_y, "%.3g")
       << ", var du " << fmt_number(p.var_du, "%.3g");
    if (p.predicted)
      os << "; design " << fmt_number(p.predicted_var_y, "%.3g") << ", " << fmt_number(p.predicted_var_du, "%.3g");
    os << ")\n";
    if (p.model_mismatch)
      os << "  MODEL MISMATCH: measured variances differ from the design's prediction beyond "
            "performance.mismatch_ratio\n";
  }
  static std::string fmt_number(double v, const char* format) {
    char buf[32];
    std::snprintf(buf, sizeof buf, format, v);
    return buf;
  }

  void on_move(std::function<void(const MoveSample&)> f) { on_move_ = std::move(f); }
  const std::map<std::string, StatusSample>& statuses() const { return status_; }
  const std::map<std::string, PerformanceSample>& performances() const { return performance_; }
  std::chrono::steady_clock::duration status_age(const std::string& id) const {
    return std::chrono::steady_clock::now() - received_.at(id);
  }

  const monitor::TrendHistory* trend(const std::string& id) const {
    const auto it = trend_.find(id);
    return it == trend_.end() ? nullptr : &it->second;
  }
  const dds::Participant& participant() const { return participant_; }

  const LastMove* last_move(const std::string& id) const {
    const auto it = move_.find(id);
    return it == move_.end() ? nullptr : &it->second;
  }

 private:
  // A sample whose loop id is not an identifier (config/identifier.hpp) is dropped: the id would
  // reach the table, the recording and from there the plot's file names. Counted, and logged
  // escaped (the first ten, then every thousandth: a flood cannot fill the log).
  bool refused(const std::string& loop_id, const char* topic) {
    if (config::is_identifier(loop_id)) return false;
    if (++refused_ <= 10 || refused_ % 1000 == 0)
      spdlog::warn("{} sample dropped ({} so far): {}", topic, refused_,
                   config::identifier_problem(loop_id, "loop id").value_or(""));
    return true;
  }

  dds::Participant participant_;
  // Only the topics it reads: under DDS Security a participant may create only topics its
  // permissions name (deploy/security/make-pki.sh).
  dds::Topic<armpc_Status> status_topic_{participant_};
  dds::Topic<armpc_Move> move_topic_{participant_};
  dds::Topic<armpc_Performance> performance_topic_{participant_};
  dds::Topic<armpc_Trend> trend_topic_{participant_};
  // A deep reader history: a recording keeps every Status sample, also those published in a
  // burst between two polls (a Tuning applied in the middle of a fast lock-step run).
  dds::SampleReader<StatusSample> statuses_{participant_, status_topic_,
                                            dds::with_history_depth(dds::status_qos(std::chrono::seconds(3)), 256)};
  dds::SampleReader<MoveSample> moves_{participant_, move_topic_, dds::move_reader_qos(std::chrono::seconds(1))};
  dds::SampleReader<PerformanceSample> performances_{participant_, performance_topic_, dds::performance_qos()};
  // Best-effort like the writer; deeper than its keep-last 1 so a poll every 20 ms keeps every
  // point of a loop trending faster than that.
  dds::SampleReader<TrendSample> trends_{participant_, trend_topic_, dds::with_history_depth(dds::trend_qos(), 64)};
  std::map<std::string, monitor::TrendHistory> trend_;
  std::map<std::string, PerformanceSample> performance_;
  std::map<std::string, StatusSample> status_;
  std::map<std::string, std::chrono::steady_clock::time_point> received_;       // of each loop's last Status
  std::map<std::string, std::chrono::steady_clock::time_point> conflict_seen_;  // last Status reporting one
  std::map<std::string, LastMove> move_;
  std::uint64_t refused_ = 0;
  std::function<void(const MoveSample&)> on_move_;
};

bool running(std::chrono::steady_clock::time_point end, bool forever) {
  return !g_stop && (forever || std::chrono::steady_clock::now() < end);
}

int watch(int domain, int period_ms, double duration, std::chrono::milliseconds stale_after) {
  Monitor mon(domain);
  const bool forever = duration <= 0.0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(duration * 1e3));
  auto next = std::chrono::steady_clock::now();
  while (running(end, forever)) {
    mon.poll();
    if (std::chrono::steady_clock::now() >= next) {
      std::ostringstream os;
      mon.print_table(os, stale_after);
      std::cout << os.str() << std::endl;
      next += std::chrono::milliseconds(period_ms);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return 0;
}

int record(int domain, const std::string& path, double duration) {
  std::ofstream out(path);
  if (!out) {
    spdlog::error("cannot write {}", path);
    return 1;
  }
  out << "time_s,loop,state,alpha,controller_low,controller_high,accepted,answered,rejected,tunings_applied,"
         "setpoints_applied,solver_fallbacks,deadline_missed,samples_lost,mean_solve_us,p99_solve_us,max_solve_us,"
         "last_solve_us,mean_abs_tracking_error,status_seq,prediction_residual,saturation\n";
  Monitor mon(domain);
  const bool forever = duration <= 0.0;
  const auto start = std::chrono::steady_clock::now();
  const auto end = start + std::chrono::milliseconds(static_cast<long>(duration * 1e3));
  long rows = 0;
  while (running(end, forever)) {
    const long before = rows;
    mon.poll([&](const StatusSample& s) {
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const LastMove* lm = mon.last_move(s.loop_id);
      out << t << ',' << s.loop_id << ',' << to_string(s.state) << ',' << s.alpha << ',' << s.controller_low << ','
          << s.controller_high << ',' << s.counters.accepted << ',' << s.counters.answered << ','
          << s.counters.rejected.total() << ',' << s.counters.tunings_applied << ',' << s.counters.setpoints_applied
          << ',' << s.counters.solver_fallbacks << ',' << s.counters.deadline_missed << ',' << s.counters.samples_lost
          << ',' << s.metrics.mean_solve_time_us << ',' << s.metrics.p99_solve_time_us << ','
          << s.metrics.max_solve_time_us << ',' << (lm ? lm->solve_us : 0.0) << ',' << s.metrics.mean_abs_tracking_error
          << ',' << s.seq << ',' << s.metrics.prediction_residual << ',' << s.metrics.saturation << '\n';
      ++rows;
    });
    if (rows != before) out.flush();  // rows are on disk as they arrive: `tail -f` works, a kill loses nothing
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  out.flush();
  spdlog::info("{} Status rows written to {}", rows, path);
  std::cerr << rows << " Status rows written to " << path << "\n";
  return out ? 0 : 1;
}

// The overview page: one row per loop, reloaded every 2 s; no script, no asset from elsewhere.
std::string overview_page(const Monitor& mon, std::chrono::milliseconds stale_after) {
  std::ostringstream os;
  os << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><meta http-equiv=\"refresh\" content=\"2\">"
        "<title>armpc loops</title><style>body{font-family:sans-serif}td,th{padding:2px 8px;text-align:right}"
        "td:first-child{text-align:left}.stale{color:#a00}</style></head><body>\n<h1>armpc loops</h1>\n"
        "<table><tr><th>loop</th><th>state</th><th>alpha</th><th>accepted</th><th>answered</th><th>rejected</th>"
        "<th>deadline missed</th><th>harris</th><th>LQG distance</th><th>last error</th></tr>\n";
  for (const auto& [id, s] : mon.statuses()) {
    const bool stale = mon.status_age(id) > stale_after;
    const auto p = mon.performances().find(id);
    std::string harris = "-", distance = "-";
    if (p != mon.performances().end()) {
      harris.clear();
      for (double v : p->second.harris_index) harris += (harris.empty() ? "" : " ") + config::format_number(v);
      distance =
          config::format_number(p->second.lqg_log_distance) + (p->second.model_mismatch ? " MODEL MISMATCH" : "");
    }
    os << "<tr" << (stale ? " class=\"stale\"" : "") << "><td><a href=\"/loop/" << monitor::html_escaped(id) << "\">"
       << monitor::html_escaped(id) << "</a></td><td>" << (stale ? "stale" : to_string(s.state)) << "</td><td>"
       << config::format_number(s.alpha) << "</td><td>" << s.counters.accepted << "</td><td>" << s.counters.answered
       << "</td><td>" << s.counters.rejected.total() << "</td><td>" << s.counters.deadline_missed << "</td><td>"
       << monitor::html_escaped(harris) << "</td><td>" << monitor::html_escaped(distance) << "</td><td>"
       << monitor::html_escaped(s.last_error) << "</td></tr>\n";
  }
  os << "</table>\n<p><a href=\"/metrics\">/metrics</a> (Prometheus text)</p></body></html>\n";
  return os.str();
}

// What `serve` needs besides the DDS side: the page's options, who it writes Tuning as.
struct ServeOptions {
  std::string listen = "127.0.0.1:8080";
  double duration = 0.0;
  std::chrono::milliseconds stale_after{3000};
  monitor::PageOptions page;
  std::string requester = "armpc-monitor";
  std::chrono::milliseconds event_period{250};
};

// The alpha slider's Tuning writer, or why there is none: under DDS Security a participant may
// create only the topics its permissions grant, and the monitor's identity grants no Tuning.
struct SliderWriter {
  std::optional<supervisor::TuningWriter> writer;
  std::string note;
  explicit SliderWriter(const dds::Participant& participant) {
    try {
      writer.emplace(participant);
      writer->newest("");  // reads the topic's history now, not at the first order
    } catch (const std::exception& e) {
      note = "alpha slider disabled: this monitor may not write Tuning (" + config::escaped(e.what(), 160) +
             "); under DDS Security run armpc-monitor serve with the supervisor's credentials";
      spdlog::warn("{}", note);
    }
  }
};

monitor::LoopView loop_view(const Monitor& mon, const std::string& id, const SliderWriter& slider,
                            std::chrono::milliseconds stale_after, std::uint64_t trend_after) {
  monitor::LoopView v;
  v.loop_id = id;
  if (const auto s = mon.statuses().find(id); s != mon.statuses().end()) {
    v.status = s->second;
    v.status_age_s = std::chrono::duration<double>(mon.status_age(id)).count();
    v.stale = mon.status_age(id) > stale_after;
  }
  if (const auto p = mon.performances().find(id); p != mon.performances().end()) v.performance = p->second;
  if (const monitor::TrendHistory* t = mon.trend(id)) v.trend = t->since(trend_after);
  v.tuning_enabled = slider.writer.has_value();
  v.tuning_note = slider.note;
  return v;
}

// POST /tuning with loop=ID&alpha=A (a form body): a Tuning for the loop's current pair, alpha in the certified
// range, through the supervisor's seq rules. 200 with the seq; 400 / 403 / 404 naming what is wrong.
void order_alpha(Monitor& mon, SliderWriter& slider, const std::string& requester, const httplib::Request& req,
                 httplib::Response& res) {
  auto refuse = [&](int code, const std::string& why) {
    res.status = code;
    res.set_content(why, "text/plain; charset=utf-8");
  };
  const std::string loop = req.get_param_value("loop"), text = req.get_param_value("alpha");
  if (auto problem = config::identifier_problem(loop, "loop")) return refuse(400, config::escaped(*problem, 200));
  const auto s = mon.statuses().find(loop);
  if (s == mon.statuses().end()) return refuse(404, "no Status of loop " + loop + " seen");
  if (!slider.writer) return refuse(403, slider.note);
  std::size_t used = 0;
  double alpha = NAN;
  try {
    alpha = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  const monitor::AlphaRange range = monitor::certified_alpha_range(s->second);
  if (used == 0 || used != text.size())
    return refuse(400, "alpha \"" + config::escaped(text, 40) + "\" is not a number");
  if (auto problem = monitor::alpha_problem(range, alpha)) return refuse(400, *problem);
  TuningSample t;
  t.loop_id = loop;
  t.alpha = alpha;
  t.controller_low = s->second.controller_low;
  t.controller_high = s->second.controller_high;
  slider.writer->publish(t, dds::now_ns(), requester);
  spdlog::info("loop {}: tuning seq {} alpha {} from the page", loop, t.seq, alpha);
  res.set_content("tuning seq " + std::to_string(t.seq) + " alpha " + config::format_number(alpha),
                  "text/plain; charset=utf-8");
}

// The host and port of --listen HOST:PORT (port 0: any free one), or nothing when it is not that.
std::optional<std::pair<std::string, int>> listen_address(const std::string& listen) {
  const auto colon = listen.rfind(':');
  int port = -1;
  try {
    if (colon != std::string::npos) port = std::stoi(listen.substr(colon + 1));
  } catch (const std::exception&) {}
  if (colon == std::string::npos || port < 0 || port > 65535) return std::nullopt;
  return std::make_pair(listen.substr(0, colon), port);
}

// What the HTTP threads share with the DDS side: the DDS side polls, the HTTP threads read,
// under the one mutex.
struct Served {
  Served(int domain, const ServeOptions& o) : options(o), mon(domain), slider(mon.participant()) {
    mon.on_move([this](const MoveSample& m) { loops[m.loop_id].on_move(m); });
  }
  const ServeOptions& options;
  Monitor mon;
  SliderWriter slider;
  std::mutex mutex;
  std::atomic<bool> stopping{false};
  std::map<std::string, monitor::LoopMetrics> loops;
};

// GET /metrics: every loop's figures in the Prometheus text format.
void answer_metrics(Served& s, httplib::Response& res) {
  std::lock_guard<std::mutex> lock(s.mutex);
  for (const auto& [id, status] : s.mon.statuses()) {
    monitor::LoopMetrics& l = s.loops[id];
    l.status = status;
    l.status_age_s = std::chrono::duration<double>(s.mon.status_age(id)).count();
    l.stale = s.mon.status_age(id) > s.options.stale_after;
  }
  for (const auto& [id, p] : s.mon.performances()) s.loops[id].performance = p;
  std::ostringstream os;
  monitor::write_prometheus(os, s.loops);
  res.set_content(os.str(), "text/plain; version=0.0.4; charset=utf-8");
}

// GET /events?loop=ID: server-sent events, one per event period with what changed since the
// last one.
void stream_events(Served& s, const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.get_param_value("loop");
  if (auto problem = config::identifier_problem(id, "loop")) {
    res.status = 400;
    res.set_content(config::escaped(*problem, 200), "text/plain; charset=utf-8");
    return;
  }
  res.set_header("Cache-Control", "no-cache");
  auto sent = std::make_shared<std::uint64_t>(0);  // the newest Trend seq this client has
  res.set_chunked_content_provider("text/event-stream", [&s, id, sent](std::size_t offset, httplib::DataSink& sink) {
    if (offset > 0) std::this_thread::sleep_for(s.options.event_period);
    if (s.stopping) return false;
    std::string data;
    {
      std::lock_guard<std::mutex> lock(s.mutex);
      const monitor::LoopView v = loop_view(s.mon, id, s.slider, s.options.stale_after, *sent);
      if (!v.trend.empty()) *sent = v.trend.back().seq;
      data = "data: " + monitor::loop_event_json(v, s.options.page) + "\n\n";
    }
    return sink.write(data.data(), data.size());
  });
}

// The pages, the script, the metrics, the event stream and the slider's POST.
void add_routes(httplib::Server& http, Served& s) {
  http.Get("/metrics", [&s](const httplib::Request&, httplib::Response& res) { answer_metrics(s, res); });
  http.Get("/", [&s](const httplib::Request&, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(s.mutex);
    res.set_content(overview_page(s.mon, s.options.stale_after), "text/html; charset=utf-8");
  });
  http.Get(R"(/loop/([^/]+))", [](const httplib::Request& req, httplib::Response& res) {
    const std::string id = req.matches[1];
    if (auto problem = config::identifier_problem(id, "loop")) {
      res.status = 404;
      res.set_content(monitor::html_escaped(*problem), "text/plain; charset=utf-8");
      return;
    }
    res.set_content(monitor::loop_page(id), "text/html; charset=utf-8");
  });
  http.Get("/assets/loop.js", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(monitor::loop_script, "text/javascript; charset=utf-8");
  });
  http.Get("/events", [&s](const httplib::Request& req, httplib::Response& res) { stream_events(s, req, res); });
  http.Post("/tuning", [&s](const httplib::Request& req, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(s.mutex);
    order_alpha(s.mon, s.slider, s.options.requester, req, res);
  });
}

// armpc-monitor serve: the DDS side polls here until the duration ends (or a signal); the
// HTTP threads answer meanwhile.
int serve(int domain, const ServeOptions& o) {
  const auto address = listen_address(o.listen);
  if (!address) {
    std::cerr << "armpc-monitor serve: --listen must be HOST:PORT (port 0: any free one), got '"
              << config::escaped(o.listen) << "'\n";
    return 2;
  }
  const std::string host = address->first;
  const int port = address->second;
  Served served(domain, o);
  httplib::Server http;
  // A connection holds a worker thread for as long as it is open: each page's event stream, and
  // every idle keep-alive socket a browser opens ahead. The default 8 threads would make a page
  // wait for the keep-alive timeout of another's idle sockets.
  http.new_task_queue = [] { return new httplib::ThreadPool(32); };
  http.set_keep_alive_timeout(2);
  // Every asset is this server's own: a browser loads nothing from elsewhere, and takes no reply
  // for another type than the one it says.
  http.set_default_headers({{"Content-Security-Policy", "default-src 'self'; style-src 'self' 'unsafe-inline'"},
                            {"X-Content-Type-Options", "nosniff"}});
  add_routes(http, served);
  const int bound = port == 0 ? http.bind_to_any_port(host) : (http.bind_to_port(host, port) ? port : -1);
  if (bound <= 0) {
    std::cerr << "armpc-monitor serve: cannot listen on " << config::escaped(o.listen) << "\n";
    return 1;
  }
  std::thread server([&http] { http.listen_after_bind(); });
  std::cout << "armpc-monitor: serving http://" << host << ":" << bound << "/ (metrics at /metrics)" << std::endl;
  const bool forever = o.duration <= 0.0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(o.duration * 1e3));
  while (running(end, forever)) {
    {
      std::lock_guard<std::mutex> lock(served.mutex);
      served.mon.poll();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  served.stopping = true;
  http.stop();
  server.join();
  return 0;
}

// The gnuplot program of every plot: fixed text. The PNG, the loop's rows and its id reach it as
// the string arguments ARG1..ARG3 of `gnuplot -c` (absolute paths, so neither can start with
// gnuplot's '<' or '|' pipe prefixes), never as script text, and gnuplot is started without a
// shell: nothing from a recording is ever parsed as a command.
constexpr const char* plot_program =
    "set terminal pngcairo size 1000,700 noenhanced\nset output ARG1\nset datafile separator ','\nset grid\n"
    "set multiplot layout 2,1 title 'armpc-monitor: '.ARG3\n"
    "set ylabel 'alpha'\nset yrange [-0.05:1.05]\n"
    "plot ARG2 using 1:4 with steps lw 2 title 'alpha'\n"
    "set ylabel 'count'\nset autoscale y\nset xlabel 'time (s)'\n"
    "plot ARG2 using 1:8 with lines lw 2 title 'answered', '' using 1:9 with lines title 'rejected', "
    "'' using 1:13 with lines title 'deadline missed'\n"
    "unset multiplot\n";

// A private scratch directory, removed with its files when the plot is done.
class ScratchDir {
 public:
  ScratchDir() {
    std::string pattern =
        std::filesystem::absolute(std::filesystem::temp_directory_path() / "armpc-monitor-plot-XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("cannot create a scratch directory in " + pattern);
    path_ = pattern;
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

int plot(const std::string& csv, const std::string& dir) {
  std::ifstream in(csv);
  if (!in) {
    std::cerr << "cannot read " << csv << "\n";
    return 2;
  }
  long refused = 0;
  const std::map<std::string, std::string> rows = monitor::rows_by_loop(in, csv, std::cerr, refused);
  if (rows.empty()) {
    std::cerr << csv << ": no Status rows" << (refused ? " with a valid loop id" : "") << "\n";
    return refused ? 2 : 1;
  }
  const ScratchDir scratch;
  const std::string program = scratch.file("plot.gp");
  std::ofstream(program) << plot_program;
  int rc = 0;
  for (const auto& [loop, data] : rows) {
    const std::string png = monitor::plot_file(dir, loop).string();
    const std::string rows_file = scratch.file(loop + ".csv");
    std::ofstream(rows_file) << data;
    if (clients::run_gnuplot({"gnuplot", "-c", program, png, rows_file, loop})) {
      std::cout << "plot: " << png << "\n";
    } else {
      std::cerr << "gnuplot failed for loop " << loop << "\n";
      rc = 1;
    }
  }
  return refused && rc == 0 ? 2 : rc;
}

// The command line: the verb and every option (each verb reads those it needs).
struct MonitorCommand {
  enum class Verb { watch, record, serve, plot } verb = Verb::watch;
  int domain = -1, period_ms = 1000, stale_after_ms = 3000;
  double duration = 0.0;
  std::string log_level = "warn", csv, recording, out_dir = ".";
  ServeOptions serve;
};

// Parses the command line into c; an exit code when the program ends here (help, version, a
// usage error).
std::optional<int> read_command_line(int argc, char** argv, MonitorCommand& c) {
  CLI::App app{"armpc-monitor: live Status of every loop, recording and plots"};
  app.fallthrough();  // inherited by the subcommands: --domain, --duration, ... also after them
  ServeOptions& so = c.serve;
  app.add_option("--domain", c.domain, "DDS domain id")->check(CLI::Range(0, 230));
  app.add_option("--log-level", c.log_level)->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_option("--period-ms", c.period_ms, "table period (watch)")->check(CLI::Range(50, 60000));
  app.add_option("--duration", c.duration, "seconds to run; 0 until SIGINT")
      ->check(CLI::Range(0.0, config::max_duration_s));
  app.add_subcommand("watch", "live table (the default)");
  app.add_option("--stale-after-ms", c.stale_after_ms, "a loop without Status for this long shows as stale (watch)")
      ->check(CLI::Range(100, 3600000));
  auto* record_cmd = app.add_subcommand("record", "write every Status sample to a CSV");
  record_cmd->add_option("--csv", c.csv, "output CSV")->required();
  auto* serve_cmd = app.add_subcommand("serve",
                                       "HTTP: an overview page, a page per loop (trends, alarms, the alpha slider) "
                                       "and GET /metrics (Prometheus text)");
  serve_cmd->add_option("--listen", so.listen, "HOST:PORT to listen on (port 0: any free one, printed)");
  serve_cmd
      ->add_option("--harris-alarm", so.page.harris_alarm, "a Harris index below this is an alarm on the loop's page")
      ->check(CLI::Range(0.0, 1.0));
  serve_cmd->add_option("--requester", so.requester, "the name the alpha slider's Tuning samples carry")
      ->check(
          CLI::Validator([](std::string& v) { return config::identifier_problem(v, "requester").value_or(""); }, "ID"));
  auto* plot_cmd = app.add_subcommand("plot", "gnuplot PNGs of a recording");
  plot_cmd->add_option("recording", c.recording, "CSV written by record")->required();
  plot_cmd->add_option("--out", c.out_dir, "directory of the PNGs (must exist)")->check(CLI::ExistingDirectory);
  app.require_subcommand(0, 1);
  config::add_version_flag(app, "armpc-monitor");
  if (const auto rc = config::parse_command_line(app, argc, argv)) return rc;
  if (*plot_cmd) c.verb = MonitorCommand::Verb::plot;
  else if (*record_cmd) c.verb = MonitorCommand::Verb::record;
  else if (*serve_cmd) c.verb = MonitorCommand::Verb::serve;
  so.duration = c.duration;
  so.stale_after = std::chrono::milliseconds(c.stale_after_ms);
  return std::nullopt;
}

// Runs the verb; its exit code.
int run(const MonitorCommand& c) {
  switch (c.verb) {
    case MonitorCommand::Verb::plot: return plot(c.recording, c.out_dir);
    case MonitorCommand::Verb::record: return record(c.domain, c.csv, c.duration);
    case MonitorCommand::Verb::serve: return serve(c.domain, c.serve);
    case MonitorCommand::Verb::watch: break;
  }
  return watch(c.domain, c.period_ms, c.duration, std::chrono::milliseconds(c.stale_after_ms));
}

}  // namespace

int main(int argc, char** argv) {
  MonitorCommand command;
  if (const auto rc = read_command_line(argc, argv, command)) return *rc;
  spdlog::set_default_logger(spdlog::stderr_color_mt("armpc-monitor"));
  spdlog::set_level(spdlog::level::from_str(command.log_level));
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    return run(command);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    std::cerr << "armpc-monitor: " << e.what() << "\n";
    return 1;
  }
}
