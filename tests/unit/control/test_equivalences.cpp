// ARM-MPC equivalences, each against an independent computation written here:
// GPC by Diophantine equations (mu = 1), textbook DMC (mu = N2 + 1, n = 0), the chapter-6
// incremental predictor (C = 1), the separated disturbance predictor's F_i (7.5), the
// state-space form (chapter 8) and the recursive control-horizon extension (Lemma 8.1).
#include <gtest/gtest.h>

#include <random>

#include "core/control/horizon_extension.hpp"
#include "core/control/loop_controller.hpp"
#include "core/control/state_space.hpp"
#include "core/sim/plant.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {
using Poly = std::vector<double>;

using armpc::test::thesis_plant;

Poly mul(const Poly& a, const Poly& b) {
  Poly c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}

// Plant excitation: the thesis plant with coloured noise and setpoint changes, so that every
// predictor sees rich data. Returns y(k) sequence driven by `controller(k, y) -> u(k)`.
struct NoisyPlant {
  sim::TransferFunctionPlant plant;
  explicit NoisyPlant(unsigned seed)
      : plant(thesis_plant(), {{sim::DisturbanceShape::step, 0, 40, 0.3, 1}}, {{0, 1e-3, {1.0, -0.5}, {1.0, -0.9}}},
              seed) {
    plant.reset(Vector::Zero(1));
  }
};

double setpoint_at(long k) { return k < 5 ? 0.0 : (k < 60 ? 1.0 : -0.5); }

// 120 samples of `loop` on the noisy plant (`seed`), each first move against the textbook law
// du = K (r - f), f the textbook free response `free_response(k, y(0..k), du(0..k-1))` over N2:
// the largest difference.
template <class FreeResponse>
double largest_difference_from_textbook(LoopController& loop, unsigned seed, const Matrix& gain,
                                        FreeResponse&& free_response) {
  NoisyPlant p(seed);
  std::vector<double> ys, dus;
  double max_diff = 0.0;
  for (long k = 0; k < 120; ++k) {
    ys.push_back(p.plant.measure()(0));
    const Vector r = Vector::Constant(1, setpoint_at(k));
    const LoopMove& mv = loop.step(p.plant.measure(), p.plant.applied_input(), r, 0.0);
    const Vector free = free_response(k, ys, dus);
    const Vector du = gain * (Vector::Constant(free.size(), r(0)) - free);
    max_diff = std::max(max_diff, std::abs(du(0) - mv.du(0)));
    dus.push_back(mv.du(0));
    p.plant.apply(mv.u);
  }
  return max_diff;
}
}  // namespace

// ---------------------------------------------------------------- GPC (mu = 1)
TEST(Equivalence, MuOneEqualsDiophantineGpc) {
  const int n2 = 8, m = 3;
  const double lambda = 0.1;
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), 1, 3);
  LoopController loop(LoopDesign{model, {armpc::test::controller_tuning("C0", n2, m, 1, lambda)}, {}, {}});

  // Independent GPC: A y = B u + e / Delta, A~ = A Delta, 1 = E_j A~ + z^-j F_j, G_j = E_j B'.
  const Poly a = {1.0, model.ar_blocks[0](0, 0), model.ar_blocks[1](0, 0), model.ar_blocks[2](0, 0)};
  const Poly bp = {model.input_blocks[0](0, 0), model.input_blocks[1](0, 0),
                   model.input_blocks[2](0, 0)};  // B = z^-1 B'
  const Poly at = mul(a, {1.0, -1.0});
  std::vector<Poly> e(n2 + 1), f(n2 + 1), g(n2 + 1);
  for (int j = 1; j <= n2; ++j) {
    e[j].assign(j, 0.0);  // first j terms of 1/A~
    for (int i = 0; i < j; ++i) {
      double v = i == 0 ? 1.0 : 0.0;
      for (int l = 1; l <= i && l < int(at.size()); ++l) v -= at[l] * e[j][i - l];
      e[j][i] = v;
    }
    const Poly ea = mul(e[j], at);  // 1 - z^-j F_j
    f[j].assign(ea.size() > std::size_t(j) ? ea.size() - j : 1, 0.0);
    for (std::size_t i = j; i < ea.size(); ++i) f[j][i - j] = -ea[i];
    g[j] = mul(e[j], bp);
  }
  Matrix gm = Matrix::Zero(n2, m);  // s_{i-l+1} = g_i[i-l]
  for (int i = 1; i <= n2; ++i)
    for (int l = 1; l <= std::min(i, m); ++l) gm(i - 1, l - 1) = g[i][i - l];
  const Matrix kgpc = (gm.transpose() * gm + lambda * Matrix::Identity(m, m)).ldlt().solve(gm.transpose());

  // f_j = F_j y(k) + (G_j - its first j terms) du(k-1 ...), y(0..k) and du(0..k-1) known.
  auto gpc_free = [&](long k, const std::vector<double>& ys, const std::vector<double>& dus) {
    auto yat = [&](long tt) { return tt >= 0 ? ys[tt] : 0.0; };
    auto duat = [&](long tt) { return tt >= 0 && tt < long(dus.size()) ? dus[tt] : 0.0; };
    Vector free(n2);
    for (int j = 1; j <= n2; ++j) {
      double v = 0.0;
      for (std::size_t i = 0; i < f[j].size(); ++i) v += f[j][i] * yat(k - long(i));
      for (std::size_t i = j; i < g[j].size(); ++i) v += g[j][i] * duat(k + j - 1 - long(i));
      free(j - 1) = v;
    }
    return free;
  };
  EXPECT_LT(largest_difference_from_textbook(loop, 11, kgpc, gpc_free), 1e-9);
}

// ---------------------------------------------------------------- DMC (mu = N2 + 1, n = 0)
TEST(Equivalence, MuN2PlusOneNoResidualEqualsTextbookDmc) {
  const int n2 = 12, m = 2;
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), n2 + 1, 3);
  ArmarkovModel fir = model;  // truncate the residual: n = 0 (FIR of N2 coefficients)
  fir.ar_blocks.clear();
  fir.input_blocks.clear();
  LoopController loop(LoopDesign{fir, {armpc::test::controller_tuning("C0", n2, m, 1, 0.05)}, {}, {}});

  // Textbook DMC: S_j from the FIR, f_i = y(k) + sum_{j=1}^{N-1} (S_{i+j} - S_j) du(k-j), S_j = S_N beyond N.
  std::vector<double> s(3 * n2 + 2, 0.0);
  for (int j = 1; j < int(s.size()); ++j) s[j] = s[j - 1] + (j <= n2 ? fir.markov_blocks[j](0, 0) : 0.0);
  Matrix gm = Matrix::Zero(n2, m);
  for (int i = 1; i <= n2; ++i)
    for (int l = 1; l <= std::min(i, m); ++l) gm(i - 1, l - 1) = s[i - l + 1];
  const Matrix kdmc = (gm.transpose() * gm + 0.05 * Matrix::Identity(m, m)).ldlt().solve(gm.transpose());

  auto dmc_free = [&](long k, const std::vector<double>& ys, const std::vector<double>& dus) {
    Vector free(n2);
    for (int i = 1; i <= n2; ++i) {
      double v = ys[k];
      for (int j = 1; j < n2; ++j) {
        const long t_ = k - j;
        if (t_ >= 0) v += (s[i + j] - s[j]) * dus[t_];
      }
      free(i - 1) = v;
    }
    return free;
  };
  EXPECT_LT(largest_difference_from_textbook(loop, 12, kdmc, dmc_free), 1e-9);
}

// ---------------------------------------------------------------- chapter 6 vs chapter 7
TEST(Equivalence, ObserverPolynomialOneReducesToChapterSixPredictor) {
  for (int mu : {2, 5, 10}) {
    const int n2 = 15;  // N2 > mu: the predictor also runs on predicted outputs
    const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), mu, 3);
    ControllerTuning t;
    t.prediction_horizon = n2;
    LoopHistory hist(model, 0);
    FreeResponsePredictor pred(model, t);
    hist.reset(Vector::Zero(1), Vector::Zero(1));
    pred.reset(hist);
    std::mt19937 rng(mu);
    std::normal_distribution<double> nd(0.0, 1.0);
    std::vector<double> ys, us;  // y(0..k), u(0..k-1)
    double max_diff = 0.0;
    for (int k = 0; k < 60; ++k) {
      const double y = k == 0 ? 0.0 : 0.7 * ys.back() + 0.3 * nd(rng);
      const double u_prev = us.empty() ? 0.0 : us.back();
      ys.push_back(y);
      hist.push(Vector::Constant(1, y), Vector::Constant(1, u_prev));
      pred.update(hist);
      Vector f(n2), yinf(1);
      pred.predict(hist, f, yinf);
      // (6.12): y(k+i) = y(k+i-1) - sum a_j dy(k+i-lag_j) + sum_{l>=1} h_l du(k+i-l) + sum b_j du(k+i-lag_j).
      std::vector<double> traj(ys.begin(), ys.end());
      auto yv = [&](long t_) { return t_ >= 0 ? traj[t_] : 0.0; };
      auto du = [&](long t_) {  // measured past moves, future zero
        if (t_ >= k || t_ < 0) return 0.0;
        return us[t_] - (t_ >= 1 ? us[t_ - 1] : 0.0);
      };
      for (int i = 1; i <= n2; ++i) {
        const long t_ = k + i;
        double v = yv(t_ - 1);
        for (int j = 1; j <= model.n(); ++j) {
          const int lag = model.output_lag(j);
          v -= model.ar_blocks[j - 1](0, 0) * (yv(t_ - lag) - yv(t_ - lag - 1));
          v += model.input_blocks[j - 1](0, 0) * du(t_ - lag);
        }
        for (int l = 1; l < mu; ++l) v += model.markov_blocks[l](0, 0) * du(t_ - l);
        traj.push_back(v);
        max_diff = std::max(max_diff, std::abs(v - f(i - 1)));
      }
      us.push_back(nd(rng));
    }
    EXPECT_LT(max_diff, 1e-9) << "mu " << mu;
  }
}

TEST(Equivalence, SeparatedDisturbancePredictorMatchesDiophantineSplitOfCOverDelta) {
  // C/Delta = E_i + z^-i F_i/Delta (7.5): with the plant part removed (model y = 0 for all u),
  // the prediction equals F_i x^f(k) with x^f = x / C, x = y.
  ArmarkovModel zero;
  zero.markov_blocks = {Matrix::Zero(1, 1), Matrix::Zero(1, 1)};
  const Poly c = {1.0, -0.8, 0.15};
  ControllerTuning t;
  t.prediction_horizon = 6;
  t.observer_polynomial = {c};
  LoopHistory hist(zero, 0);
  FreeResponsePredictor pred(zero, t);
  hist.reset(Vector::Zero(1), Vector::Zero(1));
  pred.reset(hist);
  std::vector<double> xs, xf;
  std::mt19937 rng(3);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int k = 0; k < 30; ++k) {
    const double x = nd(rng);
    xs.push_back(x);
    const double xfk = x - c[1] * (k >= 1 ? xf[k - 1] : 0.0) - c[2] * (k >= 2 ? xf[k - 2] : 0.0);
    xf.push_back(xfk);
    hist.push(Vector::Constant(1, x), Vector::Zero(1));
    pred.update(hist);
    Vector f(6), yinf(1);
    pred.predict(hist, f, yinf);
    // F_i by long division of C/Delta: coefficients q_t of C/Delta, F_i/Delta = sum_t q_{i+t} z^-t.
    for (int i = 1; i <= 6; ++i) {
      std::vector<double> q(i + 4, 0.0);
      for (int s_ = 0; s_ < int(q.size()); ++s_) q[s_] = (s_ >= 1 ? q[s_ - 1] : 0.0) + (s_ < 3 ? c[s_] : 0.0);
      Poly fi(3, 0.0);  // F_i = (1 - z^-1) sum_t q_{i+t} z^-t, truncated where C ends
      fi[0] = q[i];
      fi[1] = q[i + 1] - q[i];
      fi[2] = q[i + 2] - q[i + 1];
      double expect = 0.0;
      for (int l = 0; l < 3; ++l) expect += fi[l] * (k - l >= 0 ? xf[k - l] : 0.0);
      EXPECT_NEAR(f(i - 1), expect, 1e-12) << "k " << k << " i " << i;
    }
  }
}

// ---------------------------------------------------------------- state space (chapter 8)
TEST(Equivalence, StateSpaceWithDeadbeatObserverEqualsInputOutputForm) {
  for (double gamma : {0.0, 2.0}) {
    for (int mu : {1, 4, 10}) {
      const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), mu, 3);
      ControllerTuning t;
      t.prediction_horizon = 10;
      t.control_horizon = 2;
      t.move_weight = Vector::Constant(1, 0.01);
      t.steady_state_weight = gamma;
      LoopController loop(LoopDesign{model, {t}, {}, {}});
      const ControllerDesign design(model, t);
      const DualModelStateSpace ss = dual_model_state_space(model);
      StateSpaceController sc(design, ss, deadbeat_observer_gain(model, ss));
      sc.reset(Vector::Zero(1));
      NoisyPlant p1(21), p2(21);  // same seed: identical noise
      double max_diff = 0.0;
      for (long k = 0; k < 150; ++k) {
        const Vector r = Vector::Constant(1, setpoint_at(k));
        const LoopMove& mv = loop.step(p1.plant.measure(), p1.plant.applied_input(), r, 0.0);
        const Vector du = sc.step(p2.plant.measure(), r);
        max_diff = std::max(max_diff, std::abs(p1.plant.measure()(0) - p2.plant.measure()(0)));
        p1.plant.apply(mv.u);
        p2.plant.apply(p2.plant.applied_input() + du);
      }
      EXPECT_LT(max_diff, 1e-9) << "mu " << mu << " gamma " << gamma;
    }
  }
}

TEST(Observer, DeadbeatIsNilpotentAndKalmanSatisfiesRiccati) {
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), 10, 3);
  const DualModelStateSpace ss = dual_model_state_space(model);
  const Matrix k = deadbeat_observer_gain(model, ss);
  const Eigen::Index n = ss.phi.rows();
  const Matrix err = (Matrix::Identity(n, n) - k * ss.h) * ss.phi;  // (I - K H) Phi (8.40)
  Matrix p = Matrix::Identity(n, n);
  for (Eigen::Index i = 0; i < n; ++i) p = err * p;
  EXPECT_LT(p.cwiseAbs().maxCoeff(), 1e-9);  // finite memory: (I - KH)Phi nilpotent
  // Kalman with step-like disturbances entering along the deadbeat direction plus small
  // state noise: Riccati residual and a stable estimator.
  const Matrix r1 = k * k.transpose() + 1e-4 * Matrix::Identity(n, n);
  const Matrix r2 = Matrix::Constant(1, 1, 0.1);
  const RiccatiSolution sol = solve_filter_riccati(ss.phi, ss.h, r1, r2);
  ASSERT_TRUE(sol.converged);
  EXPECT_LE(filter_riccati_residual(ss.phi, ss.h, r1, r2, sol.p), 1e-9 * std::max(1.0, sol.p.cwiseAbs().maxCoeff()));
  const Matrix kk = kalman_observer_gain(ss, r1, r2);
  const Matrix kerr = (Matrix::Identity(n, n) - kk * ss.h) * ss.phi;
  EXPECT_LT(kerr.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
  // As measurement noise vanishes with disturbances only along K, the Kalman gain tends to the
  // deadbeat gain.
  const Matrix kk0 = kalman_observer_gain(ss, k * k.transpose(), Matrix::Constant(1, 1, 1e-10));
  EXPECT_LT((kk0 - k).cwiseAbs().maxCoeff(), 1e-4);
}

// ---------------------------------------------------------------- Lemma 8.1, 11.20-11.28
TEST(HorizonExtension, RecursiveEqualsDirectSolve) {
  std::mt19937 rng(5);
  std::normal_distribution<double> nd(0.0, 1.0);
  const TransferMatrix p2 = armpc::test::wood_berry();
  for (const TransferMatrix& tm : {thesis_plant(), p2}) {
    const ArmarkovModel model = armarkov_from_transfer_matrix(tm, 10, minimum_residual_order(tm));
    for (int m : {1, 2, 3})
      for (int extra : {1, 2, 4}) {
        ControllerTuning t;
        t.prediction_horizon = 12;
        t.control_horizon = m;
        t.move_weight = Vector::Constant(tm.nu, 0.3);
        t.output_weight = Vector::LinSpaced(tm.ny, 1.0, 2.0);
        t.steady_state_weight = 0.5;
        const ControllerDesign base(model, t);
        ControllerTuning t2 = t;
        t2.control_horizon = m + extra;
        const ControllerDesign direct(model, t2);
        HorizonExtension ext(base, model, extra);
        for (int trial = 0; trial < 5; ++trial) {
          const Vector e = Vector::NullaryExpr(12 * tm.ny, [&] { return nd(rng); });
          const Vector einf = Vector::Zero(tm.ny);  // the extension keeps gamma_inf on move 1 only
          Vector u0(base.moves_size()), u1(direct.moves_size()), ux(direct.moves_size());
          base.unconstrained_moves(e, einf, u0);
          direct.unconstrained_moves(e, einf, u1);
          ext.extend(u0, e, ux);
          EXPECT_LT((ux - u1).cwiseAbs().maxCoeff(), 1e-10 * std::max(1.0, u1.cwiseAbs().maxCoeff()));
        }
      }
  }
}

// A loop whose second (and third) controller differs from the first only in M derives it by the
// extension: its gains, Hessian and moves equal the direct design's, with and without limits.
TEST(HorizonExtension, TheLoopDerivesALongerHorizonAndItEqualsTheDirectDesign) {
  const TransferMatrix p2 = armpc::test::wood_berry();
  std::mt19937 rng(11);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (const TransferMatrix& tm : {thesis_plant(), p2}) {
    LoopDesign design;
    design.model = armarkov_from_transfer_matrix(tm, 10, minimum_residual_order(tm));
    ControllerTuning t;
    t.id = "short";
    t.prediction_horizon = 12;
    t.control_horizon = 1;
    t.move_weight = Vector::Constant(tm.nu, 0.3);
    t.output_weight = Vector::LinSpaced(tm.ny, 1.0, 2.0);
    t.steady_state_weight = 0.5;
    t.steady_state_weight_2 = 0.2;
    ControllerTuning longer = t, longest = t, other = t;
    longer.id = "longer";
    longer.control_horizon = 3;
    longest.id = "longest";
    longest.control_horizon = 5;
    other.move_weight *= 2.0;  // differs in a weight: designed directly
    design.controllers = {t, longer, longest};
    for (const bool limited : {false, true}) {
      design.limits = MoveLimits::unlimited(tm.nu);
      if (limited) design.limits.du_max = Vector::Constant(tm.nu, 0.05);
      LoopController loop(design);
      EXPECT_FALSE(loop.controller(0).derived_by_extension());
      for (std::size_t i : {1u, 2u}) {
        const ControllerDesign& derived = loop.controller(i);
        ASSERT_TRUE(derived.derived_by_extension()) << i;
        const ControllerDesign direct(design.model, design.controllers[i]);
        const double scale = std::max(1.0, direct.gain_error().cwiseAbs().maxCoeff());
        EXPECT_LT((derived.gain_error() - direct.gain_error()).cwiseAbs().maxCoeff(), 1e-10 * scale) << i;
        EXPECT_LT((derived.gain_steady_state() - direct.gain_steady_state()).cwiseAbs().maxCoeff(),
                  1e-10 * std::max(1.0, direct.gain_steady_state().cwiseAbs().maxCoeff()))
            << i;
        EXPECT_EQ(derived.hessian(), direct.hessian()) << i;
      }
      // Every controller's moves against a loop of the direct designs: the same controllers
      // longest first, where none extends an earlier one.
      LoopDesign direct_design = design;
      direct_design.controllers = {longest, longer, t};
      LoopController reference(direct_design);
      for (std::size_t i = 0; i < 3; ++i) ASSERT_FALSE(reference.controller(i).derived_by_extension()) << i;
      const Vector y0 = Vector::Zero(tm.ny), u0 = Vector::Zero(tm.nu);
      loop.reset(y0, u0);
      reference.reset(y0, u0);
      Vector u = u0;
      for (int k = 0; k < 20; ++k) {
        const Vector y = Vector::NullaryExpr(tm.ny, [&] { return 0.1 * nd(rng); });
        const Vector r = Vector::Constant(tm.ny, 1.0);
        const LoopMove& a = loop.step(y, u, r, 0.5);
        const LoopMove& b = reference.step(y, u, r, 0.5);
        for (std::size_t i = 0; i < 3; ++i)
          EXPECT_LT((a.controller_moves[i] - b.controller_moves[2 - i]).cwiseAbs().maxCoeff(), 1e-9)
              << "k " << k << " controller " << i << (limited ? " limited" : "");
        u = a.u;
      }
    }
    // Weights that differ are not a horizon extension.
    EXPECT_FALSE(extends_horizon_of(other, t, tm.ny, tm.nu));
    EXPECT_FALSE(extends_horizon_of(t, longer, tm.ny, tm.nu));  // shorter
    EXPECT_TRUE(extends_horizon_of(longer, t, tm.ny, tm.nu));
    EXPECT_THROW(ControllerDesign(ControllerDesign(design.model, t), design.model, other), DesignError);
  }
}
