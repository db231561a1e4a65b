// The level a blend of closed loops is certified at (core/control/certificate.hpp says what
// each proves); light enough for the wire mirrors (wire/messages.hpp).
#pragma once

#include "core/enum_names.hpp"

namespace armpc {

/// Ordered weakest to strongest, so `level >= required` reads as "good enough".
enum class CertificateLevel { none = 0, frozen = 1, switching = 2 };

inline constexpr std::array<EnumName<CertificateLevel>, 3> kCertificateLevelNames{
    {{CertificateLevel::none, "none"},
     {CertificateLevel::frozen, "frozen"},
     {CertificateLevel::switching, "switching"}}};

constexpr const char* to_string(CertificateLevel level) noexcept {
  return name_in(kCertificateLevelNames, level, "none");
}

}  // namespace armpc
