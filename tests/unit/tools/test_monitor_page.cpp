// The operator page's formatting (clients/monitor/page.hpp): hostile text from the wire never
// reaches the HTML or the event JSON as markup, the JSON is well formed (checked by a small
// parser written here), the certified alpha range follows the Status' certificate level, the
// alarms follow the Status and the assessment, and the Trend history hands each client only
// what it has not had.
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <map>
#include <string>

#include "page.hpp"

using namespace armpc;
using namespace armpc::monitor;

namespace {

// A strict JSON value parser: true when `s` from `pos` is one value (and nothing but blanks after
// it, at the top). Strings may contain only printable ASCII and the escapes of RFC 8259.
class JsonChecker {
 public:
  explicit JsonChecker(const std::string& s) : s_(s) {}
  bool document() {
    if (!value()) return false;
    blanks();
    return i_ == s_.size();
  }
  // Every string literal's decoded text, in order (for the escaping checks).
  std::vector<std::string> strings;

 private:
  void blanks() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  bool literal(const char* word) {
    const std::string w(word);
    if (s_.compare(i_, w.size(), w) != 0) return false;
    i_ += w.size();
    return true;
  }
  bool value() {
    blanks();
    if (i_ >= s_.size()) return false;
    const char c = s_[i_];
    if (c == '{') return object();
    if (c == '[') return array();
    if (c == '"') return string();
    if (c == 't') return literal("true");
    if (c == 'f') return literal("false");
    if (c == 'n') return literal("null");
    return number();
  }
  // An object's or an array's elements, separated by ',', up to `close`.
  template <class Element>
  bool elements(char close, Element&& element) {
    ++i_;
    blanks();
    if (i_ < s_.size() && s_[i_] == close) return ++i_, true;
    for (;;) {
      if (!element()) return false;
      blanks();
      if (i_ >= s_.size()) return false;
      if (s_[i_] == close) return ++i_, true;
      if (s_[i_++] != ',') return false;
    }
  }
  bool object() {
    return elements('}', [&] {
      blanks();
      if (!string()) return false;
      blanks();
      if (i_ >= s_.size() || s_[i_++] != ':') return false;
      return value();
    });
  }
  bool array() {
    return elements(']', [&] { return value(); });
  }
  bool string() {
    if (i_ >= s_.size() || s_[i_] != '"') return false;
    ++i_;
    std::string out;
    while (i_ < s_.size() && s_[i_] != '"') {
      const auto c = static_cast<unsigned char>(s_[i_]);
      if (c < 0x20 || c >= 0x7f) return false;
      if (c == '\\') {
        if (++i_ >= s_.size()) return false;
        const char e = s_[i_];
        if (e == 'u') {
          if (i_ + 4 >= s_.size()) return false;
          out += static_cast<char>(std::stoi(s_.substr(i_ + 1, 4), nullptr, 16));
          i_ += 4;
        } else if (std::string("\"\\/bfnrt").find(e) != std::string::npos) {
          out += e;
        } else {
          return false;
        }
      } else {
        out += static_cast<char>(c);
      }
      ++i_;
    }
    if (i_ >= s_.size()) return false;
    ++i_;
    strings.push_back(out);
    return true;
  }
  bool number() {
    const std::size_t start = i_;
    if (i_ < s_.size() && s_[i_] == '-') ++i_;
    while (i_ < s_.size() && (std::isdigit(static_cast<unsigned char>(s_[i_])) || s_[i_] == '.' || s_[i_] == 'e' ||
                              s_[i_] == 'E' || s_[i_] == '+' || s_[i_] == '-'))
      ++i_;
    if (i_ == start) return false;
    std::size_t used = 0;
    std::stod(s_.substr(start, i_ - start), &used);
    return used == i_ - start;
  }
  const std::string& s_;
  std::size_t i_ = 0;
};

StatusSample status(CertificateLevel level) {
  StatusSample s;
  s.loop_id = "line1";
  s.state = LoopState::running;
  s.alpha = 0.25;
  s.certificate_level = level;
  s.certificate_rho = level == CertificateLevel::none ? 0.0 : 0.8;
  s.counters.accepted = 10;
  s.counters.answered = 10;
  return s;
}

TrendSample trend(std::uint64_t seq) {
  TrendSample t;
  t.loop_id = "line1";
  t.seq = seq;
  t.k = 100 + seq;
  t.r = {1.0};
  t.y = {0.5 * static_cast<double>(seq)};
  t.u = {0.1};
  t.du = {-0.01};
  t.alpha = 0.25;
  return t;
}

const std::string hostile = "<script>alert(\"x\")</script>&amp;'\n\x01\xff";

}  // namespace

TEST(MonitorPage, HtmlEscapingLeavesNoMarkup) {
  const std::string e = html_escaped(hostile);
  for (const char c : {'<', '>', '"', '\'', '\n', '\x01'}) EXPECT_EQ(e.find(c), std::string::npos) << e;
  EXPECT_NE(e.find("&lt;script&gt;"), std::string::npos) << e;
  EXPECT_NE(e.find("&amp;amp;"), std::string::npos) << "an ampersand from the wire is text, not an entity: " << e;
  // Every '&' opens one of the five entities.
  for (std::size_t p = e.find('&'); p != std::string::npos; p = e.find('&', p + 1)) {
    const std::string rest = e.substr(p);
    EXPECT_TRUE(rest.rfind("&amp;", 0) == 0 || rest.rfind("&lt;", 0) == 0 || rest.rfind("&gt;", 0) == 0 ||
                rest.rfind("&quot;", 0) == 0 || rest.rfind("&#39;", 0) == 0)
        << rest;
  }
  // The page of a loop carries its id escaped, in the title, the heading and the data attribute.
  const std::string page = loop_page("a\"b<c");
  EXPECT_EQ(page.find("a\"b<c"), std::string::npos);
  EXPECT_NE(page.find("data-loop=\"a&quot;b&lt;c\""), std::string::npos) << page;
  EXPECT_EQ(page.find("http"), std::string::npos) << "nothing loaded from elsewhere";
  EXPECT_NE(page.find("<script src=\"/assets/loop.js\">"), std::string::npos);
}

TEST(MonitorPage, JsonStringsRoundTripAndCarryNoMarkupOrControlBytes) {
  const std::string literal = json_string(hostile);
  for (const char c : {'<', '>', '&', '\n', '\x01', '\xff'}) EXPECT_EQ(literal.find(c), std::string::npos) << literal;
  JsonChecker j(literal);
  ASSERT_TRUE(j.document()) << literal;
  ASSERT_EQ(j.strings.size(), 1u);
  EXPECT_EQ(j.strings[0], hostile) << "decoded, the literal is the original bytes";
  // The script cannot be closed from inside the JSON wherever it lands.
  EXPECT_EQ(json_string("</script>").find("</"), std::string::npos);
}

TEST(MonitorPage, EventJsonIsWellFormedWithHostileTextAndNonFiniteNumbers) {
  LoopView v;
  v.loop_id = "line1";
  v.status = status(CertificateLevel::switching);
  v.status->last_error = hostile;
  v.status->metrics.prediction_residual = NAN;
  v.tuning_enabled = true;
  v.trend = {trend(1), trend(2)};
  v.trend[1].y = {INFINITY};
  PerformanceSample p;
  p.harris_index = {0.1, 0.9};
  p.harris_half_width = {0.05, 0.05};
  p.lqg_log_distance = NAN;
  v.performance = p;
  const std::string json = loop_event_json(v, PageOptions{});
  EXPECT_EQ(json.find('\n'), std::string::npos) << "one SSE data line";
  EXPECT_EQ(json.find('<'), std::string::npos) << json;
  EXPECT_EQ(json.find("nan"), std::string::npos) << json;
  EXPECT_EQ(json.find("inf"), std::string::npos) << json;
  JsonChecker j(json);
  EXPECT_TRUE(j.document()) << json;
  EXPECT_NE(json.find("\"y\":[null]"), std::string::npos) << "a non-finite value is a gap: " << json;
  EXPECT_NE(json.find("\"lqg_distance\":null"), std::string::npos) << json;
  EXPECT_NE(json.find("\"k\":101"), std::string::npos);
  EXPECT_NE(json.find("\"k\":102"), std::string::npos);
}

TEST(MonitorPage, TheSliderRangeIsTheCertifiedOne) {
  for (const auto level : {CertificateLevel::switching, CertificateLevel::frozen}) {
    const AlphaRange r = certified_alpha_range(status(level));
    EXPECT_EQ(r.min, 0.0);
    EXPECT_EQ(r.max, 1.0);
    EXPECT_LT(r.step, 1.0);
    EXPECT_FALSE(alpha_problem(r, 0.37)) << to_string(level);
    EXPECT_TRUE(alpha_problem(r, 1.01));
    EXPECT_TRUE(alpha_problem(r, -0.01));
    EXPECT_TRUE(alpha_problem(r, NAN));
    EXPECT_TRUE(alpha_problem(r, INFINITY));
  }
  EXPECT_NE(certified_alpha_range(status(CertificateLevel::frozen)).note.find("ramps"), std::string::npos);
  // No blend certified: only the pair's two controllers.
  const AlphaRange none = certified_alpha_range(status(CertificateLevel::none));
  EXPECT_FALSE(alpha_problem(none, 0.0));
  EXPECT_FALSE(alpha_problem(none, 1.0));
  const auto p = alpha_problem(none, 0.5);
  ASSERT_TRUE(p);
  EXPECT_NE(p->find("0 or 1"), std::string::npos) << *p;
  // A monitor that may not write Tuning says why, in the event, and disables the slider.
  LoopView v;
  v.loop_id = "line1";
  v.status = status(CertificateLevel::switching);
  v.tuning_note = "alpha slider disabled: no credentials";
  const std::string json = loop_event_json(v, PageOptions{});
  EXPECT_NE(json.find("\"enabled\":false"), std::string::npos) << json;
  EXPECT_NE(json.find("alpha slider disabled: no credentials"), std::string::npos) << json;
}

TEST(MonitorPage, AlarmsFollowTheStatusAndTheAssessment) {
  LoopView v;
  v.loop_id = "line1";
  v.status = status(CertificateLevel::switching);
  EXPECT_TRUE(loop_alarms(v, PageOptions{}).empty());
  v.status->state = LoopState::holding;
  v.status->counters.deadline_missed = 3;
  v.status->last_reject_reason = RejectReason::not_permitted;
  v.status->counters.rejected.not_permitted = 1;
  v.status->last_error = "tuning from x: alpha 0.5 blends controllers whose pair is certified 'none'";
  PerformanceSample p;
  p.harris_index = {0.5, 0.15};
  p.model_mismatch = true;
  v.performance = p;
  v.stale = true;
  v.status_age_s = 4.04;
  PageOptions o;
  o.harris_alarm = 0.2;
  const auto a = loop_alarms(v, o);
  ASSERT_EQ(a.size(), 6u);
  EXPECT_EQ(a[0], "stale: no Status for 4 s");
  EXPECT_EQ(a[1], "holding");
  EXPECT_NE(a[2].find("refused (not permitted)"), std::string::npos);
  EXPECT_EQ(a[3], "3 deadline misses");
  EXPECT_EQ(a[4], "Harris index of output 2 0.15 below 0.2") << "output 1 (0.5) is above the threshold";
  EXPECT_NE(a[5].find("model mismatch"), std::string::npos);
  v.status->state = LoopState::faulted;
  EXPECT_EQ(loop_alarms(v, o)[1], "faulted");
}

TEST(MonitorPage, TrendHistoryGivesEachClientWhatItHasNotHad) {
  TrendHistory h(5);
  for (std::uint64_t s = 1; s <= 8; ++s) h.add(trend(s));
  EXPECT_EQ(h.newest_seq(), 8u);
  const auto all = h.since(0);
  ASSERT_EQ(all.size(), 5u) << "bounded by its capacity";
  EXPECT_EQ(all.front().seq, 4u);
  const auto fresh = h.since(6);
  ASSERT_EQ(fresh.size(), 2u);
  EXPECT_EQ(fresh[0].seq, 7u);
  EXPECT_TRUE(h.since(8).empty());
  // A restarted service numbers from 1 again: a new history, and a client that had seq 8 gets it.
  h.add(trend(1));
  EXPECT_EQ(h.newest_seq(), 1u);
  ASSERT_EQ(h.since(8).size(), 1u);
}
