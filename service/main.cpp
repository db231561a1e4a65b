// armpc-service: hosts the loops of a loops file over DDS (docs/design.md sections 5 and 6).
//
//   armpc-service --config loops.yaml [--domain N] [--workers N] [--log-level info]
//                 [--status-period-ms 1000] [--liveliness-lease-ms 3000]
//                 [--role solo|primary|standby] [--rank N] [--answer-slot-ms MS] [--discovery-grace-ms MS]
//                 [--inject-solver-failure STAGE,...]   (test only: fault injection)
//   armpc-service --check-config --config loops.yaml [the options above]
//
// Hot standby (runtime/standby.hpp): run the primary with --role primary and a second service
// on the same loops with --role standby; the standby tracks the loops and answers when the
// primary's answers stop.
//
// --check-config loads the loops, designs every controller and computes the Lemma 11.1
// certificates exactly as a start would, prints one line per loop and exits, without touching
// the network (the systemd unit runs it as ExecStartPre; a package install can dry-run it).
//
// Exit codes: 0 after SIGINT/SIGTERM (or a valid configuration with --check-config, or --help,
// --version), 2 on a configuration or command-line error (the message names the file, line and
// key, or the option), 1 on any other failure.
#include <pthread.h>
#include <signal.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "config/command_line.hpp"
#include "config/config_error.hpp"
#include "config/loop_config.hpp"
#include "runtime/registry.hpp"
#include "runtime/service.hpp"
#include "runtime/systemd_notifier.hpp"

namespace {

using armpc::config::LoopConfig;
using armpc::runtime::LoopRegistry;

// Everything the command line sets.
struct ServiceCommand {
  std::string config_path;
  std::string log_level = "info";
  bool check_config = false;
  armpc::runtime::ServiceOptions service;
  // Test-only fault injection (fault scenario 13, docs/testing.md): the named stages of every
  // loop's solver chain report numerical_error without running (MoveSolverOptions::force_fail),
  // so the chain falls back to the next stage; clip, the last resort, cannot be failed.
  std::uint32_t force_fail = 0;
  std::string failed_list;  // the failed stages as given, for the warning
};

// The stages --inject-solver-failure can fail: every stage but the clip, by their one name.
std::vector<std::string> failable_stage_names() {
  std::vector<std::string> names = armpc::names_of(armpc::qp::kStageNames);
  names.erase(std::find(names.begin(), names.end(), armpc::qp::to_string(armpc::qp::Stage::clip)));
  return names;
}

// The command line into `command`; the exit code when the program must end now.
std::optional<int> parse(int argc, char** argv, ServiceCommand& command) {
  CLI::App app{"armpc-service: ARMarkov MPC loops over DDS"};
  armpc::runtime::ServiceOptions& options = command.service;
  int status_ms = static_cast<int>(options.status_period.count());
  int lease_ms = static_cast<int>(options.liveliness_lease.count());
  app.add_option("--config", command.config_path, "loops file (loops: [...])")->required();
  app.add_option("--domain", options.domain, "DDS domain id (default: the one CYCLONEDDS_URI selects)")
      ->check(CLI::Range(0, 230));
  app.add_option("--workers", options.workers, "worker threads; loops are partitioned across them")
      ->check(CLI::Range(1, 256));
  app.add_option("--log-level", command.log_level, "trace, debug, info, warn, error, critical, off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  app.add_option("--status-period-ms", status_ms, "Status heartbeat period")->check(CLI::Range(10, 600000));
  app.add_option("--liveliness-lease-ms", lease_ms, "Status writer liveliness lease")->check(CLI::Range(20, 3600000));
  std::string role = to_string(armpc::runtime::Role::solo);
  int rank = -1, slot_ms = 0, grace_ms = -1;
  app.add_option("--role", role,
                 "solo (the only service of its loops), primary or standby (hot standby: arbitrated with the "
                 "other services hosting the same loops)")
      ->check(CLI::IsMember(armpc::names_of(armpc::runtime::kRoleNames)));
  app.add_option("--rank", rank, "arbitration rank, lower is preferred (default: primary 0, standby 1)")
      ->check(CLI::Range(0, 99));
  app.add_option("--answer-slot-ms", slot_ms,
                 "a tracking service waits (rank + 1) slots for another service's Move before answering itself "
                 "(default: Ts / 4 of each loop)")
      ->check(CLI::Range(1, 3600000));
  app.add_option("--discovery-grace-ms", grace_ms,
                 "an arbitrated service takes over no loop for this long after its start, time to discover a "
                 "service that already answers (default 3000)")
      ->check(CLI::Range(0, 3600000));
  app.add_flag("--check-config", command.check_config,
               "load, design and certify the loops, print them and exit (0 valid, 2 not); no DDS");
  std::vector<std::string> failed_stages;
  app.add_option("--inject-solver-failure", failed_stages,
                 "TEST ONLY: make these solver stages fail in every loop (shortcut, active-set, ipopt, nlopt)")
      ->delimiter(',')
      ->check(CLI::IsMember(failable_stage_names()));
  armpc::config::add_version_flag(app, "armpc-service");
  if (const auto rc = armpc::config::parse_command_line(app, argc, argv)) return rc;
  // IsMember let only the tables' names through.
  options.standby.role = *armpc::parse_name(armpc::runtime::kRoleNames, role);
  options.standby.rank = rank;
  options.standby.answer_slot = std::chrono::milliseconds(slot_ms);
  options.standby.discovery_grace = std::chrono::milliseconds(grace_ms);
  for (const auto& name : failed_stages) {
    command.force_fail |= armpc::qp::stage_bit(*armpc::parse_name(armpc::qp::kStageNames, name));
    command.failed_list += (command.failed_list.empty() ? "" : ", ") + name;
  }
  options.status_period = std::chrono::milliseconds(status_ms);
  options.liveliness_lease = std::chrono::milliseconds(lease_ms);
  return std::nullopt;
}

// "switching, rho .., margin ..: method" of one pair or the surface, or why none.
std::string certificate_line(const armpc::runtime::PairCertificate& pc, double sample_time) {
  if (!pc.error.empty()) return "none (" + pc.error + ")";
  return armpc::summary(pc.stability, sample_time);
}

// The loops file, designed and certified (a LoopRuntime per loop), and the options checked
// against it: everything --check-config and a start both do. Nullptr after printing the error.
std::unique_ptr<LoopRegistry> load(const ServiceCommand& command) {
  std::unique_ptr<LoopRegistry> registry;
  try {
    std::vector<LoopConfig> loops = armpc::config::load_loops_file(command.config_path);
    if (loops.empty()) throw armpc::config::ConfigError(command.config_path, 0, "loops", "the file defines no loop");
    if (command.force_fail != 0) {
      for (auto& l : loops) l.design.solver.force_fail = command.force_fail;
      spdlog::warn("TEST ONLY: solver stages {} of every loop are forced to fail", command.failed_list);
    }
    // Designs and certificates on every core: the workers do not exist yet, and 10,000 loops
    // must be up within seconds (certificates once per distinct design).
    const auto started = std::chrono::steady_clock::now();
    registry = std::make_unique<LoopRegistry>(loops, std::max(1u, std::thread::hardware_concurrency()));
    spdlog::info("{} loop(s) designed in {:.2f} s; {} distinct certificate computation(s), {} loop(s) reused one",
                 registry->size(), std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count(),
                 registry->certificates_computed(), registry->certificates_reused());
  } catch (const armpc::config::ConfigError& e) {
    std::fprintf(stderr, "armpc-service: configuration error: %s\n", e.what());
    return nullptr;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "armpc-service: configuration error: %s: %s\n", command.config_path.c_str(), e.what());
    return nullptr;
  }
  // The options' checks, the standby's answer wait per loop among them: the same for
  // --check-config and a start (the Service's constructor makes them again for other callers).
  if (auto e = command.service.validate(*registry)) {
    std::fprintf(stderr, "armpc-service: %s\n", e->c_str());
    return nullptr;
  }
  return registry;
}

// One line per loop: its source, dimensions, blend and certificates.
void log_loops(const LoopRegistry& registry) {
  for (std::size_t i = 0; i < registry.size(); ++i) {
    const auto& rt = registry.at(i);
    const auto& c = rt.config();
    std::string certs;
    if (rt.controller().controllers() == 1) certs = " nothing to certify (one controller)";
    for (const auto& pc : rt.certificates())
      if (pc.low != pc.high)
        certs += fmt::format(" ({},{}): {};", pc.low, pc.high, certificate_line(pc, c.sample_time));
    if (const auto& sc = rt.surface_certificate())
      certs += fmt::format(" surface (0,1,2): {};", certificate_line(*sc, c.sample_time));
    const auto& setpoint = rt.setpoint();
    const std::string feed_forward = rt.controller().nd() > 0
                                         ? fmt::format(" + {} measured disturbance(s) ({})", rt.controller().nd(),
                                                       fmt::join(c.disturbance_names, ", "))
                                         : std::string();
    spdlog::info(
        "loop {} ({}): Ts {} s, {}x{}{}, {} controller(s), alpha {}, setpoint [{}], max sample age {} s, "
        "certification {};{}",
        c.loop_id, c.source.to_string(), c.sample_time, rt.controller().ny(), rt.controller().nu(), feed_forward,
        rt.controller().controllers(), rt.alpha(), fmt::join(setpoint.begin(), setpoint.end(), ", "),
        static_cast<double>(rt.max_sample_age_ns()) * 1e-9,
        c.certification.required() ? fmt::format("required ({})", to_string(c.certification.require))
                                   : std::string("not required"),
        certs);
  }
}

// The service until SIGINT/SIGTERM (taken by one thread with sigwait; `signals` blocked in
// every other thread). The exit code.
int run(LoopRegistry& registry, const armpc::runtime::ServiceOptions& options, sigset_t& signals) {
  try {
    armpc::runtime::Service service(registry, options);
    std::thread waiter([&service, &signals] {
      int sig = 0;
      sigwait(&signals, &sig);
      spdlog::info("signal {}: shutting down", sig);
      service.stop();
    });
    spdlog::info(
        "armpc-service: {} loop(s) on {} worker(s), role {}{}; ready", registry.size(), service.workers(),
        armpc::runtime::to_string(options.standby.role),
        options.standby.arbitrated()
            ? fmt::format(" rank {} (no takeover in the first {} ms: discovery grace)",
                          options.standby.effective_rank(), options.standby.effective_discovery_grace().count())
            : "");
    int rc = 0;
    try {
      const armpc::runtime::SystemdNotifier notifier(service);
      service.run();
    } catch (const std::exception& e) {
      spdlog::critical("worker failed: {}", e.what());
      rc = 1;
    }
    // Wake the signal thread if the workers ended on their own.
    pthread_kill(waiter.native_handle(), SIGTERM);
    waiter.join();
    spdlog::info("armpc-service: stopped");
    return rc;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "armpc-service: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::critical("armpc-service: {}", e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  ServiceCommand command;
  if (const auto rc = parse(argc, argv, command)) return *rc;

  auto logger = spdlog::stderr_color_mt("armpc-service");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(command.log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");

  // Signals are taken by one thread with sigwait; every other thread (ours and Cyclone's,
  // created after this) has them blocked.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  const std::unique_ptr<LoopRegistry> registry = load(command);
  if (!registry) return 2;
  log_loops(*registry);
  if (command.check_config) {
    std::printf("armpc-service: %s: configuration valid, %zu loop(s):", command.config_path.c_str(), registry->size());
    for (std::size_t i = 0; i < registry->size(); ++i) std::printf(" %s", registry->at(i).loop_id().c_str());
    std::printf("\n");
    return 0;
  }
  return run(*registry, command.service, signals);
}
