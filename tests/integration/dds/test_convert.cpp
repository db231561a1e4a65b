// Round trips of every wire type through service/dds/convert (no network): a C++ sample is
// borrowed into its C form and copied back, and must come back unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "dds/convert.hpp"

namespace {

using namespace armpc;
using armpc::dds::from_wire;
using armpc::dds::WireView;

std::vector<double> ramp(std::size_t n, double scale) {
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    v[i] = scale * static_cast<double>(i) - 0.5;
  }
  return v;
}

template <class Sample>
Sample round_trip(const Sample& in) {
  WireView<Sample> view;
  Sample out;
  from_wire(view.borrow(in), out);
  return out;
}

void expect_equal(const MeasurementSample& a, const MeasurementSample& b) {
  EXPECT_EQ(a.loop_id, b.loop_id);
  EXPECT_EQ(a.seq, b.seq);
  EXPECT_EQ(a.source_stamp_ns, b.source_stamp_ns);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.u_applied, b.u_applied);
  EXPECT_EQ(a.measured_disturbance, b.measured_disturbance);
  EXPECT_EQ(a.quality, b.quality);
}

MeasurementSample measurement(std::size_t n) {
  MeasurementSample m;
  m.loop_id = "distillation-2x2";
  m.seq = 0xfedcba9876543210ull;
  m.source_stamp_ns = -1234567890123ll;
  m.y = ramp(n, 1.5);
  m.u_applied = ramp(n + 1, -0.25);
  m.measured_disturbance = ramp(n / 2, 3.0);
  m.quality = Quality::uncertain;
  return m;
}

TEST(Convert, MeasurementRoundTripsWithShortEmptyAndLongSequences) {
  for (std::size_t n : {0u, 1u, 2u, 100000u}) {
    SCOPED_TRACE(n);
    const MeasurementSample in = measurement(n);
    expect_equal(in, round_trip(in));
  }
}

TEST(Convert, NonFiniteValuesPassUnchangedForTheServiceToReject) {
  MeasurementSample in = measurement(3);
  in.y[0] = std::numeric_limits<double>::quiet_NaN();
  in.y[1] = std::numeric_limits<double>::infinity();
  in.y[2] = -std::numeric_limits<double>::infinity();
  const MeasurementSample out = round_trip(in);
  EXPECT_TRUE(std::isnan(out.y[0]));
  EXPECT_EQ(out.y[1], std::numeric_limits<double>::infinity());
  EXPECT_EQ(out.y[2], -std::numeric_limits<double>::infinity());
}

TEST(Convert, BorrowedViewPointsIntoTheSampleWithoutCopying) {
  const MeasurementSample in = measurement(8);
  WireView<MeasurementSample> view;
  const armpc_Measurement& wire = view.borrow(in);
  EXPECT_EQ(wire.y._buffer, in.y.data());
  EXPECT_EQ(wire.y._length, in.y.size());
  EXPECT_FALSE(wire.y._release);
}

TEST(Convert, ReceivingReusesTheSampleCapacity) {
  WireView<MeasurementSample> view;
  MeasurementSample out;
  const MeasurementSample big = measurement(64);
  from_wire(view.borrow(big), out);
  const double* storage = out.y.data();
  const MeasurementSample small = measurement(2);
  from_wire(view.borrow(small), out);
  EXPECT_EQ(out.y.data(), storage);
  expect_equal(small, out);
}

TEST(Convert, SetpointRoundTripsWithAndWithoutTrajectory) {
  SetpointSample in;
  in.loop_id = "loop";
  in.seq = 7;
  in.source_stamp_ns = 42;
  in.r = {1.0, -2.0};
  SetpointSample out = round_trip(in);
  EXPECT_EQ(out.loop_id, in.loop_id);
  EXPECT_EQ(out.seq, in.seq);
  EXPECT_EQ(out.source_stamp_ns, in.source_stamp_ns);
  EXPECT_EQ(out.r, in.r);
  EXPECT_TRUE(out.r_trajectory.empty());
  EXPECT_EQ(out.trajectory_steps, 0u);

  in.r_trajectory = ramp(2 * 500, 0.01);
  in.trajectory_steps = 500;
  out = round_trip(in);
  EXPECT_EQ(out.r_trajectory, in.r_trajectory);
  EXPECT_EQ(out.trajectory_steps, 500u);
}

TEST(Convert, MoveRoundTripsWithZeroToThreeControllers) {
  MoveSample in;
  in.loop_id = std::string(loop_id_max_length, 'x');  // the longest id the wire carries
  in.seq = 99;
  in.source_stamp_ns = 1000;
  in.measurement_stamp_ns = 900;
  in.du = {0.1, -0.2};
  in.u = {1.1, 0.8};
  in.alpha = 0.25;
  in.alpha1 = 0.75;
  in.total_solve_time_ns = 12345;
  in.state = LoopState::holding;
  const ControllerSolve solves[] = {
      {0, SolverPath::shortcut, SolverStatus::solved, 0, 150},
      {1, SolverPath::ipopt, SolverStatus::solved_inaccurate, 17, 4000000},
      {2, SolverPath::clip, SolverStatus::fallback, 3, 99},
  };
  for (std::size_t n = 0; n <= 3; ++n) {
    SCOPED_TRACE(n);
    in.controllers.assign(solves, solves + n);
    const MoveSample out = round_trip(in);
    EXPECT_EQ(out.loop_id, in.loop_id);
    EXPECT_EQ(out.seq, in.seq);
    EXPECT_EQ(out.source_stamp_ns, in.source_stamp_ns);
    EXPECT_EQ(out.measurement_stamp_ns, in.measurement_stamp_ns);
    EXPECT_EQ(out.du, in.du);
    EXPECT_EQ(out.u, in.u);
    EXPECT_EQ(out.alpha, in.alpha);
    EXPECT_EQ(out.alpha1, in.alpha1);
    EXPECT_EQ(out.total_solve_time_ns, in.total_solve_time_ns);
    EXPECT_EQ(out.state, in.state);
    ASSERT_EQ(out.controllers.size(), n);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(out.controllers[i].controller, in.controllers[i].controller);
      EXPECT_EQ(out.controllers[i].path, in.controllers[i].path);
      EXPECT_EQ(out.controllers[i].status, in.controllers[i].status);
      EXPECT_EQ(out.controllers[i].iterations, in.controllers[i].iterations);
      EXPECT_EQ(out.controllers[i].solve_time_ns, in.controllers[i].solve_time_ns);
    }
  }
}

TEST(Convert, TuningRoundTrips) {
  TuningSample in;
  in.loop_id = "loop-7";
  in.seq = 3;
  in.source_stamp_ns = 5;
  in.requester = "supervisor@host-a";
  in.alpha = 0.4;
  in.controller_low = 2;
  in.controller_high = 0;
  in.surface = true;
  in.alpha1 = 0.9;
  in.hold = true;
  const TuningSample out = round_trip(in);
  EXPECT_EQ(out.loop_id, in.loop_id);
  EXPECT_EQ(out.seq, in.seq);
  EXPECT_EQ(out.source_stamp_ns, in.source_stamp_ns);
  EXPECT_EQ(out.requester, in.requester);
  EXPECT_EQ(out.alpha, in.alpha);
  EXPECT_EQ(out.controller_low, in.controller_low);
  EXPECT_EQ(out.controller_high, in.controller_high);
  EXPECT_EQ(out.surface, in.surface);
  EXPECT_EQ(out.alpha1, in.alpha1);
  EXPECT_EQ(out.hold, in.hold);
}

TEST(Convert, StatusRoundTripsEveryCounterAndTheCertificate) {
  StatusSample in;
  in.loop_id = "loop";
  in.seq = 11;
  in.source_stamp_ns = 12;
  in.heartbeat = 13;
  in.state = LoopState::faulted;
  in.counters = {1, 2, {3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 19, 20}, 13, 14, 15, 16, 17};
  in.last_reject_reason = RejectReason::bad_alpha;
  in.last_reject_seq = 18;
  in.last_error = "alpha 1.5 outside [0, 1] from supervisor@host-a";
  in.refused_writer = "0110d64a816e9121f585416400000b02 line-plant";
  in.move_writer_conflict = true;
  in.plant_writers = 3;
  in.alpha = 0.3;
  in.alpha1 = 0.6;
  in.controller_low = 1;
  in.controller_high = 2;
  in.certificate = {true, {0.5, 0.6}, {0.7, 0.8}, {0.9, 0.95}, 0.97, 0.4, 101};
  in.metrics = {1000, 12.5, 80.0, 40.0, 3.25, 0.01, 0.125, 0.75};
  in.certificate_level = CertificateLevel::switching;
  in.certificate_rho = 0.7963;
  StatusSample out = round_trip(in);
  EXPECT_EQ(out.loop_id, in.loop_id);
  EXPECT_EQ(out.seq, in.seq);
  EXPECT_EQ(out.source_stamp_ns, in.source_stamp_ns);
  EXPECT_EQ(out.heartbeat, in.heartbeat);
  EXPECT_EQ(out.state, in.state);
  EXPECT_EQ(out.counters.accepted, 1u);
  EXPECT_EQ(out.counters.answered, 2u);
  EXPECT_EQ(out.counters.rejected.dimension, 3u);
  EXPECT_EQ(out.counters.rejected.nonfinite, 4u);
  EXPECT_EQ(out.counters.rejected.duplicate, 5u);
  EXPECT_EQ(out.counters.rejected.reordered, 6u);
  EXPECT_EQ(out.counters.rejected.stale, 7u);
  EXPECT_EQ(out.counters.rejected.unknown_loop, 8u);
  EXPECT_EQ(out.counters.rejected.bad_alpha, 9u);
  EXPECT_EQ(out.counters.rejected.bad_controller, 10u);
  EXPECT_EQ(out.counters.rejected.bad_quality, 11u);
  EXPECT_EQ(out.counters.rejected.not_permitted, 12u);
  EXPECT_EQ(out.counters.rejected.out_of_range, 19u);
  EXPECT_EQ(out.counters.rejected.seq_jump, 20u);
  EXPECT_EQ(out.refused_writer, in.refused_writer);
  EXPECT_TRUE(out.move_writer_conflict);
  EXPECT_EQ(out.plant_writers, 3u);
  EXPECT_EQ(out.counters.tunings_applied, 13u);
  EXPECT_EQ(out.counters.setpoints_applied, 14u);
  EXPECT_EQ(out.counters.solver_fallbacks, 15u);
  EXPECT_EQ(out.counters.deadline_missed, 16u);
  EXPECT_EQ(out.counters.samples_lost, 17u);
  EXPECT_EQ(out.last_reject_reason, in.last_reject_reason);
  EXPECT_EQ(out.last_reject_seq, in.last_reject_seq);
  EXPECT_EQ(out.last_error, in.last_error);
  EXPECT_EQ(out.alpha, in.alpha);
  EXPECT_EQ(out.alpha1, in.alpha1);
  EXPECT_EQ(out.controller_low, in.controller_low);
  EXPECT_EQ(out.controller_high, in.controller_high);
  EXPECT_EQ(out.certificate.certified, true);
  EXPECT_EQ(out.certificate.norm_1, in.certificate.norm_1);
  EXPECT_EQ(out.certificate.norm_2, in.certificate.norm_2);
  EXPECT_EQ(out.certificate.norm_inf, in.certificate.norm_inf);
  EXPECT_EQ(out.certificate.max_spectral_radius, in.certificate.max_spectral_radius);
  EXPECT_EQ(out.certificate.alpha_at_max_spectral_radius, in.certificate.alpha_at_max_spectral_radius);
  EXPECT_EQ(out.certificate.alpha_grid_points, in.certificate.alpha_grid_points);
  EXPECT_EQ(out.metrics.steps, in.metrics.steps);
  EXPECT_EQ(out.metrics.mean_solve_time_us, in.metrics.mean_solve_time_us);
  EXPECT_EQ(out.metrics.max_solve_time_us, in.metrics.max_solve_time_us);
  EXPECT_EQ(out.metrics.p99_solve_time_us, in.metrics.p99_solve_time_us);
  EXPECT_EQ(out.metrics.mean_cost, in.metrics.mean_cost);
  EXPECT_EQ(out.metrics.mean_abs_tracking_error, in.metrics.mean_abs_tracking_error);
  EXPECT_EQ(out.metrics.prediction_residual, in.metrics.prediction_residual);
  EXPECT_EQ(out.metrics.saturation, in.metrics.saturation);
  EXPECT_EQ(out.certificate_level, CertificateLevel::switching);
  EXPECT_EQ(out.certificate_rho, 0.7963);

  // A hostile rho (NaN, negative) reads as no certificate, whatever level it came with.
  for (const double bad : {std::nan(""), -0.5, 0.0}) {
    in.certificate_rho = bad;
    out = round_trip(in);
    EXPECT_EQ(out.certificate_level, CertificateLevel::none) << bad;
    EXPECT_EQ(out.certificate_rho, 0.0) << bad;
  }

  in.last_error.clear();
  out = round_trip(in);
  EXPECT_EQ(out.last_error, "");
}

TEST(Convert, SamplesThatDoNotFitTheWireAreRefusedWithTheFieldName) {
  MeasurementSample m = measurement(1);
  m.loop_id = std::string(loop_id_max_length + 1, 'x');
  WireView<MeasurementSample> mv;
  try {
    mv.borrow(m);
    FAIL() << "an over-long loop id was accepted";
  } catch (const armpc::dds::ConversionError& e) {
    EXPECT_NE(std::string(e.what()).find("Measurement.loop_id"), std::string::npos) << e.what();
  }

  MoveSample move;
  move.loop_id = "loop";
  move.controllers.resize(max_controllers_per_move + 1);
  WireView<MoveSample> view;
  EXPECT_THROW(view.borrow(move), armpc::dds::ConversionError);

  TuningSample t;
  t.loop_id = "loop";
  t.requester = std::string(name_max_length + 1, 'r');
  WireView<TuningSample> tv;
  EXPECT_THROW(tv.borrow(t), armpc::dds::ConversionError);
}

TEST(Convert, UnknownEnumeratorsFromTheWireMapToTheSafeEnd) {
  EXPECT_EQ(from_wire(static_cast<armpc_Quality>(77)), Quality::bad);
  EXPECT_EQ(from_wire(static_cast<armpc_LoopState>(77)), LoopState::faulted);
  EXPECT_EQ(from_wire(static_cast<armpc_SolverPath>(77)), SolverPath::none);
  EXPECT_EQ(from_wire(static_cast<armpc_SolverStatus>(77)), SolverStatus::invalid_input);
  EXPECT_EQ(from_wire(static_cast<armpc_CertificateLevel>(77)), CertificateLevel::none);
  for (const auto l : {CertificateLevel::none, CertificateLevel::frozen, CertificateLevel::switching})
    EXPECT_EQ(from_wire(armpc::dds::to_wire(l)), l);
}

// Every enumerator of E from 0 to `last`: unchanged through the wire and back, and named.
template <class E>
void expect_each_enumerator_round_trips_and_is_named(E last) {
  for (int i = 0; i <= static_cast<int>(last); ++i) {
    const auto e = static_cast<E>(i);
    EXPECT_EQ(from_wire(armpc::dds::to_wire(e)), e) << i;
    EXPECT_STRNE(to_string(e), "unknown") << i;
  }
}

TEST(Convert, EveryEnumeratorSurvivesTheRoundTripAndHasAName) {
  expect_each_enumerator_round_trips_and_is_named(LoopState::faulted);
  expect_each_enumerator_round_trips_and_is_named(SolverPath::clip);
  expect_each_enumerator_round_trips_and_is_named(SolverStatus::fallback);
  expect_each_enumerator_round_trips_and_is_named(RejectReason::seq_jump);
  expect_each_enumerator_round_trips_and_is_named(Quality::bad);
  EXPECT_STREQ(to_string(LoopState::holding), "holding");
}

}  // namespace

TEST(Convert, TrendRoundTripsAndItsVectorsAreBoundedBothWays) {
  TrendSample t;
  t.loop_id = "trended";
  t.seq = 7;
  t.source_stamp_ns = 123456789;
  t.k = 13;
  t.r = ramp(2, 0.5);
  t.y = ramp(2, 0.25);
  t.u = ramp(3, -1.0);
  t.du = ramp(3, 0.125);
  t.alpha = 0.25;
  t.alpha1 = 0.75;
  t.controllers = {{0, SolverPath::active_set, SolverStatus::solved, 4, 1200},
                   {1, SolverPath::clip, SolverStatus::fallback, 0, 90}};
  t.state = LoopState::holding;
  WireView<TrendSample> view;
  TrendSample back;
  from_wire(view.borrow(t), back);
  EXPECT_EQ(back.loop_id, t.loop_id);
  EXPECT_EQ(back.seq, t.seq);
  EXPECT_EQ(back.source_stamp_ns, t.source_stamp_ns);
  EXPECT_EQ(back.k, t.k);
  EXPECT_EQ(back.r, t.r);
  EXPECT_EQ(back.y, t.y);
  EXPECT_EQ(back.u, t.u);
  EXPECT_EQ(back.du, t.du);
  EXPECT_EQ(back.alpha, t.alpha);
  EXPECT_EQ(back.alpha1, t.alpha1);
  ASSERT_EQ(back.controllers.size(), 2u);
  EXPECT_EQ(back.controllers[1].path, SolverPath::clip);
  EXPECT_EQ(back.controllers[1].status, SolverStatus::fallback);
  EXPECT_EQ(back.controllers[0].solve_time_ns, 1200);
  EXPECT_EQ(back.state, LoopState::holding);

  // Sending: more signals than the IDL bound is refused, naming the field.
  TrendSample wide = t;
  wide.y = ramp(17, 1.0);
  try {
    view.borrow(wide);
    FAIL() << "17 outputs were accepted";
  } catch (const armpc::dds::ConversionError& e) {
    EXPECT_NE(std::string(e.what()).find("Trend.y"), std::string::npos) << e.what();
  }
  // Receiving: a foreign writer's longer sequence is cut to the bound, never read past it.
  std::vector<double> many = ramp(40, 1.0);
  armpc_Trend hostile = view.borrow(t);
  hostile.y._buffer = many.data();
  hostile.y._length = hostile.y._maximum = 40;
  from_wire(hostile, back);
  EXPECT_EQ(back.y.size(), 16u);
}

// Variables in and out of service and live weights: the Limits command's input flags and
// weights, and Status's block at its end, survive the wire.
TEST(Convert, LimitsInServiceFlagsWeightsAndStatusServiceBlockRoundTrip) {
  LimitsSample in;
  in.loop_id = "wb";
  in.seq = 9;
  in.requester = "operator";
  in.input_in_service = {true, false, true};
  in.weights_controller = 2;
  in.move_weight = {0.5, 0.25};
  in.output_weight = {1.0, 2.0, 4.0};
  LimitsSample out = round_trip(in);
  EXPECT_EQ(out.input_in_service, in.input_in_service);
  EXPECT_EQ(out.weights_controller, 2u);
  EXPECT_EQ(out.move_weight, in.move_weight);
  EXPECT_EQ(out.output_weight, in.output_weight);
  in.input_in_service.clear();
  out = round_trip(in);
  EXPECT_TRUE(out.input_in_service.empty()) << "empty: unchanged";

  StatusSample st;
  st.loop_id = "wb";
  st.outputs_out_of_service = 0b1010;
  st.inputs_out_of_service = 0b1;
  for (std::size_t i = 0; i < max_service_signals; ++i) {
    st.output_out_events[i] = 3 * i + 1;
    st.output_out_samples[i] = 1000 + i;
    st.input_out_events[i] = 7 * i;
  }
  st.weights_applied = 4;
  st.weights_refused = 2;
  const StatusSample back = round_trip(st);
  EXPECT_EQ(back.outputs_out_of_service, st.outputs_out_of_service);
  EXPECT_EQ(back.inputs_out_of_service, st.inputs_out_of_service);
  EXPECT_EQ(back.output_out_events, st.output_out_events);
  EXPECT_EQ(back.output_out_samples, st.output_out_samples);
  EXPECT_EQ(back.input_out_events, st.input_out_events);
  EXPECT_EQ(back.weights_applied, 4u);
  EXPECT_EQ(back.weights_refused, 2u);
}
