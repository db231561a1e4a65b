// The level a blend of closed loops is certified at (core/control/certificate.hpp says what
// each proves); light enough for the wire mirrors (runtime/messages.hpp).
#pragma once

namespace armpc {

/// Ordered weakest to strongest, so `level >= required` reads as "good enough".
enum class CertificateLevel { none = 0, frozen = 1, switching = 2 };

constexpr const char* to_string(CertificateLevel level) noexcept {
  switch (level) {
    case CertificateLevel::switching: return "switching";
    case CertificateLevel::frozen: return "frozen";
    case CertificateLevel::none: break;
  }
  return "none";
}

}  // namespace armpc
