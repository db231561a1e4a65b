#include "metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace armpc::monitor {

namespace {

// Latency buckets from 10 us to 10 s: a move's solve and its time from measurement to answer.
std::vector<double> latency_bounds() {
  return {1e-5,   2.5e-5, 5e-5, 1e-4, 2.5e-4, 5e-4, 1e-3, 2.5e-3, 5e-3, 1e-2,
          2.5e-2, 5e-2,   0.1,  0.25, 0.5,    1,    2.5,  5,      10};
}

std::string number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// One metric family: HELP, TYPE, then its samples.
class Family {
 public:
  Family(std::ostream& out, const char* name, const char* type, const char* help) : out_(out), name_(name) {
    out_ << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n";
  }
  void sample(const std::string& labels, double value, const char* suffix = "") {
    out_ << name_ << suffix << "{" << labels << "} " << number(value) << "\n";
  }

 private:
  std::ostream& out_;
  const char* name_;
};

std::string loop_label(const std::string& id) { return "loop=\"" + escape_label_value(id) + "\""; }

void histogram(std::ostream& out, const char* name, const char* help, const std::map<std::string, LoopMetrics>& loops,
               const Histogram LoopMetrics::*member) {
  Family f(out, name, "histogram", help);
  for (const auto& [id, l] : loops) {
    const Histogram& h = l.*member;
    for (std::size_t i = 0; i < h.bounds().size(); ++i)
      f.sample(loop_label(id) + ",le=\"" + number(h.bounds()[i]) + "\"", static_cast<double>(h.cumulative(i)),
               "_bucket");
    f.sample(loop_label(id) + ",le=\"+Inf\"", static_cast<double>(h.count()), "_bucket");
    f.sample(loop_label(id), h.sum(), "_sum");
    f.sample(loop_label(id), static_cast<double>(h.count()), "_count");
  }
}

}  // namespace

Histogram::Histogram(std::vector<double> upper_bounds)
    : bounds_(std::move(upper_bounds)), per_bucket_(bounds_.size() + 1, 0) {}

void Histogram::observe(double value) {
  std::size_t i = 0;
  while (i < bounds_.size() && value > bounds_[i]) ++i;
  ++per_bucket_[i];
  ++count_;
  sum_ += value;
}

std::uint64_t Histogram::cumulative(std::size_t i) const {
  std::uint64_t c = 0;
  for (std::size_t j = 0; j <= i && j < per_bucket_.size(); ++j) c += per_bucket_[j];
  return c;
}

LoopMetrics::LoopMetrics() : solve(latency_bounds()), end_to_end(latency_bounds()) {}

void LoopMetrics::on_move(const MoveSample& m) {
  for (const ControllerSolve& c : m.controllers) {
    const auto p = static_cast<std::size_t>(c.path);
    if (p < moves_by_path.size()) ++moves_by_path[p];
  }
  solve.observe(static_cast<double>(m.total_solve_time_ns) * 1e-9);
  // Clocks of two hosts: a negative difference says they disagree, not that the move came first.
  end_to_end.observe(std::max(0.0, static_cast<double>(m.source_stamp_ns - m.measurement_stamp_ns) * 1e-9));
}

std::string escape_label_value(const std::string& value) {
  std::string out;
  for (const char c : value) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

namespace {

// The families of the loops' Status: state, staleness, alpha and the counters.
void write_status_families(std::ostream& out, const std::map<std::string, LoopMetrics>& loops) {
  {
    Family f(out, "armpc_loop_state", "gauge", "1 for the loop's state in its last Status, 0 for the others");
    for (const auto& [id, l] : loops) {
      if (!l.status) continue;
      for (const LoopState s : {LoopState::waiting, LoopState::running, LoopState::holding, LoopState::faulted})
        f.sample(loop_label(id) + ",state=\"" + to_string(s) + "\"", l.status->state == s ? 1.0 : 0.0);
    }
  }
  {
    Family f(out, "armpc_loop_stale", "gauge", "1 when the loop's Status stopped for longer than --stale-after-ms");
    for (const auto& [id, l] : loops) f.sample(loop_label(id), l.stale ? 1.0 : 0.0);
  }
  {
    Family f(out, "armpc_loop_status_age_seconds", "gauge", "time since the loop's last Status arrived");
    for (const auto& [id, l] : loops) f.sample(loop_label(id), l.status_age_s);
  }
  {
    Family f(out, "armpc_loop_alpha", "gauge", "alpha in force (Status)");
    for (const auto& [id, l] : loops)
      if (l.status) f.sample(loop_label(id), l.status->alpha);
  }
  struct Counter {
    const char* name;
    const char* help;
    std::uint64_t (*value)(const StatusSample&);
  };
  const Counter counters[] = {
      {"armpc_loop_measurements_accepted_total", "measurements that passed validation",
       [](const StatusSample& s) { return s.counters.accepted; }},
      {"armpc_loop_moves_answered_total", "moves published", [](const StatusSample& s) { return s.counters.answered; }},
      {"armpc_loop_samples_rejected_total", "samples refused (every reason)",
       [](const StatusSample& s) { return s.counters.rejected.total(); }},
      {"armpc_loop_tunings_applied_total", "Tuning orders applied",
       [](const StatusSample& s) { return s.counters.tunings_applied; }},
      {"armpc_loop_solver_fallbacks_total", "intervals answered by the clip stage",
       [](const StatusSample& s) { return s.counters.solver_fallbacks; }},
      {"armpc_loop_deadline_missed_total", "measurement deadlines missed",
       [](const StatusSample& s) { return s.counters.deadline_missed; }},
  };
  for (const Counter& c : counters) {
    Family f(out, c.name, "counter", c.help);
    for (const auto& [id, l] : loops)
      if (l.status) f.sample(loop_label(id), static_cast<double>(c.value(*l.status)));
  }
}

// The families of the Moves this monitor saw: solver stages and the two latency histograms.
void write_move_families(std::ostream& out, const std::map<std::string, LoopMetrics>& loops) {
  {
    Family f(out, "armpc_loop_solver_path_total", "counter",
             "controller solves by the solver stage that answered (Moves seen by this monitor)");
    for (const auto& [id, l] : loops)
      for (std::size_t p = 0; p < l.moves_by_path.size(); ++p)
        f.sample(loop_label(id) + ",path=\"" + to_string(static_cast<SolverPath>(p)) + "\"",
                 static_cast<double>(l.moves_by_path[p]));
  }
  histogram(out, "armpc_loop_solve_seconds", "a move's total solve time (Move.total_solve_time_ns)", loops,
            &LoopMetrics::solve);
  histogram(out, "armpc_loop_measurement_to_move_seconds",
            "from the measurement's source stamp to its Move's (service clock minus plant clock)", loops,
            &LoopMetrics::end_to_end);
}

// The families of the loops' live assessment (Performance).
void write_performance_families(std::ostream& out, const std::map<std::string, LoopMetrics>& loops) {
  {
    Family f(out, "armpc_loop_harris_index", "gauge",
             "minimum-variance index per output (1: minimum variance; Performance)");
    for (const auto& [id, l] : loops)
      if (l.performance)
        for (std::size_t i = 0; i < l.performance->harris_index.size(); ++i)
          f.sample(loop_label(id) + ",output=\"" + std::to_string(i) + "\"", l.performance->harris_index[i]);
  }
  {
    Family f(
        out, "armpc_loop_harris_multivariable_index", "gauge",
        "the loop's multivariable minimum-variance index (interactor-filtered error; loops of two or more outputs)");
    for (const auto& [id, l] : loops)
      if (l.performance && l.performance->harris_multivariable)
        f.sample(loop_label(id), l.performance->harris_multivariable_index);
  }
  {
    Family f(out, "armpc_loop_lqg_log_distance", "gauge",
             "distance of the loop's (var du, var y) to the design's LQG curve, log10 plane");
    for (const auto& [id, l] : loops)
      if (l.performance) f.sample(loop_label(id), l.performance->lqg_log_distance);
  }
  {
    Family f(out, "armpc_loop_model_mismatch", "gauge",
             "1 when measured variances differ from the design's beyond the ratio");
    for (const auto& [id, l] : loops)
      if (l.performance) f.sample(loop_label(id), l.performance->model_mismatch ? 1.0 : 0.0);
  }
}

}  // namespace

void write_prometheus(std::ostream& out, const std::map<std::string, LoopMetrics>& loops) {
  write_status_families(out, loops);
  write_move_families(out, loops);
  write_performance_families(out, loops);
}

}  // namespace armpc::monitor
