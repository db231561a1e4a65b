#include "core/qp/blend.hpp"

#include <algorithm>
#include <cmath>

namespace armpc::qp {

namespace {

bool weight_ok(double a) { return std::isfinite(a) && a >= 0.0 && a <= 1.0; }

bool blocks_ok(Eigen::Index size, Eigen::Index nu) { return size % nu == 0; }

// Entry t of a plan padded with zero moves (see blend.hpp for why padding keeps it feasible).
double padded(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index t) { return t < v.size() ? v[t] : 0.0; }

}  // namespace

bool blend_moves(const Eigen::Ref<const Eigen::VectorXd>& dU0, const Eigen::Ref<const Eigen::VectorXd>& dU1,
                 double alpha, Eigen::Index nu, Eigen::Ref<Eigen::VectorXd> out) {
  if (nu < 1 || !weight_ok(alpha)) return false;
  if (!blocks_ok(dU0.size(), nu) || !blocks_ok(dU1.size(), nu)) return false;
  const Eigen::Index len = std::max(dU0.size(), dU1.size());
  if (out.size() != len) return false;
  // (11.1) written as a convex combination, so alpha = 0 and 1 reproduce the plans exactly.
  for (Eigen::Index t = 0; t < len; ++t) out[t] = (1.0 - alpha) * padded(dU0, t) + alpha * padded(dU1, t);
  return true;
}

Eigen::VectorXd blend_moves(const Eigen::Ref<const Eigen::VectorXd>& dU0, const Eigen::Ref<const Eigen::VectorXd>& dU1,
                            double alpha, Eigen::Index nu) {
  Eigen::VectorXd out(std::max(dU0.size(), dU1.size()));
  if (!blend_moves(dU0, dU1, alpha, nu, out)) return Eigen::VectorXd();
  return out;
}

bool blend_surface(const Eigen::Ref<const Eigen::VectorXd>& dU_c1, const Eigen::Ref<const Eigen::VectorXd>& dU_c2,
                   const Eigen::Ref<const Eigen::VectorXd>& dU_c3, double alpha1, double alpha, Eigen::Index nu,
                   Eigen::Ref<Eigen::VectorXd> out) {
  if (nu < 1 || !weight_ok(alpha1) || !weight_ok(alpha)) return false;
  if (!blocks_ok(dU_c1.size(), nu) || !blocks_ok(dU_c2.size(), nu) || !blocks_ok(dU_c3.size(), nu)) return false;
  const Eigen::Index len = std::max({dU_c1.size(), dU_c2.size(), dU_c3.size()});
  if (out.size() != len) return false;
  for (Eigen::Index t = 0; t < len; ++t) {
    const double normal = (1.0 - alpha1) * padded(dU_c1, t) + alpha1 * padded(dU_c3, t);
    out[t] = (1.0 - alpha) * padded(dU_c2, t) + alpha * normal;
  }
  return true;
}

}  // namespace armpc::qp
