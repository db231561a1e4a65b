// armpc-monitor against a real armpc-service and armpc-plant: `record --csv` writes the Status
// samples the service published (compared field by field with the ones this test received,
// matched by Status seq, and the final counters and alpha), and `plot` turns the recording
// into a PNG.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "../../support/csv.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using namespace armpc::testing;

#ifdef ARMPC_MONITOR_EXE
namespace {

using Table = armpc::testing::TextCsv;
Table read_table(const std::string& path) { return armpc::testing::read_text_csv(path); }

std::string simulation_yaml(long samples) {
  return "sample_time: 1.0\nsamples: " + std::to_string(samples) +
         "\nseed: 5\n"
         "plant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n"
         "model: {transfer_function: same_as_plant, mu: 10, n: auto}\n"
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n"
         "setpoint: [{k: 3, r: [1.0]}]\n"
         "alpha: [{k: 20, value: 0.3}, {k: 40, value: 0.8}]\n";
}

// The service of these tests: loop "mon", a Status every 100 ms.
std::vector<std::string> service_args(const TempDir& dir) {
  return {ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", armpc::testing::siso_loops_yaml("mon")),
          "--status-period-ms", "100"};
}

// A Status reader's QoS that keeps every sample of a test run.
dds::Qos deep_status_qos() {
  dds::Qos deep = dds::status_qos(std::chrono::seconds(3));
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 4096);
  return deep;
}

}  // namespace

TEST(Monitor, RecordsWhatTheServicePublishedAndPlotsIt) {
  TempDir dir("monitor");
  const long samples = 60;
  ChildProcess service(service_args(dir), dir.file("service.log"));
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, deep_status_qos());
  std::map<std::uint64_t, StatusSample> published;  // by Status seq
  auto poll = [&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id == "mon") published[s.seq] = s;
    });
  };
  ASSERT_TRUE(eventually([&] {
    poll();
    return !published.empty();
  })) << service.log();

  const std::string csv = dir.file("recording.csv");
  ChildProcess monitor({ARMPC_MONITOR_EXE, "record", "--csv", csv}, dir.file("monitor.log"));
  // The monitor records from its first Status on (rows are flushed as they arrive): a lock-step
  // run of 60 samples may be over before a monitor started with it has even matched the topic.
  ASSERT_TRUE(eventually([&] { return read_table(csv).rows.size() >= 1; })) << monitor.log();
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", "mon", "--simulation", dir.write("sim.yaml", simulation_yaml(samples)),
                      "--mode", "lockstep", "--timeout", "5"},
                     dir.file("plant.log"));
  while (plant.running()) {
    poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(plant.wait(std::chrono::seconds(0)), 0) << plant.log();
  ASSERT_TRUE(eventually([&] {
    poll();
    return published.rbegin()->second.counters.answered == static_cast<std::uint64_t>(samples);
  })) << service.log();
  // A few more periodic Status samples, so the monitor has surely seen the final counts too.
  const std::uint64_t final_seq = published.rbegin()->first;
  ASSERT_TRUE(eventually([&] {
    poll();
    return published.rbegin()->first >= final_seq + 3;
  }));
  EXPECT_EQ(monitor.stop(), 0) << monitor.log();
  poll();

  const Table t = read_table(csv);
  ASSERT_FALSE(t.rows.empty()) << monitor.log();
  const std::size_t c_loop = t.col("loop"), c_seq = t.col("status_seq"), c_alpha = t.col("alpha"),
                    c_state = t.col("state"), c_accepted = t.col("accepted"), c_answered = t.col("answered"),
                    c_tunings = t.col("tunings_applied"), c_setpoints = t.col("setpoints_applied"),
                    c_missed = t.col("deadline_missed");
  std::size_t matched = 0;
  std::uint64_t last_seq = 0, last_answered = 0;
  const std::vector<std::string>* last = nullptr;
  for (const auto& row : t.rows) {
    ASSERT_EQ(row.size(), t.header.size());
    ASSERT_EQ(row[c_loop], "mon");
    const std::uint64_t seq = std::stoull(row[c_seq]);
    EXPECT_GT(seq, last_seq);  // in the service's order, none twice
    last_seq = seq;
    const std::uint64_t answered = std::stoull(row[c_answered]);
    EXPECT_GE(answered, last_answered);
    last_answered = answered;
    last = &row;
    const auto it = published.find(seq);
    if (it == published.end()) continue;  // keep-last 1: either side may skip a sample
    ++matched;
    const StatusSample& s = it->second;
    EXPECT_EQ(std::stod(row[c_alpha]), s.alpha) << "seq " << seq;
    EXPECT_EQ(row[c_state], to_string(s.state)) << "seq " << seq;
    EXPECT_EQ(std::stoull(row[c_accepted]), s.counters.accepted) << "seq " << seq;
    EXPECT_EQ(answered, s.counters.answered) << "seq " << seq;
    EXPECT_EQ(std::stoull(row[c_tunings]), s.counters.tunings_applied) << "seq " << seq;
    EXPECT_EQ(std::stoull(row[c_setpoints]), s.counters.setpoints_applied) << "seq " << seq;
    EXPECT_EQ(std::stoull(row[c_missed]), s.counters.deadline_missed) << "seq " << seq;
  }
  EXPECT_GE(matched, t.rows.size() / 2) << "the recording and the service's Status hardly overlap";
  // The final state, as the service published it: all answered, alpha 0.8 after two Tunings.
  ASSERT_NE(last, nullptr);
  const StatusSample& fin = published.rbegin()->second;
  EXPECT_EQ(std::stoull((*last)[c_answered]), static_cast<std::uint64_t>(samples));
  EXPECT_EQ(std::stoull((*last)[c_accepted]), fin.counters.accepted);
  EXPECT_EQ(std::stod((*last)[c_alpha]), 0.8);
  EXPECT_EQ(fin.alpha, 0.8);
  EXPECT_EQ(std::stoull((*last)[c_tunings]), 2u);
  EXPECT_EQ(std::stoull((*last)[c_setpoints]), fin.counters.setpoints_applied);
  // Alpha steps 0 -> 0.3 -> 0.8 appear in the recording in that order.
  std::vector<double> alphas;
  for (const auto& row : t.rows)
    if (alphas.empty() || alphas.back() != std::stod(row[c_alpha])) alphas.push_back(std::stod(row[c_alpha]));
  EXPECT_EQ(alphas, (std::vector<double>{0.0, 0.3, 0.8}));

  // plot: one PNG for the loop, a real one.
  ChildProcess plot({ARMPC_MONITOR_EXE, "plot", csv, "--out", dir.path().string()}, dir.file("plot.log"));
  ASSERT_EQ(plot.wait(std::chrono::seconds(60)), 0) << plot.log();
  const std::string png = dir.file("monitor-mon.png");
  ASSERT_TRUE(std::filesystem::exists(png)) << plot.log();
  EXPECT_GT(std::filesystem::file_size(png), 2000u);
  std::ifstream in(png, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(Monitor, PlotOfAMissingOrEmptyRecordingFails) {
  TempDir dir("monitor-bad");
  ChildProcess missing({ARMPC_MONITOR_EXE, "plot", dir.file("nothing.csv"), "--out", dir.path().string()},
                       dir.file("missing.log"));
  EXPECT_EQ(missing.wait(std::chrono::seconds(30)), 2);
  const std::string empty = dir.write("empty.csv", "time_s,loop,state,alpha\n");
  ChildProcess none({ARMPC_MONITOR_EXE, "plot", empty, "--out", dir.path().string()}, dir.file("empty.log"));
  EXPECT_EQ(none.wait(std::chrono::seconds(30)), 1);
  EXPECT_NE(none.log().find("no Status rows"), std::string::npos) << none.log();
}
#endif

#ifdef ARMPC_MONITOR_EXE
namespace {

// Loop ids a peer on the domain may put in a Measurement, each meant to run `touch MARKER`
// through a recording and its plot (gnuplot's `system`, its `<` shell pipe, the shell's
// `$(...)` and backquotes), or to break the recording's rows (a comma, a newline) or leave the
// plot directory (`..`). None is an identifier.
std::vector<std::string> hostile_loop_ids(const std::string& marker) {
  return {"x'; print system('touch " + marker + "'); '",  // into set output '...'
          "x'; touch " + marker + "; echo '",             // into "< grep -F -- ',LOOP,' ..."
          "x\"; touch " + marker + "; \"",
          "$(touch " + marker + ")",
          "`touch " + marker + "`",
          "a,b;touch " + marker,
          "line\nbreak;touch " + marker,
          "../../x"};
}

}  // namespace

// A crafted loop id once ran a shell command on the monitoring host: the service answered the
// unknown id with a faulted Status carrying it, `record` wrote it, and `plot` pasted it into
// the gnuplot script. Now the service never echoes an id that is not an identifier, the
// monitor drops such Status samples, and the plot gets its data through files and arguments.
TEST(Monitor, HostileLoopIdsFromTheWireRunNothingAndLeaveThePlotIntact) {
  TempDir dir("hostile");
  const std::string marker = dir.file("pwned");
  const auto hostile = hostile_loop_ids(marker);
  for (const auto& id : hostile) ASSERT_LE(id.size(), loop_id_max_length) << id;
  ChildProcess service(service_args(dir), dir.file("service.log"));
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, deep_status_qos());
  std::set<std::string> status_ids;
  auto poll = [&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) { status_ids.insert(s.loop_id); });
  };
  ASSERT_TRUE(eventually([&] {
    poll();
    return status_ids.count("mon") > 0;
  })) << service.log();

  const std::string csv = dir.file("recording.csv");
  ChildProcess monitor({ARMPC_MONITOR_EXE, "record", "--csv", csv}, dir.file("monitor.log"));
  ASSERT_TRUE(eventually([&] { return read_table(csv).rows.size() >= 1; })) << monitor.log();

  // The crafted Measurements, then one for an unknown but well-formed id: its faulted Status
  // arriving means the ones before it were taken too (one writer, reliable, in order).
  dds::SampleWriter<MeasurementSample> measurements(participant, topics.measurement,
                                                    dds::measurement_qos(std::chrono::seconds(1)));
  ASSERT_TRUE(eventually([&] { return measurements.writer().publication_matched().current_count > 0; }))
      << service.log();
  auto measurement = [](const std::string& id) {
    MeasurementSample m;
    m.loop_id = id;
    m.seq = 1;
    m.source_stamp_ns = dds::now_ns();
    m.y = {0.0};
    m.u_applied = {0.0};
    return m;
  };
  for (const auto& id : hostile) measurements.write(measurement(id));
  measurements.write(measurement("ghost-loop"));
  ASSERT_TRUE(eventually([&] {
    poll();
    return status_ids.count("ghost-loop") > 0;
  })) << service.log();
  for (const auto& id : hostile) EXPECT_EQ(status_ids.count(id), 0u) << "a Status echoed the id " << id;
  ASSERT_TRUE(eventually([&] {
    const Table tab = read_table(csv);
    for (const auto& row : tab.rows)
      if (row.size() > 1 && row[1] == "ghost-loop") return true;
    return false;
  })) << monitor.log();
  EXPECT_EQ(monitor.stop(), 0) << monitor.log();

  // The recording holds the well-formed ids only, in whole rows.
  const Table recorded = read_table(csv);
  for (const auto& row : recorded.rows) {
    EXPECT_EQ(row.size(), recorded.header.size());
    if (row.size() > 1) {
      EXPECT_TRUE(row[1] == "mon" || row[1] == "ghost-loop") << row[1];
    }
  }
  // Whatever the recording holds, the plot must not run it.
  ChildProcess plot({ARMPC_MONITOR_EXE, "plot", csv, "--out", dir.path().string()}, dir.file("plot.log"));
  const int plotted = plot.wait(std::chrono::seconds(60));
  EXPECT_FALSE(std::filesystem::exists(marker)) << "a loop id ran a command";
  ASSERT_EQ(plotted, 0) << plot.log();
  for (const char* png : {"monitor-mon.png", "monitor-ghost-loop.png"}) {
    ASSERT_TRUE(std::filesystem::exists(dir.file(png))) << png << "\n" << plot.log();
    EXPECT_GT(std::filesystem::file_size(dir.file(png)), 2000u);
  }
  EXPECT_NE(service.log().find("refused"), std::string::npos) << service.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// A recording can come from anywhere (an old monitor, a copied file): `plot` checks each row's
// loop id itself, names the refused rows by line, plots the rest, and runs nothing.
TEST(Monitor, PlotRefusesHostileRowsOfARecordingAndPlotsTheRest) {
  TempDir dir("hostile-csv");
  const std::string marker = dir.file("pwned");
  std::string text =
      "time_s,loop,state,alpha,controller_low,controller_high,accepted,answered,rejected,tunings_applied,"
      "setpoints_applied,solver_fallbacks,deadline_missed\n";
  for (int k = 0; k < 20; ++k)
    text += std::to_string(0.1 * k) + ",good-loop,running," + (k < 10 ? "0" : "0.5") + ",0,1," + std::to_string(k) +
            "," + std::to_string(k) + ",0,1,0,0,0\n";
  for (const auto& id : hostile_loop_ids(marker))
    if (id.find_first_of(",\n") == std::string::npos) text += "2.5," + id + ",faulted,0,0,0,0,0,1,0,0,0,0\n";
  const std::string csv = dir.write("recording.csv", text);
  ChildProcess plot({ARMPC_MONITOR_EXE, "plot", csv, "--out", dir.path().string()}, dir.file("plot.log"));
  EXPECT_EQ(plot.wait(std::chrono::seconds(60)), 2) << plot.log();
  EXPECT_FALSE(std::filesystem::exists(marker)) << "a loop id ran a command\n" << plot.log();
  EXPECT_NE(plot.log().find(csv + ":22: loop: row refused: loop id \"x'; print system("), std::string::npos)
      << plot.log();
  ASSERT_TRUE(std::filesystem::exists(dir.file("monitor-good-loop.png"))) << plot.log();
  EXPECT_GT(std::filesystem::file_size(dir.file("monitor-good-loop.png")), 2000u);
  // Only the one PNG: nothing was written under a crafted name.
  long pngs = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path()))
    pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 1);
}
#endif
