// bench_qp: the constrained move problem on recorded closed-loop QP sequences (docs/benchmarks.md,
// "solvers"; docs/design.md sections 4 and 7). A plain driver, not Google Benchmark: the figures
// wanted are per-interval distributions (median and p99 over the 1000 intervals of a closed
// loop), not a mean over a tight loop of one problem.
//
// 1. Record. Six 1000-step closed loops, each driven by a LoopController whose chain closes
//    the loop (setpoint steps, disturbances, measurement noise, limits tight enough to bind on
//    roughly half the intervals or more):
//      siso M5, M20   thesis plant 1/((s+1)(3s+1)(5s+1)), Ts 1, mu 10, n 3, N2 10 / 30
//      2x2 M5, M20    Wood-Berry, Ts 1, mu 26, n = minimum_residual_order, N2 30
//      4x4 M10        a 4x4 plant, mu 1, C = each row's common denominator, N2 20 (40 variables)
//      4x4 M10 cycle  the same plant's exact mu 20 form with C = 1: the limit cycle
//    Beside the loop a shadow LoopHistory / FreeResponsePredictor / ControllerDesign fed the
//    same y and u(k-1) rebuilds each interval's q; P is the design's Hessian. The replay of the
//    whole chain must reproduce the loop's own moves (checked: "max |dU - loop|").
// 2. Replay each sequence through each stage alone (a fresh chain with only that stage
//    enabled; clip answers when the stage declines), and the whole chain, timing every
//    solve() call. Ipopt variants (untuned vs tuned, each knob) run in forked children so
//    that a process-wide mallopt of one variant cannot flatter another.
// 3. Floors: the unconstrained Cholesky solve and the bare gain matrix-vector product.
//
// Run: deploy/bench.sh (or build-bench/tests/bench/bench_qp [--quick]).
#include "core/control/controller.hpp"
#include "core/control/loop_controller.hpp"
#include "core/control/predictor.hpp"
#include "core/model/transfer_function.hpp"
#include "core/qp/move_solver_chain.hpp"
#include "core/qp/qp_backends.hpp"
#include "core/sim/closed_loop.hpp"
#include "core/sim/plant.hpp"
#include "support/machine_load.hpp"
#include "support/plant_fixtures.hpp"

#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

using namespace armpc;
namespace qpns = armpc::qp;

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t thread_cpu_ns() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

using armpc::test::load_average;

// ---- recorded sequences ------------------------------------------------------------------

struct Sequence {
  std::string name;
  int nu = 0, M = 0;
  Matrix P;  // Hessian (M nu)^2
  Matrix K;  // unconstrained gain K_e (M nu x N2 ny), for the floor
  std::vector<Vector> q, u_prev, error, loop_dU;
  std::vector<qpns::Stage> loop_stage;
  qpns::MoveProblemDims dims;
  qpns::MoveLimits limits;
  double active_share = 0.0;  // intervals whose unconstrained optimum violates a limit
  double first_move_at_limit = 0.0;
  double u_at_limit = 0.0;
};

struct Scenario {
  std::string name;
  TransferMatrix plant;
  ArmarkovModel model;
  ControllerTuning tuning;
  armpc::MoveLimits limits;
  sim::Schedule<Vector> setpoint;
  std::vector<sim::OutputDisturbance> disturbances;
  std::vector<sim::NoiseSpec> noise;
  long samples = 1000;
};

qpns::MoveSolverOptions capture_options() {
  qpns::MoveSolverOptions o;
  // No mallopt in the recording process: the untuned Ipopt variant must see glibc's defaults.
  o.tune_heap = false;
  return o;
}

Sequence record(const Scenario& sc) {
  const int ny = sc.plant.ny, nu = sc.plant.nu;
  LoopDesign ld;
  ld.model = sc.model;
  ld.controllers = {sc.tuning};
  ld.limits = sc.limits;
  ld.solver = capture_options();
  LoopController loop(ld);
  // Shadow of the loop's controller 0: same model, tuning, inputs -> same q every interval.
  const ArmarkovModel& model = loop.design().model;
  ControllerDesign design(model, sc.tuning);
  LoopHistory hist(model, 0);
  FreeResponsePredictor pred(model, sc.tuning);
  const int n2 = design.n2();
  Vector f = Vector::Zero(n2 * ny), ss = Vector::Zero(ny), E = Vector::Zero(n2 * ny), e_inf(ny);
  Vector q = Vector::Zero(design.moves_size());

  sim::TransferFunctionPlant plant(sc.plant, sc.disturbances, sc.noise, 7);
  const Vector u0 = Vector::Zero(nu);
  plant.reset(u0);
  const Vector y0 = plant.measure();
  loop.reset(y0, u0);
  hist.reset(y0, u0);
  pred.reset(hist);

  Sequence s;
  s.name = sc.name;
  s.nu = nu;
  s.M = design.m();
  s.P = design.hessian();
  s.K = design.gain_error();
  s.dims = qpns::MoveProblemDims{nu, design.m(), 0, 0};
  s.limits.du_min = sc.limits.du_min;
  s.limits.du_max = sc.limits.du_max;
  s.limits.u_min = sc.limits.u_min;
  s.limits.u_max = sc.limits.u_max;
  const Vector zero_r = Vector::Zero(ny);
  long active = 0, first_at = 0, u_at = 0;
  for (long k = 0; k < sc.samples; ++k) {
    const Vector y = plant.measure();
    const Vector up = plant.applied_input();
    const Vector r = sc.setpoint.at(k, zero_r);
    hist.push(y, up);
    pred.update(hist);
    pred.predict(hist, f, ss);
    for (int t = 0; t < n2; ++t) E.segment(t * ny, ny) = r - f.segment(t * ny, ny);
    e_inf = r - ss;
    design.linear_term(E, e_inf, q);
    const LoopMove& mv = loop.step(y, up, r, 0.0);
    s.q.push_back(q);
    s.u_prev.push_back(up);
    s.error.push_back(E);
    s.loop_dU.push_back(mv.controller_moves[0]);
    s.loop_stage.push_back(mv.reports[0].stage);
    if (mv.reports[0].stage != qpns::Stage::shortcut) ++active;
    bool fa = false, ua = false;
    for (int i = 0; i < nu; ++i) {
      const double du = mv.du[i], u = mv.u[i], tol = 1e-9;
      fa |= std::abs(du - sc.limits.du_min[i]) < tol || std::abs(du - sc.limits.du_max[i]) < tol;
      ua |= std::abs(u - sc.limits.u_min[i]) < tol || std::abs(u - sc.limits.u_max[i]) < tol;
    }
    first_at += fa || ua;
    u_at += ua;
    plant.apply(mv.u);
  }
  s.active_share = static_cast<double>(active) / static_cast<double>(sc.samples);
  s.first_move_at_limit = static_cast<double>(first_at) / static_cast<double>(sc.samples);
  s.u_at_limit = static_cast<double>(u_at) / static_cast<double>(sc.samples);
  return s;
}

// M = 5: N2 10 (the recorded sequence of the earlier tables); M = 20: N2 30.
Scenario siso_scenario(long samples, int M) {
  Scenario sc;
  sc.name = "siso M" + std::to_string(M);
  sc.samples = samples;
  sc.plant = armpc::test::thesis_plant();
  sc.model = armarkov_from_transfer_matrix(sc.plant, 10, 3);
  sc.tuning.id = "siso";
  sc.tuning.prediction_horizon = M <= 10 ? 10 : 30;
  sc.tuning.control_horizon = M;
  sc.tuning.move_weight = Vector::Constant(1, 0.1);
  sc.limits = {Vector::Constant(1, -0.2),
               Vector::Constant(1, 0.2),
               Vector::Constant(1, 0.0),
               Vector::Constant(1, 1.5),
               {},
               {}};  // no soft rows
  // A setpoint step every 50 samples, some beyond the reachable 1.5 (u rests on u_max).
  const double r[] = {1.0, 0.3, 1.4, 2.0, 0.6, 1.2, 0.0, 1.6, 0.8, 0.2};
  for (long k = 10, i = 0; k < samples; k += 50, ++i) sc.setpoint.points.push_back({k, Vector::Constant(1, r[i % 10])});
  for (long k = 35; k < samples; k += 100)
    sc.disturbances.push_back({sim::DisturbanceShape::step, 0, k, (k / 100) % 2 ? -0.3 : 0.3, 1});
  for (long k = 70; k < samples; k += 200) sc.disturbances.push_back({sim::DisturbanceShape::pulse, 0, k, 0.4, 8});
  sc.noise.push_back({0, 1e-4, {1.0}, {1.0, -0.8}});
  return sc;
}

Scenario mimo_scenario(long samples, int M) {
  Scenario sc;
  sc.name = "2x2 M" + std::to_string(M);
  sc.samples = samples;
  const TransferMatrix p = armpc::test::wood_berry();
  sc.plant = p;
  sc.model = armarkov_from_transfer_matrix(p, 26, minimum_residual_order(p));
  sc.tuning.id = "2x2";
  sc.tuning.prediction_horizon = 30;
  sc.tuning.control_horizon = M;
  sc.tuning.move_weight = Vector::Constant(2, 1.0);
  Vector dmin(2), dmax(2), umin(2), umax(2);
  dmin << -0.1, -0.1;
  dmax << 0.1, 0.1;
  umin << -0.3, -0.3;
  umax << 0.3, 0.3;
  sc.limits = {dmin, dmax, umin, umax, {}, {}};
  const double r1[] = {1.0, 0.5, -0.5, 2.0, 0.0, 1.0, -1.0, 0.5};
  const double r2[] = {0.0, -0.5, 0.5, 1.0, 0.0, -1.0, 0.3, 0.0};
  for (long k = 10, i = 0; k < samples; k += 60, ++i) {
    Vector r(2);
    r << r1[i % 8], r2[i % 8];
    sc.setpoint.points.push_back({k, r});
  }
  for (long k = 40; k < samples; k += 120) {
    sc.disturbances.push_back({sim::DisturbanceShape::step, 0, k, (k / 120) % 2 ? -0.4 : 0.4, 1});
    sc.disturbances.push_back({sim::DisturbanceShape::pulse, 1, k + 30, 0.5, 10});
  }
  sc.noise.push_back({0, 1e-4, {1.0}, {1.0, -0.8}});
  sc.noise.push_back({1, 1e-4, {1.0}, {1.0, -0.8}});
  return sc;
}

using armpc::test::plant_4x4;

// The 4x4 plant (tests/support/plant_fixtures.hpp): n = minimum_residual_order (7), N2 20,
// M 10 (40 variables). The model is mu 1 with the observer polynomial C = a_i (chapter 7): the
// exact form at mu 20 with C = 1 weighs the measured outputs by the tail of 1/a_i and amplifies
// the measurement noise in the free response about 740 times
// (QpLimitCycle.ExactFormAmplifiesMeasurementNoiseInTheFreeResponse); that loop rides its rate
// limits bang-bang and is kept as the sequence "4x4 M10 cycle".
Scenario mimo4_scenario(long samples, bool cycling) {
  Scenario sc;
  sc.name = cycling ? "4x4 M10 cycle" : "4x4 M10";
  sc.samples = samples;
  sc.plant = plant_4x4();
  sc.model = armarkov_from_transfer_matrix(sc.plant, cycling ? 20 : 1, minimum_residual_order(sc.plant));
  if (!cycling)
    for (int i = 0; i < 4; ++i)
      sc.tuning.observer_polynomial.push_back(common_denominator_row(sc.plant, i).denominator);
  sc.tuning.id = "4x4";
  sc.tuning.prediction_horizon = 20;
  sc.tuning.control_horizon = 10;
  sc.tuning.move_weight = Vector::Constant(4, 0.5);
  sc.limits = {
      Vector::Constant(4, -0.1), Vector::Constant(4, 0.1), Vector::Constant(4, -0.5), Vector::Constant(4, 0.5), {}, {}};
  const double r[4][6] = {{1.0, 0.0, -0.5, 0.5, 0.2, -0.3},
                          {0.0, 0.5, 0.5, -0.5, 0.4, 0.0},
                          {-0.5, 0.3, 0.0, 0.4, -0.4, 0.2},
                          {0.4, -0.4, 0.3, 0.0, 0.0, 0.5}};
  for (long k = 10, t = 0; k < samples; k += 80, ++t) {
    Vector v(4);
    for (int i = 0; i < 4; ++i) v[i] = r[i][t % 6];
    sc.setpoint.points.push_back({k, v});
  }
  for (long k = 50; k < samples; k += 160)
    sc.disturbances.push_back({sim::DisturbanceShape::step, static_cast<int>((k / 160) % 4), k, 0.2, 1});
  for (int i = 0; i < 4; ++i) sc.noise.push_back({i, 1e-4, {1.0}, {1.0, -0.8}});
  return sc;
}

// ---- replay ------------------------------------------------------------------------------

struct Dist {
  double p50 = 0.0, p99 = 0.0, max = 0.0;
  long n = 0;
};

Dist dist_of(std::vector<std::int64_t> v) {
  Dist d;
  d.n = static_cast<long>(v.size());
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  auto at = [&](double p) {
    const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
    return static_cast<double>(v[i]);
  };
  d.p50 = at(0.5);
  d.p99 = at(0.99);
  d.max = static_cast<double>(v.back());
  return d;
}

// Fixed-size summary of one replay, so a forked child can send it through a pipe.
struct ReplaySummary {
  Dist call;  // every solve() call (wall clock)
  Dist cpu;   // the same calls, this thread's CPU time
  std::array<long, qpns::kStageCount> answered{};
  std::array<long, qpns::kStageCount> ran{};
  std::array<Dist, qpns::kStageCount> stage;  // stage time_ns where the stage ran
  Dist iterations;                            // Ipopt iterations where Ipopt ran
  Dist as_iterations;                         // active-set iterations where it ran
  long as_declined = 0;                       // active set ran and declined
  long calls = 0;
  long solved = 0;       // overall status solved (certified)
  double max_dev = 0.0;  // max |dU - loop's dU| over answered-by-an-optimiser intervals
  long compared = 0;
  char load[32] = {};
};

// cpu_per_call: also read this thread's CPU clock around each call (the Ipopt rows print it).
// It is a system call, and with PTI every system call flushes the TLB: the solve after it
// starts on cold translations. The floor is timed without one, so the exact stages are too.
ReplaySummary replay(const Sequence& s, const qpns::MoveSolverOptions& opt, int repeats, bool cpu_per_call = false) {
  qpns::MoveSolverChain chain;
  if (chain.setup(s.dims, s.limits, opt) != qpns::MoveSolverError::none ||
      chain.update_hessian(s.P) != qpns::MoveSolverError::none) {
    std::fprintf(stderr, "bench_qp: chain setup failed for %s\n", s.name.c_str());
    std::exit(2);
  }
  ReplaySummary r;
  std::vector<std::int64_t> calls, cpu;
  std::array<std::vector<std::int64_t>, qpns::kStageCount> stage_t;
  std::vector<std::int64_t> iters, as_iters;
  const std::size_t total = s.q.size() * static_cast<std::size_t>(repeats);
  calls.reserve(total);
  cpu.reserve(cpu_per_call ? total : 0);
  for (auto& v : stage_t) v.reserve(total);
  as_iters.reserve(total);
  for (int rep = 0; rep < repeats; ++rep) {
    chain.reset_active_set();
    for (std::size_t i = 0; i < s.q.size(); ++i) {
      const std::int64_t c0 = cpu_per_call ? thread_cpu_ns() : 0;
      const std::int64_t t0 = now_ns();
      const qpns::MoveSolution& sol = chain.solve(s.q[i], s.u_prev[i]);
      const std::int64_t t1 = now_ns();
      calls.push_back(t1 - t0);
      if (cpu_per_call) cpu.push_back(thread_cpu_ns() - c0);
      ++r.answered[static_cast<int>(sol.stage)];
      if (sol.status == qpns::SolveStatus::solved) ++r.solved;
      for (int st = 0; st < qpns::kStageCount; ++st) {
        const qpns::StageReport& sr = sol.stages[static_cast<std::size_t>(st)];
        if (!sr.ran) continue;
        ++r.ran[static_cast<std::size_t>(st)];
        stage_t[static_cast<std::size_t>(st)].push_back(sr.time_ns);
      }
      if (sol.report(qpns::Stage::ipopt).ran) iters.push_back(sol.report(qpns::Stage::ipopt).iterations);
      const qpns::StageReport& as = sol.report(qpns::Stage::active_set);
      if (as.ran) {
        as_iters.push_back(as.iterations);
        if (as.status == qpns::SolveStatus::declined) ++r.as_declined;
      }
      if (sol.stage != qpns::Stage::clip) {
        r.max_dev = std::max(r.max_dev, (sol.dU - s.loop_dU[i]).lpNorm<Eigen::Infinity>());
        ++r.compared;
      }
    }
  }
  r.calls = static_cast<long>(calls.size());
  r.call = dist_of(calls);
  r.cpu = dist_of(cpu);
  for (int st = 0; st < qpns::kStageCount; ++st)
    r.stage[static_cast<std::size_t>(st)] = dist_of(stage_t[static_cast<std::size_t>(st)]);
  r.iterations = dist_of(iters);
  r.as_iterations = dist_of(as_iters);
  std::snprintf(r.load, sizeof r.load, "%s", load_average().c_str());
  return r;
}

// Runs fn in a forked child (fresh copy of this process: no mallopt of a sibling variant).
template <typename Fn>
ReplaySummary in_child(Fn fn) {
  int fds[2];
  if (pipe(fds) != 0) std::exit(3);
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) std::exit(3);
  if (pid == 0) {
    close(fds[0]);
    const ReplaySummary r = fn();
    const char* p = reinterpret_cast<const char*>(&r);
    std::size_t left = sizeof r;
    while (left > 0) {
      const ssize_t w = write(fds[1], p, left);
      if (w <= 0) _exit(4);
      p += w;
      left -= static_cast<std::size_t>(w);
    }
    _exit(0);
  }
  close(fds[1]);
  ReplaySummary r;
  char* p = reinterpret_cast<char*>(&r);
  std::size_t left = sizeof r;
  while (left > 0) {
    const ssize_t n = read(fds[0], p, left);
    if (n <= 0) break;
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (left != 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "bench_qp: child replay failed\n");
    std::exit(3);
  }
  return r;
}

// ---- floors ------------------------------------------------------------------------------

// Sub-microsecond operations: time batches of one pass over the sequence and divide; the
// distribution is over batches (per-call clock reads would cost more than the operation).
template <typename Op>
Dist batched(std::size_t n, int batches, Op op) {
  std::vector<std::int64_t> per_call;
  for (int b = 0; b < batches; ++b) {
    const std::int64_t t0 = now_ns();
    for (std::size_t i = 0; i < n; ++i) op(i);
    const std::int64_t t1 = now_ns();
    per_call.push_back((t1 - t0) * 1000 / static_cast<std::int64_t>(n));  // ps per call
  }
  Dist d = dist_of(per_call);
  d.p50 /= 1000.0;
  d.p99 /= 1000.0;
  d.max /= 1000.0;
  return d;
}

// ---- printing ----------------------------------------------------------------------------

const char* stage_name(int st) { return qpns::to_string(static_cast<qpns::Stage>(st)); }

std::string us(double ns) {
  char b[32];
  if (ns < 1000.0) std::snprintf(b, sizeof b, "%.3f", ns / 1000.0);
  else if (ns < 100000.0) std::snprintf(b, sizeof b, "%.2f", ns / 1000.0);
  else std::snprintf(b, sizeof b, "%.0f", ns / 1000.0);
  return b;
}

std::string pct(long a, long b) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", b > 0 ? 100.0 * static_cast<double>(a) / static_cast<double>(b) : 0.0);
  return buf;
}

std::string answered_text(const ReplaySummary& r) {
  std::string t;
  for (int st = 0; st < qpns::kStageCount; ++st) {
    if (r.answered[static_cast<std::size_t>(st)] == 0) continue;
    if (!t.empty()) t += ", ";
    t += std::string(stage_name(st)) + " " + pct(r.answered[static_cast<std::size_t>(st)], r.calls);
  }
  return t;
}

std::string dev_text(double d) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1e", d);
  return b;
}

void row(const std::string& seq, const std::string& what, const Dist& d, const std::string& answered,
         const std::string& certified, const std::string& dev, const std::string& load) {
  std::printf("| %s | %s | %s | %s | %s | %s | %s | %s |\n", seq.c_str(), what.c_str(), us(d.p50).c_str(),
              us(d.p99).c_str(), answered.c_str(), certified.c_str(), dev.c_str(), load.c_str());
}

void row(const std::string& seq, const std::string& what, const ReplaySummary& r) {
  row(seq, what, r.call, answered_text(r), pct(r.solved, r.calls), dev_text(r.max_dev), r.load);
}

std::string iterations_text(const Dist& d) {
  char b[48];
  std::snprintf(b, sizeof b, "p50 %.0f, p99 %.0f, max %.0f", d.p50, d.p99, d.max);
  return b;
}

// The floor timed exactly as the chain is: one clock pair around each call, the same passes.
Dist per_call_floor(const Sequence& s, int repeats) {
  Eigen::LLT<Matrix> llt(s.P);
  Vector x = Vector::Zero(s.P.rows());
  std::vector<std::int64_t> t;
  t.reserve(s.q.size() * static_cast<std::size_t>(repeats));
  double sink = 0.0;
  for (int rep = 0; rep < repeats; ++rep)
    for (std::size_t i = 0; i < s.q.size(); ++i) {
      const std::int64_t t0 = now_ns();
      x = -s.q[i];
      llt.solveInPlace(x);
      const std::int64_t t1 = now_ns();
      sink += x[0];
      t.push_back(t1 - t0);
    }
  if (!std::isfinite(sink)) std::fprintf(stderr, "bench_qp: non-finite floor solve\n");
  return dist_of(t);
}

// Instruction counts (--instructions, for valgrind --tool=callgrind): one pass of the floor
// and one of the whole chain over a sequence, each call through its own out-of-line function,
// so that callgrind_annotate --inclusive=yes prints each one's instructions over exactly
// s.q.size() calls. Instructions do not depend on the machine's load; times do.
__attribute__((noinline)) void floor_solve_call(const Eigen::LLT<Matrix>& llt, const Vector& q, Vector& x) {
  x = -q;
  llt.solveInPlace(x);
}

__attribute__((noinline)) const qpns::MoveSolution& chain_solve_call(qpns::MoveSolverChain& chain, const Vector& q,
                                                                     const Vector& u_prev) {
  return chain.solve(q, u_prev);
}

void instruction_passes(const Sequence& s) {
  Eigen::LLT<Matrix> llt(s.P);
  Vector x = Vector::Zero(s.P.rows());
  double sink = 0.0;
  for (std::size_t i = 0; i < s.q.size(); ++i) {
    floor_solve_call(llt, s.q[i], x);
    sink += x[0];
  }
  qpns::MoveSolverOptions o = capture_options();
  o.tune_heap = true;
  qpns::MoveSolverChain chain;
  if (chain.setup(s.dims, s.limits, o) != qpns::MoveSolverError::none ||
      chain.update_hessian(s.P) != qpns::MoveSolverError::none) {
    std::fprintf(stderr, "bench_qp: chain setup failed for %s\n", s.name.c_str());
    std::exit(2);
  }
  long constrained = 0, solved = 0;
  double dev = 0.0;
  for (std::size_t i = 0; i < s.q.size(); ++i) {
    const qpns::MoveSolution& sol = chain_solve_call(chain, s.q[i], s.u_prev[i]);
    constrained += sol.stage != qpns::Stage::shortcut;
    solved += sol.status == qpns::SolveStatus::solved;
    dev = std::max(dev, (sol.dU - s.loop_dU[i]).lpNorm<Eigen::Infinity>());
    sink += sol.dU[0];
  }
  std::printf(
      "%s: %zu calls of floor_solve_call and of chain_solve_call (%ld answered past the shortcut, "
      "%ld certified, max abs(dU - loop) %.1e)%s\n",
      s.name.c_str(), s.q.size(), constrained, solved, dev, std::isfinite(sink) ? "" : " (non-finite!)");
}

// The whole chain against the per-call floor, one line per sequence.
void summary(const std::vector<Sequence>& seqs, const std::vector<Dist>& floors,
             const std::vector<ReplaySummary>& chains) {
  std::printf(
      "\nWhole chain against the per-call floor (ratios chain / floor):\n\n"
      "| sequence | variables | chain p50 / p99 us | floor per call p50 / p99 us | p50 ratio | p99 ratio | "
      "Ipopt share | active-set declines | active-set iterations | load "
      "|\n|---|---|---|---|---|---|---|---|---|---|\n");
  for (std::size_t i = 0; i < seqs.size() && i < floors.size() && i < chains.size(); ++i) {
    const ReplaySummary& ch = chains[i];
    const Dist& fl = floors[i];
    std::printf("| %s | %d | %s / %s | %s / %s | %.2f | %.1f | %s | %s | %s | %s |\n", seqs[i].name.c_str(),
                seqs[i].nu * seqs[i].M, us(ch.call.p50).c_str(), us(ch.call.p99).c_str(), us(fl.p50).c_str(),
                us(fl.p99).c_str(), ch.call.p50 / fl.p50, ch.call.p99 / fl.p99,
                pct(ch.ran[static_cast<std::size_t>(qpns::Stage::ipopt)], ch.calls).c_str(),
                pct(ch.as_declined, ch.calls).c_str(), iterations_text(ch.as_iterations).c_str(), ch.load);
  }
}

struct IpoptVariant {
  const char* name;
  bool tune_heap;
  bool warm;
  qpns::detail::IpoptSpeedSettings speed;
};

// The Ipopt sweep: Ipopt's defaults, each knob alone on top of the chain's heap setting, and
// the tuned defaults (IpoptSpeedSettings{} is Ipopt's own defaults; the backend's defaults
// are what ipopt_speed_settings() returns before the benchmark changes anything).
std::vector<IpoptVariant> ipopt_variants() {
  const qpns::detail::IpoptSpeedSettings untuned_speed{};
  const qpns::detail::IpoptSpeedSettings tuned_speed = qpns::detail::ipopt_speed_settings();
  using S = qpns::detail::IpoptSpeedSettings;
  std::vector<IpoptVariant> variants;
  variants.push_back({"untuned: no mallopt, Ipopt defaults", false, false, untuned_speed});
  variants.push_back({"+ mallopt TOP_PAD/TRIM (chain's tune_heap)", true, false, untuned_speed});
  {
    S v = untuned_speed;
    v.mmap_threshold = true;
    variants.push_back({"+ mallopt TOP_PAD/TRIM/MMAP_THRESHOLD", true, false, v});
  }
  {
    S v = untuned_speed;
    v.mumps_mem_percent = 5;
    variants.push_back({"+ tune_heap, mumps_mem_percent 5", true, false, v});
  }
  {
    S v = untuned_speed;
    v.mehrotra = true;
    variants.push_back({"+ tune_heap, mehrotra_algorithm yes", true, false, v});
  }
  {
    S v = untuned_speed;
    v.adaptive_mu = true;
    variants.push_back({"+ tune_heap, mu_strategy adaptive", true, false, v});
  }
  {
    S v = untuned_speed;
    v.mu_init = 1e-3;
    variants.push_back({"+ tune_heap, mu_init 1e-3", true, false, v});
  }
  {
    S v = untuned_speed;
    v.no_nlp_scaling = true;
    variants.push_back({"+ tune_heap, nlp_scaling_method none", true, false, v});
  }
  {
    S v = untuned_speed;
    v.reoptimize = true;
    variants.push_back({"+ tune_heap, ReOptimizeTNLP", true, false, v});
  }
  {
    S v = untuned_speed;
    v.fast_step = true;
    variants.push_back({"+ tune_heap, fast_step_computation yes", true, false, v});
  }
  {
    S v = untuned_speed;
    v.no_ls_mult_init = true;
    variants.push_back({"+ tune_heap, constr_mult_init_max 0", true, false, v});
  }
  variants.push_back({"+ tune_heap, warm start", true, true, untuned_speed});
  variants.push_back({"tuned (the defaults now)", true, false, tuned_speed});
  variants.push_back({"tuned + warm start", true, true, tuned_speed});
  return variants;
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  bool ipopt_sweep = true;
  bool shares_only = false;
  bool chain_only = false;
  bool instructions = false;
  bool ipopt_sweep_off = false;
  int passes = 0;
  std::string only_sequence;
  long profile_intervals = 0;
  std::size_t profile_variant = 0;
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--quick") == 0) quick = true;
    else if (std::strcmp(argv[a], "--no-ipopt-sweep") == 0) ipopt_sweep = false;
    else if (std::strcmp(argv[a], "--sequences-only") == 0) shares_only = true;
    else if (std::strcmp(argv[a], "--chain-only") == 0) chain_only = ipopt_sweep_off = true;
    else if (std::strcmp(argv[a], "--instructions") == 0) instructions = true;
    else if (std::strcmp(argv[a], "--passes") == 0 && a + 1 < argc) passes = std::atoi(argv[++a]);
    else if (std::strcmp(argv[a], "--sequence") == 0 && a + 1 < argc) only_sequence = argv[++a];
    else if (std::strcmp(argv[a], "--profile-ipopt") == 0 && a + 1 < argc) profile_intervals = std::atol(argv[++a]);
    else if (std::strcmp(argv[a], "--variant") == 0 && a + 1 < argc)
      profile_variant = std::strtoul(argv[++a], nullptr, 10);
    else {
      std::fprintf(stderr,
                   "usage: bench_qp [--quick] [--no-ipopt-sweep] [--sequences-only] [--chain-only] "
                   "[--passes N] [--sequence NAME] [--instructions] [--profile-ipopt N [--variant K]]\n"
                   "  --chain-only: only the floors and the whole chain (no stage alone, Ipopt, NLopt, sweep)\n"
                   "  --passes N: N passes of each sequence for the floors and the chain (perf record)\n"
                   "  --sequence NAME: only that sequence (e.g. \"siso M5\")\n"
                   "  --instructions: one untimed pass of the floor and of the whole chain per sequence,\n"
                   "                  through floor_solve_call / chain_solve_call (for valgrind\n"
                   "                  --tool=callgrind: instructions per call, load-independent)\n"
                   "  --profile-ipopt N: only Ipopt alone on the first N intervals of the 2x2 sequence,\n"
                   "                     in this process (for valgrind --tool=callgrind); K indexes the\n"
                   "                     Ipopt sweep's variants (default 0: untuned)\n");
      return 1;
    }
  }
  const long samples = 1000;
  if (ipopt_sweep_off) ipopt_sweep = false;
  const int fast_repeats = passes > 0 ? passes : (quick ? 3 : 20);  // shortcut / active set / chain
  const int slow_repeats = quick ? 1 : 3;                           // Ipopt / NLopt: passes of 1000 intervals

  std::printf(
      "bench_qp: %ld-interval closed-loop QP sequences; times in us per solve() call "
      "(steady_clock), load average (1/5/15 min) at the end of each row's run\n\n",
      samples);
  const qpns::detail::IpoptSpeedSettings untuned_speed{};  // Ipopt's defaults
  const qpns::detail::IpoptSpeedSettings tuned_speed = qpns::detail::ipopt_speed_settings();

  std::vector<Scenario> scenarios = {siso_scenario(samples, 5),      mimo_scenario(samples, 5),
                                     siso_scenario(samples, 20),     mimo_scenario(samples, 20),
                                     mimo4_scenario(samples, false), mimo4_scenario(samples, true)};
  std::vector<Sequence> seqs;
  for (const Scenario& sc : scenarios)
    if (only_sequence.empty() || sc.name == only_sequence) seqs.push_back(record(sc));
  if (seqs.empty()) {
    std::fprintf(stderr, "bench_qp: no sequence named '%s'\n", only_sequence.c_str());
    return 1;
  }

  std::printf(
      "| sequence | variables | intervals with a limit active (shortcut declines) | "
      "applied move on a limit | u on a limit |\n|---|---|---|---|---|\n");
  for (const auto& s : seqs)
    std::printf("| %s | %d | %.1f %% | %.1f %% | %.1f %% |\n", s.name.c_str(), s.nu * s.M, 100.0 * s.active_share,
                100.0 * s.first_move_at_limit, 100.0 * s.u_at_limit);
  if (shares_only) return 0;
  if (instructions) {
    for (const auto& s : seqs) instruction_passes(s);
    return 0;
  }
  if (profile_intervals > 0) {
    const std::vector<IpoptVariant> variants = ipopt_variants();
    if (profile_variant >= variants.size()) {
      std::fprintf(stderr, "bench_qp: --variant must be below %zu\n", variants.size());
      return 1;
    }
    const IpoptVariant& v = variants[profile_variant];
    Sequence s = seqs[1];
    const std::size_t n = std::min<std::size_t>(s.q.size(), static_cast<std::size_t>(profile_intervals));
    s.q.resize(n);
    s.u_prev.resize(n);
    qpns::detail::set_ipopt_speed_settings(v.speed);
    qpns::MoveSolverOptions o = capture_options();
    o.tune_heap = v.tune_heap;
    o.ipopt_warm_start = v.warm;
    o.stages = qpns::stage_bit(qpns::Stage::ipopt);
    const ReplaySummary r = replay(s, o, 1, true);
    std::printf("\nIpopt alone (%s) on %zu intervals of %s: p50 %s us (cpu %s us), p99 %s us, iterations p50 %.0f\n",
                v.name, n, s.name.c_str(), us(r.call.p50).c_str(), us(r.cpu.p50).c_str(), us(r.call.p99).c_str(),
                r.iterations.p50);
    return 0;
  }

  std::vector<Dist> floors;
  std::vector<ReplaySummary> chains;
  std::printf(
      "\n| sequence | solver | p50 us | p99 us | answered by | certified optimum | max abs(dU - loop) | load |\n"
      "|---|---|---|---|---|---|---|---|\n");
  for (const auto& s : seqs) {
    auto only = [](qpns::Stage st) {
      qpns::MoveSolverOptions o = capture_options();
      o.tune_heap = true;
      o.stages = qpns::stage_bit(st);
      return o;
    };
    // Floors.
    {
      Eigen::LLT<Matrix> llt(s.P);
      Vector x = Vector::Zero(s.P.rows());
      const Dist d = batched(s.q.size(), quick ? 50 : 300, [&](std::size_t i) {
        x = -s.q[i];
        llt.solveInPlace(x);
      });
      row(s.name, "floor: unconstrained Cholesky solve (batched)", d, "-", "-", "-", load_average());
      floors.push_back(per_call_floor(s, fast_repeats));
      row(s.name, "floor: unconstrained Cholesky solve (per call)", floors.back(), "-", "-", "-", load_average());
      Vector du = Vector::Zero(s.K.rows());
      const Dist g = batched(s.q.size(), quick ? 50 : 300, [&](std::size_t i) { du.noalias() = s.K * s.error[i]; });
      row(s.name, "floor: gain K_e x E mat-vec (batched)", g, "-", "-", "-", load_average());
    }
    if (!chain_only) {
      row(s.name, "shortcut alone", in_child([&] { return replay(s, only(qpns::Stage::shortcut), fast_repeats); }));
      const ReplaySummary warm = in_child([&] { return replay(s, only(qpns::Stage::active_set), fast_repeats); });
      row(s.name,
          "active set alone, warm (its previous set shifted; iterations " + iterations_text(warm.as_iterations) +
              ", declined " + pct(warm.as_declined, warm.calls) + ")",
          warm);
      const ReplaySummary cold = in_child([&] {
        qpns::MoveSolverOptions o = only(qpns::Stage::active_set);
        o.warm_start_active_set = false;
        return replay(s, o, fast_repeats);
      });
      row(s.name,
          "active set alone, cold (from the empty set; iterations " + iterations_text(cold.as_iterations) +
              ", declined " + pct(cold.as_declined, cold.calls) + ")",
          cold);
      const ReplaySummary ip = in_child([&] {
        qpns::detail::set_ipopt_speed_settings(tuned_speed);
        return replay(s, only(qpns::Stage::ipopt), slow_repeats, true);
      });
      row(s.name, "ipopt alone, tuned (one reused chain; CPU p50 " + us(ip.cpu.p50) + ")", ip);
      const ReplaySummary ipu = in_child([&] {
        qpns::detail::set_ipopt_speed_settings(untuned_speed);
        qpns::MoveSolverOptions o = only(qpns::Stage::ipopt);
        o.tune_heap = false;
        return replay(s, o, slow_repeats, true);
      });
      row(s.name, "ipopt alone, untuned (no mallopt, Ipopt defaults; CPU p50 " + us(ipu.cpu.p50) + ")", ipu);
      row(s.name, "nlopt alone (LD_SLSQP)",
          in_child([&] { return replay(s, only(qpns::Stage::nlopt), slow_repeats); }));
    }
    const ReplaySummary ch = in_child([&] {
      qpns::detail::set_ipopt_speed_settings(tuned_speed);
      qpns::MoveSolverOptions o = capture_options();
      o.tune_heap = true;
      return replay(s, o, fast_repeats);
    });
    row(s.name, "**whole chain, per interval**", ch);
    chains.push_back(ch);
    // As the service configures it: a time budget (0.5 Ts) and every stage timed for the Move.
    const ReplaySummary served = in_child([&] {
      qpns::detail::set_ipopt_speed_settings(tuned_speed);
      qpns::MoveSolverOptions o = capture_options();
      o.tune_heap = true;
      o.measure_time = true;
      o.time_budget_ns = 500000000;
      return replay(s, o, fast_repeats);
    });
    row(s.name, "whole chain as the service runs it (time budget 0.5 s, stages timed)", served);
    // The same chain with a system call before every solve (the CPU clock read), as in the
    // service, where the DDS take and write precede each solve: PTI flushes the TLB each time.
    const ReplaySummary after_syscall = in_child([&] {
      qpns::detail::set_ipopt_speed_settings(tuned_speed);
      qpns::MoveSolverOptions o = capture_options();
      o.tune_heap = true;
      return replay(s, o, fast_repeats, true);
    });
    row(s.name, "whole chain, each call right after a system call (TLB flushed by PTI)", after_syscall);
    // Stage times exist only where the chain measured them: the service-configured replay.
    for (int st = 0; st < qpns::kStageCount; ++st) {
      const auto u = static_cast<std::size_t>(st);
      if (served.ran[u] == 0) continue;
      std::string what = std::string("  in the service-configured chain: ") + stage_name(st) + " when it ran (ran " +
                         pct(served.ran[u], served.calls);
      if (static_cast<qpns::Stage>(st) == qpns::Stage::ipopt) {
        char it[64];
        std::snprintf(it, sizeof it, "; iterations p50 %.0f, p99 %.0f", served.iterations.p50, served.iterations.p99);
        what += it;
      }
      row(s.name, what + ")", served.stage[u], pct(served.answered[u], served.calls), "-", "-", served.load);
    }
    std::fflush(stdout);
  }

  summary(seqs, floors, chains);

  if (ipopt_sweep) {
    // Each knob against Ipopt's defaults, Ipopt alone on both sequences, each in its own child.
    const std::vector<IpoptVariant> variants = ipopt_variants();
    std::printf(
        "\nIpopt alone, one reused chain, %d pass(es) of each sequence; every answer polished "
        "(exact KKT solve on Ipopt's active set) and compared with the loop's move.\n\n"
        "| sequence | Ipopt variant | p50 us | p99 us | CPU p50 us | iterations p50 / p99 | certified | max abs(dU - "
        "loop) | load |\n"
        "|---|---|---|---|---|---|---|---|---|\n",
        slow_repeats);
    for (const auto& s : seqs)
      for (const auto& v : variants) {
        const ReplaySummary r = in_child([&] {
          qpns::detail::set_ipopt_speed_settings(v.speed);
          qpns::MoveSolverOptions o = capture_options();
          o.tune_heap = v.tune_heap;
          o.ipopt_warm_start = v.warm;
          o.stages = qpns::stage_bit(qpns::Stage::ipopt);
          return replay(s, o, slow_repeats, true);
        });
        std::printf("| %s | %s | %s | %s | %s | %.0f / %.0f | %s | %s | %s |\n", s.name.c_str(), v.name,
                    us(r.call.p50).c_str(), us(r.call.p99).c_str(), us(r.cpu.p50).c_str(), r.iterations.p50,
                    r.iterations.p99, pct(r.solved, r.calls).c_str(), dev_text(r.max_dev).c_str(), r.load);
        std::fflush(stdout);
      }
  }
  return 0;
}
