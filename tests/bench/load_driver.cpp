// armpc_load: drives one real armpc-service over DDS (loopback) and measures it (docs/benchmarks.md).
//
//   armpc_load latency --service EXE [--round-trips 2000] [--workers 1]
//       One 2x2 loop (Wood-Berry, two controllers blended at alpha 0.5: the Move carries two
//       controller reports, the payload of dds_pingpong), closed with a simulated plant in
//       lock-step: publish a Measurement, wait for the Move answering its seq, apply it, repeat.
//       Prints the sample-published -> move-received time (p50, p90, p99, max) and the
//       service's own time per step (Move.total_solve_time_ns).
//   armpc_load scale --service EXE --loops N [--rate 10] [--seconds 20] [--constrained] [--designs D] [--unbatched]
//       N SISO loops (thesis plant, time-scaled so that Ts = 1/rate is its Ts = 1 in samples,
//       two controllers), each plant publishing one Measurement per interval at its own phase
//       (spread evenly over the interval) and applying the Move that answers it, with output
//       noise (variance 1e-4); setpoints step through 0, 1, 0.3, 1.05 every 20 intervals per
//       loop (phases spread). --constrained adds |du| <= 0.05 and |u| <= 1.1, which bind after
//       every step (shortcut / active set / Ipopt answer; the Moves say which).
//       A deadline miss is a Move received more than Ts after its Measurement was published,
//       or never received; every loop's seq 1 must be answered within Ts too. Before the first
//       sample the driver waits until it is matched with the endpoints of every worker that
//       published a Status (as armpc-plant does). Prints misses, answer counts, latency, the
//       solver paths of the Moves, the service's CPU from /proc/PID/stat over the measured
//       window (in all and per thread name) and the driver's own. --designs D: the loops share
//       D designs (the conservative move weight varies; start-up certifies each once).
//       --unbatched: one datagram per Measurement (default: what is due at one wake-up of the
//       sender shares datagrams, dds::batch_writes, as a plant gateway sends many loops).
//   armpc_load search --service EXE [--rate 10] [--seconds 20] [--constrained] [--start 250] [--max 8000]
//       scale runs with N doubling from --start while clean (zero misses, every measurement
//       answered, nothing rejected, no measurement deadline missed at the service), then
//       bisection between the last clean and the first failing N (to 10 %).
//
// Every run starts its own armpc-service (fresh config in a temporary directory), ends it by
// its PID (SIGTERM, SIGKILL after a grace period), and uses the loopback Cyclone config
// (CYCLONEDDS_URI, defaulting to deploy/cyclonedds/loopback.xml) and the domain of
// ARMPC_DDS_DOMAIN (deploy/bench.sh uses 200..209). Lines starting with RESULT are read by
// deploy/bench.sh.
#include <CLI/CLI.hpp>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/model/transfer_function.hpp"
#include "core/sim/plant.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"
#include "../support/machine_load.hpp"
#include "../support/plant_fixtures.hpp"

using namespace armpc;
using armpc::testing::ChildProcess;
using armpc::testing::TempDir;

namespace {

std::chrono::nanoseconds to_ns(double seconds) {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(seconds * 1e9)));
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t i =
      std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1);
  return v[i];
}

// A /proc stat file (of a process or a thread): its command name and utime + stime in seconds
// (fields 2, 14 and 15; the name is in parentheses and may contain spaces). NaN when unreadable.
std::pair<std::string, double> stat_cpu_seconds(const std::filesystem::path& stat) {
  std::ifstream f(stat);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const auto open = text.find('('), close = text.rfind(')');
  if (open == std::string::npos || close == std::string::npos) return {std::string(), NAN};
  std::istringstream rest(text.substr(close + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  return {text.substr(open + 1, close - open - 1),
          static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK))};
}

double process_cpu_seconds(pid_t pid) { return stat_cpu_seconds("/proc/" + std::to_string(pid) + "/stat").second; }

// utime + stime per thread name of a process (/proc/PID/task/TID/stat; Cyclone names its
// threads: recvUC receives, tev sends heartbeats and acknowledgements and runs the deadline
// timers, dq.* deliver; armpc-service names its workers armpc-worker-N).
std::map<std::string, double> thread_cpu_seconds(pid_t pid) {
  std::map<std::string, double> out;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    const auto [name, seconds] = stat_cpu_seconds(task.path() / "stat");
    if (!name.empty()) out[name] += seconds;
  }
  return out;
}

using armpc::test::load_average;

struct ServiceRun {
  std::string exe;
  std::size_t workers = 1;
  bool realtime = false;  // service and driver under SCHED_RR 10 (as a control service is deployed)
};

std::vector<std::string> service_command(const ServiceRun& run, const std::string& config) {
  std::vector<std::string> argv;
  if (run.realtime) argv = {"/usr/bin/chrt", "-r", "10"};
  for (const char* a : {run.exe.c_str(), "--config", config.c_str(), "--workers"}) argv.emplace_back(a);
  argv.push_back(std::to_string(run.workers));
  argv.emplace_back("--log-level");
  argv.emplace_back("warn");
  return argv;
}

// armpc-service on a generated loops file; ended by its PID when this goes.
class Service {
 public:
  Service(const ServiceRun& run, const std::string& loops_yaml)
      : dir_("load"),
        config_(dir_.write("loops.yaml", loops_yaml)),
        child_(service_command(run, config_), dir_.file("service.log")) {}
  ~Service() { stop(); }
  pid_t pid() const { return child_.pid(); }
  bool running() { return child_.running(); }
  std::string log() const { return child_.log(); }
  int stop() { return child_.stop(); }

 private:
  TempDir dir_;
  std::string config_;
  ChildProcess child_;
};

// Waits for the service's Status of `loops` distinct loops and until this process's Measurement
// writer and Move reader are matched with the endpoints of every worker that wrote one (as
// armpc-plant does: matched with some service reader is not enough, seq 1 of a loop would then
// reach only the other worker). Throws when the service died or did not come up in `timeout`.
void wait_for_service(Service& service, dds::SampleReader<StatusSample>& statuses,
                      dds::Writer<armpc_Measurement>& measurements, dds::Reader<armpc_Move>& moves, std::size_t loops,
                      std::chrono::seconds timeout) {
  std::vector<std::string> seen;
  std::vector<dds_instance_handle_t> workers, matched;  // Status writers seen, and those matched
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (!service.running()) throw std::runtime_error("armpc-service exited during start-up:\n" + service.log());
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t& info) {
      seen.push_back(s.loop_id);
      if (std::find(workers.begin(), workers.end(), info.publication_handle) == workers.end())
        workers.push_back(info.publication_handle);
    });
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (dds_instance_handle_t w : workers)
      if (std::find(matched.begin(), matched.end(), w) == matched.end() &&
          dds::service_endpoints_matched(statuses.reader().handle(), w, measurements.handle(), moves.handle()))
        matched.push_back(w);
    if (seen.size() >= loops && matched.size() == workers.size()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  throw std::runtime_error("armpc-service: Status of " + std::to_string(seen.size()) + " of " + std::to_string(loops) +
                           " loops, endpoints of " + std::to_string(matched.size()) + " of " +
                           std::to_string(workers.size()) + " workers matched within " +
                           std::to_string(timeout.count()) + " s\n" + service.log());
}

// ---- latency ----------------------------------------------------------------------------

// The Wood-Berry column's loop (the runtime tests' model of it: delays in samples at Ts 1).
const std::string wood_berry_yaml = std::string("loops:\n  - loop_id: e2e-2x2\n    sample_time: 1.0") +
                                    armpc::testing::wood_berry_model_yaml + R"(    controllers:
      - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
      - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
    alpha: 0.5
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: false}
)";

int run_latency(const ServiceRun& run, int round_trips) {
  const TransferMatrix wb = armpc::test::wood_berry();
  sim::TransferFunctionPlant plant(wb, {}, {{0, 1e-4}, {1, 1e-4}}, 3);
  plant.reset(Vector::Zero(2));

  Service service(run, wood_berry_yaml);
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleWriter<MeasurementSample> measurements(participant, topics.measurement, dds::measurement_qos(to_ns(1.0)));
  dds::SampleWriter<SetpointSample> setpoints(participant, topics.setpoint, dds::setpoint_qos());
  dds::SampleReader<MoveSample> moves(participant, topics.move, dds::move_qos(to_ns(1.0)));
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  dds::ReadCondition move_ready(moves.reader());
  dds::WaitSet waitset(participant);
  waitset.attach(move_ready, 1);
  wait_for_service(service, statuses, measurements.writer(), moves.reader(), 1, std::chrono::seconds(60));

  SetpointSample sp;
  sp.loop_id = "e2e-2x2";
  sp.seq = 1;
  sp.r = {1.0, 0.5};
  setpoints.write(sp);

  MeasurementSample m;
  m.loop_id = "e2e-2x2";
  m.y.assign(2, 0.0);
  m.u_applied.assign(2, 0.0);
  std::vector<double> rtt_us, solve_us;
  rtt_us.reserve(static_cast<std::size_t>(round_trips));
  const int warmup = std::max(20, round_trips / 20);
  int lost = 0;
  Vector u = Vector::Zero(2);
  for (int k = 1; k <= warmup + round_trips; ++k) {
    const Vector& y = plant.measure();
    m.seq = static_cast<std::uint64_t>(k);
    for (int i = 0; i < 2; ++i) {
      m.y[static_cast<std::size_t>(i)] = y(i);
      m.u_applied[static_cast<std::size_t>(i)] = plant.applied_input()(i);
    }
    const std::int64_t t0 = dds::now_ns();
    m.source_stamp_ns = t0;
    measurements.write(m);
    bool answered = false;
    std::int64_t t1 = 0, solve = 0;
    const std::int64_t give_up = t0 + 2'000'000'000;
    while (!answered && dds::now_ns() < give_up) {
      waitset.wait_until(give_up);
      moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) {
        if (mv.seq != m.seq) return;
        t1 = dds::now_ns();
        answered = true;
        solve = mv.total_solve_time_ns;
        u << mv.u[0], mv.u[1];
      });
    }
    if (!answered) {
      ++lost;
      continue;
    }
    plant.apply(u);
    if (k > warmup) {
      rtt_us.push_back(static_cast<double>(t1 - t0) * 1e-3);
      solve_us.push_back(static_cast<double>(solve) * 1e-3);
    }
  }
  const int rc = service.stop();
  std::printf(
      "armpc_load latency: %d lock-step round trips (after %d warm-up) through armpc-service, loop 2x2, "
      "load average %s\n",
      round_trips, warmup, load_average().c_str());
  std::printf("| figure | p50 us | p90 us | p99 us | max us |\n|---|---|---|---|---|\n");
  std::printf("| sample published -> move received | %.1f | %.1f | %.1f | %.1f |\n", percentile(rtt_us, 0.5),
              percentile(rtt_us, 0.9), percentile(rtt_us, 0.99), percentile(rtt_us, 1.0));
  std::printf("| service step (Move.total_solve_time) | %.1f | %.1f | %.1f | %.1f |\n", percentile(solve_us, 0.5),
              percentile(solve_us, 0.9), percentile(solve_us, 0.99), percentile(solve_us, 1.0));
  std::printf("lost (no move within 2 s): %d; service exit status %d\n", lost, rc);
  std::printf("RESULT dds_e2e_service p50=%.2f p99=%.2f unit=us lost=%d\n", percentile(rtt_us, 0.5),
              percentile(rtt_us, 0.99), lost);
  std::printf("RESULT dds_e2e_service_step p50=%.2f p99=%.2f unit=us\n", percentile(solve_us, 0.5),
              percentile(solve_us, 0.99));
  return lost == 0 && rc == 0 ? 0 : 1;
}

// ---- scale ------------------------------------------------------------------------------

struct ScaleOptions {
  int loops = 100;
  double rate = 10.0;
  double seconds = 20.0;
  bool constrained = false;
  bool batch_writes = true;  // the sender's writes share datagrams per wake-up (--unbatched: one each)
  // The sender wakes at most once per send period and sends what is due (a plant gateway polls
  // its I/O at a fixed rate): at 10,000 loops at 10 Hz a sample is due every 10 us, and a wake-up
  // per sample would be a datagram and a system call per sample on each side.
  long send_period_us = 1000;
  int designs = 1;  // distinct designs among the loops (the conservative move weight varies)
};

struct ScaleResult {
  int loops = 0;
  long sent = 0, answered = 0, misses = 0, unanswered = 0, wrong_seq = 0;
  double p50_us = NAN, p99_us = NAN, max_us = NAN;
  double cpu_seconds = 0.0, wall_seconds = 0.0, driver_cpu_seconds = 0.0;
  std::map<std::string, double> thread_cpu;  // service CPU seconds per thread name
  std::array<long, 7> paths{};               // by SolverPath, per controller report
  std::uint64_t service_rejected = 0, service_deadline_missed = 0, service_lost = 0;
  double startup_seconds = 0.0;
  long first_answered = 0;                             // loops whose seq 1 was answered within Ts
  std::vector<std::pair<long, long>> short_intervals;  // (seq, moves missing or late) where any were
  std::array<double, 6> sender_lag_ms{};  // the first intervals: the latest a measurement left after its phase
  bool clean() const {
    return misses == 0 && unanswered == 0 && answered == sent && service_rejected == 0 &&
           service_deadline_missed == 0 && first_answered == loops;
  }
};

std::string loop_name(int i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "s%05d", i);
  return buf;
}

std::string scale_yaml(const ScaleOptions& o) {
  const double ts = 1.0 / o.rate;
  std::ostringstream y;
  y.precision(17);
  // The thesis plant with s scaled by Ts: the same discrete plant as at Ts = 1.
  y << "loops:\n";
  for (int i = 0; i < o.loops; ++i) {
    y << "  - loop_id: " << loop_name(i) << "\n    sample_time: " << ts << "\n"
      << "    model: {transfer_function: {num_s: [1], den_s: [" << 15 * ts * ts * ts << ", " << 23 * ts * ts << ", "
      << 9 * ts << ", 1]}, mu: 10, n: 3}\n"
      << "    controllers:\n"
      << "      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: "
      << std::pow(2.0, -(i % o.designs) / 4.0) << "}\n"
      << "      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.1}\n"
      << "    timeouts: {hold_after_missing: 3}\n"
      << "    certification: {require: false}\n";
    if (o.constrained) y << "    limits: {du_min: -0.05, du_max: 0.05, u_min: -1.1, u_max: 1.1}\n";
  }
  return y.str();
}

ScaleResult run_scale(const ServiceRun& run, const ScaleOptions& o) {
  const double ts = 1.0 / o.rate;
  const std::int64_t ts_ns = to_ns(ts).count();
  const int n = o.loops;
  ScaleResult res;
  res.loops = n;
  const TransferMatrix tf{1, 1, {c2d_zero_order_hold({1.0}, {15 * ts * ts * ts, 23 * ts * ts, 9 * ts, 1.0}, ts)}};
  std::vector<std::atomic<double>> latest_u(static_cast<std::size_t>(n));
  std::vector<std::atomic<std::uint64_t>> answered_seq(static_cast<std::size_t>(n));
  for (auto& u : latest_u) u = 0.0;
  for (auto& a : answered_seq) a = 0;

  const auto t_start = std::chrono::steady_clock::now();
  Service service(run, scale_yaml(o));
  // The plants after the service's fork: pages written before it are copy-on-write after it, and
  // the first write to each (every plant's first apply, at 10,000 loops) was a page fault that
  // kept the sender 120-200 ms behind its phases in the second interval.
  std::vector<std::unique_ptr<sim::TransferFunctionPlant>> plants;
  for (int i = 0; i < n; ++i) {
    plants.push_back(std::make_unique<sim::TransferFunctionPlant>(tf, std::vector<sim::OutputDisturbance>{},
                                                                  std::vector<sim::NoiseSpec>{{0, 1e-4}},
                                                                  static_cast<unsigned>(i + 1)));
    plants.back()->reset(Vector::Zero(1));
    // y(0) now (measure() keeps it until apply): each plant's first noise draw fills its
    // generator's whole state (312 words of mt19937_64), 40 % of the first interval's sending
    // at 10,000 loops, which would then start behind its phases.
    plants.back()->measure();
  }
  dds::Participant participant;
  // A plant gateway's way: the measurements due at one wake-up of the sender share datagrams.
  dds::batch_writes(o.batch_writes);
  dds::Topics topics(participant);
  dds::SampleWriter<MeasurementSample> measurements(participant, topics.measurement, dds::measurement_qos(to_ns(ts)));
  dds::SampleWriter<SetpointSample> setpoints(participant, topics.setpoint, dds::setpoint_qos());
  dds::SampleReader<MoveSample> moves(participant, topics.move, dds::move_qos(to_ns(ts)));
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  wait_for_service(service, statuses, measurements.writer(), moves.reader(), static_cast<std::size_t>(n),
                   std::chrono::seconds(600));
  res.startup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  // Every loop's Measurement instance registered before the first sample (as a plant gateway
  // sets up its loops): the first interval then costs what the others cost.
  {
    MeasurementSample key;
    for (int i = 0; i < n; ++i) {
      key.loop_id = loop_name(i);
      measurements.register_instance(key);
    }
  }
  // Receiver: every Move, its latency against its measurement's stamp.
  std::atomic<bool> stop{false};
  std::vector<double> latency_us;
  latency_us.reserve(static_cast<std::size_t>(o.seconds * o.rate * n * 1.1));
  std::array<long, 7> paths{};
  long received = 0, late = 0, wrong = 0, first = 0;
  // Moves in time per interval (seq): where the misses fall (start-up burst or steady state).
  std::vector<long> on_time_by_seq(static_cast<std::size_t>(std::lround(o.seconds * o.rate)), 0);
  std::thread receiver([&] {
    dds::ReadCondition ready(moves.reader());
    dds::WaitSet ws(participant);
    ws.attach(ready, 1);
    while (!stop.load()) {
      ws.wait(std::chrono::milliseconds(50));
      moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) {
        const std::int64_t now = dds::now_ns();
        const int i = std::atoi(mv.loop_id.c_str() + 1);
        if (mv.loop_id.size() != 6 || i < 0 || i >= n) return;
        const std::uint64_t prev = answered_seq[static_cast<std::size_t>(i)].load();
        if (mv.seq <= prev) {
          ++wrong;
          return;
        }
        answered_seq[static_cast<std::size_t>(i)] = mv.seq;
        if (!mv.u.empty()) latest_u[static_cast<std::size_t>(i)] = mv.u[0];
        const std::int64_t lat = now - mv.measurement_stamp_ns;
        latency_us.push_back(static_cast<double>(lat) * 1e-3);
        if (lat > ts_ns) ++late;
        else if (mv.seq == 1) ++first;
        if (lat <= ts_ns && mv.seq <= on_time_by_seq.size()) ++on_time_by_seq[mv.seq - 1];
        ++received;
        for (const auto& c : mv.controllers) ++paths[static_cast<std::size_t>(c.path) % paths.size()];
      });
    }
  });

  // Sender: loop i publishes at t0 + k Ts + i Ts / n; a setpoint step every 20 intervals.
  MeasurementSample m;
  m.y.assign(1, 0.0);
  m.u_applied.assign(1, 0.0);
  SetpointSample sp;
  sp.r.assign(1, 0.0);
  std::vector<std::uint64_t> setpoint_seq(static_cast<std::size_t>(n), 0);
  // Steps up, down and to just below u_max (static gain 1): rate limits bind after every step,
  // the input limit around r = 1.05, and the active set changes often.
  const std::array<double, 4> setpoint_cycle{0.0, 1.0, 0.3, 1.05};
  const long setpoint_period = 20;
  const long intervals = std::lround(o.seconds * o.rate);
  const auto t0 = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
  const double cpu0 = process_cpu_seconds(service.pid());
  const auto threads0 = thread_cpu_seconds(service.pid());
  const double driver0 = process_cpu_seconds(getpid());
  auto next_wake = t0;
  for (long k = 0; k < intervals; ++k) {
    for (int i = 0; i < n; ++i) {
      const auto due = t0 + std::chrono::nanoseconds(k * ts_ns + static_cast<std::int64_t>(i) * ts_ns / n);
      if (std::chrono::steady_clock::now() < due) {
        // What is due so far leaves now, in as few datagrams as it fits (o.batch_writes).
        measurements.flush();
        setpoints.flush();
        next_wake = std::max(due, next_wake + std::chrono::microseconds(o.send_period_us));
        std::this_thread::sleep_until(next_wake);
      }
      const std::size_t ii = static_cast<std::size_t>(i);
      if ((k + i) % setpoint_period == 0) {
        sp.loop_id = loop_name(i);
        sp.seq = ++setpoint_seq[ii];
        sp.r[0] = setpoint_cycle[sp.seq % setpoint_cycle.size()];
        setpoints.write(sp);
      }
      sim::TransferFunctionPlant& plant = *plants[ii];
      if (k > 0) {
        // A plant whose previous measurement is unanswered keeps its input (a deadline miss).
        plant.apply(Vector::Constant(1, latest_u[ii].load()));
      }
      m.loop_id = loop_name(i);
      m.seq = static_cast<std::uint64_t>(k + 1);
      m.y[0] = plant.measure()(0);
      m.u_applied[0] = plant.applied_input()(0);
      m.source_stamp_ns = dds::now_ns();
      measurements.write(m);
      ++res.sent;
      if (k < static_cast<long>(res.sender_lag_ms.size()))
        res.sender_lag_ms[static_cast<std::size_t>(k)] =
            std::max(res.sender_lag_ms[static_cast<std::size_t>(k)],
                     std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - due).count());
    }
  }
  measurements.flush();
  setpoints.flush();
  const auto t_end = std::chrono::steady_clock::now();
  const double cpu1 = process_cpu_seconds(service.pid());
  const double driver1 = process_cpu_seconds(getpid());
  for (const auto& [name, seconds] : thread_cpu_seconds(service.pid())) {
    const auto it = threads0.find(name);
    res.thread_cpu[name] = seconds - (it == threads0.end() ? 0.0 : it->second);
  }
  // The run is over: dispose every loop's measurement instance (as armpc-plant does), so that the
  // service stops watching those deadlines and its deadline_missed counts the run only.
  for (int i = 0; i < n; ++i) {
    m.loop_id = loop_name(i);
    measurements.dispose(m);
  }
  measurements.flush();
  std::this_thread::sleep_for(std::chrono::nanoseconds(2 * ts_ns) + std::chrono::milliseconds(500));
  // The service's own counters (its last Status per loop).
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  std::vector<StatusCounters> last(static_cast<std::size_t>(n));
  statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
    const int i = std::atoi(s.loop_id.c_str() + 1);
    if (s.loop_id.size() == 6 && i >= 0 && i < n) last[static_cast<std::size_t>(i)] = s.counters;
  });
  stop = true;
  receiver.join();
  service.stop();

  for (const auto& c : last) {
    const RejectCounters& r = c.rejected;
    res.service_rejected += r.total();
    res.service_deadline_missed += c.deadline_missed;
    res.service_lost += c.samples_lost;
  }
  res.answered = received;
  for (std::size_t k = 0; k < on_time_by_seq.size(); ++k)
    if (on_time_by_seq[k] < n) res.short_intervals.emplace_back(static_cast<long>(k + 1), n - on_time_by_seq[k]);
  res.wrong_seq = wrong;
  res.first_answered = first;
  res.unanswered = res.sent - received;
  res.misses = late + res.unanswered;
  res.p50_us = percentile(latency_us, 0.5);
  res.p99_us = percentile(latency_us, 0.99);
  res.max_us = percentile(latency_us, 1.0);
  res.cpu_seconds = cpu1 - cpu0;
  res.driver_cpu_seconds = driver1 - driver0;
  res.wall_seconds = std::chrono::duration<double>(t_end - t0).count();
  res.paths = paths;
  return res;
}

void print_scale(const ScaleOptions& o, const ScaleResult& r, const ServiceRun& run) {
  const double cpu_share = r.cpu_seconds / r.wall_seconds;  // cores busy
  const double per_sample_us = r.sent ? r.cpu_seconds / static_cast<double>(r.sent) * 1e6 : NAN;
  std::printf(
      "scale %s: %d loops at %.3g Hz, %.0f s, workers %zu, driver writes %s%s (start-up %.1f s, load average %s)\n",
      o.constrained ? "constrained" : "unconstrained", r.loops, o.rate, r.wall_seconds, run.workers,
      o.batch_writes ? "batched" : "unbatched", run.realtime ? ", SCHED_RR" : "", r.startup_seconds,
      load_average().c_str());
  std::printf(
      "  measurements %ld, moves %ld, unanswered %ld, late (> Ts) %ld, out of order %ld; service: rejected %llu, "
      "deadline missed %llu, lost %llu -> %s\n",
      r.sent, r.answered, r.unanswered, r.misses - r.unanswered, r.wrong_seq,
      static_cast<unsigned long long>(r.service_rejected), static_cast<unsigned long long>(r.service_deadline_missed),
      static_cast<unsigned long long>(r.service_lost), r.clean() ? "CLEAN" : "MISSED");
  std::printf("  seq 1 answered within Ts: %ld of %d loops\n", r.first_answered, r.loops);
  std::printf("  sender lag in the first intervals (ms):");
  for (double lag : r.sender_lag_ms) std::printf(" %.1f", lag);
  std::printf("\n");
  if (!r.short_intervals.empty()) {
    std::printf("  intervals with moves missing or late (seq: count):");
    const std::size_t shown = std::min<std::size_t>(r.short_intervals.size(), 12);
    for (std::size_t i = 0; i < shown; ++i)
      std::printf(" %ld: %ld", r.short_intervals[i].first, r.short_intervals[i].second);
    if (shown < r.short_intervals.size()) std::printf(" (+%zu more)", r.short_intervals.size() - shown);
    std::printf("\n");
  }
  std::printf("  sample -> move latency p50 %.0f us, p99 %.0f us, max %.0f us\n", r.p50_us, r.p99_us, r.max_us);
  std::printf("  service CPU %.2f s over %.1f s = %.3f cores; per loop %.3f %% of a core; per sample %.1f us\n",
              r.cpu_seconds, r.wall_seconds, cpu_share, 100.0 * cpu_share / r.loops, per_sample_us);
  std::printf("  service CPU per sample by thread:");
  for (const auto& [name, seconds] : r.thread_cpu)
    if (seconds > 0.0)
      std::printf(" %s %.1f us", name.c_str(), r.sent ? seconds / static_cast<double>(r.sent) * 1e6 : NAN);
  std::printf("\n  load driver CPU %.2f s = %.3f cores (%.1f us per sample)\n", r.driver_cpu_seconds,
              r.driver_cpu_seconds / r.wall_seconds,
              r.sent ? r.driver_cpu_seconds / static_cast<double>(r.sent) * 1e6 : NAN);
  std::printf("  controller paths:");
  const char* names[] = {"none", "unconstrained", "shortcut", "active-set", "ipopt", "nlopt", "clip"};
  for (std::size_t i = 0; i < r.paths.size(); ++i)
    if (r.paths[i]) std::printf(" %s %ld", names[i], r.paths[i]);
  std::printf("\n");
  std::fflush(stdout);
}

void print_scale_result(const char* tag, const ScaleOptions& o, const ScaleResult& r) {
  const double cpu_share = r.cpu_seconds / r.wall_seconds;
  std::printf(
      "RESULT %s loops=%d rate=%.3g clean=%d p50=%.0f p99=%.0f unit=us cpu_cores=%.3f cpu_per_loop_pct=%.4f "
      "cpu_per_sample_us=%.1f ipopt=%ld active_set=%ld shortcut=%ld startup_s=%.2f first_answered=%ld\n",
      tag, r.loops, o.rate, r.clean() ? 1 : 0, r.p50_us, r.p99_us, cpu_share, 100.0 * cpu_share / r.loops,
      r.sent ? r.cpu_seconds / static_cast<double>(r.sent) * 1e6 : NAN, r.paths[4], r.paths[3], r.paths[2],
      r.startup_seconds, r.first_answered);
}

}  // namespace

// The sockets' receive buffer of this process and the service (ARMPC_DDS_RCVBUF, read by the
// loopback configuration): 4 MiB or the kernel's limit, net.core.rmem_max, when that is lower
// (Cyclone refuses to start when it cannot get the minimum it is given). Thousands of loops'
// first samples and Status arrive within one interval; Cyclone's default 1 MiB drops some.
void set_receive_buffer() {
  if (std::getenv("ARMPC_DDS_RCVBUF")) return;
  long long limit = 0;
  std::ifstream("/proc/sys/net/core/rmem_max") >> limit;
  const long long bytes = std::min<long long>(limit, 4LL << 20);
  if (bytes <= 0) return;  // unknown limit: Cyclone's default
  setenv("ARMPC_DDS_RCVBUF", (std::to_string(bytes) + "B").c_str(), 1);
  std::printf("socket receive buffer: %lld bytes (ARMPC_DDS_RCVBUF; net.core.rmem_max %lld)\n", bytes, limit);
}

int main(int argc, char** argv) {
  CLI::App app{"armpc_load: drives armpc-service over DDS and measures it"};
  ServiceRun run;
  int round_trips = 2000;
  ScaleOptions so;
  int start = 250, max_loops = 8000;
  app.require_subcommand(1);
  auto add_common = [&](CLI::App* sub) {
    sub->add_option("--service", run.exe, "armpc-service executable")->required()->check(CLI::ExistingFile);
    sub->add_option("--workers", run.workers, "armpc-service --workers")->check(CLI::Range(1, 64));
    sub->add_flag("--realtime", run.realtime,
                  "run the service (chrt -r 10) and this driver under SCHED_RR priority 10, as a control service is "
                  "deployed: on a machine shared with builds the figures are then the service's, not the scheduler's");
  };
  CLI::App* lat = app.add_subcommand("latency", "lock-step sample -> move through the service, one 2x2 loop");
  add_common(lat);
  lat->add_option("--round-trips", round_trips, "measured round trips")->check(CLI::Range(10, 1000000));
  CLI::App* scale = app.add_subcommand("scale", "N SISO loops at a rate");
  CLI::App* search = app.add_subcommand("search", "largest clean N at a rate");
  for (CLI::App* sub : {scale, search}) {
    add_common(sub);
    sub->add_option("--rate", so.rate, "samples per second per loop")->check(CLI::Range(0.1, 1000.0));
    sub->add_option("--seconds", so.seconds, "measured time per run")->check(CLI::Range(1.0, 3600.0));
    sub->add_flag("--constrained", so.constrained, "rate and input limits that bind (constrained move problem)");
    sub->add_option("--send-period", so.send_period_us,
                    "the sender wakes at most once per period (us) and sends what is due; 0: at each sample's phase")
        ->check(CLI::Range(0, 100000));
    sub->add_flag("!--unbatched", so.batch_writes,
                  "one datagram per Measurement (default: the measurements due at one wake-up of the sender share "
                  "datagrams, as a plant gateway sends them)");
  }
  scale->add_option("--loops", so.loops, "loops")->required()->check(CLI::Range(1, 100000));
  std::string scale_tag = "scale_once";
  scale->add_option("--tag", scale_tag, "name of the RESULT line (deploy/bench.sh reads it)");
  scale->add_option("--designs", so.designs, "distinct designs among the loops (start-up: one certificate each)")
      ->check(CLI::Range(1, 1000));
  search->add_option("--start", start, "first N")->check(CLI::Range(1, 100000));
  search->add_option("--max", max_loops, "largest N tried")->check(CLI::Range(1, 100000));
  CLI11_PARSE(app, argc, argv);

  if (run.realtime) {
    // Before any DDS thread exists: Cyclone's threads inherit the policy.
    sched_param p{};
    p.sched_priority = 10;
    if (sched_setscheduler(0, SCHED_RR, &p) != 0) {
      std::fprintf(stderr, "armpc_load: --realtime: sched_setscheduler(SCHED_RR, 10): %s\n", std::strerror(errno));
      return 2;
    }
  }
  // Loopback only, whatever the caller's environment lacks; the child service inherits both.
  if (!std::getenv("CYCLONEDDS_URI")) setenv("CYCLONEDDS_URI", "file://" ARMPC_LOOPBACK_XML, 1);
  if (!std::getenv("ARMPC_DDS_DOMAIN")) setenv("ARMPC_DDS_DOMAIN", "200", 1);
  set_receive_buffer();
  try {
    if (lat->parsed()) return run_latency(run, round_trips);
    const char* tag = so.constrained ? "scale_constrained" : "scale_unconstrained";
    if (scale->parsed()) {
      const ScaleResult r = run_scale(run, so);
      print_scale(so, r, run);
      print_scale_result(scale_tag.c_str(), so, r);
      return r.clean() ? 0 : 1;
    }
    // search: doubling, then bisection to 10 %.
    int good = 0, bad = 0;
    ScaleResult best;
    for (int n = start; n <= max_loops; n *= 2) {
      so.loops = n;
      const ScaleResult r = run_scale(run, so);
      print_scale(so, r, run);
      if (r.clean()) {
        good = n;
        best = r;
      } else {
        bad = n;
        break;
      }
    }
    while (bad && good && bad - good > std::max(1, good / 10)) {
      so.loops = (good + bad) / 2;
      const ScaleResult r = run_scale(run, so);
      print_scale(so, r, run);
      if (r.clean()) {
        good = so.loops;
        best = r;
      } else {
        bad = so.loops;
      }
    }
    if (!good) {
      std::printf("RESULT %s loops=0 rate=%.3g clean=0 (no clean run from %d loops)\n", tag, so.rate, start);
      return 1;
    }
    std::printf("largest clean N: %d%s\n", good, bad ? "" : " (the --max bound; not a limit found)");
    print_scale_result(tag, so, best);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "armpc_load: %s\n", e.what());
    return 2;
  }
}
