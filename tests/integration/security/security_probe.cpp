// A participant that tries everything on one loop, for the DDS Security tests: it writes
// Measurements and (optionally) a Tuning, and reads Moves and Status, with whatever identity its
// environment gives it (CYCLONEDDS_URI, ARMPC_SECURITY_DIR, ARMPC_SECURITY_IDENTITY). It reports
// what it could create and what it got, one `key: value` per line, and always exits 0 once its
// arguments are valid: the test decides what the report means.
//
//   armpc_security_probe --loop ID [--seconds 6] [--tuning-alpha A] [--no-measurements]
//
// Report keys: participant, measurement-writer, tuning-writer, move-reader, status-reader
// (created | refused: <error>), measurements-written, moves, statuses, last-status-alpha,
// matched-measurement-readers, matched-tuning-readers, matched-move-writers,
// matched-status-writers.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <thread>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

using namespace armpc;

namespace {

// Runs `emplace` (which constructs one entity in place) and reports whether DDS allowed it.
template <class Emplace>
bool attempt(const char* what, Emplace&& emplace) {
  try {
    emplace();
    std::printf("%s: created\n", what);
    return true;
  } catch (const std::exception& e) {
    std::printf("%s: refused: %s\n", what, e.what());
    return false;
  }
}

// One topic and one endpoint on it, each created on its own, so that one refusal does not hide
// the others.
template <class Wire, class Endpoint>
struct Attempted {
  std::optional<dds::Topic<Wire>> topic;
  std::optional<Endpoint> endpoint;
  // The topic (reported as `topic_what`), then, if DDS allowed it, the endpoint (as `what`).
  void open(const dds::Participant& p, const char* topic_what, const char* what, const dds::Qos& qos) {
    if (attempt(topic_what, [&] { topic.emplace(p); })) attempt(what, [&] { endpoint.emplace(p, *topic, qos); });
  }
};

}  // namespace

int main(int argc, char** argv) {
  std::string loop;
  double seconds = 6.0, tuning_alpha = -1.0;
  bool measurements = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--loop" && i + 1 < argc) loop = argv[++i];
    else if (a == "--seconds" && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (a == "--tuning-alpha" && i + 1 < argc) tuning_alpha = std::atof(argv[++i]);
    else if (a == "--no-measurements") measurements = false;
    else {
      std::fprintf(stderr, "usage: %s --loop ID [--seconds S] [--tuning-alpha A] [--no-measurements]\n", argv[0]);
      return 2;
    }
  }
  if (loop.empty() || !(seconds > 0.0)) {
    std::fprintf(stderr, "%s: --loop and a positive --seconds are required\n", argv[0]);
    return 2;
  }
  std::setvbuf(stdout, nullptr, _IOLBF, 0);

  std::optional<dds::Participant> participant;
  if (!attempt("participant", [&] { participant.emplace(); })) return 0;
  const dds::Participant& p = *participant;
  const auto ts = std::chrono::seconds(1);
  Attempted<armpc_Measurement, dds::SampleWriter<MeasurementSample>> measurement;
  Attempted<armpc_Tuning, dds::SampleWriter<TuningSample>> tuning;
  Attempted<armpc_Move, dds::SampleReader<MoveSample>> move;
  Attempted<armpc_Status, dds::SampleReader<StatusSample>> status;
  if (measurements) measurement.open(p, "measurement-topic", "measurement-writer", dds::measurement_qos(ts));
  if (tuning_alpha >= 0.0) tuning.open(p, "tuning-topic", "tuning-writer", dds::tuning_qos());
  move.open(p, "move-topic", "move-reader", dds::move_qos(ts));
  status.open(p, "status-topic", "status-reader", dds::status_qos(std::chrono::seconds(3)));
  auto& measurement_writer = measurement.endpoint;
  auto& tuning_writer = tuning.endpoint;
  auto& move_reader = move.endpoint;
  auto& status_reader = status.endpoint;

  if (tuning_writer) {
    // Transient-local: a service that matches later still gets it.
    TuningSample t;
    t.loop_id = loop;
    t.seq = static_cast<std::uint64_t>(dds::now_ns() / 1000);
    t.source_stamp_ns = dds::now_ns();
    t.requester = "security-probe";
    t.alpha = tuning_alpha;
    tuning_writer->write(t);
  }
  MeasurementSample m;
  m.loop_id = loop;
  m.y = {0.0};
  m.u_applied = {0.0};
  long written = 0, moves = 0, statuses = 0;
  double last_alpha = -1.0;
  const std::int64_t end = dds::now_ns() + static_cast<std::int64_t>(seconds * 1e9);
  while (dds::now_ns() < end) {
    if (measurement_writer) {
      m.seq = static_cast<std::uint64_t>(++written);
      m.source_stamp_ns = dds::now_ns();
      measurement_writer->write(m);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (move_reader)
      move_reader->take_each([&](const MoveSample& mv, const dds_sample_info_t&) { moves += mv.loop_id == loop; });
    if (status_reader)
      status_reader->take_each([&](const StatusSample& s, const dds_sample_info_t&) {
        if (s.loop_id != loop) return;
        ++statuses;
        last_alpha = s.alpha;
      });
  }
  std::printf("measurements-written: %ld\nmoves: %ld\nstatuses: %ld\nlast-status-alpha: %g\n", written, moves, statuses,
              last_alpha);
  std::printf(
      "matched-measurement-readers: %d\n",
      measurement_writer ? static_cast<int>(measurement_writer->writer().publication_matched().current_count) : -1);
  std::printf("matched-tuning-readers: %d\n",
              tuning_writer ? static_cast<int>(tuning_writer->writer().publication_matched().current_count) : -1);
  std::printf("matched-move-writers: %d\n",
              move_reader ? static_cast<int>(move_reader->reader().subscription_matched().current_count) : -1);
  std::printf("matched-status-writers: %d\n",
              status_reader ? static_cast<int>(status_reader->reader().subscription_matched().current_count) : -1);
  return 0;
}
