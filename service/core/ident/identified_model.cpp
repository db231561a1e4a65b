#include "core/ident/identified_model.hpp"

#include <cmath>
#include <set>

namespace armpc::ident {

namespace {
std::vector<std::string> names_or_default(const std::vector<std::string>& given, int count, const std::string& prefix,
                                          const std::string& what) {
  if (given.empty()) {
    std::vector<std::string> out;
    for (int i = 0; i < count; ++i) out.push_back(prefix + std::to_string(i + 1));
    return out;
  }
  if (static_cast<int>(given.size()) != count)
    throw DesignError("identified model: " + std::to_string(given.size()) + " " + what + " names for " +
                      std::to_string(count) + " " + what + "s");
  return given;
}

Vector scale_or_ones(const Scaling& s, int count, const std::string& what) {
  if (s.scale.size() == 0) return Vector::Ones(count);
  if (s.scale.size() != count)
    throw DesignError("identified model: " + what + " scaling has " + std::to_string(s.scale.size()) + " entries for " +
                      std::to_string(count) + " signals");
  return s.scale;
}

Trend trend_or_none(const Trend& t, int count, const std::string& what) {
  if (t.offset.size() == 0) {
    Trend none;
    none.kind = DetrendKind::kNone;
    none.offset = Vector::Zero(count);
    none.slope = Vector::Zero(count);
    return none;
  }
  if (t.offset.size() != count || t.slope.size() != count)
    throw DesignError("identified model: " + what + " trend has the wrong number of signals");
  return t;
}

IdentifiedModel base(const ArmarkovModel& m, const ModelMetadata& meta) {
  IdentifiedModel id;
  id.model = m;
  id.output_names = names_or_default(meta.output_names, m.ny(), "y", "output");
  id.input_names = names_or_default(meta.input_names, m.nu(), "u", "input");
  id.sample_time = meta.sample_time;
  id.input_trend = trend_or_none(meta.input_trend, m.nu(), "input");
  id.output_trend = trend_or_none(meta.output_trend, m.ny(), "output");
  id.input_scale = scale_or_ones(meta.input_scaling, m.nu(), "input");
  id.output_scale = scale_or_ones(meta.output_scaling, m.ny(), "output");
  return id;
}

void fill_from_ls(IdentificationStatistics& s, const LeastSquaresResult& fit) {
  s.mu = fit.layout.mu;
  s.n = fit.layout.n;
  s.type_I = fit.layout.type_I;
  s.include_feedthrough = fit.layout.include_feedthrough;
  s.samples = fit.samples;
  s.loss = fit.loss;
  s.residual_covariance = fit.residual_covariance;
  s.confidence_level = fit.confidence_level;
  s.t_quantile = fit.t_quantile;
  s.markov_standard_errors = fit.markov_standard_errors;
}
}  // namespace

Validation IdentifiedModel::validate() const {
  if (auto e = model.validate()) return e;
  if (static_cast<int>(output_names.size()) != model.ny())
    return std::string("identified model: output name count differs from ny");
  if (static_cast<int>(input_names.size()) != model.nu())
    return std::string("identified model: input name count differs from nu");
  std::set<std::string> seen;
  for (const auto* group : {&output_names, &input_names})
    for (const auto& n : *group) {
      if (n.empty()) return std::string("identified model: empty signal name");
      if (!seen.insert(n).second) return "identified model: signal name '" + n + "' used twice";
    }
  if (!(sample_time > 0.0) || !std::isfinite(sample_time))
    return std::string("identified model: sample_time must be > 0");
  if (input_scale.size() != model.nu() || output_scale.size() != model.ny())
    return std::string("identified model: scale vectors must have nu and ny entries");
  if (!(input_scale.array() > 0.0).all() || !(output_scale.array() > 0.0).all() || !input_scale.allFinite() ||
      !output_scale.allFinite())
    return std::string("identified model: scales must be finite and > 0");
  if (input_trend.offset.size() != model.nu() || output_trend.offset.size() != model.ny())
    return std::string("identified model: trend vectors must have nu and ny entries");
  return std::nullopt;
}

IdentifiedModel make_identified_model(const LeastSquaresResult& fit, const ModelMetadata& meta) {
  IdentifiedModel id = base(fit.model, meta);
  id.statistics.method = "armarkov-ls";
  fill_from_ls(id.statistics, fit);
  if (auto e = id.validate()) throw DesignError(*e);
  return id;
}

IdentifiedModel make_identified_model(const DisturbanceModelResult& fit, const ModelMetadata& meta) {
  IdentifiedModel id = base(fit.model, meta);
  id.statistics.method = "armarkov-ls+C (7.2)";
  if (!fit.output_fits.empty()) fill_from_ls(id.statistics, fit.output_fits.front());
  // Per-output fits: collect the row statistics.
  const int ny = fit.model.ny(), nu = fit.model.nu();
  id.statistics.residual_covariance = fit.innovation_variance.asDiagonal();
  id.statistics.loss = fit.loss_history.empty() ? 0.0 : fit.loss_history.back();
  std::vector<Matrix> se(static_cast<std::size_t>(fit.model.mu()), Matrix::Zero(ny, nu));
  for (int i = 0; i < ny && static_cast<std::size_t>(i) < fit.output_fits.size(); ++i)
    for (int j = 0; j < fit.model.mu(); ++j)
      se[static_cast<std::size_t>(j)].row(i) =
          fit.output_fits[static_cast<std::size_t>(i)].markov_standard_errors[static_cast<std::size_t>(j)].row(0);
  id.statistics.markov_standard_errors = se;
  id.statistics.c_polynomials = fit.c_polynomials;
  if (auto e = id.validate()) throw DesignError(*e);
  return id;
}

void record_fit(IdentifiedModel& id, const FitReport& train, const FitReport& validation) {
  id.statistics.train_prediction_nrmse_percent = train.prediction_nrmse_percent;
  id.statistics.train_simulation_nrmse_percent = train.simulation_nrmse_percent;
  id.statistics.validation_prediction_nrmse_percent = validation.prediction_nrmse_percent;
  id.statistics.validation_simulation_nrmse_percent = validation.simulation_nrmse_percent;
}

ArmarkovModel to_engineering_units(const ArmarkovModel& m, const Vector& sy, const Vector& su) {
  if (auto e = m.validate()) throw DesignError(*e);
  if (sy.size() != m.ny() || su.size() != m.nu())
    throw DesignError("to_engineering_units: scale vectors must have ny and nu entries");
  if (!(sy.array() > 0.0).all() || !(su.array() > 0.0).all())
    throw DesignError("to_engineering_units: scales must be > 0");
  ArmarkovModel out = m;
  const auto Sy = sy.asDiagonal();
  const Vector sy_inv = sy.cwiseInverse(), su_inv = su.cwiseInverse();
  for (auto& h : out.markov_blocks) h = Sy * h * su_inv.asDiagonal();
  for (auto& a : out.ar_blocks) a = Sy * a * sy_inv.asDiagonal();
  for (auto& b : out.input_blocks) b = Sy * b * su_inv.asDiagonal();
  return out;
}

}  // namespace armpc::ident
