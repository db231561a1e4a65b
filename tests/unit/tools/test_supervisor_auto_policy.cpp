// The fail-safe policy of armpc-supervisor auto, Status by Status without a network: options
// validation, alarm on residual or saturation, hysteresis and calm time, and the rate limit.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "../../../clients/supervisor/auto_policy.hpp"

using namespace armpc;
using supervisor::AutoOptions;
using supervisor::AutoPolicy;

namespace {

constexpr std::int64_t ms = 1'000'000;

AutoOptions options() {
  AutoOptions o;
  o.loops = {"siso"};
  o.residual_enter = 0.05;
  o.residual_leave = 0.02;
  o.saturation_enter = 0.5;
  o.saturation_leave = 0.2;
  o.calm_time = 2.0;
  o.max_rate = 0.5;
  o.min_step = 0.02;
  return o;
}

StatusSample status(std::uint64_t seq, double residual, double saturation = 0.0, double alpha = 1.0,
                    LoopState state = LoopState::running) {
  StatusSample s;
  s.loop_id = "siso";
  s.seq = seq;
  s.state = state;
  s.alpha = alpha;
  s.metrics.steps = seq;
  s.metrics.prediction_residual = residual;
  s.metrics.saturation = saturation;
  return s;
}

struct Command {
  std::int64_t t;
  double alpha;
};

// Runs the policy every 100 ms over a residual profile (one value per step).
std::vector<Command> run(AutoPolicy& p, const std::vector<double>& residual,
                         const std::vector<double>& saturation = {}) {
  std::vector<Command> out;
  for (std::size_t i = 0; i < residual.size(); ++i) {
    const std::int64_t t = static_cast<std::int64_t>(i) * 100 * ms;
    p.on_status(status(i + 1, residual[i], saturation.empty() ? 0.0 : saturation[i]), t);
    if (const auto a = p.command(t)) out.push_back({t, *a});
  }
  return out;
}

std::vector<double> profile(std::initializer_list<std::pair<int, double>> parts) {
  std::vector<double> v;
  for (const auto& [steps, value] : parts) v.insert(v.end(), static_cast<std::size_t>(steps), value);
  return v;
}

}  // namespace

TEST(SupervisorAutoOptions, ValidateNamesWhatIsWrong) {
  EXPECT_FALSE(options().validate());
  auto o = options();
  o.loops.clear();
  EXPECT_NE(o.validate().value_or("").find("loop"), std::string::npos);
  o = options();
  o.residual_enter = o.residual_leave;
  EXPECT_NE(o.validate().value_or("").find("residual_enter"), std::string::npos);
  o = options();
  o.saturation_leave = 0.6;
  EXPECT_NE(o.validate().value_or("").find("saturation"), std::string::npos);
  o = options();
  o.safe_alpha = o.nominal_alpha;
  EXPECT_NE(o.validate().value_or("").find("equal"), std::string::npos);
  o = options();
  o.alpha1 = 0.5;
  EXPECT_NE(o.validate().value_or("").find("failsafe"), std::string::npos);
  o.failsafe = true;
  o.nominal_alpha = 0.0;
  o.safe_alpha = 1.0;
  EXPECT_FALSE(o.validate());
  o = options();
  o.max_rate = 0.0;
  EXPECT_NE(o.validate().value_or("").find("max_rate"), std::string::npos);
  o = options();
  o.low = o.high = 1;
  EXPECT_NE(o.validate().value_or("").find("distinct"), std::string::npos);
  // Durations end up as int64 nanoseconds; loop ids are identifiers.
  o = options();
  o.duration = 1e10;
  EXPECT_NE(o.validate().value_or("").find("duration must be in [0, 1e6] s"), std::string::npos);
  o = options();
  o.calm_time = 1e300;
  EXPECT_NE(o.validate().value_or("").find("calm_time"), std::string::npos);
  o = options();
  o.loops = {"line1", "x';touch y'"};
  EXPECT_NE(o.validate().value_or("").find("loop id \"x';touch y'\" may contain only"), std::string::npos);
}

// Calm, a residual above enter, then one inside the band [leave, enter] (stays in alarm: the
// hysteresis), then calm: back to nominal only after calm_time. Every command obeys the rate.
TEST(SupervisorAutoPolicy, AlarmHoldsInsideTheBandAndReturnsAfterTheCalmTime) {
  const auto o = options();
  AutoPolicy p(o);
  const auto residual = profile({{20, 0.03}, {30, 0.1}, {50, 0.03}, {100, 0.01}});
  const auto cmds = run(p, residual);
  ASSERT_FALSE(cmds.empty());
  EXPECT_EQ(p.transitions(), 2u);
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::nominal);
  EXPECT_EQ(cmds.back().alpha, 1.0);
  double prev_alpha = 1.0;
  std::int64_t prev_t = 0;
  int reversals = 0;
  double prev_dir = 0.0;
  for (const auto& c : cmds) {
    const double da = c.alpha - prev_alpha;
    EXPECT_LE(std::abs(da), o.max_rate * static_cast<double>(c.t - prev_t) * 1e-9 + 1e-12) << "t " << c.t;
    if (c.alpha != 0.0 && c.alpha != 1.0) {
      EXPECT_GE(std::abs(da), o.min_step - 1e-12);  // the last step may be short
    }
    if (prev_dir != 0.0 && da * prev_dir < 0.0) ++reversals;
    prev_dir = da;
    prev_alpha = c.alpha;
    prev_t = c.t;
    // Nothing before the residual exceeded enter (t = 2 s): 0.03 is inside the band.
    EXPECT_GE(c.t, 2000 * ms);
  }
  EXPECT_EQ(reversals, 1);  // down once, up once: no chattering
  // Reached the safe end while in alarm (1 -> 0 at 0.5/s takes 2 s; the alarm lasts 8 s).
  bool at_safe = false;
  for (const auto& c : cmds) at_safe = at_safe || c.alpha == 0.0;
  EXPECT_TRUE(at_safe);
  // The return starts calm_time after the residual fell below leave (t = 10 s), not before.
  for (const auto& c : cmds) {
    if (c.alpha > 0.0 && c.t > 4000 * ms) {
      EXPECT_GE(c.t, 12000 * ms) << c.alpha;
    }
  }
}

// A residual that jumps across the whole band every sample never gives calm_time of calm: the
// policy enters the alarm once and stays there.
TEST(SupervisorAutoPolicy, AResidualFlickeringAcrossTheBandDoesNotChatter) {
  AutoPolicy p(options());
  std::vector<double> residual;
  for (int i = 0; i < 200; ++i) residual.push_back(i % 2 ? 0.06 : 0.01);
  const auto cmds = run(p, residual);
  EXPECT_EQ(p.transitions(), 1u);
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::alarm);
  for (std::size_t i = 1; i < cmds.size(); ++i) EXPECT_LT(cmds[i].alpha, cmds[i - 1].alpha);
  EXPECT_EQ(cmds.back().alpha, 0.0);
}

TEST(SupervisorAutoPolicy, SaturationAloneRaisesTheAlarmAndHoldingDoesNotCountAsCalm) {
  AutoPolicy p(options());
  const auto cmds = run(p, profile({{50, 0.0}}), profile({{10, 0.1}, {40, 0.8}}));
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::alarm);
  EXPECT_EQ(cmds.back().alpha, 0.0);
  // Calm figures while the loop holds: no return to nominal, however long.
  std::int64_t t = 5000 * ms;
  for (std::uint64_t seq = 100; seq < 200; ++seq, t += 100 * ms) {
    p.on_status(status(seq, 0.0, 0.0, 0.0, LoopState::holding), t);
    EXPECT_FALSE(p.command(t));
  }
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::alarm);
  p.on_status(status(200, 0.0, 0.0, 0.0), t);
  p.on_status(status(201, 0.0, 0.0, 0.0), t + 2100 * ms);  // running and calm for calm_time
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::nominal);
}

// The fail-safe weight of a three-controller loop: calm is 0, alarm is 1; the start is the
// loop's current weight and the first command respects the rate from that moment.
TEST(SupervisorAutoPolicy, FailsafeWeightGoesUpUnderAlarm) {
  auto o = options();
  o.failsafe = true;
  o.nominal_alpha = 0.0;
  o.safe_alpha = 1.0;
  AutoPolicy p(o);
  p.on_status(status(1, 0.0, 0.0, 0.0), 0);
  EXPECT_FALSE(p.command(0));
  p.on_status(status(2, 0.2), 100 * ms);
  EXPECT_EQ(p.mode(), AutoPolicy::Mode::alarm);
  const auto a = p.command(100 * ms);  // 0.5/s over the 100 ms since the last evaluation
  ASSERT_TRUE(a);
  EXPECT_NEAR(*a, 0.05, 1e-12);
  EXPECT_FALSE(p.command(110 * ms));  // 0.005 is below min_step: no Tuning yet
  const auto b = p.command(150 * ms);
  ASSERT_TRUE(b);
  EXPECT_NEAR(*b, 0.075, 1e-12);
}

// ---- The assessment tuner (auto --assessment) on a recorded sequence of Performance samples ----
namespace {

using supervisor::AssessmentTuner;

// A loop whose measured LQG distance at a constant alpha is `curve(alpha)`; a window that mixes
// alphas reads 99 (a decision taken on it would show in the log as 99). Every interval: a
// Status with the alpha in force (the tuner's nominal, 5 intervals after it decided it); every
// 20 intervals: a Performance of the last 80.
struct RecordedLoop {
  std::function<double(double)> curve;
  bool mismatch = false;
  CertificateLevel level = CertificateLevel::switching;
  std::vector<double> alpha_at;  // per interval k
  std::vector<AssessmentTuner::Decision> decisions;

  void run(AssessmentTuner& t, long intervals, double start_alpha) {
    double commanded = start_alpha;
    long commanded_at = 0;
    std::uint64_t perf_seq = 0;
    for (long k = 0; k < intervals; ++k) {
      const double in_force = k >= commanded_at + 5 ? commanded : (alpha_at.empty() ? start_alpha : alpha_at.back());
      alpha_at.push_back(in_force);
      StatusSample s;
      s.loop_id = "siso";
      s.seq = static_cast<std::uint64_t>(k + 1);
      s.state = LoopState::running;
      s.alpha = in_force;
      s.certificate_level = level;
      t.on_status(s);
      if (k >= 79 && k % 20 == 19) {
        PerformanceSample p;
        p.loop_id = "siso";
        p.seq = ++perf_seq;
        p.k = static_cast<std::uint64_t>(k);
        p.window = 80;
        bool constant = true;
        for (long i = k - 79; i <= k; ++i) constant &= alpha_at[static_cast<std::size_t>(i)] == in_force;
        p.lqg_log_distance = constant ? curve(in_force) : 99.0;
        p.model_mismatch = mismatch;
        if (const auto d = t.on_performance(p)) {
          decisions.push_back(*d);
          commanded = d->nominal;
          commanded_at = k;
        }
      }
    }
  }
};

AutoOptions assessment_options() {
  AutoOptions o = options();
  o.assessment = true;
  o.nominal_alpha = 1.0;
  o.safe_alpha = 0.0;
  o.assessment_step = 0.25;
  o.assessment_tolerance = 0.001;
  o.min_step = 0.02;
  return o;
}

}  // namespace

TEST(AssessmentTuner, ConvergesToTheAlphaNearestTheCurveOnSettledWindowsOnly) {
  const AutoOptions o = assessment_options();
  ASSERT_FALSE(o.validate());
  AssessmentTuner t(o);
  RecordedLoop loop;
  loop.curve = [](double a) { return 0.2 + 2.0 * (a - 0.4) * (a - 0.4); };
  loop.run(t, 20000, 1.0);
  ASSERT_TRUE(t.converged()) << loop.decisions.size() << " decisions";
  ASSERT_TRUE(t.best_alpha());
  // The search's resolution is its last step (below min_step after halvings from 0.25).
  EXPECT_NEAR(*t.best_alpha(), 0.4, 0.05);
  EXPECT_EQ(t.nominal(), *t.best_alpha()) << "converged: the nominal stays at the best alpha";
  for (const auto& d : loop.decisions) {
    EXPECT_EQ(d.why.find("99"), std::string::npos) << "a decision on a window that mixed alphas: " << d.why;
    EXPECT_GE(d.nominal, 0.0);
    EXPECT_LE(d.nominal, 1.0);
  }
  // Each trial waited for an assessment whose window lies wholly at the trial's alpha: at most
  // one decision per (window + first assessment at the alpha) = 80 + 25 intervals.
  EXPECT_LE(loop.decisions.size(), 20000u / 100u);
  EXPECT_NE(loop.decisions.front().why.find("at alpha 1"), std::string::npos) << loop.decisions.front().why;
}

TEST(AssessmentTuner, AMonotoneCurveEndsAtTheRangesEndNeverPastIt) {
  AutoOptions o = assessment_options();
  o.nominal_alpha = 0.8;  // the search range is [safe, nominal] = [0.2, 0.8]
  o.safe_alpha = 0.2;
  AssessmentTuner t(o);
  RecordedLoop loop;
  loop.curve = [](double a) { return 1.0 - a; };  // more aggressive is always nearer the curve
  loop.run(t, 20000, 0.8);
  ASSERT_TRUE(t.converged());
  EXPECT_EQ(*t.best_alpha(), 0.8);
  for (const auto& d : loop.decisions) {
    EXPECT_GE(d.nominal, 0.2) << d.why;
    EXPECT_LE(d.nominal, 0.8) << d.why;
  }
}

TEST(AssessmentTuner, ModelMismatchOrAnUncertifiedPairFreezesIt) {
  for (const bool mismatch : {true, false}) {
    AssessmentTuner t(assessment_options());
    RecordedLoop loop;
    loop.curve = [](double a) { return a; };
    loop.mismatch = mismatch;
    loop.level = mismatch ? CertificateLevel::switching : CertificateLevel::none;
    loop.run(t, 2000, 1.0);
    EXPECT_TRUE(loop.decisions.empty()) << (mismatch ? "model mismatch" : "certificate none");
    EXPECT_NE(t.paused().find(mismatch ? "model mismatch" : "not certified"), std::string::npos) << t.paused();
    EXPECT_EQ(t.nominal(), 1.0);
  }
}

TEST(AssessmentTuner, TheFailSafePolicyStillWinsOverTheTunersNominal) {
  AutoOptions o = assessment_options();
  AutoPolicy p(o);
  p.on_status(status(1, 0.0, 0.0, 1.0), 0);
  p.on_status(status(2, 0.5), 100 * ms);  // residual 0.5 > enter: alarm
  ASSERT_EQ(p.mode(), AutoPolicy::Mode::alarm);
  p.set_nominal(0.6);
  EXPECT_EQ(p.target(), o.safe_alpha) << "in alarm alpha goes to the safe end whatever the tuner says";
  // Calm again for calm_time: the tuner's nominal, not the configured one.
  for (std::uint64_t i = 3; i < 40; ++i) p.on_status(status(i, 0.0), static_cast<std::int64_t>(i) * 100 * ms);
  ASSERT_EQ(p.mode(), AutoPolicy::Mode::nominal);
  EXPECT_EQ(p.target(), 0.6);
}

TEST(AssessmentTuner, OptionsAreValidated) {
  AutoOptions o = assessment_options();
  o.failsafe = true;
  EXPECT_TRUE(o.validate());
  o = assessment_options();
  o.assessment_step = 0.01;  // below min_step
  EXPECT_TRUE(o.validate());
  o = assessment_options();
  o.assessment_tolerance = -1.0;
  EXPECT_TRUE(o.validate());
}
