/* armpc-gateway: a minimal plant gateway in C (docs/integration.md).
 *
 *   armpc-gateway --loop ID --sample-time TS [--input FILE] [--u0 U1,U2,..] [--timeout S]
 *
 * Reads one line per sampling interval from FILE (default stdin): the ny measured outputs,
 * separated by blanks or commas. For each line it publishes armpc_Measurement (seq 1, 2, ..,
 * source_stamp_ns from CLOCK_REALTIME, u_applied = the input currently applied, quality good),
 * waits for the armpc_Move with the same seq and applies its u (here: prints it). Output, one
 * line per sample: "seq y... | u..." or "seq y... | no move" when none came within the timeout
 * (the input is then held, as a plant must). The QoS of both topics is the service's
 * (docs/integration.md): reliable, volatile; Measurement keep-last 4 with deadline 2 Ts; Move
 * keep-last 8 with lifespan Ts. The domain is the one CYCLONEDDS_URI selects.
 * Exit 0 when every sample was answered, 1 when some were not, 2 on bad arguments or input. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "armpc.h"
#include "dds/dds.h"

#define MAX_SIGNALS 16

struct options {
  const char *loop, *input;
  double sample_time, timeout;
  double u0[MAX_SIGNALS];
  size_t nu;
};

static int usage(const char* why) {
  fprintf(
      stderr,
      "armpc-gateway: %s\nusage: armpc-gateway --loop ID --sample-time TS [--input FILE] [--u0 U1,..] [--timeout S]\n",
      why);
  return 2;
}

/* Numbers separated by blanks or commas into v (at most MAX_SIGNALS); -1 on anything else. */
static long parse_numbers(char* text, double* v) {
  long n = 0;
  for (char* tok = strtok(text, " ,\t\r\n"); tok; tok = strtok(NULL, " ,\t\r\n")) {
    char* end = NULL;
    errno = 0;
    const double x = strtod(tok, &end);
    if (end == tok || *end != '\0' || errno == ERANGE || n == MAX_SIGNALS || x != x) return -1;
    v[n++] = x;
  }
  return n;
}

static int parse_options(int argc, char** argv, struct options* o) {
  memset(o, 0, sizeof *o);
  o->timeout = -1.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!strcmp(argv[i], "--loop")) o->loop = argv[i + 1];
    else if (!strcmp(argv[i], "--input")) o->input = argv[i + 1];
    else if (!strcmp(argv[i], "--sample-time")) o->sample_time = atof(argv[i + 1]);
    else if (!strcmp(argv[i], "--timeout")) o->timeout = atof(argv[i + 1]);
    else if (!strcmp(argv[i], "--u0")) {
      const long n = parse_numbers(argv[i + 1], o->u0);
      if (n < 1) return usage("--u0: one number per input, comma separated");
      o->nu = (size_t)n;
    } else return usage("unknown option");
  }
  if (argc % 2 == 0) return usage("every option takes a value");
  if (!o->loop || strlen(o->loop) > armpc_LOOP_ID_MAX_LENGTH) return usage("--loop: a loop id of 1..63 characters");
  if (!(o->sample_time > 0.0 && o->sample_time <= 1e6)) return usage("--sample-time: seconds in (0, 1e6]");
  if (o->timeout < 0.0) o->timeout = 2.0 * o->sample_time;
  if (o->nu == 0) o->nu = 1;
  return 0;
}

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_REALTIME, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

/* Reliable, volatile, keep-last depth: the base of both topics' QoS. */
static dds_qos_t* reliable_keep_last(int32_t depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  return q;
}

struct wire {
  dds_entity_t participant, writer, reader, waitset;
};

static int open_wire(struct wire* w, const struct options* o) {
  const dds_duration_t ts = (dds_duration_t)(o->sample_time * 1e9);
  w->participant = dds_create_participant(DDS_DOMAIN_DEFAULT, NULL, NULL);
  if (w->participant < 0)
    return fprintf(stderr, "armpc-gateway: dds_create_participant: %s\n", dds_strretcode(w->participant)), -1;
  const dds_entity_t mt = dds_create_topic(w->participant, &armpc_Measurement_desc, "armpc_Measurement", NULL, NULL);
  const dds_entity_t vt = dds_create_topic(w->participant, &armpc_Move_desc, "armpc_Move", NULL, NULL);
  dds_qos_t* mq = reliable_keep_last(4);
  dds_qset_deadline(mq, 2 * ts);
  dds_qset_userdata(mq, "armpc-plant=armpc-gateway", strlen("armpc-plant=armpc-gateway"));
  w->writer = dds_create_writer(w->participant, mt, mq, NULL);
  dds_qos_t* vq = reliable_keep_last(8);
  dds_qset_lifespan(vq, ts);
  /* Transient-local as the service's Move writer: its answer to a sample sent before that writer
     discovered this reader still arrives (discovery runs separately in each direction). */
  dds_qset_durability(vq, DDS_DURABILITY_TRANSIENT_LOCAL);
  w->reader = dds_create_reader(w->participant, vt, vq, NULL);
  dds_delete_qos(mq);
  dds_delete_qos(vq);
  if (w->writer < 0 || w->reader < 0)
    return fprintf(stderr, "armpc-gateway: cannot create the writer or the reader\n"), -1;
  w->waitset = dds_create_waitset(w->participant);
  dds_waitset_attach(w->waitset, dds_create_readcondition(w->reader, DDS_ANY_STATE), 0);
  return 0;
}

/* The service is there when it reads our measurements and writes moves we read. */
static int wait_for_service(const struct wire* w, double seconds) {
  const dds_time_t deadline = dds_time() + (dds_duration_t)(seconds * 1e9);
  dds_publication_matched_status_t pm;
  dds_subscription_matched_status_t sm;
  while (dds_time() < deadline) {
    dds_get_publication_matched_status(w->writer, &pm);
    dds_get_subscription_matched_status(w->reader, &sm);
    if (pm.current_count > 0 && sm.current_count > 0) return 0;
    dds_sleepfor(DDS_MSECS(10));
  }
  return -1;
}

/* The Move for our loop answering this seq and stamp, within the timeout: 1 found (u filled), 0 not. */
static int await_move(const struct wire* w, const char* loop, uint64_t seq, int64_t stamp, double timeout, double* u,
                      size_t nu) {
  const dds_time_t deadline = dds_time() + (dds_duration_t)(timeout * 1e9);
  for (;;) {
    void* samples[1] = {NULL};
    dds_sample_info_t info;
    while (dds_take(w->reader, samples, &info, 1, 1) > 0) {
      const armpc_Move* mv = samples[0];
      int ours = info.valid_data && !strcmp(mv->loop_id, loop) && mv->seq == seq && mv->measurement_stamp_ns == stamp &&
                 mv->u._length == nu;
      for (size_t j = 0; ours && j < nu; ++j) ours = mv->u._buffer[j] == mv->u._buffer[j]; /* no NaN */
      if (ours) memcpy(u, mv->u._buffer, nu * sizeof *u);
      dds_return_loan(w->reader, samples, 1);
      if (ours) return 1;
      samples[0] = NULL;
    }
    const dds_time_t now = dds_time();
    if (now >= deadline) return 0;
    dds_waitset_wait(w->waitset, NULL, 0, deadline - now);
  }
}

int main(int argc, char** argv) {
  struct options o;
  if (parse_options(argc, argv, &o) != 0) return 2;
  FILE* in = o.input ? fopen(o.input, "r") : stdin;
  if (!in) return fprintf(stderr, "armpc-gateway: cannot open %s: %s\n", o.input, strerror(errno)), 2;
  struct wire w;
  if (open_wire(&w, &o) != 0) return 1;
  if (wait_for_service(&w, 30.0) != 0) {
    fprintf(stderr, "armpc-gateway: no armpc-service matched within 30 s\n");
    dds_delete(w.participant);
    return 1;
  }
  double u[MAX_SIGNALS], y[MAX_SIGNALS];
  memcpy(u, o.u0, sizeof u);
  char line[4096];
  uint64_t seq = 0;
  long missing = 0, lineno = 0;
  int rc = 0;
  while (fgets(line, sizeof line, in)) {
    ++lineno;
    if (line[0] == '#' || strspn(line, " \t\r\n") == strlen(line)) continue;
    const long ny = parse_numbers(line, y);
    if (ny < 1) {
      fprintf(stderr, "armpc-gateway: %s:%ld: expected up to %d finite numbers\n", o.input ? o.input : "stdin", lineno,
              MAX_SIGNALS);
      rc = 2;
      break;
    }
    armpc_Measurement m;
    memset(&m, 0, sizeof m);
    snprintf(m.loop_id, sizeof m.loop_id, "%s", o.loop);
    m.seq = ++seq;
    m.source_stamp_ns = now_ns();
    m.y._buffer = y;
    m.y._length = m.y._maximum = (uint32_t)ny;
    m.u_applied._buffer = u;
    m.u_applied._length = m.u_applied._maximum = (uint32_t)o.nu;
    m.quality = armpc_QUALITY_GOOD;
    if (dds_write(w.writer, &m) < 0) {
      fprintf(stderr, "armpc-gateway: dds_write failed at seq %llu\n", (unsigned long long)seq);
      rc = 1;
      break;
    }
    printf("%llu", (unsigned long long)seq);
    for (long i = 0; i < ny; ++i) printf(" %.17g", y[i]);
    if (await_move(&w, o.loop, seq, m.source_stamp_ns, o.timeout, u, o.nu)) {
      printf(" |");
      for (size_t j = 0; j < o.nu; ++j) printf(" %.17g", u[j]);
      printf("\n");
    } else {
      ++missing;
      printf(" | no move\n"); /* hold the input: u stays as applied */
    }
    fflush(stdout);
  }
  if (in != stdin) fclose(in);
  dds_delete(w.participant);
  fprintf(stderr, "armpc-gateway: %llu samples, %ld without a move\n", (unsigned long long)seq, missing);
  return rc ? rc : (missing ? 1 : 0);
}
