// Helpers of the fault-injection scenarios (docs/testing.md, the fault suite): the fault loop, its simulation, the
// plant's fault log, the service's Status as the test sees it, and the checks every scenario
// makes (every accepted sample answered exactly once, every rejected one counted with its
// reason, no NaN or out-of-limit move, bumpless resume after a gap).
#pragma once

#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "../support/csv.hpp"
#include "../support/samples.hpp"
#include "runtime_test_support.hpp"

namespace armpc::fault_testing {

using armpc::testing::ChildProcess;
using armpc::testing::eventually;
using armpc::testing::TempDir;

// The thesis SISO plant (8.78) ten times faster, 1/((0.1s+1)(0.3s+1)(0.5s+1)), at Ts = 0.1 s:
// the discrete model of the thesis example, on a time scale where a silence of a few
// intervals lasts a fraction of a second. Rate and absolute limits that bind on the setpoint
// steps, so the constrained chain runs every interval.
inline constexpr double ts = 0.1;
inline constexpr double du_max = 0.15;
inline constexpr double u_max = 1.6;
inline constexpr double max_sample_age = 1.0;
inline constexpr int hold_after_missing = 5;

inline std::string fault_model_yaml(const std::string& indent) {
  return indent + "model:\n" + indent + "  transfer_function: {num_s: [1], den_s: [0.015, 0.23, 0.9, 1]}\n" + indent +
         "  mu: 10\n" + indent + "  n: auto\n" + indent + "controllers:\n" + indent +
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n" + indent +
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n";
}

// The loops file: loop `f` (and `extra` appended to its mapping).
inline std::string fault_loops_yaml(const std::string& extra = "") {
  std::ostringstream s;
  s << "loops:\n  - loop_id: f\n    sample_time: " << ts << "\n"
    << fault_model_yaml("    ") << "    limits: {du_min: -" << du_max << ", du_max: " << du_max << ", u_min: -" << u_max
    << ", u_max: " << u_max << "}\n"
    << "    timeouts: {max_sample_age: " << max_sample_age << ", hold_after_missing: " << hold_after_missing << "}\n"
    << "    certification: {require: false}\n"
    << extra;
  return s.str();
}

// The plant's simulation: setpoint steps (published by the plant unless --no-schedules), a
// step disturbance and measurement noise, so the loop moves throughout.
inline std::string fault_simulation_yaml(long samples) {
  std::ostringstream s;
  s << "sample_time: " << ts << "\nsamples: " << samples << "\nseed: 3\n"
    << "plant:\n  transfer_function: {num_s: [1], den_s: [0.015, 0.23, 0.9, 1]}\n"
    << fault_model_yaml("") << "setpoint: [{k: 3, r: [1.0]}, {k: " << samples / 2 << ", r: [-0.5]}]\n"
    << "disturbances: [{shape: step, output: 1, start: " << samples / 3 << ", amplitude: 0.3}]\n"
    << "noise: [{output: 1, variance: 0.0001}]\n";
  return s.str();
}

inline std::vector<std::string> service_args(const std::string& config) {
  return {ARMPC_SERVICE_EXE, "--config", config, "--status-period-ms", "200"};
}

// The service's arguments with `more` after them.
inline std::vector<std::string> service_args(const std::string& config, const std::vector<std::string>& more) {
  std::vector<std::string> args = service_args(config);
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

// A lock-step armpc-plant on loop f writing its fault log.
inline std::vector<std::string> plant_args(const std::string& sim, const std::string& log, const std::string& samples,
                                           const std::vector<std::string>& more = {}) {
  std::vector<std::string> args = {ARMPC_PLANT_EXE, "--loop",      "f", "--simulation", sim,    "--mode",
                                   "lockstep",      "--fault-log", log, "--samples",    samples};
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

// A crash: SIGKILL by PID, and reaped.
inline void kill_hard(ChildProcess& p) {
  ::kill(p.pid(), SIGKILL);
  EXPECT_EQ(p.wait(std::chrono::seconds(10)), 128 + SIGKILL);
}

// One row of armpc-plant's fault log.
struct FaultRow {
  long k = 0;
  std::uint64_t seq = 0;
  std::string fault, answer, state, path;
  double delay = 0.0, alpha = 0.0;
  int copies = 0;
  double y = 0.0, u = 0.0, du = 0.0;
  bool move() const { return answer == "move"; }
};

// The rows of a fault log, also of one the plant is still writing: a last line without its
// '\n' is a row being written (the reader can see part of a write), not a row.
inline std::vector<FaultRow> read_fault_log(const std::string& path) {
  std::vector<FaultRow> rows;
  // header: k,seq,fault,delay_s,copies,answer,state,path,alpha,y1,u1,du1
  for (std::vector<std::string> c : armpc::testing::read_text_csv(path).rows) {
    while (c.size() < 12) c.emplace_back();
    FaultRow r;
    r.k = std::stol(c[0]);
    r.seq = std::stoull(c[1]);
    r.fault = c[2];
    r.delay = std::stod(c[3]);
    r.copies = std::stoi(c[4]);
    r.answer = c[5];
    r.state = c[6];
    r.path = c[7];
    r.alpha = c[8].empty() ? 0.0 : std::stod(c[8]);
    if (r.k >= 0) {
      r.y = std::stod(c[9]);
      r.u = std::stod(c[10]);
      r.du = std::stod(c[11]);
    }
    rows.push_back(r);
  }
  return rows;
}

// Samples the plant has recorded so far (it flushes every row).
inline long rows_logged(const std::string& path) {
  long n = 0;
  for (const auto& r : read_fault_log(path)) n += r.k >= 0;
  return n;
}

// What a scenario run leaves for its checks.
struct ScenarioRun {
  int plant_rc = -1;
  std::vector<FaultRow> rows;
  StatusSample status;
  std::string plant_log, service_log;
};

inline long count_fault(const std::vector<FaultRow>& rows, const std::string& fault) {
  long n = 0;
  for (const auto& r : rows) n += r.k >= 0 && r.fault == fault;
  return n;
}

// Every Status the service publishes, as the test sees them (deep history: none is missed).
class StatusWatch {
 public:
  StatusWatch()
      : topics_(participant_), reader_(participant_, topics_.status, deep(dds::status_qos(std::chrono::seconds(3)))) {}

  // The newest Status of the loop after taking everything pending.
  StatusSample latest(const std::string& loop) {
    poll();
    auto it = latest_.find(loop);
    return it == latest_.end() ? StatusSample{} : it->second;
  }
  bool seen(const std::string& loop) {
    poll();
    return latest_.count(loop) > 0;
  }
  // Whether any Status of the loop so far had this state.
  bool saw_state(const std::string& loop, LoopState s) {
    poll();
    return states_[loop].count(s) > 0;
  }
  // Waits for a Status stamped after `after_ns` (the counters then include everything before).
  StatusSample after(const std::string& loop, std::int64_t after_ns,
                     std::chrono::milliseconds bound = std::chrono::seconds(20)) {
    StatusSample st;
    eventually(
        [&] {
          st = latest(loop);
          return st.source_stamp_ns > after_ns;
        },
        bound);
    return st;
  }
  dds::Participant& participant() { return participant_; }
  dds::Topics& topics() { return topics_; }

 private:
  static dds::Qos deep(dds::Qos q) {
    dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1000);
    return q;
  }
  void poll() {
    reader_.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      latest_[s.loop_id] = s;
      states_[s.loop_id].insert(s.state);
    });
  }
  dds::Participant participant_;
  dds::Topics topics_;
  dds::SampleReader<StatusSample> reader_;
  std::map<std::string, StatusSample> latest_;
  std::map<std::string, std::set<LoopState>> states_;
};

// A scenario's set-up: its directory, the loops file (loop f, `loop_extra` appended to it), the
// plant's simulation of `samples`, the Status watch (made first, so that it sees the service's
// first Status) and armpc-service on the loops file (with `service_extra` arguments), its output
// in service.log.
struct FaultLoopService {
  FaultLoopService(const std::string& tag, long samples, const std::string& loop_extra = "",
                   const std::vector<std::string>& service_extra = {})
      : dir(tag),
        loops(dir.write("loops.yaml", fault_loops_yaml(loop_extra))),
        sim(dir.write("sim.yaml", fault_simulation_yaml(samples))),
        service(service_args(loops, service_extra), dir.file("service.log")) {}
  // The loop's first Status has been seen.
  bool up() {
    return eventually([&] { return watch.seen("f"); });
  }
  // The run's end: the Status after now (its counters include everything before), the plant's
  // fault log, the service stopped (exit 0).
  ScenarioRun finish() {
    ScenarioRun run;
    run.status = watch.after("f", dds::now_ns());
    run.rows = read_fault_log(dir.file("faults.csv"));
    EXPECT_EQ(service.stop(), 0) << service.log();
    run.service_log = service.log();
    return run;
  }
  TempDir dir;
  std::string loops, sim;
  StatusWatch watch;
  ChildProcess service;
};

// The trace never carries a NaN, an input outside [-u_max, u_max] or a move beyond the rate
// limit; a row the service answered is the one that applied the move. Returns the number of
// resumes checked (first move after a gap: a withheld, rejected, held or frozen sample, or
// the first move of the log).
inline int check_trace(const std::vector<FaultRow>& rows) {
  int resumes = 0;
  bool gap = true;
  for (const auto& r : rows) {
    if (r.k < 0) continue;
    EXPECT_TRUE(std::isfinite(r.u) && std::isfinite(r.du) && std::isfinite(r.y)) << "k = " << r.k;
    EXPECT_LE(std::abs(r.u), u_max + 1e-9) << "k = " << r.k;
    EXPECT_LE(std::abs(r.du), du_max + 1e-9) << "k = " << r.k;
    if (!r.move()) {
      EXPECT_EQ(r.du, 0.0) << "k = " << r.k << ": no move, the input is held";
      gap = true;
      continue;
    }
    if (gap) {
      // Bumpless resume: the first move after any gap stays within the rate limit.
      EXPECT_LE(std::abs(r.du), du_max + 1e-9) << "first move after a gap, k = " << r.k;
      ++resumes;
    }
    gap = false;
  }
  return resumes;
}

// What the service must have counted for one plant run (one writer, seq from 1), from the
// plant's own record of what it injected.
struct Expected {
  std::uint64_t accepted = 0, dimension = 0, nonfinite = 0, out_of_range = 0, duplicate = 0, reordered = 0, stale = 0,
                lost = 0;
};

inline Expected expected_counts(const std::vector<FaultRow>& rows, double stale_after_s = max_sample_age) {
  Expected e;
  std::set<std::uint64_t> accepted;
  std::uint64_t max_accepted = 0;
  for (const auto& r : rows) {
    if (r.k < 0) continue;
    if (r.move()) {
      ++e.accepted;
      accepted.insert(r.seq);
      max_accepted = std::max(max_accepted, r.seq);
    }
    if (r.fault == "nan" || r.fault == "inf") ++e.nonfinite;
    if (r.fault == "wrong-length") ++e.dimension;
    if (r.fault == "spike") ++e.out_of_range;
    if (r.fault == "stale") ++e.stale;
    if (r.fault == "duplicate") ++e.duplicate;
    if (r.fault == "reorder") ++e.reordered;
    if (r.fault == "delay" && !r.move()) {
      // Only a sample delayed beyond the age limit may be refused (as stale).
      EXPECT_GT(r.delay, stale_after_s - 0.1) << "k = " << r.k << " delayed " << r.delay << " s was not answered";
      ++e.stale;
    }
    if (r.fault == "delay" && r.move()) {
      EXPECT_LT(r.delay, stale_after_s + 0.1) << "k = " << r.k << " delayed " << r.delay << " s was accepted";
    }
  }
  // Samples the service never accepted below its last accepted seq: the gaps it counts as lost.
  for (std::uint64_t s = 1; s < max_accepted; ++s) e.lost += accepted.count(s) == 0;
  return e;
}

// The scenario invariants on one run: the service's counters equal what the plant saw and
// injected; every move in the log belongs to exactly one accepted sample; no stray answers.
inline void check_counters(const std::vector<FaultRow>& rows, const StatusSample& st) {
  const Expected e = expected_counts(rows);
  const StatusCounters& c = st.counters;
  EXPECT_EQ(c.accepted, e.accepted) << "accepted samples = moves the plant received";
  EXPECT_EQ(c.answered, c.accepted) << "every accepted sample answered exactly once";
  EXPECT_EQ(c.rejected.nonfinite, e.nonfinite);
  EXPECT_EQ(c.rejected.dimension, e.dimension);
  EXPECT_EQ(c.rejected.out_of_range, e.out_of_range);
  EXPECT_EQ(c.rejected.stale, e.stale);
  EXPECT_EQ(c.rejected.duplicate, e.duplicate);
  EXPECT_EQ(c.rejected.reordered, e.reordered);
  EXPECT_EQ(c.rejected.unknown_loop + c.rejected.bad_alpha + c.rejected.bad_controller + c.rejected.bad_quality +
                c.rejected.not_permitted,
            0u);
  EXPECT_EQ(c.samples_lost, e.lost) << "every seq never accepted below the last accepted one is counted lost";
  EXPECT_EQ(c.solver_fallbacks, 0u);
  for (const auto& r : rows) EXPECT_NE(r.fault, "stray-move") << "seq " << r.seq << " answered twice or late";
  // A sample rejected by the service was answered by a Status naming it (the plant saw it).
  long rejected_rows = 0;
  for (const auto& r : rows) rejected_rows += r.answer == "rejected";
  EXPECT_EQ(static_cast<std::uint64_t>(rejected_rows), e.nonfinite + e.dimension + e.out_of_range + e.stale);
}

}  // namespace armpc::fault_testing
