// armpc-supervisor against a real armpc-service: set is acknowledged through Status, refused
// orders exit 4 with the reason, a schedule is applied in order, and a second supervisor
// process continues the seq (it is not ignored as older).
#include <gtest/gtest.h>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using armpc::testing::ChildProcess;
using armpc::testing::eventually;
using armpc::testing::TempDir;

#ifdef ARMPC_SUPERVISOR_EXE
namespace {
double status_alpha(dds::SampleReader<StatusSample>& r, const std::string& loop, double& last) {
  r.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
    if (s.loop_id == loop) last = s.alpha;
  });
  return last;
}
int run(const std::vector<std::string>& args, const TempDir& dir, const std::string& log) {
  ChildProcess p(args, dir.file(log));
  const int rc = p.wait(std::chrono::seconds(60));
  if (rc != 0) std::fprintf(stderr, "%s\n", p.log().c_str());
  return rc;
}
}  // namespace

TEST(Supervisor, SetScheduleAndRefusal) {
  TempDir dir("supervisor");
  std::string loops = armpc::testing::siso_loops_yaml("free");
  loops += "  - loop_id: strict\n    sample_time: 1.0\n" + std::string(armpc::testing::siso_model_yaml) +
           armpc::testing::siso_controllers_yaml + "    certification: {require: true}\n";
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops), "--status-period-ms", "200"},
                       dir.file("service.log"));
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  double alpha = -1.0;

  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "free", "--alpha", "0.4", "--requester", "op-1"}, dir, "s1.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.4; }));
  // A second supervisor process: its seq continues from the topic's history, so it wins.
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "free", "--alpha", "0.9", "--requester", "op-2"}, dir, "s2.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.9; }));
  EXPECT_NE(service.log().find("op-2"), std::string::npos);

  // The strict loop's pair is not certified (see LoopRuntime tests): blending is refused, the limits are not.
  const int refused = run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "strict", "--alpha", "0.5"}, dir, "s3.log");
  EXPECT_EQ(refused, 4) << armpc::testing::read_text(dir.file("s3.log"));
  EXPECT_NE(armpc::testing::read_text(dir.file("s3.log")).find("not-permitted"), std::string::npos);
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "strict", "--alpha", "1"}, dir, "s4.log"), 0);

  const std::string sched = dir.write("schedule.yaml",
                                      "entries:\n  - {at: 0.0, loop: free, alpha: 0.2}\n  - {at: 0.3, loop: free, alpha: 0.7}\n");
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "schedule", sched}, dir, "s5.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.7; }));
  EXPECT_NE(armpc::testing::read_text(dir.file("s5.log")).find("alpha 0.2"), std::string::npos);

  const std::string bad = dir.write("bad.yaml", "entries:\n  - {at: 1.0, loop: free, alpha: 1.5}\n");
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "schedule", bad}, dir, "s6.log"), 2);
  EXPECT_EQ(service.stop(), 0) << service.log();
}
#endif
