// The fail-safe policy of armpc-supervisor auto, Status by Status without a network: options
// validation, alarm on residual or saturation, hysteresis and calm time, and the rate limit.
#include <gtest/gtest.h>

#include <cmath>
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
std::vector<Command> run(AutoPolicy& p, const std::vector<double>& residual, const std::vector<double>& saturation = {}) {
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
