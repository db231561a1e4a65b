// armpc-monitor serve against a running service with two loops, driven lock-step by this test:
// GET /metrics is valid Prometheus text (parsed here by a small parser of the exposition
// format: HELP and TYPE before each family's samples, names and labels by the grammar, numeric
// values, cumulative histogram buckets ending in +Inf = _count), its counters are the loops'
// (20 measurements each, two controllers per move), and the overview page names both loops
// and loads nothing (no script).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "clients/monitor_http.hpp"
#include "wire_peer.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

struct Sample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0.0;
};

// The text exposition format, strictly: returns the samples, or fails the test naming the line.
std::vector<Sample> parse_prometheus(const std::string& text, std::map<std::string, std::string>& types) {
  static const std::regex help(R"(# HELP ([a-zA-Z_:][a-zA-Z0-9_:]*) .+)");
  static const std::regex type(R"(# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|histogram|summary|untyped))");
  static const std::regex sample(R"(([a-zA-Z_:][a-zA-Z0-9_:]*)(\{(.*)\})? (\S+))");
  static const std::regex label(R"(([a-zA-Z_][a-zA-Z0-9_]*)="((?:[^"\\\n]|\\\\|\\"|\\n)*)\"(,|$))");
  std::vector<Sample> out;
  std::set<std::string> helped;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::smatch m;
    if (line.empty()) continue;
    if (std::regex_match(line, m, help)) {
      helped.insert(m[1]);
      continue;
    }
    if (std::regex_match(line, m, type)) {
      EXPECT_TRUE(helped.count(m[1])) << "line " << number << ": TYPE before HELP";
      EXPECT_FALSE(types.count(m[1])) << "line " << number << ": a second TYPE for " << m[1];
      types[m[1]] = m[2];
      continue;
    }
    EXPECT_NE(line[0], '#') << "line " << number << ": a comment that is neither HELP nor TYPE: " << line;
    if (!std::regex_match(line, m, sample)) {
      ADD_FAILURE() << "line " << number << ": not a sample: " << line;
      continue;
    }
    Sample s;
    s.name = m[1];
    std::string rest = m[3];
    while (!rest.empty()) {
      std::smatch l;
      if (!std::regex_search(rest, l, label) || l.position(0) != 0) {
        ADD_FAILURE() << "line " << number << ": bad labels: " << line;
        break;
      }
      s.labels[l[1]] = l[2];
      rest = l.suffix();
    }
    const std::string v = m[4];
    try {
      std::size_t used = 0;
      s.value = v == "+Inf" ? INFINITY : v == "-Inf" ? -INFINITY : std::stod(v, &used);
      if (used != 0) {
        EXPECT_EQ(used, v.size()) << "line " << number;
      }
    } catch (const std::exception&) {
      ADD_FAILURE() << "line " << number << ": value " << v;
    }
    std::string family = s.name;
    for (const char* suffix : {"_bucket", "_sum", "_count"})
      if (!types.count(family) && family.size() > std::strlen(suffix) &&
          family.compare(family.size() - std::strlen(suffix), std::string::npos, suffix) == 0)
        family.resize(family.size() - std::strlen(suffix));
    EXPECT_TRUE(types.count(family)) << "line " << number << ": sample before its TYPE: " << line;
    if (types[family] == "counter") {
      EXPECT_GE(s.value, 0.0) << line;
    }
    out.push_back(s);
  }
  return out;
}

double value_of(const std::vector<Sample>& samples, const std::string& name,
                const std::map<std::string, std::string>& labels) {
  for (const auto& s : samples) {
    if (s.name != name) continue;
    bool match = true;
    for (const auto& [k, v] : labels) match &= s.labels.count(k) && s.labels.at(k) == v;
    if (match) return s.value;
  }
  return NAN;
}

}  // namespace

TEST(MonitorServe, MetricsAreValidPrometheusTextWithTheLoopsCountersAndThePageNamesThem) {
  TempDir dir("monitor-serve");
  const std::string loops = armpc::testing::siso_loops_yaml("left") +
                            armpc::testing::siso_loops_yaml("right").substr(std::string("loops:\n").size());
  ChildProcess service = start_service(dir, loops);
  WirePeer peer;
  ASSERT_TRUE(peer.matched()) << service.log();
  ChildProcess monitor({ARMPC_MONITOR_EXE, "serve", "--listen", "127.0.0.1:0"}, dir.file("monitor.log"));
  const int port = armpc::testing::served_port(monitor);
  ASSERT_GT(port, 0) << monitor.log();
  // The monitor has discovered the service (its Status is in /metrics) before the first sample.
  ASSERT_TRUE(eventually([&] {
    return http_get(port, "/metrics").find("armpc_loop_state{loop=\"right\"") != std::string::npos;
  })) << monitor.log();
  // Its Move reader may match later than its Status reader (on a loaded machine the first moves
  // went by before it did): warm up until it has seen a move of each loop, then count 20 more.
  std::map<std::string, double> u{{"left", 0.0}, {"right", 0.0}};
  std::uint64_t seq = 0;
  auto step_both = [&] {
    ++seq;
    for (const std::string loop : {"left", "right"}) {
      const auto answer = peer.step(loop, seq, 0.1, u[loop]);
      if (!answer) return false;
      u[loop] = answer->u[0];
    }
    return true;
  };
  std::map<std::string, std::string> types;
  std::vector<Sample> samples;
  auto moves_seen = [&](const std::string& loop) {
    types.clear();
    samples = parse_prometheus(http_get(port, "/metrics"), types);
    return value_of(samples, "armpc_loop_solve_seconds_count", {{"loop", loop}});
  };
  bool seen = false;
  while (!seen && seq < 50) {
    ASSERT_TRUE(step_both()) << service.log();
    seen =
        eventually([&] { return moves_seen("left") >= 1 && moves_seen("right") >= 1; }, std::chrono::milliseconds(500));
  }
  ASSERT_TRUE(seen) << "the monitor saw no Move in " << seq << " intervals\n" << monitor.log();
  const std::uint64_t warm = seq;
  // The warm-up's last moves may still be on their way to the monitor: count from a steady page.
  std::map<std::string, double> before;
  for (std::map<std::string, double> again; before.empty() || before != again;) {
    before = again;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    again = {{"left", moves_seen("left")}, {"right", moves_seen("right")}};
  }
  // Paced as a fast loop would be (40 Hz): the monitor keeps move_reader_depth (8) Moves a loop
  // between its polls, and a loaded machine or a /metrics render stalls those polls; unpaced,
  // lock-step here ran at over 1 kHz and the monitor saw 16 of 20.
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(step_both()) << service.log();
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }

  // One /metrics page that shows all of it: the 20 Moves of each loop and their Status.
  ASSERT_TRUE(eventually([&] {
    const double left = moves_seen("left");  // refreshes samples
    bool all = left == before["left"] + 20 &&
               value_of(samples, "armpc_loop_solve_seconds_count", {{"loop", "right"}}) == before["right"] + 20;
    for (const std::string loop : {"left", "right"})
      all = all &&
            value_of(samples, "armpc_loop_moves_answered_total", {{"loop", loop}}) == static_cast<double>(warm + 20);
    return all;
  })) << http_get(port, "/metrics")
      << monitor.log();
  for (const std::string loop : {"left", "right"}) {
    EXPECT_EQ(value_of(samples, "armpc_loop_measurements_accepted_total", {{"loop", loop}}),
              static_cast<double>(warm + 20));
    EXPECT_EQ(value_of(samples, "armpc_loop_state", {{"loop", loop}, {"state", "running"}}), 1);
    EXPECT_EQ(value_of(samples, "armpc_loop_state", {{"loop", loop}, {"state", "holding"}}), 0);
    EXPECT_EQ(value_of(samples, "armpc_loop_stale", {{"loop", loop}}), 0);
    // Unconstrained loops: both controllers' moves by the linear gain, 2 per Move the monitor saw.
    EXPECT_EQ(value_of(samples, "armpc_loop_solver_path_total", {{"loop", loop}, {"path", "unconstrained"}}),
              2 * (before[loop] + 20));
  }
  EXPECT_EQ(types["armpc_loop_solve_seconds"], "histogram");
  EXPECT_EQ(types["armpc_loop_moves_answered_total"], "counter");
  // Histograms: buckets cumulative, ending in +Inf equal to _count.
  for (const std::string family : {"armpc_loop_solve_seconds", "armpc_loop_measurement_to_move_seconds"})
    for (const std::string loop : {"left", "right"}) {
      double last = 0.0;
      bool inf = false;
      for (const auto& s : samples)
        if (s.name == family + "_bucket" && s.labels.at("loop") == loop) {
          EXPECT_GE(s.value, last) << family;
          last = s.value;
          inf = s.labels.at("le") == "+Inf";
        }
      EXPECT_TRUE(inf) << family << ": the last bucket is le=\"+Inf\"";
      EXPECT_EQ(last, value_of(samples, family + "_count", {{"loop", loop}}));
    }

  const std::string page = http_get(port, "/");
  EXPECT_NE(page.find("<a href=\"/loop/left\">left</a>"), std::string::npos) << page;
  EXPECT_NE(page.find("<a href=\"/loop/right\">right</a>"), std::string::npos) << page;
  EXPECT_EQ(page.find("<script"), std::string::npos) << "no script: nothing to load from elsewhere";
  EXPECT_EQ(monitor.stop(), 0) << monitor.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}
