// The operator's page in a real browser: armpc-service with two loops (the thesis plant (8.78)
// at Ts = 0.1 s), armpc-plant running both in real time, armpc-monitor serve, and headless
// Chromium (Debian's `chromium`, started here and ended by its PID) loading the page over
// loopback and driven over the DevTools protocol (headless_browser.hpp):
//   - two captures of loop `left`'s page: the trend's last interval k advances, the pixels change;
//   - the slider moved to 0.7 (its change event): the Moves of `left` read here over DDS carry
//     alpha 0.7 from then on, those of `right` keep 0;
//   - the screenshot saved to the build tree as operator.png (docs/img/operator.png is a copy);
//   - the service stopped, the page shows the loop stale.
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "clients/headless_browser.hpp"
#include "clients/monitor_http.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

// The thesis plant (8.78) with its time constants scaled by 1/10: at Ts = 0.1 s the same
// discrete plant as at Ts = 1.
const char* plant_tf = "{num_s: [1], den_s: [0.015, 0.23, 0.9, 1]}";

std::string loop_yaml(const std::string& id, double setpoint, const std::string& extra) {
  return "  - loop_id: " + id + "\n    sample_time: 0.1\n    model:\n      transfer_function: " + plant_tf +
         "\n      mu: 10\n      n: auto\n" + armpc::testing::siso_controllers_yaml +
         "    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}\n"
         "    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}\n"
         "    setpoint: " +
         std::to_string(setpoint) + "\n" + extra;
}

std::string simulation_yaml(long samples, int seed) {
  return "sample_time: 0.1\nsamples: " + std::to_string(samples) + "\nseed: " + std::to_string(seed) +
         "\nplant:\n  transfer_function: " + plant_tf +
         "\nmodel: {transfer_function: same_as_plant, mu: 10, n: auto}\n"
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n"
         "disturbances:\n  - {shape: step, output: 1, start: 60, amplitude: 0.3}\n"
         "noise: [{output: 1, variance: 1.0e-3}]\n";
}

long answered(int port, const std::string& loop) {
  std::smatch m;
  const std::string metrics = http_get(port, "/metrics");
  if (!std::regex_search(metrics, m, std::regex("armpc_loop_moves_answered_total\\{loop=\"" + loop + "\"\\} (\\d+)")))
    return 0;
  return std::stol(m[1]);
}

}  // namespace

TEST(MonitorPage, TrendsUpdateTheSliderReachesTheMovesAndAStoppedLoopShowsStale) {
  TempDir dir("monitor-page");
  const long samples = 600;
  const std::string loops = "loops:\n" +
                            loop_yaml("left", 1.0, "    performance: {window: 80, ar_order: 1, every: 20}\n") +
                            loop_yaml("right", 0.5, "");
  ChildProcess service = start_service(dir, loops);
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::Qos deep = dds::move_reader_qos(std::chrono::seconds(1));
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 4096);
  dds::SampleReader<MoveSample> moves(participant, topics.move, deep);
  ChildProcess monitor(
      {ARMPC_MONITOR_EXE, "serve", "--listen", "127.0.0.1:0", "--stale-after-ms", "1500", "--requester", "page-test"},
      dir.file("monitor.log"));
  const int port = armpc::testing::served_port(monitor);
  ASSERT_GT(port, 0) << monitor.log();
  const std::string plant_yaml =
      "mode: realtime\nloops:\n  - loop_id: left\n    simulation: " +
      dir.write("left.yaml", simulation_yaml(samples, 3)) + "\n    schedules: false\n" +
      "  - loop_id: right\n    simulation: " + dir.write("right.yaml", simulation_yaml(samples, 4)) +
      "\n    schedules: false\n";
  ChildProcess plant({ARMPC_PLANT_EXE, "--config", dir.write("plant.yaml", plant_yaml)}, dir.file("plant.log"));
  ASSERT_TRUE(
      eventually([&] { return answered(port, "left") > 20 && answered(port, "right") > 20; }, std::chrono::seconds(30)))
      << http_get(port, "/metrics") << service.log() << plant.log();

  // Two captures of the open page: the trend moves on, and so do the pixels.
  armpc::testing::HeadlessBrowser browser(ARMPC_CHROMIUM, dir.file("chromium-profile"), dir.file("chromium.log"));
  ASSERT_TRUE(browser.open("http://127.0.0.1:" + std::to_string(port) + "/loop/left", 1000, 860))
      << armpc::testing::read_text(dir.file("chromium.log"));
  auto text = [&](const std::string& id) {
    return browser.evaluate("document.getElementById('" + id + "').textContent");
  };
  auto number = [&](const std::string& id) {
    const std::string t = text(id);
    return t.empty() || !std::isdigit(static_cast<unsigned char>(t[0])) ? -1L : std::stol(t);
  };
  ASSERT_TRUE(eventually([&] { return number("last-k") > 0; })) << text("state") << monitor.log();
  EXPECT_EQ(text("state"), "running");
  EXPECT_EQ(text("loop-id"), "left");
  EXPECT_NE(text("tuning-note").find("certified switching"), std::string::npos) << text("tuning-note");
  const long first_k = number("last-k");
  const std::string first_png = browser.screenshot();
  ASSERT_TRUE(eventually([&] { return number("last-k") >= first_k + 5; }))
      << "the trend did not advance from k " << first_k;
  const std::string second_png = browser.screenshot();
  ASSERT_GT(first_png.size(), 1000u);
  EXPECT_EQ(first_png.substr(1, 3), "PNG");
  EXPECT_NE(first_png, second_png) << "the page's pixels did not change while the trend advanced";

  // The slider: moved to 0.7 (its change event, as a hand on it fires), seen in the Moves of
  // `left` read here over DDS; those of `right` keep alpha 0.
  moves.take_each([](const MoveSample&, const dds_sample_info_t&) {});
  browser.evaluate(
      "(() => { const s = document.getElementById('alpha-slider'); s.value = 0.7; s.dispatchEvent(new "
      "Event('change')); })()");
  EXPECT_TRUE(eventually([&] { return text("tuning-result").find("sent: tuning seq") != std::string::npos; }))
      << text("tuning-result") << monitor.log();
  std::map<std::string, std::vector<double>> alphas;
  EXPECT_TRUE(eventually([&] {
    moves.take_each([&](const MoveSample& m, const dds_sample_info_t&) { alphas[m.loop_id].push_back(m.alpha); });
    return !alphas["left"].empty() && alphas["left"].back() == 0.7;
  })) << service.log();
  for (const double a : alphas["right"]) EXPECT_EQ(a, 0.0) << "the other loop's alpha moved";
  EXPECT_NE(service.log().find("from 'page-test' applied: alpha 0.7"), std::string::npos) << service.log();
  EXPECT_TRUE(eventually([&] { return text("alpha") == "0.7"; })) << text("alpha");

  // The screenshot of the page, once the assessment has come and the trends show alpha's step.
  EXPECT_TRUE(
      eventually([&] { return text("performance").find("Harris") != std::string::npos; }, std::chrono::seconds(20)))
      << text("performance");
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const std::string shot = std::string(ARMPC_BINARY_DIR) + "/operator.png";
  std::ofstream(shot, std::ios::binary) << browser.screenshot();
  EXPECT_GT(std::filesystem::file_size(shot), 10000u) << shot;

  // The service gone: the page shows the loop stale, and so does /metrics.
  plant.stop();  // mid-run: its exit code says samples went unanswered, which is not the subject here
  EXPECT_EQ(service.stop(), 0) << service.log();
  EXPECT_TRUE(eventually([&] { return text("state") == "stale"; })) << text("state");
  EXPECT_NE(browser.evaluate("document.getElementById('alarms').textContent").find("stale: no Status for"),
            std::string::npos);
  EXPECT_NE(http_get(port, "/metrics").find("armpc_loop_stale{loop=\"left\"} 1"), std::string::npos);
  EXPECT_EQ(monitor.stop(), 0) << monitor.log();
}
