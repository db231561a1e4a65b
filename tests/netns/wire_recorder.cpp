// armpc_wire_recorder: the trace of the multi-host test (tests/netns/multihost.sh), taken on the
// plant host. It records every Measurement and every Move on the wire, with the GUID of the
// writer that sent it, so a script can prove from the trace alone that each measurement was
// answered exactly once, by which service, and how long a loop went unanswered.
//
//   armpc_wire_recorder --out trace.csv [--sample-time 0.05] [--duration S]
//
// One CSV row per sample, in arrival order:
//   kind,loop,seq,writer,recv_ns,stamp_ns,u,du,y,alpha,writer_data
// kind is M (measurement) or V (move); writer is the writer's GUID (hex) or "?" when it could
// not be looked up; u is u_applied for a measurement and u(k) for a move, du and y are empty
// where they do not apply, alpha is the blend a move used (empty for a measurement); vectors are ';'-separated;
// writer_data is the writer's USER_DATA QoS as text (printable characters only; e.g. a hot-standby service's rank),
// empty if none. Runs until SIGINT/SIGTERM or --duration.
#include <pthread.h>
#include <signal.h>

#include <CLI/CLI.hpp>

#include <atomic>
#include <cinttypes>
#include <cstdio>
#include <map>
#include <string>
#include <thread>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

using namespace armpc;

namespace {

std::atomic<bool> g_stop{false};

// The topics' own QoS (so the recorder matches whatever the service offers), with a deep
// history: with keep-last 1 two moves for one loop arriving between two takes would collapse
// into one, and a double answer would go unseen. No requested deadline: a recorder never
// complains.
dds::Qos recorder_qos(dds::Qos qos) {
  dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, 256);
  dds_qset_deadline(qos.get(), DDS_INFINITY);
  return qos;
}

std::string join(const std::vector<double>& v) {
  std::string s;
  char buf[32];
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%.9g", i ? ";" : "", v[i]);
    s += buf;
  }
  return s;
}

// "GUID,user data" of a matched remote writer, cached per instance handle.
class WriterNames {
 public:
  const std::string& of(dds_entity_t reader, dds_instance_handle_t handle) {
    auto it = names_.find(handle);
    if (it != names_.end()) return it->second;
    if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, handle)) {
      std::string name;
      char buf[3];
      for (unsigned char b : ep->key.v) {
        std::snprintf(buf, sizeof buf, "%02x", b);
        name += buf;
      }
      name += ',';
      void* data = nullptr;
      std::size_t size = 0;
      if (ep->qos && dds_qget_userdata(ep->qos, &data, &size) && data) {
        for (std::size_t i = 0; i < size; ++i) {
          const char c = static_cast<const char*>(data)[i];
          if (c > ' ' && c < 127 && c != ',') name += c;
        }
        dds_free(data);
      }
      dds_builtintopic_free_endpoint(ep);
      return names_.emplace(handle, std::move(name)).first->second;
    }
    // Not cached: the match may simply not be visible yet; try again on the next sample.
    return unknown_;
  }

 private:
  std::map<dds_instance_handle_t, std::string> names_;
  const std::string unknown_ = "?,";
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"armpc_wire_recorder: every Measurement and Move with its writer, as CSV"};
  std::string out_path;
  double ts = 0.05, duration = 0.0;
  app.add_option("--out", out_path, "CSV file to write")->required();
  app.add_option("--sample-time", ts, "longest sampling interval of the loops (s): QoS of the readers")
      ->check(CLI::PositiveNumber);
  app.add_option("--duration", duration, "stop after this many seconds (0: until SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::FILE* out = std::fopen(out_path.c_str(), "w");
  if (!out) {
    std::fprintf(stderr, "armpc_wire_recorder: cannot write %s\n", out_path.c_str());
    return 2;
  }
  std::fprintf(out, "kind,loop,seq,writer,recv_ns,stamp_ns,u,du,y,alpha,writer_data\n");
  std::fflush(out);

  int rc = 0;
  try {
    const auto ts_ns = std::chrono::nanoseconds(static_cast<std::int64_t>(ts * 1e9));
    dds::Participant participant;
    dds::Topics topics(participant);
    dds::SampleReader<MeasurementSample> measurements(participant, topics.measurement,
                                                      recorder_qos(dds::measurement_qos(ts_ns)));
    dds::SampleReader<MoveSample> moves(participant, topics.move, recorder_qos(dds::move_qos(ts_ns)));
    dds::ReadCondition measurement_ready(measurements.reader()), move_ready(moves.reader());
    dds::GuardCondition stop(participant);
    dds::WaitSet waitset(participant);
    waitset.attach(measurement_ready, 1);
    waitset.attach(move_ready, 2);
    waitset.attach(stop, 0);
    std::thread waiter([&] {
      int sig = 0;
      sigwait(&signals, &sig);
      g_stop = true;
      stop.set(true);
    });
    WriterNames names;
    const std::int64_t end_ns = duration > 0 ? dds::now_ns() + static_cast<std::int64_t>(duration * 1e9) : 0;
    std::fprintf(stderr, "armpc_wire_recorder: recording to %s\n", out_path.c_str());
    while (!g_stop && (end_ns == 0 || dds::now_ns() < end_ns)) {
      waitset.wait(std::chrono::milliseconds(100));
      const std::int64_t now = dds::now_ns();
      measurements.take_each([&](const MeasurementSample& m, const dds_sample_info_t& info) {
        const std::string& w = names.of(measurements.reader().handle(), info.publication_handle);
        const std::size_t comma = w.find(',');
        std::fprintf(out, "M,%s,%" PRIu64 ",%s,%" PRId64 ",%" PRId64 ",%s,,%s,,%s\n", m.loop_id.c_str(), m.seq,
                     w.substr(0, comma).c_str(), now, m.source_stamp_ns, join(m.u_applied).c_str(), join(m.y).c_str(),
                     w.substr(comma + 1).c_str());
      });
      moves.take_each([&](const MoveSample& v, const dds_sample_info_t& info) {
        const std::string& w = names.of(moves.reader().handle(), info.publication_handle);
        const std::size_t comma = w.find(',');
        std::fprintf(out, "V,%s,%" PRIu64 ",%s,%" PRId64 ",%" PRId64 ",%s,%s,,%.9g,%s\n", v.loop_id.c_str(), v.seq,
                     w.substr(0, comma).c_str(), now, v.source_stamp_ns, join(v.u).c_str(), join(v.du).c_str(), v.alpha,
                     w.substr(comma + 1).c_str());
      });
      std::fflush(out);
    }
    if (!g_stop) pthread_kill(waiter.native_handle(), SIGTERM);
    waiter.join();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "armpc_wire_recorder: %s\n", e.what());
    rc = 1;
  }
  std::fclose(out);
  return rc;
}
