// The operator's page of `armpc-monitor serve`: the per-loop HTML, its script, and the JSON of
// each server-sent event (state, counters, alarms, the certified alpha range, the last
// assessment and the new Trend points). Pure formatting over wire/messages.hpp: no DDS, no
// HTTP. Every string from the wire is escaped here: HTML text by html_escaped, JSON strings by
// json_string (which also escapes <, > and &, so a string cannot close a script or open markup
// wherever the JSON lands); the script writes them with textContent only.
#pragma once

#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "wire/messages.hpp"

namespace armpc::monitor {

/// Text for HTML (element content or a quoted attribute): printable ASCII (config::escaped), with
/// & < > " ' as entities.
std::string html_escaped(const std::string& s);

/// A JSON string literal, quoted: " \ and control bytes escaped, < > & as \u003c \u003e \u0026,
/// every other byte outside printable ASCII as \u00NN (as config::escaped keeps them apart).
std::string json_string(std::string_view s);

/// The alpha an operator may set from the page: the blend's certified range (Status'
/// certificate level). switching and frozen certify every alpha in [0, 1] (frozen: the loop
/// ramps to it at its certified rate); none certifies no blend, only the pair's two
/// controllers, alpha 0 or 1.
struct AlphaRange {
  double min = 0.0, max = 1.0, step = 0.01;
  std::string note;
};
AlphaRange certified_alpha_range(const StatusSample& s);

/// Whether `alpha` may be ordered from the page: in the range and on a step of a level-none pair.
std::optional<std::string> alpha_problem(const AlphaRange& range, double alpha);

struct PageOptions {
  double harris_alarm = 0.2;  ///< a Harris index below this raises an alarm
};

/// What the page shows of one loop at one event.
struct LoopView {
  std::string loop_id;
  std::optional<StatusSample> status;
  double status_age_s = 0.0;
  bool stale = false;
  std::optional<PerformanceSample> performance;
  std::vector<TrendSample> trend;  ///< the points the page has not had yet
  bool tuning_enabled = false;     ///< this monitor may write Tuning
  std::string tuning_note;         ///< why not, when it may not
};

/// The loop's alarms, most severe first: stale, faulted, holding, refused (a Tuning or sample
/// refused as not permitted: an uncertified blend, a refused writer), deadline misses, a Harris
/// index below the threshold, model mismatch, a Move writer conflict.
std::vector<std::string> loop_alarms(const LoopView& v, const PageOptions& o);

/// One server-sent event's data: a single-line JSON object.
std::string loop_event_json(const LoopView& v, const PageOptions& o);

/// The page of one loop (the id escaped into it; the script at /assets/loop.js).
std::string loop_page(const std::string& loop_id);

/// The page's script, served at /assets/loop.js: plain canvas, nothing loaded from elsewhere.
extern const char* const loop_script;

/// Trend points kept per loop by the monitor, the newest last; a restarted service (seq back
/// to 1) starts a new history.
class TrendHistory {
 public:
  explicit TrendHistory(std::size_t capacity = 600) : capacity_(capacity) {}
  void add(const TrendSample& t);
  /// The points with seq above `after` (all after a restart), oldest first.
  std::vector<TrendSample> since(std::uint64_t after) const;
  std::uint64_t newest_seq() const { return points_.empty() ? 0 : points_.back().seq; }

 private:
  std::size_t capacity_;
  std::deque<TrendSample> points_;
};

}  // namespace armpc::monitor
