// DDS Security with the builtin plugins Debian ships, on the real armpc-service and clients: a
// PKI made at test time by deploy/security/make-pki.sh, every process on
// deploy/cyclonedds/secure.xml with its own identity (ARMPC_SECURITY_IDENTITY), except the one
// without credentials, which runs on the plain loopback.xml.
//   - the supervisor identity's Tuning reaches the loop; the plant identity's Measurements do;
//   - a Tuning from the plant's identity, from a rogue identity with a valid certificate but no
//     Tuning grant, or from the rogue with permissions signed by a permissions CA of its own,
//     never reaches the loop;
//   - a participant without credentials neither reads Moves/Status nor gets Measurements or
//     Tuning in;
//   - armpc-monitor serve's alpha slider is disabled (and says why) with the monitor identity,
//     and reaches the loop with the supervisor's.
// The test process reads Status with the monitor identity.
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>
#include <sstream>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "clients/monitor_http.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

constexpr const char* loop = "guarded";

std::unique_ptr<TempDir> g_pki;

std::string pki() { return g_pki->path().string(); }

// argv run with an identity of the PKI (or none: "", the plain loopback configuration).
std::vector<std::string> as(const std::string& identity, std::vector<std::string> argv,
                            const std::string& dir = std::string()) {
  std::vector<std::string> env = {"/usr/bin/env"};
  if (identity.empty()) {
    env.push_back(std::string("CYCLONEDDS_URI=file://") + ARMPC_LOOPBACK_XML);
  } else {
    env.push_back(std::string("CYCLONEDDS_URI=file://") + ARMPC_SECURE_XML);
    env.push_back("ARMPC_SECURITY_DIR=" + (dir.empty() ? pki() : dir));
    env.push_back("ARMPC_SECURITY_IDENTITY=" + identity);
  }
  env.insert(env.end(), argv.begin(), argv.end());
  return env;
}

// `key: value` lines of a probe report.
std::map<std::string, std::string> report(const std::string& text) {
  std::map<std::string, std::string> r;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(": ");
    if (colon != std::string::npos && line.find(' ') > colon) r[line.substr(0, colon)] = line.substr(colon + 2);
  }
  return r;
}

// Every key of `expected` has its value in the probe's report `got` (a missing key reads "").
void expect_report(const std::map<std::string, std::string>& got, const std::map<std::string, std::string>& expected,
                   const char* who) {
  for (const auto& [key, value] : expected) {
    const auto it = got.find(key);
    EXPECT_EQ(it == got.end() ? std::string() : it->second, value) << who << ": " << key;
  }
}

std::string simulation_yaml(long samples) {
  return "sample_time: 1.0\nsamples: " + std::to_string(samples) +
         "\nplant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n"
         "model:\n  transfer_function: same_as_plant\n  mu: 10\n  n: auto\n"
         "controllers:\n  - {id: c0, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "setpoint: [{k: 0, r: [1.0]}]\n";
}

class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    g_pki = std::make_unique<TempDir>("pki");
    const std::string cmd = std::string(ARMPC_MAKE_PKI) + " " + pki() + " > " + pki() + "/make-pki.log 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << read_text(pki() + "/make-pki.log");
    // This process observes with the monitor identity (read Status and Move, write nothing).
    setenv("CYCLONEDDS_URI", (std::string("file://") + ARMPC_SECURE_XML).c_str(), 1);
    setenv("ARMPC_SECURITY_DIR", pki().c_str(), 1);
    setenv("ARMPC_SECURITY_IDENTITY", "monitor", 1);
  }
  static void TearDownTestSuite() { g_pki.reset(); }

  void SetUp() override {
    dir_ = std::make_unique<TempDir>("security");
    service_ = std::make_unique<ChildProcess>(
        as("service", {ARMPC_SERVICE_EXE, "--config", dir_->write("loops.yaml", armpc::testing::siso_loops_yaml(loop)),
                       "--status-period-ms", "200"}),
        dir_->file("service.log"));
    participant_.emplace();
    status_topic_.emplace(*participant_);
    statuses_.emplace(*participant_, *status_topic_, dds::status_qos(std::chrono::seconds(3)));
    ASSERT_TRUE(eventually([&] { return poll(); }, std::chrono::seconds(60))) << "no Status from the secure service\n"
                                                                              << service_->log();
  }
  void TearDown() override {
    statuses_.reset();
    status_topic_.reset();
    participant_.reset();
    service_.reset();
    dir_.reset();
  }

  // Takes the latest Status of the loop; true once one was seen.
  bool poll() {
    statuses_->take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id == loop) status_ = s;
    });
    return !status_.loop_id.empty();
  }
  // A Status published after this call: the service publishes one at least every 200 ms, so
  // two heartbeats past the newest one already received are younger than the call.
  StatusSample settle() {
    poll();
    const std::uint64_t seq = status_.seq;
    EXPECT_TRUE(eventually([&] { return poll() && status_.seq >= seq + 2; }, std::chrono::seconds(30)));
    return status_;
  }

  int run(const std::vector<std::string>& argv, const std::string& log, std::string* text = nullptr) {
    ChildProcess p(argv, dir_->file(log));
    const int rc = p.wait(std::chrono::seconds(90));
    if (text) *text = p.log();
    return rc;
  }
  std::map<std::string, std::string> probe(const std::string& identity, std::vector<std::string> args,
                                           const std::string& dir = std::string()) {
    std::vector<std::string> argv = {ARMPC_SECURITY_PROBE_EXE, "--loop", loop};
    argv.insert(argv.end(), args.begin(), args.end());
    std::string text;
    EXPECT_EQ(run(as(identity, argv, dir), "probe-" + (identity.empty() ? "none" : identity) + ".log", &text), 0)
        << text;
    return report(text);
  }
  // armpc-plant with the plant identity, lock-step, without schedules (it may not write Tuning).
  int run_plant(long samples, std::string* text) {
    const std::string sim = dir_->write("sim.yaml", simulation_yaml(samples));
    return run(as("plant", {ARMPC_PLANT_EXE, "--loop", loop, "--simulation", sim, "--no-schedules", "--mode",
                            "lockstep", "--timeout", "10"}),
               "plant.log", text);
  }
  // The loop's events page of the monitor serving on `port`, once it shows the loop's counters
  // (the last reply after 60 s otherwise).
  armpc::testing::HttpReply events_page(int port) {
    const std::string events = std::string("/events?loop=") + loop;
    armpc::testing::HttpReply page;
    eventually(
        [&] {
          page = armpc::testing::http_request(port, "GET", events);
          return page.body.find("\"counters\"") != std::string::npos;
        },
        std::chrono::seconds(60));
    return page;
  }
  int supervise(const std::string& identity, double alpha, std::string* text) {
    return run(as(identity, {ARMPC_SUPERVISOR_EXE, "set", "--loop", loop, "--alpha", std::to_string(alpha), "--wait",
                             "20", "--requester", "as-" + identity}),
               "supervisor-" + identity + ".log", text);
  }

  std::unique_ptr<TempDir> dir_;
  std::unique_ptr<ChildProcess> service_;
  std::optional<dds::Participant> participant_;
  std::optional<dds::Topic<armpc_Status>> status_topic_;
  std::optional<dds::SampleReader<StatusSample>> statuses_;
  StatusSample status_;
};

}  // namespace

TEST(SecurityConfig, SecureXmlIsLoopbackXmlPlusTheSecuritySection) {
  auto body = [](std::string text) {
    text = text.substr(text.find("<CycloneDDS"));
    const auto begin = text.find("    <Security>");
    const auto end = text.find("</Security>\n");
    if (begin != std::string::npos && end != std::string::npos) text.erase(begin, end + 12 - begin);
    return text;
  };
  const std::string secure = read_text(ARMPC_SECURE_XML), plain = read_text(ARMPC_LOOPBACK_XML);
  ASSERT_NE(secure.find("<Security>"), std::string::npos);
  EXPECT_EQ(body(secure), body(plain)) << "deploy/cyclonedds/secure.xml must be loopback.xml plus <Security>";
}

TEST_F(Security, AuthorizedSupervisorTuningAndPlantMeasurementsReachTheLoop) {
  std::string text;
  ASSERT_EQ(supervise("supervisor", 0.5, &text), 0) << text << service_->log();
  StatusSample s = settle();
  EXPECT_EQ(s.alpha, 0.5);
  EXPECT_EQ(s.counters.tunings_applied, 1u);
  EXPECT_NE(service_->log().find("as-supervisor"), std::string::npos);

  ASSERT_EQ(run_plant(20, &text), 0) << text;
  s = settle();
  EXPECT_EQ(s.counters.accepted, 20u);
  EXPECT_EQ(s.counters.answered, 20u);
  EXPECT_EQ(s.alpha, 0.5);
}

TEST_F(Security, TuningFromANonSupervisorIdentityNeverReachesTheLoop) {
  const StatusSample start = settle();
  ASSERT_EQ(start.alpha, 0.0);
  // The plant's and the rogue's identities are valid, but neither may write Tuning: the supervisor
  // cannot even create its writer (the plant may read Tuning) or its topic (the rogue may not).
  for (const char* identity : {"plant", "rogue"}) {
    std::string text;
    EXPECT_NE(supervise(identity, 0.8, &text), 0) << identity << ":\n" << text;
    EXPECT_NE(text.find("Not Allowed By Security"), std::string::npos) << identity << ":\n" << text;
  }
  // The rogue with permissions that grant everything, signed by its own permissions CA: it writes,
  // the service refuses the participant (its permissions do not verify against the real CA).
  auto forged = probe("rogue", {"--tuning-alpha", "0.77", "--seconds", "8"}, pki() + "/forged");
  expect_report(forged,
                {{"participant", "created"},
                 {"tuning-writer", "created"},
                 {"measurement-writer", "created"},
                 {"matched-tuning-readers", "0"},
                 {"matched-measurement-readers", "0"},
                 {"statuses", "0"},
                 {"moves", "0"}},
                "forged");
  // The plant identity through the probe: measurements in and moves out (the probe works), its
  // Tuning writer refused.
  auto plant = probe("plant", {"--tuning-alpha", "0.66", "--seconds", "6"});
  EXPECT_EQ(plant["measurement-writer"], "created");
  EXPECT_NE(plant["tuning-writer"].find("refused"), std::string::npos) << plant["tuning-writer"];
  EXPECT_GT(std::stol(plant["moves"]), 0);
  EXPECT_GT(std::stol(plant["statuses"]), 0);

  StatusSample s = settle();
  EXPECT_EQ(s.alpha, 0.0);
  EXPECT_EQ(s.counters.tunings_applied, 0u);
  EXPECT_EQ(s.counters.rejected.bad_alpha + s.counters.rejected.not_permitted, 0u);
  EXPECT_EQ(service_->log().find("security-probe"), std::string::npos) << "a probe's Tuning reached the service";
  // The loop took tunings all along: the supervisor's goes in.
  std::string text;
  ASSERT_EQ(supervise("supervisor", 0.25, &text), 0) << text;
  s = settle();
  EXPECT_EQ(s.alpha, 0.25);
  EXPECT_EQ(s.counters.tunings_applied, 1u);
}

// The operator page's alpha slider: with the monitor's identity (read-only grants) the page says
// the slider is disabled and why, and POST /tuning is refused with the same words; with the
// supervisor's identity the page's order reaches the loop.
TEST_F(Security, TheMonitorPagesSliderNeedsTheSupervisorsCredentials) {
  ChildProcess readonly(as("monitor", {ARMPC_MONITOR_EXE, "serve", "--listen", "127.0.0.1:0"}),
                        dir_->file("monitor-ro.log"));
  const int ro = armpc::testing::served_port(readonly);
  ASSERT_GT(ro, 0) << readonly.log();
  armpc::testing::HttpReply page = events_page(ro);
  ASSERT_NE(page.body.find("\"counters\""), std::string::npos) << page.body << readonly.log();
  EXPECT_NE(page.body.find("\"enabled\":false"), std::string::npos) << page.body;
  EXPECT_NE(page.body.find("alpha slider disabled: this monitor may not write Tuning"), std::string::npos) << page.body;
  const auto refused = armpc::testing::http_request(ro, "POST", "/tuning", std::string("loop=") + loop + "&alpha=1");
  EXPECT_EQ(refused.status, 403) << refused.body;
  EXPECT_NE(refused.body.find("run armpc-monitor serve with the supervisor's credentials"), std::string::npos)
      << refused.body;

  const std::uint64_t applied = settle().counters.tunings_applied;
  ChildProcess operator_page(
      as("supervisor", {ARMPC_MONITOR_EXE, "serve", "--listen", "127.0.0.1:0", "--requester", "page"}),
      dir_->file("monitor-rw.log"));
  const int rw = armpc::testing::served_port(operator_page);
  ASSERT_GT(rw, 0) << operator_page.log();
  page = events_page(rw);
  ASSERT_NE(page.body.find("\"counters\""), std::string::npos) << page.body << operator_page.log();
  EXPECT_NE(page.body.find("\"enabled\":true"), std::string::npos) << page.body;
  const auto sent = armpc::testing::http_request(rw, "POST", "/tuning", std::string("loop=") + loop + "&alpha=1");
  EXPECT_EQ(sent.status, 200) << sent.body << operator_page.log();
  EXPECT_TRUE(eventually([&] { return poll() && status_.counters.tunings_applied > applied && status_.alpha == 1.0; },
                         std::chrono::seconds(30)))
      << service_->log();
  EXPECT_NE(service_->log().find("from 'page' applied: alpha 1"), std::string::npos) << service_->log();
  EXPECT_EQ(readonly.stop(), 0) << readonly.log();
  EXPECT_EQ(operator_page.stop(), 0) << operator_page.log();
}

TEST_F(Security, ParticipantWithoutCredentialsNeitherReadsNorWrites) {
  auto plain = probe("", {"--tuning-alpha", "0.9", "--seconds", "8"});
  // Nothing stops it locally (it has no security at all), yet it matches nobody.
  expect_report(plain,
                {{"participant", "created"},
                 {"tuning-writer", "created"},
                 {"measurement-writer", "created"},
                 {"matched-measurement-readers", "0"},
                 {"matched-tuning-readers", "0"},
                 {"matched-move-writers", "0"},
                 {"matched-status-writers", "0"},
                 {"statuses", "0"},
                 {"moves", "0"}},
                "no credentials");
  EXPECT_GT(std::stol(plain["measurements-written"]), 50);
  StatusSample s = settle();
  EXPECT_EQ(s.counters.accepted, 0u);
  EXPECT_EQ(s.counters.rejected.total(), 0u);
  EXPECT_EQ(s.counters.tunings_applied, 0u);
  EXPECT_EQ(s.alpha, 0.0);
  // Meanwhile the loop serves a plant with credentials.
  std::string text;
  EXPECT_EQ(run_plant(10, &text), 0) << text;
  s = settle();
  EXPECT_EQ(s.counters.accepted, 10u);
}
