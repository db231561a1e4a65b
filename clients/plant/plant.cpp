// armpc-plant: a simulated plant (the core simulator on a simulation file's scenario) or a CSV
// replay, on the wire: publishes Measurement with the input it actually applied, applies the
// Move that answers it, and writes a trace CSV (the columns of `armpc simulate`).
//
//   armpc-plant --config plant.yaml
//   armpc-plant --loop ID (--simulation SIM.yaml [--open-loop TEST.csv] | --replay DATA.csv --sample-time TS)
//               [--csv OUT.csv] [--mode lockstep|realtime] [--timeout S] [--samples N]
//               [--no-schedules] [--min-readers N] [--requester NAME] [--domain N] [--log-level info]
//               [fault injection: --fault-seed N --drop P --burst-loss F --burst-length L
//                --delay S --delay-jitter S --delay-probability P --duplicate P --reorder P
//                --nan P --inf P --spike P --spike-value V --wrong-length P --stale P --stale-age S --freeze-at K
//                --freeze-samples N --fault-start K --fault-log FAULTS.csv]
//
// plant.yaml:
//   mode: lockstep            # or realtime
//   timeout: 2.0              # lock-step wait for each Move (s)
//   min_readers: 1            # Measurement readers to find before the first sample (one per service worker)
//   loops:
//     - loop_id: siso
//       simulation: siso-sim.yaml   # or replay: data.csv with sample_time: 1.0
//       open_loop: test.csv         # simulation only: apply the file's u1..u_nu (armpc excite), no service
//       csv: siso-trace.csv
//       schedules: true             # publish the file's setpoint and alpha schedules
//       samples: 200                # default: the simulation's samples / the replay's rows
//       faults: {seed: 7, drop: 0.1}  # fault injection (fault_injector.hpp), default none
//       fault_log: siso-faults.csv    # per sample: fault, copies sent, answer (move/rejected/...)
//
// lockstep: sample k+1 is measured only after the Move answering sample k arrived (or the
// timeout passed: then the plant holds its input and counts a missing move). Schedule changes
// (Setpoint, Tuning) are published before the measurement of their sample and the plant waits
// until the service's Status says they were applied: the run is deterministic, and equals
// run_closed_loop on the same scenario. realtime: one measurement every Ts; a move that arrives
// before the next sample is applied, otherwise the input is held. At the end of its run each
// loop's Measurement instance is disposed, so the service stops watching its deadline.
//
// open_loop (a plant test, the service off): the simulated plant applies the test signal's
// u1..u_nu, one row per sample, instead of moves; it publishes its Measurements (a monitor can
// watch the test) and waits for nothing. Its trace CSV is the data `armpc identify` reads.
//
// A sample the service rejects is answered by its Status (last_reject_seq): the plant stops
// waiting for a Move then. Samples the fault injector withholds are not waited for.
//
// Exit codes: 0 all measurements answered; 3 some moves were missing (lockstep timeouts or
// realtime intervals without an answer) or a sample without injected fault was rejected;
// 2 configuration errors; 1 other failures.
#include <pthread.h>
#include <signal.h>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <thread>

#include "config/command_line.hpp"
#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "config/csv_table.hpp"
#include "config/identifier.hpp"
#include "config/simulation_config.hpp"
#include "config/trace_csv.hpp"
#include "core/sim/plant.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "fault_injector.hpp"

using namespace armpc;

namespace {

std::atomic<bool> g_stop{false};

enum class Mode { lockstep, realtime };
constexpr std::array<EnumName<Mode>, 2> kModeNames{{{Mode::lockstep, "lockstep"}, {Mode::realtime, "realtime"}}};

// What became of one sample: answered by a Move, rejected by a Status, nothing by the deadline,
// or never sent (withheld by the fault injector) / held back to be sent late (reordered).
enum class Answer { move, rejected, none, withheld, held };
const char* to_string(Answer a) {
  switch (a) {
    case Answer::move: return "move";
    case Answer::rejected: return "rejected";
    case Answer::none: return "none";
    case Answer::withheld: return "withheld";
    case Answer::held: return "held";
  }
  return "unknown";
}

struct LoopSpec {
  std::string loop_id;
  std::string simulation;    // simulation file
  std::string replay;        // CSV with y1..y_ny and u1..u_nu columns
  std::string open_loop;     // simulation only: CSV with u1..u_nu, applied instead of moves
  double sample_time = 0.0;  // replay only (simulation files carry it)
  std::string csv;
  bool schedules = true;
  long samples = 0;
  plant::FaultOptions faults;  // none by default
  std::string fault_log;       // per-sample record of faults and answers (CSV)
  std::string source;          // for messages
};

struct Options {
  Mode mode = Mode::lockstep;
  double timeout = 2.0;
  /// Matched Measurement readers to wait for before the first sample (a service has one per
  /// worker): a sample written before a service's reader has matched never reaches it, so with
  /// a primary and a standby the first samples could reach only one of them.
  int min_readers = 1;
  std::string requester = "armpc-plant";
  std::vector<LoopSpec> loops;
};

// Replayed outputs: one column per sample. The inputs (u1..u_nu columns, e.g. of a trace CSV)
// only give nu: a replay reports the inputs it actually applied, which are the moves.
struct Replay {
  Matrix y;  // ny x samples
  int ny = 0, nu = 0;
};

Replay read_replay(const std::string& path) {
  const config::CsvTable table = config::read_csv_table(path);
  std::vector<std::string> outputs;
  while (table.has("y" + std::to_string(outputs.size() + 1)))
    outputs.push_back("y" + std::to_string(outputs.size() + 1));
  if (outputs.empty()) throw config::ConfigError(path, 0, "", "the header has no y1 column (outputs are y1, y2, ...)");
  Replay r;
  r.ny = static_cast<int>(outputs.size());
  while (table.has("u" + std::to_string(r.nu + 1))) ++r.nu;
  if (r.nu == 0) throw config::ConfigError(path, 0, "", "the header has no u1 column (its u1..u_nu columns give nu)");
  if (table.rows() == 0) throw config::ConfigError(path, 0, "", "the replay file has no rows");
  r.y = table.signals(outputs);
  return r;
}

// A test signal (armpc excite): columns u1..u_nu for the plant's nu inputs, one row per sample.
Matrix read_test_signal(const std::string& path, int nu) {
  const config::CsvTable table = config::read_csv_table(path);
  std::vector<std::string> inputs;
  for (int j = 1; j <= nu; ++j) inputs.push_back("u" + std::to_string(j));
  if (table.rows() == 0) throw config::ConfigError(path, 0, "", "the test signal has no rows");
  return table.signals(inputs);
}

// faults: {seed: 7, drop: 0.1, ...}: the FaultOptions fields by name (fault_injector.hpp).
plant::FaultOptions read_faults(const config::ConfigNode& n) {
  n.expect_keys({"seed", "start", "drop", "burst_loss", "burst_length", "delay", "delay_jitter", "delay_probability",
                 "duplicate", "reorder", "nan", "inf", "spike", "spike_value", "wrong_length", "stale", "stale_age",
                 "freeze_at", "freeze_samples"});
  plant::FaultOptions f;
  if (n.has("seed")) f.seed = static_cast<std::uint64_t>(n["seed"].as_integer(0, 1000000000000L));
  if (n.has("start")) f.start = n["start"].as_integer(0, 100000000);
  if (n.has("freeze_at")) f.freeze_at = n["freeze_at"].as_integer(0, 100000000);
  if (n.has("freeze_samples")) f.freeze_samples = n["freeze_samples"].as_integer(0, 100000000);
  for (const auto& [key, field] : {std::pair<const char*, double*>{"drop", &f.drop},
                                   {"burst_loss", &f.burst_loss},
                                   {"burst_length", &f.burst_length},
                                   {"delay", &f.delay},
                                   {"delay_jitter", &f.delay_jitter},
                                   {"delay_probability", &f.delay_probability},
                                   {"duplicate", &f.duplicate},
                                   {"reorder", &f.reorder},
                                   {"nan", &f.nan},
                                   {"inf", &f.inf},
                                   {"spike", &f.spike},
                                   {"spike_value", &f.spike_value},
                                   {"wrong_length", &f.wrong_length},
                                   {"stale", &f.stale},
                                   {"stale_age", &f.stale_age}})
    if (n.has(key)) *field = n[key].as_double();
  if (auto e = f.validate()) n.fail(*e);
  return f;
}

Options read_plant_file(const std::string& path) {
  const config::ConfigNode root = config::ConfigNode::load_file(path);
  root.expect_keys({"mode", "timeout", "min_readers", "requester", "loops"});
  Options o;
  if (root.has("mode")) o.mode = root["mode"].as_enum(kModeNames);
  if (root.has("timeout")) o.timeout = root["timeout"].as_double_in(1e-3, 3600.0);
  if (root.has("min_readers")) o.min_readers = root["min_readers"].as_int(1);
  if (root.has("requester")) {
    o.requester = root["requester"].as_string();
    if (auto e = config::identifier_problem(o.requester, "requester")) root["requester"].fail(*e);
  }
  const config::ConfigNode loops = root.required("loops");
  loops.expect_sequence();
  if (loops.size() == 0) loops.fail("at least one loop is needed");
  for (std::size_t i = 0; i < loops.size(); ++i) {
    const config::ConfigNode n = loops.at(i);
    n.expect_keys({"loop_id", "simulation", "replay", "sample_time", "csv", "schedules", "samples", "faults",
                   "fault_log", "open_loop"});
    LoopSpec s;
    s.loop_id = n.required("loop_id").as_string();
    if (auto e = config::identifier_problem(s.loop_id, "loop_id")) n["loop_id"].fail(*e);
    auto resolve = [&](const std::string& p) {
      const std::filesystem::path fp(p);
      return fp.is_absolute() ? p : (root.base_dir() / fp).string();
    };
    if (n.has("simulation") == n.has("replay")) n.fail("a loop needs exactly one of simulation and replay");
    if (n.has("simulation")) s.simulation = resolve(n["simulation"].as_string());
    if (n.has("replay")) {
      s.replay = resolve(n["replay"].as_string());
      s.sample_time = n.required("sample_time").as_double_in(1e-6, 1e6);
    } else if (n.has("sample_time")) {
      n["sample_time"].fail("sample_time is for replay; a simulation file has its own");
    }
    if (n.has("open_loop")) {
      if (!n.has("simulation")) n["open_loop"].fail("open_loop drives a simulated plant; give simulation too");
      s.open_loop = resolve(n["open_loop"].as_string());
    }
    if (n.has("csv")) s.csv = resolve(n["csv"].as_string());
    if (n.has("schedules")) s.schedules = n["schedules"].as_bool();
    if (n.has("samples")) s.samples = n["samples"].as_integer(1, 100000000);
    if (n.has("faults")) s.faults = read_faults(n["faults"]);
    if (n.has("fault_log")) s.fault_log = resolve(n["fault_log"].as_string());
    s.source = path + ":" + std::to_string(n.line());
    for (const auto& other : o.loops)
      if (other.loop_id == s.loop_id) n["loop_id"].fail("loop_id \"" + s.loop_id + "\" is driven twice");
    o.loops.push_back(std::move(s));
  }
  return o;
}

std::chrono::nanoseconds to_ns(double s) {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(s * 1e9)));
}

// One loop driven by this process: its plant, its own filtered readers and its writers.
class LoopDriver {
 public:
  LoopDriver(const dds::Participant& participant, const LoopSpec& spec, const Options& options)
      : spec_(spec), options_(options), id_(spec.loop_id), topics_(participant) {
    if (!spec.simulation.empty()) {
      sim_ = config::load_simulation(spec.simulation);
      ts_ = sim_->sample_time;
      const auto& sc = sim_->scenario;
      plant_.emplace(sc.plant, sc.disturbances, sc.noise, sc.seed);
      // Measured disturbances (feed-forward): the plant is driven by d, every sample carries it.
      if (sc.loop.model.nd() > 0) plant_->set_disturbance_paths(sc.disturbance_paths);
      ny_ = sc.plant.ny;
      nu_ = sc.plant.nu;
      samples_ = spec.samples > 0 ? spec.samples : sc.samples;
      u0_ = sc.u0.size() ? sc.u0 : Vector::Zero(nu_);
      if (!spec.open_loop.empty()) {
        open_loop_ = read_test_signal(spec.open_loop, nu_);
        samples_ = spec.samples > 0 ? std::min<long>(spec.samples, static_cast<long>(open_loop_.cols()))
                                    : static_cast<long>(open_loop_.cols());
      }
    } else {
      replay_ = read_replay(spec.replay);
      ts_ = spec.sample_time;
      ny_ = replay_.ny;
      nu_ = replay_.nu;
      u0_ = Vector::Zero(nu_);
      samples_ = spec.samples > 0 ? std::min<long>(spec.samples, static_cast<long>(replay_.y.cols()))
                                  : static_cast<long>(replay_.y.cols());
    }
    topics_.move.set_loop_filter(id_);
    topics_.status.set_loop_filter(id_);
    topics_.tuning.set_loop_filter(id_);
    topics_.setpoint.set_loop_filter(id_);
    // Its name in the writer's USER_DATA: a loop configured with `plant: NAME` accepts only it.
    measurements_.emplace(participant, topics_.measurement,
                          dds::measurement_writer_qos(to_ns(ts_), options_.requester, id_));
    moves_.emplace(participant, topics_.move, dds::move_reader_qos(to_ns(ts_)));
    statuses_.emplace(participant, topics_.status, dds::status_qos(std::chrono::seconds(3)));
    if (publishes_schedules()) {
      // Only a plant that publishes its schedules writes Tuning and Setpoint: under DDS Security
      // a plain plant's identity may not (deploy/security/make-pki.sh grants).
      tunings_.emplace(participant, topics_.tuning, dds::tuning_qos());
      setpoints_.emplace(participant, topics_.setpoint, dds::setpoint_qos());
      tuning_history_.emplace(participant, topics_.tuning, dds::tuning_qos());
      setpoint_history_.emplace(participant, topics_.setpoint, dds::setpoint_qos());
    }
    if (spec.faults.any()) injector_.emplace(spec.faults, samples_);
    if (!spec.fault_log.empty()) {
      fault_log_.open(spec.fault_log);
      if (!fault_log_) throw config::ConfigError(spec.fault_log, 0, "fault_log", "cannot write the fault log");
      fault_log_.precision(17);
      fault_log_ << "k,seq,fault,delay_s,copies,answer,state,path,alpha";
      for (int i = 0; i < ny_; ++i) fault_log_ << ",y" << i + 1;
      for (int j = 0; j < nu_; ++j) fault_log_ << ",u" << j + 1;
      for (int j = 0; j < nu_; ++j) fault_log_ << ",du" << j + 1;
      fault_log_ << '\n' << std::flush;
    }
    move_ready_.emplace(moves_->reader());
    status_ready_.emplace(statuses_->reader());
    waitset_.emplace(participant);
    waitset_->attach(*move_ready_, 1);
    waitset_->attach(*status_ready_, 2);
  }

  // Runs the whole trajectory; returns the number of measurements without an answer.
  long run() {
    if (open_loop_.size()) return run_open_loop();
    wait_for_service();
    Vector r = Vector::Zero(ny_);
    double alpha = status_.alpha;
    if (plant_) {
      measure_disturbance(0);
      plant_->reset(u0_);
    }
    Vector u_applied = u0_;
    trace_.r.resize(ny_, samples_);
    trace_.y.resize(ny_, samples_);
    MeasurementSample m;
    m.loop_id = id_;
    const Vector zero_r = Vector::Zero(ny_);
    auto next = std::chrono::steady_clock::now();
    for (long k = 0; k < samples_ && !g_stop; ++k) {
      if (publishes_schedules()) follow_schedules(k, zero_r, r, alpha);
      pace(next);
      const Vector y = measure(k, u_applied);
      const plant::SampleFault fault = injector_ ? injector_->next(k) : plant::SampleFault{};
      const Sent sent = send(m, fault, y, u_applied, next);
      apply_answer(k, r, y, alpha, fault, sent, u_applied);
    }
    finish(m);
    return missing_ + unexpected_rejects_;
  }

  const std::string& loop_id() const { return id_; }

 private:
  // d(k) of the simulation's measured disturbances into the plant and d_ (none: empty).
  void measure_disturbance(long k) {
    if (!sim_ || sim_->scenario.loop.model.nd() == 0) return;
    d_ = sim_->scenario.measured_disturbance(k);
    plant_->set_measured_disturbance(d_);
  }
  Vector d_ = Vector::Zero(0);

  // What became of one sample on the wire: its answer, the copies written, its seq (0: none).
  struct Sent {
    Answer answer = Answer::withheld;
    int copies = 0;
    std::uint64_t seq = 0;
  };

  // The simulation's schedules (zero reference and alpha 0 before their first points),
  // published before the measurement of the sample they start at.
  // (Schedule::at by pointer: GCC 12 flags a false use-after-free in the copying version.)
  void follow_schedules(long k, const Vector& zero_r, Vector& r, double& alpha) {
    const sim::ClosedLoopScenario& sched = sim_->scenario;
    const Vector* rp = &zero_r;
    for (const auto& point : sched.setpoint.points)
      if (point.first <= k) rp = &point.second;
    const Vector& rk = *rp;
    if (k == 0 || rk != r) publish_setpoint(rk);
    r = rk;
    const double ak = sched.alpha.at(k, 0.0);
    if ((k == 0 && ak != status_.alpha) || (k > 0 && ak != alpha)) publish_tuning(ak);
    alpha = ak;
  }

  // In real time, waits for the sample's instant and sets the next one; lock-step runs at once.
  void pace(std::chrono::steady_clock::time_point& next) const {
    if (options_.mode != Mode::realtime) return;
    std::this_thread::sleep_until(next);
    next += to_ns(ts_);
  }

  // y(k), and the input the plant applied over the last interval (a replay's is the last move).
  Vector measure(long k, Vector& u_applied) {
    if (!plant_) return replay_.y.col(k);
    if (k > 0) measure_disturbance(k);
    Vector y = plant_->measure();
    u_applied = plant_->applied_input();
    return y;
  }

  // Sends sample k with its injected fault and waits for its answer (lock-step: up to the
  // timeout; real time: up to the next sample).
  Sent send(MeasurementSample& m, const plant::SampleFault& fault, const Vector& y, const Vector& u_applied,
            std::chrono::steady_clock::time_point next) {
    Sent sent;
    if (fault.kind == plant::Fault::freeze) {
      // Silent for one interval: no sample, no seq. Lock-step lets the interval pass in real
      // time too, so the service sees the silence.
      if (options_.mode == Mode::lockstep) std::this_thread::sleep_for(to_ns(ts_));
      return sent;
    }
    sent.seq = m.seq = ++seq_;
    m.source_stamp_ns = dds::now_ns();
    if (sent.seq == 1) first_stamp_ns_ = m.source_stamp_ns;
    m.y.assign(y.data(), y.data() + y.size());
    m.u_applied.assign(u_applied.data(), u_applied.data() + u_applied.size());
    if (plant_) m.measured_disturbance.assign(d_.data(), d_.data() + d_.size());
    corrupt(m, fault);
    if (fault.kind == plant::Fault::reorder) {
      held_ = m;  // sent right after the next sample
      sent.answer = Answer::held;
      return sent;
    }
    if (fault.withheld()) return sent;
    if (fault.kind == plant::Fault::delay) std::this_thread::sleep_for(to_ns(fault.delay_s));
    take_statuses();
    const std::uint64_t rejected_before = rejected_total();
    measurements_->write(m);
    sent.copies = 1;
    if (fault.kind == plant::Fault::duplicate) {
      measurements_->write(m);
      sent.copies = 2;
    }
    if (held_) {
      measurements_->write(*held_);
      held_.reset();
    }
    const std::int64_t wait_ns =
        options_.mode == Mode::lockstep
            ? static_cast<std::int64_t>(options_.timeout * 1e9)
            : std::chrono::duration_cast<std::chrono::nanoseconds>(next - std::chrono::steady_clock::now()).count();
    sent.answer = wait_for_answer(m.seq, dds::now_ns() + std::max<std::int64_t>(wait_ns, 0), rejected_before);
    if (sent.answer == Answer::none) {
      ++missing_;
      spdlog::warn("loop {}: no move for seq {} (last status: {}, reason {}: {})", id_, m.seq, to_string(status_.state),
                   to_string(status_.last_reject_reason), config::escaped(status_.last_error, 300));
    } else if (sent.answer == Answer::rejected && fault.kind == plant::Fault::none) {
      ++unexpected_rejects_;
      spdlog::warn("loop {}: seq {} rejected ({}): {}", id_, m.seq, to_string(status_.last_reject_reason),
                   config::escaped(status_.last_error, 300));
    }
    return sent;
  }

  // Applies the move that answered sample k (or holds the input) and records the row.
  void apply_answer(long k, const Vector& r, const Vector& y, double alpha, const plant::SampleFault& fault,
                    const Sent& sent, Vector& u_applied) {
    Vector u = u_applied;  // held unless a move arrives
    Vector du = Vector::Zero(u.size());
    double used_alpha = alpha;
    if (sent.answer == Answer::move && static_cast<int>(move_.u.size()) == u.size()) {
      for (Eigen::Index j = 0; j < u.size(); ++j) {
        u(j) = move_.u[static_cast<std::size_t>(j)];
        du(j) = move_.du[static_cast<std::size_t>(j)];
      }
      used_alpha = move_.alpha;
    }
    record(k, r, y, u, du, used_alpha);
    log_sample(k, sent.seq, fault, sent.copies, sent.answer, y, u, du, used_alpha);
    if (plant_) plant_->apply(u);
    else u_applied = u;
  }

  // The run's end: a sample still held back goes out, the trace is written, the counts logged.
  void finish(const MeasurementSample& m) {
    if (held_) {  // a sample held back at the very end: it goes out late all the same
      measurements_->write(*held_);
      held_.reset();
    }
    // Done with this loop: dispose its measurement instance, so the service stops watching the
    // loop's measurement deadline (a finished run is not a missed sample).
    if (seq_ > 0) measurements_->dispose(m);
    write_trace();
    spdlog::info("loop {}: {} samples, {} without a move, {} stray moves{}", id_, trace_.k.size(), missing_,
                 stray_moves_, injector_ ? " (fault injection on)" : "");
    // Two services answering one loop (a split brain): never applied, always reported.
    if (second_writer_moves_ > 0 || writer_switches_ > 0)
      spdlog::warn(
          "loop {}: {} moves from a second writer (another service answered a seq too; not applied), "
          "{} switches of the answering writer",
          id_, second_writer_moves_, writer_switches_);
  }

  // The plant test: u(k) from the test signal, y(k) measured and published, nothing awaited.
  long run_open_loop() {
    measure_disturbance(0);
    plant_->reset(u0_);
    trace_.r = Matrix::Zero(ny_, samples_);
    trace_.y.resize(ny_, samples_);
    MeasurementSample m;
    m.loop_id = id_;
    Vector u_prev = u0_;
    auto next = std::chrono::steady_clock::now();
    for (long k = 0; k < samples_ && !g_stop; ++k) {
      pace(next);
      if (k > 0) measure_disturbance(k);
      const Vector y = plant_->measure();
      m.measured_disturbance.assign(d_.data(), d_.data() + d_.size());
      m.seq = ++seq_;
      m.source_stamp_ns = dds::now_ns();
      m.y.assign(y.data(), y.data() + y.size());
      m.u_applied.assign(plant_->applied_input().data(), plant_->applied_input().data() + nu_);
      measurements_->write(m);
      const Vector u = open_loop_.col(k);
      record(k, Vector::Zero(ny_), y, u, u - u_prev, 0.0);
      plant_->apply(u);
      u_prev = u;
    }
    if (seq_ > 0) measurements_->dispose(m);
    write_trace();
    spdlog::info("loop {}: open-loop test, {} samples of {}", id_, trace_.k.size(), spec_.open_loop);
    return 0;
  }

  void wait_for_service() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    bool have_status = false, matched = false;
    while (!g_stop && std::chrono::steady_clock::now() < deadline) {
      take_statuses();
      have_status = have_status || status_seen_;
      matched = measurements_->writer().publication_matched().current_count >=
                    static_cast<std::uint32_t>(options_.min_readers) &&
                moves_->reader().subscription_matched().current_count >= 1 && loop_worker_matched();
      if (have_status && matched && status_.plant_writers >= 1) break;
      waitset_->wait(std::chrono::milliseconds(50));
    }
    if (!have_status) throw std::runtime_error("loop " + id_ + ": no Status from a service within 30 s");
    // Going on is still right (a service that does not count plant writers), but seq 1 may then
    // arrive before the service has discovered this writer: say so.
    if (!g_stop && (!matched || status_.plant_writers == 0))
      spdlog::warn("loop {}: starting after 30 s without {}", id_,
                   !matched ? "every endpoint of the service matched" : "the service counting this plant's writer");
    // The Tuning and Setpoint seq continue from the highest already on the topics (transient-local),
    // so that this writer's samples are the newest by seq (the service applies the last by seq).
    if (publishes_schedules()) {
      tuning_history_->reader().wait_for_historical_data(std::chrono::seconds(2));
      setpoint_history_->reader().wait_for_historical_data(std::chrono::seconds(2));
      // Seqs the service refuses as implausible (seq-jump) are not continued from.
      const std::uint64_t ceiling = command_seq_ceiling(dds::now_ns(), default_command_seq_window_s);
      tuning_history_->take_each([&](const TuningSample& t, const dds_sample_info_t&) {
        if (t.seq <= ceiling) tuning_seq_ = std::max(tuning_seq_, t.seq);
      });
      setpoint_history_->take_each([&](const SetpointSample& s, const dds_sample_info_t&) {
        if (s.seq <= ceiling) setpoint_seq_ = std::max(setpoint_seq_, s.seq);
      });
    }
    spdlog::info("loop {}: service found (state {}, alpha {}); tuning seq from {}, setpoint seq from {}", id_,
                 to_string(status_.state), status_.alpha, tuning_seq_, setpoint_seq_);
  }

  // The worker hosting this loop (the writer of its Status) names its Measurement reader and
  // Move writers in USER_DATA: matched with all of them, seq 1 reaches it and its answer comes
  // back. (Matched with some service reader is not enough: with several workers, or services
  // hosting other loops, that reader may not be this loop's.)
  bool loop_worker_matched() {
    return dds::service_endpoints_matched(statuses_->reader().handle(), status_writer_,
                                          measurements_->writer().handle(), moves_->reader().handle());
  }

  bool publishes_schedules() const { return sim_.has_value() && spec_.schedules; }

  void take_statuses() {
    statuses_->take_each([&](const StatusSample& s, const dds_sample_info_t& info) {
      status_ = s;
      status_seen_ = true;
      status_writer_ = info.publication_handle;
    });
  }

  std::uint64_t rejected_total() const { return status_.counters.rejected.total(); }

  // Waits until the service's Status reports the change applied (or rejected).
  template <class Applied>
  void wait_for_ack(Applied applied_count, std::uint64_t before_applied, std::uint64_t before_rejected,
                    const char* what, std::uint64_t seq) {
    const std::int64_t deadline = dds::now_ns() + static_cast<std::int64_t>(options_.timeout * 1e9);
    for (;;) {
      take_statuses();
      if (applied_count() > before_applied) return;
      if (rejected_total() > before_rejected && status_.last_reject_seq == seq) {
        spdlog::error("loop {}: {} seq {} rejected: {}", id_, what, seq, config::escaped(status_.last_error, 300));
        return;
      }
      if (dds::now_ns() >= deadline || g_stop) {
        spdlog::warn("loop {}: {} seq {} not acknowledged within {} s", id_, what, seq, options_.timeout);
        return;
      }
      waitset_->wait_until(deadline);
    }
  }

  void publish_setpoint(const Vector& r) {
    take_statuses();
    const std::uint64_t before = status_.counters.setpoints_applied, rejected = rejected_total();
    SetpointSample s;
    s.loop_id = id_;
    setpoint_seq_ = next_command_seq(setpoint_seq_, dds::now_ns());
    s.seq = setpoint_seq_;  // history + 1, never behind the clock (us): a restarted plant is newer
    s.source_stamp_ns = dds::now_ns();
    s.r.assign(r.data(), r.data() + r.size());
    setpoints_->write(s);
    if (options_.mode == Mode::lockstep)
      wait_for_ack([&] { return status_.counters.setpoints_applied; }, before, rejected, "setpoint", s.seq);
  }

  void publish_tuning(double alpha) {
    take_statuses();
    const std::uint64_t before = status_.counters.tunings_applied, rejected = rejected_total();
    TuningSample t;
    t.loop_id = id_;
    tuning_seq_ = next_command_seq(tuning_seq_, dds::now_ns());
    t.seq = tuning_seq_;  // history + 1, never behind the clock (us)
    t.source_stamp_ns = dds::now_ns();
    t.requester = options_.requester;
    t.alpha = alpha;
    t.controller_low = 0;
    t.controller_high = 1;
    tunings_->write(t);
    if (options_.mode == Mode::lockstep)
      wait_for_ack([&] { return status_.counters.tunings_applied; }, before, rejected, "tuning", t.seq);
  }

  // The Move answering seq, or the service's Status saying it rejected seq (it never answers
  // a rejected sample with a Move), or nothing by the deadline.
  // Moves of one seq from two writers (two services answering one loop) are never mixed: the
  // plant applies the writer whose moves it has been applying. Another writer's move that comes
  // as early as an answer does (within an eighth of an interval of the measurement: a second
  // service answering at once) waits that long for the usual writer's; one that comes later is a
  // takeover (a standby answers only after its wait) and is applied at once. From then on its
  // writer is the one applied. Every other copy counts as a second writer's.
  Answer wait_for_answer(std::uint64_t seq, std::int64_t deadline, std::uint64_t rejected_before) {
    bool got = false;
    std::uint64_t got_writer = 0;
    std::int64_t foreign_until = 0;
    const std::int64_t sent_ns = dds::now_ns(), early_ns = to_ns(ts_).count() / 8;
    for (;;) {
      moves_->take_each([&](const MoveSample& mv, const dds_sample_info_t& info) {
        const std::uint64_t w = info.publication_handle;
        if (mv.measurement_stamp_ns < first_stamp_ns_) {
          // The last move of an earlier plant on this loop (Move is transient-local): not ours.
        } else if (mv.seq == seq) {
          const bool replaces = !got || (got_writer != move_writer_ && w == move_writer_);
          if (got && w != got_writer) ++second_writer_moves_;  // one of the two copies is never applied
          if (replaces) {
            move_ = mv;
            got = true;
            got_writer = w;
            const std::int64_t arrived = dds::now_ns();
            if (w != move_writer_ && move_writer_ != 0)
              foreign_until = arrived - sent_ns < early_ns ? sent_ns + 2 * early_ns : arrived;
          }
        } else {
          ++stray_moves_;
          if (w != move_writer_ && mv.seq == applied_seq_) ++second_writer_moves_;
          if (fault_log_.is_open()) {
            std::ostringstream row;
            row.precision(17);
            row << "-1," << mv.seq << ",stray-move,0,0,move," << to_string(mv.state) << ",," << mv.alpha << "\n";
            write_fault_row(row.str());
          }
        }
      });
      const std::int64_t now = dds::now_ns();
      if (got && (move_writer_ == 0 || got_writer == move_writer_ || now >= std::min(foreign_until, deadline))) {
        if (got_writer != move_writer_) {
          if (move_writer_ != 0) {
            ++writer_switches_;
            spdlog::warn(
                "loop {}: seq {} answered by another writer ({:x}) than the previous moves; applying its moves from "
                "now on",
                id_, seq, got_writer);
          }
          move_writer_ = got_writer;
        }
        applied_seq_ = seq;
        return Answer::move;
      }
      take_statuses();
      // A refused copy of a duplicated sample is no answer: its first copy was accepted and its
      // Move may arrive after this Status (another writer, another topic).
      if (!got && rejected_total() > rejected_before && status_.last_reject_seq == seq &&
          status_.last_reject_reason != RejectReason::duplicate)
        return Answer::rejected;
      // Not cut short by SIGINT/SIGTERM: the sample in flight is answered and recorded first.
      if (!got && now >= deadline) return Answer::none;
      waitset_->wait_until(got ? std::min(foreign_until, deadline) : deadline);
    }
  }

  void corrupt(MeasurementSample& m, const plant::SampleFault& f) const {
    switch (f.kind) {
      case plant::Fault::nan: m.y[0] = std::numeric_limits<double>::quiet_NaN(); break;
      case plant::Fault::inf: m.u_applied[0] = std::numeric_limits<double>::infinity(); break;
      case plant::Fault::spike: m.y[0] = injector_->options().spike_value; break;
      case plant::Fault::wrong_length: m.y.push_back(m.y.back()); break;
      case plant::Fault::stale:
        m.source_stamp_ns -= static_cast<std::int64_t>(std::llround(1e9 * injector_->options().stale_age));
        break;
      default: break;
    }
  }

  void log_sample(long k, std::uint64_t seq, const plant::SampleFault& f, int copies, Answer answer, const Vector& y,
                  const Vector& u, const Vector& du, double alpha) {
    if (!fault_log_.is_open()) return;
    std::ostringstream row;
    row.precision(17);
    row << k << ',' << seq << ',' << plant::to_string(f.kind) << ',' << f.delay_s << ',' << copies << ','
        << to_string(answer) << ',' << (answer == Answer::move ? to_string(move_.state) : "") << ',';
    if (answer == Answer::move)  // each controller's solver path, e.g. "nlopt/nlopt"
      for (std::size_t c = 0; c < move_.controllers.size(); ++c)
        row << (c ? "/" : "") << to_string(move_.controllers[c].path);
    row << ',' << alpha;
    for (int i = 0; i < y.size(); ++i) row << ',' << y(i);
    for (int j = 0; j < u.size(); ++j) row << ',' << u(j);
    for (int j = 0; j < du.size(); ++j) row << ',' << du(j);
    row << '\n';
    write_fault_row(row.str());
  }

  // One whole row per write, flushed: a killed plant's log is complete up to its end, and a
  // reader of the growing file sees whole rows plus at most one unfinished last line.
  void write_fault_row(const std::string& row) {
    fault_log_.write(row.data(), static_cast<std::streamsize>(row.size())).flush();
  }

  void record(long k, const Vector& r, const Vector& y, const Vector& u, const Vector& du, double alpha) {
    trace_.k.push_back(k);
    trace_.r.col(k) = r;
    trace_.y.col(k) = y;
    if (trace_.u.rows() != u.size()) {
      trace_.u.resize(u.size(), samples_);
      trace_.du.resize(u.size(), samples_);
    }
    trace_.u.col(k) = u;
    trace_.du.col(k) = du;
    // Sized on the first sample (also with no measured disturbance: 0 rows, samples_ columns).
    if (trace_.d.rows() != d_.size() || trace_.d.cols() != static_cast<Eigen::Index>(samples_))
      trace_.d.resize(d_.size(), samples_);
    trace_.d.col(k) = d_;  // the measured disturbances of sample k (d1.. in the CSV)
    trace_.alpha.push_back(alpha);
    trace_.failsafe.push_back(0.0);
  }

  void write_trace() {
    if (spec_.csv.empty()) return;
    const long n = static_cast<long>(trace_.k.size());
    trace_.r.conservativeResize(Eigen::NoChange, n);
    trace_.y.conservativeResize(Eigen::NoChange, n);
    trace_.u.conservativeResize(Eigen::NoChange, n);
    trace_.du.conservativeResize(Eigen::NoChange, n);
    trace_.d.conservativeResize(Eigen::NoChange, n);
    config::write_trace_csv(spec_.csv, trace_, false);
    spdlog::info("loop {}: trace written to {}", id_, spec_.csv);
  }

  LoopSpec spec_;
  const Options& options_;
  std::string id_;
  dds::Topics topics_;
  std::optional<config::SimulationConfig> sim_;
  std::optional<sim::TransferFunctionPlant> plant_;
  Replay replay_;
  Matrix open_loop_;  // nu x samples test signal (open_loop only)
  double ts_ = 1.0;
  int ny_ = 0, nu_ = 0;
  long samples_ = 0;
  Vector u0_;
  std::optional<dds::SampleWriter<MeasurementSample>> measurements_;
  std::optional<dds::SampleReader<MoveSample>> moves_;
  std::optional<dds::SampleReader<StatusSample>> statuses_;
  std::optional<dds::SampleWriter<TuningSample>> tunings_;
  std::optional<dds::SampleWriter<SetpointSample>> setpoints_;
  std::optional<dds::SampleReader<TuningSample>> tuning_history_;
  std::optional<dds::SampleReader<SetpointSample>> setpoint_history_;
  std::optional<dds::ReadCondition> move_ready_, status_ready_;
  std::optional<dds::WaitSet> waitset_;
  std::optional<plant::FaultInjector> injector_;
  std::optional<MeasurementSample> held_;  // a reordered sample, sent after the next one
  std::ofstream fault_log_;
  long unexpected_rejects_ = 0;
  StatusSample status_;
  bool status_seen_ = false;
  dds_instance_handle_t status_writer_ = 0;  // of the last Status of this loop
  MoveSample move_;
  std::uint64_t seq_ = 0, tuning_seq_ = 0, setpoint_seq_ = 0;
  std::int64_t first_stamp_ns_ = 0;  // of this plant's seq 1
  long missing_ = 0, stray_moves_ = 0;
  long second_writer_moves_ = 0, writer_switches_ = 0;
  std::uint64_t move_writer_ = 0;  // writer of the moves applied (0: none yet)
  std::uint64_t applied_seq_ = 0;
  sim::ClosedLoopTrace trace_;
};

// The command line: one loop's options, or a plant file and what overrides its values.
struct CommandLine {
  std::string config_path, mode = "lockstep", log_level = "info";
  LoopSpec single;
  Options options;  // mode, timeout, min_readers and requester as given (or their defaults)
  int domain = -1;
  bool no_schedules = false;
  // Fault injection (fault_injector.hpp); with --config these replace every loop's `faults:`.
  plant::FaultOptions faults;
  std::string fault_log;
  bool cli_faults = false;  // some fault option was given
  bool cli_mode = false, cli_timeout = false, cli_min_readers = false, cli_requester = false;
};

// Parses the command line into cl; an exit code when the program ends here (help, version, a
// usage error).
std::optional<int> read_command_line(int argc, char** argv, CommandLine& cl) {
  CLI::App app{"armpc-plant: simulated or replayed plant on the armpc wire"};
  LoopSpec& single = cl.single;
  Options& options = cl.options;
  plant::FaultOptions& faults = cl.faults;
  app.add_option("--config", cl.config_path, "plant file (several loops)");
  app.add_option("--loop", single.loop_id, "loop id (single loop without --config)");
  app.add_option("--simulation", single.simulation, "simulation file: plant, disturbances, noise, u0, schedules");
  app.add_option("--replay", single.replay, "CSV with columns y1..y_ny, one row per sample");
  app.add_option("--sample-time", single.sample_time, "Ts for --replay (s)");
  app.add_option("--csv", single.csv, "trace CSV to write");
  app.add_option("--open-loop", single.open_loop,
                 "with --simulation: apply this test signal's u1..u_nu (armpc excite) instead of moves, no service");
  app.add_option("--samples", single.samples, "number of samples (default: all)")->check(CLI::Range(1L, 100000000L));
  app.add_flag("--no-schedules", cl.no_schedules, "do not publish the simulation's setpoint and alpha schedules");
  app.add_option("--mode", cl.mode, "lockstep or realtime")->check(CLI::IsMember(names_of(kModeNames)));
  app.add_option("--timeout", options.timeout, "lock-step wait for each move (s)")->check(CLI::PositiveNumber);
  app.add_option("--min-readers", options.min_readers,
                 "matched Measurement readers to wait for before the first sample; a service has one per "
                 "worker (default 1)")
      ->check(CLI::Range(1, 1024));
  app.add_option("--requester", options.requester, "requester name on the Tuning samples it publishes");
  app.add_option("--domain", cl.domain, "DDS domain id (default: the one CYCLONEDDS_URI selects)")
      ->check(CLI::Range(0, 230));
  app.add_option("--log-level", cl.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  std::vector<CLI::Option*> fault_flags{
      app.add_option("--fault-seed", faults.seed, "seed of the fault decisions (reproducible runs)"),
      app.add_option("--fault-start", faults.start, "first sample index a fault may hit"),
      app.add_option("--drop", faults.drop, "probability a sample is lost"),
      app.add_option("--burst-loss", faults.burst_loss, "fraction of samples lost in bursts"),
      app.add_option("--burst-length", faults.burst_length, "mean burst length (samples)"),
      app.add_option("--delay", faults.delay, "seconds a delayed sample is sent after its stamp"),
      app.add_option("--delay-jitter", faults.delay_jitter, "extra uniform delay in [0, J] s"),
      app.add_option("--delay-probability", faults.delay_probability, "fraction of samples delayed"),
      app.add_option("--duplicate", faults.duplicate, "probability a sample is sent twice"),
      app.add_option("--reorder", faults.reorder, "probability a sample is sent after the next one"),
      app.add_option("--nan", faults.nan, "probability y1 is NaN"),
      app.add_option("--inf", faults.inf, "probability u_applied1 is +Inf"),
      app.add_option("--spike", faults.spike, "probability y1 is --spike-value (finite, impossible)"),
      app.add_option("--spike-value", faults.spike_value, "the value of a spike (default 1e200)"),
      app.add_option("--wrong-length", faults.wrong_length, "probability a sample has one output too many"),
      app.add_option("--stale", faults.stale, "probability the stamp lies --stale-age s in the past"),
      app.add_option("--stale-age", faults.stale_age, "age of a stale stamp (s)"),
      app.add_option("--freeze-at", faults.freeze_at, "sample index at which the plant goes silent"),
      app.add_option("--freeze-samples", faults.freeze_samples, "intervals the plant stays silent")};
  app.add_option("--fault-log", cl.fault_log, "per-sample CSV of injected faults and the answers");
  config::add_version_flag(app, "armpc-plant");
  if (const auto rc = config::parse_command_line(app, argc, argv)) return rc;
  for (const auto* o : fault_flags) cl.cli_faults = cl.cli_faults || o->count() > 0;
  cl.cli_mode = app.count("--mode") > 0;
  cl.cli_timeout = app.count("--timeout") > 0;
  cl.cli_min_readers = app.count("--min-readers") > 0;
  cl.cli_requester = app.count("--requester") > 0;
  return std::nullopt;
}

// The one loop the command line describes (no --config).
LoopSpec single_loop(const CommandLine& cl) {
  LoopSpec single = cl.single;
  if (single.loop_id.empty()) throw config::ConfigError("command line", 0, "--loop", "give --config or --loop");
  if (auto e = config::identifier_problem(single.loop_id, "loop id"))
    throw config::ConfigError("command line", 0, "--loop", *e);
  if (single.simulation.empty() == single.replay.empty())
    throw config::ConfigError("command line", 0, "--simulation", "give exactly one of --simulation and --replay");
  if (!single.open_loop.empty() && single.simulation.empty())
    throw config::ConfigError("command line", 0, "--open-loop",
                              "--open-loop drives a simulated plant; give --simulation");
  if (!single.replay.empty() && !(single.sample_time > 0.0))
    throw config::ConfigError("command line", 0, "--sample-time", "--replay needs --sample-time > 0");
  single.schedules = !cl.no_schedules;
  single.faults = cl.faults;
  single.fault_log = cl.fault_log;
  single.source = "command line";
  return single;
}

// The plant's options: the plant file's with the command line's overrides, or the one loop of
// the command line.
Options plant_options(const CommandLine& cl) {
  Options options = cl.options;
  if (!cl.config_path.empty()) {
    options = read_plant_file(cl.config_path);
    if (cl.cli_min_readers) options.min_readers = cl.options.min_readers;
    if (cl.cli_mode) options.mode = *parse_name(kModeNames, cl.mode);  // IsMember let only its names through
    if (cl.cli_timeout) options.timeout = cl.options.timeout;
    if (cl.cli_requester) options.requester = cl.options.requester;
  }
  if (auto e = config::identifier_problem(options.requester, "requester"))
    throw config::ConfigError("command line", 0, "--requester", *e);
  if (cl.config_path.empty()) {
    options.mode = *parse_name(kModeNames, cl.mode);
    options.loops.push_back(single_loop(cl));
    return options;
  }
  for (auto& l : options.loops) {
    if (cl.no_schedules) l.schedules = false;  // the command line wins over the file's `schedules`
    if (cl.cli_faults) l.faults = cl.faults;
    if (!cl.fault_log.empty()) {
      if (options.loops.size() > 1)
        throw config::ConfigError("command line", 0, "--fault-log",
                                  "one fault log per loop: use fault_log in the plant file");
      l.fault_log = cl.fault_log;
    }
  }
  return options;
}

// SIGINT and SIGTERM, blocked in every thread started after it, set g_stop from a thread of
// their own: a run in progress finishes its sample and writes its trace.
class StopOnSignal {
 public:
  StopOnSignal() {
    sigemptyset(&signals_);
    sigaddset(&signals_, SIGINT);
    sigaddset(&signals_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals_, nullptr);
    waiter_ = std::thread([this] {
      int sig = 0;
      sigwait(&signals_, &sig);
      g_stop = true;
    });
  }
  ~StopOnSignal() {
    pthread_kill(waiter_.native_handle(), SIGTERM);
    waiter_.join();
  }
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;

 private:
  sigset_t signals_;
  std::thread waiter_;
};

// Runs every driver on a thread of its own; the exit code: 1 when a run failed, 3 when moves
// were missing, else 0.
int run_drivers(const std::vector<std::unique_ptr<LoopDriver>>& drivers) {
  std::vector<long> missing(drivers.size(), 0);
  std::vector<std::string> errors(drivers.size());
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < drivers.size(); ++i)
    threads.emplace_back([&, i] {
      try {
        missing[i] = drivers[i]->run();
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    });
  for (auto& t : threads) t.join();
  int rc = 0;
  for (std::size_t i = 0; i < drivers.size(); ++i) {
    if (!errors[i].empty()) {
      spdlog::error("loop {}: {}", drivers[i]->loop_id(), errors[i]);
      rc = 1;
    } else if (missing[i] > 0 && rc == 0) {
      rc = 3;
    }
  }
  return rc;
}

// Drives every loop of the options on one participant; the exit code (2: a loop's files are
// wrong).
int drive_loops(const Options& options, int domain) {
  try {
    dds::Participant participant(domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(domain));
    std::vector<std::unique_ptr<LoopDriver>> drivers;
    try {
      for (const auto& spec : options.loops)
        drivers.push_back(std::make_unique<LoopDriver>(participant, spec, options));
    } catch (const config::ConfigError& e) {
      std::fprintf(stderr, "armpc-plant: configuration error: %s\n", e.what());
      return 2;
    }
    return run_drivers(drivers);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CommandLine cl;
  if (const auto rc = read_command_line(argc, argv, cl)) return *rc;
  if (auto e = cl.faults.validate()) {
    std::fprintf(stderr, "armpc-plant: configuration error: command line: fault options: %s\n", e->c_str());
    return 2;
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("armpc-plant"));
  spdlog::set_level(spdlog::level::from_str(cl.log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  Options options;
  try {
    options = plant_options(cl);
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "armpc-plant: configuration error: %s\n", e.what());
    return 2;
  }
  const StopOnSignal stop;
  return drive_loops(options, cl.domain);
}
