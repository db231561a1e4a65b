// Soak driver (deploy/soak.sh): drives one loop of a running armpc-service in lock-step over DDS
// for many samples with faults sprinkled in, and watches the service's memory.
//
//   armpc_soak_driver --config LOOPS.yaml --loop ID --service-pid PID [--samples 1000000]
//                     [--fault-every 50] [--setpoint-every 500] [--tuning-every 1000]
//                     [--rss-every 10000] [--warmup 0.1] [--rss-tolerance 0.05] [--seed 1]
//                     [--rss-csv FILE] [--timeout 10]
//
// The plant is the loop's own transfer function (core/sim), so the loop really controls something.
// Before about one good sample in `fault-every` it injects one fault, in turn: a NaN output, a
// duplicate of the last accepted sample, a reordered (older) seq, a wrong-length output, a stale
// stamp; and it publishes a new setpoint and a new alpha (Tuning) now and then. It checks
//   - every accepted measurement is answered by exactly one Move carrying its seq, in time;
//   - no Move answers a rejected sample, and every rejection is counted in Status under its reason;
//   - every Move is finite, |du| within the rate limits, u within the absolute limits;
//   - the service's counters at the end equal what was sent;
//   - the service's RSS (VmRSS of /proc/PID/status, sampled every rss-every samples) stays within
//     rss-tolerance of its value at the end of the warm-up (the first `warmup` share of samples).
// Prints a summary; exit 0 when every check held, 1 when one failed, 2 on bad arguments.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "config/loop_config.hpp"
#include "core/sim/plant.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

using namespace armpc;

namespace {

enum class Fault { nan, duplicate, reordered, dimension, stale };
constexpr int fault_kinds = 5;
const char* name(Fault f) {
  switch (f) {
    case Fault::nan: return "nonfinite";
    case Fault::duplicate: return "duplicate";
    case Fault::reordered: return "reordered";
    case Fault::dimension: return "dimension";
    case Fault::stale: return "stale";
  }
  return "?";
}
std::uint64_t counter(const RejectCounters& r, Fault f) {
  switch (f) {
    case Fault::nan: return r.nonfinite;
    case Fault::duplicate: return r.duplicate;
    case Fault::reordered: return r.reordered;
    case Fault::dimension: return r.dimension;
    case Fault::stale: return r.stale;
  }
  return 0;
}

long rss_kb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

struct Options {
  std::string config, loop, rss_csv;
  int service_pid = 0;
  long samples = 1000000, fault_every = 50, setpoint_every = 500, tuning_every = 1000, rss_every = 10000;
  double warmup = 0.1, rss_tolerance = 0.05, timeout = 10.0;
  unsigned seed = 1;
};

class Driver {
 public:
  Driver(const Options& o, const config::LoopConfig& loop)
      : o_(o),
        loop_(loop),
        plant_(loop.model.transfer_function),
        measurements_(participant_, topics_.measurement, dds::measurement_qos(ts())),
        tunings_(participant_, topics_.tuning, dds::tuning_qos()),
        setpoints_(participant_, topics_.setpoint, dds::setpoint_qos()),
        moves_(participant_, topics_.move, dds::move_qos(ts())),
        statuses_(participant_, topics_.status, dds::status_qos(std::chrono::seconds(3))),
        move_ready_(moves_.reader()),
        status_ready_(statuses_.reader()),
        waitset_(participant_),
        rng_(o.seed) {
    waitset_.attach(move_ready_, 1);
    waitset_.attach(status_ready_, 2);
    ny_ = plant_.ny();
    nu_ = plant_.nu();
  }

  int run() {
    if (!connect()) return 1;
    plant_.reset(Vector::Zero(nu_));
    seq_ = status_.counters.accepted == 0 ? 0 : 1000;  // a fresh loop, or continue past its history
    tuning_seq_ = setpoint_seq_ = static_cast<std::uint64_t>(dds::now_ns() / 1000);
    const StatusCounters base = status_.counters;
    const long warmup_end = static_cast<long>(o_.warmup * static_cast<double>(o_.samples));
    std::ofstream csv;
    if (!o_.rss_csv.empty()) {
      csv.open(o_.rss_csv);
      csv << "sample,rss_kb\n";
    }
    auto sample_rss = [&](long k) {
      const long kb = rss_kb(o_.service_pid);
      rss_.emplace_back(k, kb);
      if (csv) csv << k << ',' << kb << '\n';
    };
    sample_rss(0);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    long next_fault = 1 + static_cast<long>(uniform(rng_) * 2.0 * static_cast<double>(o_.fault_every));
    int fault_turn = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (long k = 1; k <= o_.samples && errors_ < 20; ++k) {
      if (k % o_.setpoint_every == 1 || o_.setpoint_every == 1) send_setpoint(std::round(uniform(rng_) * 12.0) / 10.0);
      if (k % o_.tuning_every == 0) send_tuning(std::round(uniform(rng_) * 100.0) / 100.0);
      if (k == next_fault && last_good_.seq != 0) {
        inject(static_cast<Fault>(fault_turn++ % fault_kinds));
        next_fault = k + 1 + static_cast<long>(uniform(rng_) * 2.0 * static_cast<double>(o_.fault_every));
      } else if (k == next_fault) {
        ++next_fault;
      }
      good_sample();
      if (k % o_.rss_every == 0 || k == o_.samples) sample_rss(k);
      if (k == warmup_end) rss_warm_ = rss_.back().second;
      if (k % (o_.samples / 10 > 0 ? o_.samples / 10 : 1) == 0) {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("progress: %ld samples, %.0f s, rss %ld kB\n", k, s, rss_.back().second);
        std::fflush(stdout);
      }
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return summarize(base, secs);
  }

 private:
  static std::chrono::nanoseconds to_ns(double s) {
    return std::chrono::nanoseconds(static_cast<std::int64_t>(s * 1e9));
  }
  std::chrono::nanoseconds ts() const { return to_ns(loop_.sample_time); }

  void error(const std::string& what) {
    ++errors_;
    std::fprintf(stderr, "soak: ERROR %s\n", what.c_str());
  }

  bool connect() {
    const std::int64_t deadline = dds::now_ns() + 30'000'000'000;
    while (dds::now_ns() < deadline) {
      take_statuses();
      if (have_status_ && measurements_.writer().publication_matched().current_count >= 1 &&
          moves_.reader().subscription_matched().current_count >= 1 &&
          tunings_.writer().publication_matched().current_count >= 1 &&
          setpoints_.writer().publication_matched().current_count >= 1)
        return true;
      waitset_.wait(std::chrono::milliseconds(50));
    }
    error("no service for loop " + o_.loop + " within 30 s");
    return false;
  }

  void take_statuses() {
    statuses_.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id != o_.loop) return;
      status_ = s;
      have_status_ = true;
    });
  }
  // Moves are checked as they come; an unexpected one (a second answer, an answer to a rejected
  // sample) is an error.
  void take_moves() {
    moves_.take_each([&](const MoveSample& mv, const dds_sample_info_t&) {
      if (mv.loop_id != o_.loop) return;
      ++moves_received_;
      if (mv.seq != awaited_seq_ || answered_awaited_) {
        error("unexpected move for seq " + std::to_string(mv.seq) + " (awaiting " + std::to_string(awaited_seq_) +
              (answered_awaited_ ? ", already answered)" : ")"));
        return;
      }
      answered_awaited_ = true;
      move_ = mv;
    });
  }
  template <class Pred>
  bool wait_for(Pred&& pred) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(o_.timeout * 1e9);
    for (;;) {
      take_moves();
      take_statuses();
      if (pred()) return true;
      if (dds::now_ns() >= deadline) return false;
      waitset_.wait(std::chrono::milliseconds(20));
    }
  }

  void send_setpoint(double r) {
    SetpointSample s;
    s.loop_id = o_.loop;
    s.seq = ++setpoint_seq_;
    s.source_stamp_ns = dds::now_ns();
    s.r.assign(static_cast<std::size_t>(ny_), r);
    const std::uint64_t before = status_.counters.setpoints_applied;
    setpoints_.write(s);
    ++setpoints_sent_;
    if (!wait_for([&] { return status_.counters.setpoints_applied > before; })) error("setpoint not acknowledged");
  }
  void send_tuning(double alpha) {
    TuningSample t;
    t.loop_id = o_.loop;
    t.seq = ++tuning_seq_;
    t.source_stamp_ns = dds::now_ns();
    t.requester = "soak";
    t.alpha = alpha;
    const std::uint64_t before = status_.counters.tunings_applied;
    tunings_.write(t);
    ++tunings_sent_;
    if (!wait_for([&] { return status_.counters.tunings_applied > before && status_.alpha == alpha; }))
      error("tuning not acknowledged");
  }

  void inject(Fault f) {
    MeasurementSample m = last_good_;
    m.source_stamp_ns = dds::now_ns();
    switch (f) {
      case Fault::nan:  // a sensor glitch: this seq is lost, the next good one re-anchors
        m.seq = ++seq_;
        m.y[0] = std::numeric_limits<double>::quiet_NaN();
        break;
      case Fault::duplicate:  // the last accepted sample again, as sent
        m.source_stamp_ns = last_good_.source_stamp_ns;
        break;
      case Fault::reordered: m.seq = last_good_.seq - 1; break;
      case Fault::dimension:
        m.seq = ++seq_;
        m.y.push_back(0.0);
        break;
      case Fault::stale:
        m.seq = ++seq_;
        m.source_stamp_ns -= 30'000'000'000;
        break;
    }
    const std::uint64_t before = counter(status_.counters.rejected, f);
    awaited_seq_ = m.seq;
    answered_awaited_ = f == Fault::duplicate;  // any move for it now would be a second answer
    measurements_.write(m);
    ++faults_[static_cast<int>(f)];
    if (!wait_for([&] { return counter(status_.counters.rejected, f) > before && status_.last_reject_seq == m.seq; }))
      error(std::string("fault ") + name(f) + " seq " + std::to_string(m.seq) + " not reported as rejected");
  }

  void good_sample() {
    const Vector& y = plant_.measure();
    const Vector& u_prev = plant_.applied_input();
    MeasurementSample& m = last_good_;
    m.loop_id = o_.loop;
    m.seq = ++seq_;
    m.source_stamp_ns = dds::now_ns();
    m.y.assign(y.data(), y.data() + y.size());
    m.u_applied.assign(u_prev.data(), u_prev.data() + u_prev.size());
    m.measured_disturbance.clear();
    awaited_seq_ = m.seq;
    answered_awaited_ = false;
    measurements_.write(m);
    ++good_sent_;
    if (!wait_for([&] { return answered_awaited_; })) {
      error("no move for seq " + std::to_string(m.seq));
      plant_.apply(u_prev);
      return;
    }
    ++answered_;
    const MoveLimits& lim = loop_.design.limits;
    Vector u(nu_);
    for (int j = 0; j < nu_; ++j) {
      const double du = move_.du[static_cast<std::size_t>(j)], uj = move_.u[static_cast<std::size_t>(j)];
      if (!std::isfinite(du) || !std::isfinite(uj)) error("non-finite move at seq " + std::to_string(m.seq));
      if (du < lim.du_min(j) || du > lim.du_max(j) || uj < lim.u_min(j) || uj > lim.u_max(j)) {
        ++out_of_limits_;
        error("move outside the limits at seq " + std::to_string(m.seq) + ": du " + std::to_string(du) + " u " +
              std::to_string(uj));
      }
      u(j) = uj;
    }
    plant_.apply(u);
  }

  int summarize(const StatusCounters& base, double secs) {
    // The final Status (the service publishes on every rejection and at least every status period).
    wait_for([&] { return status_.counters.answered - base.answered >= static_cast<std::uint64_t>(answered_); });
    const StatusCounters& c = status_.counters;
    const std::uint64_t accepted = c.accepted - base.accepted, answered = c.answered - base.answered;
    std::printf("samples: %ld good sent, %ld answered, %ld moves received, %.0f s (%.0f samples/s)\n", good_sent_,
                answered_, moves_received_, secs, static_cast<double>(good_sent_) / secs);
    std::printf("service: accepted %llu, answered %llu, samples lost %llu, tunings %llu, setpoints %llu\n",
                static_cast<unsigned long long>(accepted), static_cast<unsigned long long>(answered),
                static_cast<unsigned long long>(c.samples_lost - base.samples_lost),
                static_cast<unsigned long long>(c.tunings_applied - base.tunings_applied),
                static_cast<unsigned long long>(c.setpoints_applied - base.setpoints_applied));
    if (accepted != static_cast<std::uint64_t>(good_sent_) || answered != accepted)
      error("service counters: accepted " + std::to_string(accepted) + ", answered " + std::to_string(answered) +
            ", good samples sent " + std::to_string(good_sent_));
    if (moves_received_ != answered_) error("moves received != good samples answered");
    if (c.tunings_applied - base.tunings_applied != static_cast<std::uint64_t>(tunings_sent_))
      error("tunings applied != sent");
    std::printf("faults:");
    for (int f = 0; f < fault_kinds; ++f) {
      const std::uint64_t counted =
          counter(c.rejected, static_cast<Fault>(f)) - counter(base.rejected, static_cast<Fault>(f));
      std::printf(" %s %ld (counted %llu)", name(static_cast<Fault>(f)), faults_[f],
                  static_cast<unsigned long long>(counted));
      if (counted != static_cast<std::uint64_t>(faults_[f]))
        error(std::string("rejections counted for ") + name(static_cast<Fault>(f)));
    }
    std::printf("\nmoves outside the limits or not finite: %ld\n", out_of_limits_);
    long lo = std::numeric_limits<long>::max(), hi = 0;
    for (const auto& [k, kb] : rss_)
      if (k >= static_cast<long>(o_.warmup * static_cast<double>(o_.samples))) {
        lo = std::min(lo, kb);
        hi = std::max(hi, kb);
      }
    const long warm = rss_warm_ > 0 ? rss_warm_ : rss_.front().second;
    const double growth = warm > 0 ? static_cast<double>(hi - warm) / static_cast<double>(warm) : 0.0;
    std::printf("rss: start %ld kB, after warm-up %ld kB, then min %ld kB max %ld kB (%+.2f %%), end %ld kB\n",
                rss_.front().second, warm, lo, hi, 100.0 * growth, rss_.back().second);
    if (warm <= 0) error("could not read the service's RSS");
    else if (growth > o_.rss_tolerance || static_cast<double>(warm - lo) / static_cast<double>(warm) > o_.rss_tolerance)
      error("RSS not flat within " + std::to_string(100.0 * o_.rss_tolerance) + " % after warm-up");
    std::printf("result: %s (%ld errors)\n", errors_ == 0 ? "PASS" : "FAIL", errors_);
    return errors_ == 0 ? 0 : 1;
  }

  const Options& o_;
  const config::LoopConfig& loop_;
  sim::TransferFunctionPlant plant_;
  dds::Participant participant_;
  dds::Topics topics_{participant_};
  dds::SampleWriter<MeasurementSample> measurements_;
  dds::SampleWriter<TuningSample> tunings_;
  dds::SampleWriter<SetpointSample> setpoints_;
  dds::SampleReader<MoveSample> moves_;
  dds::SampleReader<StatusSample> statuses_;
  dds::ReadCondition move_ready_, status_ready_;
  dds::WaitSet waitset_;
  std::mt19937 rng_;
  int ny_ = 0, nu_ = 0;
  StatusSample status_;
  bool have_status_ = false;
  MoveSample move_;
  MeasurementSample last_good_;
  std::uint64_t seq_ = 0, tuning_seq_ = 0, setpoint_seq_ = 0, awaited_seq_ = 0;
  bool answered_awaited_ = false;
  long good_sent_ = 0, answered_ = 0, moves_received_ = 0, out_of_limits_ = 0, errors_ = 0;
  long tunings_sent_ = 0, setpoints_sent_ = 0;
  long faults_[fault_kinds] = {};
  std::vector<std::pair<long, long>> rss_;
  long rss_warm_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"armpc_soak_driver: lock-step soak of one armpc-service loop with faults"};
  Options o;
  app.add_option("--config", o.config, "the service's loops file")->required();
  app.add_option("--loop", o.loop, "loop id")->required();
  app.add_option("--service-pid", o.service_pid, "PID of armpc-service (RSS from /proc/PID/status)")->required();
  app.add_option("--samples", o.samples, "good samples")->check(CLI::PositiveNumber);
  app.add_option("--fault-every", o.fault_every, "one fault per about this many samples")->check(CLI::PositiveNumber);
  app.add_option("--setpoint-every", o.setpoint_every, "new setpoint every N samples")->check(CLI::PositiveNumber);
  app.add_option("--tuning-every", o.tuning_every, "new alpha every N samples")->check(CLI::PositiveNumber);
  app.add_option("--rss-every", o.rss_every, "RSS sample every N samples")->check(CLI::PositiveNumber);
  app.add_option("--warmup", o.warmup, "share of the run before the RSS reference")->check(CLI::Range(0.0, 0.9));
  app.add_option("--rss-tolerance", o.rss_tolerance, "allowed relative RSS change after warm-up")
      ->check(CLI::PositiveNumber);
  app.add_option("--timeout", o.timeout, "wait for each answer (s)")->check(CLI::PositiveNumber);
  app.add_option("--seed", o.seed, "fault and setpoint schedule seed");
  app.add_option("--rss-csv", o.rss_csv, "write the RSS samples (sample, kB) here");
  CLI11_PARSE(app, argc, argv);
  try {
    const auto loops = config::load_loops_file(o.config);
    const auto it =
        std::find_if(loops.begin(), loops.end(), [&](const config::LoopConfig& l) { return l.loop_id == o.loop; });
    if (it == loops.end()) throw config::ConfigError(o.config, 0, "loops", "no loop " + o.loop);
    if (it->model.form != config::ModelForm::transfer_function)
      throw config::ConfigError(o.config, 0, "model", "the soak plant needs the loop's model as a transfer_function");
    Driver d(o, *it);
    return d.run();
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 1;
  }
}
