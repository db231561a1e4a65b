// The Lemma 11.1 certificates of a loop's controllers, computed once per distinct design.
//
// Thousands of loops of one service often share a handful of designs; their certificates (the
// SVDs and Schur decompositions of certify_alpha_pair and certify_blend) are most of a loop's
// start-up. A certificate is a pure function of the controllers' closed-loop matrices and the
// certificate options, so the cache is keyed by exactly those bytes: two loops share an entry
// only when every input of the computation is equal (the key is compared in full, its hash only
// finds the bucket). Thread-safe: the registry builds loops in parallel, and an entry being
// computed is waited for, never computed twice.
#pragma once

#include <cstddef>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/control/certificate.hpp"
#include "runtime/loop_runtime.hpp"

namespace armpc::runtime {

/// Every pair's certificate (one controller: the pair (0, 0)) and, with three, the surface's.
struct LoopCertificates {
  std::vector<PairCertificate> pairs;
  std::optional<PairCertificate> surface;
};

/// The certificates of the closed loops of one loop's controllers (design_closed_loop of each).
/// `loop_error` non-empty: the closed loops could not be formed, every certificate says why.
LoopCertificates certify_controllers(const std::vector<Matrix>& closed_loops, const std::string& loop_error,
                                     const CertificateOptions& options);

class CertificateCache {
 public:
  /// certify_controllers, or the entry computed for equal inputs. The reference stays valid
  /// as long as the cache.
  const LoopCertificates& certify(const std::vector<Matrix>& closed_loops, const std::string& loop_error,
                                  const CertificateOptions& options);
  /// Distinct inputs seen (computations made) and lookups answered from an entry.
  std::size_t computed() const;
  std::size_t reused() const;

 private:
  struct Entry {
    std::once_flag once;
    LoopCertificates certificates;
  };
  mutable std::mutex mutex_;
  std::unordered_map<std::string, std::unique_ptr<Entry>> entries_;
  std::size_t reused_ = 0;
};

}  // namespace armpc::runtime
