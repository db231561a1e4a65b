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
#include <utility>

#include "armpc.h"
#include "wire/messages.hpp"

namespace armpc::dds {

// A C++ sample that cannot be put on the wire (a loop id longer than the IDL bound, more
// controllers than a Move carries). The message names the field.
class ConversionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// The wire type of each C++ sample type: one declaration a pair, never defined (read by
// decltype only).
armpc_Measurement wire_type_of(const MeasurementSample&);
armpc_Setpoint wire_type_of(const SetpointSample&);
armpc_Move wire_type_of(const MoveSample&);
armpc_Tuning wire_type_of(const TuningSample&);
armpc_Limits wire_type_of(const LimitsSample&);
armpc_Status wire_type_of(const StatusSample&);
armpc_Trend wire_type_of(const TrendSample&);
armpc_Performance wire_type_of(const PerformanceSample&);
template <class Sample>
using WireType = decltype(wire_type_of(std::declval<const Sample&>()));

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

// What a view keeps beside its C sample: the parts whose C layout differs from the C++
// sample's and so are copied, not borrowed (a few controller records; the packed
// std::vector<bool> of the inputs in service). Nothing for the other samples.
template <class Sample>
struct WireViewCopies {};
struct ControllerCopies {
  std::array<armpc_ControllerSolve, max_controllers_per_move> controllers{};
};
template <>
struct WireViewCopies<MoveSample> : ControllerCopies {};
template <>
struct WireViewCopies<TrendSample> : ControllerCopies {};
template <>
struct WireViewCopies<LimitsSample> {
  std::unique_ptr<bool[]> input_in_service;
};

template <class Sample>
class WireView {
 public:
  // Throws ConversionError when the sample does not fit the wire type (a loop id or name
  // longer than its IDL bound, more controllers than a Move carries, a Trend or Performance
  // vector longer than MAX_TREND_SIGNALS).
  const WireType<Sample>& borrow(const Sample& in);

 private:
  WireType<Sample> wire_{};
  WireViewCopies<Sample> copies_;
};

// Each sample type's borrow(), in convert.cpp.
template <>
const armpc_Measurement& WireView<MeasurementSample>::borrow(const MeasurementSample& in);
template <>
const armpc_Setpoint& WireView<SetpointSample>::borrow(const SetpointSample& in);
template <>
const armpc_Move& WireView<MoveSample>::borrow(const MoveSample& in);
template <>
const armpc_Tuning& WireView<TuningSample>::borrow(const TuningSample& in);
template <>
const armpc_Limits& WireView<LimitsSample>::borrow(const LimitsSample& in);
template <>
const armpc_Status& WireView<StatusSample>::borrow(const StatusSample& in);
template <>
const armpc_Trend& WireView<TrendSample>::borrow(const TrendSample& in);
template <>
const armpc_Performance& WireView<PerformanceSample>::borrow(const PerformanceSample& in);

}  // namespace armpc::dds
