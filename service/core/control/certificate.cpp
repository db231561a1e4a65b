#include "core/control/certificate.hpp"

#include "core/control/blend_reduction.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace armpc {

Matrix closed_loop_matrix(const Realization& p, const DualModelStateSpace& ss, const Matrix& k_obs,
                          const Matrix& k_first) {
  // y = Cp xp; X* = (I - K H) X~ + K Cp xp; du = -Kc X*; u = u_prev + du;
  // xp+ = Ap xp + Bp u; X~+ = Phi X* + theta du = (Phi - theta Kc) X*.
  const Eigen::Index np = p.a.rows(), nx = ss.phi.rows(), nu = ss.nu;
  const Matrix mx = k_obs * p.c;                              // X* from xp
  const Matrix mt = Matrix::Identity(nx, nx) - k_obs * ss.h;  // X* from X~
  const Matrix closed = ss.phi - ss.theta * k_first;
  Matrix a = Matrix::Zero(np + nx + nu, np + nx + nu);
  a.block(0, 0, np, np) = p.a - p.b * k_first * mx;
  a.block(0, np, np, nx) = -p.b * k_first * mt;
  a.block(0, np + nx, np, nu) = p.b;
  a.block(np, 0, nx, np) = closed * mx;
  a.block(np, np, nx, nx) = closed * mt;
  a.block(np + nx, 0, nu, np) = -k_first * mx;
  a.block(np + nx, np, nu, nx) = -k_first * mt;
  a.block(np + nx, np + nx, nu, nu).setIdentity();
  return a;
}

NormSet induced_norms(const Matrix& a) {
  NormSet n;
  n.one = a.cwiseAbs().colwise().sum().maxCoeff();
  n.inf = a.cwiseAbs().rowwise().sum().maxCoeff();
  n.two = Eigen::JacobiSVD<Matrix>(a).singularValues()(0);
  return n;
}

double spectral_radius(const Matrix& a) { return a.eigenvalues().cwiseAbs().maxCoeff(); }

namespace {
double weighted_two_norm(const Matrix& a, const Eigen::LLT<Matrix>& p_llt) {
  // ||L' A L^-T||_2 with P = L L'.
  const Matrix l = p_llt.matrixL();
  const Matrix lt_a = l.transpose() * a;
  const Matrix m = l.transpose().triangularView<Eigen::Upper>().solve<Eigen::OnTheRight>(lt_a);
  return Eigen::JacobiSVD<Matrix>(m).singularValues()(0);
}

// The smallest max_i ||A_i||_P over a few Lyapunov weights (each vertex's, their sum, the
// centroid's): cheap induced norms that often suffice. Fills `per_vertex` for the best one.
double best_weighted_norm(const std::vector<Matrix>& vertices, std::vector<double>& per_vertex) {
  const Eigen::Index n = vertices.front().rows();
  const Matrix eye = Matrix::Identity(n, n);
  std::vector<Matrix> candidates;
  Matrix sum = Matrix::Zero(n, n), centroid = Matrix::Zero(n, n);
  for (const Matrix& a : vertices) {
    if (!(spectral_radius(a) < 1.0)) return INFINITY;
    candidates.push_back(lyapunov_sum(a, eye));
    sum += candidates.back();
    centroid += a / static_cast<double>(vertices.size());
  }
  candidates.insert(candidates.begin(), {sum, lyapunov_sum(centroid, eye)});
  double best = INFINITY;
  for (const Matrix& p : candidates) {
    if (!p.allFinite()) continue;
    const Eigen::LLT<Matrix> llt(0.5 * (p + p.transpose()));
    if (llt.info() != Eigen::Success) continue;
    std::vector<double> w;
    for (const Matrix& a : vertices) w.push_back(weighted_two_norm(a, llt));
    const double worst = *std::max_element(w.begin(), w.end());
    if (worst < best) {
      best = worst;
      per_vertex = w;
    }
  }
  return best;
}

// The smallest max_i ||A_i|| over the plain induced 1-, 2- and inf-norms, and its name.
double best_plain_norm(const std::vector<Matrix>& vertices, std::string& name) {
  double worst[3] = {0, 0, 0};
  for (const Matrix& a : vertices) {
    const NormSet n = induced_norms(a);
    worst[0] = std::max(worst[0], n.one);
    worst[1] = std::max(worst[1], n.two);
    worst[2] = std::max(worst[2], n.inf);
  }
  const char* names[3] = {"1", "2", "inf"};
  const int i = static_cast<int>(std::min_element(worst, worst + 3) - worst);
  name = names[i];
  return worst[i];
}

double radius_or_zero(const Matrix& a) { return a.rows() == 0 ? 0.0 : spectral_radius(a); }

// The largest spectral radius over `points` blends of a0 and a1 (the fixed modes once).
double max_radius_on_segment(const Matrix& a0, const Matrix& a1, int points) {
  const BlendReduction red = reduce_blend({a0, a1});
  double r = std::max(radius_or_zero(red.fixed_top), radius_or_zero(red.fixed_bottom));
  for (int i = 0; i < points; ++i) {
    const double w = double(i) / double(points - 1);
    r = std::max(r, radius_or_zero((1.0 - w) * red.varying[0] + w * red.varying[1]));
  }
  return r;
}

std::string format_alpha(double a) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", a);
  return buf;
}

// switching by the SDP, else by a cheap induced norm; false when neither proves it.
bool certify_switching(const std::vector<Matrix>& vertices, const CertificateOptions& options, BlendStability& b) {
  const bool sdp = vertices.front().rows() <= options.sdp_max_states;
  if (sdp) b.lyapunov = common_quadratic_lyapunov(vertices, options.lyapunov);
  if (b.lyapunov.found) {
    b.level = CertificateLevel::switching;
    b.method = "common quadratic Lyapunov function (SDP, DSDP; P verified by eigenvalues)";
    b.rho = b.lyapunov.rho;
    b.alpha_rate_limit = 1.0;
    return true;
  }
  std::string name;
  std::vector<double> weighted;
  const double plain = best_plain_norm(vertices, name), lyap = best_weighted_norm(vertices, weighted);
  b.detail = sdp ? "no common quadratic Lyapunov function with rho < 1 (" + std::to_string(b.lyapunov.sdp_solves) +
                       " SDP solve(s), spectral radius of the vertices up to " + format_alpha(b.lyapunov.rho_lower) +
                       ")"
             : options.sdp_max_states == 0 ? std::string("SDP not tried (sdp_max_states 0)")
                                           : "SDP not tried: " + std::to_string(vertices.front().rows()) +
                                                 " states > sdp_max_states " + std::to_string(options.sdp_max_states);
  if (std::min(plain, lyap) >= 1.0) return false;
  b.level = CertificateLevel::switching;
  b.method = plain < lyap ? "induced " + name + "-norm (Lemma 11.1)" : "Lyapunov-weighted 2-norm (Lemma 11.1)";
  b.rho = std::min(plain, lyap);
  b.alpha_rate_limit = 1.0;
  return true;
}

BlendStability certify_blend_with(const std::vector<Matrix>& vertices, const CertificateOptions& options,
                                  const SegmentStability* segment) {
  BlendStability b;
  if (certify_switching(vertices, options, b)) return b;
  if (vertices.size() == 2) {
    SegmentStability s;
    try {
      s = segment ? *segment : frozen_segment_test(vertices[0], vertices[1]);
    } catch (const DesignError& e) {
      b.detail += std::string("; ") + e.what();
      return b;
    }
    if (!s.stable) {
      b.detail += "; unstable from alpha = " + format_alpha(s.unstable_from);
      return b;
    }
    b.level = CertificateLevel::frozen;
    b.method = "exact segment test (unit-circle crossings, " + std::string(to_string(s.method)) + " of size " +
               std::to_string(s.pencil_size) + ")";
    b.rho = max_radius_on_segment(vertices[0], vertices[1], options.sweep_points);
    b.alpha_rate_limit = frozen_alpha_rate_limit(vertices, {1.0}, options.sweep_points / 2 + 1);
    return b;
  }
  TriangleStability t;
  try {
    t = frozen_triangle_test(vertices[0], vertices[1], vertices[2], options.triangle_grid_step);
  } catch (const DesignError& e) {
    b.detail += std::string("; ") + e.what();
    return b;
  }
  const char* edge_names[3] = {"(0,1)", "(0,2)", "(1,2)"};
  for (int e = 0; e < 3; ++e)
    if (!t.edges[static_cast<std::size_t>(e)].stable)
      b.detail += std::string("; edge ") + edge_names[e] + " unstable from weight " +
                  format_alpha(t.edges[static_cast<std::size_t>(e)].unstable_from);
  if (!t.stable()) {
    if (t.edges_stable) b.detail += "; an interior blend is unstable (grid)";
    return b;
  }
  b.level = CertificateLevel::frozen;
  b.method = "exact segment test on the three edges; interior checked on a 1/" +
             std::to_string(options.triangle_grid_step) + " barycentric grid (" + std::to_string(t.interior_points) +
             " points)";
  b.rho = std::max({t.max_interior_radius, max_radius_on_segment(vertices[0], vertices[1], options.sweep_points),
                    max_radius_on_segment(vertices[0], vertices[2], options.sweep_points),
                    max_radius_on_segment(vertices[1], vertices[2], options.sweep_points)});
  // Surface coordinates (alpha1, alpha) give w1 = alpha1 (1 - alpha), w2 = alpha: |dw1| <= 2 delta.
  b.alpha_rate_limit = frozen_alpha_rate_limit(vertices, {2.0, 1.0}, 11);
  return b;
}

}  // namespace

std::string summary(const BlendStability& b, double sample_time) {
  char buf[96];
  if (b.level == CertificateLevel::none) return "none" + (b.detail.empty() ? std::string() : " (" + b.detail + ")");
  std::snprintf(buf, sizeof buf, ", rho %.4f, margin %.4f", b.rho, b.margin());
  std::string s = to_string(b.level) + std::string(buf) + ": " + b.method;
  if (b.level == CertificateLevel::frozen) {
    std::snprintf(buf, sizeof buf, "; alpha rate limit %.3g per sample", b.alpha_rate_limit);
    s += buf;
    if (sample_time > 0.0) {
      std::snprintf(buf, sizeof buf, " (%.3g per second)", b.alpha_rate_limit / sample_time);
      s += buf;
    }
  }
  return s;
}

Validation CertificateOptions::validate() const {
  if (auto e = lyapunov.validate()) return e;
  if (sdp_max_states < 0) return "sdp_max_states must be >= 0";
  if (sweep_points < 2) return "sweep_points must be >= 2";
  if (triangle_grid_step < 2) return "triangle_grid_step must be >= 2";
  return std::nullopt;
}

double frozen_alpha_rate_limit(const std::vector<Matrix>& vertices, const std::vector<double>& weights, int points) {
  if (vertices.size() < 2 || weights.size() + 1 != vertices.size() || points < 2)
    throw DesignError("frozen_alpha_rate_limit: needs k + 1 vertices, k weights and >= 2 points");
  // Only the varying block matters (the fixed ones are stable and time-invariant, coupled one
  // way: a cascade), in balanced coordinates (the frozen P(w) are better conditioned there).
  const BlendReduction red = reduce_blend(vertices);
  if (!(std::max(radius_or_zero(red.fixed_top), radius_or_zero(red.fixed_bottom)) < 1.0)) return 0.0;
  if (red.varying_size == 0) return 1.0;
  const Vector d = balancing_scale(red.varying);
  std::vector<Matrix> s;
  for (const Matrix& a : red.varying) s.push_back(d.cwiseInverse().asDiagonal() * a * d.asDiagonal());
  const Eigen::Index n = s.front().rows();
  const Matrix eye = Matrix::Identity(n, n);
  const int k = static_cast<int>(weights.size());
  auto blend = [&](double w1, double w2) {
    Matrix a = s[0] + w1 * (s[1] - s[0]);
    if (k == 2) a += w2 * (s[2] - s[0]);
    return a;
  };
  // The grid of frozen blends, each with its Lyapunov matrix P(w) = sum_k (A'/r)^k (A/r)^k, so
  // A' P A = r^2 (P - I): every frozen blend shrinks V by r^2 at least, and the slack 1 - r^2
  // (not only 1 / lambda_max(P), as with A' P A - P = -I) is what the change of P may use.
  // r halfway between the largest frozen spectral radius and 1.
  struct Point {
    double w1, w2;
    Matrix a;
  };
  std::vector<Point> grid;
  double largest = 0.0;
  for (int i = 0; i < points; ++i)
    for (int j = 0; j < (k == 1 ? 1 : points - i); ++j) {
      const double w1 = double(i) / (points - 1), w2 = k == 1 ? 0.0 : double(j) / (points - 1);
      grid.push_back(Point{w1, w2, blend(w1, w2)});
      largest = std::max(largest, spectral_radius(grid.back().a));
      if (!(largest < 1.0)) return 0.0;
    }
  const double r = 0.5 * (1.0 + largest);
  auto lyapunov = [&](const Matrix& a) { return lyapunov_sum(a / r, eye); };
  std::vector<Eigen::LLT<Matrix>> chol;
  for (const Point& pt : grid) chol.emplace_back(lyapunov(pt.a));
  // V = x' P(w) x decreases from w to every w' with |w'_j - w_j| <= weights_j delta (checked at
  // the ends and middles of that box): lambda_max(P(w)^-1 A' P(w') A) < 1.
  auto decreases = [&](double delta) {
    for (std::size_t i = 0; i < grid.size(); ++i)
      for (double f1 : {-1.0, -0.5, 0.5, 1.0})
        for (double f2 : {-1.0, 0.0, 1.0}) {
          if (k == 1 && f2 != 0.0) continue;
          const Point& pt = grid[i];
          const double v1 = std::clamp(pt.w1 + f1 * weights[0] * delta, 0.0, 1.0);
          const double v2 = k == 1 ? 0.0 : std::clamp(pt.w2 + f2 * weights[1] * delta, 0.0, 1.0 - v1);
          const Matrix next = blend(v1, v2);
          if (!(spectral_radius(next) < 1.0)) return false;
          const Matrix l = chol[i].matrixL();
          const Matrix m = l.triangularView<Eigen::Lower>().solve(pt.a.transpose() * lyapunov(next) * pt.a);
          const Matrix g = l.triangularView<Eigen::Lower>().solve(m.transpose());  // L^-1 A'P'A L^-T
          if (!(Eigen::SelfAdjointEigenSolver<Matrix>(0.5 * (g + g.transpose()), Eigen::EigenvaluesOnly)
                    .eigenvalues()
                    .maxCoeff() < 1.0))
            return false;
        }
    return true;
  };
  if (decreases(1.0)) return 1.0;
  // Bisection on log(delta) in [1e-6, 1] to a factor of 1.25 (6 steps: start-up time), then
  // half of it: a margin for the blends between the grid points and the box's corners not
  // checked.
  double lo = 1e-6, hi = 1.0;
  if (!decreases(lo)) return 0.0;
  for (int it = 0; it < 6; ++it) {
    const double mid = std::sqrt(lo * hi);
    (decreases(mid) ? lo : hi) = mid;
  }
  return 0.5 * lo;
}

BlendStability certify_blend(const std::vector<Matrix>& vertices, const CertificateOptions& options) {
  if (auto e = options.validate()) throw DesignError("certificate: " + *e);
  if (vertices.size() != 2 && vertices.size() != 3)
    throw DesignError("certificate: a blend has 2 or 3 closed loops, got " + std::to_string(vertices.size()));
  return certify_blend_with(vertices, options, nullptr);
}

AlphaCertificate certify_alpha_pair(const Matrix& a0, const Matrix& a1, int grid_points,
                                    const CertificateOptions& options) {
  AlphaCertificate c;
  c.norms0 = induced_norms(a0);
  c.norms1 = induced_norms(a1);
  c.radius0 = spectral_radius(a0);
  c.radius1 = spectral_radius(a1);
  const std::pair<const char*, std::pair<double, double>> plain[] = {
      {"1", {c.norms0.one, c.norms1.one}}, {"2", {c.norms0.two, c.norms1.two}}, {"inf", {c.norms0.inf, c.norms1.inf}}};
  for (const auto& [name, v] : plain)
    if (v.first < 1.0 && v.second < 1.0) {
      c.certified_plain = true;
      c.plain_norm = name;
      break;
    }
  std::vector<double> weighted;
  if (best_weighted_norm({a0, a1}, weighted) < INFINITY) {
    c.weighted_norm0 = weighted[0];
    c.weighted_norm1 = weighted[1];
    c.certified_weighted = std::max(weighted[0], weighted[1]) < 1.0;
  }
  bool segment_done = true;
  try {
    c.segment = frozen_segment_test(a0, a1);
  } catch (const DesignError&) {
    segment_done = false;  // certify_blend_with says why
  }
  c.stability = certify_blend_with({a0, a1}, options, segment_done ? &c.segment : nullptr);
  for (int i = 0; i < grid_points; ++i) {
    const double alpha = grid_points > 1 ? double(i) / double(grid_points - 1) : 0.0;
    c.alpha_grid.push_back(alpha);
    c.radius_grid.push_back(spectral_radius((1.0 - alpha) * a0 + alpha * a1));
  }
  return c;
}

Matrix design_closed_loop(const ArmarkovModel& model, const ControllerDesign& design) {
  const DualModelStateSpace ss = dual_model_state_space(model);
  const Matrix k_obs = deadbeat_observer_gain(model, ss);
  const Realization p = minimal_realization(model);
  return closed_loop_matrix(p, ss, k_obs, state_feedback(design, ss).k_state.topRows(ss.nu));
}

AlphaCertificate certify_alpha_pair(const ArmarkovModel& model, const ControllerDesign& c0, const ControllerDesign& c1,
                                    int grid_points) {
  return certify_alpha_pair(design_closed_loop(model, c0), design_closed_loop(model, c1), grid_points);
}

}  // namespace armpc
