// armpc analyze CONFIG.yaml [--out DIR]: the closed loop of every controller with the true plant
// (eigenvalues, Lemma 11.1 certificate, robustness bounds 10.41 / 10.52 / Table 10.2), the LQG
// benchmark (10.5) with the controllers' points, and the alpha sweep between controllers 0 and 1
// (Figures 11.5, 11.6); with --steady-state-weights, rho_rb of controller 0 redesigned at each
// gamma_inf (Example 11.2, Table 11.1). rho_rb is printed in two coordinates: the plant's (the
// closed loop with the plant's minimal realization) and the thesis' (10.43, the model as the
// process with the observer error states). With --out, data files, gnuplot scripts and PNG plots
// go to DIR.
#include <cmath>
#include <complex>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include <spdlog/spdlog.h>

#include "config/config_error.hpp"
#include "config/simulation_config.hpp"
#include "core/analysis/design_benchmark.hpp"
#include "core/analysis/loop_analysis.hpp"
#include "gnuplot.hpp"
#include "subcommand.hpp"
#include "table.hpp"

namespace armpc::tool {

namespace {

// A command-line value that cannot be used: exit code 2, like a configuration error.
config::ConfigError usage_error(const std::string& file, const std::string& message) {
  return config::ConfigError(file, 0, "command line", message);
}

struct AnalyzeOptions {
  std::string config;
  std::string out;
  int alpha_points = 11;
  int lqg_points = 17;
  double lambda_min = 1e-5, lambda_max = 1e3;
  analysis::NoiseModel noise;
  std::vector<double> steady_state_weights;  ///< gamma_inf sweep of controller 0 (empty: none)
};

struct ControllerAnalysis {
  std::string id;
  analysis::LoopMatrices loop;
  std::vector<std::complex<double>> eigenvalues;
  std::vector<analysis::RobustnessBound> bounds;  // in the order of kAllMismatches
  std::optional<analysis::LoopVariances> variances;
  std::optional<analysis::CurveDistance> distance;
  std::optional<analysis::SimulatedPerformance> simulated;
};

std::string complex_text(std::complex<double> z) {
  if (std::abs(z.imag()) < 1e-12) return format_value(z.real(), 4);
  return format_value(z.real(), 4) + "±" + format_value(std::abs(z.imag()), 3) + "i";
}

// The largest eigenvalues, a conjugate pair written once.
std::string largest_eigenvalues(const std::vector<std::complex<double>>& ev, std::size_t count) {
  std::string s;
  std::size_t shown = 0;
  for (std::size_t i = 0; i < ev.size() && shown < count; ++i) {
    if (ev[i].imag() < -1e-12) continue;
    s += (shown ? ", " : "") + complex_text(ev[i]);
    ++shown;
  }
  return s;
}

// Runs one script inside dir; the plot title reaches it as ARG1 (gnuplot -c), never as text
// of the script, so no quote or backquote in a description can become a gnuplot command.
void plot_script(const std::filesystem::path& dir, const std::string& script, const std::string& title) {
  if (!clients::run_gnuplot({"gnuplot", "-c", script, title}, dir.string()))
    spdlog::warn("gnuplot failed on {}; the data and script are kept", (dir / script).string());
}

// The plots' data: the LQG curve, the controllers' points, the alpha sweep and the robustness
// margins over frequency, in round-trip digits.
void write_plot_data(const std::filesystem::path& dir, const analysis::LqgCurve& curve,
                     const std::vector<ControllerAnalysis>& ctrl, const std::vector<analysis::AlphaSweepPoint>& sweep) {
  {
    std::ofstream f(dir / "lqg_curve.dat");
    f.precision(17);  // round-trip digits: the data files are compared with other computations
    f << "# lambda var_du var_y (LQG benchmark, 10.5)\n";
    for (const auto& p : curve.points) f << p.weight << ' ' << p.var_du << ' ' << p.var_y << '\n';
  }
  {
    std::ofstream f(dir / "controllers.dat");
    f.precision(17);
    f << "# id var_du var_y\n";
    for (const auto& c : ctrl)
      if (c.variances) f << '"' << c.id << "\" " << c.variances->sum_du() << ' ' << c.variances->sum_y() << '\n';
  }
  {
    std::ofstream f(dir / "alpha_sweep.dat");
    f.precision(17);
    f << "# alpha spectral_radius rho_rb rho_gain var_du var_y J settling rho_rb_thesis\n";
    for (const auto& p : sweep)
      f << p.alpha << ' ' << p.spectral_radius << ' ' << p.rho_rb.rho << ' ' << p.rho_gain.rho << ' '
        << (p.variances ? p.variances->sum_du() : NAN) << ' ' << (p.variances ? p.variances->sum_y() : NAN) << ' '
        << (p.simulated ? p.simulated->cost_j : NAN) << ' '
        << (p.simulated && p.simulated->settling_time ? double(*p.simulated->settling_time) : NAN) << ' '
        << p.rho_rb_thesis.rho << '\n';
  }
  {
    // sigma_min(A_cl - e^{jw} I) (10.41) and the structured margin (10.52) over frequency.
    std::ofstream f(dir / "robustness.dat");
    f.precision(17);
    f << "# w";
    for (const auto& c : ctrl) f << " sigma_min_" << c.id << " general_" << c.id;
    for (const auto& c : ctrl) f << " sigma_min_thesis_" << c.id;  // (10.41) on A_cl (10.43)
    f << '\n';
    std::vector<analysis::MismatchStructure> general;
    for (const auto& c : ctrl) general.push_back(analysis::mismatch_structure(c.loop, analysis::Mismatch::general));
    for (int i = 0; i <= 200; ++i) {
      const double w = 3.14159265358979323846 * i / 200.0;
      f << w;
      for (std::size_t c = 0; c < ctrl.size(); ++c)
        f << ' ' << analysis::unstructured_margin_at(ctrl[c].loop.a_cl, w) << ' '
          << analysis::robustness_margin_at(ctrl[c].loop.a_cl, general[c], w);
      for (const auto& c : ctrl) f << ' ' << analysis::unstructured_margin_at(c.loop.a_cl_thesis, w);
      f << '\n';
    }
  }
}

// The terminal, grid and key of the LQG and robustness plots.
const char* const plot_head =
    "set terminal pngcairo size 900,640 enhanced font 'DejaVu Sans,11'\nset grid\nset key outside right top box "
    "opaque\n";

// lqg.gp: the LQG trade-off curve with the controllers' points and the alpha sweep (10.5).
void write_lqg_script(const std::filesystem::path& dir, const analysis::LqgCurve& curve,
                      const std::vector<analysis::AlphaSweepPoint>& sweep) {
  std::ofstream g(dir / "lqg.gp");
  g << plot_head << "set output 'lqg.png'\n"
    << "set title \"LQG trade-off curve and the controllers' points (10.5)\\n\".ARG1 noenhanced\n"
    << "set logscale xy\nset xlabel 'var(du)  (stationary, under the noise model)'\nset ylabel 'var(y)'\n"
    << "set format x '10^{%L}'\nset format y '%g'\n"
    << "plot 'lqg_curve.dat' using 2:3 with linespoints lw 2 pt 7 ps 0.6 lc rgb '#1f4e99' title 'LQG (lambda "
    << format_value(curve.points.front().weight) << " .. " << format_value(curve.points.back().weight) << ")'";
  if (!sweep.empty())
    g << ", 'alpha_sweep.dat' using 5:6 with linespoints lw 1.5 pt 6 ps 1.0 lc rgb '#d95f02' title 'alpha sweep 0 -> "
         "1'";
  g << ", 'controllers.dat' using 2:3 with points pt 5 ps 1.6 lc rgb '#1b9e77' title 'controllers', '' using 2:3:1 "
       "with labels offset 1.2,0.9 left notitle\n";
}

// robustness.gp: each controller's margins over frequency (10.41, 10.52, 10.43).
void write_robustness_script(const std::filesystem::path& dir, const std::vector<ControllerAnalysis>& ctrl) {
  std::ofstream g(dir / "robustness.gp");
  g << plot_head << "set output 'robustness.png'\n"
    << "set title \"Robustness margin over frequency\\n\".ARG1 noenhanced\n"
    << "set key inside bottom right box opaque\nset xlabel 'w (rad/sample)'\nset ylabel 'margin (log)'\nset logscale "
       "y\nset xrange [0:pi]\nplot ";
  for (std::size_t c = 0; c < ctrl.size(); ++c)
    g << (c ? ", " : "") << "'robustness.dat' using 1:" << 2 + 2 * c << " with lines lw 2 dt 2 lc " << c + 1
      << " title '" << ctrl[c].id << ": sigma_min(A_cl - e^(jw) I)  (10.41)' noenhanced, '' using 1:" << 3 + 2 * c
      << " with lines lw 2 lc " << c + 1 << " title '" << ctrl[c].id << ": 1/sigma_max(M(w) E)  (10.52)' noenhanced"
      << ", '' using 1:" << 2 + 2 * ctrl.size() + c << " with lines lw 1.5 dt 3 lc " << c + 1 << " title '"
      << ctrl[c].id << ": sigma_min, thesis coordinates (10.43)' noenhanced";
  g << "\n";
}

// alpha.gp: robustness, rho_rb and the variances and J over the alpha sweep (Figures 11.5, 11.6).
void write_alpha_script(const std::filesystem::path& dir, const std::vector<ControllerAnalysis>& ctrl) {
  std::ofstream g(dir / "alpha.gp");
  const std::string d = "'alpha_sweep.dat'";
  g << "set terminal pngcairo size 900,900 enhanced font 'DejaVu Sans,11'\nset grid\n"
    << "set output 'alpha.png'\n"
    << "set multiplot layout 3,1 title \"Alpha sweep " << ctrl[0].id << " (alpha = 0) -> " << ctrl[1].id
    << " (alpha = 1)\\n\".ARG1 noenhanced\n"
    << "set key outside right top\nset xrange [0:1]\nset lmargin 12\nset rmargin 30\n"
    << "set ylabel 'robustness'\nplot " << d << " using 1:2 with linespoints lw 2 pt 7 title 'spectral radius', " << d
    << " using 1:4 with linespoints lw 2 pt 5 title 'rho gain (Table 10.2)'\n"
    << "set ylabel 'rho_{rb} (10.41)'\nset logscale y\nplot " << d
    << " using 1:3 with linespoints lw 2 pt 7 lc 3 title 'rho_{rb}'\nunset logscale y\n"
    << "set ylabel 'variance (log)'\nset logscale y\nset xlabel 'alpha'\nset y2label 'J (6.35)'\nset ytics "
       "nomirror\nset y2tics\n"
    << "plot " << d << " using 1:6 with linespoints lw 2 pt 7 title 'var(y)', " << d
    << " using 1:5 with linespoints lw 2 pt 5 title 'var(du)', " << d
    << " using 1:7 axes x1y2 with linespoints lw 2 pt 9 title 'J (simulation)'\nunset multiplot\n";
}

void write_plots(const std::filesystem::path& dir, const std::string& title, const analysis::LqgCurve& curve,
                 const std::vector<ControllerAnalysis>& ctrl, const std::vector<analysis::AlphaSweepPoint>& sweep,
                 std::ostream& out) {
  std::filesystem::create_directories(dir);
  write_plot_data(dir, curve, ctrl, sweep);
  write_lqg_script(dir, curve, sweep);
  write_robustness_script(dir, ctrl);
  std::vector<std::string> pngs{"lqg.png", "robustness.png"};
  if (!sweep.empty()) {
    write_alpha_script(dir, ctrl);
    pngs.push_back("alpha.png");
  }
  for (const char* s : {"lqg.gp", "robustness.gp", "alpha.gp"})
    if (std::filesystem::exists(dir / s)) plot_script(dir, s, title);
  out << "\nPlots in " << dir.string() << ":";
  for (const auto& p : pngs) out << ' ' << p;
  out << " (data *.dat, scripts *.gp)\n";
}

// The pair's certificate (controllers 0 and 1) with its level, in round-trip digits.
void write_certificate(const std::filesystem::path& dir, const AlphaCertificate& cert) {
  std::ofstream f(dir / "certificate.dat");
  f.precision(17);
  f << "# level rho alpha_rate_limit radius0 radius1 weighted_norm0 weighted_norm1 segment_stable\n"
    << to_string(cert.stability.level) << ' ' << cert.stability.rho << ' ' << cert.stability.alpha_rate_limit << ' '
    << cert.radius0 << ' ' << cert.radius1 << ' ' << cert.weighted_norm0 << ' ' << cert.weighted_norm1 << ' '
    << (cert.segment.stable ? 1 : 0) << '\n';
}

// rho_rb in both coordinates with controller 0 redesigned at each gamma_inf (Example 11.2).
void print_steady_state_weight_sweep(const sim::ClosedLoopScenario& s, double cost_input_weight,
                                     const AnalyzeOptions& opt, std::ostream& out) {
  analysis::SteadyStateWeightSweepOptions o;
  o.cost_input_weight = cost_input_weight;
  const auto sweep = analysis::steady_state_weight_sweep(s, opt.steady_state_weights, o);
  out << "\nSteady-state weighting sweep of controller " << s.loop.controllers[0].id
      << " (gamma_inf = gamma_inf2, the rest of its tuning kept; Example 11.2): rho_rb (10.41) in both coordinates\n";
  TextTable t;
  t.columns(
      {"gamma_inf", "spectral radius", "rho_rb plant", "at w", "rho_rb thesis", "at w", "J sim (6.35)", "settling"});
  for (const auto& p : sweep) {
    const auto& sp = p.simulated;
    t.row({format_value(p.gamma_inf, 3), format_value(p.spectral_radius, 5), format_value(p.rho_rb.rho),
           format_value(p.rho_rb.frequency, 3), format_value(p.rho_rb_thesis.rho),
           format_value(p.rho_rb_thesis.frequency, 3), sp ? format_value(sp->cost_j, 5) : "-",
           sp && sp->settling_time ? std::to_string(*sp->settling_time) : "-"});
  }
  t.print(out);
}

// The certificate levels, strongest first: switching (a common quadratic Lyapunov function:
// any alpha(k)), frozen (the exact segment test: every constant alpha), none.
void print_certificate_levels(std::ostream& out, const std::vector<ControllerAnalysis>& ctrl,
                              const std::optional<AlphaCertificate>& cert, double sample_time) {
  out << "Certificate levels (switching: any alpha(k) in [0, 1]; frozen: every constant alpha; none)\n";
  if (!cert) {
    out << "  nothing to certify (one controller)\n";
    return;
  }
  out << "  pair " << ctrl[0].id << " / " << ctrl[1].id << ": " << summary(cert->stability, sample_time) << "\n";
  out << "    exact segment test: "
      << (cert->segment.stable ? std::string("every constant alpha in [0, 1] is stable")
                               : "unstable from alpha = " + format_value(cert->segment.unstable_from, 9))
      << "\n";
  if (ctrl.size() == 3) {
    const BlendStability surface = certify_blend({ctrl[0].loop.a_cl, ctrl[1].loop.a_cl, ctrl[2].loop.a_cl});
    out << "  surface " << ctrl[0].id << " / " << ctrl[1].id << " / " << ctrl[2].id << ": "
        << summary(surface, sample_time) << "\n";
  }
}

// What is analysed, and under which noise model.
void print_header(const config::SimulationConfig& sc, const AnalyzeOptions& opt, std::ostream& out) {
  const sim::ClosedLoopScenario& s = sc.scenario;
  const auto& tunings = s.loop.controllers;
  out << "armpc analyze " << sc.file << "\n";
  if (!sc.description.empty()) out << "  " << sc.description << "\n";
  out << "  plant " << s.plant.ny << "x" << s.plant.nu << ", model mu = " << s.loop.model.mu()
      << ", n = " << s.loop.model.n() << "; " << tunings.size() << " controller(s)";
  if (s.loop.limits.any_finite()) out << "; the loop's limits are ignored by the matrices (unconstrained law)";
  out << "\n  noise model: type-I disturbance d(k+1) = d(k) + w(k), var w = "
      << format_value(opt.noise.disturbance_variance)
      << ", white measurement noise var = " << format_value(opt.noise.measurement_variance) << " (per output)\n";
}

// Each controller's closed loop with the true plant: eigenvalues, robustness bounds, its
// variances and distance to the LQG curve, and (the first two) its simulated performance.
std::vector<ControllerAnalysis> analyze_controllers(const config::SimulationConfig& sc,
                                                    const std::vector<analysis::LoopMatrices>& loops,
                                                    const analysis::LqgCurve& curve, const AnalyzeOptions& opt) {
  const sim::ClosedLoopScenario& s = sc.scenario;
  const auto& tunings = s.loop.controllers;
  const std::vector<analysis::ControllerBenchmark> benchmarks =
      analysis::controller_benchmarks(loops, curve, opt.noise);
  std::vector<ControllerAnalysis> ctrl;
  for (std::size_t i = 0; i < loops.size(); ++i) {
    ControllerAnalysis c{tunings[i].id, loops[i], analysis::closed_loop_eigenvalues(loops[i].a_cl), {}, {}, {}, {}};
    for (analysis::Mismatch m : analysis::kAllMismatches) c.bounds.push_back(analysis::robustness_bound(c.loop, m));
    c.variances = benchmarks[i].variances;
    c.distance = benchmarks[i].distance;
    if (i < 2) c.simulated = analysis::simulated_performance(s, i == 0 ? 0.0 : 1.0, sc.cost_input_weight);
    ctrl.push_back(std::move(c));
  }
  return ctrl;
}

// The closed loops' sizes and their largest eigenvalues.
void print_eigenvalues(const sim::ClosedLoopScenario& s, const std::vector<analysis::LoopMatrices>& loops,
                       const std::vector<ControllerAnalysis>& ctrl, std::ostream& out) {
  out << "\nClosed loop per controller (10.43 with the plant's minimal realization: " << loops[0].np()
      << " plant states + " << loops[0].ss.phi.rows() << " trajectory states + " << s.plant.nu
      << " u(k-1) = " << loops[0].a_cl.rows() << " states; deadbeat observer)\n";
  TextTable te;
  te.column("controller", TextTable::Align::left)
      .column("spectral radius")
      .column("largest eigenvalues", TextTable::Align::left);
  for (const auto& c : ctrl)
    te.row({c.id, format_value(std::abs(c.eigenvalues.front()), 5), largest_eigenvalues(c.eigenvalues, 4)});
  te.print(out);
}

// The induced norms of Lemma 11.1 and the pair's certificate (none with one controller).
std::optional<AlphaCertificate> print_certificate(const std::vector<ControllerAnalysis>& ctrl,
                                                  const AnalyzeOptions& opt, double sample_time, std::ostream& out) {
  out << "\nCertificate (Lemma 11.1): induced norms of each closed-loop matrix (< 1 for all certifies every "
         "alpha(k))\n";
  TextTable tc;
  tc.column("controller", TextTable::Align::left)
      .column("||A||_1")
      .column("||A||_2")
      .column("||A||_inf")
      .column("weighted 2-norm");
  std::optional<AlphaCertificate> cert;
  if (ctrl.size() >= 2) cert = certify_alpha_pair(ctrl[0].loop.a_cl, ctrl[1].loop.a_cl, opt.alpha_points);
  for (std::size_t i = 0; i < ctrl.size(); ++i) {
    const NormSet n = cert && i < 2 ? (i == 0 ? cert->norms0 : cert->norms1) : induced_norms(ctrl[i].loop.a_cl);
    const std::string w = cert && i < 2 ? format_value(i == 0 ? cert->weighted_norm0 : cert->weighted_norm1) : "-";
    tc.row({ctrl[i].id, format_value(n.one), format_value(n.two), format_value(n.inf), w});
  }
  tc.print(out);
  print_certificate_levels(out, ctrl, cert, sample_time);
  return cert;
}

// rho_rb (10.41) in both coordinates and the structured bounds (10.52, Table 10.2).
void print_robustness(const std::vector<analysis::LoopMatrices>& loops, const std::vector<ControllerAnalysis>& ctrl,
                      std::ostream& out) {
  out << "\nRobustness bounds (sufficient; larger is more robust): min over w, at w in rad/sample\n"
      << "  rho_rb (10.41) in two coordinates: plant = the closed loop above (" << loops[0].a_cl.rows()
      << " states, with the plant's minimal realization);\n  thesis = (10.43), the model as the process, state [X; X - "
         "X*] ("
      << loops[0].a_cl_thesis.rows()
      << " states: trajectory and observer error). The structured bounds are in plant coordinates\n";
  TextTable tr;
  tr.column("controller", TextTable::Align::left)
      .column("rho_rb plant")
      .column("at w")
      .column("rho_rb thesis")
      .column("at w")
      .column("general k_c (10.52)")
      .column("slow dA_p")
      .column("fast dB_p")
      .column("gain |dk|");
  for (const auto& c : ctrl) {
    const analysis::RobustnessBound thesis = analysis::robustness_bound(c.loop.a_cl_thesis);
    tr.row({c.id, format_value(c.bounds[0].rho), format_value(c.bounds[0].frequency, 3), format_value(thesis.rho),
            format_value(thesis.frequency, 3), format_value(c.bounds[1].rho), format_value(c.bounds[2].rho),
            format_value(c.bounds[3].rho), format_value(c.bounds[4].rho)});
  }
  tr.print(out);
}

// The controllers' stationary variances against the LQG curve (10.5), and the curve.
void print_lqg_benchmark(const analysis::LqgCurve& curve, const std::vector<ControllerAnalysis>& ctrl,
                         std::ostream& out) {
  out << "\nLQG benchmark (10.5): stationary variances under the noise model (Lyapunov, exact)\n";
  TextTable tl;
  tl.column("controller", TextTable::Align::left)
      .column("var(y)")
      .column("var(du)")
      .column("var(y)/LQG at same var(du)")
      .column("log10 distance")
      .column("J sim (6.35)")
      .column("settling")
      .column("overshoot %");
  for (const auto& c : ctrl) {
    std::vector<std::string> row{c.id};
    if (c.variances) {
      row.push_back(format_value(c.variances->sum_y()));
      row.push_back(format_value(c.variances->sum_du()));
      row.push_back(std::isfinite(c.distance->variance_ratio) ? format_value(c.distance->variance_ratio)
                                                              : "outside curve");
      row.push_back(format_value(c.distance->log_distance, 3));
    } else {
      row.insert(row.end(), {"unstable", "-", "-", "-"});
    }
    row.push_back(c.simulated ? format_value(c.simulated->cost_j, 5) : "-");
    row.push_back(c.simulated && c.simulated->settling_time ? std::to_string(*c.simulated->settling_time) : "-");
    row.push_back(c.simulated ? format_value(c.simulated->overshoot_percent, 3) : "-");
    tl.row(row);
  }
  tl.print(out);
  out << "  LQG curve (designed and evaluated on the plant's realization, Q as controller " << ctrl[0].id << ")\n";
  TextTable tq;
  tq.column("lambda").column("var(y)").column("var(du)");
  for (const auto& p : curve.points) tq.row({format_value(p.weight, 3), format_value(p.var_y), format_value(p.var_du)});
  tq.print(out, "    ");
}

// The alpha sweep between controllers 0 and 1 (Figures 11.5, 11.6); empty with one controller.
std::vector<analysis::AlphaSweepPoint> print_alpha_sweep(const config::SimulationConfig& sc,
                                                         const std::vector<ControllerAnalysis>& ctrl,
                                                         const AnalyzeOptions& opt, std::ostream& out) {
  const sim::ClosedLoopScenario& s = sc.scenario;
  std::vector<analysis::AlphaSweepPoint> sweep;
  if (ctrl.size() >= 2) {
    analysis::AlphaSweepOptions ao;
    ao.points = opt.alpha_points;
    ao.noise = opt.noise;
    ao.cost_input_weight = sc.cost_input_weight;
    sweep = analysis::alpha_sweep(s, ao);
    out << "\nAlpha sweep " << ctrl[0].id << " (alpha = 0) -> " << ctrl[1].id
        << " (alpha = 1); J, settling, overshoot from simulating the file's scenario at that alpha\n";
    TextTable ta;
    ta.columns({"alpha", "spectral radius", "rho_rb plant", "rho_rb thesis", "rho gain", "var(y)", "var(du)", "J sim",
                "settling", "overshoot %"});
    for (const auto& p : sweep) {
      const auto& sp = p.simulated;
      ta.row({format_value(p.alpha, 3), format_value(p.spectral_radius, 5), format_value(p.rho_rb.rho),
              format_value(p.rho_rb_thesis.rho), format_value(p.rho_gain.rho),
              p.variances ? format_value(p.variances->sum_y()) : "unstable",
              p.variances ? format_value(p.variances->sum_du()) : "-", sp ? format_value(sp->cost_j, 5) : "-",
              sp && sp->settling_time ? std::to_string(*sp->settling_time) : "-",
              sp ? format_value(sp->overshoot_percent, 3) : "-"});
    }
    ta.print(out);
  } else {
    out << "\nAlpha sweep: the file has one controller (add a second to sweep alpha)\n";
  }
  return sweep;
}

int analyze(const AnalyzeOptions& opt, std::ostream& out) {
  if (auto e = opt.noise.validate()) throw usage_error(opt.config, *e);
  const config::SimulationConfig sc = config::load_simulation(opt.config);
  const sim::ClosedLoopScenario& s = sc.scenario;
  print_header(sc, opt, out);
  // The file's design, once: a failure is a configuration error at its controllers.
  const std::vector<analysis::LoopMatrices> loops =
      config::designed_at(sc.controllers_source, [&] { return analysis::controller_loops(s); });
  const analysis::LqgCurve curve =
      analysis::lqg_tradeoff_curve(loops[0].plant, loops[0].plant, s.loop.controllers[0].q(s.plant.ny), opt.noise,
                                   {opt.lambda_min, opt.lambda_max, opt.lqg_points});
  const std::vector<ControllerAnalysis> ctrl = analyze_controllers(sc, loops, curve, opt);
  print_eigenvalues(s, loops, ctrl, out);
  const std::optional<AlphaCertificate> cert = print_certificate(ctrl, opt, sc.sample_time, out);
  print_robustness(loops, ctrl, out);
  if (!opt.steady_state_weights.empty()) print_steady_state_weight_sweep(s, sc.cost_input_weight, opt, out);
  print_lqg_benchmark(curve, ctrl, out);
  const std::vector<analysis::AlphaSweepPoint> sweep = print_alpha_sweep(sc, ctrl, opt, out);
  if (!opt.out.empty()) {
    write_plots(opt.out, sc.description.empty() ? sc.file : sc.description, curve, ctrl, sweep, out);
    if (cert) write_certificate(opt.out, *cert);
  }
  return exit_ok;
}

}  // namespace

Subcommand add_analyze_command(CLI::App& app) {
  auto opt = std::make_shared<AnalyzeOptions>();
  CLI::App* cmd = app.add_subcommand(
      "analyze",
      "Closed-loop eigenvalues, certificate, robustness bounds, LQG benchmark and alpha sweep of a simulation file");
  cmd->add_option("config", opt->config, "Simulation file (YAML; docs/configuration.md)")->required();
  cmd->add_option("--out", opt->out, "Write data, gnuplot scripts and PNG plots to this directory");
  cmd->add_option("--alpha-points", opt->alpha_points, "Points of the alpha sweep on [0, 1]")
      ->capture_default_str()
      ->check(CLI::Range(2, 1001));
  cmd->add_option("--lqg-points", opt->lqg_points, "Points of the LQG curve")
      ->capture_default_str()
      ->check(CLI::Range(2, 1001));
  cmd->add_option("--lambda-min", opt->lambda_min, "Smallest LQG input weight")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--lambda-max", opt->lambda_max, "Largest LQG input weight")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--disturbance-variance", opt->noise.disturbance_variance,
                  "var of w in the type-I disturbance d(k+1) = d(k) + w(k)")
      ->capture_default_str();
  cmd->add_option("--measurement-variance", opt->noise.measurement_variance, "var of the white measurement noise")
      ->capture_default_str();
  cmd->add_option("--steady-state-weights", opt->steady_state_weights,
                  "Comma-separated gamma_inf values: rho_rb of controller 0 redesigned at each (Example 11.2)")
      ->delimiter(',')
      ->check(CLI::NonNegativeNumber);
  return {cmd, [opt]() { return analyze(*opt, std::cout); }};
}

}  // namespace armpc::tool
