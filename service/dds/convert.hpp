// Conversion between the generated C wire types (idl/armpc.idl) and the plain C++ structs
// of wire/messages.hpp. This is the only place that knows both.
//
// Receiving: from_wire() copies a taken sample into a C++ sample, assigning into its
// vectors and strings so their capacity is reused (no heap traffic once warmed up).
// Sending: WireView<Sample>::borrow() builds a C sample whose sequences and strings point
// into the C++ sample: nothing is copied or allocated, and dds_write serializes it before
// returning. The view is valid only while the C++ sample is alive and unchanged, and must
// never be passed to dds_sample_free.
#pragma once

#include <array>
#include <memory>
#include <stdexcept>

#include "armpc.h"
#include "wire/messages.hpp"

namespace armpc::dds {

// A C++ sample that cannot be put on the wire (a loop id longer than the IDL bound, more
// controllers than a Move carries). The message names the field.
class ConversionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// The wire type of each C++ sample type.
template <class Sample>
struct WireTypeOf;
template <>
struct WireTypeOf<MeasurementSample> {
  using type = armpc_Measurement;
};
template <>
struct WireTypeOf<SetpointSample> {
  using type = armpc_Setpoint;
};
template <>
struct WireTypeOf<MoveSample> {
  using type = armpc_Move;
};
template <>
struct WireTypeOf<TuningSample> {
  using type = armpc_Tuning;
};
template <>
struct WireTypeOf<LimitsSample> {
  using type = armpc_Limits;
};
template <>
struct WireTypeOf<StatusSample> {
  using type = armpc_Status;
};
template <>
struct WireTypeOf<TrendSample> {
  using type = armpc_Trend;
};
template <>
struct WireTypeOf<PerformanceSample> {
  using type = armpc_Performance;
};
template <class Sample>
using WireType = typename WireTypeOf<Sample>::type;

void from_wire(const armpc_Measurement& in, MeasurementSample& out);
void from_wire(const armpc_Setpoint& in, SetpointSample& out);
void from_wire(const armpc_Move& in, MoveSample& out);
void from_wire(const armpc_Tuning& in, TuningSample& out);
void from_wire(const armpc_Status& in, StatusSample& out);
void from_wire(const armpc_Trend& in, TrendSample& out);
void from_wire(const armpc_Performance& in, PerformanceSample& out);
void from_wire(const armpc_Limits& in, LimitsSample& out);

// Enumerations one by one. A value outside the enumeration (a foreign or newer writer)
// maps to the safe end: bad quality, faulted loop, no solver path, invalid input, no
// certificate.
Quality from_wire(armpc_Quality q) noexcept;
CertificateLevel from_wire(armpc_CertificateLevel l) noexcept;
LoopState from_wire(armpc_LoopState s) noexcept;
SolverPath from_wire(armpc_SolverPath p) noexcept;
SolverStatus from_wire(armpc_SolverStatus s) noexcept;
RejectReason from_wire(armpc_RejectReason r) noexcept;
armpc_Quality to_wire(Quality q) noexcept;
armpc_CertificateLevel to_wire(CertificateLevel l) noexcept;
armpc_LoopState to_wire(LoopState s) noexcept;
armpc_SolverPath to_wire(SolverPath p) noexcept;
armpc_SolverStatus to_wire(SolverStatus s) noexcept;
armpc_RejectReason to_wire(RejectReason r) noexcept;

template <class Sample>
class WireView;

template <>
class WireView<MeasurementSample> {
 public:
  // Throws ConversionError when the sample does not fit the wire type.
  const armpc_Measurement& borrow(const MeasurementSample& in);

 private:
  armpc_Measurement wire_{};
};

template <>
class WireView<SetpointSample> {
 public:
  const armpc_Setpoint& borrow(const SetpointSample& in);

 private:
  armpc_Setpoint wire_{};
};

template <>
class WireView<MoveSample> {
 public:
  const armpc_Move& borrow(const MoveSample& in);

 private:
  armpc_Move wire_{};
  // ControllerSolve differs in layout from its C counterpart, so these few are copied.
  std::array<armpc_ControllerSolve, max_controllers_per_move> controllers_{};
};

template <>
class WireView<TuningSample> {
 public:
  const armpc_Tuning& borrow(const TuningSample& in);

 private:
  armpc_Tuning wire_{};
};

template <>
class WireView<LimitsSample> {
 public:
  const armpc_Limits& borrow(const LimitsSample& in);

 private:
  armpc_Limits wire_{};
  std::unique_ptr<bool[]> input_in_service_;  // unpacked from std::vector<bool>
};

template <>
class WireView<StatusSample> {
 public:
  const armpc_Status& borrow(const StatusSample& in);

 private:
  armpc_Status wire_{};
};

template <>
class WireView<TrendSample> {
 public:
  // Throws ConversionError when a vector is longer than the wire's bound (MAX_TREND_SIGNALS).
  const armpc_Trend& borrow(const TrendSample& in);

 private:
  armpc_Trend wire_{};
  std::array<armpc_ControllerSolve, max_controllers_per_move> controllers_{};
};

template <>
class WireView<PerformanceSample> {
 public:
  const armpc_Performance& borrow(const PerformanceSample& in);

 private:
  armpc_Performance wire_{};
};

}  // namespace armpc::dds
