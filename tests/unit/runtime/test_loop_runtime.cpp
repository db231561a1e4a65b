// LoopRuntime without a network: validation at the edge, the loop's life, tuning by seq, the
// certificate policy, and the clip stage.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "config/config_error.hpp"
#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "core/sim/plant.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime/registry.hpp"
#include "runtime_test_support.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;
using runtime::LoopRuntime;
using runtime::Outcome;

namespace {

constexpr std::int64_t s = 1'000'000'000;

config::LoopConfig siso_config(const std::string& extra = "") {
  const auto root = config::ConfigNode::load_string(armpc::testing::siso_loops_yaml("siso", extra), "test.yaml");
  return config::parse_loops(root["loops"]).at(0);
}

using armpc::test::thesis_plant;

MeasurementSample measurement(std::uint64_t seq, double y, double u, std::int64_t stamp) {
  MeasurementSample m;
  m.loop_id = "siso";
  m.seq = seq;
  m.source_stamp_ns = stamp;
  m.y = {y};
  m.u_applied = {u};
  return m;
}

TuningSample tuning(std::uint64_t seq, double alpha, const std::string& who = "test") {
  TuningSample t;
  t.loop_id = "siso";
  t.seq = seq;
  t.requester = who;
  t.alpha = alpha;
  return t;
}

SetpointSample setpoint(std::uint64_t seq, double r) {
  SetpointSample sp;
  sp.loop_id = "siso";
  sp.seq = seq;
  sp.r = {r};
  return sp;
}

// Drives the runtime in closed loop with the thesis plant for `n` samples from seq `first`.
struct ClosedLoop {
  sim::TransferFunctionPlant plant{thesis_plant()};
  std::uint64_t seq = 0;
  std::int64_t t = 100 * s;
  ClosedLoop() { plant.reset(Vector::Zero(1)); }
  MeasurementSample next() {
    t += s;
    return measurement(++seq, plant.measure()(0), plant.applied_input()(0), t);
  }
  void apply(const MoveSample& mv) { plant.apply(Vector::Constant(1, mv.u[0])); }
};

}  // namespace

TEST(LoopRuntime, AnswersEachAcceptedMeasurementWithItsSeqAndRunsFromWaiting) {
  LoopRuntime rt(siso_config());
  EXPECT_EQ(rt.state(), LoopState::waiting);
  ASSERT_EQ(rt.on_setpoint(setpoint(1, 1.0), 0), Outcome::applied);
  ClosedLoop cl;
  for (int k = 0; k < 60; ++k) {
    const auto m = cl.next();
    ASSERT_EQ(rt.on_measurement(m, cl.t), Outcome::move);
    EXPECT_EQ(rt.move().seq, m.seq);
    EXPECT_EQ(rt.move().loop_id, "siso");
    EXPECT_EQ(rt.move().state, LoopState::running);
    ASSERT_EQ(rt.move().controllers.size(), 2u);
    EXPECT_EQ(rt.move().controllers[0].controller, 0u);
    EXPECT_EQ(rt.move().controllers[1].controller, 1u);
    EXPECT_EQ(rt.move().controllers[0].path, SolverPath::unconstrained);
    EXPECT_EQ(rt.move().controllers[0].status, SolverStatus::solved);
    EXPECT_NEAR(rt.move().u[0], m.u_applied[0] + rt.move().du[0], 1e-15);
    cl.apply(rt.move());
  }
  EXPECT_EQ(rt.state(), LoopState::running);
  EXPECT_NEAR(cl.plant.measure()(0), 1.0, 1e-3);  // tracks the setpoint
  const StatusSample& st = rt.status(cl.t);
  EXPECT_EQ(st.counters.accepted, 60u);
  EXPECT_EQ(st.counters.answered, 60u);
  EXPECT_EQ(st.counters.setpoints_applied, 1u);
  EXPECT_EQ(st.metrics.steps, 60u);
  EXPECT_EQ(st.heartbeat, 1u);
  EXPECT_EQ(rt.status(cl.t).heartbeat, 2u);
}

// A rejected sample changes nothing: the run with bad samples injected gives the same moves
// as the clean run, and every rejection is counted under its reason.
TEST(LoopRuntime, RejectedSamplesChangeNoStateAndAreCounted) {
  LoopRuntime clean(siso_config()), dirty(siso_config());
  clean.on_setpoint(setpoint(1, 1.0), 0);
  dirty.on_setpoint(setpoint(1, 1.0), 0);
  ClosedLoop cl;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k < 30; ++k) {
    const auto m = cl.next();
    if (k > 0) {
      auto wrong_dims = m;
      wrong_dims.y.push_back(0.0);
      EXPECT_EQ(dirty.on_measurement(wrong_dims, cl.t), Outcome::rejected);
      EXPECT_EQ(dirty.last_reject_reason(), RejectReason::dimension);
      auto not_finite = m;
      not_finite.y[0] = nan;
      EXPECT_EQ(dirty.on_measurement(not_finite, cl.t), Outcome::rejected);
      EXPECT_EQ(dirty.last_reject_reason(), RejectReason::nonfinite);
      auto stale = m;
      stale.source_stamp_ns = cl.t - 31 * s;  // limit 30 s
      EXPECT_EQ(dirty.on_measurement(stale, cl.t), Outcome::rejected);
      EXPECT_EQ(dirty.last_reject_reason(), RejectReason::stale);
      auto bad = m;
      bad.quality = Quality::bad;
      EXPECT_EQ(dirty.on_measurement(bad, cl.t), Outcome::rejected);
      EXPECT_EQ(dirty.last_reject_reason(), RejectReason::bad_quality);
      auto old = measurement(m.seq - 1, 5.0, 5.0, cl.t);
      EXPECT_EQ(dirty.on_measurement(old, cl.t), Outcome::rejected);
      EXPECT_EQ(dirty.last_reject_reason(), RejectReason::duplicate);
      if (m.seq > 2) {
        auto older = measurement(m.seq - 2, 5.0, 5.0, cl.t);
        EXPECT_EQ(dirty.on_measurement(older, cl.t), Outcome::rejected);
        EXPECT_EQ(dirty.last_reject_reason(), RejectReason::reordered);
      }
      EXPECT_EQ(dirty.state(), LoopState::running);
    }
    ASSERT_EQ(clean.on_measurement(m, cl.t), Outcome::move);
    ASSERT_EQ(dirty.on_measurement(m, cl.t), Outcome::move);
    EXPECT_EQ(dirty.move().du, clean.move().du);
    EXPECT_EQ(dirty.move().u, clean.move().u);
    // The same measurement again is a duplicate and is not answered a second time.
    EXPECT_EQ(dirty.on_measurement(m, cl.t), Outcome::rejected);
    cl.apply(clean.move());
  }
  const auto& c = dirty.status(cl.t).counters;
  EXPECT_EQ(c.accepted, 30u);
  EXPECT_EQ(c.answered, 30u);
  EXPECT_EQ(c.rejected.dimension, 29u);
  EXPECT_EQ(c.rejected.nonfinite, 29u);
  EXPECT_EQ(c.rejected.stale, 29u);
  EXPECT_EQ(c.rejected.bad_quality, 29u);
  EXPECT_EQ(c.rejected.duplicate, 29u + 30u);
  EXPECT_EQ(c.rejected.reordered, 28u);
  EXPECT_EQ(dirty.status(cl.t).last_reject_reason, RejectReason::duplicate);
  EXPECT_FALSE(dirty.status(cl.t).last_error.empty());
}

// A finite sample outside the loop's measurement_range (a sensor's span, an actuator's travel)
// is refused before any mathematics, like a NaN: counted as out-of-range with the field named,
// changing nothing. The ends of the range are inside. Without the range the same absurd sample
// would be accepted (finite) and solved.
// The configured setpoint is the reference from the first interval: the run equals a run that
// got the same r as a Setpoint sample before its first measurement, and a Setpoint sample
// later replaces it. A Setpoint the sensors cannot read is refused and changes nothing.
TEST(LoopRuntime, ConfiguredSetpointIsTheReferenceUntilASetpointSampleReplacesIt) {
  LoopRuntime configured(siso_config("    setpoint: [0.8]\n    measurement_range: {y_min: -2, y_max: 2}\n")),
      sent(siso_config());
  EXPECT_EQ(configured.setpoint()(0), 0.8);
  EXPECT_EQ(sent.setpoint()(0), 0.0);
  ASSERT_EQ(sent.on_setpoint(setpoint(1, 0.8), 0), Outcome::applied);
  ClosedLoop cl;
  for (int k = 0; k < 50; ++k) {
    const auto m = cl.next();
    ASSERT_EQ(configured.on_measurement(m, cl.t), Outcome::move);
    ASSERT_EQ(sent.on_measurement(m, cl.t), Outcome::move);
    EXPECT_EQ(configured.move().du, sent.move().du) << "k = " << k;
    cl.apply(configured.move());
  }
  EXPECT_NEAR(cl.plant.measure()(0), 0.8, 1e-3);  // tracks the configured setpoint
  EXPECT_EQ(configured.status(cl.t).counters.setpoints_applied, 0u);

  // Outside measurement_range's y span: refused as out-of-range, the reference stays.
  ASSERT_EQ(configured.on_setpoint(setpoint(1, 2.5), cl.t), Outcome::rejected);
  EXPECT_EQ(configured.last_reject_reason(), RejectReason::out_of_range);
  EXPECT_NE(configured.status(cl.t).last_error.find("setpoint r[0] (y1) = 2.5 is outside measurement_range [-2, 2]"),
            std::string::npos)
      << configured.status(cl.t).last_error;
  EXPECT_EQ(configured.setpoint()(0), 0.8);
  EXPECT_EQ(configured.status(cl.t).counters.rejected.out_of_range, 1u);

  // A Setpoint sample replaces the configured reference (seq 1 is newer than none).
  ASSERT_EQ(configured.on_setpoint(setpoint(1, -0.5), cl.t), Outcome::applied);
  EXPECT_EQ(configured.setpoint()(0), -0.5);
  for (int k = 0; k < 50; ++k) {
    const auto m = cl.next();
    ASSERT_EQ(configured.on_measurement(m, cl.t), Outcome::move);
    cl.apply(configured.move());
  }
  EXPECT_NEAR(cl.plant.measure()(0), -0.5, 1e-3);
}

TEST(LoopRuntime, MeasurementOutsideItsRangeIsRefusedAndChangesNothing) {
  // The input limits lie inside the applied-input range (a configuration rule); both loops have them.
  const std::string limits = "    limits: {u_min: -1000, u_max: 1000}\n";
  LoopRuntime clean(siso_config(limits)),
      ranged(siso_config(limits +
                         "    measurement_range: {y_min: -5, y_max: 5, u_applied_min: -1000, u_applied_max: 1000}\n"));
  clean.on_setpoint(setpoint(1, 1.0), 0);
  ranged.on_setpoint(setpoint(1, 1.0), 0);
  ClosedLoop cl;
  std::uint64_t refused = 0;
  for (int k = 0; k < 30; ++k) {
    const auto m = cl.next();
    // m with each of `values` in its field[0] in turn: each refused as out of range, the last
    // one named in Status by `named`.
    auto refuse = [&](std::vector<double> MeasurementSample::*field, std::initializer_list<double> values,
                      const std::string& named) {
      for (double v : values) {
        auto bad = m;
        (bad.*field)[0] = v;
        ASSERT_EQ(ranged.on_measurement(bad, cl.t), Outcome::rejected) << v;
        EXPECT_EQ(ranged.last_reject_reason(), RejectReason::out_of_range);
        ++refused;
      }
      EXPECT_NE(ranged.status(cl.t).last_error.find(named), std::string::npos) << ranged.status(cl.t).last_error;
    };
    if (k > 0) {
      ASSERT_NO_FATAL_FAILURE(refuse(&MeasurementSample::y, {5.0 + 1e-9, -5.0 - 1e-9, 1e200, -1e200},
                                     "measurement y[0] (y1) = -1e+200 is outside measurement_range [-5, 5]"));
      ASSERT_NO_FATAL_FAILURE(refuse(&MeasurementSample::u_applied, {1000.5, -1e200},
                                     "u_applied[0] (u1) = -1e+200 is outside measurement_range [-1000, 1000]"));
      EXPECT_EQ(ranged.state(), LoopState::running);
    }
    ASSERT_EQ(clean.on_measurement(m, cl.t), Outcome::move);
    ASSERT_EQ(ranged.on_measurement(m, cl.t), Outcome::move);
    EXPECT_EQ(ranged.move().du, clean.move().du);
    EXPECT_EQ(ranged.move().u, clean.move().u);
    cl.apply(clean.move());
  }
  const auto& c = ranged.status(cl.t).counters;
  EXPECT_EQ(c.accepted, 30u);
  EXPECT_EQ(c.answered, 30u);
  EXPECT_EQ(c.rejected.out_of_range, refused);
  EXPECT_EQ(c.rejected.total(), refused);
  // The ends are inside the range.
  cl.t += s;
  EXPECT_EQ(ranged.on_measurement(measurement(cl.seq + 1, 5.0, 1000.0, cl.t), cl.t), Outcome::move);
  // The loop without a range takes the absurd sample: it is finite.
  EXPECT_EQ(clean.on_measurement(measurement(cl.seq + 1, 1e200, 0.0, cl.t), cl.t), Outcome::move);
  EXPECT_EQ(clean.status(cl.t).counters.rejected.total(), 0u);
}

TEST(LoopRuntime, ConsecutiveBadSamplesHoldAndTheReturnIsBumpless) {
  auto cfg = siso_config();
  cfg.timeouts.hold_after_missing = 3;
  LoopRuntime loop(cfg);
  loop.on_setpoint(setpoint(1, 1.0), 0);
  ClosedLoop cl;
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(loop.on_measurement(cl.next(), cl.t), Outcome::move);
    cl.apply(loop.move());
  }
  for (int i = 0; i < 3; ++i) {
    auto m = cl.next();
    m.quality = Quality::bad;
    EXPECT_EQ(loop.on_measurement(m, cl.t), Outcome::rejected);
    cl.plant.apply(cl.plant.applied_input());  // the plant holds its input meanwhile
  }
  EXPECT_EQ(loop.state(), LoopState::holding);
  // Back: the first move after the gap equals the first move of a loop started fresh on the
  // same applied input and output (re-anchored, bumpless).
  const auto back = cl.next();
  LoopRuntime fresh(cfg);
  fresh.on_setpoint(setpoint(1, 1.0), 0);
  ASSERT_EQ(loop.on_measurement(back, cl.t), Outcome::move);
  ASSERT_EQ(fresh.on_measurement(back, cl.t), Outcome::move);
  EXPECT_EQ(loop.state(), LoopState::running);
  EXPECT_EQ(loop.move().du, fresh.move().du);
  EXPECT_EQ(loop.status(cl.t).counters.samples_lost, 3u);  // seq gap over the bad samples
}

TEST(LoopRuntime, SilenceHoldsOnTick) {
  LoopRuntime loop(siso_config());
  ClosedLoop cl;
  ASSERT_EQ(loop.on_measurement(cl.next(), cl.t), Outcome::move);
  EXPECT_FALSE(loop.on_tick(cl.t + 30 * s));
  EXPECT_TRUE(loop.on_tick(cl.t + 32 * s));  // hold_after_missing 30, Ts 1: (30 + 1) s
  EXPECT_EQ(loop.state(), LoopState::holding);
}

TEST(LoopRuntime, TuningLastBySeqWinsWhoeverWroteIt) {
  LoopRuntime loop(siso_config());
  EXPECT_EQ(loop.on_tuning(tuning(1, 0.2, "a"), 0), Outcome::applied);
  EXPECT_EQ(loop.on_tuning(tuning(5, 0.8, "b"), 0), Outcome::applied);
  EXPECT_EQ(loop.on_tuning(tuning(2, 0.4, "a"), 0), Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::reordered);
  EXPECT_EQ(loop.on_tuning(tuning(5, 0.1, "a"), 0), Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::duplicate);
  EXPECT_DOUBLE_EQ(loop.alpha(), 0.8);
  auto bad = tuning(9, 1.5);
  EXPECT_EQ(loop.on_tuning(bad, 0), Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::bad_alpha);
  auto nan = tuning(9, std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(loop.on_tuning(nan, 0), Outcome::rejected);
  auto pair = tuning(9, 0.5);
  pair.controller_high = 7;
  EXPECT_EQ(loop.on_tuning(pair, 0), Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::bad_controller);
  EXPECT_DOUBLE_EQ(loop.alpha(), 0.8);
  const auto& st = loop.status(0);
  EXPECT_EQ(st.counters.tunings_applied, 2u);
  EXPECT_DOUBLE_EQ(st.alpha, 0.8);
}

// The applied move at alpha = a is (1 - a) move(C0) + a move(C1), for every sample of a run.
TEST(LoopRuntime, AlphaBlendsTheTwoControllersMoves) {
  auto cfg = siso_config();
  auto only = [&](std::size_t i) {
    auto c = cfg;
    c.design.controllers = {cfg.design.controllers[i]};
    c.alpha = 0.0;
    return c;
  };
  LoopRuntime blended(cfg), c0(only(0)), c1(only(1));
  ASSERT_EQ(blended.on_tuning(tuning(1, 0.3), 0), Outcome::applied);
  for (auto* r : {&blended, &c0, &c1}) r->on_setpoint(setpoint(1, 1.0), 0);
  ClosedLoop cl;
  for (int k = 0; k < 40; ++k) {
    const auto m = cl.next();
    ASSERT_EQ(blended.on_measurement(m, cl.t), Outcome::move);
    ASSERT_EQ(c0.on_measurement(m, cl.t), Outcome::move);
    ASSERT_EQ(c1.on_measurement(m, cl.t), Outcome::move);
    const double expected = 0.7 * c0.move().du[0] + 0.3 * c1.move().du[0];
    EXPECT_NEAR(blended.move().du[0], expected, 1e-12 * (1.0 + std::abs(expected))) << "k = " << k;
    EXPECT_DOUBLE_EQ(blended.move().alpha, 0.3);
    cl.apply(blended.move());
  }
}

// The test loop with its certification mapping replaced (the fixture ships require: false).
config::LoopConfig certified_siso_config(const std::string& certification, const std::string& extra = "") {
  std::string text = armpc::testing::siso_loops_yaml("siso", extra);
  const std::string plain = "certification: {require: false}";
  text.replace(text.find(plain), plain.size(), "certification: " + certification);
  return config::parse_loops(config::ConfigNode::load_string(text, "test.yaml")["loops"]).at(0);
}

TEST(LoopRuntime, SwitchingCertifiedPairAppliesAnyAlphaAtOnce) {
  LoopRuntime loop(certified_siso_config("{require: switching}"));
  ASSERT_EQ(loop.certificates().size(), 1u);
  const auto& pc = loop.certificates()[0];
  EXPECT_TRUE(pc.error.empty()) << pc.error;
  ASSERT_EQ(pc.level(), CertificateLevel::switching) << pc.stability.detail;
  EXPECT_LT(pc.stability.rho, 1.0);
  EXPECT_GT(pc.certificate.alpha_grid_points, 0u);
  EXPECT_GT(pc.certificate.norm_2[0], 0.0);
  EXPECT_EQ(loop.alpha_rate_limit(), 1.0);
  EXPECT_EQ(loop.on_tuning(tuning(1, 0.5), 0), Outcome::applied);
  EXPECT_EQ(loop.alpha(), 0.5);
  EXPECT_EQ(loop.on_tuning(tuning(2, 0.05), 0), Outcome::applied);  // any jump, any time
  EXPECT_EQ(loop.alpha(), 0.05);
  EXPECT_TRUE(loop.status(0).certificate.certified);
}

TEST(LoopRuntime, FrozenCertifiedPairRampsAlphaAtItsRateLimit) {
  // Example 11.1's pair (M = 1 / M = 2, lambda 0). Without the SDP (sdp_max_states 0) its
  // certificate is the exact segment test alone: its plain and weighted norms are above 1.
  std::string text = armpc::testing::siso_loops_yaml("siso");
  text.replace(text.find(armpc::testing::siso_controllers_yaml),
               std::string(armpc::testing::siso_controllers_yaml).size(),
               "\n    controllers:\n      - {id: m1, prediction_horizon: 10, control_horizon: 1}\n"
               "      - {id: m2, prediction_horizon: 10, control_horizon: 2}\n");
  text.replace(text.find("{require: false}"), 16, "{require: frozen, sdp_max_states: 0}");
  LoopRuntime loop(config::parse_loops(config::ConfigNode::load_string(text, "test.yaml")["loops"]).at(0));
  const auto& pc = loop.certificates()[0];
  ASSERT_EQ(pc.level(), CertificateLevel::frozen) << pc.stability.detail;
  const double rate = pc.stability.alpha_rate_limit;
  ASSERT_GT(rate, 0.0);
  ASSERT_LT(rate, 0.5);
  const double target = 0.5;  // reached after ceil(0.5 / rate) >= 2 steps
  EXPECT_EQ(loop.on_tuning(tuning(1, target), 0), Outcome::applied);
  EXPECT_EQ(loop.alpha(), 0.0);  // not yet: it ramps with the steps
  EXPECT_EQ(loop.alpha_target(), target);
  ClosedLoop cl;
  double last = 0.0;
  for (int k = 1; k <= 40; ++k) {
    ASSERT_EQ(loop.on_measurement(cl.next(), cl.t), Outcome::move);
    EXPECT_NEAR(loop.alpha(), std::min(target, k * rate), 1e-12);
    EXPECT_LE(loop.alpha() - last, rate * (1.0 + 1e-12));
    EXPECT_EQ(loop.move().alpha, loop.alpha());
    last = loop.alpha();
    cl.apply(loop.move());
  }
  EXPECT_EQ(loop.status(cl.t).alpha, target);
  // The same pair on a loop that does not require a certificate jumps at once.
  LoopRuntime free(certified_siso_config("{require: none}"));
  EXPECT_EQ(free.on_tuning(tuning(1, 0.5), 0), Outcome::applied);
  EXPECT_EQ(free.alpha(), 0.5);

  // A loop that requires switching refuses the same blend (its pair is frozen only).
  LoopRuntime strict(certified_siso_config("{require: switching, sdp_max_states: 0}"));
  EXPECT_EQ(strict.on_tuning(tuning(1, 0.5), 0), Outcome::rejected);
  EXPECT_EQ(strict.last_reject_reason(), RejectReason::not_permitted);
  EXPECT_NE(strict.last_error().find("certified 'frozen'"), std::string::npos) << strict.last_error();
  EXPECT_EQ(strict.on_tuning(tuning(2, 1.0), 0), Outcome::applied);  // the limits are always allowed
  EXPECT_EQ(strict.alpha(), 1.0);
}

TEST(LoopRuntime, ConfiguredBlendWeakerThanRequiredIsAConfigurationError) {
  try {
    auto cfg = certified_siso_config("{require: switching, sdp_max_states: 0}", "    alpha: 0.5\n");
    cfg.source = {"loops.yaml", 7, "loops[0]"};
    LoopRuntime loop(cfg);
    FAIL() << "expected a ConfigError";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "loops.yaml");
    EXPECT_EQ(e.line(), 7);
    EXPECT_EQ(e.key_path(), "alpha");
    EXPECT_NE(std::string(e.what()).find("certified 'frozen'"), std::string::npos) << e.what();
  }
  // The same blend on a loop that requires frozen is valid (it ramps from there).
  LoopRuntime ok(certified_siso_config("{require: frozen, sdp_max_states: 0}", "    alpha: 0.5\n"));
  EXPECT_EQ(ok.alpha(), 0.5);
}

// The loop is designed once, where it runs (parse_loop checks keys, not designs): a design that
// fails is a configuration error at the loop's controllers, with the file and line a parser
// would name; built in code, the same design keeps its DesignError.
TEST(LoopRuntime, ADesignThatFailsIsAConfigurationErrorAtTheControllers) {
  // No output weight and no move weight: G'QG + Lambda is singular (the controller cannot be designed).
  std::string text = armpc::testing::siso_loops_yaml("siso");
  const std::string from = "move_weight: [1.0]}";
  text.replace(text.find(from), from.size(), "move_weight: [0.0], output_weight: [0.0]}");
  const config::LoopConfig parsed =
      config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(0);
  try {
    LoopRuntime loop(parsed);
    FAIL() << "expected a ConfigError";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), "loops.yaml");
    EXPECT_EQ(e.line(), parsed.controllers_source.line);
    EXPECT_EQ(e.key_path(), "loops[0].controllers");
    EXPECT_EQ(e.message().rfind("the controller design failed: ", 0), 0u) << e.what();
  }
  config::LoopConfig in_code = parsed;
  in_code.source = {};
  in_code.controllers_source = {};
  EXPECT_THROW(LoopRuntime{in_code}, DesignError);
}

// A solver stage has one spelling from the core to the wire: the core's name of each stage is
// the name of the SolverPath the runtime reports for it (and the monitor's metrics print).
TEST(LoopRuntime, EverySolverStageHasOneSpellingFromCoreToWire) {
  const std::pair<qp::Stage, SolverPath> mirrors[] = {{qp::Stage::shortcut, SolverPath::shortcut},
                                                      {qp::Stage::active_set, SolverPath::active_set},
                                                      {qp::Stage::ipopt, SolverPath::ipopt},
                                                      {qp::Stage::nlopt, SolverPath::nlopt},
                                                      {qp::Stage::clip, SolverPath::clip}};
  ASSERT_EQ(std::size(mirrors), qp::kStageNames.size());
  for (const auto& [stage, path] : mirrors) {
    ControllerSolveReport report;
    report.constrained = true;
    report.stage = stage;
    EXPECT_STREQ(solver_path_name(report), to_string(path));
    EXPECT_STREQ(qp::to_string(stage), to_string(path));
  }
  EXPECT_STREQ(solver_path_name(ControllerSolveReport{}), to_string(SolverPath::unconstrained));
  EXPECT_STREQ(qp::to_string(qp::Stage::active_set), "active-set");
}

// A solve's status has one spelling too: the wire's SolverStatus prints as the core's SolveStatus
// it reports, hyphenated like the stages.
TEST(LoopRuntime, EverySolverStatusHasOneSpellingFromCoreToWire) {
  const std::pair<qp::SolveStatus, SolverStatus> mirrors[] = {
      {qp::SolveStatus::solved, SolverStatus::solved},
      {qp::SolveStatus::solved_inaccurate, SolverStatus::solved_inaccurate},
      {qp::SolveStatus::infeasible, SolverStatus::infeasible},
      {qp::SolveStatus::iteration_limit, SolverStatus::iteration_limit},
      {qp::SolveStatus::time_limit, SolverStatus::time_limit},
      {qp::SolveStatus::numerical_error, SolverStatus::numerical_error},
      {qp::SolveStatus::invalid_input, SolverStatus::invalid_input},
      {qp::SolveStatus::fallback, SolverStatus::fallback}};
  ASSERT_EQ(std::size(mirrors), kSolverStatusNames.size());
  for (const auto& [core, wire] : mirrors) EXPECT_STREQ(qp::to_string(core), to_string(wire));
  EXPECT_STREQ(to_string(SolverStatus::solved_inaccurate), "solved-inaccurate");
  EXPECT_STREQ(qp::to_string(qp::SolveStatus::not_run), "not-run");
}

TEST(LoopRuntime, OneControllerHasNothingToCertify) {
  std::string text = armpc::testing::siso_loops_yaml("siso");
  const std::string two = "      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n";
  text.erase(text.find(two), two.size());
  LoopRuntime loop(config::parse_loops(config::ConfigNode::load_string(text, "test.yaml")["loops"]).at(0));
  ASSERT_EQ(loop.certificates().size(), 1u);  // the pair (0, 0): its own closed loop
  EXPECT_EQ(loop.certificates()[0].low, loop.certificates()[0].high);
  EXPECT_FALSE(loop.surface_certificate().has_value());
  EXPECT_EQ(loop.alpha_rate_limit(), 1.0);
}

TEST(LoopRuntime, SupervisorHoldAnswersWithTheHeldInputAndResumesBumpless) {
  LoopRuntime loop(siso_config());
  loop.on_setpoint(setpoint(1, 1.0), 0);
  ClosedLoop cl;
  for (int k = 0; k < 10; ++k) {
    ASSERT_EQ(loop.on_measurement(cl.next(), cl.t), Outcome::move);
    cl.apply(loop.move());
  }
  auto hold = tuning(1, 0.0);
  hold.hold = true;
  ASSERT_EQ(loop.on_tuning(hold, 0), Outcome::applied);
  EXPECT_EQ(loop.state(), LoopState::holding);
  const auto m = cl.next();
  ASSERT_EQ(loop.on_measurement(m, cl.t), Outcome::move);
  EXPECT_EQ(loop.move().du[0], 0.0);
  EXPECT_EQ(loop.move().u[0], m.u_applied[0]);
  EXPECT_EQ(loop.move().state, LoopState::holding);
  EXPECT_EQ(loop.move().controllers[0].path, SolverPath::none);
  cl.apply(loop.move());
  ASSERT_EQ(loop.on_tuning(tuning(2, 0.0), 0), Outcome::applied);
  const auto back = cl.next();
  LoopRuntime fresh(siso_config());
  fresh.on_setpoint(setpoint(1, 1.0), 0);
  ASSERT_EQ(loop.on_measurement(back, cl.t), Outcome::move);
  ASSERT_EQ(fresh.on_measurement(back, cl.t), Outcome::move);
  EXPECT_EQ(loop.state(), LoopState::running);
  EXPECT_EQ(loop.move().du, fresh.move().du);
}

// With finite limits every controller's move comes from the constrained chain (core/qp); the
// Move says which stage answered, and the applied move never leaves the limits.
TEST(LoopRuntime, ConstrainedMovesStayInsideTheLimitsAndReportTheirSolverPath) {
  auto cfg = siso_config();
  cfg.design.limits.du_min = Vector::Constant(1, -0.05);
  cfg.design.limits.du_max = Vector::Constant(1, 0.05);
  cfg.design.limits.u_min = Vector::Constant(1, -0.5);
  cfg.design.limits.u_max = Vector::Constant(1, 0.7);
  LoopRuntime loop(cfg);
  loop.on_setpoint(setpoint(1, 5.0), 0);
  ClosedLoop cl;
  bool on_bound = false;
  for (int k = 0; k < 40; ++k) {
    const auto m = cl.next();
    ASSERT_EQ(loop.on_measurement(m, cl.t), Outcome::move);
    const auto& mv = loop.move();
    EXPECT_GE(mv.du[0], -0.05);
    EXPECT_LE(mv.du[0], 0.05);
    EXPECT_GE(mv.u[0], -0.5);
    EXPECT_LE(mv.u[0], 0.7);
    EXPECT_DOUBLE_EQ(mv.u[0], m.u_applied[0] + mv.du[0]);
    ASSERT_EQ(mv.controllers.size(), 2u);
    for (const auto& c : mv.controllers) {
      EXPECT_NE(c.path, SolverPath::unconstrained);
      EXPECT_NE(c.path, SolverPath::none);
      EXPECT_TRUE(c.status == SolverStatus::solved || c.status == SolverStatus::solved_inaccurate)
          << to_string(c.status);
    }
    on_bound = on_bound || std::abs(mv.du[0] - 0.05) < 1e-9 || std::abs(mv.u[0] - 0.7) < 1e-9;
    cl.apply(mv);
  }
  EXPECT_TRUE(on_bound);  // the limits were active, not just present
  // Applied input outside the box (limits changed, plant in manual): move toward it at the rate limit.
  const auto outside = measurement(cl.seq + 1, 0.0, 2.0, cl.t + s);
  ASSERT_EQ(loop.on_measurement(outside, cl.t + s), Outcome::move);
  EXPECT_NEAR(loop.move().du[0], -0.05, 1e-9);
  EXPECT_LE(loop.move().u[0], 2.0);
}

// Status carries the recent one-step prediction residual and saturation share that a
// supervisor watches: zero on the model's own plant, about the ramp's slope while an output
// ramp disturbance runs (the type-I predictor holds the model residual x = A(z^-1) d constant,
// so the one-step error is A(1) times the slope, 0.83 here), back to zero after it.
TEST(LoopRuntime, StatusReportsTheRecentPredictionResidualAndSaturation) {
  LoopRuntime loop(siso_config());
  loop.on_setpoint(setpoint(1, 1.0), 0);
  const double slope = 0.02;
  sim::OutputDisturbance up, level;
  up.shape = level.shape = sim::DisturbanceShape::ramp;
  up.start = 40;
  up.amplitude = slope;
  level.start = 80;
  level.amplitude = -slope;  // the two ramps add up to a constant from k = 80 on
  sim::TransferFunctionPlant plant(thesis_plant(), {up, level});
  plant.reset(Vector::Zero(1));
  std::int64_t t = 100 * s;
  auto step = [&](std::uint64_t k) {
    t += s;
    const double y = plant.measure()(0);
    ASSERT_EQ(loop.on_measurement(measurement(k, y, plant.applied_input()(0), t), t), Outcome::move);
    plant.apply(Vector::Constant(1, loop.move().u[0]));
  };
  std::uint64_t k = 1;
  for (; k <= 40; ++k) step(k);  // samples 0..39: the model's own plant
  EXPECT_LT(loop.status(t).metrics.prediction_residual, 1e-9);
  EXPECT_EQ(loop.status(t).metrics.saturation, 0.0);  // no limits
  for (; k <= 80; ++k) step(k);                       // the ramp
  const double ramping = loop.status(t).metrics.prediction_residual;
  EXPECT_GT(ramping, 0.5 * slope);
  EXPECT_LT(ramping, 2.0 * slope);
  for (; k <= 180; ++k)
    step(k);  // a constant disturbance again: predicted exactly once its
              // step has passed the model's lags (mu + n), then forgotten
  EXPECT_LT(loop.status(t).metrics.prediction_residual, 0.05 * slope);

  // Tight rate limit, large setpoint step: the moves sit on du_max, the share approaches 1.
  auto cfg = siso_config();
  cfg.design.limits.du_min = Vector::Constant(1, -0.01);
  cfg.design.limits.du_max = Vector::Constant(1, 0.01);
  LoopRuntime limited(cfg);
  limited.on_setpoint(setpoint(1, 5.0), 0);
  ClosedLoop cl;
  for (int i = 0; i < 30; ++i) {
    ASSERT_EQ(limited.on_measurement(cl.next(), cl.t), Outcome::move);
    ASSERT_NEAR(limited.move().du[0], 0.01, 1e-9);
    cl.apply(limited.move());
  }
  EXPECT_NEAR(limited.status(cl.t).metrics.saturation, 1.0 - std::pow(0.9, 30), 1e-9);
}

TEST(LoopRegistry, FindsLoopsByIdAndPartitionsThemAcrossWorkers) {
  const auto root =
      config::ConfigNode::load_string(armpc::testing::siso_loops_yaml("a") + "  - loop_id: b\n    sample_time: 0.5\n" +
                                          armpc::testing::siso_model_yaml + armpc::testing::siso_controllers_yaml +
                                          "  - loop_id: c\n    sample_time: 2.0\n" + armpc::testing::siso_model_yaml +
                                          armpc::testing::siso_controllers_yaml,
                                      "test.yaml");
  runtime::LoopRegistry reg(config::parse_loops(root["loops"]));
  ASSERT_EQ(reg.size(), 3u);
  ASSERT_NE(reg.find("b"), nullptr);
  EXPECT_EQ(reg.find("b")->loop_id(), "b");
  EXPECT_EQ(reg.find("zz"), nullptr);
  const auto parts = reg.partition(2);
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0].size() + parts[1].size(), 3u);
  EXPECT_EQ(reg.partition(8).size(), 3u);                        // never a worker without a loop
  EXPECT_EQ(reg.find("b")->max_sample_age_ns(), 1'000'000'000);  // default 2 Ts
  // Built in code (no parser in front): any order is found, a duplicate id is refused by name
  // before anything is designed.
  auto configs = config::parse_loops(root["loops"]);
  std::swap(configs[0], configs[2]);
  const runtime::LoopRegistry reordered(configs);
  for (const char* id : {"a", "b", "c"}) EXPECT_TRUE(reordered.known(id)) << id;
  configs.push_back(configs[1]);
  try {
    runtime::LoopRegistry twice(configs);
    FAIL() << "a duplicate loop id was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("loop_id \"b\" is defined twice"), std::string::npos) << e.what();
  }
}

// Every sample is looked up by its loop id (each worker's reader filter, then the worker): among
// 300 ids every one is found at its configuration index, and no near miss of one (a prefix, a
// longer id, another case, the empty id) is taken for it.
TEST(LoopRegistry, FindsEveryIdAmongManyAndNoNearMiss) {
  std::vector<config::LoopConfig> configs(300, siso_config());
  for (std::size_t i = 0; i < configs.size(); ++i) configs[i].loop_id = "line-" + std::to_string(i + 1);
  const runtime::LoopRegistry reg(configs, 2);
  for (std::size_t i = 0; i < configs.size(); ++i) ASSERT_EQ(reg.index_of(configs[i].loop_id), i) << configs[i].loop_id;
  for (const char* miss : {"line-", "line-3000", "line-01", "Line-1", "line-1 ", "", "line-300x", "line-0"})
    EXPECT_EQ(reg.index_of(miss), reg.size()) << "'" << miss << "'";
  EXPECT_EQ(reg.index_of(std::string(63, 'x')), reg.size());
}

// seq is per writer: a restarted plant (new writer, seq from 1) is accepted once the old writer
// has gone quiet, and re-anchored; a second writer on a running loop is refused.
TEST(LoopRuntime, NewWriterStartsANewSequenceOnlyWhenTheOldOneIsSilent) {
  LoopRuntime loop(siso_config());
  ClosedLoop cl;
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(loop.on_measurement(cl.next(), cl.t, 1), Outcome::move);
    cl.apply(loop.move());
  }
  EXPECT_EQ(loop.on_measurement(measurement(1, 0.0, 0.0, cl.t), cl.t, 2), Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::not_permitted);
  const std::int64_t later = cl.t + 31 * s;  // hold_after_missing 30 intervals of 1 s
  const auto restart = measurement(1, cl.plant.measure()(0), cl.plant.applied_input()(0), later);
  ASSERT_EQ(loop.on_measurement(restart, later, 2), Outcome::move);
  LoopRuntime fresh(siso_config());
  ASSERT_EQ(fresh.on_measurement(restart, later, 7), Outcome::move);
  EXPECT_EQ(loop.move().du, fresh.move().du);  // re-anchored: bumpless
  EXPECT_EQ(loop.on_measurement(measurement(6, 0.0, 0.0, later), later, 1),
            Outcome::rejected);  // the old writer is now foreign
}

// seq_window.measurement: a seq more than the elapsed intervals + window ahead is refused
// (seq-jump) and changes nothing; seq_window.resync consecutive ones re-synchronise the loop.
TEST(LoopRuntime, MeasurementSeqJumpsBeyondTheWindowAreRefusedUnlessTheyContinueEachOther) {
  LoopRuntime rt(siso_config("    seq_window: {measurement: 10, resync: 3}\n"));
  std::int64_t t = 100 * s;
  for (std::uint64_t seq = 1; seq <= 5; ++seq, t += s)
    ASSERT_EQ(rt.on_measurement(measurement(seq, 0, 0, t), t), Outcome::move);
  t -= s;  // the last accepted one was at t
  // One interval later, the ceiling is 5 + 1 + 1 + 10 = 17.
  const std::int64_t later = t + s;
  EXPECT_EQ(rt.on_measurement(measurement(18, 0, 0, later), later), Outcome::rejected);
  EXPECT_EQ(rt.last_reject_reason(), RejectReason::seq_jump);
  EXPECT_EQ(rt.on_measurement(measurement(std::numeric_limits<std::uint64_t>::max(), 0, 0, later), later),
            Outcome::rejected);
  EXPECT_EQ(rt.counters().rejected.seq_jump, 2u);
  EXPECT_EQ(rt.counters().samples_lost, 0u);
  ASSERT_EQ(rt.on_measurement(measurement(17, 0, 0, later), later), Outcome::move);  // on the ceiling: a gap
  EXPECT_EQ(rt.counters().samples_lost, 11u);
  // After ten silent intervals the window is ten seqs wider.
  const std::int64_t silent = later + 10 * s;
  ASSERT_EQ(rt.on_measurement(measurement(17 + 1 + 10 + 10, 0, 0, silent), silent), Outcome::move);
  // A counter that really jumped: refused twice, accepted at the third consecutive seq.
  const std::uint64_t jumped = 1'000'000;
  std::int64_t u = silent;
  for (std::uint64_t i = 0; i < 2; ++i) {
    u += s;
    EXPECT_EQ(rt.on_measurement(measurement(jumped + i, 0, 0, u), u), Outcome::rejected) << i;
  }
  const std::uint64_t lost = rt.counters().samples_lost;
  u += s;
  ASSERT_EQ(rt.on_measurement(measurement(jumped + 2, 0, 0, u), u), Outcome::move);
  EXPECT_EQ(rt.counters().samples_lost, lost) << "a re-synchronisation is no gap";
  EXPECT_EQ(rt.counters().rejected.seq_jump, 4u);
  u += s;
  EXPECT_EQ(rt.on_measurement(measurement(jumped + 3, 0, 0, u), u), Outcome::move);
  // Two stray jumps that do not continue each other never re-synchronise.
  u += s;
  EXPECT_EQ(rt.on_measurement(measurement(5'000'000, 0, 0, u), u), Outcome::rejected);
  EXPECT_EQ(rt.on_measurement(measurement(7'000'000, 0, 0, u), u), Outcome::rejected);
  EXPECT_EQ(rt.on_measurement(measurement(9'000'000, 0, 0, u), u), Outcome::rejected);
  EXPECT_EQ(rt.on_measurement(measurement(jumped + 4, 0, 0, u), u), Outcome::move);
}

TEST(LoopRuntime, AWritersFirstAcceptedSeqCountsTheSeqsBeforeItAsLostWithinTheWindow) {
  LoopRuntime rt(siso_config("    seq_window: {measurement: 10}\n"));
  const std::int64_t t = 100 * s;
  ASSERT_EQ(rt.on_measurement(measurement(1, 0, 0, 0), t), Outcome::rejected);  // stale: seq 1 used up
  ASSERT_EQ(rt.on_measurement(measurement(4, 0, 0, t), t), Outcome::move);
  EXPECT_EQ(rt.counters().samples_lost, 3u);
  // A service started on a plant that ran long before: its earlier samples are not this loop's loss.
  LoopRuntime late(siso_config("    seq_window: {measurement: 10}\n"));
  ASSERT_EQ(late.on_measurement(measurement(5000, 0, 0, t), t), Outcome::move);
  EXPECT_EQ(late.counters().samples_lost, 0u);
}

// Tuning and Setpoint: a seq beyond the window ahead of the clock in us is refused; a plain
// counter and the clients' clock numbering are not; the window does not move with applied seqs.
TEST(LoopRuntime, TuningAndSetpointSeqsBeyondTheClockWindowAreRefused) {
  LoopRuntime rt(siso_config("    seq_window: {tuning: 60, setpoint: 60}\n"));
  const std::int64_t now = 1'800'000'000LL * s;  // 2027
  const std::uint64_t now_us = static_cast<std::uint64_t>(now / 1000);
  EXPECT_EQ(rt.on_tuning(tuning(std::numeric_limits<std::uint64_t>::max(), 1.0), now), Outcome::rejected);
  EXPECT_EQ(rt.last_reject_reason(), RejectReason::seq_jump);
  EXPECT_EQ(rt.alpha(), 0.0);
  EXPECT_EQ(rt.on_tuning(tuning(now_us + 60'000'001, 1.0), now), Outcome::rejected);
  EXPECT_EQ(rt.on_tuning(tuning(1'000'000, 0.25), now), Outcome::applied);           // a counter
  EXPECT_EQ(rt.on_tuning(tuning(now_us + 60'000'000, 0.5), now), Outcome::applied);  // on the edge
  EXPECT_EQ(rt.on_tuning(tuning(now_us + 60'000'000 + 60'000'000, 1.0), now), Outcome::rejected) << "no ratchet";
  EXPECT_EQ(rt.alpha(), 0.5);
  EXPECT_EQ(rt.on_setpoint(setpoint(std::numeric_limits<std::uint64_t>::max(), 1.0), now), Outcome::rejected);
  EXPECT_EQ(rt.on_setpoint(setpoint(next_command_seq(0, now), 1.0), now), Outcome::applied);
  EXPECT_EQ(rt.setpoint()(0), 1.0);
  EXPECT_EQ(rt.counters().rejected.seq_jump, 4u);
}

// A loop bound to its plant (`plant`) refuses every writer that does not give that name, also
// while it waits; the refused writer's handle is kept for Status.
TEST(LoopRuntime, ALoopBoundToItsPlantRefusesOtherWriters) {
  LoopRuntime rt(siso_config("    plant: line-plant\n"));
  const std::int64_t t = 100 * s;
  EXPECT_EQ(rt.on_measurement(measurement(1, 0, 0, t), t, 7, ""), Outcome::rejected);
  EXPECT_EQ(rt.last_reject_reason(), RejectReason::not_permitted);
  EXPECT_EQ(rt.refused_writer_handle(), 7u);
  EXPECT_EQ(rt.on_measurement(measurement(1, 0, 0, t), t, 8, "other-plant"), Outcome::rejected);
  EXPECT_EQ(rt.state(), LoopState::waiting);
  EXPECT_EQ(rt.on_measurement(measurement(1, 0, 0, t), t, 9, "line-plant"), Outcome::move);
  rt.note_refused_writer(std::string(100, 'x'));
  EXPECT_EQ(rt.status(t).refused_writer.size(), name_max_length);
}

// solver.mode audit: after each published move Ipopt re-solves the share of intervals due;
// agreement with the certified chain, and every disagreement counted when the chain's
// optimisers are forced to fail (the clip stage answers, which is not the optimum once a
// limit binds).
TEST(LoopRuntime, AuditModeCountsIpoptResolvesAndDisagreements) {
  for (const bool broken : {false, true}) {
    SCOPED_TRACE(broken ? "optimisers forced to fail" : "chain as is");
    auto cfg = siso_config();
    cfg.design.limits.du_min = Vector::Constant(1, -0.05);
    cfg.design.limits.du_max = Vector::Constant(1, 0.05);
    cfg.design.limits.u_min = Vector::Constant(1, -0.5);
    cfg.design.limits.u_max = Vector::Constant(1, 0.7);
    cfg.solver_mode = qp::SolverMode::audit;
    cfg.audit.share = 0.5;
    if (broken)
      cfg.design.solver.force_fail = qp::stage_bit(qp::Stage::shortcut) | qp::stage_bit(qp::Stage::active_set) |
                                     qp::stage_bit(qp::Stage::ipopt) | qp::stage_bit(qp::Stage::nlopt);
    LoopRuntime loop(cfg);
    loop.on_setpoint(setpoint(1, 5.0), 0);
    ClosedLoop cl;
    const int samples = 20;
    for (int k = 0; k < samples; ++k) {
      ASSERT_EQ(loop.on_measurement(cl.next(), cl.t), Outcome::move);
      loop.audit_last_move();
      loop.audit_last_move();  // a second call for the same move does nothing
      cl.apply(loop.move());
    }
    // Two controllers, every second interval: 2 x 10 audits.
    EXPECT_EQ(loop.counters().solver_audits, 20u);
    if (broken) EXPECT_GE(loop.counters().solver_audit_disagreements, 10u);  // the setpoint step binds the limits
    else EXPECT_EQ(loop.counters().solver_audit_disagreements, 0u);
  }
  // The other modes audit nothing.
  LoopRuntime plain(siso_config());
  ClosedLoop cl;
  ASSERT_EQ(plain.on_measurement(cl.next(), cl.t), Outcome::move);
  plain.audit_last_move();
  EXPECT_EQ(plain.counters().solver_audits, 0u);
}
