// libFuzzer target: the sample validator and a loop's life (runtime::LoopRuntime) under
// arbitrary sample sequences. The input bytes decode into up to 64 operations on one of two loops:
// measurements (plausible or raw: any double bit pattern, any length, seq jumps, stale or
// future stamps, three writers, any quality), tunings (any alpha, pair, surface, hold),
// setpoints (any length, NaN, trajectories) and clock ticks. After every operation it checks:
//   - a move is finite, its du inside [du_min, du_max], and its u = u(k-1) + du inside
//     [u_min, u_max] (or, when the plant reports u(k-1) outside them, no farther outside);
//   - every accepted measurement is answered by exactly one move carrying its seq;
//   - a measurement (or a setpoint) outside its loop's measurement_range is never accepted;
//   - a rejected sample is counted once, under its reason, and changes neither alpha, the
//     controller pair, the setpoint nor the hold (only the documented running -> holding step);
//   - a decoded Status never carries a NaN alpha.
// A failed check prints what was wrong and aborts (libFuzzer keeps the input).
//
// Both loops give the solver chain 5 ms per interval (solver.time_budget): raw-double samples of
// magnitude 1e150 and more are finite, so they are accepted, and their QPs send the chain down to
// Ipopt, which under ASan's allocator spends tens of milliseconds per such solve. The contract
// checked holds whichever stage answers (a spent budget clips: feasible, status fallback), and
// the budget keeps a run of 1e6 inputs to hours.
//
// The two loops are built once and live across inputs, as a service's loop lives across a stream
// of samples (building one, with its certificates, costs far more than a thousand operations), so
// the clock and the sequence numbers carry on from input to input and a finding may need the
// inputs before it: rerun the corpus with the artifact last to reproduce it.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "runtime/loop_runtime.hpp"

using namespace armpc;

namespace {

// The thesis process (8.78) under |du| <= 0.2, 0 <= u <= 1.5, two controllers, no measurement
// range (so absurd finite samples reach the solver chain); and a small 2x2 loop with three
// controllers (the tuning surface), asymmetric limits and a measurement range.
const char* loops_yaml = R"(
loops:
  - loop_id: siso
    sample_time: 1.0
    model:
      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}
      mu: 10
      n: auto
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 3, move_weight: [0.05]}
    limits: {du_min: -0.2, du_max: 0.2, u_min: 0.0, u_max: 1.5}
    timeouts: {max_sample_age: 2.0, hold_after_missing: 2}
    certification: {require: false}
    solver: {time_budget: 0.005}
  - loop_id: mimo
    sample_time: 0.5
    model:
      markov: [[[0, 0], [0, 0]], [[0.5, -0.2], [0.1, 0.4]], [[0.3, -0.1], [0.05, 0.3]]]
      ar: [[[-0.6, 0], [0, -0.5]]]
      input: [[[0.1, 0], [0, 0.1]]]
    controllers:
      - {id: slow, prediction_horizon: 8, control_horizon: 2, move_weight: [1.0, 1.0]}
      - {id: fast, prediction_horizon: 8, control_horizon: 3, move_weight: [0.1, 0.1]}
      - {id: failsafe, prediction_horizon: 8, control_horizon: 1, move_weight: [5.0, 5.0]}
    limits: {du_min: [-0.5, -0.1], du_max: [0.3, 0.1], u_min: [-1.0, 0.0], u_max: [1.0, 2.0]}
    measurement_range: {y_min: -50, y_max: [50, 40], u_applied_min: -10, u_applied_max: [10, 12]}
    setpoint: [1, -1]
    certification: {require: true}
    solver: {time_budget: 0.005}
)";

// One loop under test with the writers' counters that carry across inputs.
struct LoopUnderTest {
  std::unique_ptr<runtime::LoopRuntime> rt;
  std::int64_t now = 1'700'000'000'000'000'000;
  std::uint64_t seq = 0, tuning_seq = 0, setpoint_seq = 0;
};
std::vector<LoopUnderTest> g_loops;

[[noreturn]] void fail(const char* what, double a = 0.0, double b = 0.0) {
  std::fprintf(stderr, "fuzz_sample_validator: %s (%.17g, %.17g)\n", what, a, b);
  std::abort();
}

// Reads the input front to back; past the end everything is zero.
class Bytes {
 public:
  Bytes(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  bool more() const { return i_ < n_; }
  std::uint8_t u8() { return i_ < n_ ? d_[i_++] : 0; }
  std::int8_t i8() { return static_cast<std::int8_t>(u8()); }
  std::uint64_t u64() {
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v = (v << 8) | u8();
    return v;
  }
  double raw_double() {  // any bit pattern: NaN, Inf, denormals, 1e308
    const std::uint64_t v = u64();
    double d;
    std::memcpy(&d, &v, sizeof d);
    return d;
  }
  double plausible() { return i8() / 32.0; }  // [-4, 4) in steps of 1/32: keeps the loop running

 private:
  const std::uint8_t* d_;
  std::size_t n_, i_ = 0;
};

// base + delta, floored at 0 (a seq that wrapped to 2^64 - 1 would close the loop for good).
std::uint64_t shifted(std::uint64_t base, std::int64_t delta) {
  if (delta < 0) return static_cast<std::uint64_t>(-delta) > base ? 0 : base - static_cast<std::uint64_t>(-delta);
  return base + static_cast<std::uint64_t>(delta);
}

struct Snapshot {
  LoopState state;
  double alpha, alpha1;
  Vector setpoint;
  bool hold;
  StatusCounters counters;
};

Snapshot snapshot(const runtime::LoopRuntime& rt) {
  return {rt.state(), rt.alpha(), rt.alpha1(), rt.setpoint(), rt.supervisor_hold(), rt.counters()};
}

void check_rejected(const Snapshot& before, const runtime::LoopRuntime& rt) {
  if (rt.alpha() != before.alpha || rt.alpha1() != before.alpha1)
    fail("a rejected sample changed alpha", before.alpha, rt.alpha());
  if (rt.setpoint() != before.setpoint) fail("a rejected sample changed the setpoint");
  if (rt.supervisor_hold() != before.hold) fail("a rejected sample changed the hold");
  const bool held = before.state == LoopState::running && rt.state() == LoopState::holding;
  if (rt.state() != before.state && !held) fail("a rejected sample changed the loop state");
  if (rt.counters().rejected.total() != before.counters.rejected.total() + 1) fail("a rejection was not counted once");
  if (rt.counters().accepted != before.counters.accepted || rt.counters().answered != before.counters.answered)
    fail("a rejected sample counted as accepted or answered");
  if (rt.last_reject_reason() == RejectReason::none) fail("a rejection without a reason");
}

void check_move(const runtime::LoopRuntime& rt, const MeasurementSample& m, const Snapshot& before) {
  const MoveSample& mv = rt.move();
  const MoveLimits& lim = rt.controller().design().limits;
  if (mv.seq != m.seq)
    fail("the move does not carry the measurement's seq", static_cast<double>(mv.seq), static_cast<double>(m.seq));
  const config::MeasurementRange& range = rt.config().measurement_range;
  auto check_inside = [](const std::vector<double>& v, const Vector& lo, const Vector& hi, const char* what) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!(v[i] >= lo(static_cast<Eigen::Index>(i)) && v[i] <= hi(static_cast<Eigen::Index>(i))))
        fail(what, v[i], static_cast<double>(i));
  };
  check_inside(m.y, range.y_min, range.y_max, "a measurement outside measurement_range was accepted");
  check_inside(m.u_applied, range.u_applied_min, range.u_applied_max,
               "an applied input outside measurement_range was accepted");
  if (rt.counters().accepted != before.counters.accepted + 1 || rt.counters().answered != before.counters.answered + 1)
    fail("an accepted measurement was not answered exactly once");
  for (std::size_t j = 0; j < mv.du.size(); ++j) {
    const double du = mv.du[j], u = mv.u[j], u_prev = m.u_applied[j];
    const Eigen::Index e = static_cast<Eigen::Index>(j);
    if (!std::isfinite(du) || !std::isfinite(u)) fail("non-finite move", du, u);
    if (du < lim.du_min(e) || du > lim.du_max(e)) fail("du outside the rate limits", du, lim.du_max(e));
    if (std::abs(u - (u_prev + du)) > 1e-9 * (1.0 + std::abs(u))) fail("u != u(k-1) + du", u, u_prev + du);
    auto outside = [&](double v) { return std::max({lim.u_min(e) - v, v - lim.u_max(e), 0.0}); };
    const double tol = 1e-12 * (1.0 + std::abs(u));
    if (outside(u_prev) == 0.0) {
      if (outside(u) > tol) fail("u outside the absolute limits", u, outside(u));
    } else if (outside(u) > outside(u_prev) + tol) {
      fail("u moved farther outside the absolute limits", u, u_prev);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  spdlog::set_level(spdlog::level::off);  // every applied tuning is logged: not the point here
  for (const auto& c : config::parse_loops_file(config::ConfigNode::load_string(loops_yaml, "fuzz-loops.yaml"))) {
    LoopUnderTest l;
    l.rt = std::make_unique<runtime::LoopRuntime>(c);
    g_loops.push_back(std::move(l));
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  LoopUnderTest& l = g_loops[in.u8() % g_loops.size()];
  runtime::LoopRuntime& rt = *l.rt;
  const config::LoopConfig& cfg = rt.config();
  const std::size_t ny = static_cast<std::size_t>(rt.controller().ny()),
                    nu = static_cast<std::size_t>(rt.controller().nu());
  const std::int64_t ts = static_cast<std::int64_t>(cfg.sample_time * 1e9);
  std::int64_t& now = l.now;
  std::uint64_t &seq = l.seq, &tuning_seq = l.tuning_seq, &setpoint_seq = l.setpoint_seq;
  MeasurementSample m;
  m.loop_id = cfg.loop_id;
  TuningSample t;
  t.loop_id = cfg.loop_id;
  SetpointSample s;
  s.loop_id = cfg.loop_id;
  for (int op = 0; op < 64 && in.more(); ++op) {
    const std::uint8_t kind = in.u8();
    now += static_cast<std::int64_t>(in.u8()) * ts / 16;
    const Snapshot before = snapshot(rt);
    runtime::Outcome outcome = runtime::Outcome::rejected;
    switch (kind % 6) {
      case 0:
      case 1: {  // plausible measurement, mostly in order
        seq += static_cast<std::uint64_t>(static_cast<std::int64_t>(in.i8() % 3) + 1);
        m.seq = seq;
        m.source_stamp_ns = now - static_cast<std::int64_t>(in.u8()) * ts / 64;
        m.y.resize(ny);
        m.u_applied.resize(nu);
        for (auto& v : m.y) v = in.plausible();
        for (auto& v : m.u_applied) v = in.plausible() / 2.0;
        m.measured_disturbance.clear();
        m.quality = static_cast<Quality>(in.u8() % 4 == 0 ? in.u8() % 3 : 0);
        outcome = rt.on_measurement(m, now, in.u8() % 8 == 0 ? 2 : 1);
        break;
      }
      case 2: {  // raw measurement: any length, values, seq, stamp, writer
        m.seq = shifted(seq, static_cast<std::int64_t>(in.i8()) * ((in.u8() & 1) ? 1 : 1000));
        seq = std::max(seq, m.seq);
        m.source_stamp_ns = now + static_cast<std::int64_t>(in.u64() % (40 * static_cast<std::uint64_t>(ts))) - 20 * ts;
        m.y.resize(in.u8() % 4 == 0 ? in.u8() % 5 : ny);
        m.u_applied.resize(in.u8() % 4 == 0 ? in.u8() % 5 : nu);
        m.measured_disturbance.resize(in.u8() % 8 == 0 ? 1 : 0);
        for (auto& v : m.y) v = in.raw_double();
        for (auto& v : m.u_applied) v = in.raw_double();
        m.quality = static_cast<Quality>(in.u8() % 3);
        outcome = rt.on_measurement(m, now, in.u8() % 3);
        break;
      }
      case 3: {  // tuning
        t.seq = (in.u8() & 3) ? ++tuning_seq : shifted(tuning_seq, in.i8());
        tuning_seq = std::max(tuning_seq, t.seq);
        t.requester = "fuzz";
        t.alpha = (in.u8() & 1) ? in.raw_double() : in.u8() / 255.0;
        t.alpha1 = (in.u8() & 1) ? in.raw_double() : in.u8() / 255.0;
        t.controller_low = in.u8() % 4;
        t.controller_high = in.u8() % 4;
        t.surface = in.u8() % 4 == 0;
        t.hold = in.u8() % 8 == 0;
        outcome = rt.on_tuning(t, now);
        break;
      }
      case 4: {  // setpoint
        s.seq = (in.u8() & 3) ? ++setpoint_seq : shifted(setpoint_seq, in.i8());
        setpoint_seq = std::max(setpoint_seq, s.seq);
        s.r.resize(in.u8() % 4 == 0 ? in.u8() % 4 : ny);
        for (auto& v : s.r) v = (in.u8() & 1) ? in.raw_double() : in.plausible();
        s.trajectory_steps = in.u8() % 16 == 0 ? 1 : 0;
        s.r_trajectory.assign(s.trajectory_steps * ny, 0.0);
        outcome = rt.on_setpoint(s, now);
        if (outcome == runtime::Outcome::applied) {
          const config::MeasurementRange& range = rt.config().measurement_range;
          for (Eigen::Index i = 0; i < rt.setpoint().size(); ++i)
            if (!(rt.setpoint()(i) >= range.y_min(i) && rt.setpoint()(i) <= range.y_max(i)))
              fail("a setpoint outside measurement_range was applied", rt.setpoint()(i), static_cast<double>(i));
        }
        break;
      }
      default:  // time passes
        now += static_cast<std::int64_t>(in.u8()) * ts;
        rt.on_tick(now);
        continue;
    }
    if (outcome == runtime::Outcome::move) {
      check_move(rt, m, before);
    } else if (outcome == runtime::Outcome::rejected) {
      check_rejected(before, rt);
    } else if (!(rt.alpha() >= 0.0 && rt.alpha() <= 1.0 && rt.alpha1() >= 0.0 && rt.alpha1() <= 1.0)) {
      fail("an applied tuning left alpha outside [0, 1]", rt.alpha(), rt.alpha1());
    }
    const StatusSample& st = rt.status(now);
    if (std::isnan(st.alpha)) fail("Status carries a NaN alpha");
  }
  return 0;
}
