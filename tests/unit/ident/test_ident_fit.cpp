// Fit / validation metrics, detrending, scaling, the split, and the IdentifiedModel struct.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/ident/data.hpp"
#include "core/ident/fit.hpp"
#include "core/ident/identified_model.hpp"
#include "core/ident/least_squares.hpp"
#include "unit/ident/ident_test_support.hpp"

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

TEST(IdentFit, DetrendAndScalingAreUndone) {
  Matrix x(2, 100);
  for (Eigen::Index k = 0; k < 100; ++k) {
    x(0, k) = 3.0 + 0.02 * static_cast<double>(k) + std::sin(0.3 * static_cast<double>(k));
    x(1, k) = -1.0 + std::cos(0.1 * static_cast<double>(k));
  }
  const Detrended lin = detrend(x, DetrendKind::kLinear);
  EXPECT_LT(std::abs(lin.signals.row(0).mean()), 1e-12);
  EXPECT_LE((lin.trend.restore(lin.signals) - x).cwiseAbs().maxCoeff(), 1e-12);
  // The removed line of a pure line is the line itself.
  Matrix line(1, 50);
  for (Eigen::Index k = 0; k < 50; ++k) line(0, k) = 2.0 - 0.5 * static_cast<double>(k);
  const Detrended l2 = detrend(line, DetrendKind::kLinear);
  EXPECT_NEAR(l2.trend.offset(0), 2.0, 1e-12);
  EXPECT_NEAR(l2.trend.slope(0), -0.5, 1e-12);
  EXPECT_LE(l2.signals.cwiseAbs().maxCoeff(), 1e-12);
  const Detrended mean = detrend(x, DetrendKind::kMean);
  EXPECT_NEAR(mean.trend.offset(1), x.row(1).mean(), 1e-14);
  EXPECT_EQ(mean.trend.slope(1), 0.0);
  const Scaling s = unit_variance_scaling(lin.signals);
  const Matrix scaled = s.apply(lin.signals);
  EXPECT_LE((s.restore(scaled) - lin.signals).cwiseAbs().maxCoeff(), 1e-12);
  const double m0 = scaled.row(0).mean();
  EXPECT_NEAR(std::sqrt((scaled.row(0).array() - m0).square().sum() / 99.0), 1.0, 1e-12);
  // A trend fitted on training data continues over the validation samples.
  EXPECT_NEAR(lin.trend.values(150, 1)(0, 0), lin.trend.offset(0) + 150 * lin.trend.slope(0), 1e-12);
}

TEST(IdentFit, SplitAndErrors) {
  const Matrix u = prbs(1, 100, 1), y = u;
  const DataSplit d = split_train_validation(y, u, 0.6);
  EXPECT_EQ(d.split, 60);
  EXPECT_EQ(d.train_outputs.cols(), 60);
  EXPECT_EQ(d.validation_inputs.cols(), 40);
  EXPECT_THROW((void)split_train_validation(y, u, 1.0), DesignError);
  EXPECT_THROW((void)split_train_validation(y, u.leftCols(99), 0.5), DesignError);
  Matrix bad = y;
  bad(0, 7) = std::numeric_limits<double>::infinity();
  try {
    (void)detrend(bad, DetrendKind::kMean);
    FAIL();
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("sample 7"), std::string::npos) << e.what();
  }
  try {
    check_data(y, bad, 1, {"level"}, {"steam valve"});
    FAIL();
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("input steam valve is +Inf at sample 7"), std::string::npos) << e.what();
  }
}

TEST(IdentFit, HeldOutPredictionAndSimulationNrmse) {
  // Plant (2.38) with small white output noise, identified on the first 60 %, scored on the rest.
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  const Eigen::Index N = 2500;
  const Matrix u = prbs(1, N, 181);
  const Matrix y_clean = simulate(tm, u);
  const double sigma = 0.01;
  const Matrix y = y_clean + white_noise(1, N, 182, sigma);
  const DataSplit d = split_train_validation(y, u, 0.6);
  LeastSquaresOptions o;
  o.regressor.mu = 1;
  o.regressor.n = 3;
  const LeastSquaresResult ls = estimate_armarkov(d.train_outputs, d.train_inputs, o);
  const FitReport val = evaluate_fit(ls.model, d.validation_outputs, d.validation_inputs);
  const FitReport train = evaluate_fit(ls.model, d.train_outputs, d.train_inputs);
  std::printf("[ fit ] validation NRMSE: prediction %.2f %%, simulation %.2f %%; train: %.2f %%, %.2f %%\n",
              val.prediction_nrmse_percent(0), val.simulation_nrmse_percent(0), train.prediction_nrmse_percent(0),
              train.simulation_nrmse_percent(0));
  EXPECT_TRUE(val.simulation_finite);
  // Independent bound: the noise alone gives NRMSE = 100 sigma / std(y).
  const auto yv = d.validation_outputs.row(0);
  const double sd = std::sqrt((yv.array() - yv.mean()).square().mean());
  const double noise_floor = 100.0 * sigma / sd;
  EXPECT_LT(val.prediction_nrmse_percent(0), 3.0 * noise_floor);
  EXPECT_GT(val.prediction_nrmse_percent(0), 0.5 * noise_floor);
  // The ARX structure (mu = 1) under output noise is biased, which shows in the free run.
  EXPECT_LT(val.simulation_nrmse_percent(0), 15.0);
  EXPECT_NEAR(val.prediction_fit_percent(0), 100.0 - val.prediction_nrmse_percent(0), 1e-12);
  // The exact model on noise-free data scores (numerically) zero both ways.
  const ArmarkovModel exact = armarkov_from_transfer_matrix(tm, 1, 3);
  const FitReport perfect = evaluate_fit(exact, y_clean, u);
  EXPECT_LT(perfect.prediction_nrmse_percent(0), 1e-9);
  EXPECT_LT(perfect.simulation_nrmse_percent(0), 1e-9);
  // The independent predictor: y^(k) = W phi(k) of the regression rows.
  const Regression reg = build_regression(d.validation_outputs, d.validation_inputs, o.regressor);
  const Matrix yhat = regression_prediction(reg, ls.weights);
  for (Eigen::Index r = 0; r < reg.regressors.rows(); r += 97)
    EXPECT_NEAR(val.prediction(0, reg.first_sample + r), yhat(r, 0), 1e-12);
}

TEST(IdentFit, TypeIModelPredictsThroughTheIntegrator) {
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  const Eigen::Index N = 1500;
  const Matrix u = prbs(1, N, 191);
  Matrix y = simulate(tm, u);
  y.array() += 5.0;  // an offset the differenced model does not see
  LeastSquaresOptions o;
  o.regressor.mu = 1;
  o.regressor.n = 3;
  o.regressor.type_I = true;
  const LeastSquaresResult ls = estimate_armarkov(y, u, o);
  FitOptions fo;
  fo.type_I = true;
  const FitReport rep = evaluate_fit(ls.model, y, u, fo);
  EXPECT_LT(rep.prediction_nrmse_percent(0), 1e-6);
  EXPECT_LT(rep.simulation_nrmse_percent(0), 1e-6);
  EXPECT_TRUE(rep.simulation_finite);
}

TEST(IdentFit, LongFreeRunOfAnArmarkovModelWithUnstableCancellingRootsIsExact) {
  // mu = 2 on (2.38): the exact ARMarkov denominator has a root at |z| = 1.9 that cancels a
  // numerator zero; a 1500-sample free run of the ARMarkov recursion would amplify rounding like
  // 1.9^k, so the free run goes through the minimal realization and stays exact.
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  const Matrix u = prbs(1, 1500, 192);
  const Matrix y = simulate(tm, u);
  const ArmarkovModel exact = armarkov_from_transfer_matrix(tm, 2, 3);
  const FitReport rep = evaluate_fit(exact, y, u);
  EXPECT_LT(rep.prediction_nrmse_percent(0), 1e-9);
  EXPECT_TRUE(rep.simulation_finite);
  EXPECT_LT(rep.simulation_nrmse_percent(0), 1e-6);
  // Over a short horizon the same free run is accurate.
  const FitReport short_run = evaluate_fit(exact, y.leftCols(30), u.leftCols(30));
  EXPECT_LT(short_run.simulation_nrmse_percent(0), 1e-6);
}

TEST(IdentFit, IdentifiedModelCarriesMetadataAndEngineeringUnits) {
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  const Eigen::Index N = 1000;
  const Matrix u_eng = 40.0 + 10.0 * prbs(1, N, 201).array();                // valve %
  const Matrix y_eng = 60.0 + 25.0 * simulate(tm, prbs(1, N, 201)).array();  // deg C
  // The operating point (60 deg C at 40 %) is known: removed as a constant trend.
  Detrended yd, ud;
  yd.trend.kind = ud.trend.kind = DetrendKind::kMean;
  yd.trend.offset = Vector::Constant(1, 60.0);
  yd.trend.slope = Vector::Zero(1);
  ud.trend.offset = Vector::Constant(1, 40.0);
  ud.trend.slope = Vector::Zero(1);
  yd.signals = yd.trend.remove(y_eng);
  ud.signals = ud.trend.remove(u_eng);
  const Scaling ys = unit_variance_scaling(yd.signals), us = unit_variance_scaling(ud.signals);
  LeastSquaresOptions o;
  o.regressor.mu = 4;
  o.regressor.n = 3;
  const LeastSquaresResult ls = estimate_armarkov(ys.apply(yd.signals), us.apply(ud.signals), o);
  ModelMetadata meta;
  meta.output_names = {"tank temperature"};
  meta.input_names = {"steam valve"};
  meta.sample_time = 4.0;
  meta.output_trend = yd.trend;
  meta.input_trend = ud.trend;
  meta.output_scaling = ys;
  meta.input_scaling = us;
  const IdentifiedModel id = make_identified_model(ls, meta);
  EXPECT_FALSE(id.validate());
  EXPECT_EQ(id.statistics.mu, 4);
  EXPECT_EQ(id.statistics.method, "armarkov-ls");
  EXPECT_EQ(id.output_names[0], "tank temperature");
  EXPECT_DOUBLE_EQ(id.sample_time, 4.0);
  // Engineering-unit model: the plant's gain 25 / 10 = 2.5 deg C per % in the first Markov terms.
  const ArmarkovModel eng = to_engineering_units(id.model, id.output_scale, id.input_scale);
  const auto h = thesis_plant_2_38().impulse_response(4);
  for (int k = 1; k < 4; ++k) EXPECT_NEAR(eng.markov_blocks[k](0, 0), 2.5 * h[k], 1e-8) << "h_" << k;
  // Deviation simulation in plant units equals the scaled simulation, unscaled.
  const Matrix sim_scaled = simulate(id.model, us.apply(ud.signals).leftCols(50));
  const Matrix sim_eng = simulate(eng, ud.signals.leftCols(50));
  EXPECT_LE((ys.restore(sim_scaled) - sim_eng).cwiseAbs().maxCoeff(), 1e-9 * sim_eng.cwiseAbs().maxCoeff() + 1e-9);
  // Bad metadata is refused.
  ModelMetadata wrong = meta;
  wrong.input_names = {"a", "b"};
  EXPECT_THROW((void)make_identified_model(ls, wrong), DesignError);
  wrong = meta;
  wrong.sample_time = 0.0;
  EXPECT_THROW((void)make_identified_model(ls, wrong), DesignError);
}
