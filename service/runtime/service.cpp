#include "runtime/service.hpp"
#include "runtime/performance_monitor.hpp"
#include "runtime/trend.hpp"

#include <dds/dds.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <string_view>

#include "config/identifier.hpp"
#include "core/qp/move_solver_chain.hpp"
#include "dds/qos.hpp"
#include "dds/instance_routes.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime/log_throttle.hpp"

namespace armpc::runtime {

Validation ServiceOptions::validate() const {
  if (workers < 1 || workers > 256) return "workers must be in 1..256, got " + std::to_string(workers);
  if (status_period.count() <= 0) return std::string("status period must be > 0");
  if (liveliness_lease <= status_period)
    return std::string(
        "the liveliness lease must be longer than the status period (the status heartbeat keeps the writer alive)");
  if (domain < -1 || domain > 230) return "domain must be in 0..230, got " + std::to_string(domain);
  if (gather.count() < 0 || gather > std::chrono::milliseconds(100))
    return "gather must be in 0..100 ms, got " + std::to_string(gather.count()) + " us";
  return standby.validate();
}

namespace {

std::chrono::nanoseconds to_ns(double seconds) {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(seconds * 1e9)));
}

std::string_view bounded(const char* s) { return std::string_view(s, strnlen(s, loop_id_max_length + 1)); }

constexpr std::size_t max_unknown_loops = 64;

// Measurements one dds_take moves out of the reader cache: a worker of thousands of loops finds
// hundreds at a wake-up, and every take locks the reader once. Each slot's buffers grow to the
// loop sizes once (the first samples), then the take allocates nothing.
constexpr std::size_t measurement_take_batch = 256;

// Tuning and Setpoint readers of the service: the topics' QoS (transient-local, reliable) with
// a deeper reader history. With keep-last 1 per instance, the last samples of two writers of
// one loop (e.g. both delivered as historical data to a service that starts late) would
// overwrite each other in arrival order before the worker takes them, and the newest by seq
// could be the one lost. The runtime decides by seq (LoopRuntime::on_tuning), so it must see both.
constexpr std::int32_t command_history_depth = 32;
dds::Qos command_reader_qos(dds::Qos qos) { return dds::with_history_depth(std::move(qos), command_history_depth); }

}  // namespace

using MeasurementRoutes = dds::InstanceRoutes<MeasurementSample>;

class Worker {
 public:
  Worker(std::size_t index, const dds::Participant& participant, LoopRegistry& registry,
         const std::vector<std::size_t>& loops, const std::vector<std::size_t>& owner, const MeasurementRoutes* routes,
         const ServiceOptions& options, double reader_ts, std::int64_t started_ns)
      : index_(index),
        started_ns_(started_ns),
        registry_(registry),
        owner_(owner),
        routes_(routes),
        options_(options),
        topics_(participant),
        trend_topic_(participant),
        performance_topic_(participant),
        limits_topic_(participant),
        slot_of_(registry.size(), no_slot),
        stop_(participant),
        waitset_(participant) {
    const bool arbitrated = options.standby.arbitrated();
    filter_by_owner(arbitrated);
    create_readers(participant, options, reader_ts, loops.size(), arbitrated);
    tick_ns_ = std::chrono::nanoseconds(options.status_period).count() / 2;
    for (std::size_t i : loops) add_slot(i, participant, options, started_ns, arbitrated);
    tick_ns_ = std::max<std::int64_t>(tick_ns_, 10'000'000);  // 10 ms
    if (slots_.size() >= options.gather_min_loops) {
      gather_ns_ = std::chrono::nanoseconds(options.gather).count();
      for (const Slot& s : slots_)
        gather_ns_ = std::min<std::int64_t>(gather_ns_, to_ns(s.loop->sample_time()).count() / 100);
    }
    // The Status writer names this worker's Measurement reader and Move writers (USER_DATA
    // "armpc-endpoints=GUID GUID.."): a plant waits until its Measurement writer is matched with
    // that reader and its Move reader with those writers before its first sample. Any reader
    // matching is not enough with several workers: the sample would reach another worker only,
    // and the loop's seq 1 go unanswered.
    std::string endpoints = dds::guid_hex_of(measurements_->reader().handle());
    for (const auto& w : move_writers_) endpoints += " " + dds::guid_hex_of(w.second->writer().handle());
    statuses_.emplace(participant, topics_.status,
                      dds::with_user_data(arbitrated ? dds::arbitrated_status_writer_qos(options.liveliness_lease)
                                                     : dds::status_qos(options.liveliness_lease),
                                          "armpc-endpoints=" + endpoints));
    trends_.emplace(participant, trend_topic_, dds::trend_qos());
    performances_.emplace(participant, performance_topic_, dds::performance_qos());
  }

  ~Worker() {
    // Cyclone waits for a callback in progress, so none runs once deadlines_ goes.
    if (measurements_) measurements_->reader().clear_listener();
  }
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  void stop() { stop_.set(true); }
  std::size_t loops() const { return slots_.size(); }
  std::int64_t last_wake_ns() const { return last_wake_ns_.load(std::memory_order_relaxed); }

  void run() {
    qp::prepare_solvers_for_this_thread();  // not at the first Ipopt solve of this worker's loops
    std::int64_t now = dds::now_ns();
    const std::int64_t period_ns = std::chrono::nanoseconds(options_.status_period).count();
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      publish_status(slots_[i], now);
      // Heartbeats spread over the period: a tick publishes its share, not every loop's at once
      // (5,000 Status writes in one wake-up would hold up that many measurements' answers).
      slots_[i].last_status_ns =
          now - period_ns * static_cast<std::int64_t>(i) / static_cast<std::int64_t>(slots_.size());
    }
    flush();
    std::int64_t next_tick = now + tick_ns_;
    last_wake_ns_.store(now, std::memory_order_relaxed);
    while (!stop_.triggered()) {
      // Changed Status still waiting (a burst larger than status_burst): the next wake-up soon.
      const std::int64_t soon = statuses_due() ? dds::now_ns() + 1'000'000 : next_tick;
      const std::int64_t recount = plant_count_due_ns_ != 0 ? plant_count_due_ns_ : next_tick;
      waitset_.wait_until(std::min({next_tick, soon, next_answer_deadline(), recount}));
      if (stop_.triggered()) break;
      last_wake_ns_.store(dds::now_ns(), std::memory_order_relaxed);
      tunings_->take_each(
          [&](const TuningSample& t, const dds_sample_info_t& info) { on_tuning(t, info.publication_handle); });
      check_tuning_liveliness();
      setpoints_->take_each([&](const SetpointSample& sp, const dds_sample_info_t&) { on_setpoint(sp); });
      limits_->take_each([&](const LimitsSample& l, const dds_sample_info_t&) { on_limits(l); });
      // Other services' answers before our measurements: a held move they answered is dropped.
      if (peer_moves_)
        peer_moves_->take_each(
            [&](const MoveSample& mv, const dds_sample_info_t& info) { on_peer_move(mv, info.publication_handle); });
      // A best-effort volatile Trend that no reader is matched with reaches nobody: not written
      // (its serialization was a tenth of the worker's time at thousands of loops).
      trend_readers_ = trends_->writer().publication_matched().current_count > 0;
      count_plant_writers(dds::now_ns());
      const dds::TakeCount taken = measurements_->take_each(
          [&](const MeasurementSample& m, const dds_sample_info_t& info) {
            on_measurement(m, info.publication_handle, info.instance_handle);
          },
          [&](const armpc_Measurement& next, int distance) { look_ahead(bounded(next.loop_id), distance); });
      now = dds::now_ns();
      if (peer_statuses_) {
        answer_unanswered(now);
        take_peer_statuses(now);
      }
      if (now >= next_tick) {
        // Missed measurement deadlines count while the loop runs: a loop that waits or holds
        // already says by its state that no plant feeds it (and a finished plant disposes its instance).
        for (std::size_t i = 0; i < slots_.size(); ++i)
          if (const std::uint64_t n = deadlines_[i].missed.exchange(0, std::memory_order_relaxed)) {
            LoopRuntime& rt = *slots_[i].loop;
            if (rt.state() != LoopState::running) continue;
            rt.add_deadline_missed(n);
            spdlog::warn("loop {}: measurement deadline missed ({} in total)", rt.loop_id(),
                         rt.counters().deadline_missed);
          }
        for (Slot& s : slots_) {
          if (s.performance && s.performance->due()) publish_performance(s, now);
          if (!s.arbiter) end_conflict_when_peer_silent(s, now);
          const bool changed = s.loop->on_tick(now);
          if (changed) spdlog::warn("loop {}: {} -> holding ({})", s.loop->loop_id(), "running", s.loop->last_error());
          if (changed || now - s.last_status_ns >= std::chrono::nanoseconds(options_.status_period).count())
            publish_status(s, now);
        }
        next_tick = now + tick_ns_;
      }
      flush_moves();  // this wake-up's answers first
      publish_due_statuses(now);
      flush();  // the rest of this wake-up's writes in as few datagrams as they fit
      // Let the next measurements gather (ServiceOptions::gather): a busy worker then wakes
      // once per window, not once per sample.
      if (gather_ns_ > 0 && taken.samples > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(gather_ns_));
    }
    spdlog::debug("worker {} stopped", index_);
  }

 private:
  // Filters first, readers after (Cyclone applies a topic filter to readers created later).
  void filter_by_owner(bool arbitrated) {
    // A sole worker takes every sample (its own loops' and the unknown ones): no filter, which
    // also spares Cyclone's receive thread a deserialization of every sample to run it.
    const bool sole = std::all_of(owner_.begin(), owner_.end(), [](std::size_t w) { return w == 0; });
    if (!sole) {
      // Measurements by instance handle when the routes hold (dds/instance_routes.hpp), else by loop id.
      if (routes_) topics_.measurement.set_info_filter(&Worker::owns_instance, this);
      else topics_.measurement.set_filter(&Worker::filter<armpc_Measurement>, this);
      topics_.tuning.set_filter(&Worker::filter<armpc_Tuning>, this);
      topics_.setpoint.set_filter(&Worker::filter<armpc_Setpoint>, this);
      limits_topic_.set_filter(&Worker::filter<armpc_Limits>, this);
      // Every service reads the other services' Moves of its loops: arbitrated ones to
      // arbitrate, solo ones to detect a second solo service on a loop (a conflict).
      topics_.move.set_filter(&Worker::filter<armpc_Move>, this);
      if (arbitrated) topics_.status.set_filter(&Worker::filter<armpc_Status>, this);
    }
  }

  // The worker's readers, their conditions in the waitset, the deadline listener.
  void create_readers(const dds::Participant& participant, const ServiceOptions& options, double reader_ts,
                      std::size_t loops, bool arbitrated) {
    // One reader serves all loops of the worker: its deadline is the longest loop's 2 Ts, so
    // every plant's offered deadline (2 Ts of its own loop) is compatible.
    measurements_.emplace(participant, topics_.measurement, dds::measurement_qos(to_ns(reader_ts)),
                          measurement_take_batch);
    slots_count_ = loops;               // one slot per loop (add_slot)
    status_due_.reserve(slots_count_);  // each slot at most once: pushing never allocates
    deadlines_ = std::make_unique<DeadlineSlot[]>(slots_count_);
    // Measurement deadlines missed, per instance (loop), counted on Cyclone's thread and
    // handed to the loops on the worker's tick (Status counters.deadline_missed).
    measurements_->reader().on_deadline_missed(&Worker::on_deadline_missed, this);
    tunings_.emplace(participant, topics_.tuning, command_reader_qos(dds::tuning_qos()));
    setpoints_.emplace(participant, topics_.setpoint, command_reader_qos(dds::setpoint_qos()));
    measurement_ready_.emplace(measurements_->reader());
    tuning_ready_.emplace(tunings_->reader());
    setpoint_ready_.emplace(setpoints_->reader());
    limits_.emplace(participant, limits_topic_, command_reader_qos(dds::limits_qos()));
    limits_ready_.emplace(limits_->reader());
    waitset_.attach(*limits_ready_, 6);
    waitset_.attach(stop_, 0);
    waitset_.attach(*measurement_ready_, 1);
    waitset_.attach(*tuning_ready_, 2);
    waitset_.attach(*setpoint_ready_, 3);
    peer_moves_.emplace(participant, topics_.move, dds::move_tracking_qos(to_ns(reader_ts)));
    peer_move_ready_.emplace(peer_moves_->reader());
    waitset_.attach(*peer_move_ready_, 4);
    if (arbitrated) {
      peer_statuses_.emplace(participant, topics_.status, dds::status_tracking_qos(options.liveliness_lease));
      peer_status_ready_.emplace(*peer_statuses_);
      waitset_.attach(*peer_status_ready_, 5);
    }
    // A plant's Measurement writer discovered or gone: Status.plant_writers (count_plant_writers).
    measurements_->reader().set_status_mask(DDS_SUBSCRIPTION_MATCHED_STATUS);
    waitset_.attach(measurements_->reader(), 7);
    // A supervisor (Tuning writer) that dies or leaves: liveliness-changed on the tuning reader.
    tunings_->reader().set_status_mask(DDS_LIVELINESS_CHANGED_STATUS);
    waitset_.attach(tunings_->reader(), 5);
  }

  // Loop `i` of the registry: its slot, its Move writer (one per distinct Ts), arbiter, Trend and
  // Performance recorders.
  void add_slot(std::size_t i, const dds::Participant& participant, const ServiceOptions& options,
                std::int64_t started_ns, bool arbitrated) {
    LoopRuntime& rt = registry_.at(i);
    Slot s;
    s.loop = &rt;
    // One Move writer per distinct sampling interval (Move lifespan = Ts).
    const double ts = rt.sample_time();
    auto it = std::find_if(move_writers_.begin(), move_writers_.end(), [&](const auto& w) { return w.first == ts; });
    if (it == move_writers_.end()) {
      move_writers_.emplace_back(ts, std::make_unique<dds::SampleWriter<MoveSample>>(
                                         participant, topics_.move,
                                         arbitrated ? dds::move_writer_qos(to_ns(ts), options.standby.effective_rank())
                                                    : dds::solo_move_writer_qos(to_ns(ts), started_ns)));
      it = move_writers_.end() - 1;
    }
    s.moves = it->second.get();
    if (arbitrated) {
      const std::int64_t ts_ns = to_ns(ts).count();
      const std::int64_t window = (static_cast<std::int64_t>(rt.config().timeouts.hold_after_missing) + 1) * ts_ns;
      // The grace runs from here: the participant exists, discovery has begun (rule 3).
      const std::int64_t grace_ns = std::chrono::nanoseconds(options.standby.effective_discovery_grace()).count();
      const std::int64_t wait_ns = options.standby.answer_wait_ns(ts_ns);
      s.arbiter.emplace(wait_ns, window, dds::now_ns() + grace_ns, (ts_ns + wait_ns) / 2);
      s.held = rt.move();  // sized at setup
    }
    s.guid = s.moves->writer().guid();
    s.trend.emplace(rt.loop_id(), rt.controller().ny(), rt.controller().nu(), rt.config().trend_decimation);
    if (rt.config().performance.window > 0) s.performance.emplace(rt.config());
    s.conflict_window_ns = (static_cast<std::int64_t>(rt.config().timeouts.hold_after_missing) + 1) * to_ns(ts).count();
    slot_of_[i] = slots_.size();
    slots_.push_back(s);
    plan_prefetch(slots_.back());
    tick_ns_ = std::min<std::int64_t>(tick_ns_, to_ns(ts).count() / 2);
  }

  struct Slot {
    LoopRuntime* loop = nullptr;
    dds::SampleWriter<MoveSample>* moves = nullptr;
    std::int64_t last_status_ns = 0;
    bool status_written = false;
    bool status_due = false;                        // in status_due_: a change waits to be published
    bool status_silent = false;                     // tracking while another service answers: its Status unregistered
    std::optional<TrendRecorder> trend;             // sized at setup
    std::optional<PerformanceMonitor> performance;  // performance.window > 0
    bool performance_failing = false;               // the last assessment failed (logged once)
    // Hot standby only:
    std::optional<LoopArbiter> arbiter;
    MoveSample held;    // the move held while tracking (a copy: the runtime's is overwritten next step)
    dds_guid_t guid{};  // of this loop's Move writer (rule 4 tie-break, solo conflicts)
    // Solo only: another service's Moves of this loop (a conflict) and whether this one refuses.
    std::int64_t conflict_window_ns = 0;
    std::int64_t last_conflict_ns = 0;  // 0: no conflict
    bool refusing = false;
    std::uint64_t refused_writer = 0;  // the last Measurement writer whose identity Status names
    std::array<LogThrottle, static_cast<std::size_t>(RejectReason::seq_jump) + 1> reject_log{};
    PrefetchPlan plan;  // the look-ahead's lines of the loop (rebuilt when its design changes)
  };
  // A Measurement writer as discovery shows it: its GUID, the plant name it gives and the loop
  // it names (USER_DATA armpc-loop; empty when it names none or not an identifier).
  struct MeasurementWriter {
    std::string guid;
    std::string plant;
    std::string loop;
  };
  // What discovery says about another service's Move writer.
  struct PeerWriter {
    int rank = -1;                 // -1: none announced (a solo service)
    std::int64_t started_ns = -1;  // a solo service's start; -1: none announced
    dds_guid_t guid{};
  };
  static constexpr std::size_t no_slot = static_cast<std::size_t>(-1);
  // Which topic a sample for an unknown loop id came on (one log throttle each).
  enum class UnknownKind : std::uint8_t { measurement, tuning, setpoint };
  // The measurement instance of a slot's loop (set by the worker when it takes a sample) and
  // the deadlines Cyclone reported missed on it since the last tick.
  struct DeadlineSlot {
    std::atomic<dds_instance_handle_t> instance{0};
    std::atomic<std::uint64_t> missed{0};
  };

  // Runs on Cyclone's thread, once per instance whose deadline passed without a sample.
  static void on_deadline_missed(dds_entity_t, const dds_requested_deadline_missed_status_t st, void* arg) {
    auto* self = static_cast<Worker*>(arg);
    for (std::size_t i = 0; i < self->slots_count_; ++i)
      if (self->deadlines_[i].instance.load(std::memory_order_relaxed) == st.last_instance_handle) {
        self->deadlines_[i].missed.fetch_add(st.total_count_change, std::memory_order_relaxed);
        return;
      }
    // An instance no loop of this worker has taken a sample of (an unknown loop id): ignored.
  }

  // Sends what the writers queued (dds::batch_writes); nothing to do when writes are not batched.
  void flush_moves() noexcept {
    for (auto& w : move_writers_) w.second->flush();
  }
  void flush() noexcept {
    flush_moves();
    statuses_->flush();
    trends_->flush();
    performances_->flush();
  }

  // Runs on Cyclone's receive threads; reads only immutable data.
  template <class Wire>
  static bool filter(const void* sample, void* arg) {
    const auto* self = static_cast<const Worker*>(arg);
    const std::size_t i = self->registry_.index_of(bounded(static_cast<const Wire*>(sample)->loop_id));
    if (i >= self->owner_.size()) return self->index_ == 0;  // unknown loop ids: worker 0 answers
    return self->owner_[i] == self->index_;
  }

  // The look-ahead (core/prefetch.hpp): two samples ahead, the loop's slot and plan are fetched;
  // one sample ahead, the plan's lines. Each is reached by index, without following a pointer
  // into memory not yet fetched.
  void look_ahead(std::string_view loop_id, int distance) const {
    const std::size_t i = registry_.index_of(loop_id);
    if (i >= slot_of_.size() || slot_of_[i] == no_slot) return;
    const Slot& s = slots_[slot_of_[i]];
    if (distance > 1) {
      for (std::size_t o = 0; o < 4 * cache_line; o += cache_line)
        __builtin_prefetch(reinterpret_cast<const char*>(&s) + o);
      s.plan.issue_self();
    } else {
      s.plan.issue();
    }
  }
  static void plan_prefetch(Slot& s) {
    s.plan.clear();
    s.loop->plan_prefetch(s.plan);
    s.plan.generation = s.loop->design_generation();
  }

  // Runs on Cyclone's receive threads; reads only immutable data.
  static bool owns_instance(const dds_sample_info_t* info, void* arg) {
    const auto* self = static_cast<const Worker*>(arg);
    return self->routes_->owner_of(info->instance_handle, 0) == self->index_;  // unknown: worker 0
  }

  Slot* slot(const std::string& loop_id) {
    const std::size_t i = registry_.index_of(loop_id);
    if (i >= slot_of_.size() || slot_of_[i] == no_slot) return nullptr;
    return &slots_[slot_of_[i]];
  }

  void publish_status(Slot& s, std::int64_t now) {
    s.last_status_ns = now;
    if (s.arbiter && s.arbiter->status_silent(now)) {
      // The loop's Status is the answering service's: take ours off the topic (late joiners
      // would otherwise get this writer's last one too).
      if (!s.status_silent && s.status_written) {
        spdlog::info("loop {}: tracking, another service answers; Status left to it", s.loop->loop_id());
        try {
          StatusSample key;
          key.loop_id = s.loop->loop_id();
          statuses_->unregister(key);
        } catch (const std::exception& e) {
          spdlog::warn("loop {}: status unregister failed: {}", s.loop->loop_id(), e.what());
        }
      }
      s.status_silent = true;
      return;
    }
    s.status_silent = false;
    try {
      statuses_->write(s.loop->status(now));
      s.status_written = true;
    } catch (const std::exception& e) {
      spdlog::error("loop {}: status write failed: {}", s.loop->loop_id(), e.what());
    }
  }

  // A Status that a measurement or a setpoint changed: published after this wake-up's Moves, at
  // most status_burst a wake-up. Thousands of loops that start together (waiting -> running at
  // seq 1) would otherwise put thousands of Status writes in front of their first answers.
  void status_changed(Slot& s) {
    if (s.status_due) return;
    s.status_due = true;
    if (status_due_.size() == status_due_.capacity()) {  // compact: never grows past one per slot
      status_due_.erase(status_due_.begin(), status_due_.begin() + static_cast<std::ptrdiff_t>(status_due_head_));
      status_due_head_ = 0;
    }
    status_due_.push_back(static_cast<std::uint32_t>(&s - slots_.data()));
  }

  void publish_due_statuses(std::int64_t now) {
    const std::size_t end = std::min(status_due_.size(), status_due_head_ + status_burst);
    for (; status_due_head_ < end; ++status_due_head_) {
      Slot& s = slots_[status_due_[status_due_head_]];
      s.status_due = false;
      publish_status(s, now);
    }
    if (status_due_head_ == status_due_.size()) {
      status_due_.clear();  // keeps its capacity
      status_due_head_ = 0;
    }
  }

  bool statuses_due() const { return status_due_head_ < status_due_.size(); }

  void write_move(Slot& s, const MoveSample& mv) {
    try {
      s.moves->write(mv);
    } catch (const std::exception& e) {
      spdlog::error("loop {}: move write for seq {} failed: {}", s.loop->loop_id(), mv.seq, e.what());
    }
  }

  // The loop's Trend of this interval, when it is one to publish (best-effort: never waits).
  void write_trend(Slot& s, const MeasurementSample& m) {
    const LoopRuntime& rt = *s.loop;
    const TrendSample* t = s.trend->on_answer(m, rt.move(), rt.setpoint());
    if (!t || !trend_readers_) return;
    try {
      trends_->write(*t);
    } catch (const std::exception& e) {
      spdlog::error("loop {}: trend write for seq {} failed: {}", rt.loop_id(), t->k, e.what());
    }
  }

  // The loop's assessment over its window (on the tick, between samples: it allocates).
  void publish_performance(Slot& s, std::int64_t now) {
    const std::string& id = s.loop->loop_id();
    try {
      const auto started = std::chrono::steady_clock::now();
      const PerformanceSample& p = s.performance->assess(now);
      const bool finite =
          std::isfinite(p.var_y) && std::isfinite(p.var_du) && std::isfinite(p.lqg_log_distance) &&
          std::all_of(p.harris_index.begin(), p.harris_index.end(), [](double v) { return std::isfinite(v); });
      if (!finite) throw DesignError("an index is not finite");
      performances_->write(p);
      s.performance_failing = false;
      spdlog::debug("loop {}: performance seq {} assessed in {:.2f} ms: harris {}, LQG distance {:.3g}{}", id, p.seq,
                    std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count(),
                    fmt::join(p.harris_index.begin(), p.harris_index.end(), "/"), p.lqg_log_distance,
                    p.model_mismatch ? ", MODEL MISMATCH" : "");
    } catch (const std::exception& e) {
      if (!s.performance_failing) spdlog::warn("loop {}: performance assessment skipped: {}", id, e.what());
      s.performance_failing = true;
    }
  }

  // Earliest end of a held move's wait (INT64_MAX when none is held).
  std::int64_t next_answer_deadline() const {
    std::int64_t t = std::numeric_limits<std::int64_t>::max();
    if (!peer_statuses_) return t;  // a solo service holds no move (no arbiters): no walk over the loops
    for (const Slot& s : slots_)
      if (s.arbiter && s.arbiter->pending()) t = std::min(t, s.arbiter->deadline_ns());
    return t;
  }

  void log_takeover(const Slot& s, std::uint64_t seq) {
    spdlog::warn("loop {}: TAKEOVER at seq {}: no other service answered within {} ms; this {} (rank {}) answers now",
                 s.loop->loop_id(), seq, static_cast<double>(s.arbiter->held_wait_ns()) * 1e-6,
                 to_string(options_.standby.role), options_.standby.effective_rank());
  }

  void log_unanswered_in_grace(const Slot& s, std::uint64_t seq, std::int64_t now) {
    spdlog::warn(
        "loop {}: seq {} unanswered by any service seen so far; no takeover in the first {} ms after the "
        "start ({} ms left: another service may answer that discovery has not shown yet)",
        s.loop->loop_id(), seq, options_.standby.effective_discovery_grace().count(),
        (s.arbiter->takeover_not_before_ns() - now) / 1'000'000);
  }

  // Held moves whose wait is over without another service's answer: publish them, take over
  // (or, within the discovery grace, drop them).
  void answer_unanswered(std::int64_t now) {
    for (Slot& s : slots_) {
      if (!s.arbiter->pending()) continue;
      const std::uint64_t in_grace = s.arbiter->counters().unanswered_in_grace;
      if (!s.arbiter->take_over_due(now)) {
        if (s.arbiter->counters().unanswered_in_grace != in_grace) log_unanswered_in_grace(s, s.held.seq, now);
        continue;
      }
      write_move(s, s.held);
      log_takeover(s, s.held.seq);
      publish_status(s, now);
    }
  }

  // Other services' Status: only whether any of them is still alive per loop matters (rule 5).
  void take_peer_statuses(std::int64_t now) {
    for (;;) {
      const std::size_t n = peer_statuses_->take();
      for (std::size_t i = 0; i < n; ++i) {
        const dds_sample_info_t& info = peer_statuses_->info(i);
        // A remote Status writer whose lease expired leaves the instance not-alive: disposed
        // (Cyclone auto-disposes what a lost writer registered) or no-writers.
        if (info.instance_state == DDS_IST_ALIVE) continue;
        Slot* s = slot(std::string(bounded(peer_statuses_->sample(i).loop_id)));
        if (!s || !s->arbiter || s->arbiter->answering()) continue;
        s->arbiter->on_peers_lost();
        if (s->status_silent) {
          spdlog::warn(
              "loop {}: no other service's Status writer is alive (liveliness lost); this one publishes "
              "the loop's Status again",
              s->loop->loop_id());
          publish_status(*s, now);
        }
      }
      if (n < peer_statuses_->batch()) return;
    }
  }

  // What discovery shows of a remote writer that `reader` matched: looked up once per writer
  // (discovery data allocates), then from `cache`; `unknown` (asked again next time) while
  // discovery has not shown it yet.
  template <class Info, class Fill>
  static const Info& discovered(std::map<dds_instance_handle_t, Info>& cache, Info& unknown, dds_entity_t reader,
                                dds_instance_handle_t handle, Fill&& fill) {
    auto it = cache.find(handle);
    if (it != cache.end()) return it->second;
    const std::optional<dds::MatchedWriter> w = dds::matched_writer(reader, handle);
    if (!w) {
      unknown = Info{};
      return unknown;
    }
    Info info;
    fill(*w, info);
    return cache.emplace(handle, std::move(info)).first->second;
  }

  // An undiscovered peer is treated as preferred.
  const PeerWriter& peer_writer(dds_instance_handle_t handle) {
    return discovered(
        peers_, unknown_peer_, peer_moves_->reader().handle(), handle, [](const dds::MatchedWriter& w, PeerWriter& p) {
          p.rank = dds::standby_rank_of(w.user_data);
          p.started_ns = dds::solo_start_of(w.user_data);
          p.guid = w.guid;
          spdlog::info("another service's Move writer: rank {} ({})",
                       p.rank < 0 ? std::string("none (solo)") : std::to_string(p.rank), dds::guid_hex(p.guid));
        });
  }

  // Solo: another service answers this loop too. The one started later (equal starts: the
  // larger Move writer GUID; a service that announces no start: this one) refuses to answer.
  void on_conflicting_move(Slot& s, const MoveSample& mv, const PeerWriter& peer, std::int64_t now) {
    const bool first = s.last_conflict_ns == 0;
    s.last_conflict_ns = now;
    const bool peer_first =
        peer.started_ns >= 0 &&
        (peer.started_ns < started_ns_ ||
         (peer.started_ns == started_ns_ && std::memcmp(peer.guid.v, s.guid.v, sizeof peer.guid.v) < 0));
    if (!first && peer_first == s.refusing) return;
    s.refusing = peer_first;
    const std::string why =
        "MOVE WRITER CONFLICT: another service (Move writer " + dds::guid_hex(peer.guid) + ", " +
        (peer.started_ns >= 0
             ? "solo, started " + std::to_string((started_ns_ - peer.started_ns) / 1'000'000) + " ms before this one"
             : std::string(peer.rank >= 0 ? "arbitrated" : "not yet discovered")) +
        ") answered seq " + std::to_string(mv.seq) + "; " +
        (peer_first ? "this service refuses to answer the loop while it does"
                    : "this service started first and answers; the other must refuse");
    s.loop->set_move_writer_conflict(true, why);
    spdlog::error("loop {}: {}", s.loop->loop_id(), why);
    publish_status(s, now);
  }

  // A conflict ends when the other service's Moves have stopped for (hold_after_missing + 1) Ts.
  void end_conflict_when_peer_silent(Slot& s, std::int64_t now) {
    if (s.last_conflict_ns == 0 || now - s.last_conflict_ns <= s.conflict_window_ns) return;
    s.last_conflict_ns = 0;
    const bool was_refusing = s.refusing;
    s.refusing = false;
    s.loop->set_move_writer_conflict(false, std::string("move writer conflict over: no other service's Move for ") +
                                                std::to_string(s.conflict_window_ns / 1'000'000) + " ms" +
                                                (was_refusing ? "; this service answers the loop again" : ""));
    spdlog::warn("loop {}: {}", s.loop->loop_id(), s.loop->last_error());
    publish_status(s, now);
  }

  void on_peer_move(const MoveSample& mv, dds_instance_handle_t writer) {
    Slot* s = slot(mv.loop_id);
    if (!s) return;
    if (!s->arbiter) {
      on_conflicting_move(*s, mv, peer_writer(writer), dds::now_ns());
      return;
    }
    const std::int64_t now = dds::now_ns();
    const PeerWriter& peer = peer_writer(writer);
    const int rank = options_.standby.effective_rank();
    const bool preferred = peer.rank < 0 || peer.rank < rank ||
                           (peer.rank == rank && std::memcmp(peer.guid.v, s->guid.v, sizeof peer.guid.v) < 0);
    const bool was_answering = s->arbiter->answering();
    if (s->arbiter->on_peer_move(MeasurementId{mv.seq, mv.measurement_stamp_ns}, preferred, now)) {
      spdlog::warn("loop {}: another service (rank {}) answers too (seq {}); this one (rank {}) yields and tracks",
                   s->loop->loop_id(), peer.rank, mv.seq, rank);
      publish_status(*s, now);
    } else if (was_answering) {
      spdlog::warn("loop {}: another service (rank {}) answered seq {} too; it yields to this one (rank {})",
                   s->loop->loop_id(), peer.rank, mv.seq, rank);
    }
  }

  const MeasurementWriter& measurement_writer(dds_instance_handle_t handle) {
    return discovered(measurement_writers_, unknown_writer_, measurements_->reader().handle(), handle,
                      [](const dds::MatchedWriter& m, MeasurementWriter& w) {
                        w.guid = dds::guid_hex(m.guid);
                        // A peer's name is hostile text: kept when it is an identifier (a configured
                        // plant always is), else only shown escaped in Status.refused_writer.
                        const std::string name = dds::user_data_field(m.user_data, "armpc-plant").value_or("");
                        w.plant =
                            name.empty() || config::is_identifier(name) ? name : "invalid:" + config::escaped(name, 40);
                        const std::string loop = dds::user_data_field(m.user_data, "armpc-loop").value_or("");
                        if (config::is_identifier(loop)) w.loop = loop;
                      });
  }

  // Status.plant_writers: when the Measurement reader's matched writers change (discovery, never
  // the per-interval path), each loop's count of the writers naming it. A plant waits for its
  // own before its seq 1: discovery runs both ways, and until this reader has discovered the
  // plant's writer a sample from it arrives late (seen across network namespaces: 200 ms).
  // A count walks every matched writer, so while thousands are discovered it runs at most
  // every plant_count_interval_ns, not at every change.
  void count_plant_writers(std::int64_t now) {
    const dds_subscription_matched_status_t st = measurements_->reader().subscription_matched();
    if (st.total_count != matched_total_ || st.current_count != matched_current_) {
      matched_total_ = st.total_count;
      matched_current_ = st.current_count;
      if (plant_count_due_ns_ == 0) plant_count_due_ns_ = std::max(now, last_plant_count_ns_ + plant_count_interval_ns);
    }
    if (plant_count_due_ns_ == 0 || now < plant_count_due_ns_) return;
    plant_count_due_ns_ = 0;
    last_plant_count_ns_ = now;
    std::vector<std::uint32_t> count(slots_.size(), 0);
    for (dds_instance_handle_t h : dds::matched_endpoints(measurements_->reader().handle(), false)) {
      const MeasurementWriter& w = measurement_writer(h);
      if (Slot* s = w.loop.empty() ? nullptr : slot(w.loop)) ++count[static_cast<std::size_t>(s - slots_.data())];
    }
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      LoopRuntime& rt = *slots_[i].loop;
      if (rt.plant_writers() == count[i]) continue;
      rt.set_plant_writers(count[i]);
      spdlog::debug("loop {}: {} plant Measurement writer(s) matched", rt.loop_id(), count[i]);
      status_changed(slots_[i]);
    }
  }

  // A refused Measurement (one per interval from a broken or rogue writer) is logged once per
  // LogThrottle period per loop and reason, with the number left out in between; a refused
  // Tuning or Setpoint (an order someone gave) every time: they are the audit trail.
  void log_reject(Slot& s, std::uint64_t seq, const char* what, bool throttled) {
    const LoopRuntime& rt = *s.loop;
    const auto level = rt.last_reject_reason() == RejectReason::duplicate ? spdlog::level::debug : spdlog::level::warn;
    std::uint64_t left_out = 0;
    if (throttled && !s.reject_log[static_cast<std::size_t>(rt.last_reject_reason())].allow(dds::now_ns(), left_out))
      return;
    spdlog::log(
        level, "loop {}: {} {}{}", rt.loop_id(), what, describe(rt.last_reject_reason(), seq, rt.last_error()),
        left_out ? fmt::format(" ({} more refusals of this kind since the last line)", left_out) : std::string());
  }

  void on_measurement(const MeasurementSample& m, std::uint64_t writer, dds_instance_handle_t instance) {
    const std::int64_t now = dds::now_ns();
    Slot* s = slot(m.loop_id);
    if (!s) {
      on_unknown(m.loop_id, m.seq, "measurement", UnknownKind::measurement, now);
      return;
    }
    deadlines_[static_cast<std::size_t>(s - slots_.data())].instance.store(instance, std::memory_order_relaxed);
    const LoopState before = s->loop->state();
    const MeasurementWriter* w = s->loop->config().plant.empty() ? nullptr : &measurement_writer(writer);
    const Outcome o = s->loop->on_measurement(m, now, writer, w ? std::string_view(w->plant) : std::string_view());
    if (s->plan.generation != s->loop->design_generation()) plan_prefetch(*s);
    if (o == Outcome::move) {
      bool answer = !s->refusing;  // a solo service in a conflict it lost answers nothing
      if (s->arbiter) {
        // A move still held for the previous measurement is never sent late.
        const std::uint64_t in_grace = s->arbiter->counters().unanswered_in_grace;
        if (s->arbiter->supersede(now)) log_takeover(*s, m.seq);
        if (s->arbiter->counters().unanswered_in_grace != in_grace) log_unanswered_in_grace(*s, s->held.seq, now);
        const bool was_answering = s->arbiter->answering();
        answer = s->arbiter->on_accepted(MeasurementId{m.seq, m.source_stamp_ns}, now);
        if (s->arbiter->pending()) s->held = s->loop->move();  // assign: no allocation once sized
        if (answer && !was_answering) publish_status(*s, now);
      }
      if (answer) {
        write_move(*s, s->loop->move());
        write_trend(*s, m);
        if (s->performance) s->performance->record(m, s->loop->move(), s->loop->setpoint());
      }
      if (s->loop->state() != before) {
        spdlog::info("loop {}: {} -> {}", s->loop->loop_id(), to_string(before), to_string(s->loop->state()));
        status_changed(*s);
      }
      s->loop->audit_last_move();  // solver.mode audit: after the move is out
    } else {
      if (s->loop->last_reject_reason() == RejectReason::not_permitted && s->loop->refused_writer_handle() == writer &&
          writer != s->refused_writer) {
        s->refused_writer = writer;
        const MeasurementWriter& r = measurement_writer(writer);
        s->loop->note_refused_writer(r.plant.empty() ? r.guid : r.guid.substr(0, 32) + " " + r.plant);
      }
      log_reject(*s, m.seq, "measurement", true);
      if (s->loop->state() != before)
        spdlog::warn("loop {}: {} -> {}", s->loop->loop_id(), to_string(before), to_string(s->loop->state()));
      status_changed(*s);
    }
  }

  void on_tuning(const TuningSample& t, std::uint64_t writer) {
    const std::int64_t now = dds::now_ns();
    Slot* s = slot(t.loop_id);
    if (!s) {
      on_unknown(t.loop_id, t.seq, ("tuning from '" + config::escaped(t.requester) + "'").c_str(), UnknownKind::tuning,
                 now);
      return;
    }
    if (s->loop->on_tuning(t, now, writer) == Outcome::rejected) log_reject(*s, t.seq, "tuning", false);
    publish_status(*s, now);
  }

  // Reading the status resets it, so each change is seen once. A writer that lost its
  // liveliness (alive -> not alive: its process died or hangs, or its host is cut off; the
  // Tuning lease is shorter than any participant lease we ship, so this comes first) is matched
  // by its handle against each loop's supervisor; when no Tuning writer is alive at all, every
  // loop with a supervisor lost it (several losses may have been folded into one status
  // change). A writer that is gone while alive was deleted: its supervisor ended normally
  // (`armpc-supervisor set` exits after the acknowledgement), which is no loss.
  void check_tuning_liveliness() {
    const dds_liveliness_changed_status_t st = tunings_->reader().liveliness_changed();
    const std::int64_t now = dds::now_ns();
    if (st.not_alive_count_change > 0) {
      spdlog::info("tuning writer {:x} lost its liveliness (alive Tuning writers: {})", st.last_publication_handle,
                   st.alive_count);
      for (Slot& s : slots_)
        if (s.loop->on_supervisor_lost(st.last_publication_handle, st.alive_count == 0, now)) publish_status(s, now);
    } else if (st.alive_count_change < 0) {
      spdlog::info("tuning writer {:x} ended (deleted; alive Tuning writers: {})", st.last_publication_handle,
                   st.alive_count);
      for (Slot& s : slots_)
        if (s.loop->on_supervisor_ended(st.last_publication_handle))
          spdlog::info("loop {}: supervisor '{}' ended; the loop keeps its tuning", s.loop->loop_id(),
                       s.loop->requester());
    }
  }

  void on_setpoint(const SetpointSample& sp) {
    const std::int64_t now = dds::now_ns();
    Slot* s = slot(sp.loop_id);
    if (!s) {
      on_unknown(sp.loop_id, sp.seq, "setpoint", UnknownKind::setpoint, now);
      return;
    }
    if (s->loop->on_setpoint(sp, now) == Outcome::rejected) log_reject(*s, sp.seq, "setpoint", false);
    else spdlog::info("loop {}: setpoint seq {} applied", s->loop->loop_id(), sp.seq);
    status_changed(*s);
  }

  void on_limits(const LimitsSample& l) {
    const std::int64_t now = dds::now_ns();
    Slot* s = slot(l.loop_id);
    if (!s) {
      on_unknown(l.loop_id, l.seq, "limits", UnknownKind::tuning, now);
      return;
    }
    if (s->loop->on_limits(l, now) == Outcome::rejected) log_reject(*s, l.seq, "limits", false);
    publish_status(*s, now);
  }

  // A sample for a loop nobody hosts: counted per id and answered with a Status keyed by it.
  void on_unknown(const std::string& loop_id, std::uint64_t seq, const char* what, UnknownKind kind, std::int64_t now) {
    // An id that is no identifier is never echoed in a Status: from there it would reach the
    // monitor's recording, file names and plots. Logged escaped only.
    if (!config::is_identifier(loop_id)) {
      ++refused_ids_;
      std::uint64_t left_out = 0;
      if (refused_id_log_.allow(now, left_out))
        spdlog::warn("{} (seq {}) refused ({} in all, {} not logged since the last line): {}", what, seq, refused_ids_,
                     left_out, config::identifier_problem(loop_id, "loop id").value_or(""));
      return;
    }
    if (options_.standby.arbitrated()) {  // another service may host it
      spdlog::debug("{} for loop '{}' (seq {}), which this service does not host", what, loop_id, seq);
      return;
    }
    auto it = unknown_.find(loop_id);
    if (it == unknown_.end()) {
      if (unknown_.size() >= max_unknown_loops) {
        ++unknown_overflow_;
        std::uint64_t left_out = 0;
        if (overflow_log_.allow(now, left_out))
          spdlog::warn(
              "{} for unknown loop '{}' (seq {}); {} unknown ids seen, not tracking more ({} such samples not "
              "logged since the last line)",
              what, loop_id, seq, unknown_.size() + unknown_overflow_, left_out);
        return;
      }
      it = unknown_.emplace(loop_id, UnknownLoop{}).first;
      it->second.status.loop_id = loop_id;
      it->second.status.state = LoopState::faulted;
    }
    StatusSample& st = it->second.status;
    ++st.counters.rejected.unknown_loop;
    ++st.seq;
    ++st.heartbeat;
    st.source_stamp_ns = now;
    st.last_reject_reason = RejectReason::unknown_loop;
    st.last_reject_seq = seq;
    st.last_error = std::string(what) + " for loop id '" + loop_id + "', which this service does not host";
    std::uint64_t left_out = 0;
    if (it->second.log[static_cast<std::size_t>(kind)].allow(now, left_out))
      spdlog::warn("{} ({} samples for this id in all, {} not logged since the last line)", st.last_error,
                   st.counters.rejected.unknown_loop, left_out);
    try {
      statuses_->write(st);
    } catch (const std::exception& e) {
      spdlog::error("status write for unknown loop '{}' failed: {}", loop_id, e.what());
    }
  }

  std::size_t index_;
  std::int64_t started_ns_;  // the service's start (solo Move writers announce it)
  LoopRegistry& registry_;
  const std::vector<std::size_t>& owner_;
  const MeasurementRoutes* routes_;  // nullptr: the Measurement filter reads the loop id
  const ServiceOptions& options_;
  dds::Topics topics_;
  // Only the service writes these (and under DDS Security only it may create them).
  dds::Topic<armpc_Trend> trend_topic_;
  dds::Topic<armpc_Performance> performance_topic_;
  std::unique_ptr<DeadlineSlot[]> deadlines_;  // before measurements_: outlives its listener
  std::size_t slots_count_ = 0;                // slots_.size(), fixed before the listener is set
  std::optional<dds::SampleReader<MeasurementSample>> measurements_;
  std::optional<dds::SampleReader<TuningSample>> tunings_;
  std::optional<dds::SampleReader<SetpointSample>> setpoints_;
  dds::Topic<armpc_Limits> limits_topic_;  // not in dds::Topics: only the service and supervisors use it
  std::optional<dds::SampleReader<LimitsSample>> limits_;
  std::optional<dds::ReadCondition> limits_ready_;
  std::optional<dds::SampleWriter<StatusSample>> statuses_;
  std::optional<dds::SampleWriter<TrendSample>> trends_;
  std::optional<dds::SampleWriter<PerformanceSample>> performances_;
  std::vector<std::pair<double, std::unique_ptr<dds::SampleWriter<MoveSample>>>> move_writers_;
  std::optional<dds::ReadCondition> measurement_ready_, tuning_ready_, setpoint_ready_;
  std::optional<dds::SampleReader<MoveSample>> peer_moves_;  // other services' Moves of this worker's loops
  std::optional<dds::ReadCondition> peer_move_ready_;
  std::optional<dds::Reader<armpc_Status>> peer_statuses_;  // arbitrated only
  std::optional<dds::ReadCondition> peer_status_ready_;
  std::map<dds_instance_handle_t, PeerWriter> peers_;
  PeerWriter unknown_peer_;
  std::map<dds_instance_handle_t, MeasurementWriter> measurement_writers_;
  std::uint32_t matched_total_ = 0;  // the Measurement reader's matched writers when last counted
  std::uint32_t matched_current_ = 0;
  static constexpr std::int64_t plant_count_interval_ns = 20'000'000;  // 20 ms
  std::int64_t plant_count_due_ns_ = 0;                                // 0: no count due
  std::int64_t last_plant_count_ns_ = 0;
  MeasurementWriter unknown_writer_;
  std::vector<Slot> slots_;
  std::vector<std::uint32_t> status_due_;  // slots whose changed Status waits (from status_due_head_)
  std::size_t status_due_head_ = 0;
  static constexpr std::size_t status_burst = 256;
  std::vector<std::size_t> slot_of_;
  struct UnknownLoop {
    StatusSample status;
    std::array<LogThrottle, 3> log;  // per UnknownKind
  };
  std::map<std::string, UnknownLoop> unknown_;
  std::uint64_t unknown_overflow_ = 0;
  LogThrottle overflow_log_;
  std::uint64_t refused_ids_ = 0;  // samples whose loop id is no identifier
  LogThrottle refused_id_log_;
  dds::GuardCondition stop_;
  dds::WaitSet waitset_;
  std::int64_t tick_ns_ = 0;
  std::int64_t gather_ns_ = 0;                 // 0: wake for every sample
  bool trend_readers_ = false;                 // a Trend reader is matched (at this wake-up)
  std::atomic<std::int64_t> last_wake_ns_{0};  // 0 until run() has entered its loop
};

struct Service::Impl {
  Impl(LoopRegistry& r, ServiceOptions o)
      : registry(r),
        options(std::move(o)),
        participant(options.domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(options.domain)) {
    // Before any writer exists: each worker flushes its writers once per wake-up.
    if (options.batch_writes) dds::batch_writes(true);
  }

  LoopRegistry& registry;
  ServiceOptions options;
  dds::Participant participant;
  std::vector<std::size_t> owner;             // registry index -> worker
  std::unique_ptr<MeasurementRoutes> routes;  // several workers and verified: the Measurement filter's table
  std::vector<std::unique_ptr<Worker>> workers;
  std::mutex mutex;
  std::exception_ptr failure;
};

Validation ServiceOptions::validate(const LoopRegistry& registry) const {
  if (auto e = validate()) return e;
  for (std::size_t i = 0; i < registry.size(); ++i)
    if (auto e = standby.validate_for(registry.at(i).loop_id(), to_ns(registry.at(i).sample_time()).count())) return e;
  return std::nullopt;
}

Service::Service(LoopRegistry& registry, ServiceOptions options) {
  if (auto e = options.validate(registry)) throw std::invalid_argument(*e);
  impl_ = std::make_unique<Impl>(registry, std::move(options));
  const auto parts = registry.partition(impl_->options.workers);
  impl_->owner.assign(registry.size(), 0);
  double max_ts = 0.0;
  for (std::size_t i = 0; i < registry.size(); ++i) max_ts = std::max(max_ts, registry.at(i).sample_time());
  if (max_ts <= 0.0) max_ts = 1.0;
  for (std::size_t w = 0; w < parts.size(); ++w)
    for (std::size_t i : parts[w]) impl_->owner[i] = w;
  if (parts.size() > 1) make_routes(registry);
  const std::int64_t started_ns = dds::now_ns();
  for (std::size_t w = 0; w < parts.size(); ++w) {
    impl_->workers.push_back(std::make_unique<Worker>(w, impl_->participant, registry, parts[w], impl_->owner,
                                                      impl_->routes.get(), impl_->options, max_ts, started_ns));
    std::string ids;
    for (std::size_t i : parts[w]) ids += (ids.empty() ? "" : ", ") + registry.at(i).loop_id();
    spdlog::info("worker {}: loops {}", w, ids.empty() ? "(none)" : ids);
  }
}

void Service::make_routes(const LoopRegistry& registry) {
  std::vector<std::string> ids;
  ids.reserve(registry.size());
  for (std::size_t i = 0; i < registry.size(); ++i) ids.push_back(registry.at(i).loop_id());
  impl_->routes = std::make_unique<MeasurementRoutes>(impl_->participant, ids, impl_->owner);
  if (impl_->routes->verified()) return;
  spdlog::warn("Measurement routing by instance handle did not verify; the workers filter by loop id");
  impl_->routes.reset();
}

Service::~Service() = default;

std::size_t Service::workers() const { return impl_->workers.size(); }

std::int64_t Service::oldest_worker_wake_ns() const {
  std::int64_t oldest = std::numeric_limits<std::int64_t>::max();
  for (const auto& w : impl_->workers) oldest = std::min(oldest, w->last_wake_ns());
  return impl_->workers.empty() ? 0 : oldest;
}

void Service::stop() {
  for (auto& w : impl_->workers) w->stop();
}

void Service::run() {
  std::vector<std::thread> threads;
  for (auto& w : impl_->workers) {
    Worker* worker = w.get();
    threads.emplace_back([this, worker, index = threads.size()] {
      // Named for per-thread CPU accounting (top -H, perf, the load driver).
      pthread_setname_np(pthread_self(), ("armpc-worker-" + std::to_string(index)).substr(0, 15).c_str());
      try {
        worker->run();
      } catch (...) {
        {
          std::lock_guard<std::mutex> lock(impl_->mutex);
          if (!impl_->failure) impl_->failure = std::current_exception();
        }
        stop();
      }
    });
  }
  for (auto& t : threads) t.join();
  if (impl_->failure) std::rethrow_exception(impl_->failure);
}

}  // namespace armpc::runtime
