// Which generated descriptor and topic name belong to each wire type of idl/armpc.idl.
#pragma once

#include <dds/dds.h>

#include "armpc.h"

namespace armpc::dds {

template <class Wire>
struct TopicTraits;

template <>
struct TopicTraits<armpc_Measurement> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Measurement_desc; }
  static constexpr const char* name = "armpc_Measurement";
};

template <>
struct TopicTraits<armpc_Setpoint> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Setpoint_desc; }
  static constexpr const char* name = "armpc_Setpoint";
};

template <>
struct TopicTraits<armpc_Move> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Move_desc; }
  static constexpr const char* name = "armpc_Move";
};

template <>
struct TopicTraits<armpc_Tuning> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Tuning_desc; }
  static constexpr const char* name = "armpc_Tuning";
};

template <>
struct TopicTraits<armpc_Status> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Status_desc; }
  static constexpr const char* name = "armpc_Status";
};
template <>
struct TopicTraits<armpc_Limits> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Limits_desc; }
  static constexpr const char* name = "armpc_Limits";
};

template <>
struct TopicTraits<armpc_Trend> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Trend_desc; }
  static constexpr const char* name = "armpc_Trend";
};

template <>
struct TopicTraits<armpc_Performance> {
  static const dds_topic_descriptor_t* descriptor() noexcept { return &armpc_Performance_desc; }
  static constexpr const char* name = "armpc_Performance";
};

}  // namespace armpc::dds
