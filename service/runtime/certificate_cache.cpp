#include "runtime/certificate_cache.hpp"

#include <cstring>

namespace armpc::runtime {
namespace {

template <class T>
void append(std::string& key, const T& value) {
  key.append(reinterpret_cast<const char*>(&value), sizeof value);
}

// Every input of certify_controllers, byte for byte. A new CertificateOptions field must join
// the key (else two loops that differ only in it would share a certificate): the size check
// below fails to build until it does.
// (Two doubles and an int, padded to 24 bytes; three ints more, padded to 40.)
static_assert(sizeof(CommonLyapunovOptions) == 24 && sizeof(CertificateOptions) == 40,
              "CertificateOptions changed: add the new field to certificate_key");
std::string certificate_key(const std::vector<Matrix>& closed_loops, const std::string& loop_error,
                            const CertificateOptions& o) {
  std::string key;
  append(key, o.lyapunov.rho_tolerance);
  append(key, o.lyapunov.rho_max);
  append(key, o.lyapunov.max_sdp_iterations);
  append(key, o.sdp_max_states);
  append(key, o.sweep_points);
  append(key, o.triangle_grid_step);
  append(key, closed_loops.size());
  for (const Matrix& a : closed_loops) {
    append(key, a.rows());
    append(key, a.cols());
    key.append(reinterpret_cast<const char*>(a.data()), static_cast<std::size_t>(a.size()) * sizeof(double));
  }
  key += loop_error;
  return key;
}

Certificate to_wire_certificate(const AlphaCertificate& ac) {
  Certificate c;
  c.certified = ac.certified();
  c.norm_1 = {ac.norms0.one, ac.norms1.one};
  c.norm_2 = {ac.norms0.two, ac.norms1.two};
  c.norm_inf = {ac.norms0.inf, ac.norms1.inf};
  c.alpha_grid_points = static_cast<std::uint32_t>(ac.radius_grid.size());
  c.max_spectral_radius = std::max(ac.radius0, ac.radius1);
  c.alpha_at_max_spectral_radius = ac.radius1 > ac.radius0 ? 1.0 : 0.0;
  for (std::size_t i = 0; i < ac.radius_grid.size(); ++i)
    if (ac.radius_grid[i] > c.max_spectral_radius) {
      c.max_spectral_radius = ac.radius_grid[i];
      c.alpha_at_max_spectral_radius = i < ac.alpha_grid.size() ? ac.alpha_grid[i] : 0.0;
    }
  return c;
}

PairCertificate failed(std::uint32_t low, std::uint32_t high, const std::string& error) {
  PairCertificate pc;
  pc.low = low;
  pc.high = high;
  pc.error = error;
  return pc;
}

}  // namespace

LoopCertificates certify_controllers(const std::vector<Matrix>& closed_loops, const std::string& loop_error,
                                     const CertificateOptions& options) {
  LoopCertificates out;
  const std::size_t n = closed_loops.size();
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = (n == 1 ? a : a + 1); b < n; ++b) {
      PairCertificate pc = failed(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), loop_error);
      if (pc.error.empty()) try {
          CertificateOptions pair_options = options;
          if (a == b) pair_options.sdp_max_states = 0;  // one controller: nothing to blend
          const AlphaCertificate ac = certify_alpha_pair(closed_loops[a], closed_loops[b], 21, pair_options);
          pc.certificate = to_wire_certificate(ac);
          pc.stability = ac.stability;
        } catch (const std::exception& e) {
          pc.error = e.what();
        }
      out.pairs.push_back(pc);
    }
  if (n == 3) {
    PairCertificate pc = failed(0, 2, loop_error);
    pc.surface = true;
    if (pc.error.empty()) try {
        pc.stability = certify_blend(closed_loops, options);
      } catch (const std::exception& e) {
        pc.error = e.what();
      }
    out.surface = pc;
  }
  return out;
}

const LoopCertificates& CertificateCache::certify(const std::vector<Matrix>& closed_loops,
                                                  const std::string& loop_error, const CertificateOptions& options) {
  Entry* entry = nullptr;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    auto [it, inserted] = entries_.try_emplace(certificate_key(closed_loops, loop_error, options));
    if (inserted) it->second = std::make_unique<Entry>();
    else ++reused_;
    entry = it->second.get();
  }
  // Outside the lock: other designs are certified meanwhile; equal ones wait here.
  std::call_once(entry->once, [&] { entry->certificates = certify_controllers(closed_loops, loop_error, options); });
  return entry->certificates;
}

std::size_t CertificateCache::computed() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return entries_.size();
}

std::size_t CertificateCache::reused() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return reused_;
}

}  // namespace armpc::runtime
