// Raw Cyclone DDS ping-pong of one 2x2 loop: the ping side writes an armpc_Measurement
// (y[2], u_applied[2]) and waits for the armpc_Move (du[2], u[2], two controllers) that
// answers it. Plain C API and generated types only, no service/dds, so the figure is the
// floor any armpc round trip is compared with.
//
//   dds_pingpong [round_trips] [--in-process | --two-processes]
//
// --two-processes (default) forks the pong side before DDS starts, so samples cross the
// loopback network; --in-process puts both participants in one process, where Cyclone
// delivers locally. Prints p50, p90, p99, max and mean round-trip times in microseconds.
#include <dds/dds.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "armpc.h"

namespace {

void die(const char* call, dds_return_t rc) {
  std::fprintf(stderr, "dds_pingpong: %s: %s\n", call, dds_strretcode(rc));
  std::exit(2);
}

dds_entity_t checked(dds_entity_t e, const char* call) {
  if (e < 0) {
    die(call, e);
  }
  return e;
}

// The production QoS (service/dds/qos.cpp) without deadline and lifespan, which only add
// bookkeeping that a floor should not include.
dds_qos_t* pingpong_qos() {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

struct Endpoints {
  dds_entity_t participant;
  dds_entity_t reader;
  dds_entity_t writer;
  dds_entity_t waitset;
};

// Reader of one type, writer of the other, and a waitset on the reader's data.
Endpoints open_endpoints(const dds_topic_descriptor_t* read_desc, const char* read_name,
                         const dds_topic_descriptor_t* write_desc, const char* write_name) {
  Endpoints e{};
  e.participant = checked(dds_create_participant(DDS_DOMAIN_DEFAULT, nullptr, nullptr), "dds_create_participant");
  dds_qos_t* q = pingpong_qos();
  const dds_entity_t read_topic =
      checked(dds_create_topic(e.participant, read_desc, read_name, nullptr, nullptr), "dds_create_topic");
  const dds_entity_t write_topic =
      checked(dds_create_topic(e.participant, write_desc, write_name, nullptr, nullptr), "dds_create_topic");
  e.reader = checked(dds_create_reader(e.participant, read_topic, q, nullptr), "dds_create_reader");
  e.writer = checked(dds_create_writer(e.participant, write_topic, q, nullptr), "dds_create_writer");
  dds_delete_qos(q);
  e.waitset = checked(dds_create_waitset(e.participant), "dds_create_waitset");
  const dds_entity_t cond = checked(dds_create_readcondition(e.reader, DDS_ANY_STATE), "dds_create_readcondition");
  const dds_return_t rc = dds_waitset_attach(e.waitset, cond, 0);
  if (rc < 0) {
    die("dds_waitset_attach", rc);
  }
  return e;
}

void wait_for_match(dds_entity_t writer, dds_entity_t reader) {
  const dds_time_t give_up = dds_time() + DDS_SECS(30);
  for (;;) {
    dds_publication_matched_status_t pm;
    dds_subscription_matched_status_t sm;
    if (dds_get_publication_matched_status(writer, &pm) < 0 || dds_get_subscription_matched_status(reader, &sm) < 0) {
      die("matching", DDS_RETCODE_ERROR);
    }
    if (pm.current_count > 0 && sm.current_count > 0) {
      return;
    }
    if (dds_time() > give_up) {
      die("matching", DDS_RETCODE_TIMEOUT);
    }
    dds_sleepfor(DDS_MSECS(5));
  }
}

// Answers every measurement until stop_seq arrives (seq 0 means run until killed).
void run_pong(uint64_t stop_seq) {
  Endpoints e = open_endpoints(&armpc_Measurement_desc, "armpc_Measurement", &armpc_Move_desc, "armpc_Move");
  armpc_Measurement m{};
  void* buf[1] = {&m};
  dds_sample_info_t info;
  double du[2] = {0.0, 0.0};
  double u[2] = {0.0, 0.0};
  armpc_ControllerSolve solves[2] = {{0, armpc_SOLVER_PATH_SHORTCUT, armpc_SOLVER_STATUS_SOLVED, 0, 100},
                                     {1, armpc_SOLVER_PATH_ACTIVE_SET, armpc_SOLVER_STATUS_SOLVED, 2, 900}};
  armpc_Move move{};
  move.du = dds_sequence_double{2, 2, du, false};
  move.u = dds_sequence_double{2, 2, u, false};
  move.controllers = dds_sequence_armpc_ControllerSolve{2, 2, solves, false};
  move.state = armpc_LOOP_STATE_RUNNING;
  for (;;) {
    if (dds_waitset_wait(e.waitset, nullptr, 0, DDS_SECS(60)) <= 0) {
      break;  // nothing for a minute: the ping side is gone
    }
    while (dds_take(e.reader, buf, &info, 1, 1) == 1) {
      if (!info.valid_data) {
        continue;
      }
      std::memcpy(move.loop_id, m.loop_id, sizeof move.loop_id);
      move.seq = m.seq;
      move.measurement_stamp_ns = m.source_stamp_ns;
      move.source_stamp_ns = dds_time();
      for (uint32_t i = 0; i < 2 && i < m.u_applied._length; ++i) {
        u[i] = m.u_applied._buffer[i];
      }
      const dds_return_t rc = dds_write(e.writer, &move);
      if (rc < 0) {
        die("dds_write", rc);
      }
      if (stop_seq != 0 && m.seq == stop_seq) {
        dds_sample_free(&m, &armpc_Measurement_desc, DDS_FREE_CONTENTS);
        dds_delete(e.participant);
        return;
      }
    }
  }
  dds_sample_free(&m, &armpc_Measurement_desc, DDS_FREE_CONTENTS);
  dds_delete(e.participant);
}

double percentile(const std::vector<double>& sorted, double p) {
  const std::size_t i = static_cast<std::size_t>(p * static_cast<double>(sorted.size() - 1) + 0.5);
  return sorted[std::min(i, sorted.size() - 1)];
}

// Runs warmup + round_trips exchanges and returns the measured round trips in us.
std::vector<double> run_ping(int warmup, int round_trips) {
  Endpoints e = open_endpoints(&armpc_Move_desc, "armpc_Move", &armpc_Measurement_desc, "armpc_Measurement");
  wait_for_match(e.writer, e.reader);
  double y[2] = {0.5, -0.5};
  double u_applied[2] = {1.0, 2.0};
  armpc_Measurement m{};
  std::strcpy(m.loop_id, "pingpong-2x2");
  m.y = dds_sequence_double{2, 2, y, false};
  m.u_applied = dds_sequence_double{2, 2, u_applied, false};
  m.quality = armpc_QUALITY_GOOD;
  armpc_Move move{};
  void* buf[1] = {&move};
  dds_sample_info_t info;
  std::vector<double> rtt_us;
  rtt_us.reserve(static_cast<std::size_t>(round_trips));
  for (int k = 1; k <= warmup + round_trips; ++k) {
    m.seq = static_cast<uint64_t>(k);
    const dds_time_t t0 = dds_time();
    m.source_stamp_ns = t0;
    dds_return_t rc = dds_write(e.writer, &m);
    if (rc < 0) {
      die("dds_write", rc);
    }
    bool answered = false;
    while (!answered) {
      rc = dds_waitset_wait(e.waitset, nullptr, 0, DDS_SECS(10));
      if (rc <= 0) {
        std::fprintf(stderr, "dds_pingpong: no answer to seq %d\n", k);
        std::exit(3);
      }
      while (dds_take(e.reader, buf, &info, 1, 1) == 1) {
        answered = answered || (info.valid_data && move.seq == m.seq);
      }
    }
    const dds_time_t t1 = dds_time();
    if (k > warmup) {
      rtt_us.push_back(static_cast<double>(t1 - t0) / 1e3);
    }
  }
  dds_sample_free(&move, &armpc_Move_desc, DDS_FREE_CONTENTS);
  dds_delete(e.participant);
  return rtt_us;
}

void report(const char* mode, std::vector<double> rtt_us) {
  std::sort(rtt_us.begin(), rtt_us.end());
  double sum = 0.0;
  for (double v : rtt_us) {
    sum += v;
  }
  std::printf("%-14s n=%zu  p50=%.1f us  p90=%.1f us  p99=%.1f us  max=%.1f us  mean=%.1f us\n", mode, rtt_us.size(),
              percentile(rtt_us, 0.50), percentile(rtt_us, 0.90), percentile(rtt_us, 0.99), rtt_us.back(),
              sum / static_cast<double>(rtt_us.size()));
}

}  // namespace

int main(int argc, char** argv) {
  int round_trips = 10000;
  bool in_process = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--in-process") == 0) {
      in_process = true;
    } else if (std::strcmp(argv[i], "--two-processes") == 0) {
      in_process = false;
    } else {
      round_trips = std::atoi(argv[i]);
      if (round_trips <= 0) {
        std::fprintf(stderr, "usage: %s [round_trips] [--in-process | --two-processes]\n", argv[0]);
        return 1;
      }
    }
  }
  // Never the default configuration (multicast on every interface): the loopback one
  // unless the caller chose another.
  setenv("CYCLONEDDS_URI", "file://" ARMPC_LOOPBACK_XML, 0);
  const int warmup = std::min(1000, round_trips);
  const uint64_t last_seq = static_cast<uint64_t>(warmup + round_trips);

  if (in_process) {
    // Two participants in one process: Cyclone hands samples over without the network.
    std::thread pong(run_pong, last_seq);
    const std::vector<double> rtt = run_ping(warmup, round_trips);
    pong.join();
    report("in-process", rtt);
    return 0;
  }

  {
    const pid_t pong = fork();  // before any DDS call: the child gets a fresh Cyclone
    if (pong < 0) {
      std::perror("fork");
      return 2;
    }
    if (pong == 0) {
      run_pong(last_seq);
      _exit(0);
    }
    const std::vector<double> rtt = run_ping(warmup, round_trips);
    int status = 0;
    // The pong side exits by itself after the last seq; make sure, by its PID.
    for (int i = 0; i < 500 && waitpid(pong, &status, WNOHANG) == 0; ++i) {
      dds_sleepfor(DDS_MSECS(10));
    }
    if (waitpid(pong, &status, WNOHANG) == 0) {
      kill(pong, SIGKILL);
      waitpid(pong, &status, 0);
    }
    report("two-processes", rtt);
    return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : 4;
  }
}
