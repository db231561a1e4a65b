#include "page.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "config/identifier.hpp"

namespace armpc::monitor {

namespace {

std::string number(double v) {
  if (!std::isfinite(v)) return "null";  // JSON has no NaN: shown as a gap
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string numbers(const std::vector<double>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? "," : "") + number(v[i]);
  return out + "]";
}

std::string path_of(const std::vector<ControllerSolve>& controllers) {
  std::string out;
  for (const auto& c : controllers) out += (out.empty() ? "" : "/") + std::string(to_string(c.path));
  return out.empty() ? "-" : out;
}

std::string trend_json(const TrendSample& t) {
  return "{\"seq\":" + std::to_string(t.seq) + ",\"k\":" + std::to_string(t.k) + ",\"r\":" + numbers(t.r) +
         ",\"y\":" + numbers(t.y) + ",\"u\":" + numbers(t.u) + ",\"du\":" + numbers(t.du) +
         ",\"alpha\":" + number(t.alpha) + ",\"path\":" + json_string(path_of(t.controllers)) +
         ",\"state\":" + json_string(to_string(t.state)) + "}";
}

std::string counters_json(const StatusCounters& c) {
  std::ostringstream os;
  os << "{\"accepted\":" << c.accepted << ",\"answered\":" << c.answered << ",\"rejected\":" << c.rejected.total()
     << ",\"tunings_applied\":" << c.tunings_applied << ",\"setpoints_applied\":" << c.setpoints_applied
     << ",\"solver_fallbacks\":" << c.solver_fallbacks << ",\"deadline_missed\":" << c.deadline_missed
     << ",\"samples_lost\":" << c.samples_lost << "}";
  return os.str();
}

std::string performance_json(const PerformanceSample& p) {
  return "{\"k\":" + std::to_string(p.k) + ",\"window\":" + std::to_string(p.window) +
         ",\"harris\":" + numbers(p.harris_index) + ",\"harris_half_width\":" + numbers(p.harris_half_width) +
         ",\"harris_multivariable\":" + (p.harris_multivariable ? number(p.harris_multivariable_index) : "null") +
         ",\"var_y\":" + number(p.var_y) + ",\"var_du\":" + number(p.var_du) +
         ",\"lqg_distance\":" + number(p.lqg_log_distance) + ",\"predicted\":" + (p.predicted ? "true" : "false") +
         ",\"predicted_var_y\":" + number(p.predicted_var_y) + ",\"predicted_var_du\":" + number(p.predicted_var_du) +
         ",\"model_mismatch\":" + (p.model_mismatch ? "true" : "false") + "}";
}

}  // namespace

std::string html_escaped(const std::string& s) {
  std::string out;
  for (const char c : config::escaped(s, 300)) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20 || c >= 0x7f || c == '<' || c == '>' || c == '&') {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

AlphaRange certified_alpha_range(const StatusSample& s) {
  char rho[32];
  std::snprintf(rho, sizeof rho, "%.4f", s.certificate_rho);
  switch (s.certificate_level) {
    case CertificateLevel::switching:
      return {0.0, 1.0, 0.01,
              std::string("certified switching (rho ") + rho + "): any alpha in [0, 1], moved at any time"};
    case CertificateLevel::frozen:
      return {0.0, 1.0, 0.01,
              std::string("certified frozen (rho ") + rho +
                  "): any constant alpha in [0, 1]; the loop ramps to a new one at its certified rate"};
    case CertificateLevel::none: break;
  }
  return {0.0, 1.0, 1.0, "no blend certified: only the pair's two controllers, alpha 0 or 1"};
}

std::optional<std::string> alpha_problem(const AlphaRange& range, double alpha) {
  if (!std::isfinite(alpha) || alpha < range.min || alpha > range.max)
    return "alpha must be a number in [" + number(range.min) + ", " + number(range.max) + "] (the certified range)";
  if (range.step >= 1.0 && alpha != range.min && alpha != range.max)
    return "alpha must be " + number(range.min) + " or " + number(range.max) + ": " + range.note;
  return std::nullopt;
}

std::vector<std::string> loop_alarms(const LoopView& v, const PageOptions& o) {
  std::vector<std::string> out;
  if (v.stale) out.push_back("stale: no Status for " + number(std::round(v.status_age_s * 10) / 10) + " s");
  if (!v.status) return out;
  const StatusSample& s = *v.status;
  if (s.state == LoopState::faulted) out.push_back("faulted");
  if (s.state == LoopState::holding) out.push_back("holding");
  if (s.last_reject_reason == RejectReason::not_permitted && s.counters.rejected.not_permitted > 0)
    out.push_back("refused (not permitted): " + config::escaped(s.last_error, 200));
  if (s.counters.deadline_missed > 0) out.push_back(std::to_string(s.counters.deadline_missed) + " deadline misses");
  if (v.performance) {
    const auto& h = v.performance->harris_index;
    for (std::size_t i = 0; i < h.size(); ++i)
      if (h[i] < o.harris_alarm)
        out.push_back("Harris index of output " + std::to_string(i + 1) + " " + number(h[i]) + " below " +
                      number(o.harris_alarm));
    if (v.performance->harris_multivariable && v.performance->harris_multivariable_index < o.harris_alarm)
      out.push_back("multivariable Harris index " + number(v.performance->harris_multivariable_index) + " below " +
                    number(o.harris_alarm));
    if (v.performance->model_mismatch) out.push_back("model mismatch: measured variances differ from the design's");
  }
  if (s.move_writer_conflict) out.push_back("Move writer conflict: two services answer this loop");
  return out;
}

std::string loop_event_json(const LoopView& v, const PageOptions& o) {
  std::ostringstream os;
  os << "{\"loop\":" << json_string(v.loop_id) << ",\"stale\":" << (v.stale ? "true" : "false")
     << ",\"age_s\":" << number(v.status_age_s);
  os << ",\"alarms\":[";
  const auto alarms = loop_alarms(v, o);
  for (std::size_t i = 0; i < alarms.size(); ++i) os << (i ? "," : "") << json_string(alarms[i]);
  os << "]";
  if (v.status) {
    const StatusSample& s = *v.status;
    const AlphaRange range = certified_alpha_range(s);
    os << ",\"state\":" << json_string(v.stale ? "stale" : to_string(s.state)) << ",\"alpha\":" << number(s.alpha)
       << ",\"pair\":[" << s.controller_low << "," << s.controller_high << "]"
       << ",\"certificate\":" << json_string(to_string(s.certificate_level))
       << ",\"counters\":" << counters_json(s.counters)
       << ",\"last_error\":" << json_string(config::escaped(s.last_error, 300))
       << ",\"slider\":{\"enabled\":" << (v.tuning_enabled ? "true" : "false") << ",\"min\":" << number(range.min)
       << ",\"max\":" << number(range.max) << ",\"step\":" << number(range.step)
       << ",\"note\":" << json_string(v.tuning_enabled ? range.note : v.tuning_note) << "}";
  } else {
    os << ",\"state\":\"no Status yet\"";
  }
  os << ",\"performance\":" << (v.performance ? performance_json(*v.performance) : "null");
  os << ",\"trend\":[";
  for (std::size_t i = 0; i < v.trend.size(); ++i) os << (i ? "," : "") << trend_json(v.trend[i]);
  os << "]}";
  return os.str();
}

std::string loop_page(const std::string& loop_id) {
  const std::string id = html_escaped(loop_id);
  return "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>armpc loop " + id +
         "</title>\n<style>body{font-family:sans-serif;margin:12px}canvas{border:1px solid #ccc;margin:2px}"
         "#alarms li{color:#a00;font-weight:bold}.stale{color:#a00}td,th{padding:1px 8px;text-align:right}"
         "td:first-child,th:first-child{text-align:left}#plots{display:grid;grid-template-columns:repeat(2,490px)}"
         "</style></head>\n<body data-loop=\"" +
         id + "\">\n<h1>loop <span id=\"loop-id\">" + id +
         "</span> <small><a href=\"/\">all loops</a></small></h1>\n"
         "<p>state <b id=\"state\">connecting</b>, alpha <b id=\"alpha\">-</b>, pair <span id=\"pair\">-</span>, "
         "certificate <span id=\"certificate\">-</span>; last interval k <span id=\"last-k\">-</span>, "
         "<span id=\"points\">0</span> trend points</p>\n<ul id=\"alarms\"></ul>\n"
         "<div id=\"plots\"><canvas id=\"plot-y\" width=\"480\" height=\"170\"></canvas>"
         "<canvas id=\"plot-u\" width=\"480\" height=\"170\"></canvas>"
         "<canvas id=\"plot-du\" width=\"480\" height=\"170\"></canvas>"
         "<canvas id=\"plot-alpha\" width=\"480\" height=\"170\"></canvas></div>\n"
         "<p>alpha <input type=\"range\" id=\"alpha-slider\" min=\"0\" max=\"1\" step=\"0.01\" value=\"0\" disabled> "
         "<output id=\"alpha-order\">-</output> <span id=\"tuning-note\"></span> <b id=\"tuning-result\"></b></p>\n"
         "<table id=\"counters\"></table>\n<p id=\"performance\">no assessment yet</p>\n"
         "<p id=\"last-error\"></p>\n<script src=\"/assets/loop.js\"></script>\n</body></html>\n";
}

void TrendHistory::add(const TrendSample& t) {
  if (!points_.empty() && t.seq <= points_.back().seq) points_.clear();  // a restarted service
  points_.push_back(t);
  while (points_.size() > capacity_) points_.pop_front();
}

std::vector<TrendSample> TrendHistory::since(std::uint64_t after) const {
  if (after > newest_seq()) after = 0;
  std::vector<TrendSample> out;
  for (const auto& t : points_)
    if (t.seq > after) out.push_back(t);
  return out;
}

// The page's script. Each event replaces the loop's figures and appends its Trend points; the
// plots keep the last 300. An event stream silent for 3 s marks the page stale (the monitor or
// the network is gone; the monitor itself marks a loop whose Status stopped). Moving the slider
// (its change event) orders the alpha it shows.
const char* const loop_script = R"JS('use strict';
const loop = document.body.dataset.loop;
const keep = 300;
const series = {k: [], r: [], y: [], u: [], du: [], alpha: []};
let points = 0, lastEvent = Date.now(), range = null;
const colours = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b'];
function text(id, value) { document.getElementById(id).textContent = value; }
function plot(id, title, lines) {
  const c = document.getElementById(id), g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = '#fff'; g.fillRect(0, 0, c.width, c.height);
  let lo = Infinity, hi = -Infinity;
  for (const l of lines) for (const v of l.values) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  g.fillStyle = '#000'; g.font = '12px sans-serif'; g.fillText(title, 6, 14);
  if (!(hi >= lo)) return;
  if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
  const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
  const n = series.k.length, x0 = 46, x1 = c.width - 6, y0 = c.height - 16, y1 = 20;
  const X = i => x0 + (n > 1 ? i / (n - 1) : 0) * (x1 - x0), Y = v => y0 - (v - lo) / (hi - lo) * (y0 - y1);
  g.strokeStyle = '#ddd'; g.strokeRect(x0, y1, x1 - x0, y0 - y1);
  g.fillText(hi.toPrecision(3), 2, y1 + 10); g.fillText(lo.toPrecision(3), 2, y0);
  if (n) g.fillText('k ' + series.k[0] + ' .. ' + series.k[n - 1], x0, c.height - 3);
  lines.forEach((l, j) => {
    g.strokeStyle = colours[j % colours.length]; g.lineWidth = l.width || 1.5; g.beginPath();
    let pen = false;
    l.values.forEach((v, i) => { if (v === null) { pen = false; return; } if (pen) g.lineTo(X(i), Y(v)); else g.moveTo(X(i), Y(v)); pen = true; });
    g.stroke(); g.fillStyle = g.strokeStyle; g.fillText(l.name, x1 - 60, y1 + 14 + 13 * j);
  });
}
function channel(name, i) { return series[name].map(v => (v && i < v.length) ? v[i] : null); }
function lines(name, label, count) {
  const out = [];
  for (let i = 0; i < count; ++i) out.push({name: label + (i + 1), values: channel(name, i)});
  return out;
}
function redraw() {
  const last = series.k.length ? series.k.length - 1 : -1;
  const ny = last >= 0 ? series.y[last].length : 0, nu = last >= 0 ? series.u[last].length : 0;
  plot('plot-y', 'y and r', lines('y', 'y', ny).concat(lines('r', 'r', ny).map(l => Object.assign(l, {width: 1}))));
  plot('plot-u', 'u', lines('u', 'u', nu));
  plot('plot-du', 'du', lines('du', 'du', nu));
  plot('plot-alpha', 'alpha', [{name: 'alpha', values: series.alpha}]);
}
function order(alpha) {
  text('alpha-order', alpha);
  text('tuning-result', 'sending');
  fetch('/tuning', {method: 'POST', body: new URLSearchParams({loop: loop, alpha: alpha})})
    .then(r => r.text().then(t => text('tuning-result', (r.ok ? 'sent: ' : 'refused: ') + t)))
    .catch(e => text('tuning-result', 'failed: ' + e));
}
const slider = document.getElementById('alpha-slider');
slider.addEventListener('change', () => order(slider.value));
function update(e) {
  lastEvent = Date.now();
  text('state', e.state);
  document.getElementById('state').className = e.stale ? 'stale' : '';
  if (e.alpha !== undefined) { text('alpha', e.alpha); text('pair', e.pair.join('-')); text('certificate', e.certificate); }
  const ul = document.getElementById('alarms');
  ul.replaceChildren(...e.alarms.map(a => { const li = document.createElement('li'); li.textContent = a; return li; }));
  if (e.counters) {
    const t = document.getElementById('counters');
    t.replaceChildren(...Object.entries(e.counters).map(([k, v]) => {
      const tr = document.createElement('tr'), a = document.createElement('td'), b = document.createElement('td');
      a.textContent = k.replace(/_/g, ' '); b.textContent = v; tr.append(a, b); return tr;
    }));
    text('last-error', e.last_error ? 'last error: ' + e.last_error : '');
  }
  if (e.slider) {
    range = e.slider;
    slider.min = range.min; slider.max = range.max; slider.step = range.step;
    slider.disabled = !range.enabled;
    if (document.activeElement !== slider) slider.value = e.alpha;
    text('tuning-note', range.note);
  }
  const p = e.performance;
  if (p) text('performance', 'assessment of the last ' + p.window + ' intervals (to k ' + p.k + '): Harris ' +
    p.harris.map((h, i) => h.toFixed(3) + ' +- ' + (p.harris_half_width[i] || 0).toFixed(3)).join(', ') +
    '; LQG distance ' + (p.lqg_distance === null ? '-' : p.lqg_distance.toPrecision(3)) + ' (var y ' + p.var_y.toPrecision(3) +
    ', var du ' + p.var_du.toPrecision(3) + ')' + (p.model_mismatch ? '; MODEL MISMATCH' : ''));
  for (const t of e.trend) {
    for (const key of ['k', 'r', 'y', 'u', 'du', 'alpha']) { series[key].push(t[key]); if (series[key].length > keep) series[key].shift(); }
    ++points;
  }
  if (e.trend.length) { text('last-k', series.k[series.k.length - 1]); text('points', points); redraw(); }
}
const events = new EventSource('/events?loop=' + encodeURIComponent(loop));
events.onmessage = m => update(JSON.parse(m.data));
setInterval(() => { if (Date.now() - lastEvent > 3000) { text('state', 'stale (no update for ' + Math.round((Date.now() - lastEvent) / 1000) + ' s)'); document.getElementById('state').className = 'stale'; } }, 1000);
redraw();
)JS";

}  // namespace armpc::monitor
